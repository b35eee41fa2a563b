"""Example kernels of every kind, for the kernel tests."""

import numpy as np

from lic3d import kernels


def example_kernel(name: str, n: int):
    """Kernels of every kind by name: the named ones, asymmetric, one-sided, signed arrays."""
    t = np.arange(-n, n + 1) / n
    return {
        "asymmetric": lambda: kernels.asymmetric(),
        "one-sided": lambda: kernels.asymmetric(forward=0.0, backward=0.5),
        "hat": lambda: (1 - 2 * (3 * t) ** 2) * np.exp(-0.5 * (3 * t) ** 2),  # sum > 0, w < 0
        "odd": lambda: -t * np.exp(-0.5 * (3 * t) ** 2),  # zero sum: normalised by sum |w|
        "hole": lambda: np.abs(t),  # non-negative with a zero centre weight
    }.get(name, lambda: name)()
