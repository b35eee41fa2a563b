"""A steady flow that moves: the tornado animated by a ripple kernel's phase, as an APNG.

Run ``python examples/animation.py [out.png]`` (default ``animation.png``; ``.gif``, ``.webp``
and, with ``lic3d[video]``, ``.mp4`` work too). You should see the tornado's streaks flowing
along the funnel, upward and around, in a loop of 16 frames that repeats without a jump (the
ripple's phase runs once through 2 pi). The field never changes: only the kernel's weights do,
so every frame after the first uploads nothing but 31 kernel weights. The script prints the
time per frame.
"""

import sys

import lic3d


def main(path: str = "animation.png") -> None:
    field = lic3d.datasets.tornado((96, 96, 96))
    anim = lic3d.animate(
        field,
        path,
        frames=16,
        motion="flow",
        size=(200, 200),
        fps=12,
        background="black",
        kernel=lic3d.kernels.ripple(waves=2),
    )
    per_frame = [f.stats["wall_time_ms"] for f in anim]
    print(f"{len(anim)} frames, first {per_frame[0]:.0f} ms, then "
          f"{sum(per_frame[1:]) / (len(anim) - 1):.0f} ms each")  # fmt: skip
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
