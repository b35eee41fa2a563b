"""Transfer-function presets: a good image without tuning (``lic3d.TransferFunction.preset``).

Run ``python examples/presets.py [out.png]`` (default ``presets.png``). You should see a
contact sheet of the four presets (columns), on the tornado with its speed as the importance
(top row) and on Rayleigh-Benard convection rolls with ``importance="lambda2"`` (bottom row):

- ``"default"``: the fast part of the flow (the funnel; the roll cores) opaque, the rest clear;
- ``"context-focus"``: the same opaque focus in yellow to red, the rest of the flow kept as
  faint blue context around it (paper figs. 1 and 9d);
- ``"opaque"``: every ray ends in the first streaks it meets, so the box's outer layer of flow
  is shown like a surface LIC, coloured by importance (the roll ends in the bottom row);
- ``"semi-transparent"``: the whole volume contributes faintly, the fast flow more.

Each panel is ``render(field, transfer=<name>)`` with nothing else tuned; the script prints
each render's time.
"""

import sys

import lic3d
from lic3d.transfer import PRESETS


def main(path: str = "presets.png") -> None:
    tornado = lic3d.datasets.tornado((128, 128, 128))
    rolls = lic3d.datasets.benard_rolls((48, 64, 160))
    scenes = [
        ("tornado", tornado, dict()),
        (
            "rolls, lambda2",
            rolls,
            dict(importance="lambda2", camera=lic3d.Camera.orbit(rolls, azimuth=-35, elevation=25)),
        ),
    ]
    frames, labels = [], []
    with lic3d.Renderer(size=(256, 256)) as renderer:
        for name, field, options in scenes:
            for preset in PRESETS:
                frame = renderer.render(field, transfer=preset, background="black", **options)
                label = f"{preset} ({name})"
                print(f"{label:<36} {frame.stats['render_ms']:6.0f} ms")
                frames.append(frame)
                labels.append(label)
    lic3d.frame.montage(frames, columns=len(PRESETS), labels=labels).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
