"""The ``lic3d`` command line: ``lic3d render ...`` and ``lic3d info``.

Every error is one line on stderr, ``lic3d: error: ...``, and exit status 2 (130 for Ctrl-C);
every warning one line, ``lic3d: warning: ...``. ``--traceback`` or the environment variable
``LIC3D_TRACEBACK=1`` prints the traceback of an error, and a warning's source line, instead.
The output path and what does not depend on the field (types, signs, unit-free ranges) are
checked before anything is loaded; the camera and the lengths, whose limits are relative to the
field, once it is loaded, before anything is rendered.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import tempfile
import time
import traceback
import warnings
from pathlib import Path
from types import SimpleNamespace

import moderngl
import numpy as np

from . import _validate, datasets, io, kernels, transfer
from .animation import ANIMATION_FORMATS, MAX_FRAMES, MOTIONS
from .animation import _format as animation_format
from .boundary import BOUNDARIES, framed
from .camera import Camera
from .clipping import resolve_clipping
from .contrast import CONTRASTS, resolve_contrast
from .field import TEXTURE_FORMATS, VectorField
from .frame import ALPHA_FORMATS, SAVE_FORMATS, image_format, save_suffixes
from .gpu import ShaderCompileError
from .importance import COLOR_BY, IMPORTANCES, check_color_range, resolve_importance
from .kernels import KERNELS
from .lighting import LIGHTINGS
from .obstacles import OBSTACLE_MODES, resolve_obstacle_color
from .options import (
    COLOR_MODES,
    INTEGRATORS,
    MAX_LIC_STEPS,
    METHODS,
    NOISE_MODES,
    ORIENTATIONS,
    TARGET_FORMATS,
    resolve_background,
    resolve_color_mode,
    resolve_render,
)
from .slices import AXES, DEFAULT_SLICE_SIDE, SLICE_MODES, resolve_slices, slice_view
from .transfer import PRESETS

DATASETS = {name: getattr(datasets, name) for name in datasets.NAMES}
#: datasets whose ``time`` argument ``--time`` sets
TIMED = ("tornado", "double_gyre")
#: datasets of one period, sampled with ``endpoint=False`` under a periodic ``--boundary``
PERIODIC = ("abc", "taylor_green")


def _size(text: str) -> tuple[int, int]:
    parts = text.lower().replace(",", "x").split("x")
    try:
        values = [int(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"size must be N or WxH (512, 640x480); got {text!r}"
        ) from None
    if len(values) == 1:
        values *= 2
    if len(values) != 2 or min(values) < 1:
        raise argparse.ArgumentTypeError(f"size must be N or WxH with positive N; got {text!r}")
    return values[0], values[1]


def _floats3(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected 1 or 3 comma-separated numbers; got {text!r}"
        ) from None
    if len(values) not in (1, 3):
        raise argparse.ArgumentTypeError(f"expected 1 or 3 comma-separated numbers; got {text!r}")
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"must be finite numbers; got {text!r}")
    return values if len(values) == 3 else values * 3


def _floats2(text: str) -> tuple[float, float]:
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 2:
        raise argparse.ArgumentTypeError(f"expected 2 comma-separated numbers LO,HI; got {text!r}")
    return values[0], values[1]


def _floats6(text: str) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 6 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected 6 comma-separated finite numbers; got {text!r}")
    return values[:3], values[3:]


def _floats_n(text: str, n: int) -> tuple[float, ...]:
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        values = ()
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(
            f"expected {n} comma-separated finite numbers; got {text!r}"
        )
    return values


def _extent(text: str) -> tuple[float, ...]:
    """``lic3d slice --extent W,H``."""
    return _floats_n(text, 2)


def _slice_size(text: str) -> int | tuple[int, int]:
    """``lic3d slice --size``: N (the longer side) or WxH."""
    if "x" in text.lower() or "," in text:
        return _size(text)
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"size must be N or WxH with positive N; got {text!r}")
    return value


def _slice_spec(text: str) -> dict:
    """``--slice``: ``AXIS=F`` or ``PX,PY,PZ,NX,NY,NZ``, optionally ``:MODE``."""
    spec, _, mode = text.partition(":")
    mode = mode or "volume"
    if mode not in SLICE_MODES:
        raise argparse.ArgumentTypeError(
            f"the mode after ':' must be one of {', '.join(SLICE_MODES)}; got {text!r}"
        )
    axis, eq, position = spec.partition("=")
    if eq:
        try:
            fraction = float(position)
        except ValueError:
            fraction = math.nan
        if axis not in AXES or not 0.0 <= fraction <= 1.0:
            raise argparse.ArgumentTypeError(
                f"expected AXIS=F with AXIS x, y or z and F in [0, 1]; got {text!r}"
            )
        return {"axis": axis, "position": fraction, "mode": mode}
    point, normal = _floats6(spec)
    return {"point": point, "normal": normal, "mode": mode}


def _tiles(text: str) -> int | tuple[int, int]:
    try:
        values = tuple(int(p) for p in text.lower().split("x"))
    except ValueError:
        values = ()
    if len(values) not in (1, 2):
        raise argparse.ArgumentTypeError(f"expected N or AxD tiles (8, 16x8); got {text!r}")
    return values[0] if len(values) == 1 else (values[0], values[1])


def _boundary(text: str) -> str | tuple[str, ...]:
    """``--boundary``: clamp, periodic, or X,Y,Z of them (lic3d.boundary)."""
    parts = tuple(p.strip() for p in text.lower().split(","))
    if len(parts) not in (1, 3) or not all(p in BOUNDARIES for p in parts):
        raise argparse.ArgumentTypeError(
            f"expected clamp, periodic or 3 comma-separated of them for x,y,z "
            f"(periodic,periodic,clamp); got {text!r}"
        )
    return parts[0] if len(parts) == 1 else parts


def _spacing(text: str) -> tuple[float, ...]:
    values = _floats3(text)
    if min(values) <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0; got {text!r}")
    return values


def _kernel(text: str):
    """``--kernel``: a name, ``asymmetric`` or ``asymmetric:FORWARD,BACKWARD``, or a .npy or text
    file of 2 lic_steps + 1 weights (its length is checked once --lic-steps is known)."""
    if text in KERNELS:
        return text
    name, _, params = text.partition(":")
    if name == "asymmetric":
        try:
            values = [float(p) for p in params.split(",")] if params else []
            if len(values) not in (0, 2):
                raise ValueError
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"asymmetric takes FORWARD,BACKWARD (fractions of the streak's half-length, e.g. "
                f"asymmetric:0.33,0.08); got {text!r}"
            ) from None
        try:
            return kernels.asymmetric(**dict(zip(("forward", "backward"), values, strict=False)))
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"asymmetric: {exc}") from None
    path = Path(text)
    if path.suffix.lower() not in (".npy", ".txt", ".csv"):
        raise argparse.ArgumentTypeError(
            f"must be one of {', '.join(KERNELS)}, asymmetric[:FORWARD,BACKWARD] or a .npy, .txt "
            f"or .csv file of 2 * --lic-steps + 1 weights; got {text!r}"
        )
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            weights = np.load(path, allow_pickle=False)
        else:  # any layout of numbers: read in order
            weights = np.ravel(np.loadtxt(path, delimiter="," if suffix == ".csv" else None))
        return kernels.as_kernel(weights)
    except (OSError, ValueError) as exc:
        raise argparse.ArgumentTypeError(
            f"cannot read kernel weights from {text!r}: {exc}"
        ) from None


class UsageError(Exception):
    """A command line argparse rejects; the message is the one line to print."""


class _Parser(argparse.ArgumentParser):
    #: the parsers of the commands, by name (on the top-level parser)
    commands: dict[str, _Parser]

    def error(self, message: str):  # argparse prints the usage and the message, then exits
        raise UsageError(f"{self.prog}: error: {message} (see {self.prog} --help)")


def _parser() -> _Parser:
    parser = _Parser(
        prog="lic3d",
        description="Output-sensitive 3D line integral convolution on the GPU.",
        epilog="Errors are one line on stderr and exit status 2; --traceback or "
        "LIC3D_TRACEBACK=1 prints the traceback.",
    )
    tb_help = "print the traceback of an error (also: environment variable LIC3D_TRACEBACK=1)"
    parser.add_argument("--traceback", action="store_true", help=tb_help)
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a dataset or a field file to an image")
    r.add_argument(
        "source",
        help=f"a dataset name ({', '.join(DATASETS)}) or a vector-field file: .npy holding "
        "(nz, ny, nx, 3) data, .npz (key 'velocity', optional 'spacing', 'origin'), VTK XML "
        "ImageData .vti or legacy VTK .vtk (STRUCTURED_POINTS); see lic3d.io.load",
    )
    alpha = ", ".join(x for x, f in SAVE_FORMATS.items() if f in ALPHA_FORMATS)
    r.add_argument(
        "--out",
        "-o",
        required=True,
        help=f"output image: {', '.join(SAVE_FORMATS)}; {alpha} keep transparency (checked "
        "before rendering; written atomically)",
    )
    r.add_argument("--size", type=_size, default=(512, 512), help="N or WxH pixels (512)")
    r.add_argument("--shape", type=int, default=128, help="nodes per axis of a dataset (128)")
    r.add_argument(
        "--time", type=float, default=0.0, help="time of the tornado (frame) or double_gyre (0)"
    )
    r.add_argument(
        "--array", default=None, help="array of a .npz/.vti/.vtk file (default: its vectors)"
    )
    r.add_argument(
        "--spacing",
        type=_spacing,
        default=None,
        help="dx,dy,dz of a file's grid, overriding the file's own (.npy: 1)",
    )
    r.add_argument(
        "--origin",
        type=_floats3,
        default=None,
        help="x,y,z of a file's first node, overriding the file's own (.npy: 0)",
    )
    r.add_argument("--azimuth", type=float, default=30.0, help="degrees about z (30)")
    r.add_argument("--elevation", type=float, default=20.0, help="degrees above xy (20)")
    r.add_argument(
        "--distance", type=float, default=None, help="camera distance (frames the field)"
    )
    r.add_argument("--fov", type=float, default=30.0, help="vertical field of view, degrees (30)")
    r.add_argument("--orthographic", action="store_true", help="parallel projection")
    r.add_argument("--lic-steps", type=int, default=None, help="LIC steps per direction (30)")
    r.add_argument("--lic-step", type=float, default=None, help="LIC step, world units")
    r.add_argument("--noise-scale", type=float, default=None, help="noise voxel, world units")
    r.add_argument("--ray-step", type=float, default=None, help="ray step, world units")
    r.add_argument("--integrator", choices=INTEGRATORS, default="euler")
    r.add_argument(
        "--kernel",
        type=_kernel,
        default="gaussian",
        help=f"{', '.join(KERNELS)} (gaussian), asymmetric[:FORWARD,BACKWARD] (OLIC streaks, "
        "head downstream; default 0.333,0.083) or a .npy/.txt/.csv file of 2 * --lic-steps + 1 "
        "weights",
    )
    r.add_argument(
        "--no-normalize",
        dest="normalize",
        action="store_false",
        help="steps proportional to the speed (--lic-step at the field's largest speed): "
        "streak length shows speed",
    )
    r.add_argument(
        "--orientation",
        choices=ORIENTATIONS,
        default="vector",
        help="line: the field's sign is arbitrary (eigenvector, director fields)",
    )
    r.add_argument(
        "--boundary",
        type=_boundary,
        default=None,
        metavar="B",
        help="clamp (streamlines stop at the box) or periodic, or X,Y,Z of them: a periodic "
        "axis's nodes sample one period (abc, taylor_green are then sampled without the node "
        "that repeats the first)",
    )
    r.add_argument("--texture-format", choices=TEXTURE_FORMATS, default="rgba16f")
    r.add_argument(
        "--transfer",
        choices=PRESETS,
        default=None,
        metavar="PRESET",
        help=f"transfer function preset: {', '.join(PRESETS)} (default)",
    )
    r.add_argument(
        "--colormap", default=None, help="colormap name (the transfer function's: magma)"
    )
    r.add_argument(
        "--noise",
        choices=("dense", "sparse"),
        default="dense",
        help="band-pass white noise (dense) or Halton blobs (sparse: separate streaks)",
    )
    r.add_argument(
        "--noise-mode",
        choices=NOISE_MODES,
        default="adaptive",
        help="adaptive: noise levels and steps follow the pixel footprint; fixed: world units",
    )
    r.add_argument(
        "--importance",
        choices=IMPORTANCES,
        default="magnitude",
        help="what opacity (and colour) show: speed (magnitude), vortices (lambda2, q)",
    )
    r.add_argument(
        "--color-by",
        choices=COLOR_BY,
        default="importance",
        metavar="SCALAR",
        help=f"what the colormap shows, separately from the opacity's --importance: "
        f"{', '.join(COLOR_BY)} (importance)",
    )
    r.add_argument(
        "--color-range",
        type=_floats2,
        default=None,
        metavar="LO,HI",
        help="--color-by values at the colormap's ends (default: speed 0,vmax; x, y, z -m,m; "
        "lambda2, q 0,m; m a 99.5th percentile); a negative LO as --color-range=-1,1",
    )
    r.add_argument(
        "--color-mode",
        choices=COLOR_MODES,
        default="multiply",
        help="colour times the LIC luminance (multiply) or mixed with it (blend)",
    )
    r.add_argument(
        "--color-weight",
        type=float,
        default=None,
        metavar="W",
        help="weight of the grey LIC luminance in --color-mode blend, 0 to 1 (0.5)",
    )
    r.add_argument("--lighting", choices=LIGHTINGS, default="none", help="gradient: shaded streaks")
    r.add_argument(
        "--method",
        choices=METHODS,
        default="raycast",
        help="volume renderer: raycast (one loop per pixel) or slicing (view-aligned slices "
        "blended front to back, early-z culling)",
    )
    r.add_argument(
        "--target-format",
        choices=TARGET_FORMATS,
        default=None,
        help="--method slicing: the blending target, 16-bit float (rgba16f, default), 8-bit "
        "(rgba8, as the paper's framebuffer) or rgba32f",
    )
    r.add_argument(
        "--contrast",
        choices=CONTRASTS,
        default="none",
        help="remap the luminance of the volume (keeping hue and alpha): stretch (percentiles), "
        "equalize (histogram), clahe (adaptive, contrast-limited)",
    )
    r.add_argument(
        "--contrast-limits",
        type=_floats2,
        default=None,
        help="LO,HI percentiles that --contrast stretch maps to black and white (1,99)",
    )
    r.add_argument(
        "--contrast-tiles",
        type=_tiles,
        default=None,
        help="N or AxD tiles (across x down) of --contrast clahe (8)",
    )
    r.add_argument(
        "--contrast-clip",
        type=float,
        default=None,
        help="clip limit of --contrast clahe: steepest slope of a tile's mapping, >= 1; inf: "
        "none (3)",
    )
    r.add_argument(
        "--clip-plane",
        type=_floats6,
        action="append",
        default=None,
        metavar="PX,PY,PZ,NX,NY,NZ",
        help="remove the half-space the normal N points into from the plane through P (world "
        "units; repeat for up to 6 planes)",
    )
    r.add_argument(
        "--clip-box",
        type=_floats6,
        default=None,
        metavar="LX,LY,LZ,HX,HY,HZ",
        help="keep only the inside of the box from L to H (world units)",
    )
    r.add_argument(
        "--slice",
        type=_slice_spec,
        action="append",
        default=None,
        metavar="SPEC",
        help="an opaque LIC slice in the scene: AXIS=F (x, y or z at the fraction F of the box, "
        "e.g. z=0.5) or PX,PY,PZ,NX,NY,NZ (point and normal, world units), optionally :surface "
        "(the LIC of the field's in-plane part); repeat for up to 4",
    )
    r.add_argument(
        "--clip-cap",
        action="store_true",
        help="draw each --clip-plane's cut as an opaque LIC face (default: left open)",
    )
    r.add_argument(
        "--cap-mode", choices=SLICE_MODES, default="volume", help="mode of the caps' LIC (volume)"
    )
    r.add_argument(
        "--background",
        default="black",
        help="colour name, #rrggbb or 'none' for transparent (needs an --out with alpha)",
    )
    r.add_argument(
        "--obstacles",
        choices=OBSTACLE_MODES,
        default="none",
        help="the field's obstacle mask (its NaN nodes; sphere_potential_flow: the sphere): "
        "flow-stops: streamlines stop at it; show: also drawn as an opaque body (none)",
    )
    r.add_argument(
        "--obstacle-color",
        default=None,
        metavar="COLOUR",
        help="colour of the body of --obstacles show: a name, #rrggbb or R,G,B in [0, 1] "
        "(light grey)",
    )
    r.add_argument("--quiet", "-q", action="store_true", help="no progress output")
    a = sub.add_parser(
        "animate",
        help="render an animation (an orbit, flowing streaks or time steps) to an animated PNG, "
        "GIF, WebP or MP4",
        description="Takes every option of 'render' (the camera's --azimuth is where the orbit "
        "starts) and these.",
    )
    for action in r._actions:  # every option of render, shared (one definition)
        if action.dest not in ("help", "out"):
            a._add_action(action)
    a.add_argument(
        "--out",
        "-o",
        required=True,
        help=f"output animation: {', '.join(ANIMATION_FORMATS)} (.png/.apng/.webp keep "
        "transparency; .mp4 needs lic3d[video]); checked before rendering; written atomically",
    )
    a.add_argument("--frames", type=int, default=36, help="number of frames; loops (36)")
    a.add_argument(
        "--motion",
        choices=MOTIONS + ("time",),
        default="orbit",
        help="orbit: the camera turns once around; flow: a ripple kernel makes the streaks "
        "flow downstream (--kernel is replaced); both; time: the time steps of tornado or "
        "double_gyre from --time, --time-step apart (orbit)",
    )
    a.add_argument("--fps", type=float, default=12.0, help="frames per second (12)")
    a.add_argument(
        "--waves", type=float, default=2.0, help="ripple periods along a streak, --motion flow (2)"
    )
    a.add_argument(
        "--time-step", type=float, default=5.0, help="time between frames, --motion time (5)"
    )
    i = sub.add_parser("info", help="print the OpenGL vendor, renderer, version and limits")
    sl = _slice_parser(sub, r)
    for p in (r, a, i, sl):  # after the command too; SUPPRESS keeps a --traceback given before it
        p.add_argument("--traceback", action="store_true", default=argparse.SUPPRESS, help=tb_help)
    parser.commands = {"render": r, "animate": a, "info": i, "slice": sl}
    return parser


#: The options of ``lic3d render`` that ``lic3d slice`` shares (input, LIC, colour, output).
_SLICE_SHARED = (
    "source out shape time array spacing origin lic_steps lic_step noise_scale integrator kernel "
    "normalize orientation texture_format transfer colormap noise noise_mode importance color_by "
    "color_range color_mode color_weight contrast contrast_limits contrast_tiles contrast_clip "
    "background quiet boundary obstacles"
).split()


def _slice_parser(sub, render: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """``lic3d slice``: the 2D LIC image of one plane (:func:`lic3d.slice`), with the input,
    LIC, colour and output options of ``lic3d render`` (the same argument objects)."""
    sl = sub.add_parser("slice", help="the 2D LIC image of one plane through the field")
    for action in render._actions:  # as argparse's parents= does, for the shared options only
        if action.dest in _SLICE_SHARED:
            sl._add_action(action)
    sl.add_argument("--axis", choices=AXES, default=None, help="the plane perpendicular to it")
    sl.add_argument(
        "--position", type=float, default=None,
        help="with --axis: where along it, a fraction of the box in [0, 1] (0.5)",
    )  # fmt: skip
    sl.add_argument(
        "--point", type=_floats3, default=None, metavar="PX,PY,PZ",
        help="a point of the plane, world units (the box centre)",
    )  # fmt: skip
    sl.add_argument(
        "--normal", type=_floats3, default=None, metavar="NX,NY,NZ", help="the plane's normal"
    )
    sl.add_argument("--mode", choices=SLICE_MODES, default="volume", help="volume or surface LIC")
    sl.add_argument(
        "--size", type=_slice_size, default=None,
        help="N (the longer side; the other follows the plane's aspect ratio) or WxH (512)",
    )  # fmt: skip
    sl.add_argument(
        "--extent", type=_extent, default=None, metavar="W,H",
        help="world size of the rectangle shown (the plane's cross-section with the box)",
    )  # fmt: skip
    # what _check_options reads of the render options that a slice does not have
    sl.set_defaults(
        azimuth=30.0, elevation=20.0, distance=None, fov=30.0, orthographic=False,
        ray_step=None, lighting="none", clip_plane=None, clip_box=None, obstacle_color=None,
    )  # fmt: skip
    return sl


#: keyword names of the library -> the options that set them. A name with an underscore is an
#: identifier wherever it appears in a message; a plain word only as the message's first word
#: (``distance must be > 0``), since elsewhere it may be prose.
_OPTIONS = {
    "lic_steps": "--lic-steps",
    "lic_step": "--lic-step",
    "noise_scale": "--noise-scale",
    "ray_step": "--ray-step",
    "distance": "--distance",
    "fov": "--fov",
    "azimuth": "--azimuth",
    "elevation": "--elevation",
    "colormap": "--colormap",
    "size": "--size",
    "target_format": "--target-format",
}
_IDENTIFIER = re.compile(r"\b(" + "|".join(k for k in _OPTIONS if "_" in k) + r")\b")
_FIRST_WORD = re.compile(r"^(" + "|".join(k for k in _OPTIONS if "_" not in k) + r")\b")


def _as_options(message: str) -> str:
    """The library's message with the keywords that options set replaced by those options.

    Nothing else changes: a message naming no such keyword passes as it is.
    """
    message = _FIRST_WORD.sub(lambda m: _OPTIONS[m.group(1)], message)
    return _IDENTIFIER.sub(lambda m: _OPTIONS[m.group(1)], message)


def _check_options(args) -> None:
    """Check, before anything is loaded, what does not depend on the field: types, signs and the
    unit-free ranges (--size, --shape, --elevation, --fov, --lic-steps), the colormap, the
    contrast options and the background. Lengths (--distance, --lic-step, --noise-scale,
    --ray-step) are only checked to be finite and > 0 here: their limits are relative to the
    field, and :func:`_camera` and :func:`_check_lengths` judge them once it is loaded.
    """
    if args.source in DATASETS:
        _validate.integer("--shape", args.shape, low=2, high=4096)  # as lic3d.datasets
        _validate.real("--time", args.time)
    _validate.size2("--size", args.size)
    _validate.real("--azimuth", args.azimuth)
    _validate.real("--elevation", args.elevation, low=-90.0, high=90.0)  # as Camera.orbit
    _validate.real("--fov", args.fov, low=0.0, high=179.0, low_open=True)  # as Camera
    if args.lic_steps is not None:
        _validate.integer("--lic-steps", args.lic_steps, low=0, high=MAX_LIC_STEPS)
    for name in ("distance", "noise_scale", "lic_step", "ray_step"):
        if getattr(args, name) is not None:
            _validate.positive("--" + name.replace("_", "-"), getattr(args, name))
    if args.colormap is not None:
        try:
            transfer.colormap(args.colormap)
        except ValueError as exc:
            raise ValueError(_as_options(str(exc))) from None
    _color(args)
    _contrast(args)
    _clipping(args)
    _obstacles(args)
    if args.background.lower() != "none":
        try:
            resolve_background(args.background)
        except ValueError:
            raise ValueError(
                f"--background must be 'none', a colour name such as 'black' or '#rrggbb'; "
                f"got {args.background!r}"
            ) from None


def _color(args) -> dict:
    """The colour keywords of the options (validated as far as they need no field, with the
    options' names)."""
    resolve_color_mode(args.color_mode, args.color_weight, names=("--color-mode", "--color-weight"))
    check_color_range(args.color_by, args.color_range, names=("--color-by", "--color-range"))
    options = {
        "transfer": args.transfer,
        "colormap": args.colormap,
        "color_by": args.color_by,
        "color_range": args.color_range,
        "color_mode": args.color_mode,
        "color_weight": args.color_weight,
    }
    return {k: v for k, v in options.items() if v is not None}


#: A box to validate --slice with before the field is loaded (only its geometry is read).
_UNIT_BOX = SimpleNamespace(origin=np.zeros(3), extent=np.ones(3))


def _clipping(args) -> dict:
    """The clipping keywords of the options (validated, with the options' names)."""
    try:
        resolve_clipping(args.clip_plane, args.clip_box)
    except ValueError as exc:
        text = str(exc).replace("clip_planes", "--clip-plane").replace("clip_box", "--clip-box")
        raise ValueError(text) from None
    options = {"clip_planes": args.clip_plane, "clip_box": args.clip_box}
    options = {k: v for k, v in options.items() if v is not None}
    if getattr(args, "slice", None) or getattr(args, "clip_cap", False):  # lic3d render only
        try:
            resolve_slices(_UNIT_BOX, args.slice, None, args.clip_cap, args.cap_mode)
        except ValueError as exc:
            text = re.sub(r"^slices\b", "--slice", str(exc))
            raise ValueError(text.replace("clip_caps", "--clip-cap")) from None
        options.update(slices=args.slice, clip_caps=args.clip_cap, cap_mode=args.cap_mode)
    return options


def _obstacles(args) -> dict:
    """The body colour of ``--obstacles show`` (validated, with the options' names)."""
    if args.obstacle_color is None:
        return {}
    if args.obstacles != "show":
        raise ValueError(
            f"--obstacle-color is a parameter of --obstacles show; got --obstacles "
            f"{args.obstacles}: pass --obstacles show or no --obstacle-color"
        )
    color = args.obstacle_color
    if "," in color:
        try:
            color = tuple(float(p) for p in color.split(","))
        except ValueError:
            pass  # refused below, as given
    try:
        resolve_obstacle_color(color, "show")
    except ValueError:
        raise ValueError(
            f"--obstacle-color must be a colour name such as 'grey', '#rrggbb' or R,G,B in "
            f"[0, 1]; got {args.obstacle_color!r}"
        ) from None
    return {"obstacle_color": color}


def _contrast(args) -> dict:
    """The contrast keywords of the options (validated, with the options' names)."""
    resolve_contrast(
        args.contrast,
        limits=args.contrast_limits,
        tiles=args.contrast_tiles,
        clip=args.contrast_clip,
        names=("--contrast", "--contrast-limits", "--contrast-tiles", "--contrast-clip"),
    )
    options = {
        "contrast": args.contrast,
        "contrast_limits": args.contrast_limits,
        "contrast_tiles": args.contrast_tiles,
        "contrast_clip": args.contrast_clip,
    }
    return {k: v for k, v in options.items() if v is not None}


def _camera(args, field: VectorField) -> Camera:
    """The camera of the options, around the loaded field.

    A refusal that names a keyword an option sets is reported with the option's name (saying so
    when the value was the default); any other is the library's message after the options the
    camera was built from.
    """
    try:
        return Camera.orbit(
            framed(field, "clamp" if args.boundary is None else args.boundary),
            azimuth=args.azimuth,
            elevation=args.elevation,
            distance=args.distance,
            fov=args.fov,
            projection="orthographic" if args.orthographic else "perspective",
        )
    except ValueError as exc:
        message = str(exc)
        if _FIRST_WORD.match(message):
            if message.startswith("distance") and args.distance is None:
                message += (
                    f" (the default: the distance that frames the field in the --fov of "
                    f"{args.fov:g} degrees)"
                )
            raise ValueError(_as_options(message)) from None
        distance = (
            "default --distance" if args.distance is None else f"--distance {args.distance:g}"
        )
        given = f"--azimuth {args.azimuth:g}, --elevation {args.elevation:g}, {distance}, "
        given += f"--fov {args.fov:g}" + (", --orthographic" if args.orthographic else "")
        raise ValueError(f"cannot place the camera ({given}): {message}") from None


def _check_output(out: str, background: str) -> None:
    """Check ``--out`` before rendering: a supported suffix (with alpha if ``background`` is
    not opaque), not a directory, in a writable directory.

    Writability is tested by creating (and at once deleting) a file there: ``os.access``
    says yes to a read-only directory for root and knows nothing of read-only file systems.
    """
    if os.path.isdir(out):
        raise ValueError(f"--out must be a file name, not the directory {out!r}")
    fmt = image_format(out, "--out")
    if fmt not in ALPHA_FORMATS:
        opaque = background.lower() != "none" and resolve_background(background)[3] == 1.0
        if not opaque:
            alpha = ", ".join(s for s in save_suffixes() if SAVE_FORMATS[s] in ALPHA_FORMATS)
            raise ValueError(
                f"--out {out!r} is {fmt}, which has no alpha channel, so --background must be "
                f"an opaque colour; got {background!r} (give a colour such as 'black', or a "
                f"{alpha} name)"
            )
    if os.path.lexists(out) and not os.path.isfile(out):
        raise ValueError(f"--out {out!r} exists and is not a regular file")
    directory = os.path.dirname(out) or "."
    if not os.path.exists(directory):
        raise ValueError(f"--out directory {directory!r} does not exist")
    if not os.path.isdir(directory):
        raise ValueError(f"--out directory {directory!r} is not a directory")
    try:
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ValueError(f"--out directory {directory!r} is not writable ({reason})") from None


def _load_field(args) -> VectorField:
    if args.source in DATASETS:
        shape = (args.shape,) * 3
        if args.source in TIMED:
            return DATASETS[args.source](shape, time=args.time)
        if args.source in PERIODIC and "periodic" in (args.boundary or ()):
            return DATASETS[args.source](shape, endpoint=False)  # one period
        if args.source == "sphere_potential_flow" and args.obstacles != "none":
            return DATASETS[args.source](shape, obstacle=True)  # the sphere as the body
        return DATASETS[args.source](shape)
    path = Path(args.source)
    if path.suffix.lower() not in io.SUFFIXES:
        raise ValueError(
            f"source must be one of {', '.join(DATASETS)} or a {', '.join(io.SUFFIXES)} file; "
            f"got {args.source!r}"
        )
    return io.load(path, array=args.array, spacing=args.spacing, origin=args.origin)


def _check_lengths(args, field: VectorField, camera: Camera) -> None:
    """Check the LIC and ray lengths against the loaded field, before the feature volume, the
    GL context and the render (the library's checks, with the options' names)."""
    try:
        resolve_render(field, camera=camera, ray_step=args.ray_step, noise=args.noise, **_lic(args))
    except ValueError as exc:
        raise ValueError(_as_options(str(exc))) from None


def _lic(args) -> dict:
    """The LIC keywords the options give (those not given keep the library's defaults)."""
    options = {
        "lic_steps": args.lic_steps,
        "lic_step": args.lic_step,
        "noise_scale": args.noise_scale,
        "noise_mode": args.noise_mode,
        "kernel": args.kernel,
        "normalize": args.normalize,
        "orientation": args.orientation,
        "boundary": args.boundary,
        "obstacles": args.obstacles,
    }
    return {k: v for k, v in options.items() if v is not None}


class _Stderr:
    """Writes stderr: whole lines, and one progress line rewritten in place (``\\r``) that is
    ended before any other line."""

    def __init__(self) -> None:
        self.open = False  # a progress line has been written and not ended

    def progress(self, text: str) -> None:
        print(f"\r{text}", end="", file=sys.stderr, flush=True)
        self.open = True

    def end(self) -> None:
        if self.open:
            print(file=sys.stderr, flush=True)
            self.open = False

    def line(self, text: str) -> None:
        self.end()
        print(text, file=sys.stderr, flush=True)


_STDERR = _Stderr()


def _prepare(args, check_output) -> tuple[VectorField, Camera, dict]:
    """What ``render`` and ``animate`` share: the checks, the field, the camera and the render
    keywords (without ``progress``)."""
    _check_options(args)
    check_output()
    field = _load_field(args)
    camera = _camera(args, field)
    _check_lengths(args, field, camera)
    options = _lic(args)
    if args.ray_step is not None:
        options["ray_step"] = args.ray_step
    background = None if args.background.lower() == "none" else args.background
    for feature in sorted({args.importance, args.color_by} & {"lambda2", "q"}):
        if not args.quiet:  # computed once per field; the render reuses it
            _STDERR.line(f"computing {feature} on {field.shape} nodes ...")
        resolve_importance(field, feature)
    keywords = dict(
        integrator=args.integrator,
        texture_format=args.texture_format,
        background=background,
        noise=args.noise,
        importance=args.importance,
        lighting=args.lighting,
        method=args.method,
        target_format=args.target_format,
        **_color(args),
        **_contrast(args),
        **_clipping(args),
        **_obstacles(args),
        **options,
    )
    return field, camera, keywords


def _render(args) -> int:
    from .renderer import Renderer

    start = time.perf_counter()
    field, camera, keywords = _prepare(args, lambda: _check_output(args.out, args.background))
    show = not args.quiet and sys.stderr.isatty()

    def progress(done: int, total: int) -> None:
        _STDERR.progress(f"rendering {done * 100 // total:3d}%")

    try:
        with Renderer(size=args.size) as renderer:
            frame = renderer.render(
                field, camera=camera, progress=progress if show else None, **keywords
            )
    except ValueError as exc:  # a limit of the GL driver, say (--size)
        raise ValueError(_as_options(str(exc))) from exc
    finally:
        _STDERR.end()  # end the progress line, also before an error message
    frame.save(args.out)
    if not args.quiet:
        w, h = frame.size
        _STDERR.line(
            f"wrote {args.out} ({w}x{h}, {time.perf_counter() - start:.2f} s, "
            f"{frame.stats['gl_renderer']})"
        )
    return 0


def _check_animation(args) -> None:
    """The animation's own options and its --out, before anything is loaded."""
    _validate.integer("--frames", args.frames, low=1, high=MAX_FRAMES)
    _validate.real("--fps", args.fps, low=0.0, high=100.0, low_open=True)
    _validate.real("--waves", args.waves, low=0.0)
    _validate.real("--time-step", args.time_step, low=0.0, low_open=True)
    if args.motion == "time" and args.source not in TIMED:
        raise ValueError(
            f"--motion time animates the time steps of {' or '.join(TIMED)}; got {args.source!r}"
        )
    if args.motion in ("flow", "both") and args.kernel != "gaussian":
        raise ValueError(
            f"--motion {args.motion} animates a ripple kernel, which replaces --kernel; got "
            f"--kernel {args.kernel}: drop it (--waves sets the ripple)"
        )
    try:
        animation_format(args.out)
    except ValueError:
        raise ValueError(
            f"--out must end in one of {', '.join(ANIMATION_FORMATS)} (an animation); got "
            f"{args.out!r}"
        ) from None
    _check_output(os.path.splitext(args.out)[0] + ".png", args.background)  # directory
    if args.out.lower().endswith((".gif", ".mp4")) and args.background.lower() == "none":
        raise ValueError(
            f"--out {args.out!r} has no alpha channel, so --background must be an opaque "
            f"colour; got 'none' (or write .png, .apng or .webp)"
        )


def _animate(args) -> int:
    from . import animation
    from .renderer import Renderer
    from .sequence import FieldSequence

    start = time.perf_counter()
    field, camera, keywords = _prepare(args, lambda: _check_animation(args))
    n = args.frames
    cameras = phases = None
    if args.motion in ("orbit", "both", "time"):
        az, el = Camera.orbit_angles(camera.position - camera.focal_point)
        cameras = animation.orbit(
            field, n, azimuth=az, elevation=el, distance=camera.distance, fov=camera.fov
        )
        if args.motion == "time":
            cameras = [camera] * n  # the time steps from one view
    if args.motion in ("flow", "both"):
        phases = animation.phases(n)
        keywords["kernel"] = kernels.ripple(waves=args.waves)
    source = field
    if args.motion == "time":
        make = DATASETS[args.source]
        shape = (args.shape,) * 3
        source = FieldSequence(
            lambda t: make(shape, time=t), times=args.time + args.time_step * np.arange(n)
        )
    show = not args.quiet and sys.stderr.isatty()

    def progress(done: int, total: int) -> None:
        _STDERR.progress(f"frame {done}/{total}")

    try:
        with Renderer(size=args.size) as renderer:
            anim = renderer.render_frames(
                source,
                cameras=cameras,
                phases=phases,
                fps=args.fps,
                progress=progress if show else False,
                **keywords,
            )
    except ValueError as exc:
        raise ValueError(_as_options(str(exc))) from exc
    finally:
        _STDERR.end()
    anim.save(args.out, background=keywords["background"])
    if not args.quiet:
        w, h = anim.size
        _STDERR.line(
            f"wrote {args.out} ({len(anim)} frames, {w}x{h}, "
            f"{time.perf_counter() - start:.2f} s, {anim[0].stats['gl_renderer']})"
        )
    return 0


def _slice(args) -> int:
    from .renderer import Renderer

    size = args.size if args.size is not None else DEFAULT_SLICE_SIDE
    _check_options(argparse.Namespace(**{**vars(args), "size": size}))
    _check_output(args.out, args.background)
    field = _load_field(args)
    options = _lic(args)
    background = None if args.background.lower() == "none" else args.background
    place = dict(
        origin=args.point, normal=args.normal, axis=args.axis, position=args.position,
        size=args.size, extent=args.extent, mode=args.mode,
    )  # fmt: skip
    names = {"origin": "--point", "normal": "--normal", "axis": "--axis", "extent": "--extent",
             "position": "--position", "size": "--size", "mode": "--mode"}  # fmt: skip
    try:
        view = slice_view(field, **place)
    except ValueError as exc:
        # the keywords, not the prose of "the slice plane (point [...], normal [...])"
        keyword = r"\b(origin|normal|axis|extent|position|size|mode)\b(?:(=)(?=[^\s);,])|=)?(?! \[)"
        text = re.sub(keyword, lambda m: names[m.group(1)] + " " * bool(m.group(2)), str(exc))
        raise ValueError(text) from None
    start = time.perf_counter()
    try:
        with Renderer(size=view.size) as renderer:
            frame = renderer.slice(
                field,
                integrator=args.integrator,
                texture_format=args.texture_format,
                background=background,
                noise=args.noise,
                importance=args.importance,
                **place,
                **_color(args),
                **_contrast(args),
                **options,
            )
    except ValueError as exc:
        raise ValueError(_as_options(str(exc))) from exc
    frame.save(args.out)
    if not args.quiet:
        w, h = frame.size
        _STDERR.line(
            f"wrote {args.out} ({w}x{h}, {time.perf_counter() - start:.2f} s, "
            f"{frame.stats['gl_renderer']})"
        )
    return 0


def _info() -> int:
    from .gpu import create_context, current, describe

    ctx = create_context()
    try:
        with current(ctx):  # the driver answers queries only in a current context
            described = describe(ctx)
        for key, value in described.items():
            print(f"{key}: {value}")
    finally:
        ctx.release()
    return 0


def _one_line(text: str) -> str:
    return " ".join(line.strip() for line in text.splitlines() if line.strip())


def _message(exc: BaseException) -> str:
    """The one line that reports ``exc``: ``lic3d: error: ...``."""
    if isinstance(exc, KeyboardInterrupt):
        return "lic3d: interrupted"
    text = str(exc)
    if isinstance(exc, ShaderCompileError):  # the numbered source is for --traceback
        text, source, _ = text.partition("\n--- ")
        if source:
            text += " (rerun with --traceback for the shader source)"
    text = _one_line(text)
    if isinstance(exc, MemoryError):
        text = "out of memory" + (f": {text}" if text else "")
        text += " (try a smaller --shape or --size)"
    elif isinstance(exc, Warning):  # python -W error, PYTHONWARNINGS=error
        article = "an" if type(exc).__name__[0] in "AEIOU" else "a"
        text += f" ({article} {type(exc).__name__}, which the warnings filter turns into an error)"
    elif not isinstance(exc, (ValueError, OSError, RuntimeError, moderngl.Error)):
        text = f"unexpected {type(exc).__name__}" + (f": {text}" if text else "")
        text += " (rerun with --traceback or LIC3D_TRACEBACK=1 for the details)"
    elif not text:
        text = type(exc).__name__
    return f"lic3d: error: {text}"


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.showwarning`` of the command: one line, ``lic3d: warning: ...``."""
    _STDERR.line(f"lic3d: warning: {_one_line(str(message))}")


def _show_warning_in_full(message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.showwarning`` with ``--traceback``: Python's format, with the source line."""
    _STDERR.line(warnings.formatwarning(message, category, filename, lineno, line).rstrip("\n"))


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``lic3d`` command; returns the exit status.

    0 on success, 2 after any error (one line on stderr), 130 after Ctrl-C. Warnings are one
    line each, ``lic3d: warning: ...`` (which warnings show is up to the warnings filters, as
    for any Python program). With ``--traceback`` or ``LIC3D_TRACEBACK=1`` in the environment
    an error prints its traceback and a warning its source line.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = os.environ.get("LIC3D_TRACEBACK", "") not in ("", "0")
    try:
        parser = _parser()
        args, extra = parser.parse_known_args(argv)
        if extra:  # the command's parser names the command's --help
            parser.commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    except UsageError as exc:
        print(_one_line(str(exc)), file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help
        return exc.code if isinstance(exc.code, int) else 0
    debug = debug or args.traceback
    with warnings.catch_warnings():  # restores showwarning: the library's warnings stay as they are
        warnings.showwarning = _show_warning_in_full if debug else _show_warning
        try:
            commands = {"render": _render, "animate": _animate, "slice": _slice}
            return commands[args.command](args) if args.command in commands else _info()
        except (Exception, KeyboardInterrupt) as exc:
            _STDERR.end()
            if debug:
                traceback.print_exc()
            else:
                _STDERR.line(_message(exc))
            return 130 if isinstance(exc, KeyboardInterrupt) else 2
        finally:
            _STDERR.end()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
