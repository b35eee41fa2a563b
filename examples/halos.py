"""Halos by limb darkening (paper sec. 5.3, fig. 7).

Run ``python examples/halos.py [out.png]`` (default ``halos.png``). You should see the tornado
with sparse noise (separate streaks), left without halos, right with ``TransferFunction(halo=0.5)``;
the bottom row enlarges the same detail. With halos every streak has a dark outline, so where
one passes in front of another the two stay apart instead of merging into one bright patch;
the image is a little darker overall. ``benchmarks/halos.py`` measures the separation.
"""

import sys

import numpy as np

import lic3d


def main(path: str = "halos.png") -> None:
    field = lic3d.datasets.tornado((128, 128, 128))
    frames, labels = [], []
    with lic3d.Renderer(size=(384, 384)) as renderer:
        for halo in (0.0, 0.5):
            tf = lic3d.TransferFunction(halo=halo)
            frame = renderer.render(field, noise="sparse", transfer=tf, background="black")
            frames.append(frame)
            labels.append(f"halo={halo}")
    for frame, label in list(zip(frames, labels, strict=True)):
        detail = frame.pixels[60:156, 140:236]  # rows, columns of the upper funnel
        frames.append(lic3d.Frame(np.repeat(np.repeat(detail, 4, axis=0), 4, axis=1)))
        labels.append(f"{label}, detail x4")
    lic3d.frame.montage(frames, columns=2, labels=labels).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
