"""Cameras, in VTK's terms: position, focal point, view up, vertical field of view.

Rays are parametrised from the *focal plane*: pixel ``(x, y)`` (pixel centres, ``ndc`` in
[-1, 1], y up) has the point ``q = focal_point + ndc_x * half_width * right + ndc_y *
half_height * up`` and the direction ``d = normalize(q - position)`` (perspective) or ``d =
forward`` (orthographic), and the ray is ``q + t d`` for ``t >= t_eye`` where ``t_eye <= 0`` is the
camera position. Starting from a point near the scene keeps float32 positions accurate even when
the camera is very far away.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from . import _validate
from ._identity import frozen_array

Projection = Literal["perspective", "orthographic"]
#: position and focal point must be more than this fraction of their magnitude apart (float64
#: resolves about 2e-16 of a coordinate; the margin keeps the view direction accurate to ~1e-4)
RESOLUTION = 1e-12


def pixel_rays(focal, half_right, half_up, forward, distance, perspective, width, height):
    """``(q, d, t_eye)`` of every pixel centre, shapes (H, W, 3), (H, W, 3), (H, W), row 0 at the
    bottom: ``q = focal + ndc_x half_right + ndc_y half_up``, ``d`` toward q from the eye (or
    ``forward``), ``t_eye`` the ray parameter of the eye. ``q - eye`` is built from the view's
    vectors, ``distance forward + ndc_x half_right + ndc_y half_up`` (as ``shaders/ray.glsl``),
    not from two positions: no cancellation for an eye close to its focal plane."""
    x = (np.arange(width) + 0.5) / width * 2.0 - 1.0
    y = (np.arange(height) + 0.5) / height * 2.0 - 1.0
    ndc_x, ndc_y = (a[..., None] for a in np.meshgrid(x, y))
    side = ndc_x * half_right + ndc_y * half_up
    q = focal + side
    if perspective:
        to_q = distance * forward + side
        length = _validate.norm(to_q, axis=-1)
        return q, to_q / length[..., None], -length
    return q, np.broadcast_to(forward, q.shape).copy(), np.full((height, width), -distance)


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole or parallel camera.

    Parameters
    ----------
    position : (3,) floats
        Eye position in world coordinates (any units: only ratios of lengths matter).
    focal_point : (3,) floats
        Point looked at; must differ from ``position`` by more than 1e-12 of their coordinates'
        magnitude (the float64 resolution, with a margin).
    view_up : (3,) floats, default (0, 0, 1)
        Up direction; only its part perpendicular to the view direction matters, so it must not
        be parallel to ``focal_point - position``.
    fov : float, default 30
        Vertical field of view in degrees, in (0, 179] (perspective only).
    projection : {"perspective", "orthographic"}
    parallel_scale : float or None
        Half the view height in world units for the orthographic projection; default
        ``distance * tan(fov / 2)`` so that switching projection keeps the focal plane's framing.

    Notes
    -----
    A camera is immutable: its arrays are read-only and its attributes frozen (use
    ``dataclasses.replace(camera, position=...)`` for a changed copy), so the basis derived from
    them can be cached.
    """

    position: np.ndarray
    focal_point: np.ndarray
    view_up: np.ndarray = (0.0, 0.0, 1.0)  # type: ignore[assignment]
    fov: float = 30.0
    projection: Projection = "perspective"
    parallel_scale: float | None = None

    def __post_init__(self) -> None:
        pos = _validate.vector3("position", self.position)
        foc = _validate.vector3("focal_point", self.focal_point)
        up = _validate.vector3("view_up", self.view_up)
        fov = _validate.real("fov", self.fov, low=0.0, high=179.0, low_open=True)
        _validate.choice("projection", self.projection, ("perspective", "orthographic"))
        view = foc - pos
        dist = _validate.norm(view)
        magnitude = float(max(np.abs(pos).max(), np.abs(foc).max()))
        if not dist > RESOLUTION * magnitude:
            if dist == 0.0:
                reason = f"both are {pos.tolist()}"
            else:
                reason = (
                    f"they are {dist:.3g} apart at coordinates of magnitude {magnitude:.3g}, "
                    f"closer than {RESOLUTION:g} of it, where float64 cannot resolve the view "
                    "direction (subtract an offset from the coordinates)"
                )
            raise ValueError(f"focal_point must differ from position; {reason}")
        forward = view / dist
        up_norm = _validate.norm(up)
        if up_norm == 0.0:
            raise ValueError("view_up must be a non-zero vector; got [0, 0, 0]")
        right = np.cross(forward, up / up_norm)
        if np.linalg.norm(right) < 1e-6:
            raise ValueError(
                f"view_up {up.tolist()} is parallel to the view direction {forward.tolist()}; "
                "choose a view_up perpendicular to focal_point - position"
            )
        right /= np.linalg.norm(right)
        true_up = np.cross(right, forward)
        scale = self.parallel_scale
        if scale is None:
            scale = dist * math.tan(math.radians(fov) / 2.0)
        else:
            scale = _validate.positive("parallel_scale", scale)
        # the derived basis must stay true to them: frozen for good (flags cannot undo it)
        pos, foc, up, forward, right, true_up = (
            frozen_array(v, copy=False) for v in (pos, foc, up, forward, right, true_up)
        )
        for name, value in (
            ("position", pos),
            ("focal_point", foc),
            ("view_up", up),
            ("fov", fov),
            ("parallel_scale", scale),
        ):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "_basis", (forward, right, true_up, dist))

    def __reduce__(self):
        # copies and unpickled cameras are rebuilt (validated, frozen) from the parameters
        params = (self.position, self.focal_point, self.view_up, self.fov, self.projection)
        return (type(self), (*params, self.parallel_scale))

    # -- derived ----------------------------------------------------------------------------
    @property
    def distance(self) -> float:
        """Distance from position to focal point, world units."""
        return self._basis[3]

    @property
    def forward(self) -> np.ndarray:
        """Unit view direction."""
        return self._basis[0].copy()

    @property
    def right(self) -> np.ndarray:
        """Unit vector to the right of the image."""
        return self._basis[1].copy()

    @property
    def up(self) -> np.ndarray:
        """Unit vector to the top of the image (``view_up`` made perpendicular)."""
        return self._basis[2].copy()

    def half_extent(self, aspect: float) -> tuple[float, float]:
        """Half width and half height of the view in the focal plane, world units."""
        if self.projection == "perspective":
            half_h = self.distance * math.tan(math.radians(self.fov) / 2.0)
        else:
            half_h = float(self.parallel_scale)
        return half_h * aspect, half_h

    def rays(self, width: int, height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rays through the pixel centres, as the renderer's shader builds them (in world units;
        the renderer builds the same in box-local units, :class:`lic3d.derived.LocalView`).

        Returns
        -------
        q : ndarray, shape (height, width, 3)
            Ray points on the focal plane; row 0 is the *bottom* row (OpenGL order).
        d : ndarray, shape (height, width, 3)
            Unit ray directions.
        t_eye : ndarray, shape (height, width)
            Ray parameter of the camera position (<= 0): rays start there.
        """
        half_w, half_h = self.half_extent(width / height)
        forward, right, up, dist = self._basis
        return pixel_rays(
            self.focal_point,
            right * half_w,
            up * half_h,
            forward,
            dist,
            self.projection == "perspective",
            width,
            height,
        )

    # -- constructors -------------------------------------------------------------------------
    @classmethod
    def orbit(
        cls,
        field_or_bounds,
        *,
        azimuth: float = 30.0,
        elevation: float = 20.0,
        distance: float | None = None,
        fov: float = 30.0,
        projection: Projection = "perspective",
    ) -> Camera:
        """A camera on a sphere around the centre of a field or box, looking at the centre.

        Parameters
        ----------
        field_or_bounds : VectorField or array_like, shape (2, 3)
            The field, or its box ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]``.
        azimuth : float, degrees
            Rotation about the z axis; 0 puts the camera on the -y side looking toward +y (x to
            the right, z up), 90 on the +x side.
        elevation : float, degrees, in [-90, 90]
            Angle above the xy plane. The view up follows the meridian, so +-90 (looking straight
            down or up) is well defined.
        distance : float or None
            Distance from the centre; default frames the box's bounding sphere in the vertical
            field of view with a 10% margin.
        fov, projection
            As for :class:`Camera`.
        """
        bounds = getattr(field_or_bounds, "bounds", field_or_bounds)
        b = np.asarray(bounds, dtype=np.float64)
        if b.shape != (2, 3) or not np.all(np.isfinite(b)) or np.any(b[1] < b[0]):
            raise ValueError(
                f"field_or_bounds must be a VectorField or [[xmin, ymin, zmin], [xmax, ymax, "
                f"zmax]]; got {bounds!r}"
            )
        az = math.radians(_validate.real("azimuth", azimuth))
        el = math.radians(_validate.real("elevation", elevation, low=-90.0, high=90.0))
        fov = _validate.real("fov", fov, low=0.0, high=179.0, low_open=True)
        center = b.mean(axis=0)
        radius = 0.5 * _validate.norm(b[1] - b[0])
        if radius == 0.0:
            radius = 1.0
        if distance is None:
            distance = 1.1 * radius / math.sin(math.radians(fov) / 2.0)
        distance = _validate.positive("distance", distance)
        back = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
        up = np.array([-math.sin(el) * math.sin(az), math.sin(el) * math.cos(az), math.cos(el)])
        return cls(center + distance * back, center, up, fov=fov, projection=projection)

    @staticmethod
    def sphere_positions(n: int) -> np.ndarray:
        """``n`` quasi-random directions spread evenly over the unit sphere, shape (n, 3).

        The 2D Halton sequence (bases 2 and 3, unscrambled, first point skipped) mapped by
        ``z = 1 - 2 u``, ``phi = 2 pi v``: equal areas get equal shares of points, as for the
        120 camera positions of the paper's fig. 8d. Use ``center + distance * directions`` as
        camera positions, or :meth:`orbit_angles` with :meth:`orbit`.
        """
        from scipy.stats import qmc

        n = _validate.integer("n", n, low=1, high=1_000_000)
        sampler = qmc.Halton(d=2, scramble=False)
        sampler.fast_forward(1)
        u, v = sampler.random(n).T
        z = 1.0 - 2.0 * u
        r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
        phi = 2.0 * np.pi * v
        return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])

    @staticmethod
    def orbit_angles(direction) -> tuple[float, float]:
        """``(azimuth, elevation)`` in degrees of :meth:`orbit` for a camera in ``direction``
        from the centre."""
        d = _validate.vector3("direction", direction)
        norm = _validate.norm(d)
        if norm == 0.0:
            raise ValueError("direction must be a non-zero vector; got [0, 0, 0]")
        d = d / norm
        azimuth = math.degrees(math.atan2(d[0], -d[1]))
        elevation = math.degrees(math.asin(max(-1.0, min(1.0, d[2]))))
        return azimuth, elevation

    def __repr__(self) -> str:
        return (
            f"Camera(position={np.round(self.position, 6).tolist()}, "
            f"focal_point={np.round(self.focal_point, 6).tolist()}, "
            f"view_up={np.round(self.view_up, 6).tolist()}, fov={self.fov:g}, "
            f"projection={self.projection!r})"
        )
