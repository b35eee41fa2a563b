"""LIC on slices: opaque planes in a volume rendering, the caps of clipping planes, and the
standalone 2D LIC image of one plane (``docs/math.md``, section "Slices").

A slice is a plane (a point and a unit normal, world units) limited to its part inside the
domain box and inside what the clipping keeps. Rendered in a scene (``render(...,
slices=[...])``), each ray stops at the nearest slice it meets: the samples behind it are never
taken, and the slice's colour is composited behind the samples in front of it with opacity 1
(the semi-transparent volume in front composites over the opaque slice). The slice's colour at
its point ``p``: the colormap's colour at the importance's ``t`` (or at the ``color_by`` scalar's
``t_c``) with the luminance of the density table at ``z = rho(p) / rho_std``, combined as the
samples' (``color_mode``); it is opaque wherever the plane is kept, also where the importance
opacity is 0 (a slice shows all the flow in its plane), and it is not lit.

Two modes: ``"volume"``, rho of the 3D streamline through the point (a cut through the 3D LIC,
``Renderer.probe`` at the plane's points), and ``"surface"``, the LIC of the field with the
slice's normal component removed, ``v - (v . n) n`` (streamlines started on the plane stay in
it: what surface LIC shows).

``clip_caps=True`` draws each clipping plane's cut as a slice of that plane (``cap_mode``),
one-sided: it is seen by the rays that enter the kept region through the cut. The standalone
slice (:func:`slice`, :meth:`lic3d.Renderer.slice`) renders one plane through the same shader,
with an orthographic camera looking along ``-normal`` and no volume samples.

Axis shortcuts (``Slice.axis("z", 0.5)``, ``{"axis": "z", "position": 0.5}``, ``axis=`` and
``position=`` of :func:`slice`): ``position`` is a *fraction of the box* along the axis, in
[0, 1] (0.5: the middle), not a world coordinate. "The box" is the field's node box
``[origin, origin + extent]`` everywhere here, also with ``boundary="periodic"`` (whose ray box
is one spacing longer on a periodic axis): there the standalone slice's default rectangle leaves
out the seam cell past the last node (pass ``extent`` to include it).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from dataclasses import field as dataclass_field

import numpy as np

from . import _validate
from .camera import Camera

#: At most this many slices in one render (the clipping planes' caps come on top).
MAX_SLICES = 4
#: The slice modes.
SLICE_MODES = ("volume", "surface")
AXES = ("x", "y", "z")
#: A slice's hit counts where it lies this far outside the ray's kept interval, relative to
#: ``1 + |t0|`` (local units): a cap, computed with the clipping plane's own formula, is never
#: lost to float rounding (shaders/ray.glsl ``slice_by``).
SLICE_TOLERANCE = 1e-5
#: The longer side of a standalone slice image when no size is given, pixels.
DEFAULT_SLICE_SIDE = 512
#: The keywords of :func:`slice_view`: where the standalone slice lies and its pixels.
PLACE_KEYWORDS = ("origin", "normal", "axis", "position", "size", "extent", "mode")


@dataclass(frozen=True, eq=False)
class Slice:
    """An opaque LIC slice: a plane through ``point`` with normal ``normal`` (world units; the
    normal's length does not matter), in ``mode`` ``"volume"`` or ``"surface"``.

    Use :meth:`axis` for a plane perpendicular to a coordinate axis at a fraction of the box.
    """

    point: object = None
    normal: object = None
    mode: str = "volume"
    #: (axis name, fraction of the box) of an axis slice, else None
    along: tuple[str, float] | None = None

    def __post_init__(self) -> None:
        _validate.choice("slice mode", self.mode, SLICE_MODES)
        if self.along is None:
            point = _validate.vector3("slice point", self.point)
            normal = _unit_normal("slice normal", self.normal)
            object.__setattr__(self, "point", point)
            object.__setattr__(self, "normal", normal)
        else:
            name, position = self.along
            _validate.choice("slice axis", name, AXES)
            position = _validate.real("slice position", position, low=0.0, high=1.0)
            object.__setattr__(self, "along", (name, position))

    @classmethod
    def axis(cls, name: str, position: float = 0.5, mode: str = "volume") -> Slice:
        """The plane perpendicular to axis ``name`` ("x", "y" or "z") at ``position``, a
        fraction of the box along that axis in [0, 1]; its normal is the axis."""
        return cls(mode=mode, along=(name, position))

    def plane(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World ``(point, unit normal)`` of the slice in the box ``[lo, hi]`` (world)."""
        if self.along is None:
            return np.asarray(self.point), np.asarray(self.normal)
        name, position = self.along
        k = AXES.index(name)
        normal = np.zeros(3)
        normal[k] = 1.0
        point = 0.5 * (lo + hi)
        point[k] = lo[k] + position * (hi[k] - lo[k])
        return point, normal


def _unit_normal(name: str, value) -> np.ndarray:
    n = _validate.vector3(name, value)
    top = float(np.max(np.abs(n)))
    if top == 0.0:
        raise ValueError(f"{name} must be a non-zero vector; got [0, 0, 0]")
    n = n / top
    return n / np.linalg.norm(n)


@dataclass(frozen=True, eq=False)
class Slices:
    """The resolved slices of a render: the user's and the clipping planes' caps.

    Attributes
    ----------
    planes : ndarray (k, 2, 3)
        World ``(point, unit normal)`` of each slice.
    modes : tuple of str
        ``"volume"`` or ``"surface"`` per slice.
    caps : tuple of bool
        Whether each slice is a clipping plane's cap: one-sided, met only by rays entering the
        kept region through it (its normal points into the removed half-space).
    only : bool
        The standalone slice image: the rays take no volume sample (internal).
    """

    planes: np.ndarray
    modes: tuple[str, ...] = ()
    caps: tuple[bool, ...] = ()
    only: bool = False

    def __len__(self) -> int:
        return len(self.modes)

    @property
    def surface(self) -> bool:
        """Whether some slice is in ``"surface"`` mode (the projection is compiled in)."""
        return "surface" in self.modes


NO_SLICES = Slices(np.zeros((0, 2, 3)))


def _item(k: int, item) -> Slice:
    """One entry of ``slices=``: a Slice, a (point, normal) pair or a dict."""
    if isinstance(item, Slice):
        return item
    if isinstance(item, dict):
        keys = set(item)
        if keys <= {"axis", "position", "mode"} and "axis" in keys:
            return Slice.axis(item["axis"], item.get("position", 0.5), item.get("mode", "volume"))
        if keys <= {"point", "normal", "mode"} and {"point", "normal"} <= keys:
            return Slice(item["point"], item["normal"], item.get("mode", "volume"))
    elif not isinstance(item, (str, bytes)):
        try:
            point, normal = item
        except (TypeError, ValueError):
            pass
        else:
            return Slice(point, normal)
    raise ValueError(
        f"slices[{k}] must be a lic3d.Slice, a (point, normal) pair or a dict with 'axis' and "
        f"'position' (or 'point' and 'normal'), and optionally 'mode'; got {_validate._show(item)}"
    )


def resolve_slices(
    field, slices=None, clipping=None, clip_caps: bool = False, cap_mode: str = "volume"
) -> Slices:
    """Validate ``slices=``, ``clip_caps=`` and ``cap_mode=`` of a render (see
    :mod:`lic3d.slices`) and resolve them in ``field``'s box, the caps after the slices.

    Parameters
    ----------
    field : VectorField
    slices : list, optional
        At most :data:`MAX_SLICES` entries, each a :class:`Slice`, a ``(point, normal)`` pair
        (world units, mode "volume") or a dict ``{"axis": "z", "position": 0.5, "mode": ...}``
        (position a fraction of the box) or ``{"point": ..., "normal": ..., "mode": ...}``.
    clipping : lic3d.clipping.Clipping, optional
        The resolved clipping, whose planes get caps with ``clip_caps``.
    clip_caps : bool, default False
    cap_mode : {"volume", "surface"}, default "volume"
    """
    if not isinstance(clip_caps, bool):
        raise ValueError(f"clip_caps must be True or False; got {_validate._show(clip_caps)}")
    _validate.choice("cap_mode", cap_mode, SLICE_MODES)
    items: list[Slice] = []
    if slices is not None:
        if isinstance(slices, (Slice, dict, str, bytes)):
            raise ValueError(
                f"slices must be a list of slices (lic3d.Slice, (point, normal) or dict); got "
                f"{_validate._show(slices)}: wrap a single slice in a list"
            )
        try:
            given = list(slices)
        except TypeError:
            raise ValueError(
                f"slices must be a list of slices (lic3d.Slice, (point, normal) or dict); got "
                f"{_validate._show(slices)}"
            ) from None
        if len(given) > MAX_SLICES:
            raise ValueError(f"slices takes at most {MAX_SLICES} slices; got {len(given)}")
        items = [_item(k, item) for k, item in enumerate(given)]
    lo, hi = field.origin, field.origin + field.extent
    planes, modes, caps = [], [], []
    for item in items:
        point, normal = item.plane(lo, hi)
        planes.append((point, normal))
        modes.append(item.mode)
        caps.append(False)
    if clip_caps and clipping is not None:
        for point, normal in [*clipping.planes, *box_faces(clipping.box, lo, hi)]:
            planes.append((point, normal))
            modes.append(cap_mode)
            caps.append(True)
    if not planes:
        return NO_SLICES
    return Slices(np.array(planes, dtype=np.float64).reshape(-1, 2, 3), tuple(modes), tuple(caps))


def box_faces(box, lo: np.ndarray, hi: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The faces of a clip box (world ``(lo, hi)`` or None) that cut the domain ``[lo, hi]``,
    as ``(point, normal)`` with the normal pointing out of the box (into what the box
    removes, as a clipping plane's): the caps of ``clip_caps`` for a clip box. A face on or
    beyond the domain's own face cuts nothing and gets no cap."""
    faces: list[tuple[np.ndarray, np.ndarray]] = []
    if box is None:
        return faces
    for k in range(3):
        for value, side, inside in (
            (box[0][k], -1.0, box[0][k] > lo[k]),
            (box[1][k], 1.0, box[1][k] < hi[k]),
        ):
            if inside:
                point = np.zeros(3)
                point[k] = value
                normal = np.zeros(3)
                normal[k] = side
                faces.append((point, normal))
    return faces


def local_planes(slices: Slices, origin: np.ndarray, unit: float) -> np.ndarray:
    """The slices in box-local units, (k, 4): the unit normal and ``n . p_local`` (a cap gets
    exactly the values of its clipping plane, :func:`lic3d.derived._local_planes`)."""
    if len(slices) == 0:
        return np.zeros((0, 4))
    normals = slices.planes[:, 1]
    points = (slices.planes[:, 0] - origin) / unit
    return np.column_stack([normals, np.sum(normals * points, axis=1)])


def local_info(slices: Slices) -> np.ndarray:
    """Per slice ``(surface, cap)`` as 0/1 floats, (k, 2) (the shader's ``u_slice_info``)."""
    return np.array(
        [(float(m == "surface"), float(c)) for m, c in zip(slices.modes, slices.caps, strict=True)]
    ).reshape(-1, 2)


def hits(planes: np.ndarray, info: np.ndarray, q, d, t0, t1) -> tuple[np.ndarray, np.ndarray]:
    """The nearest slice each ray ``q + t d`` meets in its kept interval ``[t0, t1]`` (local):
    ``(t_hit, k)``, ``k = -1`` where none (``slice_hits`` of shaders/ray.glsl).

    Slice ``(n, c)`` lies at ``t = (c - n . q) / (n . d)`` (the formula of the clipping
    planes); it counts where ``t0 - tol <= t <= t1 + tol``, ``tol = SLICE_TOLERANCE (1 +
    |t0|)``, on a ray that meets the kept box (``t0 <= t1``); a cap only where ``n . d < 0``.
    """
    m = len(t0)
    best = np.full(m, np.inf)
    index = np.full(m, -1, dtype=np.int64)
    tol = SLICE_TOLERANCE * (1.0 + np.abs(t0))
    for k, plane in enumerate(planes):
        dn = d @ plane[:3]
        c = plane[3] - q @ plane[:3]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = c / dn
        ok = (dn != 0.0) & (t0 <= t1) & (t >= t0 - tol) & (t <= t1 + tol) & (t < best)
        if info[k, 1] > 0.0:
            ok &= dn < 0.0
        best = np.where(ok, t, best)
        index = np.where(ok, k, index)
    return best, index


# -- the standalone slice -----------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SliceView:
    """The standalone slice image of one plane: its plane, the rectangle shown and the
    orthographic camera that looks along ``-normal`` at it.

    Attributes
    ----------
    point, normal : ndarray (3,)
        The plane (world; unit normal).
    mode : str
    size : (int, int)
        Image ``(width, height)``, pixels.
    center : ndarray (3,)
        Centre of the rectangle (on the plane), world.
    right, up : ndarray (3,)
        The image's unit axes ``u`` (left to right) and ``v`` (bottom to top) in the plane.
    half : (float, float)
        Half width and half height of the rectangle shown, world units (square pixels).
    camera : Camera
    """

    point: np.ndarray
    normal: np.ndarray
    mode: str
    size: tuple[int, int]
    center: np.ndarray
    right: np.ndarray
    up: np.ndarray
    half: tuple[float, float]
    camera: Camera = dataclass_field(repr=False)


def _view_up(normal: np.ndarray) -> np.ndarray:
    """The image's up direction for a plane of ``normal``: z, or y for planes facing z (a z
    slice shows x to the right and y up; an x slice y and z; a y slice -x and z)."""
    return np.array([0.0, 1.0, 0.0]) if abs(normal[2]) > 0.9 else np.array([0.0, 0.0, 1.0])


def _cross_section(point, normal, lo, hi) -> np.ndarray:
    """Points where the plane cuts the box edges (and box corners on it), (m, 3)."""
    corners = np.array([[(hi if (k >> a) & 1 else lo)[a] for a in range(3)] for k in range(8)])
    side = (corners - point) @ normal
    out = [corners[k] for k in range(8) if side[k] == 0.0]
    for a in range(8):
        for b in range(a + 1, 8):
            if bin(a ^ b).count("1") != 1:
                continue  # not an edge
            if side[a] * side[b] < 0.0:
                f = side[a] / (side[a] - side[b])
                out.append(corners[a] + f * (corners[b] - corners[a]))
    return np.array(out).reshape(-1, 3)


def slice_view(
    field,
    *,
    origin=None,
    normal=None,
    axis=None,
    position=None,
    size=None,
    extent=None,
    mode: str = "volume",
) -> SliceView:
    """Resolve the plane, rectangle, pixel size and camera of a standalone slice (the keywords
    of :func:`slice`)."""
    _validate.choice("mode", mode, SLICE_MODES)
    lo = np.asarray(field.origin, dtype=np.float64)
    hi = lo + field.extent
    if axis is not None:
        _validate.choice("axis", axis, AXES)
        if position is not None:
            position = _validate.real("position", position, low=0.0, high=1.0)
        if origin is not None or normal is not None:
            raise ValueError(
                f"give either axis (with position) or origin and normal, not both; got axis="
                f"{axis!r} and origin={_validate._show(origin)}, normal={_validate._show(normal)}"
            )
        point, n = Slice.axis(axis, 0.5 if position is None else position).plane(lo, hi)
        point = np.array(point, dtype=np.float64)
    else:
        if position is not None:
            raise ValueError(
                f"position is the fraction of the box along axis=; got position={position!r} "
                "without axis: pass axis='x', 'y' or 'z' too, or origin and normal"
            )
        if normal is None:
            raise ValueError(
                "a slice needs axis= (with position=) or normal= (with origin=); got neither"
            )
        n = _unit_normal("normal", normal)
        point = 0.5 * (lo + hi) if origin is None else _validate.vector3("origin", origin)
    up = _view_up(n)
    right = np.cross(-n, up)
    right /= np.linalg.norm(right)
    up = np.cross(right, -n)
    section = _cross_section(point, n, lo, hi)
    if len(section) == 0:
        raise ValueError(
            f"the slice plane (point {np.round(point, 6).tolist()}, normal "
            f"{np.round(n, 6).tolist()}) misses the field's box {lo.tolist()} to {hi.tolist()}"
        )
    u, v = (section - point) @ right, (section - point) @ up
    umid, vmid = 0.5 * (u.min() + u.max()), 0.5 * (v.min() + v.max())
    center = point + umid * right + vmid * up
    if extent is None:
        ew, eh = float(u.max() - u.min()), float(v.max() - v.min())
        diag = _validate.norm(field.extent)
        ew, eh = max(ew, 1e-9 * diag), max(eh, 1e-9 * diag)  # a plane through an edge
    else:
        try:
            ew, eh = extent
        except (TypeError, ValueError):
            raise ValueError(
                f"extent must be (width, height) in world units; got {_validate._show(extent)}"
            ) from None
        ew, eh = _validate.positive("extent[0]", ew), _validate.positive("extent[1]", eh)
    if size is None or (isinstance(size, numbers.Integral) and not isinstance(size, bool)):
        side = DEFAULT_SLICE_SIDE if size is None else _validate.integer("size", size, low=1)
        big = max(ew, eh)
        width = max(1, round(side * ew / big))
        height = max(1, round(side * eh / big))
    else:
        width, height = _validate.size2("size", size)
    # square pixels: the whole rectangle in view, centred
    half_h = 0.5 * max(eh, ew * height / width)
    half_w = half_h * width / height
    distance = max(2.0 * _validate.norm(field.extent), 1e-300)
    camera = Camera(
        center + distance * n, center, view_up=up, projection="orthographic", parallel_scale=half_h
    )
    return SliceView(
        point=point,
        normal=n,
        mode=mode,
        size=(int(width), int(height)),
        center=center,
        right=right,
        up=up,
        half=(half_w, half_h),
        camera=camera,
    )


#: The render keywords of a standalone slice besides its placement (:meth:`lic3d.Renderer.slice`).
SLICE_KEYWORDS = frozenset(
    "transfer colormap color_by color_range color_mode color_weight importance background "
    "counters contrast contrast_limits contrast_tiles contrast_clip".split()
)


def slice_options(field, view: SliceView, options: dict):
    """The resolved render options of the standalone slice ``view`` (GPU and reference):
    its camera, its plane as the only slice, no volume samples, the given render and LIC
    ``options`` (:data:`SLICE_KEYWORDS` and the LIC keywords)."""
    import dataclasses

    from .options import resolve_render

    plane = Slice(view.point, view.normal, view.mode)
    opts = resolve_render(
        field, camera=view.camera, slices=[plane], jitter=False, culling="none", **options
    )
    return dataclasses.replace(opts, slices=dataclasses.replace(opts.slices, only=True))


def pixel_points(field, **keywords) -> np.ndarray:
    """World points of the pixel centres of a standalone slice (the keywords of :func:`slice`
    that place it: ``origin``, ``normal``, ``axis``, ``position``, ``size``, ``extent``),
    shape (H, W, 3), row 0 at the top (as ``Frame.rgba``). Points outside the box are
    included; the image is transparent there."""
    view = slice_view(field, **keywords)
    q, _, _ = view.camera.rays(*view.size)
    return q[::-1].copy()


def slice(field, **options):
    """The 2D LIC image of one plane through ``field`` with a temporary
    :class:`~lic3d.Renderer` (see :meth:`lic3d.Renderer.slice` for the keywords).

    Returns
    -------
    Frame
    """
    from .renderer import Renderer

    place = {k: options[k] for k in PLACE_KEYWORDS if k in options}
    view = slice_view(field, **place)
    with Renderer(size=view.size) as renderer:
        return renderer.slice(field, **options)


__all__ = [
    "MAX_SLICES",
    "NO_SLICES",
    "SLICE_MODES",
    "Slice",
    "SliceView",
    "Slices",
    "hits",
    "local_planes",
    "pixel_points",
    "resolve_slices",
    "slice",
    "slice_view",
]


def samples_before(schedule, t0, u, t, ray=None) -> np.ndarray:
    """How many samples of each ray lie before distance ``t`` (local): the index of the first
    sample at or past ``t``, biased low by ``SKIP_BIAS`` of a step (``first_sample_at`` of
    shaders/ray.glsl), at least 0. ``schedule`` a :class:`lic3d.derived.RaySchedule`, ``ray``
    its :meth:`~lic3d.derived.RaySchedule.along` (None for the constant step)."""
    from .derived import SKIP_BIAS

    x = schedule.index(t, t0, ray)
    with np.errstate(invalid="ignore"):
        n = np.ceil(x - u - SKIP_BIAS)
    return np.maximum(np.nan_to_num(n, nan=0.0, posinf=0.0, neginf=0.0), 0).astype(np.int64)
