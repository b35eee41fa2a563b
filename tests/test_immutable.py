"""Data objects are immutable: the renderer caches GPU resources by their uid (or content key), so
nothing a user can reach may change what a cache entry or cache key stands for."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest

import lic3d
from lic3d import TransferFunction, importance, noise, transfer
from lic3d.lighting import Light

READ_ONLY = r"read-only|not writeable|WRITEABLE"


def assert_frozen_array(arr: np.ndarray) -> None:
    before = arr.copy()
    with pytest.raises(ValueError, match=READ_ONLY):
        arr[...] = 0
    with pytest.raises(ValueError, match=READ_ONLY):
        arr.flags.writeable = True  # not even deliberately
    np.testing.assert_array_equal(arr, before)


def arrays_of(tf: TransferFunction):
    return [tf.colors, tf.opacity, tf.density_opacity, tf.density_luminance]


# -- TransferFunction -----------------------------------------------------------------------
@pytest.mark.parametrize("name", transfer.BUILTIN_COLORMAPS)
def test_builtin_colormap_tables_cannot_be_edited(name):
    tf = TransferFunction(colormap=name)
    expected = TransferFunction(colormap=name).colors.copy()
    for arr in arrays_of(tf):
        assert_frozen_array(arr)
    np.testing.assert_array_equal(TransferFunction(colormap=name).colors, expected)


def test_colormap_helper_returns_a_private_table():
    table = transfer.colormap("magma")
    table[:] = 0.0  # the caller's own copy
    assert TransferFunction().colors.max() > 0.9
    assert transfer.colormap("magma").max() > 0.9


def test_transfer_function_copies_what_it_is_given():
    cmap = np.linspace(0, 1, 12).reshape(4, 3)
    opacity = np.linspace(0, 1, 5)
    tf = TransferFunction(colormap=cmap, opacity=opacity, value_range=[0.0, 2.0])
    cmap[:] = 0.5
    opacity[:] = 0.5
    np.testing.assert_array_equal(tf.colors, np.linspace(0, 1, 12, dtype=np.float32).reshape(4, 3))
    np.testing.assert_array_equal(tf.opacity, np.linspace(0, 1, 5, dtype=np.float32))
    assert_frozen_array(tf.colormap)
    np.testing.assert_array_equal(tf.colormap, np.linspace(0, 1, 12).reshape(4, 3))
    assert tf.value_range == (0.0, 2.0) and isinstance(tf.value_range, tuple)


def test_transfer_function_attributes_are_frozen():
    tf = TransferFunction()
    for name in ("colormap", "opacity", "value_range", "colors", "uid"):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(tf, name, None)


@pytest.mark.parametrize("how", ["copy", "deepcopy", "pickle"])
def test_copied_transfer_functions_stay_read_only(how):
    tf = TransferFunction(colormap=np.eye(3))
    other = {
        "copy": copy.copy,
        "deepcopy": copy.deepcopy,
        "pickle": lambda t: pickle.loads(pickle.dumps(t)),
    }[how](tf)
    assert other.uid != tf.uid
    for a, b in zip(arrays_of(other), arrays_of(tf), strict=True):
        np.testing.assert_array_equal(a, b)
        assert_frozen_array(a)
    assert_frozen_array(other.colormap)


def test_editing_a_transfer_function_cannot_leave_a_stale_texture(renderer, tornado_small):
    """The GPU cache is keyed by uid: an edit that went through would never be uploaded."""
    tf = TransferFunction(colormap="viridis")
    before = renderer.render(tornado_small, transfer=tf, lic_steps=3).rgba
    with pytest.raises(ValueError, match=READ_ONLY):
        tf.colors[:] = 1.0
    after = renderer.render(tornado_small, transfer=tf, lic_steps=3).rgba
    np.testing.assert_array_equal(after, before)
    fresh = renderer.render(
        tornado_small, transfer=TransferFunction(colormap="viridis"), lic_steps=3
    ).rgba
    np.testing.assert_array_equal(fresh, before)


# -- NoiseTemplate --------------------------------------------------------------------------
def test_noise_template_is_immutable():
    tpl = noise.dense(8, band=[0.15, 0.3], rng=5)
    assert_frozen_array(tpl.data)
    assert_frozen_array(tpl.gradient())
    assert tpl.band == (0.15, 0.3) and isinstance(tpl.band, tuple)
    with pytest.raises(TypeError, match="read-only"):
        tpl.params["size"] = 16
    with pytest.raises(TypeError, match="read-only"):
        tpl.params.update(size=16)
    with pytest.raises(TypeError, match="read-only"):
        del tpl.params["band"]
    assert tpl.params == {"size": (8, 8, 8), "band": (0.15, 0.3)}
    for name in ("data", "kind", "band", "seed", "params"):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(tpl, name, None)
    assert noise.dense(8, band=(0.15, 0.3), rng=5) is tpl  # the cached one, unchanged


def test_custom_noise_template_copies_its_inputs():
    data = np.random.default_rng(2).standard_normal((4, 4, 4))
    params = {"note": "mine"}
    band = [0.1, 0.2]
    tpl = lic3d.NoiseTemplate(data, band=band, params=params)
    data[:] = 0.0
    params["note"] = "changed"
    band[0] = 0.0
    assert tpl.data.std() > 0.5
    assert tpl.params == {"note": "mine"}
    assert tpl.band == (0.1, 0.2)


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_copied_noise_templates_stay_immutable(how):
    tpl = noise.sparse(8, points=3, rng=1)
    other = copy.deepcopy(tpl) if how == "deepcopy" else pickle.loads(pickle.dumps(tpl))
    assert other.uid != tpl.uid
    assert_frozen_array(other.data)
    assert other.params == tpl.params
    with pytest.raises(TypeError, match="read-only"):
        other.params["points"] = 4


# -- Light, Importance ----------------------------------------------------------------------
def test_light_is_frozen():
    light = Light(direction=[1, 2, 2])
    assert light.direction == pytest.approx((1 / 3, 2 / 3, 2 / 3))
    assert isinstance(light.direction, tuple)
    with pytest.raises(dataclasses.FrozenInstanceError):
        light.ambient = 1.0


@pytest.mark.parametrize("which", ["array", "lambda2"])
def test_importance_values_are_read_only(which):
    field = lic3d.datasets.tornado((8, 8, 8))
    arr = np.random.default_rng(6).random(field.shape)
    imp = importance.resolve_importance(field, arr if which == "array" else "lambda2")
    assert_frozen_array(imp.values)
    with pytest.raises(dataclasses.FrozenInstanceError):
        imp.scale = 2.0
    assert isinstance(imp.key, tuple) and isinstance(imp.default_range, tuple)
    again = importance.resolve_importance(field, arr.copy() if which == "array" else "lambda2")
    assert again is imp


def test_kernel_weights_are_read_only():
    """The renderer caches the kernel texture by (kernel, lic_steps): its weights must not
    change behind that key."""
    lic = lic3d.options.resolve_lic(lic3d.VectorField(np.zeros((2, 2, 2, 3))), lic_steps=4)
    with pytest.raises(ValueError, match="read-only"):
        lic.weights[0] = 1.0


@pytest.mark.parametrize("how", ["new", "copy", "deepcopy", "pickle"])
def test_kernel_arrays_stay_read_only_in_copies(how):
    """A kernel array is cached by its digest (the uniform block, the coverage tables): its
    values may not change behind it in a copy either (unpickled arrays come back writable)."""
    kernel = lic3d.kernels.as_kernel([1.0, 3.0, -1.0])
    clone = {
        "new": lambda x: x,
        "copy": copy.copy,
        "deepcopy": copy.deepcopy,
        "pickle": lambda x: pickle.loads(pickle.dumps(x)),
    }[how](kernel)
    assert clone == kernel and hash(clone) == hash(kernel)
    _refuses_writes(clone.values)
    np.testing.assert_array_equal(clone.values, [1.0, 3.0, -1.0])


def _refuses_writes(array) -> None:
    with pytest.raises(ValueError, match="read-only"):
        array[...] = 0
    with pytest.raises(ValueError, match="cannot set WRITEABLE flag"):
        array.flags.writeable = True


@pytest.mark.parametrize("how", ["new", "copy", "deepcopy", "pickle"])
def test_vector_field_and_camera_arrays_cannot_be_made_writable(how):
    """The field texture is cached by uid and the camera's basis is derived once: neither
    array may change, not even through flags.writeable = True, in copies either."""
    field = lic3d.VectorField(np.ones((2, 2, 2, 3)))
    cam = lic3d.Camera((0.0, -5.0, 1.0), (0.0, 0.0, 0.0))
    clone = {
        "new": lambda x: x,
        "copy": copy.copy,
        "deepcopy": copy.deepcopy,
        "pickle": lambda x: pickle.loads(pickle.dumps(x)),
    }[how]
    field, cam = clone(field), clone(cam)
    _refuses_writes(field.data)
    for name in ("position", "focal_point", "view_up"):
        _refuses_writes(getattr(cam, name))
