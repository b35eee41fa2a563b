"""Colour by another scalar than the importance (``color_by=``), and the two blend modes.

Run ``python examples/color_by.py [out.png]`` (default ``color_by.png``). You should see the
tornado four times, its opacity always from the speed (the default importance), so the same
streaks are visible in every panel:

1. coloured by the speed too (the default, ``color_by="importance"``, magma);
2. coloured by the vertical velocity, ``color_by="z"`` over ``color_range=(0, 0.02)`` with
   viridis, times the LIC luminance (``color_mode="multiply"``): the funnel's wall turns
   horizontally (purple, vz = 0) and the flow rises only near the bottom of the core (green to
   yellow);
3. the same blended with the grey LIC luminance instead, ``color_mode="blend"`` with
   ``color_weight=0.3``: flatter, brighter colours, the streaks still visible;
4. coloured by ``-lambda2`` over ``(-1, 1)`` on a blue-white-red diverging map: the funnel's
   wall is strain-dominated (blue, ``lambda2 > 0``), the vortex cores at its top rotate (red).

The tornado's vertical velocity is never negative, and its ``-lambda2`` peaks thousands of
times above its 99th percentile in thin cores that the opaque wall hides, so this script gives
the ranges that fit what is visible instead of the automatic ones. It prints each render's time
and LIC count: colouring by a texel channel (z) costs nothing; a feature volume costs one more
texture fetch per lit sample (and computing lambda2 once).
"""

import sys

import numpy as np

import lic3d


def diverging(n: int = 256) -> np.ndarray:
    """Blue (0) to white (1/2) to red (1), an (n, 3) RGB table."""
    t = np.linspace(-1.0, 1.0, n)[:, None]
    blue, white, red = np.array([0.2, 0.35, 0.85]), np.ones(3), np.array([0.8, 0.15, 0.1])
    return np.where(t < 0, white + (blue - white) * -t, white + (red - white) * t)


def main(path: str = "color_by.png") -> None:
    field = lic3d.datasets.tornado((128, 128, 128))
    vz = dict(color_by="z", color_range=(0.0, 0.02), colormap="viridis")
    panels = [
        ("color_by='importance' (speed)", dict()),
        ("color_by='z'", vz),
        ("color_by='z', blend 0.3", dict(vz, color_mode="blend", color_weight=0.3)),
        ("color_by='lambda2'", dict(color_by="lambda2", color_range=(-1, 1), colormap=diverging())),
    ]
    frames, labels = [], []
    with lic3d.Renderer(size=(320, 320)) as renderer:
        for label, options in panels:
            frame = renderer.render(field, background="black", counters=True, **options)
            print(
                f"{label:<32} {frame.stats['render_ms']:6.0f} ms "
                f"{frame.stats['lic_evaluations']:8d} LIC integrals"
            )
            frames.append(frame)
            labels.append(label)
    lic3d.frame.montage(frames, columns=4, labels=labels).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
