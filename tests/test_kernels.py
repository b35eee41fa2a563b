"""LIC kernel tables (no GL)."""

import numpy as np
import pytest

from lic3d import kernels


@pytest.mark.parametrize("kernel", kernels.KERNELS)
@pytest.mark.parametrize("n", [0, 1, 7, 30])
def test_weights_normalised_and_symmetric(kernel, n):
    w = kernels.weights(kernel, n)
    assert w.shape == (2 * n + 1,)
    assert w.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(w, w[::-1])
    assert np.all(w > 0)


def test_gaussian_shape():
    w = kernels.weights("gaussian", 30)
    # sigma is a third of the half-length: the end weight is exp(-4.5) of the centre's
    assert w[0] / w[30] == pytest.approx(np.exp(-4.5))
    assert w[30 + 10] / w[30] == pytest.approx(np.exp(-0.5))


def test_box_is_flat():
    np.testing.assert_allclose(kernels.weights("box", 5), np.full(11, 1 / 11))


def test_errors():
    with pytest.raises(ValueError, match="kernel must be one of 'gaussian', 'box'; got 'tent'"):
        kernels.weights("tent", 3)
    with pytest.raises(ValueError, match="lic_steps must be an integer"):
        kernels.weights("box", 2.5)
