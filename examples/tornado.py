"""The flagship image: a 3D LIC of Crawfis' tornado.

Run ``python examples/tornado.py [out.png]`` (default ``tornado.png``). You should see the tornado
funnel, narrow at the bottom and widening towards the top, covered by fine streaks that wind
around its axis; the fast outer rim at the top is bright yellow-orange, slower parts purple, and
the slow air around the funnel is transparent (black background).
"""

import sys

import lic3d


def main(path: str = "tornado.png") -> None:
    field = lic3d.datasets.tornado((128, 128, 128))
    frame = lic3d.render(field, size=(512, 512), background="black")
    frame.save(path)
    print(f"wrote {path}: {frame.stats['render_ms']:.0f} ms on {frame.stats['gl_renderer']}")


if __name__ == "__main__":
    main(*sys.argv[1:])
