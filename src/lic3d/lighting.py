"""Gradient-based illumination of LIC streaks (paper sec. 5.2, ``docs/math.md`` section 6).

With ``lighting="gradient"`` the noise texture holds ``(grad N, N)`` and the LIC integrates all
four channels along the same streamline, so each sample gets ``G = LIC(grad N)`` with no extra
texture fetch per step: exactly ``grad rho`` for straight streamlines, the paper's approximation
for curved ones (6 extra LIC integrals per sample would be the central-difference alternative).
The sample is then shaded with the two-sided Blinn-Phong model

    n = -G / |G| flipped toward the viewer,  c' = c (k_a + k_d max(0, n.L)) + k_s max(0, n.H)^e,

``H = normalize(L + V)``, V toward the eye. Where ``|G|`` vanishes the sample stays unlit
(normalize(0) is undefined). Without lighting none of this is compiled in and the noise texture
has one channel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _validate

LIGHTINGS: tuple[str, ...] = ("none", "gradient")
#: |G| at or below this fraction of the noise gradient scale counts as zero (unlit sample).
GRADIENT_EPS = 1e-6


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
