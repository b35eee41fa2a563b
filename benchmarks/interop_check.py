"""lic3d.interop against the real pyvista and VTK (which the test suite does not install).

Run in an environment with ``pip install 'lic3d[pyvista,xarray]'``:
``python benchmarks/interop_check.py``. Writes ``benchmarks/results/interop_check.txt``.

Checks, each printed with its largest difference (0 means bit for bit):
  1. a ``pyvista.ImageData`` whose point vectors are an analytic function of its own points
     (VTK's order, spacing and origin) becomes the same function on the field's nodes;
  2. ``from_pyvista(to_pyvista(field))`` returns the field's data, spacing and origin;
  3. the ``.vti`` file pyvista (VTK's XML writer) saves of that grid, read by ``lic3d.load``
     (lic3d's own reader, no VTK), gives the same field as ``from_pyvista``;
  4. a raw ``vtkImageData`` wrapped by ``pyvista.wrap`` converts the same way;
  5. the field of ``from_xarray`` on ``to_pyvista``'s coordinates renders the same image;
  6. an animation saved as MP4 (``lic3d[video]``: imageio's ffmpeg) reads back with every frame
     (mean |difference| in 8-bit levels: H.264 is lossy);
  7. writing into the array of ``to_pyvista``'s grid leaves the field as it was (a copy).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import pyvista
from _report import Report

import lic3d
from lic3d import interop


def main() -> int:
    out = Report("interop check", f"pyvista {pyvista.__version__}, VTK {pyvista.vtk_version_info}")
    grid = pyvista.ImageData(dimensions=(6, 5, 4), spacing=(0.5, 0.25, 2.0), origin=(1, -2, 3))
    p = np.asarray(grid.points)
    grid.point_data["v"] = p * [1.0, 2.0, 3.0]
    field = lic3d.VectorField.from_pyvista(grid)
    nz, ny, nx = field.shape
    x, y, z = (
        o + s * np.arange(n)
        for o, s, n in zip(field.origin, field.spacing, (nx, ny, nz), strict=True)
    )
    zz, yy, xx = np.meshgrid(z, y, x, indexing="ij")
    want = np.stack([xx, 2 * yy, 3 * zz], axis=-1)
    worst = {"1 analytic point vectors": float(np.abs(field.data - want).max())}
    back = interop.from_pyvista(interop.to_pyvista(field))
    worst["2 round trip"] = float(np.abs(back.data - field.data).max())
    same_geometry = np.array_equal(back.spacing, field.spacing) and np.array_equal(
        back.origin, field.origin
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "grid.vti"
        grid.save(path)
        loaded = lic3d.load(path)
    worst["3 .vti by VTK, read by lic3d.load"] = float(np.abs(loaded.data - field.data).max())
    raw = pyvista.wrap(grid.copy())  # a vtkImageData under the hood
    worst["4 pyvista.wrap(vtkImageData)"] = float(
        np.abs(interop.from_pyvista(raw).data - field.data).max()
    )
    tornado = lic3d.datasets.tornado(24)
    import xarray as xr

    pv = interop.to_pyvista(tornado)
    nz, ny, nx = tornado.shape
    coords = {
        d: o + s * np.arange(n)
        for d, o, s, n in zip("xyz", pv.origin, pv.spacing, (nx, ny, nz), strict=True)
    }
    da = xr.DataArray(tornado.data, dims=("z", "y", "x", "c"), coords=coords)
    opts = dict(size=64, lic_steps=8)
    a = lic3d.render(tornado, **opts).pixels
    b = lic3d.render(interop.from_xarray(da), **opts).pixels
    worst["5 render of from_xarray(...)"] = float(np.abs(a - b).max())
    before = tornado.data.copy()
    pv.point_data["vectors"][:] = 0.0  # pyvista writes into its arrays in place
    worst["7 field after writing its grid's array"] = float(np.abs(tornado.data - before).max())
    anim = lic3d.animate(tornado, frames=6, motion="flow", size=(33, 20), lic_steps=6)
    import imageio.v3 as iio

    with tempfile.TemporaryDirectory() as tmp:
        anim.save(Path(tmp) / "a.mp4")
        video = iio.imread(Path(tmp) / "a.mp4")
    want = np.stack([f.rgba[..., :3] for f in anim]).astype(int)
    mp4 = float(np.abs(video[:, :20, :33].astype(int) - want).mean())
    out(
        f"{'6 MP4 frames read back':>40s}: {video.shape[0]} of {len(anim)}, mean |difference| "
        f"{mp4:.2f} of 255"
    )
    for name, w in worst.items():
        out(f"{name:>40s}: max |difference| {w:.3g}")
    out(f"{'spacing and origin kept':>40s}: {same_geometry}")
    out.save("interop_check.txt")
    ok = same_geometry and max(worst.values()) < 1e-6 and video.shape[0] == len(anim) and mp4 < 8
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
