"""Contrast enhancement of a render: ``contrast="none" | "stretch" | "equalize" | "clahe"``.

Run ``python examples/contrast.py [out.png]`` (default ``contrast.png``). You should see the
tornado four times, on black, labelled: as rendered (``"none"``: mid purples and oranges, the
streaks only a little darker than the gaps between them); ``"stretch"`` (the 1st..99th
percentile of the luminance spread over black to white: the slow funnel bottom darker, the fast
rim brighter); ``"equalize"`` (global histogram equalisation, every luminance equally common:
the strongest change, the whole funnel brighter and pinker, the rim near white); ``"clahe"``
(adaptive and contrast-limited, 8 x 8 tiles: the overall brightness kept, each region's streaks
set apart from their neighbours, in the dark core as on the rim). Every pixel keeps its hue and
its alpha, and the surround stays black. One render is made and enhanced three times
(:func:`lic3d.contrast.enhance` gives the image that rendering with ``contrast=`` gives); the
script prints what each mode costs.
"""

import sys

import lic3d
from lic3d.contrast import enhance


def main(path: str = "contrast.png") -> None:
    field = lic3d.datasets.tornado((128, 128, 128))
    frame = lic3d.render(field, size=(320, 320), background="black")
    frames, labels = [frame], ["contrast='none'"]
    print(f"render                {frame.stats['render_ms']:7.0f} ms")
    for mode in ("stretch", "equalize", "clahe"):
        enhanced = enhance(frame, mode)
        print(f"contrast={mode!r:<12} {enhanced.stats['contrast_ms']:7.1f} ms")
        frames.append(enhanced)
        labels.append(f"contrast={mode!r}")
    lic3d.frame.montage(frames, columns=2, labels=labels).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
