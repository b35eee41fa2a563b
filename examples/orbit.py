"""Twelve views around the tornado with one Renderer, as a contact sheet.

Run ``python examples/orbit.py [out.png]`` (default ``orbit.png``). You should see a 4 x 3 grid
of 192 x 192 images, the camera circling the tornado in 30-degree steps at 20 degrees elevation.
The streaks stay attached to the flow as the view turns (the noise lives in object space), and
only the first image pays for uploads and shader compilation: the script prints the render
time of each view and what it uploaded.
"""

import sys

import lic3d


def main(path: str = "orbit.png") -> None:
    field = lic3d.datasets.tornado((96, 96, 96))
    tiles = []
    with lic3d.Renderer(size=(192, 192)) as renderer:
        for azimuth in range(0, 360, 30):
            camera = lic3d.Camera.orbit(field, azimuth=azimuth, elevation=20)
            frame = renderer.render(field, camera=camera, background="black")
            uploads = ", ".join(frame.stats["uploads"]) or "nothing"
            print(f"azimuth {azimuth:3d}: {frame.stats['render_ms']:6.0f} ms, uploaded {uploads}")
            tiles.append(frame)
    lic3d.frame.montage(tiles, columns=4, gap=0).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
