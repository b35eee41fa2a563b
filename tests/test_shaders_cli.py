"""Shader preprocessing and compile errors, the GL context error, and the command line."""

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import lic3d
from lic3d import cli
from lic3d.gpu import programs as shaders


def test_preprocess_keeps_version_first_and_inserts_defines():
    src = shaders.preprocess("raycast.frag", {"FOO": True, "BAR": 3, "OFF": False})
    lines = src.splitlines()
    assert lines[0] == "#version 430"
    assert lines[1:3] == ["#define BAR 3", "#define FOO"]
    assert "OFF" not in src
    assert "#include" not in src
    # field.glsl is included by lic.glsl only once although raycast.frag needs it through lic
    assert src.count("vec4 fetch_field(sampler3D field, vec3 p)") == 1
    assert src.count("NOISE_T lic(vec3 r, vec3 v_r)") == 1


def test_variants_compile_out_unused_features(tornado_small):
    from lic3d.gpu.programs import LayerVariant, ProbeVariant, RaycastVariant
    from lic3d.options import resolve_lic, resolve_render

    euler = RaycastVariant.of(resolve_render(tornado_small), lic_volume=False)
    source = shaders.preprocess("raycast.frag", euler.defines())
    rk4 = RaycastVariant.of(
        resolve_render(tornado_small, integrator="rk4", texture_format="rgba8", counters=True),
        lic_volume=False,
    ).defines()
    assert "#define INTEGRATOR_EULER" in source and "#define COUNTERS" not in source
    assert "#define FIELD_RGBA8" not in source
    assert {"INTEGRATOR_RK4", "FIELD_RGBA8", "COUNTERS"} <= {k for k, v in rk4.items() if v}
    # each program compiles only what it has: the layer pass no LIC, the probe no ray
    layer = LayerVariant.of(resolve_render(tornado_small, integrator="rk4")).defines()
    assert not any(k.startswith(("INTEGRATOR_", "NOISE_")) for k in layer)
    probe = ProbeVariant.of(resolve_lic(tornado_small), trace=False).defines()
    assert "PERSPECTIVE" not in probe and "CULL_ERT" not in probe
    assert RaycastVariant.units()["u_field"] == ProbeVariant.units()["u_field"] == 0


def test_compile_error_carries_defines_and_numbered_source(renderer, monkeypatch):
    original = shaders.load
    broken = original("probe.frag").replace("frag_out = lic(r, v_r);", "frag_out = nope;")
    monkeypatch.setattr(
        shaders, "load", lambda name: broken if name == "broken.frag" else original(name)
    )
    cache = shaders.ProgramCache(renderer.ctx)
    with lic3d.gpu.current(renderer.ctx), pytest.raises(lic3d.ShaderCompileError) as info:
        cache.compile("broken.frag", {"INTEGRATOR_EULER": True, "MIN_SPEED": "1e-6"})
    message = str(info.value)
    driver = message.split("--- broken.frag ---")[0]  # the driver's own error, before the source
    assert "INTEGRATOR_EULER" in driver and "nope" in driver and "undeclared" in driver
    assert "   1  #version 430" in message


def test_missing_egl_says_what_to_install(monkeypatch):
    import moderngl

    def fail(**kwargs):
        raise Exception("libEGL.so: cannot open shared object file")

    monkeypatch.setattr(moderngl, "create_context", fail)
    with pytest.raises(lic3d.GLUnavailableError, match=r"libegl1.*libgl1-mesa-dri"):
        lic3d.Renderer(size=8)


def test_interleaved_renderers(tornado_small):
    """Each Renderer makes its own context current; closing one leaves the other working."""
    a = lic3d.Renderer(size=8)
    b = lic3d.Renderer(size=8)
    first = a.render(tornado_small).pixels
    b.render(tornado_small)
    b.close()
    np.testing.assert_array_equal(a.render(tornado_small, counters=True).pixels, first)
    a.check_error()
    a.close()


def test_close_is_idempotent():
    r = lic3d.Renderer(size=8)
    r.close()
    r.close()
    with pytest.raises(RuntimeError, match="closed"):
        r.render(lic3d.datasets.uniform((3, 3, 3)))


def test_render_function(tornado_small):
    frame = lic3d.render(tornado_small, size=(20, 10))
    assert frame.rgba.shape == (10, 20, 4)


def test_cli_render_dataset(tmp_path, capsys):
    out = tmp_path / "rot.png"
    rc = cli.main(
        [
            "render",
            "rotation",
            "--shape",
            "12",
            "--size",
            "40x24",
            "--out",
            str(out),
            "--azimuth",
            "10",
            "--integrator",
            "rk4",
            "--lic-steps",
            "8",
        ]
    )
    assert rc == 0
    with Image.open(out) as image:
        assert image.size == (40, 24) and image.mode == "RGBA"
        assert np.asarray(image)[..., 3].min() == 255  # CLI default background is black
    assert "wrote" in capsys.readouterr().err


def test_cli_render_npy_and_errors(tmp_path, capsys):
    npy = tmp_path / "f.npy"
    np.save(npy, lic3d.datasets.uniform((4, 5, 6)).data)
    out = tmp_path / "u.png"
    assert (
        cli.main(
            [
                "render",
                str(npy),
                "--out",
                str(out),
                "--size",
                "16",
                "--spacing",
                "0.2,0.25,0.3",
                "--background",
                "none",
                "-q",
            ]
        )
        == 0
    )
    with Image.open(out) as image:
        assert image.size == (16, 16)
    assert cli.main(["render", "nothing", "--out", str(out)]) == 2
    assert "source must be one of tornado" in capsys.readouterr().err
    assert cli.main(["render", str(tmp_path / "missing.npy"), "--out", str(out)]) == 2
    assert "No such file or directory" in capsys.readouterr().err
    assert cli.main(["render", "tornado", "--out", str(out), "--lic-steps", "-1"]) == 2
    assert "--lic-steps must be" in capsys.readouterr().err
    assert cli.main(["render", "tornado", "--out", str(out), "--size", "0x"]) == 2
    assert "argument --size: size must be N or WxH" in capsys.readouterr().err


def test_cli_info_and_module_entry_point():
    result = subprocess.run(
        [sys.executable, "-m", "lic3d", "info"], capture_output=True, text=True, check=True
    )
    assert "GL_RENDERER:" in result.stdout and "GL_MAX_3D_TEXTURE_SIZE" in result.stdout


def test_matplotlib_colormap_names_are_accepted(monkeypatch):
    """Any matplotlib colormap name works when matplotlib is importable (stubbed here)."""
    import types

    class Map:
        def __call__(self, u):
            u = np.asarray(u)
            return np.stack([u, 1 - u, np.full_like(u, 0.5), np.ones_like(u)], axis=-1)

    stub = types.ModuleType("matplotlib")
    stub.colormaps = {"stubmap": Map()}
    monkeypatch.setitem(sys.modules, "matplotlib", stub)
    table = lic3d.transfer.colormap("stubmap")
    assert table.shape == (256, 3)
    np.testing.assert_allclose(table[-1], [1, 0, 0.5])
    with pytest.raises(ValueError, match="colormap must be one of magma"):
        lic3d.transfer.colormap("not-in-stub")


def test_builtin_colormaps():
    for name in lic3d.transfer.BUILTIN_COLORMAPS:
        table = lic3d.transfer.colormap(name)
        assert table.shape == (256, 3) and 0 <= table.min() and table.max() <= 1
    np.testing.assert_allclose(lic3d.transfer.colormap("gray")[[0, -1]], [[0, 0, 0], [1, 1, 1]])


@pytest.mark.parametrize("name", lic3d.datasets.NAMES)
def test_cli_knows_every_dataset(name):
    assert cli.DATASETS[name] is getattr(lic3d.datasets, name)


def test_cli_importance_lighting_sparse_noise(tmp_path):
    out = tmp_path / "tg.png"
    common = ["render", "taylor_green", "--shape", "12", "--size", "24", "--lic-steps", "4"]
    assert cli.main([*common, "--out", str(out), "-q"]) == 0
    plain = np.asarray(Image.open(out)).copy()
    args = ["--importance", "lambda2", "--lighting", "gradient", "--noise", "sparse"]
    assert cli.main([*common, *args, "--out", str(out), "-q"]) == 0
    styled = np.asarray(Image.open(out))
    assert styled.shape == plain.shape and np.abs(styled.astype(int) - plain).mean() > 1
    gyre = tmp_path / "gyre.png"
    assert (
        cli.main(
            [
                "render",
                "double_gyre",
                "--shape",
                "8",
                "--size",
                "16",
                "--time",
                "2.5",
                "--lic-steps",
                "2",
                "--out",
                str(gyre),
                "-q",
            ]
        )
        == 0
    )


def test_strict_mode_refuses_a_uniform_no_variant_declares(renderer, tornado_small):
    """The suite runs with programs.STRICT: a misspelt uniform, or one set for a program whose
    sources do not have it, raises instead of being dropped silently like an unused one."""
    from lic3d.gpu.programs import STRICT, LayerVariant, ProbeVariant, declared_uniforms
    from lic3d.options import resolve_lic, resolve_render

    assert STRICT
    assert "u_lic_step" in declared_uniforms("probe.frag")
    assert "u_lic_step" not in declared_uniforms("empty.frag")  # the layer pass has no LIC
    with lic3d.gpu.current(renderer.ctx):
        probe = renderer.programs.get(ProbeVariant.of(resolve_lic(tornado_small), trace=False))
        probe.set("u_lic_step", 0.5)  # declared: fine
        with pytest.raises(KeyError, match=r"probe\.frag declares no uniform 'u_lic_stpe'"):
            probe.set("u_lic_stpe", 0.5)
        layer = renderer.programs.get(LayerVariant.of(resolve_render(tornado_small)))
        with pytest.raises(KeyError, match=r"empty\.frag declares no uniform 'u_lic_step'"):
            layer.set("u_lic_step", 0.5)


def test_uniform_names_of_arrays_lists_and_blocks():
    from lic3d.gpu.programs import uniform_names

    source = """
    uniform vec4 u_planes[MAX_PLANES];  // an array: the name without its size
    uniform vec3 u_a, u_b[2], u_c;
    layout(r8ui, binding = 0) uniform writeonly uimage2DArray u_image;
    layout(std140) uniform Kernel { vec4 u_w[1024]; float u_x, u_y; };
    uniform float u_last;
    """
    assert uniform_names(source) == {
        "u_planes", "u_a", "u_b", "u_c", "u_image", "Kernel", "u_w", "u_x", "u_y", "u_last"
    }  # fmt: skip


def test_strict_mode_refuses_to_draw_with_a_uniform_never_set(renderer, tornado_small):
    from lic3d.gpu.programs import ProbeVariant
    from lic3d.options import resolve_lic

    with lic3d.gpu.current(renderer.ctx):
        probe = renderer.programs.compile("probe.frag", ProbeVariant.of(
            resolve_lic(tornado_small), trace=False).defines())  # fmt: skip
        program = lic3d.gpu.programs.Program(renderer.ctx, probe, ProbeVariant.of(
            resolve_lic(tornado_small), trace=False))  # fmt: skip
        with pytest.raises(KeyError, match=r"probe\.frag: uniforms used but never set: .*u_count"):
            program.draw()
        program.release()


@pytest.mark.parametrize("mode", ["adaptive", "fixed"])
def test_cli_noise_mode(tmp_path, mode):
    """--noise-mode reaches the renderer: the same image as the library's (adaptive is the
    default of both), and the two modes differ in a view whose footprint spans several noise
    voxels."""
    out = tmp_path / f"{mode}.png"
    common = ["render", "tornado", "--shape", "12", "--size", "24", "--lic-steps", "4"]
    assert cli.main([*common, "--noise-mode", mode, "--out", str(out), "-q"]) == 0
    field = lic3d.datasets.tornado((12, 12, 12))
    opts = dict(size=24, lic_steps=4, background="black")
    frame = lic3d.render(field, noise_mode=mode, **opts)
    np.testing.assert_array_equal(np.asarray(Image.open(out).convert("RGB")), frame.rgba[..., :3])
    default = tmp_path / "default.png"
    assert cli.main([*common, "--out", str(default), "-q"]) == 0
    by_default = np.asarray(Image.open(default).convert("RGB"))
    same = np.array_equal(by_default, frame.rgba[..., :3])
    assert same == (mode == "adaptive")
