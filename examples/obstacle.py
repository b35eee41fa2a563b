"""Flow past a sphere with the sphere shown (obstacles="show").

Run ``python examples/obstacle.py [out.png]`` (default ``obstacle.png``). The potential flow
past a sphere (lic3d.datasets.sphere_potential_flow, free stream along +z) with its sphere as
the field's obstacle mask, twice (the middle of the box, |x|, |y| < 0.6, by a clip box): with a
translucent transfer function, the body an opaque grey sphere lit by a headlight inside the
streaks; and cut by a plane through the
centre facing the camera, so that the streaks on the cut bend around the body and stop at it
(obstacles="show" includes "flow-stops": no streak runs through the solid). The script prints
each render's time and counters.
"""

import sys

import lic3d


def main(path: str = "obstacle.png") -> None:
    field = lic3d.datasets.sphere_potential_flow((96, 96, 96), obstacle=True)
    # the middle of the box around the sphere (radius 0.25 in [-1, 1]^3), the free stream up
    box = ((-0.6, -0.6, -1.0), (0.6, 0.6, 1.0))
    camera = lic3d.Camera.orbit(box, azimuth=20.0, elevation=15.0, distance=3.8)
    common = dict(camera=camera, background="black", counters=True, obstacles="show", clip_box=box)
    views = {
        "translucent flow": dict(transfer="semi-transparent", obstacle_color=(0.85, 0.85, 0.8)),
        "cut through the centre": dict(
            clip_planes=[(field.center, -camera.forward)], obstacle_color=(0.9, 0.75, 0.5)
        ),
    }
    frames, labels = [], []
    with lic3d.Renderer(size=(320, 320)) as renderer:
        for label, view in views.items():
            frame = renderer.render(field, **common, **view)
            print(f"{label:<24} {frame.stats['render_ms']:6.0f} ms, "
                  f"{frame.stats['ray_samples']:,d} ray samples, "
                  f"{frame.stats['lic_evaluations']:,d} LIC evaluations")  # fmt: skip
            frames.append(frame)
            labels.append(label)
    lic3d.frame.montage(frames, columns=2, labels=labels).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
