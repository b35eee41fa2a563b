"""Focus and context with a lambda2 importance volume (paper fig. 9d): Rayleigh-Benard rolls.

Run ``python examples/focus_context.py [out.png]`` (default ``focus_context.png``). You should
see a slab of convection rolls, four rolls side by side, each turning about an axis along y.
The vortex cores, where ``-lambda2`` is in the top half of its range, are opaque tubes coloured
yellow to red by vortex strength; the rest of the flow is kept as faint blue context, so the
circulating streaks around and between the cores stay visible. Samples outside the cores cost a
LIC only where their faint opacity is non-zero: the script prints how many LIC integrals the
focus alone needs against focus plus context.
"""

import sys

import numpy as np

import lic3d
from lic3d import TransferFunction


def focus_context_transfer(context: float = 0.06) -> TransferFunction:
    """Blue, nearly clear context for t < 0.5; opaque yellow-to-red focus above it."""
    t = np.linspace(0.0, 1.0, 256)
    blue = np.array([0.25, 0.45, 0.95])
    yellow, red = np.array([1.0, 0.9, 0.2]), np.array([0.85, 0.1, 0.05])
    w = np.clip((t - 0.5) / 0.5, 0.0, 1.0)[:, None]
    colors = np.where(t[:, None] < 0.5, blue, (1 - w) * yellow + w * red)
    opacity = np.interp(t, [0.0, 0.5, 0.65, 1.0], [context, context, 1.0, 1.0])
    return TransferFunction(colormap=colors, opacity=opacity)


def main(path: str = "focus_context.png") -> None:
    field = lic3d.datasets.benard_rolls((48, 64, 160))
    camera = lic3d.Camera.orbit(field, azimuth=-35, elevation=25)
    with lic3d.Renderer(size=(640, 400)) as renderer:
        opts = dict(camera=camera, importance="lambda2", background="black", counters=True)
        frame = renderer.render(field, transfer=focus_context_transfer(), **opts)
        focus = renderer.render(field, transfer=focus_context_transfer(0.0), **opts)
    print(
        f"LIC integrals: {frame.stats['lic_evaluations']} with context, "
        f"{focus.stats['lic_evaluations']} for the focus alone"
    )
    frame.save(path)
    print(f"wrote {path}: {frame.stats['render_ms']:.0f} ms on {frame.stats['gl_renderer']}")


if __name__ == "__main__":
    main(*sys.argv[1:])
