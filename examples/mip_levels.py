"""The noise levels of noise_mode="adaptive" (paper sec. 4.2, fig. 5).

Run ``python examples/mip_levels.py [out.png]`` (default ``mip_levels.png``). You should see the
tornado from a low, close camera twice: left as rendered with ``noise_mode="adaptive"``, right
with ``debug="levels"``, where each sample's colour is its noise level (white level 0, then red,
green, blue, yellow, violet), blended smoothly from one level into the next. The near part of the
funnel uses the base level; farther back the pixel footprint grows and coarser levels take over,
so the streaks keep their width on screen instead of shrinking into aliasing. The script prints
the footprint ratio at the near and far ends of the box.
"""

import sys

import numpy as np

import lic3d
from lic3d.derived import LocalView
from lic3d.options import resolve_render


def main(path: str = "mip_levels.png") -> None:
    field = lic3d.datasets.tornado((128, 128, 128))
    # close and wide, at a small size: the footprint spans one noise voxel near the camera
    # and several at the back of the box
    camera = lic3d.Camera((0.5, -0.3, 0.45), (0.5, 1.0, 0.5), fov=90.0)
    size = (256, 192)
    opts = dict(camera=camera, noise_mode="adaptive", background="black")
    view = LocalView.of(field, resolve_render(field, **opts), size)
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    depth = (corners - view.focal) @ view.forward + view.eye_distance
    print(f"footprint ratio s from {view.level_scale * depth.min():.2f} to "
          f"{view.level_scale * depth.max():.2f} across the box (level log2 s)")  # fmt: skip
    with lic3d.Renderer(size=size) as renderer:
        frames = [renderer.render(field, **opts), renderer.render(field, debug="levels", **opts)]
    labels = ['noise_mode="adaptive"', 'debug="levels"']
    lic3d.frame.montage(frames, columns=2, labels=labels).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
