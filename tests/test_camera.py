"""Cameras and the rays they generate (no GL)."""

import dataclasses

import numpy as np
import pytest

import lic3d
from lic3d import Camera


def test_basis_and_centre_ray():
    cam = Camera((0, -5, 0), (0, 0, 0), (0, 0, 1))
    np.testing.assert_allclose(cam.forward, [0, 1, 0])
    np.testing.assert_allclose(cam.right, [1, 0, 0])
    np.testing.assert_allclose(cam.up, [0, 0, 1])
    q, d, t_eye = cam.rays(3, 3)
    np.testing.assert_allclose(q[1, 1], [0, 0, 0])
    np.testing.assert_allclose(d[1, 1], [0, 1, 0])
    np.testing.assert_allclose(t_eye[1, 1], -5)
    # every ray starts at the eye
    eye = q + t_eye[..., None] * d
    np.testing.assert_allclose(eye, np.broadcast_to([0, -5, 0], q.shape), atol=1e-12)


def test_field_of_view():
    cam = Camera((0, 0, 10), (0, 0, 0), (0, 1, 0), fov=90)
    q, _, _ = cam.rays(2, 2)
    # pixel centres at ndc +-0.5; the focal plane spans +-10 at 90 degrees
    np.testing.assert_allclose(np.abs(q[..., :2]), 5.0)
    assert cam.half_extent(2.0) == pytest.approx((20.0, 10.0))


def test_orthographic_rays_are_parallel():
    cam = Camera((0, 0, 10), (0, 0, 0), (0, 1, 0), projection="orthographic", parallel_scale=2)
    q, d, t_eye = cam.rays(4, 2)
    np.testing.assert_allclose(d, np.broadcast_to([0, 0, -1], d.shape))
    np.testing.assert_allclose(t_eye, -10)
    assert q[..., 1].max() == pytest.approx(1.0)  # row centres at +-0.5 of the half height 2


def test_orbit_frames_the_field():
    field = lic3d.datasets.uniform((4, 4, 4))
    cam = Camera.orbit(field, azimuth=0, elevation=0)
    np.testing.assert_allclose(cam.focal_point, [0.5, 0.5, 0.5])
    np.testing.assert_allclose(cam.forward, [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(cam.right, [1, 0, 0], atol=1e-12)
    radius = np.sqrt(3) / 2
    # the bounding sphere fits in the vertical field of view
    assert radius / cam.distance < np.sin(np.radians(cam.fov / 2))
    side = Camera.orbit(field, azimuth=90, elevation=0)
    np.testing.assert_allclose(side.forward, [-1, 0, 0], atol=1e-12)


@pytest.mark.parametrize("elevation", [90, -90])
def test_orbit_straight_down_or_up(elevation):
    cam = Camera.orbit(np.array([[0, 0, 0], [1, 1, 1]]), azimuth=0, elevation=elevation)
    np.testing.assert_allclose(cam.forward, [0, 0, -np.sign(elevation)], atol=1e-12)
    assert abs(np.dot(cam.up, cam.forward)) < 1e-12


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"view_up": (0, 1, 0)}, "view_up .* is parallel to the view direction"),
        ({"view_up": (0, 0, 0)}, "view_up must be a non-zero vector"),
        ({"focal_point": (0, -5, 0)}, "focal_point must differ from position"),
        ({"fov": 0}, "fov must be > 0"),
        ({"fov": 180}, "fov must be <= 179"),
        ({"projection": "fisheye"}, "projection must be one of 'perspective', 'orthographic'"),
        ({"position": (np.nan, 0, 0)}, "position must be finite"),
        ({"parallel_scale": -1.0}, "parallel_scale must be > 0"),
    ],
)
def test_camera_errors(kwargs, match):
    args = {"position": (0, -5, 0), "focal_point": (0, 0, 0), "view_up": (0, 0, 1)} | kwargs
    with pytest.raises(ValueError, match=match):
        Camera(**args)


def test_orbit_errors():
    with pytest.raises(ValueError, match="field_or_bounds must be a VectorField"):
        Camera.orbit([1, 2, 3])
    with pytest.raises(ValueError, match="elevation must be <= 90"):
        Camera.orbit(np.array([[0, 0, 0], [1, 1, 1]]), elevation=91)
    with pytest.raises(ValueError, match="distance must be > 0"):
        Camera.orbit(np.array([[0, 0, 0], [1, 1, 1]]), distance=0)


def test_sphere_positions_cover_the_sphere_evenly():
    d = Camera.sphere_positions(120)
    assert d.shape == (120, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    # equal-area bands and octants get nearly equal shares (a Halton set, not random clumps)
    bands = np.histogram(d[:, 2], bins=4, range=(-1, 1))[0]
    assert bands.min() >= 27 and bands.max() <= 33
    octants = np.unique((d > 0) @ [1, 2, 4], return_counts=True)[1]
    assert len(octants) == 8 and octants.min() >= 11
    np.testing.assert_array_equal(Camera.sphere_positions(5), d[:5])  # deterministic prefix


@pytest.mark.parametrize("direction", [(1, 0, 0), (0, -1, 0), (0.3, 0.4, -0.866), (0, 0, 1)])
def test_orbit_angles_round_trip(direction):
    box = np.array([[0, 0, 0], [1, 1, 1]])
    az, el = Camera.orbit_angles(direction)
    cam = Camera.orbit(box, azimuth=az, elevation=el)
    unit = np.asarray(direction) / np.linalg.norm(direction)
    np.testing.assert_allclose(-cam.forward, unit, atol=1e-12)


def test_camera_is_immutable():
    """The basis is derived once: nothing may change the vectors it came from."""
    position = np.array([0.0, -5.0, 1.0])
    cam = Camera(position, (0, 0, 0))
    position[0] = 3.0  # the caller's array is not the camera's
    assert cam.position[0] == 0.0
    for name in ("position", "focal_point", "view_up"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(cam, name)[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        cam.position = np.zeros(3)
    moved = dataclasses.replace(cam, position=(0.0, -9.0, 0.0))
    assert moved.distance == pytest.approx(9.0) and cam.distance == pytest.approx(np.hypot(5, 1))


def test_field_keeps_its_own_spacing_and_origin():
    spacing, origin = np.array([1.0, 2.0, 3.0]), np.zeros(3)
    field = lic3d.VectorField(np.zeros((2, 2, 2, 3)), spacing=spacing, origin=origin)
    spacing[:] = 9.0
    origin[:] = 9.0
    np.testing.assert_array_equal(field.spacing, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(field.origin, 0.0)
