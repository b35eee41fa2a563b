"""Oriented streaks and speed (paper fig. 12): sparse noise with a symmetric and an asymmetric
kernel, with unit-speed steps and with steps proportional to the speed, on a thin slab of
solid-body rotation seen from above (speed proportional to the distance from the centre).

Run ``python examples/olic.py [out.png]`` (default ``olic.png``). You should see four labelled
panels, each blob of the sparse noise drawn as one streak around the centre (the flow turns
counter-clockwise). Top left, the Gaussian kernel: symmetric streaks of one length, which show
the flow's direction only up to its sign. Top right, ``lic3d.kernels.asymmetric()`` with a long
forward and a short backward half: each streak is a comet, bright and sharp at its downstream
end (its head) and fading upstream (its tail). Bottom left, the same kernel with
``normalize=False`` (paper fig. 12b): steps proportional to the speed, so the streaks are long
at the rim, where the flow is fastest, and shrink to dots towards the still centre. Bottom
right, a close-up of the upper right quarter of the top right panel, where the flow goes up and
to the left: so do the comets' bright heads.
"""

import sys

import numpy as np

import lic3d
from lic3d import Camera, TransferFunction, kernels, noise
from lic3d.transfer import piecewise, z_table


def slab_vortex(n: int = 64) -> lic3d.VectorField:
    """Rotation ``v = (-(y - 1/2), x - 1/2, 0)`` on [0, 1]^2 x [0, 0.06]."""
    y, x = np.mgrid[0:n, 0:n] / (n - 1)
    data = np.zeros((4, n, n, 3))
    data[..., 0] = -(y - 0.5)
    data[..., 1] = x - 0.5
    return lic3d.VectorField(data, spacing=(1 / (n - 1), 1 / (n - 1), 0.02))


def main(path: str = "olic.png") -> None:
    field = slab_vortex()
    c = field.center
    above = Camera(c + (0, 0, 2.2), c, view_up=(0, 1, 0), fov=30)
    close = Camera(c + (0.25, 0.25, 0.9), c + (0.25, 0.25, 0), view_up=(0, 1, 0), fov=30)
    transfer = TransferFunction(
        colormap="viridis",  # by speed
        opacity=piecewise([(0.0, 0.0), (0.05, 0.0), (0.1, 1.0), (1.0, 1.0)]),
        density_opacity=z_table([(0.2, 0.0), (3.0, 1.0)]),
        density_luminance=z_table([(0.2, 0.05), (4.0, 1.0)]),  # the streaks' brightness profile
    )
    common = dict(
        noise=noise.sparse((256, 256, 16), points=300, sigma=1.5),
        noise_scale=1 / 256,
        noise_mode="fixed",
        lic_steps=30,
        transfer=transfer,
        background="black",
    )
    comet = kernels.asymmetric(forward=0.5, backward=1 / 20)
    panels = {
        "gaussian kernel": dict(camera=above),
        "asymmetric kernel (heads downstream)": dict(camera=above, kernel=comet),
        "asymmetric, normalize=False (length ~ speed)": dict(
            camera=above, kernel=comet, normalize=False
        ),
        "close-up of the asymmetric kernel (top right)": dict(camera=close, kernel=comet),
    }
    frames = []
    with lic3d.Renderer(size=(360, 360)) as renderer:
        for label, options in panels.items():
            frame = renderer.render(field, **common, **options)
            print(f"{label:<46} {frame.stats['render_ms']:6.0f} ms")
            frames.append(frame)
    lic3d.frame.montage(frames, columns=2, labels=list(panels)).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
