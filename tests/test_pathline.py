"""Pathline LIC (lines="pathline"): the LIC along dx/dt = v(x, t) through a FieldSequence's step."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate, optimize

import lic3d
from lic3d import FieldSequence, VectorField

TORNADO = FieldSequence(
    [lic3d.datasets.tornado(16, time=t) for t in (0, 30, 60)], times=[0.0, 0.1, 0.3]
)
PTS = np.random.default_rng(3).random((300, 3))


def _sheared(t: float, n: int = 8) -> VectorField:
    """v(x, t) = (a, b t, 0) on the unit box: uniform in space, linear in time (so the
    sequence's linear interpolation in time is exact)."""
    data = np.zeros((n, n, n, 3), dtype=np.float32)
    data[..., 0], data[..., 1] = 1.0, 2.0 * t
    return VectorField(data, spacing=1.0 / (n - 1))


def test_a_steady_sequence_gives_the_streamline_lic():
    steady = FieldSequence([TORNADO[1]] * 3, times=[0.0, 1.0, 3.0])
    opts = dict(lic_steps=8, noise_mode="fixed", integrator="rk4")
    with lic3d.Renderer(size=8) as r:
        path = r.probe(steady, PTS, frame=1, lines="pathline", **opts)
        stream = r.probe(TORNADO[1], PTS, **opts)
    np.testing.assert_array_equal(path, stream)
    ref = lic3d.reference.probe(steady, PTS, frame=1, lines="pathline", **opts)
    np.testing.assert_allclose(ref, lic3d.reference.probe(TORNADO[1], PTS, **opts), atol=1e-12)


@pytest.mark.parametrize("engine", ["gpu", "reference"])
def test_the_pathline_of_a_field_linear_in_time_is_the_analytic_one(engine):
    """dx/dt = (1, 2 t): from (x0, y0) at t0 = 1 the particle is at (x0 + (t - 1), y0 + t^2
    - 1). The trace takes n steps of arc length h, so it ends where the arc length of that
    curve reaches n h; a streamline (straight, along (1, 2)) ends elsewhere."""
    times = [0.9, 1.0, 1.1]
    seq = FieldSequence([_sheared(t) for t in times], times=times)
    n, h = 10, 0.004
    start = np.array([[0.3, 0.3, 0.5], [0.5, 0.2, 0.4]])
    opts = dict(lic_steps=n, lic_step=h, integrator="rk4", texture_format="rgba32f")
    if engine == "gpu":
        with lic3d.Renderer(size=8) as r:
            end, steps = r.trace(seq, start, frame=1, lines="pathline", **opts)
            straight, _ = r.trace(seq, start, frame=1, **opts)
    else:
        end, steps = lic3d.reference.trace(seq, start, frame=1, lines="pathline", **opts)
        straight, _ = lic3d.reference.trace(seq, start, frame=1, **opts)
    speed = lambda t: np.hypot(1.0, 2.0 * t)  # noqa: E731
    tau = optimize.brentq(lambda t: integrate.quad(speed, 1.0, t)[0] - n * h, 1.0, 1.1)
    assert tau < 1.1  # the trace stays within the sequence's steps
    want = start + np.array([tau - 1.0, tau**2 - 1.0, 0.0])
    assert steps.tolist() == [n, n]
    tol = 2e-6 if engine == "gpu" else 1e-9
    np.testing.assert_allclose(end, want, atol=tol)
    assert np.abs(straight - want).max() > 5e-5  # a streamline misses it by ~1e-4


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
@pytest.mark.parametrize("normalize", [True, False])
def test_gpu_matches_the_reference(integrator, normalize):
    opts = dict(
        lic_steps=8,
        noise_mode="fixed",
        lines="pathline",
        integrator=integrator,
        normalize=normalize,
        texture_format="rgba32f",
    )
    for k in (0, 1, 2):  # both ends (held neighbours) and the middle
        with lic3d.Renderer(size=8) as r:
            gpu = r.probe(TORNADO, PTS, frame=k, **opts)
            end, steps = r.trace(TORNADO, PTS, frame=k, **opts)
        np.testing.assert_allclose(
            gpu, lic3d.reference.probe(TORNADO, PTS, frame=k, **opts), atol=5e-5
        )
        ref_end, ref_steps = lic3d.reference.trace(TORNADO, PTS, frame=k, **opts)
        np.testing.assert_allclose(end, ref_end, atol=1e-5)
        assert np.array_equal(steps, ref_steps)


@pytest.mark.parametrize("mode", ["fixed", "adaptive"])
@pytest.mark.parametrize("empty_space", ["none", "bricks"])
def test_render_matches_the_reference_and_differs_from_streamlines(mode, empty_space):
    opts = dict(lic_steps=6, noise_mode=mode, empty_space=empty_space, counters=True)
    with lic3d.Renderer(size=40) as r:
        gpu = r.render(TORNADO, frame=1, lines="pathline", **opts)
        stream = r.render(TORNADO, frame=1, **opts)
    ref = lic3d.reference.render(TORNADO, frame=1, lines="pathline", size=(40, 40), **opts)
    assert np.abs(gpu.pixels - ref.pixels).max() < 5e-4  # measured 3e-5
    assert gpu.stats["lic_evaluations"] == ref.stats["lic_evaluations"]
    assert np.abs(gpu.pixels - stream.pixels).max() > 0.01  # measured 0.024 and 0.12


def test_render_frames_of_pathlines_and_uploads():
    opts = dict(lic_steps=6, noise_mode="fixed", lines="pathline")
    with lic3d.Renderer(size=24) as r:
        anim = r.render_frames(TORNADO, progress=False, **opts)
        assert r.allocations["field"] <= 4  # three bound at once, and one more for the next
    shared = lic3d.TransferFunction(value_range=TORNADO.value_range())
    with lic3d.Renderer(size=24) as r:
        for k in range(3):
            want = r.render(TORNADO, frame=k, transfer=shared, **opts)
            np.testing.assert_array_equal(anim[k].pixels, want.pixels)


def test_a_surface_slice_of_pathlines_matches_the_reference():
    """The slice's in-plane field sets the trace's speed, and so its time, in both."""
    opts = dict(
        lic_steps=6,
        noise_mode="fixed",
        lines="pathline",
        slices=[lic3d.Slice((0.5, 0.5, 0.5), (0.3, 0.2, 1.0), mode="surface")],
        counters=True,
    )
    with lic3d.Renderer(size=32) as r:
        gpu = r.render(TORNADO, frame=1, **opts)
    ref = lic3d.reference.render(TORNADO, frame=1, size=(32, 32), **opts)
    assert np.abs(gpu.pixels - ref.pixels).max() < 1e-3
    assert gpu.stats["lic_evaluations"] == ref.stats["lic_evaluations"]


def test_pathlines_stop_at_obstacles_as_streamlines_do():
    steps = []
    for t in (0.0, 0.5, 1.0):
        field = lic3d.datasets.sphere_potential_flow(16, obstacle=True)
        steps.append(
            VectorField(
                field.data * (1.0 + t),
                spacing=field.spacing,
                origin=field.origin,
                obstacles=field.obstacles,
            )
        )
    seq = FieldSequence(steps, times=[0.0, 0.05, 0.1])
    opts = dict(
        lic_steps=12,
        noise_mode="fixed",
        lines="pathline",
        obstacles="flow-stops",
        interpolation="exact",
    )
    pts = np.random.default_rng(5).uniform(steps[0].bounds[0], steps[0].bounds[1], (200, 3))
    with lic3d.Renderer(size=8) as r:
        end, n = r.trace(seq, pts, frame=1, **opts)
        _, m = r.trace(seq, pts, frame=1, **dict(opts, obstacles="none"))
    ref_end, ref_n = lic3d.reference.trace(seq, pts, frame=1, **opts)
    assert np.array_equal(n, ref_n)
    np.testing.assert_allclose(end, ref_end, atol=1e-5)
    assert (n < m).any()  # some pathlines ran into the body and stopped there


def test_a_program_takes_only_the_texture_units_it_samples():
    """Pathlines with obstacles shown and a colour volume: 13 samplers in use, numbered from 0
    without gaps, within the 16 units GL 4.5 guarantees (the variants' sampler lists name 18)."""
    from lic3d.gpu.programs import RaycastVariant

    steps = [lic3d.datasets.sphere_potential_flow(12, obstacle=True) for _ in range(3)]
    seq = FieldSequence(steps)
    opts = dict(
        lic_steps=4, noise_mode="fixed", lines="pathline", obstacles="show", color_by="lambda2"
    )
    with lic3d.Renderer(size=16) as r:
        frame = r.render(seq, frame=1, **opts)
        resolved = lic3d.options.resolve_render(seq[1], **opts)
        program = r.programs.get(RaycastVariant.of(resolved, lic_volume=False))
    units = program.units
    assert sorted(units.values()) == list(range(len(units))) and len(units) <= 16
    assert {"u_field_prev", "u_field_next", "u_obstacles", "u_color_volume"} <= set(units)
    assert len(RaycastVariant.SAMPLERS) > 16
    assert frame.pixels[..., 3].max() > 0.5
