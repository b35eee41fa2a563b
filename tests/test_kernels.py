"""LIC kernel tables and the std of rho they give (no GL)."""

import numpy as np
import pytest

import lic3d
from _kernels import example_kernel
from lic3d import kernels, noise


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
    with pytest.raises(ValueError, match="kernel must be one of 'gaussian', 'box', 'tent'; got"):
        kernels.weights("triangle", 3)
    with pytest.raises(ValueError, match="lic_steps must be an integer"):
        kernels.weights("box", 2.5)


@pytest.mark.parametrize("n", [0, 1, 5, 30])
def test_tent_is_the_analytic_triangle(n):
    """``n + 1 - |j|``: zero one step past each end (every sample counts), normalised; it is the
    box of n + 1 samples convolved with itself."""
    j = np.arange(-n, n + 1)
    np.testing.assert_allclose(kernels.weights("tent", n), (n + 1 - np.abs(j)) / (n + 1) ** 2)
    box = np.ones(n + 1)
    np.testing.assert_allclose(kernels.weights("tent", n), np.convolve(box, box) / (n + 1) ** 2)


def test_asymmetric_is_a_piecewise_gaussian():
    n, fwd, bwd = 24, 0.4, 0.1
    w = kernels.weights(kernels.asymmetric(forward=fwd, backward=bwd), n)
    t = np.arange(n + 1) / n
    # entry n + j is sample j: j > 0 is the forward trace (along +v)
    np.testing.assert_allclose(w[n:] / w[n], np.exp(-0.5 * (t / fwd) ** 2))
    np.testing.assert_allclose(w[n::-1] / w[n], np.exp(-0.5 * (t / bwd) ** 2))
    assert w.sum() == pytest.approx(1.0)
    assert w[n + 6] > 10 * w[n - 6]  # a quarter of the way: the forward half is much longer
    third = kernels.GAUSSIAN_SIGMA
    sym = kernels.weights(kernels.asymmetric(forward=third, backward=third), n)
    np.testing.assert_allclose(sym, kernels.weights("gaussian", n), rtol=1e-15)
    one_sided = kernels.weights(kernels.asymmetric(forward=0.3, backward=0.0), n)
    assert np.all(one_sided[:n] == 0.0) and np.all(one_sided[n:] > 0)
    # the defaults: a long forward half (the tail upstream), a short backward one (the head)
    default = kernels.asymmetric()
    assert (default.forward, default.backward) == (1 / 3, 1 / 12)


def test_user_arrays_are_normalised_by_their_sum_or_magnitude():
    hat = np.array([-1.0, 2.0, 5.0, 2.0, -1.0])  # sum 7
    np.testing.assert_allclose(kernels.weights(hat, 2), hat / 7)
    np.testing.assert_allclose(kernels.weights(-hat, 2), hat / 7)  # divided by the (< 0) sum
    odd = np.array([-1.0, -2.0, 0.0, 2.0, 1.0])  # sum 0: by sum |w| = 6
    np.testing.assert_allclose(kernels.weights(odd, 2), odd / 6)
    near = np.array([-1.0, -2.0, 0.0, 2.0, 1.0 + 1e-3])  # |sum| < 1% of sum |w|
    np.testing.assert_allclose(kernels.weights(near, 2), near / np.abs(near).sum())
    ramp = [1, 2, 3, 4, 5]  # a list of ints is an array of weights
    np.testing.assert_allclose(kernels.weights(ramp, 2), np.arange(1, 6) / 15)
    assert not kernels.is_signed(kernels.weights(ramp, 2))
    assert kernels.is_signed(kernels.weights(hat, 2))
    assert kernels.is_signed(kernels.weights([1, 1, 0, 1, 1], 2))  # a centre weight of 0


def test_user_arrays_are_keyed_by_content():
    """The renderer caches the kernel's uniform block by the kernel: an array's key is its
    content, not its identity, and it is hashable (cache keys of derived tables too)."""
    a = np.linspace(0.0, 1.0, 7)
    ka, kb = kernels.as_kernel(a), kernels.as_kernel(a.copy())
    assert ka == kb and hash(ka) == hash(kb) and ka is not kb
    b = a.copy()
    b[3] += 1e-12
    assert kernels.as_kernel(b) != ka
    a[0] = 5.0  # the caller's array changing later changes nothing
    assert ka.values[0] == 0.0 and ka == kb
    with pytest.raises(ValueError, match="read-only"):
        ka.values[0] = 1.0
    lic = lic3d.options.resolve_lic(lic3d.VectorField(np.zeros((2, 2, 2, 3))), lic_steps=3,
                                    kernel=b)  # fmt: skip
    assert lic.kernel == kernels.as_kernel(b)
    assert {lic.kernel: 1}  # hashable


@pytest.mark.parametrize("name", ["tent", "box", "asymmetric", "one-sided", "hat", "odd"])
def test_lic_std_predicts_uniform_flow_lic_of_any_kernel(name):
    """``noise.lic_std`` takes any weights: its prediction is the measured std of rho of the
    reference LIC along straight lines, for every kind of kernel (as
    ``test_lic_std_predicts_uniform_flow_lic`` for the Gaussian)."""
    n = 10
    kernel = example_kernel(name, n)
    field = lic3d.datasets.uniform((8, 8, 8), direction=(1, 0, 0))
    tpl = noise.dense(32, rng=2)
    rng = np.random.default_rng(0)
    pts = np.column_stack([0.2 + 0.6 * rng.random(8000), rng.random(8000), rng.random(8000)])
    opts = dict(noise=tpl, noise_scale=1 / 64, lic_steps=n, lic_step=1 / 64, kernel=kernel)
    rho = lic3d.reference.probe(field, pts, **opts)
    predicted = noise.lic_std(tpl, kernels.weights(kernel, n), 1.0)
    lic = lic3d.options.resolve_lic(field, **opts)
    assert lic.rho_std == pytest.approx(predicted)
    assert np.std(rho) == pytest.approx(predicted, rel=0.03)
