"""The slab stack of ``method="slicing"``: view-aligned slices through the box, front to back
(``docs/math.md`` section 14).

A local point ``p`` has the depth ``w(p) = (p - focal) . forward`` (the focal plane at
``w = 0``, the eye at ``w = -eye_distance``, for both projections). The box's depths run from
``w0`` (its nearest corner, or the eye's depth where the eye is nearer) to ``w1`` (its farthest
corner); the samples of the slicing renderer lie at the depths of the view's
:class:`~lic3d.derived.RaySchedule` along ``forward`` from ``w0``, ``w_k = schedule.t(w0, u, k,
axis)`` (``u`` the pixel's jitter), one per slab: slab ``k`` spans ``[w(k, 0), w(k + 1, 0)]``.
A pixel's ray ``q + t d`` (:meth:`lic3d.derived.LocalView.rays`) reaches depth ``w`` at ``t = w /
cos``, ``cos = d . forward`` (1 for the orthographic projection).

:class:`SlabStack` holds the stack and what the GPU pass needs of it: the pixels' samples
(:meth:`SlabStack.samples`, also the reference's), the proxy polygons that cover each slab's
projection (:meth:`SlabStack.polygons`) and the uniforms of the axis schedule
(:meth:`SlabStack.axis_uniforms`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .derived import LocalView, RaySchedule, RayShape

#: Perspective: the slab polytopes are cut at ``w >= -eye_distance + NEAR_FRACTION
#: (eye_distance + |box diagonal|)`` before projecting, so that nothing projects from the eye's
#: depth or behind it.
NEAR_FRACTION = 1e-7
#: Stand-in for infinity in the float32 uniforms of :meth:`SlabStack.axis_uniforms`.
UNIFORM_INF = 1e30

#: The 8 corners of a box as (x, y, z) bits and its 12 edges as pairs of corner indices.
_CORNER_BITS = np.array([[(c >> 0) & 1, (c >> 1) & 1, (c >> 2) & 1] for c in range(8)])
_EDGES = np.array([(a, a | (1 << b)) for a in range(8) for b in range(3) if not a & (1 << b)])


class SlabSamples(NamedTuple):
    """Sample ``k`` of a batch of pixel rays (:meth:`SlabStack.samples`), each shape (M,)."""

    t: np.ndarray  #: ray distance ``w_k / cos`` (local)
    s: np.ndarray  #: footprint ratio (1 for fixed noise)
    ratio: np.ndarray  #: step ratio ``min(s, cap)``
    exponent: np.ndarray  #: opacity exponent ``schedule.exponent ratio / cos``
    valid: np.ndarray  #: bool, ``t0 <= t <= t1`` (the opaque slices' cut is the caller's)


@dataclass(frozen=True, eq=False)
class SlabStack:
    """The slabs of a view (``docs/math.md`` section 14), built by :meth:`of`.

    Attributes
    ----------
    w0, w1 : float
        Nearest and farthest depth of the box (local units): ``w0 = max(min over the corners
        of w, -eye_distance)``, ``w1`` the largest corner depth.
    count : int
        K, the number of slabs: the samples with ``u = 0`` in ``[w0, w1]`` (at most
        ``schedule.max_samples``); 0 for an empty box or one behind the eye.
    axis : RayShape or None
        The schedule of the ray along ``forward`` from ``w0`` to ``w1`` with its eye at
        ``-eye_distance`` (adaptive noise; length-1 arrays), None for fixed noise.
    schedule : RaySchedule
        The view's schedule.
    forward : ndarray (3,)
        The unit view direction.
    eye_distance : float
        The eye's distance from the focal plane (local).
    perspective : bool
        The projection.
    box : ndarray (2, 3)
        The box ``(lo, hi)`` (local) the slabs cut: the domain less the clip box.
    """

    w0: float
    w1: float
    count: int
    axis: RayShape | None
    schedule: RaySchedule
    forward: np.ndarray
    eye_distance: float
    perspective: bool
    box: np.ndarray

    @classmethod
    def of(cls, view: LocalView) -> SlabStack:
        """The slab stack of a :class:`~lic3d.derived.LocalView`."""
        box = np.stack([np.zeros(3), view.extent]) if view.box is None else np.array(view.box)
        forward = np.asarray(view.forward, dtype=np.float64)
        depths = (_corners(box) - view.focal) @ forward
        w0 = max(float(depths.min()), -float(view.eye_distance))
        w1 = float(depths.max())
        schedule = view.schedule
        eye = np.array([-float(view.eye_distance)])
        axis = schedule.along(forward[None], eye, np.array([w0]), np.array([w1]))
        if np.any(box[0] >= box[1]):
            count = 0
        else:
            count = int(schedule.count(np.array([w0]), np.array([w1]), 0.0, axis)[0])
        return cls(
            w0=w0,
            w1=w1,
            count=count,
            axis=axis,
            schedule=schedule,
            forward=forward,
            eye_distance=float(view.eye_distance),
            perspective=bool(view.perspective),
            box=box,
        )

    def depth(self, k, u) -> np.ndarray:
        """Depth ``w`` (local) of sample ``k`` with jitter ``u`` (elementwise, broadcast):
        ``schedule.t(w0, u, k, axis)``."""
        return self.schedule.t(self.w0, u, k, self.axis)

    def bounds(self) -> np.ndarray:
        """Depths of the slab boundaries ``w(k, 0)``, k = 0 .. K: float64 (K + 1,)."""
        k = np.arange(self.count + 1, dtype=np.float64)
        return np.asarray(self.depth(k, 0.0), dtype=np.float64).reshape(-1)

    def cosines(self, d: np.ndarray) -> np.ndarray:
        """``d . forward`` of ray directions ``d`` (M, 3); exactly 1 for the orthographic
        projection (its rays are ``forward``)."""
        if not self.perspective:
            return np.ones(len(d))
        return d @ self.forward

    def samples(self, q, d, t0, t1, u, k: int) -> SlabSamples:
        """Sample ``k`` of the pixel rays ``q + t d`` (M, 3) that the box keeps in ``[t0, t1]``
        (:meth:`~lic3d.derived.LocalView.interval`), with jitters ``u`` (M,): its ray distance
        ``t = w_k / cos``, footprint ratio ``s(w_k)``, step ratio ``min(s, cap)`` (the axis cap,
        one for every pixel), opacity exponent ``schedule.exponent ratio / cos`` (the ray's
        length between two slices is the depth step over cos) and ``valid = t0 <= t <= t1``."""
        cos = self.cosines(np.asarray(d, dtype=np.float64))
        w = self.depth(k, np.asarray(u, dtype=np.float64))
        t = w / cos
        s = self.schedule.s(w, self.axis)
        ratio = self.schedule.step_ratio(w, self.axis)
        exponent = self.schedule.exponent * ratio / cos
        valid = (t0 <= t) & (t <= t1)
        return SlabSamples(t, s, ratio, exponent, valid)

    def axis_uniforms(self) -> dict[str, float]:
        """The axis schedule as the shader's uniforms (python floats; infinities as
        ``UNIFORM_INF``): ``w0, w1`` and the :class:`~lic3d.derived.RayShape` fields ``step, a,
        kb, t_s, tau_s, cap, kc, t_c, t_eye``. Fixed noise: ``step = schedule.step``, ``a = 0``,
        ``kb = kc = UNIFORM_INF``, ``cap = tau_s = 1``, ``t_s = t_c = w0``, ``t_eye =
        -eye_distance``; the depth of sample ``k`` is then ``w0 + (k + u) step``."""
        out = {"w0": self.w0, "w1": self.w1}
        if self.axis is None:
            out.update(
                step=self.schedule.step,
                a=0.0,
                kb=UNIFORM_INF,
                t_s=self.w0,
                tau_s=1.0,
                cap=1.0,
                kc=UNIFORM_INF,
                t_c=self.w0,
                t_eye=-self.eye_distance,
            )
        else:
            for name in ("step", "a", "kb", "t_s", "tau_s", "cap", "kc", "t_c", "t_eye"):
                out[name] = float(np.asarray(getattr(self.axis, name)).reshape(-1)[0])
        return {k: float(np.clip(v, -UNIFORM_INF, UNIFORM_INF)) for k, v in out.items()}

    def polygons(
        self, view: LocalView, width: int, height: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The proxy polygons of the slabs for an image of ``width`` x ``height`` pixels.

        For each slab ``k`` a triangle list in NDC (pixel ``(i, j)`` centred at ``((i + 0.5) /
        W * 2 - 1, (j + 0.5) / H * 2 - 1)``) that covers the projection of ``box ∩ {w(k, 0) <=
        w <= w(k + 1, 0)}`` (perspective: also ``w >= -eye_distance + NEAR_FRACTION
        (eye_distance + |diagonal|)``): the convex hull of the projected vertices of that
        polytope (its corners in the slab, the box edges cut by its two planes), dilated by the
        half-pixel box ``[-1 / W, 1 / W] x [-1 / H, 1 / H]`` (Minkowski sum), clipped to
        ``[-1, 1]^2`` and cut into a triangle fan.

        Parameters
        ----------
        view : LocalView
            The view the stack was built of (its camera projects the polytopes).
        width, height : int
            Image size, pixels.

        Returns
        -------
        vertices : ndarray (N, 2) float32
            NDC positions; slab ``k``'s triangles are ``vertices[first[k] : first[k] +
            count[k]]``.
        first, count : ndarray (K,) int64
            ``count[k]`` is a multiple of 3, 0 for a slab off screen.
        """
        n_slabs = self.count
        if n_slabs == 0:
            return np.zeros((0, 2), np.float32), np.zeros(0, np.int64), np.zeros(0, np.int64)
        bounds = self.bounds()
        lo_w, hi_w = bounds[:-1].copy(), bounds[1:]
        if self.perspective:
            diagonal = float(np.linalg.norm(self.box[1] - self.box[0]))
            near = -self.eye_distance + NEAR_FRACTION * (self.eye_distance + diagonal)
            lo_w = np.maximum(lo_w, near)
        points, mask = _slab_vertices(self.box, view.focal, self.forward, lo_w, hi_w)
        ndc = _project(view, points, self.perspective)
        ndc[~mask] = np.inf
        hull, n_hull = _hulls(ndc, mask.sum(axis=1))
        with np.errstate(invalid="ignore"):  # the empty slabs' hulls are inf (counted 0)
            poly, n_poly = _dilate(hull, n_hull, 1.0 / width, 1.0 / height)
            for axis, sign in ((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)):
                poly, n_poly = _clip(poly, n_poly, axis, sign)
            return _fans(*_simplify(poly, n_poly))


def _corners(box: np.ndarray) -> np.ndarray:
    """The 8 corners (8, 3) of ``box`` = (lo, hi), corner c at bits (x, y, z) of c."""
    return np.where(_CORNER_BITS == 1, box[1], box[0])


def _slab_vertices(box, focal, forward, lo_w, hi_w) -> tuple[np.ndarray, np.ndarray]:
    """Candidate vertices of ``box ∩ {lo_w <= w <= hi_w}`` per slab: (K, 32, 3) points and
    their (K, 32) mask: the 8 corners inside the slab and the 12 edges' crossings of each of
    its two planes."""
    corners = _corners(box)
    wc = (corners - focal) @ forward
    n = len(lo_w)
    nonempty = (lo_w <= hi_w)[:, None]
    inside = (wc >= lo_w[:, None]) & (wc <= hi_w[:, None]) & nonempty  # (K, 8)
    a, b = corners[_EDGES[:, 0]], corners[_EDGES[:, 1]]  # (12, 3)
    wa, wb = wc[_EDGES[:, 0]], wc[_EDGES[:, 1]]
    dw = wb - wa
    crossing, mask = [], [inside]
    for level in (lo_w, hi_w):
        with np.errstate(divide="ignore", invalid="ignore"):
            f = (level[:, None] - wa) / dw  # (K, 12)
        ok = (dw != 0.0) & (f >= 0.0) & (f <= 1.0) & nonempty
        f = np.where(ok, f, 0.0)
        crossing.append(a + f[..., None] * (b - a))
        mask.append(ok)
    points = np.concatenate([np.broadcast_to(corners, (n, 8, 3)), *crossing], axis=1)
    return points, np.concatenate(mask, axis=1)


def _project(view: LocalView, p: np.ndarray, perspective: bool) -> np.ndarray:
    """NDC (..., 2) of local points p (..., 3) (the inverse of the pixel rays)."""
    hr, hu = np.asarray(view.half_right), np.asarray(view.half_up)
    r_len, u_len = float(np.linalg.norm(hr)), float(np.linalg.norm(hu))
    right, up = hr / r_len, hu / u_len
    if not perspective:
        rel = p - view.focal
        return np.stack([rel @ right / r_len, rel @ up / u_len], axis=-1)
    forward = np.asarray(view.forward, dtype=np.float64)
    rel = p - (view.focal - view.eye_distance * forward)
    with np.errstate(divide="ignore", invalid="ignore"):  # points at the eye's depth: masked
        scale = view.eye_distance / (rel @ forward)
        return np.stack([(rel @ right) * scale / r_len, (rel @ up) * scale / u_len], axis=-1)


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z of ``(a - o) x (b - o)`` for (..., 2) arrays."""
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (
        b[..., 0] - o[..., 0]
    )


def _hulls(points: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Convex hulls (Andrew's monotone chain, all slabs at once) of ``points`` (K, P, 2), of
    which ``n`` (K,) per slab are finite and the others inf (sorted last). Returns
    the hulls' vertices counter-clockwise (K, H, 2) and their counts (K,) (1 for a single
    point, 0 for none)."""
    n_slabs = len(points)
    order = np.lexsort((points[..., 1], points[..., 0]), axis=-1)
    width = max(int(n.max(initial=0)), 1)
    pts = np.take_along_axis(points, order[..., None], axis=1)[:, :width]
    rows = np.arange(n_slabs)

    def chain(columns) -> tuple[np.ndarray, np.ndarray]:
        stack = np.zeros((n_slabs, width + 1), np.int64)
        top = np.zeros(n_slabs, np.int64)
        for i in columns:
            active = i < n
            if not active.any():
                continue
            p = pts[:, i]
            while True:
                can = active & (top >= 2)
                if not can.any():
                    break
                a = pts[rows, stack[rows, np.maximum(top - 2, 0)]]
                b = pts[rows, stack[rows, np.maximum(top - 1, 0)]]
                with np.errstate(invalid="ignore"):  # inf points of the inactive slabs
                    pop = can & (_cross(a, b, p) <= 0.0)
                if not pop.any():
                    break
                top = top - pop
            stack[active, top[active]] = i
            top = top + active
        return stack, top

    lower, n_lower = chain(range(width))
    upper, n_upper = chain(range(width - 1, -1, -1))
    n_lower, n_upper = np.maximum(n_lower - 1, 0), np.maximum(n_upper - 1, 0)
    count = n_lower + n_upper
    count = np.where(n == 1, 1, count)
    size = max(int(count.max(initial=0)), 1)
    j = np.arange(size)[None, :]
    from_lower = j < n_lower[:, None]
    index = np.where(
        from_lower,
        np.take_along_axis(lower, np.minimum(j, width), axis=1),
        np.take_along_axis(upper, np.clip(j - n_lower[:, None], 0, width), axis=1),
    )
    index = np.where(j < count[:, None], index, 0)
    return np.take_along_axis(pts, index[..., None], axis=1), count


def _dilate(hull, n, hx: float, hy: float) -> tuple[np.ndarray, np.ndarray]:
    """Minkowski sums of convex CCW polygons (K, H, 2) (``n`` vertices each) with the box
    ``[-hx, hx] x [-hy, hy]``: the edges of both merged by angle from the bottom-left vertex.
    Returns (K, H + 4, 2) and the counts (0 where ``n`` is 0)."""
    n_slabs, size = hull.shape[:2]
    j = np.arange(size)[None, :]
    valid = j < n[:, None]
    nxt = np.where(j + 1 < n[:, None], j + 1, 0)
    edges = np.take_along_axis(hull, nxt[..., None], axis=1) - hull
    used = valid & ((edges[..., 0] != 0.0) | (edges[..., 1] != 0.0))
    edges = np.where(used[..., None], edges, 0.0)
    angle = np.where(used, np.mod(np.arctan2(edges[..., 1], edges[..., 0]), 2.0 * np.pi), np.inf)
    # the lowest vertex (then the leftmost): its outgoing edge has the least angle, but the
    # rounded angles of nearly collinear edges (a face whose plane holds the eye) may not say so
    y_low = np.where(valid, hull[..., 1], np.inf).min(axis=1, keepdims=True)
    start = np.argmin(np.where(valid & (hull[..., 1] == y_low), hull[..., 0], np.inf), axis=1)
    origin = hull[np.arange(n_slabs), start] + np.array([-hx, -hy])
    box = np.array([[2.0 * hx, 0.0], [0.0, 2.0 * hy], [-2.0 * hx, 0.0], [0.0, -2.0 * hy]])
    box_angle = np.array([0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi])
    all_edges = np.concatenate([np.broadcast_to(box, (n_slabs, 4, 2)), edges], axis=1)
    all_angle = np.concatenate([np.broadcast_to(box_angle, (n_slabs, 4)), angle], axis=1)
    order = np.argsort(all_angle, axis=1, kind="stable")
    steps = np.take_along_axis(all_edges, order[..., None], axis=1)
    vertices = origin[:, None, :] + np.concatenate(
        [np.zeros((n_slabs, 1, 2)), np.cumsum(steps[:, :-1], axis=1)], axis=1
    )
    count = np.where(n > 0, used.sum(axis=1) + 4, 0)
    return vertices, count


def _clip(poly, n, axis: int, sign: float) -> tuple[np.ndarray, np.ndarray]:
    """Convex polygons (K, C, 2) (``n`` vertices each, in order) clipped to ``sign x_axis <=
    1`` (Sutherland-Hodgman, all at once). Returns the clipped polygons and counts."""
    n_slabs, size = poly.shape[:2]
    j = np.arange(size)[None, :]
    valid = j < n[:, None]
    nxt = np.where(j + 1 < n[:, None], j + 1, 0)
    after = np.take_along_axis(poly, nxt[..., None], axis=1)
    g, g_next = sign * poly[..., axis] - 1.0, sign * after[..., axis] - 1.0
    keep = valid & (g <= 0.0)
    cut = valid & (((g < 0.0) & (g_next > 0.0)) | ((g > 0.0) & (g_next < 0.0)))
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(cut, g / (g - g_next), 0.0)
    point = poly + f[..., None] * (after - poly)
    if axis == 0:  # exactly on the line
        point[..., 0] = np.where(cut, sign, point[..., 0])
    else:
        point[..., 1] = np.where(cut, sign, point[..., 1])
    out = np.stack([poly, point], axis=2).reshape(n_slabs, 2 * size, 2)
    return _compact(out, np.stack([keep, cut], axis=2).reshape(n_slabs, 2 * size))


def _compact(points, mask) -> tuple[np.ndarray, np.ndarray]:
    """The entries of ``points`` (K, C, 2) where ``mask`` (K, C), moved to the front in order;
    and their counts."""
    order = np.argsort(~mask, axis=1, kind="stable")
    count = mask.sum(axis=1)
    width = max(int(count.max(initial=0)), 1)
    return np.take_along_axis(points, order[:, :width, None], axis=1), count


def _simplify(poly, n) -> tuple[np.ndarray, np.ndarray]:
    """Convex polygons (K, C, 2) without repeated vertices and without vertices on a straight
    edge (exactly: the half-pixel box's edges merged with the hull's parallel ones, the points
    the clip put on the square's sides)."""
    size = poly.shape[1]
    j = np.arange(size)[None, :]
    valid = j < n[:, None]
    last = np.maximum(n - 1, 0)[:, None]
    prev = np.take_along_axis(poly, np.where(j > 0, j - 1, last)[..., None], axis=1)
    keep = valid & np.any(poly != prev, axis=2)
    keep[:, 0] |= n > 0  # a polygon of one repeated point keeps it
    poly, n = _compact(poly, keep)
    size = poly.shape[1]
    j = np.arange(size)[None, :]
    valid = j < n[:, None]
    last = np.maximum(n - 1, 0)[:, None]
    prev = np.take_along_axis(poly, np.where(j > 0, j - 1, last)[..., None], axis=1)
    nxt = np.take_along_axis(poly, np.where(j + 1 < n[:, None], j + 1, 0)[..., None], axis=1)
    keep = valid & (_cross(prev, poly, nxt) != 0.0)
    return _compact(poly, keep)


def _fans(poly, n) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangle fans of convex polygons (K, C, 2): ``(vertices float32, first, count)``."""
    n_slabs, size = poly.shape[:2]
    triangles = max(size - 2, 0)
    count = np.where(n >= 3, 3 * (n - 2), 0).astype(np.int64)
    first = (np.cumsum(count) - count).astype(np.int64)
    if triangles == 0:
        return np.zeros((0, 2), np.float32), first, count
    i = np.arange(1, triangles + 1)
    fan = np.stack(
        [
            np.broadcast_to(poly[:, :1], (n_slabs, triangles, 2)),
            poly[:, i],
            poly[:, np.minimum(i + 1, size - 1)],
        ],
        axis=2,
    )  # (K, T, 3, 2)
    keep = i[None, :] <= (n[:, None] - 2)
    vertices = fan[keep].reshape(-1, 2).astype(np.float32)
    return vertices, first, count
