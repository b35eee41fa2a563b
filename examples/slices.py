"""LIC on slices: standalone slices in both modes and opaque slices inside a volume rendering.

Run ``python examples/slices.py [out.png]`` (default ``docs/slices.png``). You should see the
tornado in three rows of four. Top: the "volume" slices (a cut through the 3D LIC) at x = 1/2,
y = 1/2, z = 1/2 and on an oblique plane through the centre. Middle: the same planes in
"surface" mode (the field's normal component removed): the horizontal slice looks alike (the
tornado swirls mostly in z planes), the vertical ones show long streaks of the flow's in-plane
part where the volume mode shows the swirl crossing the plane as short dashes. Bottom: the
volume rendering; the same with an opaque slice at z = 0.35 inside it (the semi-transparent
funnel above it composites over the slice, nothing below it is sampled); the near half cut away
and left open; the same cut capped with an opaque face. The script prints each panel's time and
LIC evaluations.
"""

import sys

import lic3d


def main(path: str = "docs/slices.png") -> None:
    field = lic3d.datasets.tornado((128, 128, 128))
    camera = lic3d.Camera.orbit(field)
    planes = {
        "x = 1/2": dict(axis="x", position=0.5),
        "y = 1/2": dict(axis="y", position=0.5),
        "z = 1/2": dict(axis="z", position=0.5),
        "oblique": dict(origin=field.center, normal=(1.0, -0.6, 0.8)),
    }
    frames, labels = [], []

    def keep(frame, label):
        print(f"{label:<28} {frame.stats['render_ms']:6.0f} ms, "
              f"{frame.stats['lic_evaluations']:,d} LIC evaluations")  # fmt: skip
        frames.append(frame)
        labels.append(label)

    size = (256, 256)
    with lic3d.Renderer(size=size) as renderer:
        for mode in ("volume", "surface"):
            for name, where in planes.items():
                frame = renderer.slice(field, size=size, mode=mode, background="black",
                                       counters=True, **where)  # fmt: skip
                keep(frame, f"{mode}: {name}")
        cut = dict(clip_planes=[(field.center, -camera.forward)])
        scenes = {
            "volume": {},
            "opaque slice z = 0.35": dict(slices=[lic3d.Slice.axis("z", 0.35)]),
            "near half cut, open": cut,
            "near half cut, capped": dict(cut, clip_caps=True),
        }
        for label, scene in scenes.items():
            frame = renderer.render(field, camera=camera, background="black", counters=True,
                                    **scene)  # fmt: skip
            keep(frame, label)
    lic3d.frame.montage(frames, columns=4, labels=labels).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
