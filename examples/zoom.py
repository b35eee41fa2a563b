"""A dolly from far to near, with fixed and with adaptive noise (paper figs. 1 and 11).

Run ``python examples/zoom.py [out.png] [animation.png]`` (defaults ``zoom.png`` and
``zoom_animation.png``). The first is a contact sheet: the tornado at five distances, top row
``noise_mode="fixed"``, bottom row ``"adaptive"``. You should see the fixed noise shrink with the
tornado until its streaks are finer than the pixels and turn into grainy aliasing, while the
adaptive streaks keep their width and length on screen at every distance and the far views cost
less (the script prints the render times). The second file is an animated PNG of the adaptive
dolly (40 frames, 12.5 frames per second), which any browser plays: the pattern stays attached
to the funnel and changes level smoothly, with no jumps.
"""

import sys

import numpy as np

import lic3d


def main(sheet: str = "zoom.png", animation: str = "zoom_animation.png") -> None:
    field = lic3d.datasets.tornado((128, 128, 128))
    distances = np.geomspace(14.0, 1.8, 40)
    shown = [0, 10, 20, 30, 39]
    frames = {"fixed": [], "adaptive": []}
    with lic3d.Renderer(size=(256, 256)) as renderer:
        for i, distance in enumerate(distances):
            camera = lic3d.Camera.orbit(field, distance=float(distance))
            for mode in ("fixed", "adaptive"):
                if mode == "fixed" and i not in shown:
                    continue
                frame = renderer.render(field, camera=camera, noise_mode=mode, background="black")
                frames[mode].append(frame)
                if i in shown:
                    print(f"distance {distance:5.2f} {mode:>8s} {frame.stats['render_ms']:7.0f} ms")
    labels = [f"fixed, d = {distances[i]:.1f}" for i in shown]
    labels += [f"adaptive, d = {distances[i]:.1f}" for i in shown]
    sheet_frames = frames["fixed"] + [frames["adaptive"][i] for i in shown]
    lic3d.frame.montage(sheet_frames, columns=len(shown), labels=labels).save(sheet)
    images = [frame.to_image().convert("RGB") for frame in frames["adaptive"]]
    images[0].save(animation, save_all=True, append_images=images[1:], duration=80, loop=0)
    print(f"wrote {sheet} and {animation}")


if __name__ == "__main__":
    main(*sys.argv[1:])
