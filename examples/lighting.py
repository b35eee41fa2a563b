"""Gradient lighting with precomputed noise gradients (paper sec. 5.2, fig. 6 a-b).

Run ``python examples/lighting.py [out.png]`` (default ``lighting.png``). You should see the
tornado four times: top row dense noise, bottom row sparse noise; left unlit, right with
``lighting="gradient"``. Lit streaks read as tubes, darker on the side turned away from the
headlight and with small white highlights, which shows how they wind around each other in
depth. Lit renders cost a little more (the LIC fetches 4 noise channels instead of 1): the
script prints the times.
"""

import sys

import lic3d


def main(path: str = "lighting.png") -> None:
    field = lic3d.datasets.tornado((128, 128, 128))
    frames, labels = [], []
    with lic3d.Renderer(size=(320, 320)) as renderer:
        for name in ("dense", "sparse"):
            for lighting in ("none", "gradient"):
                frame = renderer.render(field, noise=name, lighting=lighting, background="black")
                label = f"{name} noise, lighting={lighting!r}"
                print(f"{label:<36} {frame.stats['render_ms']:6.0f} ms")
                frames.append(frame)
                labels.append(label)
    lic3d.frame.montage(frames, columns=2, labels=labels).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
