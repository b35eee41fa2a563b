"""The ``lic3d`` command line: ``lic3d render ...`` and ``lic3d info``."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from . import datasets, io, noise
from .camera import Camera
from .field import TEXTURE_FORMATS, VectorField
from .importance import IMPORTANCES, resolve_importance
from .kernels import KERNELS
from .lighting import LIGHTINGS
from .options import INTEGRATORS

DATASETS = {name: getattr(datasets, name) for name in datasets.NAMES}
#: datasets whose ``time`` argument ``--time`` sets
TIMED = ("tornado", "double_gyre")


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
    return values if len(values) == 3 else values * 3


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lic3d", description="Output-sensitive 3D line integral convolution on the GPU."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a dataset or a field file to an image")
    r.add_argument(
        "source",
        help=f"a dataset name ({', '.join(DATASETS)}) or a vector-field file: .npy holding "
        "(nz, ny, nx, 3) data, .npz (key 'velocity', optional 'spacing', 'origin'), VTK XML "
        "ImageData .vti or legacy VTK .vtk (STRUCTURED_POINTS); see lic3d.io.load",
    )
    r.add_argument("--out", "-o", required=True, help="output image (PNG keeps transparency)")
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
        type=_floats3,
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
    r.add_argument("--kernel", choices=KERNELS, default="gaussian")
    r.add_argument("--texture-format", choices=TEXTURE_FORMATS, default="rgba16f")
    r.add_argument("--colormap", default="magma", help="colormap name (magma)")
    r.add_argument(
        "--noise",
        choices=("dense", "sparse"),
        default="dense",
        help="band-pass white noise (dense) or Halton blobs (sparse: separate streaks)",
    )
    r.add_argument(
        "--importance",
        choices=IMPORTANCES,
        default="magnitude",
        help="what colour and opacity show: speed (magnitude), vortices (lambda2, q)",
    )
    r.add_argument("--lighting", choices=LIGHTINGS, default="none", help="gradient: shaded streaks")
    r.add_argument(
        "--background", default="black", help="colour name, #rrggbb or 'none' for transparent"
    )
    r.add_argument("--quiet", "-q", action="store_true", help="no progress output")
    sub.add_parser("info", help="print the OpenGL vendor, renderer, version and limits")
    return parser


def _load_field(args) -> VectorField:
    if args.source in DATASETS:
        shape = (args.shape,) * 3
        if args.source in TIMED:
            return DATASETS[args.source](shape, time=args.time)
        return DATASETS[args.source](shape)
    path = Path(args.source)
    if path.suffix.lower() not in io.SUFFIXES:
        raise ValueError(
            f"source must be one of {', '.join(DATASETS)} or a {', '.join(io.SUFFIXES)} file; "
            f"got {args.source!r}"
        )
    if not path.exists():
        raise ValueError(f"source file {str(path)!r} does not exist")
    return io.load(path, array=args.array, spacing=args.spacing, origin=args.origin)


def _render(args) -> int:
    from .renderer import Renderer

    field = _load_field(args)
    camera = Camera.orbit(
        field,
        azimuth=args.azimuth,
        elevation=args.elevation,
        distance=args.distance,
        fov=args.fov,
        projection="orthographic" if args.orthographic else "perspective",
    )
    options = {
        "lic_steps": args.lic_steps,
        "lic_step": args.lic_step,
        "noise_scale": args.noise_scale,
        "ray_step": args.ray_step,
    }
    options = {k: v for k, v in options.items() if v is not None}
    background = None if args.background.lower() == "none" else args.background
    show = not args.quiet and sys.stderr.isatty()

    def progress(done: int, total: int) -> None:
        print(f"\rrendering {done * 100 // total:3d}%", end="", file=sys.stderr, flush=True)

    start = time.perf_counter()
    if args.importance != "magnitude":  # computed once per field; the render reuses it
        if not args.quiet:
            print(f"computing {args.importance} on {field.shape} nodes ...", file=sys.stderr)
        resolve_importance(field, args.importance)
    with Renderer(size=args.size) as renderer:
        frame = renderer.render(
            field,
            camera=camera,
            integrator=args.integrator,
            kernel=args.kernel,
            texture_format=args.texture_format,
            colormap=args.colormap,
            background=background,
            noise=noise.dense() if args.noise == "dense" else noise.sparse(),
            importance=args.importance,
            lighting=args.lighting,
            progress=progress if show else None,
            **options,
        )
    if show:
        print(file=sys.stderr)
    frame.save(args.out)
    if not args.quiet:
        w, h = frame.size
        print(
            f"wrote {args.out} ({w}x{h}, {time.perf_counter() - start:.2f} s, "
            f"{frame.stats['gl_renderer']})",
            file=sys.stderr,
        )
    return 0


def _info() -> int:
    from .gl import create_context, describe

    ctx = create_context()
    try:
        for key, value in describe(ctx).items():
            print(f"{key}: {value}")
    finally:
        ctx.release()
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``lic3d`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        return _render(args) if args.command == "render" else _info()
    except ValueError as exc:
        print(f"lic3d: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # no GL driver, shader or GL errors
        print(f"lic3d: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
