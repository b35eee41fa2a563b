"""Line thickness (paper fig. 4): the same sparse points blurred by Gaussians of growing width.

Run ``python examples/line_thickness.py [out.png]`` (default ``line_thickness.png``). You should
see four panels of the tornado drawn with the same 24 Halton points: with ``sigma`` = 0.75, 1,
1.5 and 2.5 noise voxels the streaks stay where they are and grow from hairlines to thick,
soft tubes (the ray step follows the noise voxel, so even the thinnest lines are resolved).
"""

import sys

import lic3d
from lic3d import noise


def main(path: str = "line_thickness.png") -> None:
    field = lic3d.datasets.tornado((128, 128, 128))
    sigmas = (0.75, 1.0, 1.5, 2.5)
    frames = []
    with lic3d.Renderer(size=(320, 320)) as renderer:
        for sigma in sigmas:
            template = noise.sparse(64, points=24, sigma=sigma, rng=0)
            frame = renderer.render(field, noise=template, background="black")
            print(f"sigma {sigma:4.2f}: {frame.stats['render_ms']:6.0f} ms")
            frames.append(frame)
    labels = [f"sigma = {s} voxels" for s in sigmas]
    lic3d.frame.montage(frames, columns=2, labels=labels).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
