"""Validation and defaults of the keyword options shared by the renderer, probe and reference.

The LIC keywords (:class:`LicOptions`) have the same names and meaning in
:meth:`lic3d.Renderer.render`, :meth:`lic3d.Renderer.probe`, :func:`lic3d.reference.probe` and
:func:`lic3d.reference.render`. Everything is checked here, before anything reaches the GPU.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import inspect
import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from PIL import ImageColor

from . import _validate, kernels
from . import boundary as boundary_module
from . import noise as noise_module
from ._identity import frozen_array
from .camera import Camera
from .clipping import NO_CLIPPING, Clipping, resolve_clipping
from .contrast import Contrast, resolve_contrast
from .field import TEXTURE_FORMATS, VectorField
from .importance import (
    BY_IMPORTANCE,
    ColorScalar,
    Importance,
    check_color_range,
    resolve_color,
    resolve_importance,
)
from .lighting import GRADIENT_LIGHTINGS, LIGHTINGS, Light
from .noise import NOISE_FORMATS, NoiseTemplate
from .obstacles import DEFAULT_OBSTACLE_COLOR, resolve_obstacle_color, resolve_obstacles
from .slices import NO_SLICES, Slices, resolve_slices
from .transfer import PRESETS, TransferFunction

Integrator = Literal["euler", "midpoint", "rk4"]
INTEGRATORS: tuple[str, ...] = ("euler", "midpoint", "rk4")
Interpolation = Literal["hardware", "exact"]
INTERPOLATIONS: tuple[str, ...] = ("hardware", "exact")
NOISE_MODES: tuple[str, ...] = ("adaptive", "fixed")
Orientation = Literal["vector", "line"]
ORIENTATIONS: tuple[str, ...] = ("vector", "line")
#: What the LIC integrates along (``lines=``): streamlines of one field, or pathlines through
#: time of a :class:`lic3d.FieldSequence`.
LINES: tuple[str, ...] = ("streamline", "pathline")
#: The default noise_mode (``resolve_lic``).
DEFAULT_NOISE_MODE = "adaptive"
DEBUGS: tuple[str, ...] = ("none", "levels")
#: How a sample's colour meets its LIC luminance (``color_mode=``).
COLOR_MODES: tuple[str, ...] = ("multiply", "blend")
#: The weight of the LIC luminance in ``color_mode="blend"`` unless told otherwise.
DEFAULT_COLOR_WEIGHT = 0.5
#: Colours of the noise levels 0, 1, 2, ... for ``debug="levels"`` (repeating every 6 levels).
LEVEL_COLORS = (
    (0.95, 0.95, 0.95),
    (0.95, 0.25, 0.2),
    (0.2, 0.8, 0.3),
    (0.25, 0.45, 0.95),
    (0.95, 0.8, 0.15),
    (0.75, 0.3, 0.9),
)

#: Default streak half-length in integration steps (the paper used 20 in all).
DEFAULT_LIC_STEPS = 30
#: Default noise voxel: the field's largest extent divided by this.
NOISE_VOXELS_ACROSS = 256
#: Most ray samples a single ray may take.
MAX_RAY_SAMPLES = 100_000
MAX_LIC_STEPS = 4096
#: Speeds at or below this fraction of vmax count as zero: the LIC trace stops there.
MIN_SPEED = 1e-6
#: The table of Var(rho) over the step factor ``x`` in [0, 2] of ``normalize=False``
#: (:attr:`LicOptions.speed_var`) has entries at ``x_k = (k / SPEED_TABLE_SCALE)^2``, k = 0 ..
#: SPEED_TABLE - 1: spaced quadratically (the variance changes fastest at small steps), with
#: x = 1 (the reference speed, ``rho_std``) on entry 64 and x = 2 inside the last interval.
SPEED_TABLE_SCALE = 64
SPEED_TABLE = 92
#: Smallest ``early_termination`` (smaller thresholds are the same image and would be float32
#: denormals on the GPU, which flush to zero).
MIN_EARLY_TERMINATION = 1e-6
#: ``noise_scale``, ``lic_step`` and ``ray_step`` must lie within these multiples of the field's
#: largest extent. The GPU works in float32 box-local coordinates (the largest side is 1, see
#: :attr:`lic3d.VectorField.length_unit`), which resolve about 6e-8 of the box: a step of 1e-6
#: moves a trace by ~17 float32 steps, and noise finer than that could only alias.
LENGTH_RANGE = (1e-6, 1e6)
Culling = Literal["none", "ert", "full"]
CULLINGS: tuple[str, ...] = ("none", "ert", "full")
EmptySpace = Literal["none", "bricks", "layers"]
EMPTY_SPACES: tuple[str, ...] = ("none", "bricks", "layers")
#: The volume renderers: single-pass ray casting, or 3D texture slicing with early-z culling.
METHODS: tuple[str, ...] = ("raycast", "slicing")
#: Formats of the slicing renderer's blending target (the ray caster accumulates in float32).
TARGET_FORMATS: tuple[str, ...] = ("rgba16f", "rgba8", "rgba32f")
#: Empty-space skipping used by ``culling="full"`` unless told otherwise (chosen from
#: benchmarks/output_sensitivity.py).
DEFAULT_EMPTY_SPACE = "bricks"
#: Ray samples per slab of the layered empty-space structure (the paper used 50).
LAYER_SAMPLES = 64
#: Grid cells per brick edge of the brick occupancy grid.
BRICK_CELLS = 8
#: Edge of the tiled per-pixel jitter texture.
JITTER_SIZE = 64


def jitter_offsets() -> np.ndarray:
    """The fixed per-pixel ray start offsets in [0, 1), shape (64, 64), float32.

    Pixel ``(x, y)`` (y counted from the *bottom*, as ``gl_FragCoord``) uses entry
    ``[y % 64, x % 64]``. Seeded, so every render of the same scene is identical.
    """
    return np.random.default_rng(0x11C3D).random((JITTER_SIZE, JITTER_SIZE), dtype=np.float32)


def default_noise_scale(field: VectorField) -> float:
    """World length of one noise voxel when none is given: ``max(extent) / 256``.

    The noise should be resolved by the *image*, not by the data: tying it to the grid spacing
    would make streaks 8x thicker on a 32^3 field than on a 256^3 field of the same domain. With
    the default band (wavelengths of 4-8 voxels) a field that fills a 512-pixel image gets streaks
    about 4-8 pixels apart: fine detail without aliasing. For a degenerate (zero-extent) grid the
    smallest spacing is used.
    """
    extent = float(np.max(field.extent))
    return extent / NOISE_VOXELS_ACROSS if extent > 0 else float(np.min(field.spacing))


@dataclass(frozen=True, eq=False)
class LicOptions:
    """Resolved LIC parameters (see :func:`resolve_lic` for the meaning of each)."""

    noise: NoiseTemplate
    noise_scale: float
    lic_steps: int
    lic_step: float
    kernel: kernels.Kernel  # a name, kernels.Asymmetric or kernels.Weights: hashable
    integrator: str
    texture_format: str
    interpolation: str = "hardware"
    noise_format: str = "float32"
    noise_mode: str = DEFAULT_NOISE_MODE
    normalize: bool = True
    orientation: str = "vector"
    #: integrate (grad N, N) instead of N: set by ``lighting="gradient"`` and gradient probes
    gradient: bool = False
    _cache: dict = field(default_factory=dict, repr=False)
    #: per axis (x, y, z): "clamp" or "periodic" (:mod:`lic3d.boundary`)
    boundary: tuple[str, str, str] = boundary_module.CLAMP
    #: "streamline" or "pathline" (through time: :class:`lic3d.sequence.PathlineFrames`)
    lines: str = "streamline"
    #: the obstacle mode the scene uses: "none" also where the field has no obstacle mask
    obstacles: str = "none"

    @property
    def periodic(self) -> tuple[bool, bool, bool]:
        """``(x, y, z)``: True on the periodic axes."""
        return boundary_module.periodic_axes(self.boundary)

    def with_gradient(self) -> LicOptions:
        """The same options integrating ``(grad N, N)`` instead of N (gradient lighting, and
        gradient probes)."""
        return self if self.gradient else dataclasses.replace(self, gradient=True, _cache={})

    @property
    def weights(self) -> np.ndarray:
        """Kernel weights of samples j = -n..n, shape (2n + 1,)."""
        if "w" not in self._cache:  # read-only: the renderer caches its texture by the kernel
            self._cache["w"] = frozen_array(kernels.weights(self.kernel, self.lic_steps))
        return self._cache["w"]

    @property
    def signed(self) -> bool:
        """Truncated streaks renormalise by ``sum |w| / sum_taken |w|`` (a kernel with negative
        weights or a centre weight <= 0, :func:`lic3d.kernels.is_signed`), not by the sum of
        the weights taken."""
        return kernels.is_signed(self.weights)

    @property
    def kernel_abs_sum(self) -> float:
        """``sum |w|`` of the normalised weights (the factor of signed kernels)."""
        return float(np.abs(self.weights).sum())

    @property
    def speed_var(self) -> np.ndarray:
        """``Var(rho)`` of straight streaks with steps of ``x lic_step``, at ``x_k = (k /
        SPEED_TABLE_SCALE)^2``, k = 0 .. SPEED_TABLE - 1, shape (SPEED_TABLE,): with
        ``normalize=False`` a sample of speed ``c = |v| / vmax`` has steps ``c lic_step`` (``2^phi
        c`` and ``2^(phi - 1) c`` in the two levels of adaptive noise, hence x up to 2)."""
        if "speed_var" not in self._cache:
            h = self.lic_step / self.noise_scale
            x = (np.arange(SPEED_TABLE, dtype=np.float64) / SPEED_TABLE_SCALE) ** 2
            var = [noise_module.lic_std(self.noise, self.weights, xk * h) ** 2 for xk in x]
            self._cache["speed_var"] = frozen_array(np.array(var))
        return self._cache["speed_var"]

    def speed_rho_std(self, speed: np.ndarray, phi: np.ndarray | None = None) -> np.ndarray:
        """Predicted std of rho (straight streaks) at speeds ``c = |v| / vmax`` (M,), for
        ``normalize=False``, the table :attr:`speed_var` interpolated linearly in its index as
        the shader does (``speed_rho_std`` of shaders/lic.glsl); with the blend fractions
        ``phi`` (M,) of adaptive noise, ``sqrt(cos^2(pi phi / 2) V(2^phi c) + sin^2(pi phi / 2)
        V(2^(phi - 1) c))``."""
        c = np.asarray(speed, dtype=np.float64)
        if phi is None:
            return np.sqrt(self._speed_var_at(c))
        phi = np.asarray(phi, dtype=np.float64)
        a, b = np.cos(0.5 * np.pi * phi), np.sin(0.5 * np.pi * phi)
        return np.sqrt(
            a * a * self._speed_var_at(2.0**phi * c)
            + b * b * self._speed_var_at(2.0 ** (phi - 1) * c)
        )

    def _speed_var_at(self, x: np.ndarray) -> np.ndarray:
        t = np.sqrt(np.clip(x, 0.0, 2.0)) * SPEED_TABLE_SCALE
        k = np.minimum(t.astype(np.int64), SPEED_TABLE - 2)
        table = self.speed_var
        return table[k] + (table[k + 1] - table[k]) * (t - k)

    @property
    def rho_std(self) -> float:
        """Predicted standard deviation of rho (straight streamlines), see :func:`noise.lic_std`."""
        if "std" not in self._cache:
            self._cache["std"] = noise_module.lic_std(
                self.noise, self.weights, self.lic_step / self.noise_scale
            )
        return self._cache["std"]


def _periodic_noise_scale(box: np.ndarray, periodic) -> float:
    """The default ``noise_scale`` of a box (3,) with periodic axes: the longest periodic period
    holds a whole number of 8 noise voxels (a template edge: the noise tiles it without a seam),
    as many as keep the longest side within :data:`NOISE_VOXELS_ACROSS` voxels (at least
    ``noise.DOMAIN_MIN_EDGE``, the shortest edge). For a box whose longest side is periodic
    this is ``max(box) / 256``."""
    longest = float(np.max(box))
    period = float(np.max(box[np.asarray(periodic, dtype=bool)]))
    if longest <= 0.0 or period <= 0.0:
        return longest / NOISE_VOXELS_ACROSS
    voxels = 8 * math.floor(NOISE_VOXELS_ACROSS * period / longest / 8 + 1e-9)
    return period / max(voxels, noise_module.DOMAIN_MIN_EDGE)


def resolve_lic(
    field: VectorField,
    *,
    noise: NoiseTemplate | str = "dense",
    noise_scale: float | None = None,
    lic_steps: int = DEFAULT_LIC_STEPS,
    lic_step: float | None = None,
    kernel="gaussian",
    integrator: str = "euler",
    texture_format: str = "rgba16f",
    interpolation: str = "hardware",
    noise_format: str = "float32",
    noise_mode: str = DEFAULT_NOISE_MODE,
    normalize: bool = True,
    orientation: str = "vector",
    boundary="clamp",
    lines: str = "streamline",
    obstacles: str = "none",
) -> LicOptions:
    """Validate the LIC keywords and fill in defaults.

    Parameters
    ----------
    field : VectorField
    noise : {"dense", "sparse"} or NoiseTemplate, default "dense"
        A name gives the template that covers the field's box
        (:func:`lic3d.noise.for_domain`: band-pass noise with the band (1/8, 1/4) cycles per
        voxel, or Halton blobs; seed 0): no pattern repeats inside the box. A template is used
        as given and tiles space with its period (a 64^3 template repeats 4 times along a box
        of the default ``noise_scale``).
    noise_scale : float, optional
        World length of one noise voxel; default :func:`default_noise_scale`.
    lic_steps : int, default 30
        Integration steps per direction, n (0 .. 4096). The streak is 2 n + 1 samples long.
    lic_step : float, optional
        Step h in world units along the streamline (both for tracing and for the quadrature);
        default ``noise_scale``, i.e. 4 samples per shortest noise wavelength of the default band.
    kernel : {"gaussian", "box", "tent"}, lic3d.kernels.asymmetric(...) or array, default "gaussian"
        The LIC filter over the 2 n + 1 samples (:func:`lic3d.kernels.weights`): a name, an
        asymmetric piecewise Gaussian (:func:`lic3d.kernels.asymmetric`: OLIC streaks whose
        heads point downstream), or an array of ``2 * lic_steps + 1`` weights (entry
        ``lic_steps + j`` for sample j, j > 0 along +v; negative values allowed), normalised by
        their sum, or by the sum of their magnitudes where the sum nearly cancels.
    integrator : {"euler", "midpoint", "rk4"}
        Euler is the paper's; midpoint (2 field fetches per step) and RK4 (4) are more accurate
        on curved streamlines.
    texture_format : {"rgba8", "rgba16f", "rgba32f"}
        Storage of the field texture; see :mod:`lic3d.field` for the precision of each.
    interpolation : {"hardware", "exact"}
        ``"hardware"``: the texture unit's trilinear filter (one fetch; on many GPUs, and on
        llvmpipe for 8-bit textures, with reduced-precision weights). ``"exact"``: the shader
        blends 8 ``texelFetch`` in float32, for the field and the noise, so the GPU matches
        :mod:`lic3d.reference` whatever the hardware (slower; see
        ``benchmarks/time_vs_error.py``). The reference always interpolates exactly.
    noise_format : {"float32", "float16", "unorm8"}, default "float32"
        Storage of the noise texture, one global scale per quantity
        (:meth:`lic3d.noise.NoiseTemplate.texture_data`): ``"unorm8"`` is the paper's 8-bit
        noise (a quarter of the memory traffic, error 3.9e-3 of max |N|).
    noise_mode : {"adaptive", "fixed"}, default "adaptive"
        ``"adaptive"`` (paper sec. 4.2, 4.5; ``docs/math.md`` section 3): each LIC evaluation
        reads the octave level of the template that matches the pixel footprint at its depth,
        ``s = max(1, footprint / noise_scale)``, blending two levels, and takes steps ``s``
        times ``lic_step``: streaks keep their width and length on screen at any zoom, and far
        views do not alias. The ray step follows the same ratio
        (:class:`lic3d.derived.RaySchedule`), and each sample past the base level adds the
        opacity of the finer layers it does not resolve (:class:`lic3d.derived.Coverage`), so
        the image keeps its opacity as the camera dollies. Below one noise voxel per pixel the
        base level is used (``s = 1``: the noise is magnified rather than repeated; pass a
        smaller ``noise_scale`` for close views); there the image is the fixed noise's.
        ``"fixed"``: the noise and the LIC step are fixed in world units, as lic3d rendered
        before adaptive noise (bit for bit).
    normalize : bool, default True
        True: the streamline is traced at unit speed, every step ``lic_step`` long (streaks of
        one length). False (paper fig. 12b): steps of ``lic_step * |v| / vmax``, proportional
        to the local speed, ``vmax`` being the field's largest node speed (the reference
        speed: steps never exceed ``lic_step``), so streak length shows speed; the trace stops
        where the speed is at most ``MIN_SPEED * vmax``, as with normalised steps. The render
        divides rho by its predicted std at each sample's speed (``docs/math.md`` section 1).
    orientation : {"vector", "line"}, default "vector"
        ``"line"``: the field's sign is arbitrary (eigenvector, director or polarisation
        fields). The interpolation turns the eight grid vectors around a point to agree with a
        reference before blending them (the previous step's direction; at the streak's start
        the corner of largest weighted length), and every step continues in the direction of
        the previous one. The field's vector is then always read with 8 ``texelFetch``, as
        ``interpolation="exact"`` does (a texture unit blends the corners before they could be
        turned); ``interpolation`` still chooses how the noise is read. With an asymmetric
        kernel the head of each streak points along the arbitrary sign found at its start.
    boundary : {"clamp", "periodic"} or sequence of 3 of them, default "clamp"
        Per axis (x, y, z; one name for all three). ``"clamp"``: streamlines stop at the
        domain box. ``"periodic"``: the grid's n nodes sample one period of length ``n *
        spacing`` (node n would repeat node 0 and is not stored; e.g.
        ``lic3d.datasets.abc(endpoint=False)``); the domain on that axis is ``[0, n *
        spacing)``, one spacing longer than the clamped box, the field (and the importance and
        colour volumes) wraps, and streamlines wrap around, so streaks continue across the seam
        (:mod:`lic3d.boundary`, ``docs/math.md`` "Periodic boundaries"). The renderer draws one
        period. The default noise then covers the period (``noise_scale`` defaults to the
        longest side of the periodic box over 256, made a little smaller where needed so that
        the longest periodic axis holds a whole number of 8 voxels), seamless where the period
        is a multiple of 8 noise voxels (a periodic cube, or a box periodic along its longest
        periodic axis only, with the default ``noise_scale``). With
        ``noise_mode="adaptive"`` only the finest level is used (the coarser ones do not tile
        the period): zoomed-out periodic renders get the fixed noise's LIC.
    lines : {"streamline", "pathline"}, default "streamline"
        ``"pathline"`` (for a :class:`lic3d.FieldSequence` and the index ``frame=`` of a time
        step): the LIC integrates along the pathline through each point at that step's time,
        ``dx/dt = v(x, t)``, forward to the next step and backward to the previous one, the
        field linear in time between steps (and held beyond them; the ends of the sequence
        hold too); the trace's time advances by the step's length over the local speed. A
        steady sequence gives the streamline LIC (``docs/math.md`` "Pathlines").
    obstacles : {"none", "flow-stops", "show"}, default "none"
        What the field's obstacle mask (:attr:`lic3d.VectorField.obstacles`: its NaN nodes, or
        a mask given to it) means (:mod:`lic3d.obstacles`). ``"none"``: nothing (NaN vectors
        are zero flow). ``"flow-stops"``: streamlines stop at the solid (a step whose end lies
        in it is not taken, as one that leaves the box; a point inside it has ``rho = N(r)``).
        ``"show"``: as ``"flow-stops"``, and a render draws the solid as an opaque lit body
        (``obstacle_color``); a probe treats it as ``"flow-stops"``. A solid point is one where
        the trilinearly interpolated 0/1 mask is >= 0.5. A field without a mask takes any
        value and renders as with ``"none"`` (there is no solid to stop at or show).
    """
    if not isinstance(field, VectorField):
        raise ValueError(f"field must be a lic3d.VectorField; got {type(field).__name__}")
    if not isinstance(noise, (str, NoiseTemplate)):
        raise ValueError(
            f"noise must be 'dense', 'sparse' or a lic3d.noise.NoiseTemplate (e.g. "
            f"lic3d.noise.dense()); got {type(noise).__name__}"
        )
    if isinstance(noise, str):
        _validate.choice("noise", noise, noise_module.NOISE_KINDS)
    boundary = boundary_module.resolve_boundary(boundary)
    periodic = boundary_module.periodic_axes(boundary)
    scale = default_noise_scale(field) if noise_scale is None else noise_scale
    if noise_scale is None and any(periodic):  # the periodic box over 256 (at most)
        scale = _periodic_noise_scale(boundary_module.domain_extent(field, periodic), periodic)
    scale = field_length("noise_scale", scale, field)
    n = _validate.integer("lic_steps", lic_steps, low=0, high=MAX_LIC_STEPS)
    h = scale if lic_step is None else field_length("lic_step", lic_step, field)
    kernel = kernels.as_kernel(kernel)
    w = frozen_array(kernels.weights(kernel, n))  # checks an array's length against n
    _validate.choice("integrator", integrator, INTEGRATORS)
    _validate.choice("texture_format", texture_format, TEXTURE_FORMATS)
    _validate.choice("interpolation", interpolation, INTERPOLATIONS)
    _validate.choice("noise_format", noise_format, NOISE_FORMATS)
    _validate.choice("noise_mode", noise_mode, NOISE_MODES)
    if not isinstance(normalize, (bool, np.bool_)):
        raise ValueError(f"normalize must be True or False; got {_validate._show(normalize)}")
    _validate.choice("orientation", orientation, ORIENTATIONS)
    _validate.choice("lines", lines, LINES)
    if lines == "pathline" and orientation == "line":
        raise ValueError(
            "lines='pathline' follows the flow forward in time; orientation='line' (a field of "
            "arbitrary sign) has no forward: pass orientation='vector' with pathlines"
        )
    obstacle_mode = resolve_obstacles(field, obstacles)
    if isinstance(noise, str):  # made last: every other option is valid
        box = boundary_module.domain_extent(field, periodic)
        noise = noise_module.for_domain(box, scale, noise)
    return LicOptions(
        noise,
        scale,
        n,
        h,
        kernel,
        integrator,
        texture_format,
        interpolation,
        noise_format,
        noise_mode,
        bool(normalize),
        orientation,
        _cache={"w": w},
        boundary=boundary,
        lines=lines,
        obstacles=obstacle_mode,
    )


def field_length(name: str, value, field: VectorField) -> float:
    """Validate a length in world units: > 0 and within :data:`LENGTH_RANGE` times the field's
    largest extent."""
    value = _validate.positive(name, value)
    unit = field.length_unit
    lo, hi = LENGTH_RANGE[0] * unit, LENGTH_RANGE[1] * unit
    if not lo <= value <= hi:
        raise ValueError(
            f"{name} must be between {lo:.3g} and {hi:.3g} world units ({LENGTH_RANGE[0]:g} to "
            f"{LENGTH_RANGE[1]:g} times the field's largest extent {unit:.3g}); got {value:.3g}"
        )
    return value


def check_lic_volume(
    lic_volume, field: VectorField, lighting: str, debug: str = "none"
) -> np.ndarray | None:
    """Validate ``lic_volume=`` of a render: None, or finite values of the field's shape
    (returned as float32); gradient lighting and the level colours need the inline LIC,
    which a LIC volume replaces (line lighting needs only the field)."""
    if lic_volume is None:
        return None
    if debug != "none":
        raise ValueError(
            f"debug={debug!r} shows the noise levels of the inline LIC; a lic_volume holds rho "
            f"at the base level only: use debug='none' with it"
        )
    if lighting in GRADIENT_LIGHTINGS:
        raise ValueError(
            f"lighting={lighting!r} needs the inline LIC of the noise (its gradient); a "
            f"lic_volume holds rho only: use lighting='none' or a line model ('zoeckler', "
            f"'banks', 'mallo') with it"
        )
    rho = np.asarray(lic_volume, dtype=np.float32)
    if rho.shape != field.shape or not np.all(np.isfinite(rho)):
        raise ValueError(
            f"lic_volume must be finite with the field's shape {field.shape}; got shape {rho.shape}"
        )
    return rho


def check_s_depth(s_depth, count: int, noise_mode: str) -> np.ndarray | None:
    """Validate ``s_depth=`` of a probe: None, or one footprint ratio (> 0, finite) or one per
    point, for ``noise_mode="adaptive"``; returned as float64 (count,)."""
    if s_depth is None:
        return None
    if noise_mode != "adaptive":
        raise ValueError(
            f"s_depth sets the noise level of noise_mode='adaptive'; got noise_mode="
            f"{noise_mode!r}: pass noise_mode='adaptive' or no s_depth"
        )
    try:
        s = np.broadcast_to(np.asarray(s_depth, dtype=np.float64), (count,))
    except (TypeError, ValueError):
        raise ValueError(
            f"s_depth must be a number or one per point ({count}); got {_validate._show(s_depth)}"
        ) from None
    if not np.all(np.isfinite(s) & (s > 0)):
        raise ValueError(f"s_depth must be finite and > 0; got {_validate._show(s_depth)}")
    return s.copy()


def check_points(points, field: VectorField) -> np.ndarray:
    """Validate world points for a probe: finite, shape (N, 3), within ``LENGTH_RANGE[1]``
    (1e6) times the field's largest extent of its box (float32 box-local coordinates hold no
    farther point); returns float64."""
    try:
        pts = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"points must be an (N, 3) array of real numbers; got {_validate._show(points)}"
        ) from None
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3) in world (x, y, z); got {pts.shape}")
    bad = ~np.all(np.isfinite(pts), axis=1)
    if bad.any():
        raise ValueError(
            f"points must be finite; got {int(bad.sum())} of {len(pts)} points with NaN or Inf "
            f"(first: row {int(np.argmax(bad))})"
        )
    if len(pts):
        away = np.max(np.abs(pts - field.center), axis=1) / field.length_unit
        far = away > LENGTH_RANGE[1]
        if far.any():
            row = int(np.argmax(far))
            raise ValueError(
                f"points must lie within {LENGTH_RANGE[1]:g} times the field's largest extent "
                f"({field.length_unit:.3g}) of its centre; row {row} is {away[row]:.3g} extents "
                f"away"
            )
    return pts


def resolve_background(background) -> tuple[float, float, float, float]:
    """``None`` (transparent), a colour name / ``"#rrggbb"`` or 3-4 floats in [0, 1] -> RGBA."""
    if background is None:
        return (0.0, 0.0, 0.0, 0.0)
    if isinstance(background, str):
        try:
            rgb = ImageColor.getrgb(background)
        except ValueError:
            raise ValueError(
                f"background must be None, a colour name such as 'black' or '#rrggbb', or 3-4 "
                f"floats in [0, 1]; got {background!r}"
            ) from None
        rgba = [c / 255.0 for c in rgb] + ([1.0] if len(rgb) == 3 else [])
        return tuple(rgba)  # type: ignore[return-value]
    arr = np.asarray(background, dtype=np.float64)
    if (
        arr.shape not in ((3,), (4,))
        or not np.all(np.isfinite(arr))
        or arr.min() < 0
        or arr.max() > 1
    ):
        raise ValueError(
            f"background must be None, a colour name, or 3-4 floats in [0, 1]; got {background!r}"
        )
    return tuple(arr.tolist()) + ((1.0,) if arr.size == 3 else ())  # type: ignore[return-value]


@dataclass(frozen=True, eq=False)
class RenderOptions:
    """Resolved render parameters (see :func:`resolve_render`)."""

    lic: LicOptions
    camera: Camera
    ray_step: float
    transfer: TransferFunction
    background: tuple[float, float, float, float]
    jitter: bool
    early_termination: float
    counters: bool
    culling: str = "full"
    empty_space: str = DEFAULT_EMPTY_SPACE
    importance: Importance | None = None
    lighting: str = "none"
    light: Light = field(default_factory=Light)
    debug: str = "none"
    contrast: Contrast = field(default_factory=Contrast)
    color: ColorScalar = BY_IMPORTANCE
    color_mode: str = "multiply"
    color_weight: float = DEFAULT_COLOR_WEIGHT
    clipping: Clipping = NO_CLIPPING
    #: the opaque slices, the clipping planes' caps included (:mod:`lic3d.slices`)
    slices: Slices = NO_SLICES
    clip_caps: bool = False
    #: the colour of the body of obstacles="show" (lic3d.obstacles)
    obstacle_color: tuple[float, float, float] = DEFAULT_OBSTACLE_COLOR
    #: the volume renderer: "raycast" or "slicing" (lic3d.passes.slicing)
    method: str = "raycast"
    #: the accumulation target's format: "rgba32f" (the ray caster's), or the slicing
    #: renderer's blending target "rgba16f" (default), "rgba8" or "rgba32f"
    target_format: str = "rgba32f"

    @property
    def obstacles_show(self) -> bool:
        """The ray caster draws the solid (``obstacles="show"`` on a field with a mask)."""
        return self.lic.obstacles == "show"

    @property
    def cull_ert(self) -> bool:
        """Rays stop once their accumulated opacity reaches ``early_termination``."""
        return self.culling in ("ert", "full")

    @property
    def cull_importance(self) -> bool:
        """Samples of importance opacity 0 are skipped before any LIC work."""
        return self.culling == "full"

    @property
    def color_source(self) -> str:
        """Where the shader reads the colour scalar: ``"importance"`` (its t), ``"speed"``,
        ``"x"``, ``"y"``, ``"z"`` (the field texel), ``"importance-value"`` (the importance
        volume's value, when the colour scalar is that volume: no second fetch) or
        ``"volume"`` (a texture of its own)."""
        color = self.color
        if color.source == "component":
            return color.name
        if color.source != "volume":
            return color.source
        same = self.importance is not None and self.importance.key == color.volume.key
        return "importance-value" if same else "volume"


def _is_name(value, name: str) -> bool:
    return isinstance(value, str) and value == name


def resolve_color_mode(
    color_mode: str = "multiply",
    color_weight: float | None = None,
    *,
    names: tuple[str, str] = ("color_mode", "color_weight"),
) -> tuple[str, float]:
    """Validate ``color_mode=`` and ``color_weight=`` (see :func:`resolve_render`); returns
    the mode and the weight (:data:`DEFAULT_COLOR_WEIGHT` unless given). ``names`` are the
    caller's names of the two, for the messages."""
    mode_name, weight_name = names
    _validate.choice(mode_name, color_mode, COLOR_MODES)
    if color_weight is None:
        return color_mode, DEFAULT_COLOR_WEIGHT
    if color_mode != "blend":
        blend, given = (
            (f"{mode_name} blend", f"{mode_name} {color_mode}")
            if mode_name.startswith("--")
            else (f"{mode_name}='blend'", f"{mode_name}={color_mode!r}")
        )
        raise ValueError(
            f"{weight_name} is a parameter of {blend}; got {given}: pass {blend} or no "
            f"{weight_name}"
        )
    return color_mode, _validate.real(weight_name, color_weight, low=0.0, high=1.0)


def _transfer(transfer, colormap) -> TransferFunction:
    """``transfer=`` of a render: None (the default), a TransferFunction or a preset name
    (whose colormap ``colormap`` may replace)."""
    if transfer is None:
        return _default_transfer(colormap)
    if isinstance(transfer, str) and transfer in PRESETS:
        return TransferFunction.preset(transfer, colormap=colormap)
    if not isinstance(transfer, TransferFunction):
        allowed = ", ".join(repr(p) for p in PRESETS)
        given = repr(transfer) if isinstance(transfer, str) else type(transfer).__name__
        raise ValueError(
            f"transfer must be a lic3d.TransferFunction or a preset name ({allowed}); got {given}"
        )
    if colormap is not None:
        raise ValueError("give either transfer or colormap, not both (colormap is a shortcut)")
    return transfer


def _default_transfer(colormap) -> TransferFunction:
    """The default transfer function, one object per colormap name so its tables upload once."""
    if colormap is None or isinstance(colormap, str):
        return _default_transfer_named(colormap or "magma")
    return TransferFunction(colormap=colormap)


@functools.lru_cache(maxsize=16)
def _default_transfer_named(name: str) -> TransferFunction:
    return TransferFunction(colormap=name)


def resolve_render(
    field: VectorField,
    *,
    camera: Camera | None = None,
    ray_step: float | None = None,
    transfer: TransferFunction | str | None = None,
    colormap=None,
    color_by="importance",
    color_range=None,
    color_mode: str = "multiply",
    color_weight: float | None = None,
    background=None,
    jitter: bool = True,
    early_termination: float = 0.99,
    counters: bool = False,
    culling: str = "full",
    empty_space: str | None = None,
    importance="magnitude",
    lighting: str = "none",
    light: Light | None = None,
    debug: str = "none",
    contrast: str = "none",
    contrast_limits=None,
    contrast_tiles=None,
    contrast_clip=None,
    clip_planes=None,
    clip_box=None,
    slices=None,
    clip_caps: bool = False,
    cap_mode: str = "volume",
    obstacle_color=None,
    method: str = "raycast",
    target_format: str | None = None,
    **lic_options,
) -> RenderOptions:
    """Validate the render keywords and fill in defaults.

    Parameters
    ----------
    field : VectorField
    camera : Camera, optional
        Default ``Camera.orbit(field)``: azimuth 30, elevation 20 degrees, whole field in view
        (with a periodic ``boundary``, the box rendered: :func:`lic3d.boundary.framed`).
    ray_step : float, optional
        Distance between ray samples in world units; default ``noise_scale`` (the noise's
        Nyquist spacing is 2 voxels for the default band).
    transfer : TransferFunction or str, optional
        Default ``TransferFunction()``. A name is a preset
        (:meth:`lic3d.TransferFunction.preset`: ``"default"``, ``"context-focus"``,
        ``"opaque"``, ``"semi-transparent"``).
    colormap : str or array, optional
        Shortcut that replaces the transfer function's colormap (a preset's too; not that of a
        TransferFunction given as ``transfer``).
    color_by : str or ndarray (nz, ny, nx), default "importance"
        The scalar that the colormap colours samples by; the importance keeps driving their
        opacity and which of them are skipped (:func:`lic3d.importance.resolve_color`).
        ``"importance"``: its t, as without this option. ``"speed"`` (or ``"magnitude"``)
        and the velocity components ``"x"``, ``"y"``, ``"z"`` are read from the field
        texture the sample fetches anyway; ``"lambda2"``, ``"q"`` and arrays of the field's
        node shape are one more single-channel 3D texture (shared with the importance when
        both are the same volume), read only at samples that get a LIC.
    color_range : (lo, hi), optional
        The ``color_by`` values mapped to the colormap's ends, in the scalar's units; default
        ``(0, vmax)`` for the speed, ``(-m, m)`` for a component (``m`` the 99.5th percentile
        of its ``|value|``: 0 in the middle), ``(0, p)`` for ``"lambda2"`` and ``"q"`` (``p``
        the 99.5th percentile of the positive values), the 0.5th to 99.5th percentiles for an
        array (:func:`lic3d.importance.resolve_color`). Not with ``color_by="importance"``,
        whose range is the transfer function's ``value_range``.
    color_mode : {"multiply", "blend"}, default "multiply"
        How the colormap's colour ``c`` meets the LIC luminance ``l`` (the density luminance
        of the sample's ``z``), as in VTK's surface LIC. ``"multiply"``: ``c l``, the LIC
        texture shades the colour. ``"blend"``: ``(1 - w) c + w l`` with ``w =
        color_weight``: ``w`` near 0 lets the colour scalar dominate (flat colours, the LIC
        only in the opacity), near 1 the grey LIC texture. Lighting and the unresolved layers
        of adaptive noise (whose luminance is the layer's mean) get their colour the same way.
    color_weight : float in [0, 1], optional
        The LIC luminance's weight ``w`` of ``color_mode="blend"``; default 0.5. Only with
        ``color_mode="blend"``.
    background : None, colour name or RGB(A) floats
        What shows behind the volume; None is transparent.
    jitter : bool, default True
        Offset each ray's first sample by a fixed per-pixel random fraction of the ray step
        (paper sec. 6.2), which turns wood-grain sampling artefacts into fine noise.
    early_termination : float in [1e-6, 1], default 0.99
        Stop a ray once its accumulated opacity reaches this value; 1 disables.
    counters : bool, default False
        Count ray samples, LIC evaluations, LIC steps and empty-space work into
        ``Frame.stats`` (slower; compiled in only when asked).
    culling : {"full", "ert", "none"}, default "full"
        Which samples skip work. ``"none"``: the LIC at every ray sample (the paper's
        non-optimised renderer). ``"ert"``: early ray termination only. ``"full"``: early ray
        termination, empty-space skipping and the importance check before each LIC. All give
        the same image up to the opacity left behind by early termination (below
        ``1 - early_termination``).
    empty_space : {"bricks", "layers", "none"}, optional
        Empty-space skipping of ``culling="full"``. ``"bricks"`` (default): a coarse grid of
        8^3-cell bricks marks where some sample may be visible, and rays jump over the others.
        ``"layers"``: the paper's layered structure, a pass that records per 64-sample slab how
        many leading samples are transparent. Only valid with ``culling="full"``.
    importance : "magnitude", "lambda2", "q" or ndarray (nz, ny, nx), default "magnitude"
        The scalar the transfer function's colour and opacity are indexed by
        (:func:`lic3d.importance.resolve_importance`). The speed rides in the field texture; any
        other importance is one more single-channel 3D texture.
    lighting : {"none", "gradient", "central", "zoeckler", "banks", "mallo"}, default "none"
        The illumination model (:mod:`lic3d.lighting`). ``"gradient"``: Blinn-Phong shading
        with normals from the LIC of precomputed noise gradients (the noise texture then
        holds ``(grad N, N)``); ``"central"``: the same with normals from central differences
        of rho (six more LIC integrals per sample: the accuracy reference); ``"zoeckler"``,
        ``"banks"``, ``"mallo"``: line lighting along the field's direction, no extra fetch,
        with the specular weight of the transfer function's ``illumination`` table.
    light : Light, optional
        Light and material of the lit models; default ``Light()`` (a headlight).
    debug : {"none", "levels"}, default "none"
        ``"levels"`` (with ``noise_mode="adaptive"``): each sample's colour shows its noise
        level instead of the transfer function's (:data:`LEVEL_COLORS`, level ``i`` blended
        into ``i + 1`` by the fraction ``phi``; paper fig. 5), times the LIC luminance (or
        blended with it, ``color_mode="blend"``). Not with a ``color_by``.
    contrast : {"none", "stretch", "equalize", "clahe"}, default "none"
        Contrast enhancement of the image (:mod:`lic3d.contrast`): the luminance of the covered
        pixels is remapped, keeping their hue and alpha, on the volume's colour before it is put
        over the background. ``"stretch"``: the ``contrast_limits`` percentiles map to 0 and 1;
        ``"equalize"``: global histogram equalisation; ``"clahe"``: contrast-limited adaptive
        histogram equalisation. Its time is ``Frame.stats["contrast_ms"]``.
    contrast_limits : (float, float), optional
        Percentiles ``(lo, hi)`` of ``contrast="stretch"``; default (1, 99).
    contrast_tiles : int or (int, int), optional
        Tile grid ``(across, down)`` of ``contrast="clahe"``; default (8, 8).
    contrast_clip : float, optional
        Clip limit of ``contrast="clahe"``: the steepest slope of a tile's luminance mapping,
        >= 1 (``math.inf``: no limit); default 3.
    clip_planes : list of (point, normal), optional
        Up to 6 planes, world units; each removes the half-space its normal points into
        (:mod:`lic3d.clipping`). Rays start on the cut; the LIC is not cut.
    clip_box : (lo, hi), optional
        Keep only what lies inside this axis-aligned box, world units.
    slices : list, optional
        Up to 4 opaque LIC slices in the scene (:mod:`lic3d.slices`): ``lic3d.Slice(point,
        normal, mode)``, ``(point, normal)`` (world units), ``lic3d.Slice.axis("z", 0.5)`` or
        ``{"axis": "z", "position": 0.5, "mode": "surface"}`` (position: a fraction of the
        box). Each ray stops at the nearest slice in its kept interval and takes its colour
        behind the volume in front of it; no sample is taken behind a slice.
    clip_caps : bool, default False
        Draw each clipping plane's cut, and each face of ``clip_box`` that cuts the domain,
        as an opaque slice of that plane (one-sided: seen through the removed side), instead
        of leaving the cut open.
    cap_mode : {"volume", "surface"}, default "volume"
        The mode of the caps' LIC.
    obstacle_color : colour name or 3 floats in [0, 1], optional
        The colour of the solid body of ``obstacles="show"`` (before its headlight shading);
        default a light grey, (0.8, 0.8, 0.8). Only with ``obstacles="show"``.
    method : {"raycast", "slicing"}, default "raycast"
        The volume renderer (paper sec. 6.2). ``"raycast"``: one fragment-shader loop per
        pixel. ``"slicing"``: view-aligned slices through the box drawn front to back and
        blended; a mask pass per slice writes depth so that the early depth test skips the
        LIC of fragments that are transparent or whose pixel is already opaque
        (:mod:`lic3d.passes.slicing`). Same options and image conventions; the samples lie
        on planes of equal eye depth instead of at equal steps from each ray's entry
        (docs/math.md section 14). ``culling`` means the same; its empty-space skipping is
        the mask's importance test, so ``empty_space`` must be left out (or ``"none"``).
    target_format : {"rgba16f", "rgba8", "rgba32f"}, optional
        The slicing renderer's blending target: 16-bit float (default), 8-bit fixed point (the
        paper's standard framebuffer, for comparison: coarser) or 32-bit float. Only with
        ``method="slicing"`` (the ray caster accumulates in float32).
    **lic_options
        The LIC keywords of :func:`resolve_lic`.
    """
    check_keywords("lic3d.options.resolve_render", lic_options, RENDER_KEYWORDS)
    # everything that does not need the LIC options first: resolve_lic makes the noise
    # template (0.4 s for the default 256^3 one), which a bad option should not cost
    if camera is None:  # the box rendered: one period on periodic axes
        camera = Camera.orbit(boundary_module.framed(field, lic_options.get("boundary", "clamp")))
    elif not isinstance(camera, Camera):
        raise ValueError(f"camera must be a lic3d.Camera; got {type(camera).__name__}")
    transfer = _transfer(transfer, colormap)
    background = resolve_background(background)
    ert = _validate.real(
        "early_termination", early_termination, low=MIN_EARLY_TERMINATION, high=1.0
    )
    if not isinstance(jitter, bool):
        raise ValueError(f"jitter must be True or False; got {jitter!r}")
    if not isinstance(counters, bool):
        raise ValueError(f"counters must be True or False; got {counters!r}")
    _validate.choice("culling", culling, CULLINGS)
    _validate.choice("method", method, METHODS)
    if method == "slicing":
        if empty_space not in (None, "none"):
            raise ValueError(
                f"empty_space={empty_space!r} is the ray caster's; method='slicing' skips empty "
                f"space with its mask pass (culling='full'): leave empty_space out"
            )
        empty_space = "none"
        if target_format is None:
            target_format = "rgba16f"
        _validate.choice("target_format", target_format, TARGET_FORMATS)
    elif target_format is not None:
        raise ValueError(
            f"target_format is the blending target of method='slicing' (the ray caster "
            f"accumulates in float32); got target_format={target_format!r} with "
            f"method={method!r}"
        )
    else:
        target_format = "rgba32f"
    if empty_space is None:
        empty_space = DEFAULT_EMPTY_SPACE if culling == "full" else "none"
    _validate.choice("empty_space", empty_space, EMPTY_SPACES)
    if empty_space != "none" and culling != "full":
        raise ValueError(
            f"empty_space={empty_space!r} needs culling='full'; got culling={culling!r}"
        )
    _validate.choice("lighting", lighting, LIGHTINGS)
    if light is None:
        light = Light()
    elif not isinstance(light, Light):
        raise ValueError(f"light must be a lic3d.Light or None; got {type(light).__name__}")
    _validate.choice("debug", debug, DEBUGS)
    enhancement = resolve_contrast(
        contrast, limits=contrast_limits, tiles=contrast_tiles, clip=contrast_clip
    )
    color_mode, weight = resolve_color_mode(color_mode, color_weight)
    clipping = resolve_clipping(clip_planes, clip_box)
    scene_slices = resolve_slices(field, slices, clipping, clip_caps, cap_mode)
    body_color = resolve_obstacle_color(obstacle_color, lic_options.get("obstacles", "none"))
    check_color_range(color_by, color_range)  # cheap: before the LIC options and any volume
    if debug == "levels" and not (color_by is None or _is_name(color_by, "importance")):
        raise ValueError(
            f"debug='levels' colours the samples by their noise level; got color_by="
            f"{_validate._show(color_by)}: pass color_by='importance' (the default) with it"
        )
    mode = lic_options.get("noise_mode", DEFAULT_NOISE_MODE)
    if debug == "levels" and mode != "adaptive":
        raise ValueError(
            f"debug='levels' shows the levels of noise_mode='adaptive'; got noise_mode={mode!r}"
        )
    if ray_step is not None:
        ray_step = _validate.positive("ray_step", ray_step)
    lic = resolve_lic(field, **lic_options)
    if lighting == "gradient":
        lic = lic.with_gradient()
    step = lic.noise_scale if ray_step is None else ray_step
    diagonal = _validate.norm(boundary_module.domain_extent(field, lic.periodic))
    if diagonal / step > MAX_RAY_SAMPLES:
        hint = "" if ray_step is not None else " (noise_scale, the default: pass a larger one)"
        raise ValueError(
            f"ray_step must be >= {diagonal / MAX_RAY_SAMPLES:.3g} for this field (at most "
            f"{MAX_RAY_SAMPLES} samples along its diagonal of {diagonal:.3g}); got "
            f"{step:.3g}{hint}"
        )
    if ray_step is not None:
        field_length("ray_step", step, field)  # the upper bound (the lower one is above)
    importance = resolve_importance(field, importance)
    return RenderOptions(
        lic,
        camera,
        step,
        transfer,
        background,
        jitter,
        ert,
        counters,
        culling,
        empty_space,
        importance,
        lighting,
        light,
        debug,
        enhancement,
        resolve_color(field, color_by, color_range),
        color_mode,
        weight,
        clipping,
        scene_slices,
        clip_caps,
        body_color,
        method,
        target_format,
    )


def _keywords(function) -> frozenset[str]:
    return frozenset(
        name
        for name, p in inspect.signature(function).parameters.items()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    )


#: Keywords of the LIC (probe, trace, lic_volume, and the LIC part of a render).
LIC_KEYWORDS: frozenset[str] = _keywords(resolve_lic)
#: Keywords of a render, the LIC keywords included.
RENDER_KEYWORDS: frozenset[str] = _keywords(resolve_render) | LIC_KEYWORDS


def check_keywords(function: str, given, accepted) -> None:
    """Raise ``TypeError`` naming the public ``function`` for a keyword it does not take, with
    the close matches (a typo such as ``lic_stpes`` must not surface as an internal name)."""
    unknown = sorted(set(given) - set(accepted))
    if not unknown:
        return
    name = unknown[0]
    close = difflib.get_close_matches(name, sorted(accepted), n=3)
    hint = f"; did you mean {' or '.join(map(repr, close))}?" if close else ""
    raise TypeError(
        f"{function}() got an unexpected keyword argument {name!r}{hint} (its options: "
        f"{', '.join(sorted(accepted))})"
    )
