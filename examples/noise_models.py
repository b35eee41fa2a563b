"""Noise models (paper fig. 3): dense band-pass white noise against sparse Halton noise at three
densities, on the tornado.

Run ``python examples/noise_models.py [out.png]`` (default ``noise_models.png``). You should see
four panels of the same view. The first, dense noise, covers the funnel with a fine, even
texture of short streaks. The other three use sparse noise (Gaussian blobs at Halton points,
each smeared by the LIC into one separate streak) with 512, 64 and 12 points per 64^3 noise
tile: from a weave of individual lines, through separate streaks (the default density), down to
a few scattered streaks through which the far side of the funnel shows.
"""

import sys

import lic3d
from lic3d import noise


def main(path: str = "noise_models.png") -> None:
    field = lic3d.datasets.tornado((128, 128, 128))
    n = 64
    models = {
        "dense, band (1/8, 1/4)": noise.dense(n),
        "sparse, 512 points": noise.sparse(n, points=512),
        "sparse, 64 points (default)": noise.sparse(n, points=64),
        "sparse, 12 points": noise.sparse(n, points=12),
    }
    frames = []
    with lic3d.Renderer(size=(320, 320)) as renderer:
        for label, template in models.items():
            frame = renderer.render(field, noise=template, background="black")
            print(f"{label:<24} {frame.stats['render_ms']:6.0f} ms")
            frames.append(frame)
    lic3d.frame.montage(frames, columns=2, labels=list(models)).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
