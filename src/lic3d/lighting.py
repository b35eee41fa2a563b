"""Illumination of LIC streaks (paper sec. 5, ``docs/math.md`` section 6).

``lighting=`` chooses one model; only the chosen one is compiled into the ray caster.

Gradient-based (codimension 1, the streaks as thick tubes with a normal):

* ``"gradient"``: the noise texture holds ``(grad N, N)`` and the LIC integrates all four
  channels along the same streamline, so each sample gets ``G = LIC(grad N)`` with no extra
  texture fetch per step: exactly ``grad rho`` for straight streamlines, the paper's
  approximation for curved ones (paper sec. 5.2).
* ``"central"``: ``G`` from central differences of rho, ``(rho(p + d e_k) - rho(p - d e_k)) /
  2 d`` with ``d`` a quarter of the noise voxel (of the sample's level): six more LIC
  integrals per sample, the accuracy reference for ``"gradient"``.

Both shade with the two-sided Blinn-Phong model

    n = -G / |G| flipped toward the viewer,  c' = c (k_a + k_d max(0, n.L)) + k_s max(0, n.H)^e,

``H = normalize(L + V)``, V toward the eye. Where ``|G|`` vanishes the sample stays unlit
(normalize(0) is undefined).

Line-based (codimension 2, the streaks as thin lines with the field's unit tangent ``T``; no
extra fetch: the field is read at the sample anyway, except with ``orientation="line"``, where
``T`` comes from the sample's 8 nodes aligned before the blend, as the LIC reads them):

* ``"zoeckler"`` (illuminated streamlines, Zoeckler et al. 1996, the maximum principle):
  ``D = sqrt(1 - (L.T)^2)``, ``R.V = D sqrt(1 - (V.T)^2) - (L.T)(V.T)``,
  ``c' = c (k_a + k_d D) + k_s w(z) max(0, R.V)^e``;
* ``"banks"`` (Banks 1994): the same with the diffuse term ``D^p``, ``p = 4.8``
  (:data:`BANKS_EXPONENT`), Banks' correction for the excess brightness of the maximum
  principle;
* ``"mallo"`` (Mallo et al. 2005): Phong averaged over the visible half of a thin cylinder
  around ``T``. With ``X_perp = X - (X.T) T``, ``alpha`` the angle between ``L_perp`` and
  ``V_perp`` and ``beta`` that between ``H_perp`` and ``V_perp``: diffuse ``|L_perp| (sin alpha
  + (pi - alpha) cos alpha) / pi`` and specular ``|H_perp|^e F(alpha, beta) / F(0, 0)``, ``F =
  integral over theta in [alpha - pi/2, pi/2] of max(0, cos(theta - beta))^e cos(theta) / 2``,
  tabulated in :func:`mallo_table`; both are scaled to equal Zoeckler's terms for a cylinder
  seen head-on (``alpha = beta = 0``).

``w(z)`` is the transfer function's illumination table (``TransferFunction.illumination``),
the specular weight by the LIC density ``z = rho / rho_std``: it tames the highlights of thin
lines where the density is low (paper sec. 5.3, the illumination transfer function). Without a
field direction (zero speed) a sample stays unlit. Without lighting none of this is compiled
in and the noise texture has one channel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _validate
from ._identity import frozen_array
from .transfer import sample_grid

LIGHTINGS: tuple[str, ...] = ("none", "gradient", "central", "zoeckler", "banks", "mallo")
#: The models with a normal from the gradient of rho, and those with the field's tangent.
GRADIENT_LIGHTINGS: tuple[str, ...] = ("gradient", "central")
LINE_LIGHTINGS: tuple[str, ...] = ("zoeckler", "banks", "mallo")
#: |G| at or below this fraction of the noise gradient scale counts as zero (unlit sample).
GRADIENT_EPS = 1e-6
#: ``lighting="central"``: the difference step, in noise voxels of the sample's level.
CENTRAL_DELTA = 0.25
#: ``lighting="banks"``: the exponent of the diffuse term.
BANKS_EXPONENT = 4.8
#: Entries of :func:`mallo_table` along cos(alpha) and cos(beta).
MALLO_TABLE = 64


@dataclass(frozen=True)
class Light:
    """A directional light and the Blinn-Phong material of the streaks.

    Parameters
    ----------
    ambient, diffuse, specular : float, defaults 0.35, 0.65, 0.25
        Coefficients k_a, k_d, k_s, each in [0, 1]; the specular highlight is white.
    shininess : float, default 24
        Blinn-Phong exponent e, 1..1024.
    direction : (x, y, z) or None, default None
        World direction from the scene toward the light; None is a headlight (the light sits
        at the eye, so ``L = V`` for every ray).
    """

    ambient: float = 0.35
    diffuse: float = 0.65
    specular: float = 0.25
    shininess: float = 24.0
    direction: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("ambient", "diffuse", "specular"):
            object.__setattr__(
                self, name, _validate.real(name, getattr(self, name), low=0.0, high=1.0)
            )
        object.__setattr__(
            self, "shininess", _validate.real("shininess", self.shininess, low=1.0, high=1024.0)
        )
        if self.direction is not None:
            d = _validate.vector3("direction", self.direction)
            top = float(np.max(np.abs(d)))
            if top == 0.0:
                raise ValueError("direction must be a non-zero vector or None; got [0, 0, 0]")
            d = d / top  # no overflow or underflow in the norm, whatever the magnitude
            object.__setattr__(self, "direction", tuple((d / np.linalg.norm(d)).tolist()))

    @property
    def coefficients(self) -> tuple[float, float, float, float]:
        """``(k_a, k_d, k_s, e)`` as the shader's ``u_light`` uniform."""
        return (self.ambient, self.diffuse, self.specular, self.shininess)


def shade(
    color: np.ndarray, grad: np.ndarray, view: np.ndarray, light: Light, eps: float
) -> np.ndarray:
    """The shader's ``shade_gradient`` in NumPy (for :mod:`lic3d.reference`).

    ``color`` (M, 3), ``grad`` (M, 3) = G, ``view`` (M, 3) unit vectors from the sample toward
    the eye; returns (M, 3) clamped to [0, 1].
    """
    length = np.linalg.norm(grad, axis=-1, keepdims=True)
    lit = length > eps
    n = -grad / np.where(lit, length, 1.0)
    n = np.where(np.sum(n * view, axis=-1, keepdims=True) < 0.0, -n, n)
    to_light = view if light.direction is None else np.broadcast_to(light.direction, view.shape)
    half = to_light + view
    half = half / np.maximum(np.linalg.norm(half, axis=-1, keepdims=True), 1e-30)
    diffuse = np.maximum(np.sum(n * to_light, axis=-1, keepdims=True), 0.0)
    specular = np.maximum(np.sum(n * half, axis=-1, keepdims=True), 0.0) ** light.shininess
    shaded = color * (light.ambient + light.diffuse * diffuse) + light.specular * specular
    return np.where(lit, np.clip(shaded, 0.0, 1.0), color)


def _mallo_integral(alpha: np.ndarray, beta: np.ndarray, shininess: float) -> np.ndarray:
    """``F(alpha, beta)``: the mean over the visible, lit half of a unit cylinder of
    ``max(0, cos(theta - beta))^e``, weighted by the visible width ``cos(theta) / 2``."""
    k = 1024
    x = (np.arange(k) + 0.5) / k  # midpoints of [alpha - pi/2, pi/2]
    lo = alpha[..., None] - np.pi / 2
    theta = lo + (np.pi / 2 - lo) * x
    f = np.maximum(np.cos(theta - beta[..., None]), 0.0) ** shininess * np.cos(theta) / 2
    return f.mean(axis=-1) * (np.pi / 2 - lo[..., 0])


_MALLO_CACHE: dict[float, np.ndarray] = {}


def mallo_table(shininess: float) -> np.ndarray:
    """The specular factor of ``lighting="mallo"``, ``F(alpha, beta) / F(0, 0)``, at
    ``cos(alpha) = 2 i / (MALLO_TABLE - 1) - 1`` and ``cos(beta) = 2 j / (MALLO_TABLE - 1) -
    1``, shape (MALLO_TABLE, MALLO_TABLE) float32 indexed ``[j, i]`` (rows: beta). Entries with
    ``beta > alpha`` (not reached: H lies between L and V) hold the value at ``beta = alpha``."""
    e = float(shininess)
    if e not in _MALLO_CACHE:
        c = np.linspace(-1.0, 1.0, MALLO_TABLE)
        alpha = np.arccos(c)[None, :]
        beta = np.minimum(np.arccos(c)[:, None], alpha)
        table = _mallo_integral(alpha, beta, e) / _mallo_integral(np.zeros(1), np.zeros(1), e)
        if len(_MALLO_CACHE) >= 8:
            _MALLO_CACHE.pop(next(iter(_MALLO_CACHE)))
        _MALLO_CACHE[e] = frozen_array(table.astype(np.float32))
    return _MALLO_CACHE[e]


def shade_line(
    color: np.ndarray,
    flow: np.ndarray,
    view: np.ndarray,
    light: Light,
    model: str,
    weight: np.ndarray,
) -> np.ndarray:
    """The shader's ``shade_line`` in NumPy (for :mod:`lic3d.reference`).

    ``color`` (M, 3); ``flow`` (M, 3) the field vectors at the samples (any length; zero:
    unlit); ``view`` (M, 3) unit vectors toward the eye; ``model`` one of
    :data:`LINE_LIGHTINGS`; ``weight`` (M,) the illumination table's specular weight.
    Returns (M, 3) clamped to [0, 1].
    """
    top = np.max(np.abs(flow), axis=-1, keepdims=True)
    lit = top > 0.0  # no direction where the speed vanishes
    scaled = flow / np.where(lit, top, 1.0)
    t = scaled / np.where(lit, np.linalg.norm(scaled, axis=-1, keepdims=True), 1.0)
    to_light = view if light.direction is None else np.broadcast_to(light.direction, view.shape)
    lt = np.sum(to_light * t, axis=-1)
    vt = np.sum(view * t, axis=-1)
    l_perp = np.sqrt(np.maximum(1.0 - lt * lt, 0.0))
    v_perp = np.sqrt(np.maximum(1.0 - vt * vt, 0.0))
    e = light.shininess
    if model == "mallo":
        half = to_light + view
        half = half / np.maximum(np.linalg.norm(half, axis=-1, keepdims=True), 1e-30)
        ht = np.sum(half * t, axis=-1)
        h_perp = np.sqrt(np.maximum(1.0 - ht * ht, 0.0))
        # cosines of the angles between the projections (0 where a projection vanishes)
        lv = np.sum(to_light * view, axis=-1) - lt * vt
        hv = np.sum(half * view, axis=-1) - ht * vt
        cos_a = np.where(l_perp * v_perp > 1e-12, lv / np.maximum(l_perp * v_perp, 1e-12), 1.0)
        cos_b = np.where(h_perp * v_perp > 1e-12, hv / np.maximum(h_perp * v_perp, 1e-12), 1.0)
        cos_a, cos_b = np.clip(cos_a, -1.0, 1.0), np.clip(cos_b, -1.0, 1.0)
        alpha = np.arccos(cos_a)
        diffuse = l_perp * (np.sin(alpha) + (np.pi - alpha) * cos_a) / np.pi
        # the table's rows are cos(beta), its columns cos(alpha), both over [-1, 1]
        specular = h_perp**e * sample_grid(mallo_table(e), (cos_b + 1) / 2, (cos_a + 1) / 2)
    else:
        p = BANKS_EXPONENT if model == "banks" else 1.0
        diffuse = l_perp**p
        specular = np.maximum(l_perp * v_perp - lt * vt, 0.0) ** e
    shaded = color * (light.ambient + light.diffuse * diffuse[:, None])
    shaded = shaded + (light.specular * specular * weight)[:, None]
    return np.where(lit, np.clip(shaded, 0.0, 1.0), color)
