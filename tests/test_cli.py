"""The command line's error handling: one line on stderr, exit status 2, output checked first.

Also :meth:`lic3d.Frame.save`: formats without alpha and atomic writes.
"""

from __future__ import annotations

import errno
import os
import re
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import moderngl
import numpy as np
import pytest
from PIL import Image

import lic3d
from lic3d import cli
from lic3d.gpu import GLUnavailableError, ShaderCompileError
from lic3d.gpu.session import INSTALL_HINT

TINY = ["render", "rotation", "--shape", "6", "--size", "12", "--lic-steps", "2"]


def _one_error_line(capsys) -> str:
    out, err = capsys.readouterr()
    assert out == ""
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("lic3d"), err
    return lines[0]


@pytest.fixture
def no_loading(monkeypatch):
    """Fail the test if the CLI gets as far as loading or rendering the field."""

    def load(args):
        raise AssertionError("the field was loaded before the options were checked")

    monkeypatch.setattr(cli, "_load_field", load)


# -- the output path is checked before anything is loaded or rendered ------------------------------
@pytest.mark.parametrize(
    ("out", "pattern"),
    [
        ("missing/x.png", "--out directory '{tmp}/missing' does not exist"),
        ("file.txt/x.png", "--out directory '{tmp}/file.txt' is not a directory"),
        (".", "--out must be a file name, not the directory '{tmp}/.'"),
        ("x.foo", "--out must end in one of .png, .tif, .tiff, .webp, .jpg, .jpeg, .bmp"),
        ("x", "--out must end in one of .png"),
        ("x.gif", "got '{tmp}/x.gif'"),
    ],
)
def test_bad_out_is_one_line_before_rendering(tmp_path, capsys, no_loading, out, pattern):
    (tmp_path / "file.txt").write_text("not a directory")
    assert cli.main(["render", "tornado", "--out", f"{tmp_path}/{out}"]) == 2
    line = _one_error_line(capsys)
    assert line.startswith("lic3d: error: --out "), line
    assert pattern.format(tmp=tmp_path) in line


def test_unwritable_out_directory_is_found_by_creating_a_file(tmp_path, capsys, monkeypatch):
    """As root, os.access says a read-only directory is writable: the check creates a file."""
    real = tempfile.TemporaryFile

    def refuse(*args, dir=None, **kwargs):
        if dir is not None and Path(dir) == tmp_path:
            raise PermissionError(errno.EACCES, "Permission denied", str(tmp_path))
        return real(*args, dir=dir, **kwargs)

    monkeypatch.setattr(tempfile, "TemporaryFile", refuse)
    monkeypatch.setattr(os, "access", lambda *args, **kwargs: True)
    monkeypatch.setattr(cli, "_load_field", lambda args: pytest.fail("loaded the field"))
    assert cli.main(["render", "tornado", "--out", str(tmp_path / "x.png")]) == 2
    line = _one_error_line(capsys)
    assert (
        line
        == f"lic3d: error: --out directory {str(tmp_path)!r} is not writable (Permission denied)"
    )


def test_out_onto_something_not_a_file_is_refused(tmp_path, capsys, no_loading):
    """A FIFO (or device) named like an image is not replaced by the rename of the save."""
    os.mkfifo(tmp_path / "pipe.png")
    assert cli.main(["render", "tornado", "--out", str(tmp_path / "pipe.png")]) == 2
    line = _one_error_line(capsys)
    assert (
        line
        == f"lic3d: error: --out {str(tmp_path / 'pipe.png')!r} exists and is not a regular file"
    )


def test_transparent_background_needs_an_alpha_format(tmp_path, capsys, no_loading):
    for background in ("none", "#ff000080"):
        argv = ["render", "tornado", "--out", str(tmp_path / "x.jpg"), "--background", background]
        assert cli.main(argv) == 2
        line = _one_error_line(capsys)
        assert line == (
            f"lic3d: error: --out {str(tmp_path / 'x.jpg')!r} is JPEG, which has no alpha "
            f"channel, so --background must be an opaque colour; got {background!r} (give a "
            f"colour such as 'black', or a .png, .tif, .tiff, .webp name)"
        )


def test_jpeg_and_bmp_output_are_composited_over_the_background(tmp_path, capsys):
    for name, background, colour in [
        ("x.jpg", "black", (0, 0, 0)),
        ("y.jpeg", "white", (255, 255, 255)),
        ("z.bmp", "#00ff00", (0, 255, 0)),
    ]:
        out = tmp_path / name
        argv = [*TINY, "--out", str(out), "--background", background, "--azimuth", "0"]
        # look past the field's edge: the corners show the background
        assert cli.main([*argv, "--distance", "30", "-q"]) == 0, capsys.readouterr().err
        with Image.open(out) as image:
            assert image.mode == "RGB" and image.size == (12, 12)
            assert image.format == ("BMP" if name.endswith("bmp") else "JPEG")
            corner = np.asarray(image)[0, 0].astype(int)
        np.testing.assert_allclose(corner, colour, atol=8)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.jpg", "y.jpeg", "z.bmp"]


# -- every error is one line, exit status 2 --------------------------------------------------------
SHADER_ERROR = (
    "compiling fullscreen.vert + raycast.frag with defines {'LIGHTING': 1} failed:\n"
    "0:12(3): error: `foo' undeclared\n--- raycast.frag ---\n   1 | #version 430\n   2 | void main"
)


@pytest.mark.parametrize(
    ("exc", "status", "expected"),
    [
        (ValueError("first line\nsecond line"), 2, "lic3d: error: first line second line"),
        (
            FileNotFoundError(errno.ENOENT, "No such file or directory", "f.npy"),
            2,
            "lic3d: error: [Errno 2] No such file or directory: 'f.npy'",
        ),
        (
            OSError(errno.ENOSPC, "No space left on device"),
            2,
            "lic3d: error: [Errno 28] No space left on device",
        ),
        (
            MemoryError("Unable to allocate 8.00 GiB for an array with shape (1024, 1024, 1024)"),
            2,
            "lic3d: error: out of memory: Unable to allocate 8.00 GiB for an array with shape "
            "(1024, 1024, 1024) (try a smaller --shape or --size)",
        ),
        (MemoryError(), 2, "lic3d: error: out of memory (try a smaller --shape or --size)"),
        (
            GLUnavailableError(f"{INSTALL_HINT}\n(underlying error: no EGL display)"),
            2,
            f"lic3d: error: {INSTALL_HINT} (underlying error: no EGL display)",
        ),
        (
            ShaderCompileError(SHADER_ERROR),
            2,
            "lic3d: error: compiling fullscreen.vert + raycast.frag with defines {'LIGHTING': 1} "
            "failed: 0:12(3): error: `foo' undeclared (rerun with --traceback for the shader "
            "source)",
        ),
        (RuntimeError("GL error 1282"), 2, "lic3d: error: GL error 1282"),
        (moderngl.Error("out of GPU memory"), 2, "lic3d: error: out of GPU memory"),
        (
            TypeError("unsupported operand"),
            2,
            "lic3d: error: unexpected TypeError: unsupported operand (rerun with --traceback or "
            "LIC3D_TRACEBACK=1 for the details)",
        ),
        (KeyboardInterrupt(), 130, "lic3d: interrupted"),
    ],
    ids=lambda v: type(v).__name__ if isinstance(v, BaseException) else None,
)
def test_every_error_is_one_line(tmp_path, capsys, monkeypatch, exc, status, expected):
    def fail(args):
        raise exc

    monkeypatch.delenv("LIC3D_TRACEBACK", raising=False)
    monkeypatch.setattr(cli, "_render", fail)
    monkeypatch.setattr(cli, "_info", lambda: fail(None))
    assert cli.main(["render", "tornado", "--out", str(tmp_path / "x.png")]) == status
    assert _one_error_line(capsys) == expected
    assert cli.main(["info"]) == status
    assert _one_error_line(capsys) == expected


def test_empty_messages_name_the_exception(capsys, monkeypatch):
    def fail():
        raise RuntimeError()

    monkeypatch.setattr(cli, "_info", fail)
    assert cli.main(["info"]) == 2
    assert _one_error_line(capsys) == "lic3d: error: RuntimeError"


@pytest.mark.parametrize("how", ["option", "option after the command", "environment"])
def test_traceback_on_request(tmp_path, capsys, monkeypatch, how):
    def fail(args):
        raise ValueError("deep down")

    monkeypatch.setattr(cli, "_render", fail)
    monkeypatch.delenv("LIC3D_TRACEBACK", raising=False)
    argv = ["render", "tornado", "--out", str(tmp_path / "x.png")]
    if how == "option":
        argv.insert(0, "--traceback")
    elif how == "option after the command":
        argv.append("--traceback")
    else:
        monkeypatch.setenv("LIC3D_TRACEBACK", "1")
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("Traceback (most recent call last):")
    assert "ValueError: deep down" in err


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (
            [],
            "lic3d: error: the following arguments are required: command (see lic3d --help)",
        ),
        (
            ["draw"],
            "lic3d: error: argument command: invalid choice: 'draw' (choose from 'render', "
            "'animate', 'info', 'slice')",
        ),
        (
            ["render"],
            "lic3d render: error: the following arguments are required: source, --out/-o "
            "(see lic3d render --help)",
        ),
        (
            ["render", "tornado", "-o", "x.png", "--size", "0x"],
            "lic3d render: error: argument --size: size must be N or WxH (512, 640x480); got '0x' "
            "(see lic3d render --help)",
        ),
        (
            ["render", "tornado", "-o", "x.png", "--integrator", "rk5"],
            "lic3d render: error: argument --integrator: invalid choice: 'rk5'",
        ),
        (
            ["render", "tornado", "-o", "x.png", "--lic-steps", "many"],
            "lic3d render: error: argument --lic-steps: invalid int value: 'many'",
        ),
        (
            ["render", "tornado", "-o", "x.png", "--colour", "red"],
            "lic3d render: error: unrecognized arguments: --colour red (see lic3d render --help)",
        ),
        (["info", "--verbose"], "lic3d info: error: unrecognized arguments: --verbose"),
    ],
)
def test_usage_errors_are_one_line(capsys, argv, expected):
    assert cli.main(argv) == 2
    assert _one_error_line(capsys).startswith(expected)


def test_help_returns_zero(capsys):
    assert cli.main(["render", "--help"]) == 0
    assert "usage: lic3d render" in capsys.readouterr().out


# -- numeric options are checked before loading, by their --option name ----------------------------
@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--shape", "1"], "--shape must be an integer in [2, 4096]; got 1"),
        (["--size", "20000x10"], "--size[0] (width) must be an integer in [1, 16384]; got 20000"),
        (["--lic-steps", "-1"], "--lic-steps must be an integer in [0, 4096]; got -1"),
        (["--lic-steps", "5000"], "--lic-steps must be an integer in [0, 4096]; got 5000"),
        (["--lic-step", "0"], "--lic-step must be > 0; got 0"),
        (["--noise-scale", "0"], "--noise-scale must be > 0; got 0"),
        (["--noise-scale", "nan"], "--noise-scale must be finite; got nan"),
        (["--ray-step=-inf"], "--ray-step must be finite; got -inf"),
        (["--ray-step", "-1"], "--ray-step must be > 0; got -1"),
        (["--time", "inf"], "--time must be finite; got inf"),
        (["--azimuth", "nan"], "--azimuth must be finite; got nan"),
        (["--elevation", "91"], "--elevation must be <= 90; got 91"),
        (["--fov", "0"], "--fov must be > 0; got 0"),
        (["--distance", "0"], "--distance must be > 0; got 0"),
        (["--distance=-1e-300"], "--distance must be > 0; got -1e-300"),
        (["--distance", "inf"], "--distance must be finite; got inf"),
        (["--fov", "inf"], "--fov must be finite; got inf"),
        (["--elevation", "-91"], "--elevation must be >= -90; got -91"),
        (["--colormap", "nope"], "--colormap must be one of magma"),
        (
            ["--background", "nope"],
            "--background must be 'none', a colour name such as 'black' or '#rrggbb'; got 'nope'",
        ),
    ],
)
def test_numeric_options_are_checked_before_loading(tmp_path, capsys, no_loading, args, expected):
    assert cli.main(["render", "tornado", "--out", str(tmp_path / "x.png"), *args]) == 2
    assert _one_error_line(capsys).startswith(f"lic3d: error: {expected}")


@pytest.mark.parametrize(
    ("option", "text", "expected"),
    [
        ("--spacing", "1,nan,1", "argument --spacing: must be finite numbers; got '1,nan,1'"),
        ("--spacing", "0,1,1", "argument --spacing: must be > 0; got '0,1,1'"),
        ("--origin", "inf", "argument --origin: must be finite numbers; got 'inf'"),
    ],
)
def test_file_geometry_options(tmp_path, capsys, option, text, expected):
    np.save(tmp_path / "f.npy", np.zeros((2, 2, 2, 3), np.float32))
    argv = ["render", str(tmp_path / "f.npy"), "--out", str(tmp_path / "x.png"), option, text]
    assert cli.main(argv) == 2
    assert expected in _one_error_line(capsys)


def test_field_dependent_limits_name_the_option(tmp_path, capsys):
    argv = [*TINY, "--out", str(tmp_path / "x.png"), "-q"]
    assert cli.main([*argv, "--noise-scale", "1e-6"]) == 2
    line = _one_error_line(capsys)
    assert line.startswith("lic3d: error: --ray-step must be >= "), line
    assert line.endswith("(--noise-scale, the default: pass a larger one)"), line
    assert not list(tmp_path.iterdir())


def _render_options() -> set[str]:
    """Every option string of ``lic3d render`` (and the top-level parser)."""
    parser = cli._parser()
    options = set()
    for p in (parser, parser.commands["render"]):
        for action in p._actions:
            options.update(action.option_strings)
    return options


@pytest.mark.parametrize(
    "args",
    [
        ["--spacing", "1e-20", "--distance", "5e-19"],
        ["--distance", "5e-19", "--fov", "1e-300", "--orthographic"],
        ["--distance", "1e300", "--orthographic"],
    ],
)
def test_only_field_free_options_are_checked_before_loading(tmp_path, capsys, monkeypatch, args):
    """A --distance or --fov that is fine for some field is not judged against a unit box."""

    def load(args):
        raise ValueError("reached the loading")

    monkeypatch.setattr(cli, "_load_field", load)
    assert cli.main(["render", "tornado", "--out", str(tmp_path / "x.png"), *args]) == 2
    assert _one_error_line(capsys) == "lic3d: error: reached the loading"


def test_camera_is_built_from_the_loaded_field(tmp_path, capsys):
    """As in the API (Camera.orbit(field, distance=5e-19)): the distance is the field's."""
    path = tmp_path / "small.npy"
    np.save(path, lic3d.datasets.tornado((6, 6, 6)).data)
    out = tmp_path / "x.png"
    argv = ["render", str(path), "--out", str(out), "--size", "8", "--lic-steps", "2", "-q"]
    assert cli.main([*argv, "--spacing", "1e-20", "--distance", "5e-19"]) == 0, capsys.readouterr()
    with Image.open(out) as image:
        assert image.size == (8, 8)


@pytest.mark.filterwarnings("default")
@pytest.mark.parametrize(
    "args",
    [["--fov", "1e-300"], ["--orthographic", "--distance", "1e300"], ["--spacing", "1e200"]],
)
def test_extreme_cameras_give_lines_naming_real_options(tmp_path, capsys, args):
    """Whatever the library makes of an extreme camera, stderr is lines of ``lic3d: ...`` and
    every --option they name is one of the command's."""
    path = tmp_path / "small.npy"
    np.save(path, lic3d.datasets.tornado((6, 6, 6)).data)
    argv = ["render", str(path), "--out", str(tmp_path / "x.png"), "--size", "8", "-q", *args]
    status = cli.main([*argv, "--lic-steps", "2"])
    out, err = capsys.readouterr()
    assert out == "" and "Traceback" not in err
    lines = err.splitlines()
    assert all(line.startswith("lic3d: ") for line in lines), err
    assert (status == 2) == any(line.startswith("lic3d: error: ") for line in lines), err
    named = set(re.findall(r"--[a-z][a-z_-]*", err))
    assert named <= _render_options(), err


TINY_CAMERA = "(--azimuth 30, --elevation 20, --distance 5, --fov 30)"


@pytest.mark.parametrize(
    ("args", "message", "expected"),
    [
        (
            [],
            "distance must be finite; got inf",
            "--distance must be finite; got inf (the default: the distance that frames the field "
            "in the --fov of 30 degrees)",
        ),
        (
            ["--distance", "5"],
            "view_up [0.0, 0.0, 1.0] is parallel to the view direction [0.0, 0.0, 0.0]; choose a "
            "view_up perpendicular to focal_point - position",
            f"cannot place the camera {TINY_CAMERA}: view_up [0.0, 0.0, 1.0] is parallel to the "
            "view direction [0.0, 0.0, 0.0]; choose a view_up perpendicular to focal_point - "
            "position",
        ),
        (
            ["--distance", "5"],
            "focal_point must differ from position; both are [0.5, 0.5, 0.5]",
            f"cannot place the camera {TINY_CAMERA}: focal_point must differ from position; "
            "both are [0.5, 0.5, 0.5]",
        ),
        (
            ["--distance", "5", "--orthographic"],
            "parallel_scale must be > 0; got 0",
            "cannot place the camera (--azimuth 30, --elevation 20, --distance 5, --fov 30, "
            "--orthographic): parallel_scale must be > 0; got 0",
        ),
    ],
)
def test_camera_errors_name_options_and_invent_none(
    tmp_path, capsys, monkeypatch, args, message, expected
):
    """A message that starts with a keyword an option sets gets the option's name; any other
    camera message is the library's, after the options it came from."""

    def orbit(field, **kwargs):
        raise ValueError(message)

    monkeypatch.setattr(lic3d.Camera, "orbit", orbit)
    assert cli.main([*TINY, "--out", str(tmp_path / "x.png"), *args]) == 2
    assert _one_error_line(capsys) == f"lic3d: error: {expected}"


@pytest.mark.parametrize(
    ("message", "expected"),
    [
        (
            "lic_step must be between 1 and 2 world units; got 3 (noise_scale, the default)",
            "--lic-step must be between 1 and 2 world units; got 3 (--noise-scale, the default)",
        ),
        ("interpolation must be one of 'hardware', 'exact'", None),
        ("the distance between samples is too small", None),
        ("a narrow fov is prose here, not a keyword", None),
    ],
)
def test_render_errors_are_the_librarys_with_option_names(
    tmp_path, capsys, monkeypatch, message, expected
):
    """Keywords that options set become the options; any other message passes unchanged."""

    def render(self, field, **options):
        raise ValueError(message)

    monkeypatch.setattr(lic3d.Renderer, "render", render)
    assert cli.main([*TINY, "--out", str(tmp_path / "x.png")]) == 2
    assert _one_error_line(capsys) == f"lic3d: error: {expected or message}"


# -- warnings are one line each --------------------------------------------------------------------
@pytest.mark.filterwarnings("default")
def test_nonfinite_warning_is_one_line(tmp_path, capsys):
    path = tmp_path / "nan.npy"
    data = np.zeros((2, 2, 2, 3), np.float32)
    data[0, 0, 0, 0] = np.nan
    np.save(path, data)
    out = tmp_path / "x.png"
    shown = warnings.showwarning
    assert (
        cli.main(["render", str(path), "--out", str(out), "--size", "8", "--lic-steps", "2"]) == 0
    )
    assert warnings.showwarning is shown  # main restores it: the library's warnings are unchanged
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert lines[0] == (
        f"lic3d: warning: {path}: 1 of 8 vectors have NaN or Inf components; they are treated as "
        "zero velocity (no flow); the 1 NaN nodes are kept as the obstacle mask "
        "(VectorField.obstacles): pass obstacles='flow-stops' or 'show' to stop the streamlines "
        "at them or to draw them as a body"
    )
    assert len(lines) == 2 and lines[1].startswith(f"wrote {out} "), captured.err


def _warning_render(self, field, *, progress=None, **options):
    if progress is not None:
        progress(1, 2)
    with np.errstate(over="warn"):
        np.array([1e39]).astype(np.float32)  # numpy: overflow encountered in cast
    warnings.warn("two\n  lines", UserWarning, stacklevel=1)
    if progress is not None:
        progress(2, 2)
    return lic3d.Frame(np.zeros((12, 12, 4), np.float32), {"gl_renderer": "stub"})


@pytest.mark.filterwarnings("default")
def test_numpy_and_multiline_warnings_are_one_line_each(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(lic3d.Renderer, "render", _warning_render)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)  # the progress line is ended first
    out = tmp_path / "x.png"
    assert cli.main([*TINY, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.startswith(
        "\rrendering  50%\nlic3d: warning: overflow encountered in cast\n"
        "lic3d: warning: two lines\n\rrendering 100%\n"
    ), err
    assert err.splitlines()[-1].startswith(f"wrote {out} (12x12"), err


@pytest.mark.filterwarnings("default")
def test_warnings_keep_their_source_with_traceback(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(lic3d.Renderer, "render", _warning_render)
    assert cli.main([*TINY, "--out", str(tmp_path / "x.png"), "--traceback", "-q"]) == 0
    err = capsys.readouterr().err
    assert "RuntimeWarning: overflow encountered in cast" in err
    assert "UserWarning: two" in err


@pytest.mark.filterwarnings("error")
def test_a_warning_made_an_error_says_so(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(lic3d.Renderer, "render", _warning_render)
    assert cli.main([*TINY, "--out", str(tmp_path / "x.png"), "-q"]) == 2
    assert _one_error_line(capsys) == (
        "lic3d: error: overflow encountered in cast (a RuntimeWarning, which the warnings filter "
        "turns into an error)"
    )


# -- the source -----------------------------------------------------------------------------------
def test_missing_source_file_is_the_os_error(tmp_path, capsys):
    """io.load's FileNotFoundError names the file: no second, earlier check with its own words."""
    path = tmp_path / "missing.npy"
    assert cli.main(["render", str(path), "--out", str(tmp_path / "x.png")]) == 2
    assert (
        _one_error_line(capsys)
        == f"lic3d: error: [Errno 2] No such file or directory: {str(path)!r}"
    )


# -- the output file disappears during the render -------------------------------------------------
def test_save_error_names_the_out_file(tmp_path, capsys, monkeypatch):
    directory = tmp_path / "d"
    directory.mkdir()
    out = directory / "x.png"

    def render(self, field, **options):
        directory.rmdir()  # the directory goes while the image renders
        return lic3d.Frame(np.zeros((12, 12, 4), np.float32))

    monkeypatch.setattr(lic3d.Renderer, "render", render)
    assert cli.main([*TINY, "--out", str(out), "-q"]) == 2
    assert (
        _one_error_line(capsys)
        == f"lic3d: error: [Errno 2] No such file or directory: {str(out)!r}"
    )


# -- progress --------------------------------------------------------------------------------------
def test_progress_on_a_tty_and_errors_after_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    out = tmp_path / "x.png"
    assert cli.main([*TINY, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "\rrendering 100%\n" in err and f"wrote {out} (12x12" in err

    def render(self, field, *, progress, **options):
        progress(1, 2)
        raise MemoryError()

    monkeypatch.setattr(lic3d.Renderer, "render", render)
    assert cli.main([*TINY, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert (
        err == "\rrendering  50%\nlic3d: error: out of memory (try a smaller --shape or --size)\n"
    )


# -- the module entry point ------------------------------------------------------------------------
def test_module_entry_point_prints_one_line_and_exits_2(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(Path(lic3d.__file__).parents[1])}
    env.pop("LIC3D_TRACEBACK", None)
    for argv in (
        ["render", "tornado", "--out", str(tmp_path / "missing" / "x.png")],
        ["render", "tornado", "--size", "0"],
    ):
        result = subprocess.run(
            [sys.executable, "-m", "lic3d", *argv], capture_output=True, text=True, env=env
        )
        assert result.returncode == 2, result.stderr
        assert result.stdout == "" and "Traceback" not in result.stderr
        assert len(result.stderr.splitlines()) == 1, result.stderr


# -- Frame.save ------------------------------------------------------------------------------------
def _half_transparent() -> lic3d.Frame:
    pixels = np.zeros((4, 6, 4), np.float32)
    pixels[:, :3] = (1.0, 0.0, 0.0, 1.0)  # left half opaque red, right half transparent
    return lic3d.Frame(pixels)


def test_frame_save_keeps_alpha_where_the_format_has_it(tmp_path):
    frame = _half_transparent()
    for name in ("x.png", "x.tif", "x.TIFF"):
        frame.save(tmp_path / name)
        with Image.open(tmp_path / name) as image:
            assert image.mode == "RGBA"
            np.testing.assert_array_equal(np.asarray(image), frame.rgba)
    frame.save(tmp_path / "w.webp", lossless=True)  # Pillow keywords pass through
    with Image.open(tmp_path / "w.webp") as image:
        assert image.mode == "RGBA"
        np.testing.assert_array_equal(np.asarray(image)[..., 3], frame.rgba[..., 3])


def test_frame_save_composites_where_the_format_has_no_alpha(tmp_path):
    frame = _half_transparent()
    frame.save(tmp_path / "x.jpg", quality=100, subsampling=0)
    frame.save(tmp_path / "y.jpg", background="white", quality=100, subsampling=0)
    frame.save(tmp_path / "z.png", background="#0000ff")  # an explicit background: any format
    with Image.open(tmp_path / "x.jpg") as image:
        assert image.mode == "RGB" and image.format == "JPEG"
        np.testing.assert_allclose(np.asarray(image)[1, [0, 5]], [[255, 0, 0], [0, 0, 0]], atol=6)
    with Image.open(tmp_path / "y.jpg") as image:
        np.testing.assert_allclose(np.asarray(image)[1, 5], [255, 255, 255], atol=6)
    with Image.open(tmp_path / "z.png") as image:
        np.testing.assert_array_equal(
            np.asarray(image)[1, [0, 5]], [[255, 0, 0, 255], [0, 0, 255, 255]]
        )


def test_frame_save_format_keyword(tmp_path):
    _half_transparent().save(tmp_path / "x.data", format="jpeg")
    with Image.open(tmp_path / "x.data") as image:
        assert image.format == "JPEG" and image.mode == "RGB"


def test_frame_save_is_atomic(tmp_path, monkeypatch):
    """A save that fails half way (here: the disk fills up) leaves the old file as it was."""
    path = tmp_path / "x.png"
    path.write_bytes(b"the old image")

    def full_disk(self, fp, *args, **kwargs):
        fp.write(b"\x89PNG half an image")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Image.Image, "save", full_disk)
    with pytest.raises(OSError, match="No space left on device"):
        _half_transparent().save(path)
    assert path.read_bytes() == b"the old image"
    assert [p.name for p in tmp_path.iterdir()] == ["x.png"]


def test_frame_save_file_mode_and_symlinks(tmp_path):
    frame = _half_transparent()
    umask = os.umask(0o022)
    try:
        frame.save(tmp_path / "new.png")
        (tmp_path / "old.png").write_bytes(b"")
        (tmp_path / "old.png").chmod(0o640)
        frame.save(tmp_path / "old.png")
    finally:
        os.umask(umask)
    assert (tmp_path / "new.png").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "old.png").stat().st_mode & 0o777 == 0o640
    (tmp_path / "link.png").symlink_to(tmp_path / "old.png")
    frame.save(tmp_path / "link.png")
    assert (tmp_path / "link.png").is_symlink()
    with Image.open(tmp_path / "old.png") as image:
        assert image.size == (6, 4)


def test_frame_save_errors_name_the_path_not_the_temporary_file(tmp_path):
    frame = _half_transparent()
    missing = tmp_path / "missing" / "x.png"
    with pytest.raises(FileNotFoundError) as info:
        frame.save(missing)
    assert info.value.filename == str(missing) and ".tmp" not in str(info.value)
    assert str(info.value) == f"[Errno 2] No such file or directory: {str(missing)!r}"
    (tmp_path / "adir.png").mkdir()
    with pytest.raises(IsADirectoryError) as info:
        frame.save(tmp_path / "adir.png")
    assert str(info.value) == f"[Errno 21] Is a directory: {str(tmp_path / 'adir.png')!r}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir.png"]


def test_frame_save_rename_error_names_the_path(tmp_path, monkeypatch):
    def refuse(source, target):
        raise PermissionError(errno.EACCES, "Permission denied", source, target)

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(PermissionError) as info:
        _half_transparent().save(tmp_path / "x.png")
    assert str(info.value) == f"[Errno 13] Permission denied: {str(tmp_path / 'x.png')!r}"
    assert not list(tmp_path.iterdir())  # the temporary file is gone


def test_frame_save_keeps_pillows_own_errors(tmp_path, monkeypatch):
    def refuse(self, fp, *args, **kwargs):
        raise OSError("cannot write mode RGBA as JPEG")  # Pillow's, with no errno

    monkeypatch.setattr(Image.Image, "save", refuse)
    with pytest.raises(OSError, match=r"^cannot write mode RGBA as JPEG$"):
        _half_transparent().save(tmp_path / "x.png")
    assert not list(tmp_path.iterdir())


def test_frame_save_refuses_keywords_pillow_would_ignore(tmp_path):
    """Pillow ignores keywords it does not know: a typo would silently give the default."""
    frame = _half_transparent()
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'qualty' for JPEG; did you"):
        frame.save(tmp_path / "x.jpg", qualty=95)
    with pytest.raises(TypeError, match=r"'lossless' for PNG"):
        frame.save(tmp_path / "x.png", lossless=True)  # a WebP option
    assert not list(tmp_path.iterdir())
    frame.save(tmp_path / "x.tif", compression="tiff_deflate", dpi=(72, 72))
    with Image.open(tmp_path / "x.tif") as image:
        assert image.info["compression"] == "tiff_adobe_deflate"


def test_length_limits_follow_the_field(tmp_path, capsys):
    """The limits of --noise-scale are relative to the field's extent: 1e25 is fine for a field
    of extent 1e30 and refused, with the limits, for a unit one."""
    path = tmp_path / "big.npy"
    np.save(path, lic3d.datasets.tornado((8, 8, 8)).data)
    out = str(tmp_path / "x.png")
    args = ["render", str(path), "--out", out, "--size", "8", "--quiet"]
    assert cli.main([*args, "--spacing", "1e29", "--noise-scale", "1e27"]) == 0
    assert cli.main([*args, "--noise-scale", "1e25"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("lic3d: error: --noise-scale must be between 7e-06 and 7e+06"), err


# -- kernels and stepping -----------------------------------------------------------------------
def test_cli_kernel_normalize_orientation_reach_the_renderer(tmp_path):
    """--kernel asymmetric:F,B, --no-normalize and --orientation line give the library's image,
    and a .npy or text file of the Gaussian weights the default one."""
    field = lic3d.datasets.tornado((12, 12, 12))
    common = ["render", "tornado", "--shape", "12", "--size", "24", "--lic-steps", "4", "-q"]
    opts = dict(size=24, lic_steps=4, background="black")

    def cli_image(*extra):
        out = tmp_path / "x.png"
        assert cli.main([*common, *extra, "--out", str(out)]) == 0
        return np.asarray(Image.open(out).convert("RGB"))

    options = ["--kernel", "asymmetric:0.4,0.1", "--no-normalize", "--orientation", "line"]
    frame = lic3d.render(
        field, kernel=lic3d.kernels.asymmetric(forward=0.4, backward=0.1), normalize=False,
        orientation="line", **opts,
    )  # fmt: skip
    np.testing.assert_array_equal(cli_image(*options), frame.rgba[..., :3])
    default = lic3d.render(field, **opts).rgba[..., :3]
    assert not np.array_equal(frame.rgba[..., :3], default)
    w = lic3d.kernels.weights("gaussian", 4)
    np.save(tmp_path / "w.npy", w)
    np.savetxt(tmp_path / "w.txt", w)
    np.savetxt(tmp_path / "w.csv", w[None], delimiter=",")
    for name in ("w.npy", "w.txt", "w.csv"):
        np.testing.assert_array_equal(cli_image("--kernel", str(tmp_path / name)), default)


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (
            ["--kernel", "triangle"],
            "argument --kernel: must be one of gaussian, box, tent, asymmetric[:FORWARD,BACKWARD] "
            "or a .npy, .txt or .csv file of 2 * --lic-steps + 1 weights; got 'triangle'",
        ),
        (
            ["--kernel", "asymmetric:0.3"],
            "argument --kernel: asymmetric takes FORWARD,BACKWARD (fractions of the streak's "
            "half-length, e.g. asymmetric:0.33,0.08); got 'asymmetric:0.3'",
        ),
        (
            ["--kernel", "asymmetric:-1,0.1"],
            "argument --kernel: asymmetric: forward must be >= 0; got -1",
        ),
        (["--kernel", "missing.npy"], "argument --kernel: cannot read kernel weights from"),
        (["--orientation", "director"], "argument --orientation: invalid choice: 'director'"),
    ],
)
def test_cli_kernel_usage_errors(capsys, args, expected):
    assert cli.main(["render", "tornado", "-o", "x.png", *args]) == 2
    assert expected in _one_error_line(capsys)


def test_cli_kernel_file_of_the_wrong_length(tmp_path, capsys):
    np.save(tmp_path / "w.npy", np.ones(11))
    out = str(tmp_path / "x.png")
    argv = [*TINY, "--kernel", str(tmp_path / "w.npy"), "--out", out, "-q"]
    assert cli.main(argv) == 2
    assert _one_error_line(capsys) == (
        "lic3d: error: kernel has 11 weights; --lic-steps=2 needs 2 * 2 + 1 = 5 (pass "
        "--lic-steps=5 for these)"
    )
    bad = tmp_path / "bad.txt"
    bad.write_text("1 nan 1\n")
    assert cli.main([*TINY, "--kernel", str(bad), "--out", out]) == 2
    assert "cannot read kernel weights from" in _one_error_line(capsys)


# -- lic3d animate -------------------------------------------------------------------------------
ANIM = ["animate", "rotation", "--shape", "6", "--size", "12", "--lic-steps", "2"]


@pytest.mark.parametrize(
    ("args", "frames"),
    [
        (["--frames", "3"], 3),
        (["--frames", "2", "--motion", "both", "--waves", "1"], 2),
        (["--frames", "2", "--motion", "time", "--time-step", "30"], 2),
    ],
)
def test_animate_writes_every_frame(tmp_path, capsys, args, frames):
    out = tmp_path / "a.gif"
    argv = [*ANIM, *args, "-o", str(out), "-q"]
    if "time" in args:
        argv[1] = "tornado"
    assert cli.main(argv) == 0
    assert capsys.readouterr() == ("", "")
    with Image.open(out) as im:
        assert im.n_frames == frames and im.size == (12, 12)
        pixels = []
        for k in range(frames):
            im.seek(k)
            pixels.append(np.asarray(im.convert("RGB"), dtype=float))
    assert np.abs(pixels[0] - pixels[-1]).max() > 0  # something moves


def test_animate_orbit_starts_where_render_looks(tmp_path):
    """The first frame of the orbit is the image of render with the same options."""
    common = ["rotation", "--shape", "8", "--size", "16", "--lic-steps", "3", "--azimuth", "70"]
    assert cli.main(["animate", *common, "--frames", "2", "-o", str(tmp_path / "a.png"), "-q"]) == 0
    assert cli.main(["render", *common, "-o", str(tmp_path / "r.png"), "-q"]) == 0
    with Image.open(tmp_path / "a.png") as a, Image.open(tmp_path / "r.png") as r:
        assert np.array_equal(np.asarray(a.convert("RGBA")), np.asarray(r.convert("RGBA")))


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["-o", "{tmp}/x.jpg"], "--out must end in one of .gif, .png, .apng, .webp, .mp4"),
        (["-o", "{tmp}/no/x.gif"], "--out directory '{tmp}/no' does not exist"),
        (["--frames", "0", "-o", "{tmp}/x.gif"], "--frames must be an integer in [1, 100000]"),
        (["--fps", "0", "-o", "{tmp}/x.gif"], "--fps must be > 0; got 0"),
        (["--motion", "time", "-o", "{tmp}/x.gif"], "--motion time animates the time steps of"),
        (
            ["--motion", "flow", "--kernel", "box", "-o", "{tmp}/x.gif"],
            "--motion flow animates a ripple kernel, which replaces --kernel",
        ),
        (
            ["--background", "none", "-o", "{tmp}/x.gif"],
            "has no alpha channel, so --background must be an opaque colour",
        ),
    ],
)
def test_animate_errors_are_one_line_before_loading(tmp_path, capsys, no_loading, args, expected):
    argv = [*ANIM, *(a.replace("{tmp}", str(tmp_path)) for a in args)]
    assert cli.main(argv) == 2
    assert expected.replace("{tmp}", str(tmp_path)) in _one_error_line(capsys)


def test_info_prints_the_drivers_answers(capsys):
    """lic3d info queries the context while it is current: real names and limits, not the
    empty strings and zeros a context that is current nowhere gives."""
    assert cli.main(["info"]) == 0
    lines = dict(line.split(": ", 1) for line in capsys.readouterr().out.splitlines())
    assert lines["GL_RENDERER"].strip() and lines["GL_VERSION"].strip()
    assert int(lines["GL_MAX_TEXTURE_SIZE"]) >= 1024
    assert int(lines["GL_MAX_TEXTURE_IMAGE_UNITS"]) >= 16


def test_render_method_slicing_and_target_format(tmp_path, capsys):
    """--method slicing renders the image the library's slicing renderer draws; --target-format
    is the slicing renderer's and names itself when misused."""
    out = tmp_path / "slab.png"
    argv = ["render", "abc", "--shape", "12", "--size", "24", "--lic-steps", "4", "-q"]
    assert cli.main([*argv, "--method", "slicing", "--out", str(out)]) == 0
    field = lic3d.datasets.abc(12)
    with lic3d.Renderer(size=(24, 24)) as r:
        direct = r.render(field, method="slicing", lic_steps=4, background="black")
        ray = r.render(field, lic_steps=4, background="black")
    with Image.open(out) as image:
        written = np.asarray(image.convert("RGBA"))
    assert np.abs(written.astype(int) - np.asarray(direct.rgba, int)).max() <= 1
    assert np.abs(written.astype(int) - np.asarray(ray.rgba, int)).max() > 1  # not the ray caster
    assert cli.main([*argv, "--target-format", "rgba8", "--out", str(out)]) == 2
    line = _one_error_line(capsys)
    assert "--target-format is the blending target of method='slicing'" in line
