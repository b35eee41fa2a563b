"""Obstacles: NaN nodes (or a user mask) kept as a solid mask; obstacles="flow-stops" stops
streamlines at the solid, obstacles="show" draws it as an opaque lit body (GPU and reference)."""

from __future__ import annotations

import tracemalloc
import warnings

import numpy as np
import pytest

import lic3d
from lic3d import Camera, VectorField, datasets, reference
from lic3d.field import NonFiniteWarning

N = 24  # nodes per axis of the test fields
CENTER = np.array([0.5, 0.5, 0.5])
RADIUS = 0.2


def _sphere_mask(n: int = N, center=CENTER, radius: float = RADIUS) -> np.ndarray:
    x = np.linspace(0.0, 1.0, n)
    z, y, x = np.meshgrid(x, x, x, indexing="ij")
    return (x - center[0]) ** 2 + (y - center[1]) ** 2 + (z - center[2]) ** 2 < radius**2


def _uniform_with_sphere(n: int = N, nan: bool = True) -> VectorField:
    """Uniform flow +x on the unit cube with a solid sphere (NaN nodes, or a user mask)."""
    data = np.zeros((n, n, n, 3), np.float32)
    data[..., 0] = 1.0
    mask = _sphere_mask(n)
    spacing = 1.0 / (n - 1)
    if nan:
        data[mask] = np.nan
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NonFiniteWarning)
            return VectorField(data, spacing=spacing)
    return VectorField(data, spacing=spacing, obstacles=mask)  # the flow is kept inside


# -- the mask ----------------------------------------------------------------------------------
def test_nan_nodes_become_the_obstacle_mask_and_the_warning_points_at_the_option():
    data = np.ones((4, 5, 6, 3), np.float32)
    data[1, 2, 3, 0] = np.nan
    data[2, 0, 0] = np.nan
    data[3, 4, 5, 2] = np.inf  # Inf is an overflow, not a solid: zeroed, not an obstacle
    with pytest.warns(NonFiniteWarning, match=r"3 of 120 .*2 NaN .*obstacles="):
        field = VectorField(data)
    mask = field.obstacles
    assert mask.shape == (4, 5, 6) and mask.dtype == np.bool_
    assert np.flatnonzero(mask).tolist() == [
        np.ravel_multi_index(i, (4, 5, 6)) for i in [(1, 2, 3), (2, 0, 0)]
    ]
    assert not mask.flags.writeable
    with pytest.raises(ValueError):
        mask[0, 0, 0] = True
    assert np.all(field.data[1, 2, 3] == 0) and np.all(field.data[3, 4, 5] == 0)
    assert field.n_nonfinite == 3


def test_no_nan_no_mask():
    data = np.ones((3, 3, 3, 3), np.float32)
    data[0, 0, 0, 0] = np.inf
    with pytest.warns(NonFiniteWarning):
        assert VectorField(data).obstacles is None
    assert VectorField(np.ones((3, 3, 3, 3))).obstacles is None


def test_user_mask_is_validated_copied_and_merged_with_nan_nodes():
    data = np.ones((3, 4, 5, 3))
    mask = np.zeros((3, 4, 5), bool)
    mask[1, 1, 1] = True
    field = VectorField(data, obstacles=mask)
    mask[0, 0, 0] = True  # a copy: later changes to the caller's array do not reach the field
    assert np.flatnonzero(field.obstacles).tolist() == [np.ravel_multi_index((1, 1, 1), (3, 4, 5))]
    assert not field.obstacles.flags.writeable
    assert np.all(field.data == 1.0)  # the mask does not change the vectors
    data[2, 2, 2] = np.nan
    with pytest.warns(NonFiniteWarning):
        merged = VectorField(data, obstacles=mask)
    assert merged.obstacles.sum() == 3
    assert VectorField(np.ones((3, 4, 5, 3)), obstacles=np.zeros((3, 4, 5), bool)).obstacles is None
    with pytest.raises(
        ValueError,
        match=r"obstacles must be a bool array of the node shape "
        r"\(nz, ny, nx\) = \(3, 4, 5\).*; got shape \(5, 4, 3\)",
    ):
        VectorField(np.ones((3, 4, 5, 3)), obstacles=np.zeros((5, 4, 3), bool))
    with pytest.raises(ValueError, match=r"obstacles must be a bool array .*; got dtype float64"):
        VectorField(np.ones((3, 4, 5, 3)), obstacles=np.zeros((3, 4, 5)))


def test_mask_costs_one_byte_per_node_not_a_float_copy():
    n = 64
    data = np.ones((n, n, n, 3), np.float32)
    data[::2, ::3, ::5] = np.nan
    tracemalloc.start()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NonFiniteWarning)
        field = VectorField(data, copy=False)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert field.data.base is not None and np.shares_memory(field.data, data)
    # the bool mask (n^3 bytes) and the chunk temporaries (~0.7 MB): a float copy of the data
    # would be data.nbytes = 12 n^3 bytes (3.1 MB)
    assert peak < data.nbytes / 2, peak
    assert field.obstacles.sum() == len(range(0, n, 2)) * len(range(0, n, 3)) * len(range(0, n, 5))


# -- flow-stops ----------------------------------------------------------------------------------
STEP = 0.02
FRONT = 0.5 - RADIUS  # the sphere's upstream pole on the axis y = z = 0.5
UPSTREAM = np.array([[0.07, 0.5, 0.5], [0.15, 0.5, 0.5], [0.23, 0.5, 0.5]])
LIC = {"lic_steps": 40, "lic_step": STEP, "noise_mode": "fixed", "kernel": "box"}


@pytest.mark.parametrize("nan", [True, False])
def test_streamlines_stop_in_front_of_the_sphere(renderer, nan):
    field = _uniform_with_sphere(nan=nan)
    # the mask's 0.5 crossing on the axis: between the last node outside and the first inside
    i = int(np.ceil(FRONT * (N - 1)))
    crossing = 0.5 * (i - 1 + i) / (N - 1)
    for trace in (renderer.trace, reference.trace):
        end, steps = trace(field, UPSTREAM, obstacles="flow-stops", **LIC)
        assert np.all(end[:, 0] < crossing) and np.all(end[:, 0] >= crossing - STEP - 1e-6), end
        assert np.allclose(end[:, 1:], 0.5)
        assert np.all(steps < LIC["lic_steps"])
        end_none, _ = trace(field, UPSTREAM, obstacles="none", **LIC)
        assert np.all(end_none[:, 0] > crossing)  # into the sphere (NaN: zero flow) or past
        if not nan:  # the flow is kept inside the user's mask: past the sphere
            assert np.all(end_none[:, 0] > 0.5 + RADIUS)
    # the GPU's trace is the reference's
    gpu_end, gpu_steps = renderer.trace(field, UPSTREAM, obstacles="flow-stops", **LIC)
    ref_end, ref_steps = reference.trace(field, UPSTREAM, obstacles="flow-stops", **LIC)
    assert np.array_equal(gpu_steps, ref_steps)
    np.testing.assert_allclose(gpu_end, ref_end, atol=1e-5)


def _noise(behind: float = 0.0) -> lic3d.noise.NoiseTemplate:
    """A 32^3 template over the unit box (noise_scale 1/32): the voxels of x in (0.7, 0.97)
    (behind the sphere; not the last, which the periodic filter blends into x < 1/64) get
    ``behind`` added."""
    data = np.random.default_rng(15).standard_normal((32, 32, 32)).astype(np.float32)
    data[:, :, 23:31] += behind
    return lic3d.noise.NoiseTemplate(data)


@pytest.mark.parametrize("interpolation", ["exact", "hardware"])
def test_upstream_probe_never_sees_the_noise_behind_the_sphere(renderer, interpolation):
    field = _uniform_with_sphere(nan=False)  # flow through the mask: "none" reaches behind it
    opts = {**LIC, "noise_scale": 1.0 / 32, "interpolation": interpolation}
    rho = {}
    for behind in (0.0, 5.0):
        for mode in ("none", "flow-stops"):
            for name, probe in (("gpu", renderer.probe), ("ref", reference.probe)):
                rho[name, mode, behind] = probe(
                    field, UPSTREAM, noise=_noise(behind), obstacles=mode, **opts
                ).astype(np.float64)
    for name in ("gpu", "ref"):
        # (the template's storage scale changes with its largest value: float32 rounding)
        np.testing.assert_allclose(
            rho[name, "flow-stops", 0.0], rho[name, "flow-stops", 5.0], rtol=0, atol=1e-6
        )
        assert np.all(np.abs(rho[name, "none", 5.0] - rho[name, "none", 0.0]) > 0.1)
    tol = 1e-5 if interpolation == "exact" else 2e-3
    for key in [("flow-stops", 0.0), ("none", 5.0)]:
        np.testing.assert_allclose(rho[("gpu", *key)], rho[("ref", *key)], atol=tol)


def test_a_point_in_the_solid_is_its_noise(renderer):
    field = _uniform_with_sphere(nan=False)
    inside = np.array([[0.5, 0.5, 0.5], [0.45, 0.52, 0.5]])
    opts = {**LIC, "noise_scale": 1.0 / 32, "noise": _noise(), "interpolation": "exact"}
    rho = reference.probe(field, inside, obstacles="flow-stops", **opts)
    alone = reference.probe(field, inside, **{**opts, "lic_steps": 0})
    np.testing.assert_allclose(rho, alone, atol=1e-12)
    np.testing.assert_allclose(
        renderer.probe(field, inside, obstacles="flow-stops", **opts), alone, atol=1e-5
    )
    # flow there, without the option
    assert np.all(np.abs(reference.probe(field, inside, **opts) - alone) > 1e-3)


def test_without_a_mask_the_option_is_the_default():
    field = datasets.uniform((8, 8, 8))
    opts = {"noise_mode": "fixed", "lic_steps": 4}
    pts = np.array([[0.3, 0.4, 0.5]])
    for mode in ("flow-stops", "show"):
        assert lic3d.options.resolve_lic(field, obstacles=mode).obstacles == "none"
        assert np.array_equal(
            reference.probe(field, pts, obstacles=mode, **opts), reference.probe(field, pts, **opts)
        )


# -- show ----------------------------------------------------------------------------------------
CAMERA = Camera.orbit(np.array([[0, 0, 0], [1, 1, 1]]), distance=2.2)
SHOW = {"camera": CAMERA, "obstacles": "show", "noise_scale": 1.0 / 64, "lic_steps": 6}


def _rim(alpha: np.ndarray) -> np.ndarray:
    """Opaque pixels with a transparent 4-neighbour."""
    a = np.pad(alpha, 1)
    edge = (a[:-2, 1:-1] == 0) | (a[2:, 1:-1] == 0) | (a[1:-1, :-2] == 0) | (a[1:-1, 2:] == 0)
    return (alpha > 0) & edge


@pytest.mark.parametrize("empty_space", ["none", "bricks", "layers"])
def test_show_draws_the_lit_body(empty_space):
    """An invisible flow (importance 0 everywhere, so every brick and layer sample is empty but
    those with solid) around the sphere: the image is the body, opaque, of the obstacle colour's
    hue, brighter in the middle than at the rim (a headlight); its rays end there, so they take
    fewer samples than with flow-stops."""
    field = _uniform_with_sphere()
    color = (0.9, 0.5, 0.2)
    opts = {**SHOW, "importance": np.zeros(field.shape), "noise_mode": "fixed"}
    with lic3d.Renderer(size=40) as r:
        frame = r.render(
            field, counters=True, obstacle_color=color, empty_space=empty_space, **opts
        )
        stops = r.render(
            field, counters=True, empty_space="none", **{**opts, "obstacles": "flow-stops"}
        )
        assert r.uploads["obstacles"] == 1
    px = frame.pixels  # premultiplied by nothing: straight RGBA floats, row 0 at the top
    alpha = px[..., 3]
    assert np.all(alpha[17:23, 17:23] == 1.0)  # the middle of the projected disk
    assert alpha[:5].max() == 0 and alpha[:, :5].max() == 0  # no flow drawn
    assert np.all((alpha == 0) | (alpha == 1))
    body = alpha == 1
    assert 60 < body.sum() < 400
    rgb = px[..., :3][body]
    np.testing.assert_allclose(
        rgb / rgb[:, :1], np.broadcast_to(np.array(color) / 0.9, rgb.shape), atol=1e-3
    )
    centre = px[18:22, 18:22, 0].mean()
    assert centre > 1.5 * px[..., 0][_rim(alpha)].mean()
    assert centre <= 0.9 + 1e-6
    assert stops.rgba[..., 3].max() == 0  # flow-stops draws no body
    # each ray that meets the body stops there: at least the sphere's depth of samples saved
    # (its diameter is 0.4 / (1 / 64) = 25 ray steps)
    saved = stops.stats["ray_samples"] - frame.stats["ray_samples"]
    assert saved > 20 * body.sum()
    ref = reference.render(
        field, size=(40, 40), obstacle_color=color, interpolation="exact", **opts
    )
    gpu = lic3d.render(
        field,
        size=(40, 40),
        obstacle_color=color,
        interpolation="exact",
        empty_space=empty_space,
        **opts,
    )
    assert np.abs(gpu.pixels - ref.pixels).max() < 1e-3


@pytest.mark.parametrize("mode", ["fixed", "adaptive"])
@pytest.mark.parametrize("empty_space", ["none", "bricks", "layers"])
def test_show_gpu_matches_the_reference(renderer, mode, empty_space):
    """Translucent flow in front of and around the body. With interpolation="exact" the GPU
    reads the mask as the reference does and the bisected surface matches tightly; with the
    texture unit's filter (8-bit weights on llvmpipe) only a few silhouette pixels move."""
    field = _uniform_with_sphere()
    opts = {
        **SHOW,
        "noise_mode": mode,
        "empty_space": empty_space,
        "transfer": "semi-transparent",
        "counters": True,
    }
    with lic3d.Renderer(size=40) as r:
        for interpolation in ("exact", "hardware"):
            gpu = r.render(field, interpolation=interpolation, **opts)
            ref = reference.render(field, size=(40, 40), interpolation=interpolation, **opts)
            diff = np.abs(gpu.pixels - ref.pixels).max(axis=2)
            if interpolation == "exact":
                assert diff.max() < 1e-3, diff.max()  # measured 2e-5
                assert gpu.stats["lic_evaluations"] == ref.stats["lic_evaluations"]
                if empty_space != "layers":  # the layer pass skips leading samples uncounted
                    assert gpu.stats["ray_samples"] == ref.stats["ray_samples"]
            else:
                assert np.count_nonzero(diff > 1e-3) <= 0.02 * diff.size  # measured 9 of 1600
        none = r.render(field, **{**opts, "obstacles": "none"})
    assert ref.stats["lic_evaluations"] < none.stats["lic_evaluations"]
    assert np.abs(gpu.pixels - none.pixels).max() > 0.3


def test_none_keeps_todays_images_and_shaders(renderer):
    """obstacles="none" on a field with a mask is the field without one, bit for bit, and
    compiles no obstacle code; "flow-stops" compiles the LIC check only."""
    from lic3d.gpu.programs import LayerVariant, ProbeVariant, RaycastVariant
    from lic3d.options import resolve_lic, resolve_render

    field = _uniform_with_sphere(nan=False)
    plain = VectorField(field.data, spacing=field.spacing)
    opts = {"camera": CAMERA, "lic_steps": 6, "noise_scale": 1.0 / 64}
    a = renderer.render(field, **opts)
    b = renderer.render(plain, **opts)
    c = renderer.render(plain, obstacles="show", **opts)  # no mask: nothing to show
    assert np.array_equal(a.pixels, b.pixels) and np.array_equal(b.pixels, c.pixels)
    base = RaycastVariant.of(resolve_render(plain, **opts), lic_volume=False).defines()
    assert RaycastVariant.of(resolve_render(field, **opts), lic_volume=False).defines() == base
    stops = RaycastVariant.of(
        resolve_render(field, obstacles="flow-stops", **opts), lic_volume=False
    ).defines()
    assert {k for k in stops if stops[k] != base.get(k)} == {"OBSTACLES"}
    show = RaycastVariant.of(
        resolve_render(field, obstacles="show", **opts), lic_volume=False
    ).defines()
    assert {k for k in show if show[k] != base.get(k)} == {
        "OBSTACLES",
        "OBSTACLES_SHOW",
        "OBSTACLE_AMBIENT",
    }
    assert LayerVariant.of(resolve_render(field, obstacles="flow-stops", **opts)).defines() == (
        LayerVariant.of(resolve_render(field, **opts)).defines()
    )
    assert ProbeVariant.of(resolve_lic(field, obstacles="show"), trace=False).defines()["OBSTACLES"]


def test_the_mask_uploads_once_per_field(renderer):
    field = _uniform_with_sphere()
    before = renderer.uploads["obstacles"]
    opts = {"camera": CAMERA, "lic_steps": 2, "noise_scale": 1.0 / 32, "noise_mode": "fixed"}
    renderer.render(field, obstacles="show", **opts)
    renderer.render(field, obstacles="flow-stops", **opts)
    renderer.probe(field, UPSTREAM, obstacles="flow-stops", lic_steps=2)
    renderer.trace(field, UPSTREAM, obstacles="flow-stops")
    assert renderer.uploads["obstacles"] == before + 1
    renderer.render(_uniform_with_sphere(), obstacles="show", **opts)  # a new field: uploaded
    assert renderer.uploads["obstacles"] == before + 2


def test_the_shader_bisects_as_often_as_the_reference():
    from lic3d.gpu.programs import load
    from lic3d.obstacles import BISECTION_STEPS

    body = load("obstacles.glsl").split("float obstacle_hit")[1].split("return")[0]
    assert body.count("OBSTACLE_BISECT") == BISECTION_STEPS


def test_sphere_dataset_with_an_obstacle():
    plain = datasets.sphere_potential_flow(16)
    body = datasets.sphere_potential_flow(16, obstacle=True)
    assert plain.obstacles is None
    assert np.array_equal(plain.data, body.data)
    x = np.linspace(-1.0, 1.0, 16)
    z, y, x = np.meshgrid(x, x, x, indexing="ij")
    assert np.array_equal(body.obstacles, x**2 + y**2 + z**2 < 0.25**2)


# -- command line ----------------------------------------------------------------------------------
def test_cli_renders_the_sphere_with_its_body(tmp_path, capsys):
    from PIL import Image

    from lic3d import cli

    base = [
        "render",
        "sphere_potential_flow",
        "--shape",
        "24",
        "--size",
        "32",
        "--distance",
        "2.5",
        "--lic-steps",
        "2",
        "--noise-scale",
        "0.05",
        "--quiet",
        "--background",
        "none",
        "--transfer",
        "semi-transparent",
    ]
    out = tmp_path / "body.png"
    assert (
        cli.main([*base, "--obstacles", "show", "--obstacle-color", "1,0,0", "-o", str(out)]) == 0
    )
    body = np.asarray(Image.open(out))
    none = tmp_path / "none.png"
    assert cli.main([*base, "-o", str(none)]) == 0
    flow = np.asarray(Image.open(none))
    centre = body[14:18, 14:18].reshape(-1, 4).astype(int)
    assert np.all(centre[:, 3] == 255) and np.all(centre[:, 0] > 2 * centre[:, 1] + 20)
    assert flow[14:18, 14:18, 3].max() < 200
    assert not np.array_equal(body, flow)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (
            ["--obstacle-color", "red"],
            "lic3d: error: --obstacle-color is a parameter of "
            "--obstacles show; got --obstacles none: pass --obstacles show or no --obstacle-color",
        ),
        (
            ["--obstacles", "show", "--obstacle-color", "1,2,0"],
            "lic3d: error: --obstacle-color "
            "must be a colour name such as 'grey', '#rrggbb' or R,G,B in [0, 1]; got '1,2,0'",
        ),
        (
            ["--obstacles", "show", "--obstacle-color", "nocolour"],
            "lic3d: error: "
            "--obstacle-color must be a colour name such as 'grey', '#rrggbb' or R,G,B in [0, 1]; "
            "got 'nocolour'",
        ),
    ],
)
def test_cli_obstacle_errors_are_one_line(tmp_path, capsys, monkeypatch, options, message):
    from lic3d import cli

    def load(args):
        raise AssertionError("the field was loaded before the options were checked")

    monkeypatch.setattr(cli, "_load_field", load)
    assert (
        cli.main(["render", "sphere_potential_flow", "-o", str(tmp_path / "x.png"), *options]) == 2
    )
    out, err = capsys.readouterr()
    assert out == "" and err.splitlines() == [message]


def test_cli_rejects_an_unknown_obstacle_mode(tmp_path, capsys):
    from lic3d import cli

    argv = ["render", "sphere_potential_flow", "-o", str(tmp_path / "x.png"), "--obstacles"]
    assert cli.main([*argv, "solid"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "--obstacles: invalid choice: 'solid'" in err[0]


# -- file readers --------------------------------------------------------------------------------
def test_file_readers_keep_nan_through_to_the_mask(tmp_path):
    """The loaders hand NaN vectors to VectorField, which keeps them as the mask."""
    data = np.ones((2, 3, 4, 3), np.float32)
    data[1, 2, 3] = np.nan
    data[0, 1, 2, 1] = np.nan
    expected = np.zeros((2, 3, 4), bool)
    expected[1, 2, 3] = expected[0, 1, 2] = True
    np.save(tmp_path / "f.npy", data)
    np.savez(tmp_path / "f.npz", velocity=data)
    flat = " ".join("nan" if np.isnan(v) else "1" for v in data.reshape(-1))
    (tmp_path / "f.vtk").write_text(
        "# vtk DataFile Version 3.0\nnan\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS 4 3 2\n"
        f"SPACING 1 1 1\nORIGIN 0 0 0\nPOINT_DATA 24\nVECTORS v float\n{flat}\n"
    )
    from _files import small_vti

    small_vti(
        tmp_path / "f.vti",
        f'<DataArray type="Float32" Name="v" NumberOfComponents="3" format="ascii">{flat}'
        "</DataArray>",
        shape=(2, 3, 4),
    )
    for name in ("f.npy", "f.npz", "f.vtk", "f.vti"):
        with pytest.warns(NonFiniteWarning, match="2 NaN nodes are kept"):
            field = lic3d.io.load(tmp_path / name)
        assert np.array_equal(field.obstacles, expected), name


def test_flow_stops_with_a_periodic_axis(renderer):
    """boundary="periodic" on x with the sphere centred on the seam x = 0 (half of it past the
    last node): streamlines along +x stop in front of its far half, the mask read in the period
    as the field is (GPU and reference)."""
    n = 24
    data = np.zeros((n, n, n, 3), np.float32)
    data[..., 0] = 1.0
    x = np.arange(n) / n  # one period of length 1: spacing 1 / n on x
    yz = np.linspace(0.0, 1.0, n)
    z, y, xx = np.meshgrid(yz, yz, x, indexing="ij")
    dx = np.minimum(xx, 1.0 - xx)  # the periodic distance to x = 0
    mask = dx**2 + (y - 0.5) ** 2 + (z - 0.5) ** 2 < 0.2**2
    field = VectorField(data, spacing=(1.0 / n, 1.0 / (n - 1), 1.0 / (n - 1)), obstacles=mask)
    points = np.array([[0.31, 0.5, 0.5], [0.45, 0.5, 0.5], [1.35, 0.5, 0.5]])  # the last: wraps
    opts = {**LIC, "boundary": ("periodic", "clamp", "clamp"), "interpolation": "exact"}
    for trace in (renderer.trace, reference.trace):
        end, _ = trace(field, points, obstacles="flow-stops", **opts)
        crossing = 19.5 / n  # between node 19 (fluid) and node 20 (solid) on the axis
        assert np.all((end[:, 0] >= crossing - STEP) & (end[:, 0] < crossing)), end
        through, _ = trace(field, points, **opts)
        assert np.all(through[:, 0] < 0.5)  # without the solid: through the seam, wrapped
    gpu_end, gpu_steps = renderer.trace(field, points, obstacles="flow-stops", **opts)
    ref_end, ref_steps = reference.trace(field, points, obstacles="flow-stops", **opts)
    assert np.array_equal(gpu_steps, ref_steps)
    np.testing.assert_allclose(gpu_end, ref_end, atol=1e-5)
    rho_gpu = renderer.probe(field, points, obstacles="flow-stops", **opts)
    rho_ref = reference.probe(field, points, obstacles="flow-stops", **opts)
    np.testing.assert_allclose(rho_gpu, rho_ref, atol=1e-5)
