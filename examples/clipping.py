"""Cutting into the volume with clipping planes (paper sec. 6.1, fig. 9b).

Run ``python examples/clipping.py [out.png]`` (default ``clipping.png``). You should see the
tornado three times: whole; with the half nearer the camera cut away by a plane through its
axis (the cut face shows the streaks inside the funnel, continuous with those around it,
because the LIC itself is not cut); and cut by a clip box that keeps a lower corner. The
script prints each render's time and LIC evaluations: clipped space costs nothing.
"""

import sys

import lic3d


def main(path: str = "clipping.png") -> None:
    field = lic3d.datasets.tornado((128, 128, 128))
    camera = lic3d.Camera.orbit(field)
    cuts = {
        "whole": {},
        "clip_planes: the near half": dict(clip_planes=[(field.center, -camera.forward)]),
        "clip_box: a lower corner": dict(clip_box=((0.0, 0.0, 0.0), (0.7, 0.7, 0.6))),
    }
    frames, labels = [], []
    with lic3d.Renderer(size=(320, 320)) as renderer:
        for label, cut in cuts.items():
            frame = renderer.render(field, camera=camera, background="black", counters=True, **cut)
            print(f"{label:<28} {frame.stats['render_ms']:6.0f} ms, "
                  f"{frame.stats['lic_evaluations']:,d} LIC evaluations")  # fmt: skip
            frames.append(frame)
            labels.append(label)
    lic3d.frame.montage(frames, columns=3, labels=labels).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
