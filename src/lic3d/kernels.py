"""LIC filter kernels, tabulated at the integration samples.

The LIC sum ``rho = sum_{j=-n..n} w_j N(sigma(s_j))`` with ``s_j = j * lic_step`` uses the kernel
``k`` over the support ``[-L, L]``, ``L = n * lic_step``. Because the samples are equidistant the
kernel is needed only at ``t_j = j / n`` in [-1, 1]: :func:`weights` returns those 2n+1 values. The
GPU reads them as float32 from a uniform block (a one-row texture read with ``texelFetch`` beyond
4096 weights; no filtering either way) and the reference uses the same array, so both sum with
identical weights. Where the trace stops early the sum is
renormalised over the samples actually taken.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from . import _validate

Kernel = Literal["gaussian", "box"]
KERNELS: tuple[str, ...] = ("gaussian", "box")

#: Standard deviation of the Gaussian kernel as a fraction of the half-length ``L``.
GAUSSIAN_SIGMA = 1.0 / 3.0


def weights(kernel: Kernel, lic_steps: int) -> np.ndarray:
    """Kernel values ``k(t_j)`` at ``t_j = j / n``, j = -n..n, normalised to sum 1.

    Parameters
    ----------
    kernel : {"gaussian", "box"}
        ``"gaussian"``: ``exp(-t^2 / (2 sigma^2))`` with sigma = 1/3 of the half-length (the
        support ends at 3 sigma, where the weight is 1.1% of the centre's). ``"box"``: 1.
    lic_steps : int
        Steps per direction, n >= 0.

    Returns
    -------
    ndarray, shape (2 n + 1,), float64
        Entry ``j + n`` belongs to sample ``j``.
    """
    _validate.choice("kernel", kernel, KERNELS)
    n = _validate.integer("lic_steps", lic_steps, low=0)
    t = np.arange(-n, n + 1, dtype=np.float64) / max(n, 1)
    if kernel == "gaussian":
        k = np.exp(-0.5 * (t / GAUSSIAN_SIGMA) ** 2)
    else:
        k = np.ones_like(t)
    return k / k.sum()
