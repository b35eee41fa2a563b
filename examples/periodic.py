"""Periodic boundaries: the ABC flow as one period of a periodic box.

Run ``python examples/periodic.py [out.png]`` (default ``periodic.png``). You should see the
ABC flow three times: clamped (the classic sampling, the last node on 2 pi; streaks near the
faces are one-sided, cut where they leave the box, and read as short noisy dashes there);
periodic (one period ``[0, 2 pi)``, ``endpoint=False``: streamlines wrap around, so the streaks
at the faces are as long as inside); and the same periodic flow shifted by half a period along x
and y, which puts the former faces x = 0 and y = 0 through the middle of the box: no seam shows
there. The script prints each render's time and LIC steps per evaluation.
"""

import sys

import numpy as np

import lic3d
import lic3d.boundary


def main(path: str = "periodic.png") -> None:
    n = 64
    period = lic3d.datasets.abc(n, endpoint=False)
    half = n // 2
    # the same flow, origin moved back by half a period in x and y: the world-fixed noise (its
    # tile is the period) and the field agree with the unshifted one at every world point
    shifted = lic3d.VectorField(
        np.roll(period.data, (half, half), axis=(1, 2)),
        spacing=period.spacing,
        origin=(-np.pi, -np.pi, 0.0),
    )
    scenes = {
        "clamp (last node on 2 pi)": (lic3d.datasets.abc(n + 1), "clamp"),
        "periodic": (period, "periodic"),
        "periodic, shifted by pi in x, y": (shifted, "periodic"),
    }
    frames, labels = [], []
    with lic3d.Renderer(size=(320, 320)) as renderer:
        for label, (field, boundary) in scenes.items():
            # framing the box rendered: one period on a periodic axis
            box = lic3d.boundary.domain_extent(field, (boundary == "periodic",) * 3)
            bounds = np.stack([field.origin, field.origin + box])
            camera = lic3d.Camera.orbit(bounds, azimuth=30.0, elevation=25.0)
            frame = renderer.render(
                field, camera=camera, boundary=boundary, background="black", counters=True
            )
            s = frame.stats
            steps = s["lic_steps"] / s["lic_evaluations"]
            print(f"{label:<32} {s['render_ms']:6.0f} ms, {steps:5.1f} LIC steps per evaluation")
            frames.append(frame)
            labels.append(label)
    lic3d.frame.montage(frames, columns=3, labels=labels).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
