"""The two volume renderers side by side: ray casting and texture slicing (paper sec. 6.2).

Run ``python examples/slicing.py [out.png]`` (default ``slicing.png``). You should see the
tornado drawn by the ray caster (``method="raycast"``), by the slicing renderer
(``method="slicing"``: view-aligned slabs blended front to back into a 16-bit float target, a
depth mask per slab so the early depth test skips the LIC of culled fragments), by the slicing
renderer into an 8-bit target (the paper's standard framebuffer), and the difference between
the first two, amplified 8 times. The two renderers sample the same volume at points up to a
ray step apart (planes of equal eye depth against equal steps from each ray's entry), so the
difference is fine noise with no structure, larger at the silhouette. The script prints each
render's time and LIC evaluations: with the same culling both evaluate about the same number.
"""

import sys

import numpy as np

import lic3d


def main(path: str = "slicing.png") -> None:
    field = lic3d.datasets.tornado((128, 128, 128))
    camera = lic3d.Camera.orbit(field)
    methods = {
        "raycast": dict(method="raycast"),
        "slicing (rgba16f)": dict(method="slicing"),
        "slicing (rgba8)": dict(method="slicing", target_format="rgba8"),
    }
    frames, labels = [], []
    with lic3d.Renderer(size=(320, 320)) as renderer:
        for label, options in methods.items():
            frame = renderer.render(
                field, camera=camera, transfer="semi-transparent", background="black",
                counters=True, **options,
            )  # fmt: skip
            print(f"{label:<20} {frame.stats['render_ms']:6.0f} ms, "
                  f"{frame.stats['lic_evaluations']:,d} LIC evaluations")  # fmt: skip
            frames.append(frame)
            labels.append(label)
    diff = np.abs(frames[0].rgba.astype(np.int16) - frames[1].rgba.astype(np.int16))
    amplified = np.clip(8 * diff[..., :3].max(axis=-1) / 255.0, 0.0, 1.0)
    frames.append(lic3d.Frame(np.dstack([amplified] * 3 + [np.ones_like(amplified)])))
    labels.append("|raycast - slicing| x 8")
    print(f"mean |difference| {diff[..., :3].max(axis=-1).mean() / 255:.4f}")
    lic3d.frame.montage(frames, columns=4, labels=labels).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
