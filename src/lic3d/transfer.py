"""Transfer functions and colormaps (paper sec. 6.1: a separable 3-part transfer function).

Each ray sample is classified in three steps:

1. **Importance** -> opacity. The importance ``s`` (the speed ``|v|`` by default, or a feature
   volume such as ``-lambda2``: :mod:`lic3d.importance`) is mapped to
   ``t = (s - lo) / (hi - lo)`` clamped to [0, 1] (``value_range``, default ``(0, vmax)`` for
   the speed) and looked up in ``opacity``. A sample whose importance opacity is 0 is
   transparent: the renderer skips its LIC.
2. **Colour**: ``t`` is looked up in the colormap (or, with a render's ``color_by=``, another
   scalar's own ``t_c``: :func:`lic3d.importance.resolve_color`; the importance then drives
   the opacity only).
3. **Density**: the LIC value ``rho`` is normalised to ``z = rho / rho_std`` (``rho_std`` is the
   predicted standard deviation of rho, so z has roughly unit variance whatever the noise, kernel
   and streak length) and looked up in ``density_opacity`` and ``density_luminance`` over
   ``z`` in ``[-Z_RANGE, Z_RANGE]``.

The sample's colour is ``colormap(t) * density_luminance(z)`` (``color_mode="multiply"``, the
default; ``"blend"`` mixes the two instead, see :func:`lic3d.options.resolve_render`) and its
opacity
``opacity(t) * density_opacity(z)``. Opacities are per *reference length*, the world length of
one noise voxel (``noise_scale``); the renderer corrects them for its ray step with
``1 - (1 - a) ** (ray_step / noise_scale)`` so the image does not depend on the step.

Lookup tables hold equally spaced samples that include both ends: entry ``i`` of an ``m``-entry
table is the value at ``u = i / (m - 1)``, and values in between are interpolated linearly
(:func:`sample_lut`; the shader maps ``u`` to the texel centres of a linearly filtered texture),
so a table that is 0 at ``u = 0`` gives exactly 0 there, and the GPU and :mod:`lic3d.reference`
read identical values. Both read the tables as :meth:`TransferFunction.tables` resamples them, to
:data:`LUT_SIZE` (256) entries: a table of another length is first interpolated at ``i / 255``,
so detail finer than 1/255 of the range (a single non-zero entry of a 1000-entry table, or the
exact corners of a 7-entry one) is smoothed or lost.

:meth:`TransferFunction.preset` gives ready-made transfer functions (:data:`PRESETS`).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from . import _validate
from ._identity import Identified, frozen_array

#: Density lookup tables cover z = rho / rho_std in [-Z_RANGE, Z_RANGE].
Z_RANGE = 4.0
#: Entries in the tables the renderer uploads.
LUT_SIZE = 256


BUILTIN_COLORMAPS: tuple[str, ...] = ("magma", "inferno", "plasma", "viridis", "cividis", "gray")


@functools.cache
def _builtin() -> dict[str, np.ndarray]:
    # 256-entry RGB tables of matplotlib's viridis family (CC0; cividis: Nuñez et al. 2018).
    with resources.files("lic3d").joinpath("data/colormaps.npz").open("rb") as fh:
        maps = {k: v.astype(np.float32) / 255.0 for k, v in np.load(fh).items()}
    maps["gray"] = np.repeat(np.linspace(0, 1, 256, dtype=np.float32)[:, None], 3, axis=1)
    return {name: frozen_array(table) for name, table in maps.items()}  # shared: never edited


def colormap(value) -> np.ndarray:
    """Resolve a colormap to an ``(m, 3)`` float32 RGB table in [0, 1].

    Parameters
    ----------
    value : str or array_like, shape (m, 3) or (m, 4)
        A built-in name (:data:`BUILTIN_COLORMAPS`), any matplotlib colormap name when
        matplotlib is installed, or a table of RGB(A) rows in [0, 1] (alpha is ignored).

    Returns
    -------
    ndarray, shape (m, 3), float32
        A new array, the caller's to change.
    """
    if isinstance(value, str):
        maps = _builtin()
        if value in maps:
            return maps[value].copy()
        try:
            import matplotlib
        except ImportError:
            matplotlib = None
        if matplotlib is not None and value in matplotlib.colormaps:
            cmap = matplotlib.colormaps[value]
            return np.asarray(cmap(np.linspace(0, 1, LUT_SIZE))[:, :3], dtype=np.float32)
        hint = "" if matplotlib is not None else " (install matplotlib for its colormap names)"
        raise ValueError(
            f"colormap must be one of {', '.join(BUILTIN_COLORMAPS)} or an (m, 3) array{hint}; "
            f"got {value!r}"
        )
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] not in (3, 4) or arr.shape[0] < 2:
        raise ValueError(f"colormap array must have shape (m, 3) with m >= 2; got {arr.shape}")
    _check_unit_range("colormap array", arr)
    return arr[:, :3].astype(np.float32)


def piecewise(points, n: int = LUT_SIZE) -> np.ndarray:
    """Tabulate a piecewise-linear function of [0, 1] given by ``(x, y)`` control points.

    Parameters
    ----------
    points : sequence of (x, y)
        Increasing x in [0, 1]; y is held constant outside the first and last x.
    n : int
        Table length.

    Returns
    -------
    ndarray, shape (n,), float32: the function at ``i / (n - 1)``.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 1:
        raise ValueError(f"points must be a sequence of (x, y) pairs; got shape {pts.shape}")
    if not np.all(np.isfinite(pts)) or np.any(np.diff(pts[:, 0]) < 0):
        raise ValueError(
            f"points must be finite with non-decreasing x; got x = {pts[:, 0].tolist()}"
        )
    u = np.linspace(0.0, 1.0, n)
    return np.interp(u, pts[:, 0], pts[:, 1]).astype(np.float32)


def sample_lut(lut: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Linear interpolation in a table of samples at ``i / (m - 1)``, as the shader reads it.

    ``lut`` has shape (m,) or (m, c); ``u`` any shape of coordinates in [0, 1] (clamped).
    """
    lut = np.asarray(lut, dtype=np.float64)
    m = lut.shape[0]
    x = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0) * (m - 1)
    i0 = np.floor(x).astype(np.int64)
    i1 = np.minimum(i0 + 1, m - 1)
    f = x - i0
    if lut.ndim == 2:
        f = f[..., None]
    return lut[i0] * (1.0 - f) + lut[i1] * f


def sample_grid(table: np.ndarray, *u: np.ndarray) -> np.ndarray:
    """:func:`sample_lut` in several dimensions: multilinear interpolation in a table whose
    entry ``i`` along each axis holds the value at ``i / (n - 1)``, as a linearly filtered
    texture reads it (``u`` one array of coordinates in [0, 1] per axis, clamped; all of one
    shape)."""
    from scipy.interpolate import RegularGridInterpolator

    table = np.asarray(table, dtype=np.float64)
    axes = [np.linspace(0.0, 1.0, n) for n in table.shape[: len(u)]]
    points = np.stack([np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0) for x in u], axis=-1)
    return RegularGridInterpolator(axes, table, method="linear")(points)


def _check_unit_range(name: str, arr: np.ndarray) -> None:
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} values must be finite and in [0, 1]; got NaN or Inf")
    if arr.min() < 0 or arr.max() > 1:
        raise ValueError(
            f"{name} values must be in [0, 1]; got values from {arr.min():g} to {arr.max():g}"
        )


def _unit_table(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 1 or arr.size < 2:
        raise ValueError(f"{name} must be a 1D table of at least 2 values; got shape {arr.shape}")
    _check_unit_range(name, arr)
    return frozen_array(arr, np.float32)


def z_table(points, n: int = LUT_SIZE) -> np.ndarray:
    """Tabulate a piecewise-linear function of z = rho / rho_std given by ``(z, y)`` points.

    The table covers z in [-Z_RANGE, Z_RANGE] (see :func:`piecewise`).
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must be a sequence of (z, y) pairs; got shape {pts.shape}")
    return piecewise(np.column_stack([(pts[:, 0] + Z_RANGE) / (2 * Z_RANGE), pts[:, 1]]), n)


def _default_opacity() -> np.ndarray:
    return piecewise([(0.0, 0.0), (0.4, 0.0), (1.0, 1.0)])


def _default_density_opacity() -> np.ndarray:
    return z_table([(0.3, 0.0), (1.2, 1.0)])


def _default_density_luminance() -> np.ndarray:
    return z_table([(-1.0, 0.3), (2.0, 1.0)])


def _default_illumination() -> np.ndarray:
    return z_table([(0.6, 0.0), (1.5, 1.0)])


@dataclass(frozen=True, eq=False)
class TransferFunction(Identified):
    """The three lookup tables that turn a ray sample into colour and opacity.

    Parameters
    ----------
    colormap : str or array_like (m, 3), default "magma"
        Colour by the normalised importance t (the speed, unless the render names another
        ``importance``), or by the render's ``color_by`` scalar when it names one: one
        colormap per transfer function, for whichever scalar colours the samples; see
        :func:`colormap`.
    opacity : array_like (m,), default: 0 up to t = 0.4, then rising linearly to 1 at t = 1
        Importance opacity per reference length (one noise voxel) as a function of t.
        All zeros gives an empty scene.
    value_range : (lo, hi) or None, default None
        Importance values mapped to t = 0 and t = 1, in the importance's units (speeds in world
        units for the default importance, the magnitude). None means ``(0, vmax)`` for the speed
        and the range described in :func:`lic3d.importance.resolve_importance` otherwise.
    density_opacity : array_like (m,), default: ramp from 0 at z = 0.3 to 1 at z = 1.2
        Opacity factor as a function of z = rho / rho_std over [-4, 4] (see :func:`z_table`).
        The default makes the bright third of the streaks opaque and the rest clear, so the
        first few visible samples of a ray decide its pixel: crisp streaks, not a fog.
    density_luminance : array_like (m,), default: ramp from 0.3 at z = -1 to 1 at z = 2
        Brightness factor as a function of z.
    halo : float in [0, 1], default 0 (off; 0.5 gives clear outlines)
        Halos by limb darkening (paper sec. 5.3, fig. 7): a band of z around each streak's
        edge (each z where the density opacity passes between 0 and positive: where it rises,
        and where it falls to 0 again in a table opaque at both ends) is darkened and made
        opaque,
        ``luminance * (1 - halo b(z))`` and ``max(opacity, halo b(z) max opacity)``, with
        ``b`` 1 within ``halo_width / 2`` of the edge, falling smoothly to 0 at ``halo_width``.
        Each streak gets a dark outline, so that streaks in front of others separate from
        them; the image gets darker where outlines cover it.
    halo_width : float, default 0.3
        Width of the halo band in z (units of rho's standard deviation); > 0.
    illumination : array_like (m,), default: ramp from 0 at z = 0.6 to 1 at z = 1.5
        The illumination transfer function of line lighting (``lighting="zoeckler"``,
        ``"banks"``, ``"mallo"``; paper sec. 5.3): the weight of the specular highlight as a
        function of z. The default keeps highlights to the dense core of each streak, where
        the thin-line model fits, and darkens them toward the streak's edge.

    Attributes
    ----------
    colors : ndarray (m, 3) float32
        The resolved colormap.

    Notes
    -----
    Immutable, like every data object the renderer caches GPU resources for (by :attr:`uid`):
    the attributes cannot be set and the tables are read-only copies of what was given (even
    ``flags.writeable = True`` is refused). For other tables make a new TransferFunction, e.g.
    ``dataclasses.replace(tf, opacity=...)``.
    """

    colormap: str | np.ndarray = "magma"
    opacity: np.ndarray = field(default_factory=_default_opacity)
    value_range: tuple[float, float] | None = None
    density_opacity: np.ndarray = field(default_factory=_default_density_opacity)
    density_luminance: np.ndarray = field(default_factory=_default_density_luminance)
    illumination: np.ndarray = field(default_factory=_default_illumination)
    halo: float = 0.0
    halo_width: float = 0.3

    def __post_init__(self) -> None:
        self._new_uid()
        object.__setattr__(self, "colors", frozen_array(colormap(self.colormap)))
        if not isinstance(self.colormap, str):  # the table as given, not the caller's array
            object.__setattr__(self, "colormap", frozen_array(self.colormap, np.float64))
        object.__setattr__(self, "opacity", _unit_table("opacity", self.opacity))
        object.__setattr__(
            self, "density_opacity", _unit_table("density_opacity", self.density_opacity)
        )
        object.__setattr__(
            self, "density_luminance", _unit_table("density_luminance", self.density_luminance)
        )
        object.__setattr__(self, "illumination", _unit_table("illumination", self.illumination))
        object.__setattr__(self, "halo", _validate.real("halo", self.halo, low=0.0, high=1.0))
        object.__setattr__(self, "halo_width", _validate.positive("halo_width", self.halo_width))
        if self.value_range is not None:
            lo, hi = _validate.value_range("value_range", self.value_range, "the importance")
            object.__setattr__(self, "value_range", (lo, hi))

    def _rim(self, u: np.ndarray, opacity: np.ndarray) -> np.ndarray:
        """The halo band around the streaks' edges, the z where the density opacity passes
        between 0 and positive (its first positive entry where it rises, its last where it
        falls; none where it never is 0): 1 within ``halo_width / 2`` of an edge, falling
        smoothly to 0 at a whole ``halo_width`` from it on either side."""
        z = (u - 0.5) * 2.0 * Z_RANGE
        inside = opacity > 0.0
        k = np.flatnonzero(inside[1:] != inside[:-1])
        edges = z[k + inside[k + 1]]
        near = np.min(np.abs(z[:, None] - edges[None, :]), axis=1, initial=np.inf)
        x = np.clip((self.halo_width - near) / (0.5 * self.halo_width), 0.0, 1.0)
        return x * x * (3.0 - 2.0 * x)

    def tables(self) -> dict[str, np.ndarray]:
        """The tables as the renderer uploads them, each resampled to :data:`LUT_SIZE` rows.

        Keys ``"colors"`` (256, 3), ``"opacity"`` (256,), ``"density"`` (256, 3) with columns
        (luminance, opacity, illumination).
        """
        u = np.linspace(0.0, 1.0, LUT_SIZE)
        opacity = sample_lut(self.density_opacity, u)
        luminance = sample_lut(self.density_luminance, u)
        if self.halo > 0.0 and opacity.max() > 0.0:  # a dark, opaque band around the edge
            rim = self.halo * self._rim(u, opacity)
            luminance = luminance * (1.0 - rim)
            opacity = np.maximum(opacity, rim * opacity.max())
        return {
            "colors": sample_lut(self.colors, u).astype(np.float32),
            "opacity": sample_lut(self.opacity, u).astype(np.float32),
            "density": np.stack(
                [luminance, opacity, sample_lut(self.illumination, u)],
                axis=-1,
            ).astype(np.float32),
        }

    @classmethod
    def preset(cls, name: str, *, colormap=None) -> TransferFunction:
        """A transfer function that gives a good image without tuning.

        Parameters
        ----------
        name : str
            One of :data:`PRESETS`:

            ======================  ================================================================
            name                    what it shows
            ======================  ================================================================
            ``"default"``           ``TransferFunction()``: samples clear up to 40% of the
                                    importance range, then ever more opaque; magma colours.
            ``"context-focus"``     Paper figs. 1 and 9d: the flow as faint context, the important
                                    part opaque and coloured. Importance opacity 0.008 per noise
                                    voxel for t <= 0.5 (blue; a ray through a box 256 noise voxels
                                    deep, the default ``noise_scale``, gets an alpha of about 0.4),
                                    rising to 1 at t = 0.67 and opaque above (yellow turning red at
                                    t = 1). Made for a feature importance (``importance="lambda2"``)
                                    or a speed whose interesting part is fast.
            ``"opaque"``            Importance opacity 1 everywhere and a density opacity rising
                                    early (from z = 0 to z = 0.6): every ray ends in the first
                                    streaks it meets (alpha 0.99, the early termination), so the
                                    image is the LIC of the flow's outermost layer, like a surface
                                    LIC of the box; viridis.
            ``"semi-transparent"``  Importance opacity 0.004 per noise voxel at t = 0 rising to 0.03
                                    at t = 1: every part of the volume contributes, the fast flow
                                    more; a ray through the default 256-voxel box gets an alpha of
                                    about 0.2 at t = 0 and 0.85 at t = 1; plasma.
            ======================  ================================================================

            Each is one object per name (and colormap name): its tables upload once.
        colormap : str or array_like (m, 3), optional
            Replaces the preset's colormap.

        Returns
        -------
        TransferFunction
        """
        _validate.choice("preset", name, PRESETS)
        if colormap is None or isinstance(colormap, str):
            return _preset(name, colormap)
        return dataclasses.replace(_preset(name, None), colormap=colormap)


def _context_focus_colors() -> np.ndarray:
    """Blue for t < 0.5, yellow at t = 0.5 turning red at t = 1."""
    t = np.linspace(0.0, 1.0, LUT_SIZE)
    blue = np.array([0.3, 0.5, 0.95])
    yellow, red = np.array([1.0, 0.88, 0.25]), np.array([0.85, 0.12, 0.05])
    w = np.clip((t - 0.5) / 0.5, 0.0, 1.0)[:, None]
    return np.where(t[:, None] < 0.5, blue, (1.0 - w) * yellow + w * red)


#: The names :meth:`TransferFunction.preset` knows (its docstring tells what each shows).
PRESETS: tuple[str, ...] = ("default", "context-focus", "opaque", "semi-transparent")


def _preset_arguments(name: str) -> dict:
    if name == "context-focus":
        return dict(
            colormap=_context_focus_colors(),
            opacity=piecewise([(0.0, 0.008), (0.5, 0.008), (0.67, 1.0), (1.0, 1.0)]),
        )
    if name == "opaque":
        return dict(
            colormap="viridis",
            opacity=np.ones(LUT_SIZE),
            density_opacity=z_table([(0.0, 0.0), (0.6, 1.0)]),
        )
    if name == "semi-transparent":
        return dict(colormap="plasma", opacity=piecewise([(0.0, 0.004), (1.0, 0.03)]))
    return {}


@functools.lru_cache(maxsize=32)
def _preset(name: str, colormap: str | None) -> TransferFunction:
    arguments = _preset_arguments(name)
    if colormap is not None:
        arguments["colormap"] = colormap
    return TransferFunction(**arguments)
