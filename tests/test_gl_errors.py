"""GL failures a user can act on: chunked probes, memory errors, no leaks on failure."""

from __future__ import annotations

import textwrap

import moderngl
import numpy as np
import pytest

import lic3d
from lic3d.gpu import GLMemoryError, current
from lic3d.gpu import resources as resources_module
from lic3d.gpu import session as session_module
from lic3d.passes import points as points_module


def _released(obj) -> bool:
    return isinstance(obj.mglo, moderngl.InvalidObject)


@pytest.fixture(scope="module")
def small_field():
    return lic3d.datasets.tornado((9, 8, 7))


@pytest.mark.parametrize("chunk", [1, 7, 100, 1000])
def test_probe_in_chunks_equals_one_draw(renderer, small_field, monkeypatch, chunk):
    rng = np.random.default_rng(3)
    points = rng.random((2500, 3)) * [6.0, 7.0, 8.0]
    opts = {"lic_steps": 6, "integrator": "midpoint"}
    whole = renderer.probe(small_field, points, **opts)
    grad = renderer.probe(small_field, points, gradient=True, **opts)
    end, steps = renderer.trace(small_field, points, **opts)
    volume = renderer.lic_volume(small_field, **opts)
    monkeypatch.setattr(points_module, "PROBE_CHUNK", chunk)
    np.testing.assert_array_equal(renderer.probe(small_field, points, **opts), whole)
    np.testing.assert_array_equal(renderer.probe(small_field, points, gradient=True, **opts), grad)
    end_c, steps_c = renderer.trace(small_field, points, **opts)
    np.testing.assert_array_equal(end_c, end)
    np.testing.assert_array_equal(steps_c, steps)
    np.testing.assert_array_equal(renderer.lic_volume(small_field, **opts), volume)


def test_lic_volume_equals_probe_of_the_nodes(renderer, small_field):
    nz, ny, nx = small_field.shape
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    nodes = np.column_stack([x.ravel(), y.ravel(), z.ravel()]) * small_field.spacing
    nodes = nodes + small_field.origin
    np.testing.assert_array_equal(
        renderer.lic_volume(small_field, lic_steps=3),
        renderer.probe(small_field, nodes, lic_steps=3).reshape(small_field.shape),
    )


def test_probe_above_the_old_limit_of_2_to_the_24_points():
    """A 1024-wide target held at most 16384 rows: 2^24 points (a 257^3 lic_volume failed).
    About 2 s on llvmpipe with lic_steps=0 (the cost is moving the points and values)."""
    field = lic3d.datasets.tornado((5, 5, 5))
    block = np.random.default_rng(12).random((999, 3)) * 4.0  # 999 divides no chunk
    count = 2**24 + 5
    with lic3d.Renderer(size=4) as r:
        expected = r.probe(field, block, lic_steps=0)
        values = r.probe(field, np.tile(block, (-(-count // 999), 1))[:count], lic_steps=0)
    assert values.shape == (count,)
    np.testing.assert_array_equal(values, np.tile(expected, -(-count // 999))[:count])


def test_failed_renderer_releases_its_context(monkeypatch):
    made = []
    real = session_module.create_context

    def spy():
        made.append(real())
        return made[-1]

    def fail():
        raise RuntimeError("injected failure after the context exists")

    monkeypatch.setattr(session_module, "create_context", spy)
    monkeypatch.setattr(resources_module, "jitter_offsets", fail)
    with pytest.raises(RuntimeError, match="injected failure"):
        lic3d.Renderer(size=8)
    assert len(made) == 1 and _released(made[0])


def test_renderer_refused_by_the_driver_limit_releases_its_context(monkeypatch):
    made = []
    real = session_module.create_context
    monkeypatch.setattr(session_module, "create_context", lambda: made.append(real()) or made[-1])
    real_describe = session_module.describe

    def small(ctx):
        info = real_describe(ctx)
        info["GL_MAX_TEXTURE_SIZE"] = 64
        return info

    monkeypatch.setattr(session_module, "describe", small)
    with pytest.raises(ValueError, match=r"size must be at most 64 pixels per side"):
        lic3d.Renderer(size=(65, 8))
    assert _released(made[0])
    with lic3d.Renderer(size=(64, 8)) as r:
        assert r.size == (64, 8)


def test_renderer_too_large_for_memory_says_what_to_change(run_python):
    """Under a 3 GiB address-space limit the 8 GiB of targets of a 16384^2 image cannot be
    allocated: a GLMemoryError (a MemoryError) with the size and the memory, no leak."""
    script = textwrap.dedent(
        """
        import resource
        limit = 3 * 2**30
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        import lic3d
        from lic3d.gpu import session as module
        made = []
        real = module.create_context
        module.create_context = lambda: made.append(real()) or made[-1]
        try:
            lic3d.Renderer(size=16384)
        except MemoryError as exc:
            print(type(exc).__name__, exc)
        print("released", type(made[0].mglo).__name__)
        with lic3d.Renderer(size=8) as r:
            print("then", r.render(lic3d.datasets.uniform((4, 4, 4)), lic_steps=1).rgba.shape)
        """
    )
    out = run_python(script)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith("GLMemoryError Renderer(size=(16384, 16384)) needs 8 GiB of GPU")
    assert "2 x 16384 x 16384 x 16 bytes" in lines[0] and "choose a smaller size" in lines[0]
    assert lines[1] == "released InvalidObject"
    assert lines[2] == "then (8, 8, 4)"


def test_allocation_failure_is_a_memory_error_and_the_renderer_goes_on(renderer, small_field):
    """128 GiB: more than this machine's memory and swap, so refused without touching it."""
    expected = (
        r"the test volume needs 128 GiB of GPU memory, which the GL driver \(.*\) could not "
        r"allocate: make it smaller"
    )
    with current(renderer.ctx), pytest.raises(GLMemoryError, match=expected):
        renderer.session.allocate(
            lambda: renderer.ctx.texture3d((2048, 2048, 2048), 4, dtype="f4"),
            "the test volume needs {bytes} of GPU memory",
            2048**3 * 16,
            "make it smaller",
        )
    renderer.check_error()
    assert renderer.render(small_field, lic_steps=2).rgba.shape == (48, 48, 4)


def test_lic_volume_texture_survives_a_failed_render_and_is_reused(small_field, monkeypatch):
    """The LIC-volume texture belongs to the renderer's resources: a render that fails (here a
    progress callback stops it) leaves it there, the next render of the same shape writes it
    in place (no new texture), and close() releases it."""
    made = []
    real = resources_module.Resources.volume_texture

    def spy(self, texels, dtype, **kwargs):
        made.append(real(self, texels, dtype, **kwargs))
        return made[-1]

    monkeypatch.setattr(resources_module.Resources, "volume_texture", spy)
    volume = np.zeros(small_field.shape)

    def progress(done, total):
        raise KeyboardInterrupt  # e.g. the user stops a long render

    with lic3d.Renderer(size=(48, 48)) as r:
        with pytest.raises(KeyboardInterrupt):
            r.render(small_field, lic_volume=volume, lic_steps=2, progress=progress)

        def volumes():
            return [t for t in made if t.size == small_field.shape[::-1] and t.components == 1]

        (texture,) = volumes()
        assert not _released(texture)
        frame = r.render(small_field, lic_volume=volume + 1.0, lic_steps=2)  # not left in a band
        assert volumes() == [texture]  # rewritten in place
        assert r.uploads["lic_volume"] == 2
    assert _released(texture)
    with lic3d.Renderer(size=(48, 48)) as expected:
        np.testing.assert_array_equal(
            frame.rgba, expected.render(small_field, lic_volume=volume + 1.0, lic_steps=2).rgba
        )


def test_lic_volume_honours_exact_interpolation(renderer, monkeypatch):
    """interpolation="exact" interpolates the LIC volume in the shader from texelFetch: with the
    texture's own filter set to nearest, the exact render still shows the trilinear volume."""
    field = lic3d.datasets.uniform((6, 6, 6), direction=(0.3, 0.2, 1.0))
    rng = np.random.default_rng(8)
    volume = rng.standard_normal(field.shape) * 3.0
    opts = {"lic_volume": volume, "lic_steps": 2, "jitter": False}
    linear = {
        i: renderer.render(field, interpolation=i, **opts).rgba for i in ("hardware", "exact")
    }
    (texture,) = renderer.resources._lic_volumes.values()  # kept and rewritten at each render
    with current(renderer.ctx):
        texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
    near = {i: renderer.render(field, interpolation=i, **opts).rgba for i in ("hardware", "exact")}
    with current(renderer.ctx):
        texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
    diff = np.abs(near["hardware"].astype(int) - linear["hardware"].astype(int)).max()
    assert diff > 40, "the nearest filter must show in the hardware path"
    np.testing.assert_array_equal(near["exact"], linear["exact"])
    exact_vs_hw = np.abs(linear["exact"].astype(int) - linear["hardware"].astype(int)).max()
    assert exact_vs_hw <= 2
