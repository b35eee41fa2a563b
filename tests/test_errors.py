"""Every ValueError names the argument, shows the bad value and says what is allowed.

One case per message in the package. GPU-free except the renderer-level options, which are all
validated before anything is sent to the GPU.
"""

from __future__ import annotations

import argparse
import os
import struct
import zipfile
import zlib

import numpy as np
import pytest

import lic3d
from _files import VECTOR_TAG, compressed_array, npy_bytes, small_vti
from lic3d import (
    Camera,
    TransferFunction,
    VectorField,
    animation,
    cli,
    datasets,
    interop,
    kernels,
    noise,
    transfer,
)
from lic3d.options import (
    check_lic_volume,
    check_points,
    resolve_background,
    resolve_lic,
    resolve_render,
)

Z = np.zeros((3, 3, 3, 3))
FIELD = VectorField(Z)
CAM = {"position": (0, -5, 0), "focal_point": (0, 0, 0)}
BOX = np.array([[0, 0, 0], [1, 1, 1]])

CASES = {
    # VectorField
    "data dtype": (
        lambda: VectorField(Z.astype(complex)),
        r"data must have a real numeric dtype .*got dtype complex128",
    ),
    "data shape": (
        lambda: VectorField(Z[..., :2]),
        r"data must have shape \(nz, ny, nx, 3\).*got shape \(3, 3, 3, 2\)",
    ),
    "data nodes": (
        lambda: VectorField(Z[:1]),
        r"data needs at least 2 nodes on every axis; got .* = \(1, 3, 3\)",
    ),
    "copy flag": (
        lambda: VectorField(Z, copy="no"),
        r"copy must be True or False; got 'no'",
    ),
    "spacing sign": (
        lambda: VectorField(Z, spacing=(1, 0, 1)),
        r"spacing must be > 0 on every axis; got \[1.0, 0.0, 1.0\]",
    ),
    "spacing shape": (
        lambda: VectorField(Z, spacing=(1, 1)),
        r"spacing must be 3 real numbers \(x, y, z\); got shape \(2,\)",
    ),
    "spacing type": (
        lambda: VectorField(Z, spacing="x"),
        r"spacing must be 3 real numbers; got 'x'",
    ),
    "spacing finite": (
        lambda: VectorField(Z, spacing=np.nan),
        r"spacing must be finite; got \[nan, nan, nan\]",
    ),
    "spacing huge": (
        lambda: VectorField(Z, spacing=1e308),
        r"spacing must be between 1e-300 and 1e\+300 on every axis .*; got \[1e\+308, ",
    ),
    "origin finite": (
        lambda: VectorField(Z, origin=(0, np.inf, 0)),
        r"origin must be finite; got \[0.0, inf, 0.0\]",
    ),
    "from_xyz shape": (
        lambda: VectorField.from_xyz(Z[..., 0]),
        r"data must have shape \(nx, ny, nz, 3\); got shape \(3, 3, 3\)",
    ),
    "texture_format": (
        lambda: FIELD.texture_data("rgb8"),
        r"texture_format must be one of 'rgba8', 'rgba16f', 'rgba32f'; got 'rgb8'",
    ),
    # noise
    "band order": (
        lambda: noise.dense(8, band=(0.3, 0.1)),
        r"band must satisfy 0 < lo < hi < 0.5 .*got \(0.3, 0.1\)",
    ),
    "band shape": (
        lambda: noise.dense(8, band=0.2),
        r"band must be \(lo, hi\) in cycles per voxel; got 0.2",
    ),
    "template band": (
        lambda: lic3d.NoiseTemplate(np.zeros((4, 4, 4)), band=(0.3, 0.1)),
        r"band must be None or \(lo, hi\) in cycles per voxel with 0 <= lo < hi; got \(0.3, 0.1\)",
    ),
    "template params": (
        lambda: lic3d.NoiseTemplate(np.zeros((4, 4, 4)), params=[("size", 4)]),
        r"params must be a dict of generation parameters; got list",
    ),
    "band empty": (
        lambda: noise.dense(8, band=(0.01, 0.02)),
        r"band \(0.01, 0.02\) holds no frequency of a 8x8x8 grid",
    ),
    "noise size": (lambda: noise.dense(2), r"size must be an integer in \[4, 512\]; got 2"),
    "noise size type": (lambda: noise.dense(8.5), r"size must be an integer; got 8.5"),
    "noise edges": (
        lambda: noise.dense((8, 8)),
        r"size must be an integer or \(nx, ny, nz\); got \(8, 8\)",
    ),
    "domain extent": (
        lambda: noise.domain_size((1.0, -1.0, 1.0), 0.1),
        r"extent must be >= 0 along every axis; got \[1.0, -1.0, 1.0\]",
    ),
    "rng negative": (
        lambda: noise.dense(8, rng=np.int8(-1)),
        r"rng must be a non-negative integer seed; got -1",
    ),
    "rng type": (
        lambda: noise.dense(8, rng="seed"),
        r"rng must be an int seed, a numpy Generator or None; got 'seed'",
    ),
    "template shape": (
        lambda: lic3d.NoiseTemplate(np.zeros((4, 4, 1))),
        r"noise data must have shape \(nz, ny, nx\) with every edge >= 2; got \(4, 4, 1\)",
    ),
    "template dtype": (
        lambda: lic3d.NoiseTemplate(np.zeros((2, 2, 2), bool)),
        r"noise data must be real numbers; got dtype bool",
    ),
    "template finite": (
        lambda: lic3d.NoiseTemplate(np.full((2, 2, 2), np.nan)),
        r"noise data must be finite; got 8 NaN or Inf values",
    ),
    # kernels
    "kernel": (
        lambda: kernels.weights("triangle", 2),
        r"kernel must be one of 'gaussian', 'box', 'tent'; got 'triangle'",
    ),
    "kernel steps": (
        lambda: kernels.weights("box", -1),
        r"lic_steps must be an integer >= 0; got -1",
    ),
    "kernel type": (
        lambda: resolve_lic(FIELD, kernel=3),
        r"kernel must be one of 'gaussian', 'box', 'tent', lic3d.kernels.asymmetric\(forward=, "
        r"backward=\) or an array of 2 \* lic_steps \+ 1 weights; got 3",
    ),
    "kernel weights real": (
        lambda: kernels.weights(["a", "b", "c"], 1),
        r"kernel weights must be real numbers; got \['a', 'b', 'c'\]",
    ),
    "kernel array shape": (
        lambda: kernels.weights(np.ones((3, 3)), 1),
        r"kernel must be a 1-D array of an odd number \(2 \* lic_steps \+ 1\) of weights; got "
        r"shape \(3, 3\)",
    ),
    "kernel weights finite": (
        lambda: resolve_lic(FIELD, lic_steps=1, kernel=[1.0, np.nan, 1.0]),
        r"kernel weights must be finite; got nan at index 1",
    ),
    "kernel weights zero": (
        lambda: resolve_lic(FIELD, lic_steps=1, kernel=np.zeros(3)),
        r"kernel weights must not all be zero; got 3 zeros",
    ),
    "kernel length": (
        lambda: resolve_lic(FIELD, kernel=np.ones(11)),
        r"kernel has 11 weights; lic_steps=30 needs 2 \* 30 \+ 1 = 61 \(pass lic_steps=5 for "
        r"these\)",
    ),
    "asymmetric forward": (
        lambda: kernels.asymmetric(forward=-0.1),
        r"forward must be >= 0; got -0.1",
    ),
    "asymmetric backward": (
        lambda: kernels.asymmetric(backward=np.inf),
        r"backward must be finite; got inf",
    ),
    "asymmetric class forward": (
        lambda: kernels.Asymmetric(float("nan"), 0.1),
        r"forward must be finite; got nan",
    ),
    "asymmetric class backward": (
        lambda: kernels.Asymmetric(0.3, "0.1"),
        r"backward must be a real number; got '0.1'",
    ),
    # camera
    "camera same point": (
        lambda: Camera((1, 2, 3), (1, 2, 3)),
        r"focal_point must differ from position; both are \[1.0, 2.0, 3.0\]",
    ),
    "camera unresolvable": (
        lambda: Camera((1e15, -5, 0), (1e15, 0, 0)),
        r"focal_point must differ from position; they are 5 apart at coordinates of magnitude "
        r"1e\+15, closer than 1e-12 of it, where float64 cannot resolve the view direction",
    ),
    "camera up zero": (
        lambda: Camera(**CAM, view_up=(0, 0, 0)),
        r"view_up must be a non-zero vector; got \[0, 0, 0\]",
    ),
    "camera up parallel": (
        lambda: Camera(**CAM, view_up=(0, 2, 0)),
        r"view_up \[0.0, 2.0, 0.0\] is parallel to the view direction \[0.0, 1.0, 0.0\]",
    ),
    "camera fov": (lambda: Camera(**CAM, fov=200), r"fov must be <= 179; got 200"),
    "camera fov zero": (lambda: Camera(**CAM, fov=0), r"fov must be > 0; got 0"),
    "camera projection": (
        lambda: Camera(**CAM, projection="fish"),
        r"projection must be one of 'perspective', 'orthographic'; got 'fish'",
    ),
    "camera position": (
        lambda: Camera((np.nan, 0, 0), (0, 0, 0)),
        r"position must be finite; got \[nan, 0.0, 0.0\]",
    ),
    "camera parallel_scale": (
        lambda: Camera(**CAM, parallel_scale=-2),
        r"parallel_scale must be > 0; got -2",
    ),
    "orbit bounds": (
        lambda: Camera.orbit([[1, 1, 1], [0, 0, 0]]),
        r"field_or_bounds must be a VectorField or \[\[xmin, .*got \[\[1, 1, 1\], \[0, 0, 0\]\]",
    ),
    "orbit elevation": (
        lambda: Camera.orbit(BOX, elevation=-100),
        r"elevation must be >= -90; got -100",
    ),
    "orbit azimuth": (
        lambda: Camera.orbit(BOX, azimuth=np.inf),
        r"azimuth must be finite; got inf",
    ),
    "orbit distance": (lambda: Camera.orbit(BOX, distance=-1), r"distance must be > 0; got -1"),
    "orbit fov type": (
        lambda: Camera.orbit(BOX, fov="wide"),
        r"fov must be a real number; got 'wide'",
    ),
    # datasets
    "dataset shape": (
        lambda: datasets.tornado((4, 4)),
        r"shape must be \(nz, ny, nx\) or an int; got \(4, 4\)",
    ),
    "dataset shape value": (
        lambda: datasets.tornado((4, 1, 4)),
        r"shape\[1\] must be an integer in \[2, 4096\]; got 1",
    ),
    "dataset time": (lambda: datasets.tornado(4, time=np.nan), r"time must be finite; got nan"),
    "uniform direction": (
        lambda: datasets.uniform(4, direction=0),
        r"direction must be a non-zero vector; got \[0, 0, 0\]",
    ),
    "uniform speed": (lambda: datasets.uniform(4, speed=-1), r"speed must be >= 0; got -1"),
    "rotation axis": (
        lambda: datasets.rotation(4, axis=(0, 0, 0)),
        r"axis must be a non-zero vector; got \[0, 0, 0\]",
    ),
    "rotation center": (
        lambda: datasets.rotation(4, center=(0, 1)),
        r"center must be 3 real numbers \(x, y, z\); got shape \(2,\)",
    ),
    # transfer functions
    "colormap name": (
        lambda: transfer.colormap("jet2"),
        r"colormap must be one of magma, .* or an \(m, 3\) array.*; got 'jet2'",
    ),
    "colormap shape": (
        lambda: transfer.colormap(np.zeros((5, 2))),
        r"colormap array must have shape \(m, 3\) with m >= 2; got \(5, 2\)",
    ),
    "colormap range": (
        lambda: transfer.colormap(np.full((2, 3), 2.0)),
        r"colormap array values must be in \[0, 1\]; got values from 2 to 2",
    ),
    "colormap finite": (
        lambda: transfer.colormap(np.full((2, 3), np.nan)),
        r"colormap array values must be finite and in \[0, 1\]; got NaN or Inf",
    ),
    "opacity range": (
        lambda: TransferFunction(opacity=[0, 1.5]),
        r"opacity values must be in \[0, 1\]; got values from 0 to 1.5",
    ),
    "opacity shape": (
        lambda: TransferFunction(opacity=[0.5]),
        r"opacity must be a 1D table of at least 2 values; got shape \(1,\)",
    ),
    "density_luminance": (
        lambda: TransferFunction(density_luminance=[-1, 1]),
        r"density_luminance values must be in \[0, 1\]; got values from -1 to 1",
    ),
    "value_range shape": (
        lambda: TransferFunction(value_range=3),
        r"value_range must be \(lo, hi\), two numbers in the units of the importance, or None; "
        r"got 3",
    ),
    "value_range order": (
        lambda: TransferFunction(value_range=(2, 1)),
        r"value_range must satisfy lo < hi \(finite, hi - lo too\); got \(2, 1\)",
    ),
    "piecewise shape": (
        lambda: transfer.piecewise([1, 2, 3]),
        r"points must be a sequence of \(x, y\) pairs; got shape \(3,\)",
    ),
    "piecewise order": (
        lambda: transfer.piecewise([(0.5, 0), (0.2, 1)]),
        r"points must be finite with non-decreasing x; got x = \[0.5, 0.2\]",
    ),
    "z_table shape": (
        lambda: transfer.z_table([0, 1]),
        r"points must be a sequence of \(z, y\) pairs; got shape \(2,\)",
    ),
    # shared LIC / render options (validated before the GPU sees them)
    "field type": (lambda: resolve_lic(Z), r"field must be a lic3d.VectorField; got ndarray"),
    "noise type": (
        lambda: resolve_lic(FIELD, noise=3),
        r"noise must be 'dense', 'sparse' or a lic3d.noise.NoiseTemplate .*; got int",
    ),
    "noise name": (
        lambda: resolve_lic(FIELD, noise="white"),
        r"noise must be one of 'dense', 'sparse'; got 'white'",
    ),
    "noise_scale": (lambda: resolve_lic(FIELD, noise_scale=0), r"noise_scale must be > 0; got 0"),
    "lic_steps": (
        lambda: resolve_lic(FIELD, lic_steps=10_000),
        r"lic_steps must be an integer in \[0, 4096\]; got 10000",
    ),
    "lic_steps type": (
        lambda: resolve_lic(FIELD, lic_steps=2.0),
        r"lic_steps must be an integer; got 2.0",
    ),
    "lic_step": (lambda: resolve_lic(FIELD, lic_step=-0.1), r"lic_step must be > 0; got -0.1"),
    "integrator": (
        lambda: resolve_lic(FIELD, integrator="rk2"),
        r"integrator must be one of 'euler', 'midpoint', 'rk4'; got 'rk2'",
    ),
    "lic texture_format": (
        lambda: resolve_lic(FIELD, texture_format="f4"),
        r"texture_format must be one of .*; got 'f4'",
    ),
    "camera type": (
        lambda: resolve_render(FIELD, camera="front"),
        r"camera must be a lic3d.Camera; got str",
    ),
    "ray_step": (lambda: resolve_render(FIELD, ray_step=0), r"ray_step must be > 0; got 0"),
    "noise_scale range": (
        lambda: resolve_lic(FIELD, noise_scale=1e-38),
        r"noise_scale must be between 2e-06 and 2e\+06 world units \(1e-06 to 1e\+06 times the "
        r"field's largest extent 2\); got 1e-38",
    ),
    "lic_step range": (
        lambda: resolve_lic(FIELD, lic_step=1e7),
        r"lic_step must be between 2e-06 and 2e\+06 world units .*; got 1e\+07",
    ),
    "ray_step range": (
        lambda: resolve_render(FIELD, ray_step=1e7),
        r"ray_step must be between 2e-06 and 2e\+06 world units .*; got 1e\+07",
    ),
    "ray_step small": (
        lambda: resolve_render(FIELD, ray_step=1e-7),
        r"ray_step must be >= 3.46e-05 .*; got 1e-07",
    ),
    "transfer type": (
        lambda: resolve_render(FIELD, transfer={}),
        r"transfer must be a lic3d.TransferFunction or a preset name \('default', "
        r"'context-focus', 'opaque', 'semi-transparent'\); got dict",
    ),
    "transfer and colormap": (
        lambda: resolve_render(FIELD, transfer=TransferFunction(), colormap="gray"),
        r"give either transfer or colormap, not both",
    ),
    "early_termination": (
        lambda: resolve_render(FIELD, early_termination=2),
        r"early_termination must be <= 1; got 2",
    ),
    "jitter": (
        lambda: resolve_render(FIELD, jitter="on"),
        r"jitter must be True or False; got 'on'",
    ),
    "counters": (
        lambda: resolve_render(FIELD, counters=1),
        r"counters must be True or False; got 1",
    ),
    "background name": (
        lambda: resolve_background("blurple"),
        r"background must be None, a colour name .*; got 'blurple'",
    ),
    "background values": (
        lambda: resolve_background((0, 0, 2)),
        r"background must be None, a colour name, or 3-4 floats in \[0, 1\]; got \(0, 0, 2\)",
    ),
    "points shape": (
        lambda: check_points(np.zeros(3), FIELD),
        r"points must have shape \(N, 3\) in world \(x, y, z\); got \(3,\)",
    ),
    "points finite": (
        lambda: check_points([[0, 0, 0], [np.nan, 0, 0]], FIELD),
        r"points must be finite; got 1 of 2 points with NaN or Inf \(first: row 1\)",
    ),
    "points far": (
        lambda: check_points([[0, 0, 0], [3e6, 0, 0]], FIELD),
        r"points must lie within 1e\+06 times the field's largest extent \(2\) of its centre; "
        r"row 1 is 1.5e\+06 extents away",
    ),
    "points type": (
        lambda: check_points("abc", FIELD),
        r"points must be an \(N, 3\) array of real numbers; got 'abc'",
    ),
    "early termination tiny": (
        lambda: resolve_render(FIELD, early_termination=1e-40),
        r"early_termination must be >= 1e-06; got 1e-40",
    ),
    "spacing range": (
        lambda: VectorField(Z, spacing=(1, 1e-301, 1)),
        r"spacing must be between 1e-300 and 1e\+300 on every axis .*; got \[1.0, 1e-301, 1.0\]",
    ),
    "origin complex": (
        lambda: VectorField(Z, origin=(1j, 0, 0)),
        r"origin must be 3 real numbers; got complex values",
    ),
    "importance beyond float64": (
        lambda: resolve_render(
            VectorField(lic3d.datasets.tornado((6, 6, 6)).data.astype(float) * 1e300),
            importance="lambda2",
        ),
        r"importance='lambda2' of this field is of order .* \* 2\*\*\d+ .*beyond the float64 "
        r"range: rescale the velocities or the spacing, or pass the feature as an array",
    ),
    "scaled criterion name": (
        lambda: lic3d.features.scaled_criterion(FIELD, "vorticity"),
        r"name must be one of 'lambda2', 'q'; got 'vorticity'",
    ),
    "renderer size": (
        lambda: lic3d.Renderer(size=(8, -1)),
        r"size\[1\] \(height\) must be an integer in \[1, 16384\]; got -1",
    ),
    "renderer size type": (
        lambda: lic3d.Renderer(size=(8, 8, 8)),
        r"size must be \(width, height\) in pixels; got \(8, 8, 8\)",
    ),
    "frame pixels": (
        lambda: lic3d.Frame(np.zeros((4, 4, 3))),
        r"pixels must have shape \(H, W, 4\); got \(4, 4, 3\)",
    ),
    # sparse noise, gradients, noise storage
    "sparse points": (
        lambda: noise.sparse(8, points=0),
        r"points must be an integer in \[1, 512\]; got 0",
    ),
    "sparse sigma": (
        lambda: noise.sparse(8, sigma=3.0),
        r"sigma must be <= 2; got 3",
    ),
    "gradient noise_scale": (
        lambda: noise.dense(8).gradient(noise_scale=0),
        r"noise_scale must be > 0; got 0",
    ),
    "noise_format": (
        lambda: resolve_lic(FIELD, noise_format="u8"),
        r"noise_format must be one of 'unorm8', 'float16', 'float32'; got 'u8'",
    ),
    "noise_mode": (
        lambda: resolve_lic(FIELD, noise_mode="auto"),
        r"noise_mode must be one of 'adaptive', 'fixed'; got 'auto'",
    ),
    "normalize": (
        lambda: resolve_lic(FIELD, normalize="no"),
        r"normalize must be True or False; got 'no'",
    ),
    "orientation": (
        lambda: resolve_lic(FIELD, orientation="director"),
        r"orientation must be one of 'vector', 'line'; got 'director'",
    ),
    "s_depth with fixed noise": (
        lambda: lic3d.reference.probe(
            FIELD, np.zeros((2, 3)), s_depth=2.0, noise_scale=0.25, noise_mode="fixed"
        ),
        r"s_depth sets the noise level of noise_mode='adaptive'; got noise_mode='fixed': pass "
        r"noise_mode='adaptive' or no s_depth",
    ),
    "s_depth count": (
        lambda: lic3d.reference.probe(
            FIELD, np.zeros((2, 3)), s_depth=[1, 2, 3], noise_mode="adaptive", noise_scale=0.25
        ),
        r"s_depth must be a number or one per point \(2\); got \[1, 2, 3\]",
    ),
    "s_depth value": (
        lambda: lic3d.reference.probe(
            FIELD, np.zeros((2, 3)), s_depth=[1, -2], noise_mode="adaptive", noise_scale=0.25
        ),
        r"s_depth must be finite and > 0; got \[1, -2\]",
    ),
    "debug": (
        lambda: resolve_render(FIELD, debug="lod"),
        r"debug must be one of 'none', 'levels'; got 'lod'",
    ),
    "debug levels with fixed noise": (
        lambda: resolve_render(FIELD, debug="levels", noise_mode="fixed"),
        r"debug='levels' shows the levels of noise_mode='adaptive'; got noise_mode='fixed'",
    ),
    # importance, lighting
    "importance name": (
        lambda: resolve_render(FIELD, importance="vorticity"),
        r"importance must be one of 'magnitude', 'lambda2', 'q' or an array of the field's "
        r"shape \(3, 3, 3\); got 'vorticity'",
    ),
    "importance type": (
        lambda: resolve_render(FIELD, importance={"a": 1}),
        r"importance must be a name or an array of the field's shape \(3, 3, 3\); got dict",
    ),
    "importance shape": (
        lambda: resolve_render(FIELD, importance=np.zeros((3, 3))),
        r"importance array must have the field's shape \(3, 3, 3\) \(nz, ny, nx\); got \(3, 3\)",
    ),
    "importance finite": (
        lambda: resolve_render(FIELD, importance=np.full((3, 3, 3), np.inf)),
        r"importance array must be finite; got 27 NaN or Inf values",
    ),
    "lighting": (
        lambda: resolve_render(FIELD, lighting="phong"),
        r"lighting must be one of 'none', 'gradient', 'central', 'zoeckler', 'banks', 'mallo'; "
        r"got 'phong'",
    ),
    "gradient lighting with a lic_volume": (
        lambda: check_lic_volume(np.zeros(FIELD.shape), FIELD, "central"),
        r"lighting='central' needs the inline LIC of the noise \(its gradient\); a lic_volume "
        r"holds rho only: use lighting='none' or a line model \('zoeckler', 'banks', 'mallo'\)",
    ),
    "clip planes type": (
        lambda: resolve_render(FIELD, clip_planes=5),
        r"clip_planes must be a list of \(point, normal\) pairs; got 5",
    ),
    "clip planes count": (
        lambda: resolve_render(FIELD, clip_planes=[((0, 0, 0), (1, 0, 0))] * 7),
        r"clip_planes takes at most 6 planes; got 7",
    ),
    "clip plane pair": (
        lambda: resolve_render(FIELD, clip_planes=[(1, 2, 3)]),
        r"clip_planes\[0\] must be a \(point, normal\) pair of 3-vectors; got \(1, 2, 3\)",
    ),
    "clip plane normal": (
        lambda: resolve_render(FIELD, clip_planes=[((0, 0, 0), (0, 0, 0))]),
        r"clip_planes\[0\] normal must be a non-zero vector; got \[0, 0, 0\]",
    ),
    "clip plane point": (
        lambda: resolve_render(FIELD, clip_planes=[((0, 0, "a"), (1, 0, 0))]),
        r"clip_planes\[0\] point must be 3 real numbers",
    ),
    "clip box type": (
        lambda: resolve_render(FIELD, clip_box=3),
        r"clip_box must be \(lo, hi\), two 3-vectors in world units, or None; got 3",
    ),
    "clip box order": (
        lambda: resolve_render(FIELD, clip_box=((0, 0, 0), (1, 0, 1))),
        r"clip_box must have lo < hi on every axis; got lo \[0.0, 0.0, 0.0\], hi",
    ),
    # slices (lic3d.slices)
    "slice mode": (
        lambda: lic3d.Slice((0, 0, 0), (1, 0, 0), mode="flat"),
        r"slice mode must be one of 'volume', 'surface'; got 'flat'",
    ),
    "slice axis": (
        lambda: lic3d.Slice.axis("w"),
        r"slice axis must be one of 'x', 'y', 'z'; got 'w'",
    ),
    "slice position": (
        lambda: lic3d.Slice.axis("z", 1.5),
        r"slice position must be <= 1; got 1.5",
    ),
    "slice point": (
        lambda: lic3d.Slice("a", (1, 0, 0)),
        r"slice point must be 3 real numbers",
    ),
    "slice normal": (
        lambda: lic3d.Slice((0, 0, 0), (0, 0, 0)),
        r"slice normal must be a non-zero vector; got \[0, 0, 0\]",
    ),
    "slices single": (
        lambda: resolve_render(FIELD, slices=lic3d.Slice.axis("z")),
        r"slices must be a list of slices \(lic3d.Slice, \(point, normal\) or dict\); got "
        r"Slice\(.*\): wrap a single slice in a list",
    ),
    "slices type": (
        lambda: resolve_render(FIELD, slices=5),
        r"slices must be a list of slices \(lic3d.Slice, \(point, normal\) or dict\); got 5$",
    ),
    "slices count": (
        lambda: resolve_render(FIELD, slices=[lic3d.Slice.axis("z")] * 5),
        r"slices takes at most 4 slices; got 5",
    ),
    "slices item": (
        lambda: resolve_render(FIELD, slices=[(1, 2, 3)]),
        r"slices\[0\] must be a lic3d.Slice, a \(point, normal\) pair or a dict with 'axis' "
        r"and 'position' \(or 'point' and 'normal'\), and optionally 'mode'; got \(1, 2, 3\)",
    ),
    "clip caps flag": (
        lambda: resolve_render(FIELD, clip_caps=1),
        r"clip_caps must be True or False; got 1",
    ),
    "cap mode": (
        lambda: resolve_render(FIELD, cap_mode="solid"),
        r"cap_mode must be one of 'volume', 'surface'; got 'solid'",
    ),
    "standalone slice mode": (
        lambda: lic3d.slices.slice_view(FIELD, axis="z", mode="flat"),
        r"mode must be one of 'volume', 'surface'; got 'flat'",
    ),
    "standalone slice axis and normal": (
        lambda: lic3d.slices.slice_view(FIELD, axis="z", normal=(0, 0, 1)),
        r"give either axis \(with position\) or origin and normal, not both; got axis='z' and "
        r"origin=None, normal=\(0, 0, 1\)",
    ),
    "standalone slice position": (
        lambda: lic3d.slices.slice_view(FIELD, normal=(0, 0, 1), position=0.5),
        r"position is the fraction of the box along axis=; got position=0.5 without axis",
    ),
    "standalone slice plane": (
        lambda: lic3d.slices.slice_view(FIELD),
        r"a slice needs axis= \(with position=\) or normal= \(with origin=\); got neither",
    ),
    "standalone slice misses": (
        lambda: lic3d.slices.slice_view(FIELD, origin=(5, 0, 0), normal=(1, 0, 0)),
        r"the slice plane \(point \[5.0, 0.0, 0.0\], normal \[1.0, 0.0, 0.0\]\) misses the "
        r"field's box \[0.0, 0.0, 0.0\] to \[2.0, 2.0, 2.0\]",
    ),
    "standalone slice extent": (
        lambda: lic3d.slices.slice_view(FIELD, axis="z", extent=3),
        r"extent must be \(width, height\) in world units; got 3",
    ),
    "standalone slice extent sign": (
        lambda: lic3d.slices.slice_view(FIELD, axis="z", extent=(1, 0)),
        r"extent\[1\] must be > 0; got 0",
    ),
    "standalone slice axis": (
        lambda: lic3d.slices.slice_view(FIELD, axis="w"),
        r"axis must be one of 'x', 'y', 'z'; got 'w'",
    ),
    "standalone slice position range": (
        lambda: lic3d.slices.slice_view(FIELD, axis="x", position=-0.5),
        r"position must be >= 0; got -0.5",
    ),
    "standalone slice size": (
        lambda: lic3d.slices.slice_view(FIELD, axis="z", size=0),
        r"size must be an integer >= 1; got 0",
    ),
    "halo": (lambda: TransferFunction(halo=2), r"halo must be <= 1; got 2"),
    "halo width": (lambda: TransferFunction(halo_width=0), r"halo_width must be > 0; got 0"),
    "edge profile mask": (
        lambda: lic3d.metrics.edge_profile(np.zeros((4, 4, 4)), np.zeros((3, 4), bool)),
        r"front must have the image's shape \(4, 4\); got \(3, 4\)",
    ),
    "edge profile behind mask": (
        lambda: lic3d.metrics.edge_profile(
            np.zeros((4, 4, 4)), np.zeros((4, 4), bool), np.zeros((4, 1), bool)
        ),
        r"behind must be None or have the image's shape \(4, 4\); got \(4, 1\)",
    ),
    "illumination table": (
        lambda: TransferFunction(illumination=[0.0, 2.0]),
        r"illumination values must be in \[0, 1\]; got values from 0 to 2",
    ),
    "light type": (
        lambda: resolve_render(FIELD, light="headlight"),
        r"light must be a lic3d.Light or None; got str",
    ),
    "light coefficient": (
        lambda: lic3d.Light(specular=-0.5),
        r"specular must be >= 0; got -0.5",
    ),
    "light shininess": (
        lambda: lic3d.Light(shininess=0.5),
        r"shininess must be >= 1; got 0.5",
    ),
    "light direction": (
        lambda: lic3d.Light(direction=(0, 0, 0)),
        r"direction must be a non-zero vector or None; got \[0, 0, 0\]",
    ),
    # contrast enhancement (lic3d.contrast; render options and enhance())
    "contrast": (
        lambda: resolve_render(FIELD, contrast="histogram"),
        r"contrast must be one of 'none', 'stretch', 'equalize', 'clahe'; got 'histogram'",
    ),
    "contrast parameter of another mode": (
        lambda: resolve_render(FIELD, contrast="clahe", contrast_limits=(2, 98)),
        r"contrast_limits is a parameter of contrast='stretch'; got contrast='clahe': pass "
        r"contrast='stretch' or no contrast_limits",
    ),
    "contrast limits": (
        lambda: resolve_render(FIELD, contrast="stretch", contrast_limits=(99, 1)),
        r"contrast_limits must be two percentiles \(lo, hi\) with 0 <= lo < hi <= 100; got \(99, 1\)",
    ),
    "contrast limits type": (
        lambda: resolve_render(FIELD, contrast="stretch", contrast_limits=5),
        r"contrast_limits must be two percentiles \(lo, hi\) with 0 <= lo < hi <= 100; got 5",
    ),
    "contrast tiles": (
        lambda: resolve_render(FIELD, contrast="clahe", contrast_tiles="8x8"),
        r"contrast_tiles must be an integer or \(across, down\) integers; got '8x8'",
    ),
    "contrast tiles range": (
        lambda: resolve_render(FIELD, contrast="clahe", contrast_tiles=(8, 0)),
        r"contrast_tiles\[1\] \(down\) must be an integer in \[1, 256\]; got 0",
    ),
    "contrast clip": (
        lambda: resolve_render(FIELD, contrast="clahe", contrast_clip=0.5),
        r"contrast_clip must be a number >= 1 \(the steepest slope of a tile's luminance "
        r"mapping; math.inf: no limit\); got 0.5",
    ),
    "enhance mode": (
        lambda: lic3d.contrast.enhance(np.zeros((2, 2, 4)), "clahe", limits=(1, 99)),
        r"limits is a parameter of mode='stretch'; got mode='clahe': pass mode='stretch' or no "
        r"limits",
    ),
    "enhance image": (
        lambda: lic3d.contrast.enhance(np.zeros((2, 2, 4), np.int16)),
        r"image must be a lic3d.Frame or an \(H, W, 4\) or \(H, W, 3\) array of uint8 or floats "
        r"in \[0, 1\]; got an array of shape \(2, 2, 4\) and dtype int16",
    ),
    "enhance finite": (
        lambda: lic3d.contrast.enhance(np.full((2, 2, 4), np.nan)),
        r"image must be finite; got 16 NaN or Inf values",
    ),
    "frame foreground": (
        lambda: lic3d.Frame(np.zeros((2, 2, 4)), foreground=np.zeros((2, 3, 4))),
        r"foreground must have the pixels' shape \(2, 2, 4\); got \(2, 3, 4\)",
    ),
    "cli contrast": (
        lambda: cli._check_options(_cli_args("--contrast-tiles", "4")),
        r"--contrast-tiles is a parameter of --contrast clahe; got --contrast none: pass "
        r"--contrast clahe or no --contrast-tiles",
    ),
    "cli contrast limits": (
        lambda: cli._check_options(
            _cli_args("--contrast", "stretch", "--contrast-limits", "5,200")
        ),
        r"--contrast-limits must be two percentiles \(lo, hi\) with 0 <= lo < hi <= 100; got "
        r"\(5.0, 200.0\)",
    ),
    # contact sheets
    "montage frames": (
        lambda: lic3d.frame.montage([]),
        r"frames must be a non-empty sequence of lic3d.Frame",
    ),
    "montage columns": (
        lambda: lic3d.frame.montage([lic3d.Frame(np.zeros((2, 2, 4)))], columns=0),
        r"columns must be an integer >= 1; got 0",
    ),
    # Frame.save (checked before anything is written)
    "save suffix": (
        lambda: lic3d.Frame(np.zeros((2, 2, 4))).save("x.gif"),
        r"path must end in one of \.png, \.tif, \.tiff, \.webp, \.jpg, \.jpeg, \.bmp \(the image "
        r"format\); got 'x.gif'",
    ),
    "save format": (
        lambda: lic3d.Frame(np.zeros((2, 2, 4))).save("x.png", format="GIF"),
        r"format must be None or one of BMP, JPEG, PNG, TIFF, WEBP; got 'GIF'",
    ),
    "save background": (
        lambda: lic3d.Frame(np.zeros((2, 2, 4))).save("x.jpg", background=(1, 1, 1, 0.5)),
        r"background must be an opaque colour to save as JPEG, which has no alpha channel; got "
        r"\(1, 1, 1, 0.5\) \(save as .png to keep transparency\)",
    ),
    # the command line: options (before loading) and --out (before rendering)
    "cli shape": (
        lambda: cli._check_options(_cli_args("--shape", "1")),
        r"--shape must be an integer in \[2, 4096\]; got 1",
    ),
    "cli camera": (
        lambda: cli._check_options(_cli_args("--fov", "180")),
        r"--fov must be <= 179; got 180",
    ),
    "cli lic": (
        lambda: cli._check_options(_cli_args("--lic-step", "-1")),
        r"--lic-step must be > 0; got -1",
    ),
    "cli background": (
        lambda: cli._check_options(_cli_args("--background", "transparent")),
        r"--background must be 'none', a colour name such as 'black' or '#rrggbb'; got "
        r"'transparent'",
    ),
    "cli out directory": (
        lambda: cli._check_output(".", "black"),
        r"--out must be a file name, not the directory '\.'",
    ),
    "cli out suffix": (
        lambda: cli._check_output("x.svg", "black"),
        r"--out must end in one of \.png, .* \(the image format\); got 'x.svg'",
    ),
    "cli out alpha": (
        lambda: cli._check_output("x.jpg", "none"),
        r"--out 'x.jpg' is JPEG, which has no alpha channel, so --background must be an opaque "
        r"colour; got 'none' \(give a colour such as 'black', or a \.png, \.tif, \.tiff, \.webp "
        r"name\)",
    ),
    "cli out parent": (
        lambda: cli._check_output("no/such/directory/x.png", "black"),
        r"--out directory 'no/such/directory' does not exist",
    ),
    "cli out parent file": (
        lambda: cli._check_output(f"{lic3d.__file__}/x.png", "black"),
        r"--out directory '.*__init__.py' is not a directory",
    ),
    # the command line: the camera, once the field is loaded
    "cli camera refused": (
        lambda: cli._camera(_cli_args(), [[0, 0, 0], [1, 1, -1]]),
        r"cannot place the camera \(--azimuth 30, --elevation 20, default --distance, --fov 30\): "
        r"field_or_bounds must be a VectorField or",
    ),
    "cli camera default distance": (
        lambda: cli._camera(_cli_args("--fov", "1e-300"), [[0, 0, 0], [1e10, 1e10, 1e10]]),
        r"^--distance must be .* \(the default: the distance that frames the field in the --fov "
        r"of 1e-300 degrees\)$",
    ),
    # colour by a scalar, blend modes, presets
    "transfer preset": (
        lambda: resolve_render(FIELD, transfer="glass"),
        r"transfer must be a lic3d.TransferFunction or a preset name \('default', "
        r"'context-focus', 'opaque', 'semi-transparent'\); got 'glass'",
    ),
    "preset name": (
        lambda: TransferFunction.preset("glass"),
        r"preset must be one of 'default', 'context-focus', 'opaque', 'semi-transparent'; got "
        r"'glass'",
    ),
    "color_by name": (
        lambda: resolve_render(FIELD, color_by="vorticity"),
        r"color_by must be one of 'importance', 'speed', 'magnitude', 'x', 'y', 'z', 'lambda2', "
        r"'q' or an array of the field's shape \(3, 3, 3\) \(nz, ny, nx\); got 'vorticity'",
    ),
    "color_by type": (
        lambda: resolve_render(FIELD, color_by={"a": 1}),
        r"color_by must be a name or an array of the field's shape \(3, 3, 3\); got dict",
    ),
    "color_by shape": (
        lambda: resolve_render(FIELD, color_by=np.zeros((3, 3))),
        r"color_by array must have the field's shape \(3, 3, 3\) \(nz, ny, nx\); got \(3, 3\)",
    ),
    "color_by finite": (
        lambda: resolve_render(FIELD, color_by=np.full((3, 3, 3), np.nan)),
        r"color_by array must be finite; got 27 NaN or Inf values",
    ),
    "color_by beyond float64": (
        lambda: resolve_render(
            VectorField(lic3d.datasets.tornado((6, 6, 6)).data.astype(float) * 1e300),
            color_by="q",
        ),
        r"color_by='q' of this field is of order .* \* 2\*\*\d+ .*beyond the float64 range",
    ),
    "color_range type": (
        lambda: resolve_render(FIELD, color_by="x", color_range="wide"),
        r"color_range must be \(lo, hi\), two numbers in the units of color_by, or None; got "
        r"'wide'",
    ),
    "color_range order": (
        lambda: resolve_render(FIELD, color_by="x", color_range=(1, -1)),
        r"color_range must satisfy lo < hi \(finite, hi - lo too\); got \(1, -1\)",
    ),
    "color_range of the importance": (
        lambda: resolve_render(FIELD, color_range=(0, 1)),
        r"color_range is the range of a color_by scalar; got color_by='importance', whose "
        r"colours follow the transfer function's value_range: pass another color_by or no "
        r"color_range",
    ),
    "color_mode": (
        lambda: resolve_render(FIELD, color_mode="add"),
        r"color_mode must be one of 'multiply', 'blend'; got 'add'",
    ),
    "color_weight range": (
        lambda: resolve_render(FIELD, color_mode="blend", color_weight=1.5),
        r"color_weight must be <= 1; got 1.5",
    ),
    "color_weight without blend": (
        lambda: resolve_render(FIELD, color_weight=0.5),
        r"color_weight is a parameter of color_mode='blend'; got color_mode='multiply': pass "
        r"color_mode='blend' or no color_weight",
    ),
    "debug levels with color_by": (
        lambda: resolve_render(FIELD, debug="levels", color_by="x"),
        r"debug='levels' colours the samples by their noise level; got color_by='x': pass "
        r"color_by='importance' \(the default\) with it",
    ),
    # lic3d.interop (xarray, pyvista)
    "xarray type": (
        lambda: interop.from_xarray(np.zeros(3)),
        r"data must be an xarray.DataArray or xarray.Dataset; got ndarray",
    ),
    "xarray dims": (
        lambda: interop.from_xarray(_xr(dims=("a", "b", "c", "d"))),
        r"dims must name the \(z, y, x\) dimensions; the object's dimensions are 'a', 'b', 'c', "
        r"'d'",
    ),
    "xarray dims given": (
        lambda: interop.from_xarray(_xr(), dims=("z", "y")),
        r"dims must be three distinct dimensions \(z, y, x\) of the object .*got \('z', 'y'\)",
    ),
    "xarray component dim": (
        lambda: interop.from_xarray(_xr(), vectors="y"),
        r"vectors must name the DataArray's component dimension \(length 3, not one of",
    ),
    "xarray no component dim": (
        lambda: interop.from_xarray(_xr(n=2)),
        r"vectors must name the DataArray's component dimension \(length 3\); its dimensions "
        r"besides \('z', 'y', 'x'\) are 'c': pass vectors=<dim>",
    ),
    "xarray extra dim": (
        lambda: interop.from_xarray(_xr(time=True)),
        r"data must have only the dimensions .*got also 'time': select them first, e.g. "
        r"\.isel\(time=0\)",
    ),
    "xarray dataset names": (
        lambda: interop.from_xarray(_xr().to_dataset(dim="c")),
        r"vectors must name the Dataset's \(x, y, z\) component variables; it has 0, 1, 2",
    ),
    "xarray dataset vectors": (
        lambda: interop.from_xarray(_xr().to_dataset(dim="c"), vectors=("a", "b")),
        r"vectors must be three variable names \(x, y, z\) of the Dataset .*got \('a', 'b'\)",
    ),
    "xarray dataset variable dims": (
        lambda: interop.from_xarray(_xr_dataset_with_time()),
        r"variable 'u' must have exactly the dimensions \('z', 'y', 'x'\)",
    ),
    "xarray coordinate 2d": (
        lambda: interop._uniform_axis("x", np.zeros((2, 2))),
        r"coordinate 'x' must be one-dimensional; got shape \(2, 2\)",
    ),
    "xarray coordinate nan": (
        lambda: interop.from_xarray(_xr(x=[0.0, np.nan, 2.0])),
        r"coordinate 'x' must be finite; it holds NaN or Inf",
    ),
    "xarray coordinate monotonic": (
        lambda: interop.from_xarray(_xr(x=[0.0, 1.0, 1.0])),
        r"coordinate 'x' must be strictly monotonic with at least 2 values; got \[0.0, 1.0, 1.0\]",
    ),
    "xarray coordinate uniform": (
        lambda: interop.from_xarray(_xr(x=[0.0, 1.0, 3.0])),
        r"coordinate 'x' must be uniformly spaced .*steps range from 1 to 2",
    ),
    "pyvista type": (
        lambda: interop.from_pyvista(np.zeros(3)),
        r"grid must be a pyvista.ImageData \(or alike: .*got ndarray, which has no 'dimensions'",
    ),
    "pyvista direction": (
        lambda: interop.from_pyvista(_Grid(direction=np.eye(3)[[1, 0, 2]])),
        r"grid has a direction_matrix other than the identity \(a rotated grid\)",
    ),
    "pyvista vectors ambiguous": (
        lambda: interop.from_pyvista(_Grid(arrays=("a", "b"))),
        r"vectors must name one of the grid's 3-component point arrays; it has 'a', 'b': pass "
        r"vectors=<name>",
    ),
    "pyvista vectors cells": (
        lambda: interop.from_pyvista(_Grid(arrays=(), cells=("c",))),
        r"it has none \(cell arrays 'c': convert with grid.cell_data_to_point_data\(\)\)",
    ),
    "pyvista vectors name": (
        lambda: interop.from_pyvista(_Grid(), vectors="w"),
        r"vectors must name a point array of the grid \('v'\); got 'w'",
    ),
    "pyvista vectors shape": (
        lambda: interop.from_pyvista(_Grid(count=5)),
        r"vectors 'v' must have shape \(nx ny nz, 3\) = \(8, 3\) for a grid of dimensions "
        r"\(2, 2, 2\); got shape \(5, 3\)",
    ),
    "to_pyvista field": (
        lambda: interop.to_pyvista(np.zeros(3)),
        r"field must be a lic3d.VectorField; got ndarray",
    ),
    # lic3d.animation, lic3d.kernels.ripple
    "ripple waves": (lambda: kernels.ripple(0.0, waves=-1), r"waves must be >= 0; got -1"),
    "ripple phase": (lambda: kernels.ripple(float("nan")), r"phase must be finite; got nan"),
    "animation frames": (
        lambda: animation.Animation([]),
        r"frames must be a non-empty sequence of lic3d.Frame; got \[\]",
    ),
    "animation sizes": (
        lambda: animation.Animation([_frame(2), _frame(3)]),
        r"frames must all have one size; got sizes \[\(2, 2\), \(3, 3\)\]",
    ),
    "animation fps": (
        lambda: animation.Animation([_frame(2)], fps=0),
        r"fps must be > 0; got 0",
    ),
    "animation path": (
        lambda: animation.save([_frame(2)], "a.jpg"),
        r"path must end in one of .gif, .png, .apng, .webp, .mp4 \(an animation\); got 'a.jpg'",
    ),
    "animation gif background": (
        lambda: animation.save([_frame(2)], "a.gif", background=(0, 0, 0, 0.5)),
        r"background must be an opaque colour for a format without alpha \(GIF, MP4\); got "
        r"\(0, 0, 0, 0.5\)",
    ),
    "animation progress": (
        lambda: animation._progress("yes", 3),
        r"progress must be None, True, False or a callable\(done, total\); got 'yes'",
    ),
    "animation no sweep": (
        lambda: animation._sweep(None, None, {}),
        r"give cameras=, phases= or a FieldSequence: what changes from frame to frame",
    ),
    "animation empty sweep": (
        lambda: animation._sweep([], None, {}),
        r"cameras must not be empty; got an empty sequence",
    ),
    "animation lengths": (
        lambda: animation._sweep([Camera.orbit(FIELD)], [0.0, 1.0], {}),
        r"cameras, phases and a sequence's time steps must have one length \(one of each per "
        r"frame\); got 1 cameras and 2 phases",
    ),
    "animation kernel": (
        lambda: animation._sweep(None, [0.0], {"kernel": "box"}),
        r"phases animate a ripple kernel \(lic3d.kernels.ripple\); got kernel='box'",
    ),
    "animation cameras type": (
        lambda: animation._sweep([1], None, {}),
        r"cameras must be lic3d.Camera objects; got \[1\]",
    ),
    "animation static ripple steps": (
        lambda: animation._sweep(None, [0.0, 1.0], {"lic_steps": 1}),
        r"lic_steps must be at least 2 for phases to move the ripple \(its window is 0 at the "
        r"ends: 0 or 1 steps weigh the centre alone, every frame alike\); got 1",
    ),
    "animation static ripple waves": (
        lambda: animation._sweep(None, [0.0, 1.0], {"kernel": kernels.ripple(waves=0)}),
        r"kernel must have waves > 0 for phases to move it \(waves=0 is the plain Hann "
        r"window: every frame alike\); got lic3d.kernels.ripple\(waves=0\)",
    ),
    "animation camera and cameras": (
        lambda: animation.render_frames(None, FIELD, cameras=[], camera=Camera.orbit(FIELD)),
        r"give camera= \(one for all frames\) or cameras=, not both",
    ),
    "animate frames": (
        lambda: lic3d.animate(FIELD, frames=0),
        r"frames must be an integer in \[1, 100000\]; got 0",
    ),
    # lic3d.FieldSequence
    "sequence function times": (
        lambda: lic3d.FieldSequence(lambda t: FIELD),
        r"times must be given with a function of t: the times to call it at",
    ),
    "sequence fields": (
        lambda: lic3d.FieldSequence([1, 2]),
        r"fields must be a non-empty sequence of lic3d.VectorField or a function t -> "
        r"VectorField; got \[1, 2\]",
    ),
    "sequence times shape": (
        lambda: lic3d.FieldSequence([FIELD, FIELD], times=[0.0]),
        r"times must be a 1-D sequence \(one per field, 2\); got shape \(1,\)",
    ),
    "sequence times increasing": (
        lambda: lic3d.FieldSequence([FIELD, FIELD], times=[1.0, 1.0]),
        r"times must be finite and strictly increasing; got \[1.0, 1.0\]",
    ),
    "sequence array shape": (
        lambda: lic3d.FieldSequence.from_array(np.zeros((2, 3, 3, 3))),
        r"data must have shape \(nt, nz, ny, nx, 3\), a leading time axis; got shape "
        r"\(2, 3, 3, 3\)",
    ),
    "sequence function result": (
        lambda: lic3d.FieldSequence(lambda t: None, times=[0.5])[0],
        r"the function must return a lic3d.VectorField; at t = 0.5 it returned NoneType",
    ),
    "sequence grid": (
        lambda: lic3d.FieldSequence([FIELD, VectorField(Z, spacing=2.0)]),
        r"every frame must be on frame 0's grid \(shape, spacing, origin\) .*frame 1 has",
    ),
    "distributed field": (
        lambda: lic3d.distributed.render_frames(np.zeros(3), phases=[0.0]),
        r"field must be a lic3d.VectorField or lic3d.FieldSequence; got ndarray",
    ),
    # lic3d.viewer
    "viewer field": (
        lambda: lic3d.viewer(np.zeros(3)),
        r"field must be a lic3d.VectorField or lic3d.FieldSequence; got ndarray",
    ),
    "viewer camera": (
        lambda: lic3d.viewer(FIELD, camera=Camera.orbit(FIELD)),
        r"camera is set by the viewer's sliders; do not pass camera=",
    ),
    "viewer threaded": (
        lambda: lic3d.viewer(FIELD, threaded=1),
        r"threaded must be True or False; got 1",
    ),
    "viewer coarse": (
        lambda: lic3d.viewer(FIELD, coarse=0),
        r"coarse must be an integer in \[1, 16\]; got 0",
    ),
    "viewer state": (
        lambda: _viewer().set(zoom=2),
        r"the viewer's state has azimuth, elevation, distance, clip, time; got 'zoom'",
    ),
    "viewer clip": (
        lambda: _viewer().set(clip=2),
        r"clip must be <= 1; got 2",
    ),
    "viewer time": (
        lambda: _viewer().set(time=1),
        r"time must be an integer in \[0, 0\]; got 1",
    ),
    "renderer smaller size": (
        lambda: lic3d.Renderer(size=8).render(FIELD, size=9),
        r"size must fit within the Renderer's size \(8, 8\) \(its image targets\); got \(9, 9\)",
    ),
    # lines="pathline" and FieldSequence steps
    "lines": (
        lambda: resolve_lic(FIELD, lines="streak"),
        r"lines must be one of 'streamline', 'pathline'; got 'streak'",
    ),
    "pathline orientation": (
        lambda: resolve_lic(FIELD, lines="pathline", orientation="line"),
        r"lines='pathline' follows the flow forward in time; orientation='line' .*pass "
        r"orientation='vector' with pathlines",
    ),
    "pathline without sequence": (
        lambda: lic3d.Renderer(size=4).probe(FIELD, [[0, 0, 0]], lines="pathline"),
        r"lines='pathline' integrates along the flow through time: pass a lic3d.FieldSequence "
        r"as the field and frame=<step>",
    ),
    "sequence without frame": (
        lambda: lic3d.reference.probe(lic3d.FieldSequence([FIELD, FIELD]), [[0, 0, 0]]),
        r"frame must be given with a FieldSequence: the index of the time step to draw, 0 \.\. 1",
    ),
    "frame without sequence": (
        lambda: lic3d.reference.trace(FIELD, [[0, 0, 0]], frame=0),
        r"frame picks a time step of a lic3d.FieldSequence; field is a VectorField: pass the "
        r"sequence, or no frame",
    ),
    "frame range": (
        lambda: lic3d.reference.probe(lic3d.FieldSequence([FIELD, FIELD]), [[0, 0, 0]], frame=2),
        r"frame must be an integer in \[0, 1\]; got 2",
    ),
    "pathline lic_volume": (
        lambda: lic3d.Renderer(size=4).render(
            lic3d.FieldSequence([FIELD, FIELD]), frame=0, lines="pathline", lic_volume=Z[..., 0]
        ),
        r"lic_volume holds rho of one field; lines='pathline' integrates through time: pass one "
        r"of them",
    ),
    "method": (
        lambda: resolve_render(FIELD, method="splatting"),
        r"method must be one of 'raycast', 'slicing'; got 'splatting'",
    ),
    "target_format": (
        lambda: resolve_render(FIELD, method="slicing", target_format="rgba16"),
        r"target_format must be one of 'rgba16f', 'rgba8', 'rgba32f'; got 'rgba16'",
    ),
    "target_format with raycast": (
        lambda: resolve_render(FIELD, target_format="rgba8"),
        r"target_format is the blending target of method='slicing' \(the ray caster accumulates "
        r"in float32\); got target_format='rgba8' with method='raycast'",
    ),
    "empty_space with slicing": (
        lambda: resolve_render(FIELD, method="slicing", empty_space="bricks"),
        r"empty_space='bricks' is the ray caster's; method='slicing' skips empty space with its "
        r"mask pass \(culling='full'\): leave empty_space out",
    ),
    "slicing lic_volume": (
        lambda: lic3d.Renderer(size=4).render(FIELD, method="slicing", lic_volume=Z[..., 0]),
        r"lic_volume is the ray caster's two-step comparison; method='slicing' evaluates the LIC "
        r"inline: pass method='raycast' with it",
    ),
    "xarray component labels": (
        lambda: interop.from_xarray(_xr().assign_coords(c=["x", "u", "z"])),
        r"the component labels \('x', 'u', 'z'\) must name each of x, y, z once \(x/u/vx/ux; "
        r"y/v/vy/uy; z/w/vz/uz\), or none of them \(then the components are read in x, y, z "
        r"order\)",
    ),
    "sequence xarray time": (
        lambda: lic3d.FieldSequence.from_xarray(_xr(), time="t"),
        r"time must name a dimension of the data \(its dimensions: 'z', 'y', 'x', 'c'\); got 't'",
    ),
    "animate motion": (
        lambda: lic3d.animate(FIELD, motion="zoom"),
        r"motion must be one of 'orbit', 'flow', 'both'; got 'zoom'",
    ),
    "boundary name": (
        lambda: resolve_lic(FIELD, boundary="wrap"),
        r"boundary must be one of 'clamp', 'periodic', or a sequence of three of them for the "
        r"axes x, y, z \(e.g. \('periodic', 'periodic', 'clamp'\)\); got 'wrap'",
    ),
    "boundary per axis": (
        lambda: resolve_lic(FIELD, boundary=("periodic", "clamp")),
        r"boundary must be one of 'clamp', 'periodic', or a sequence of three .*; got "
        r"\('periodic', 'clamp'\)",
    ),
    "dataset endpoint": (
        lambda: datasets.abc(8, endpoint="no"),
        r"endpoint must be True or False; got 'no'",
    ),
    # obstacles
    "obstacle mask dtype": (
        lambda: VectorField(Z, obstacles=np.zeros((3, 3, 3))),
        r"obstacles must be a bool array of the node shape \(nz, ny, nx\) = \(3, 3, 3\) "
        r"\(True where a node lies in a solid body\) or None; got dtype float64",
    ),
    "obstacle mask shape": (
        lambda: VectorField(Z, obstacles=np.zeros((3, 3), bool)),
        r"obstacles must be a bool array of the node shape .*; got shape \(3, 3\)",
    ),
    "obstacles mode": (
        lambda: resolve_lic(FIELD, obstacles="solid"),
        r"obstacles must be one of 'none', 'flow-stops', 'show'; got 'solid'",
    ),
    "obstacle_color without show": (
        lambda: resolve_render(FIELD, obstacles="flow-stops", obstacle_color="red"),
        r"obstacle_color is a parameter of obstacles='show'; got obstacles='flow-stops': pass "
        r"obstacles='show' or no obstacle_color",
    ),
    "obstacle_color value": (
        lambda: resolve_render(FIELD, obstacles="show", obstacle_color=(1, 0)),
        r"obstacle_color must be a colour name such as 'grey' or '#rrggbb', or 3 floats in "
        r"\[0, 1\]; got \(1, 0\)",
    ),
    "obstacle_color name": (
        lambda: resolve_render(FIELD, obstacles="show", obstacle_color="nocolour"),
        r"obstacle_color must be a colour name .*; got 'nocolour'",
    ),
    "sphere obstacle flag": (
        lambda: datasets.sphere_potential_flow(4, obstacle=1),
        r"obstacle must be True or False; got 1",
    ),
    "cli obstacle_color without show": (
        lambda: cli._check_options(_cli_args("--obstacle-color", "red")),
        r"--obstacle-color is a parameter of --obstacles show; got --obstacles none: pass "
        r"--obstacles show or no --obstacle-color",
    ),
    "cli obstacle_color value": (
        lambda: cli._check_options(_cli_args("--obstacles", "show", "--obstacle-color", "1,2")),
        r"--obstacle-color must be a colour name such as 'grey', '#rrggbb' or R,G,B in \[0, 1\]; "
        r"got '1,2'",
    ),
}


def _viewer():
    return lic3d.viewer(FIELD, size=4, threaded=False)


def _frame(n):
    return lic3d.Frame(np.zeros((n, n, 4)))


def _xr(dims=("z", "y", "x", "c"), n=3, time=False, x=None):
    import xarray as xr

    coords = {} if x is None else {"x": np.asarray(x)}
    da = xr.DataArray(np.zeros((2, 2, 3 if x is None else len(x), n)), dims=dims, coords=coords)
    return xr.concat([da, da], dim="time") if time else da


def _xr_dataset_with_time():
    import xarray as xr

    da = _xr(time=True)
    return xr.Dataset({k: da.isel(c=i) for i, k in enumerate("uvw")})


class _Grid:
    """The attributes lic3d.interop reads of a pyvista.ImageData (2 x 2 x 2 nodes)."""

    def __init__(self, direction=None, arrays=("v",), cells=(), count=8):
        self.dimensions, self.spacing, self.origin = (2, 2, 2), (1, 1, 1), (0, 0, 0)
        self.direction_matrix = np.eye(3) if direction is None else direction
        self.point_data = {k: np.zeros((count, 3)) for k in arrays}
        self.cell_data = {k: np.zeros((1, 3)) for k in cells}
        self.active_vectors_name = None


def _cli_args(*options):
    return cli._parser().parse_args(["render", "tornado", "-o", "x.png", *options])


@pytest.mark.parametrize("case", list(CASES))
def test_error_message(case):
    call, pattern = CASES[case]
    with pytest.raises(ValueError, match=pattern):
        call()


def test_texture_larger_than_the_driver_allows(monkeypatch):
    with lic3d.Renderer(size=4) as r:
        monkeypatch.setitem(r.session.info, "GL_MAX_3D_TEXTURE_SIZE", 2)
        with pytest.raises(
            ValueError,
            match=r"field has \[3, 3, 3\] nodes \(x, y, z\); this GL driver allows at most 2",
        ):
            r.render(FIELD)


def test_noise_template_larger_than_the_driver_allows(monkeypatch):
    """GL 3.3 guarantees 3D textures of 256 per axis only; a template with a longer edge (the
    default one of an elongated box with a fine noise_scale) is refused before the upload,
    with what to change, the template or probe alike."""
    with lic3d.Renderer(size=4) as r:
        monkeypatch.setitem(r.session.info, "GL_MAX_3D_TEXTURE_SIZE", 6)
        with pytest.raises(
            ValueError,
            match=r"noise template has 8 x 4 x 4 voxels \(x, y, z\); this GL driver allows at "
            r"most 6 per axis of a 3D texture: use a larger noise_scale",
        ):
            r.render(FIELD, noise=noise.dense((8, 4, 4)))
        monkeypatch.setitem(r.session.info, "GL_MAX_3D_TEXTURE_SIZE", 31)
        with pytest.raises(ValueError, match=r"noise template has 32 x 32 x 32 voxels"):
            # the default template of a box 16 noise voxels wide: 32 voxels at least
            r.probe(FIELD, np.zeros((1, 3)), noise_scale=float(FIELD.extent.max()) / 16)


def test_image_larger_than_the_driver_allows(monkeypatch):
    real = lic3d.gpu.session.describe

    def small(ctx):
        return {**real(ctx), "GL_MAX_TEXTURE_SIZE": 64}

    monkeypatch.setattr(lic3d.gpu.session, "describe", small)
    with pytest.raises(
        ValueError,
        match=r"size must be at most 64 pixels per side for this GL driver \(.*\); got \(65, 8\)",
    ):
        lic3d.Renderer(size=(65, 8))


@pytest.mark.parametrize(
    ("parse", "text", "pattern"),
    [
        (cli._size, "big", r"size must be N or WxH \(512, 640x480\); got 'big'"),
        (cli._size, "3x4x5", r"size must be N or WxH with positive N; got '3x4x5'"),
        (cli._floats3, "1,2", r"expected 1 or 3 comma-separated numbers; got '1,2'"),
        (cli._floats3, "a", r"expected 1 or 3 comma-separated numbers; got 'a'"),
        (cli._floats3, "1,inf,1", r"must be finite numbers; got '1,inf,1'"),
        (cli._spacing, "1,-1,1", r"must be > 0; got '1,-1,1'"),
        (cli._floats2, "5", r"expected 2 comma-separated numbers LO,HI; got '5'"),
        (cli._tiles, "8x", r"expected N or AxD tiles \(8, 16x8\); got '8x'"),
        (
            cli._boundary,
            "periodic,clamp",
            r"expected clamp, periodic or 3 comma-separated of them for x,y,z "
            r"\(periodic,periodic,clamp\); got 'periodic,clamp'",
        ),
    ],
)
def test_cli_argument_messages(parse, text, pattern):
    with pytest.raises(argparse.ArgumentTypeError, match=pattern):
        parse(text)


@pytest.mark.parametrize(
    ("call", "pattern"),
    [
        (
            lambda r: lic3d.render(FIELD, lic_stpes=3),
            r"lic3d.render\(\) got an unexpected keyword argument 'lic_stpes'; did you mean "
            r"'lic_steps' or 'lic_step'( or 'slices')?\? \(its options: background, (boundary, )?"
            r"camera, .*, "
            r"transfer\)",
        ),
        (
            lambda r: r.render(FIELD, colourmap="gray"),
            r"Renderer.render\(\) got an unexpected keyword argument 'colourmap'; did you mean "
            r"'colormap'( or '\w+')*\? \(its options: .*lic_volume.*progress",
        ),
        (
            lambda r: r.probe(FIELD, [[0, 0, 0]], ray_step=1),
            r"Renderer.probe\(\) got an unexpected keyword argument 'ray_step'; did you mean "
            r"'lic_step'\? \(its options: (boundary, )?gradient, integrator",
        ),
        (
            lambda r: r.trace(FIELD, [[0, 0, 0]], gradient=True),
            r"Renderer.trace\(\) got an unexpected keyword argument 'gradient'",
        ),
        (
            lambda r: r.lic_volume(FIELD, nosie=None),
            r"Renderer.lic_volume\(\) got an unexpected keyword argument 'nosie'; did you mean "
            r"'noise'",
        ),
        (
            lambda r: lic3d.reference.probe(FIELD, [[0, 0, 0]], steps=3),
            r"lic3d.reference.probe\(\) got an unexpected keyword argument 'steps'",
        ),
        (
            lambda r: lic3d.reference.trace(FIELD, [[0, 0, 0]], size=3),
            r"lic3d.reference.trace\(\) got an unexpected keyword argument 'size'",
        ),
        (
            lambda r: lic3d.Frame(np.zeros((2, 2, 4))).save("x.jpg", qualty=95),
            r"Frame.save\(\) got an unexpected keyword argument 'qualty' for JPEG; did you mean "
            r"'quality'\? \(its options: background, format and for JPEG comment, dpi, .*; for "
            r"any other Pillow option save frame.to_image\(\) with Pillow\)",
        ),
        (
            lambda r: lic3d.reference.render(FIELD, culing="none"),
            r"lic3d.reference.render\(\) got an unexpected keyword argument 'culing'; did you "
            r"mean 'culling'",
        ),
    ],
)
def test_unknown_keywords_name_the_public_function(renderer, call, pattern):
    with pytest.raises(TypeError, match=pattern):
        call(renderer)


# -- lic3d.load: one case per message about a file (each writes its file under tmp_path) --------
_vti = small_vti
_TAG = VECTOR_TAG
_ASCII = f'{_TAG} format="ascii">{" 1" * 24}</DataArray>'
_npy = npy_bytes


def _compressed(path, words, body):
    return _vti(path, compressed_array(words, body)[0], compressor="vtkZLibDataCompressor")


def _npz(path, member: bytes, compression=zipfile.ZIP_STORED, patch=None):
    """A .npz holding ``member`` as 'velocity'; ``patch(raw, central, local)`` edits the bytes,
    given the offsets of the central and the local header of the member."""
    with zipfile.ZipFile(path, "w", compression) as archive:
        archive.writestr("velocity.npy", member)
    raw = bytearray(path.read_bytes())
    if patch is not None:
        patch(raw, raw.rindex(b"PK\x01\x02"), raw.index(b"PK\x03\x04"))
    path.write_bytes(bytes(raw))
    return path


def _claim_more(raw, central, local):  # the member's declared size: 96 bytes more than it holds
    size = struct.unpack_from("<I", raw, central + 24)[0]
    struct.pack_into("<I", raw, central + 24, size + 96)
    struct.pack_into("<I", raw, local + 22, size + 96)


def _encrypted(raw, central, local):
    struct.pack_into("<H", raw, central + 8, 1)


def _negative_offset(raw, central, local):  # the central directory says it starts 100 bytes on
    end = raw.rindex(b"PK\x05\x06")
    struct.pack_into("<I", raw, end + 16, struct.unpack_from("<I", raw, end + 16)[0] + 100)


_BOMB = zlib.compress(bytes(1 << 20))

FILE_CASES = {
    "file not regular": (
        lambda tmp: os.symlink(os.devnull, tmp / "null.vti") or tmp / "null.vti",
        r"null\.vti: not a regular file; load reads files, not devices, pipes or sockets",
    ),
    "npy version": (
        lambda tmp: _write(tmp / "v.npy", b"\x93NUMPY\x09\x00" + bytes(8)),
        r"v\.npy: cannot read it as a \.npy file \(format version 9\.0 is not supported; load "
        r"reads 1\.0 and 2\.0",
    ),
    "npy objects": (
        lambda tmp: _write(tmp / "o.npy", _npy((2, 2, 2, 3), "|O")),
        r"o\.npy: cannot read it as a \.npy file \(it holds Python objects, dtype object; load "
        r"reads numeric arrays and never unpickles\)",
    ),
    "npy negative shape": (
        lambda tmp: _write(tmp / "n.npy", _npy((2, -2, 2, 3))),
        r"n\.npy: cannot read it as a \.npy file \(its header gives a negative size: shape "
        r"\(2, -2, 2, 3\)\)",
    ),
    "npy empty dtype": (
        lambda tmp: _write(tmp / "e.npy", _npy((2, 2, 2, 3), "|V0")),
        r"e\.npy: cannot read it as a \.npy file \(its dtype \|V0 has elements of 0 bytes\)",
    ),
    "npy claims more": (
        lambda tmp: _write(tmp / "c.npy", _npy((2, 2, 2, 3), data=bytes(95))),
        r"c\.npy: the header claims an array of shape \(2, 2, 2, 3\) and dtype float32 \(96 "
        r"bytes\), but the file holds 95 bytes of data",
    ),
    "npz member claims more": (
        lambda tmp: _npz(tmp / "c.npz", _npy((2, 2, 2, 3), data=bytes(95))),
        r"c\.npz: key 'velocity': the header claims an array of shape \(2, 2, 2, 3\) and dtype "
        r"float32 \(96 bytes\), but the member holds 95 bytes of data",
    ),
    "npz member truncated": (
        lambda tmp: _npz(
            tmp / "t.npz", _npy((4, 2, 2, 3), data=bytes(96)), zipfile.ZIP_DEFLATED, _claim_more
        ),
        r"t\.npz: key 'velocity': the array data is truncated: 96 of 192 bytes",
    ),
    "npz encrypted": (
        lambda tmp: _npz(tmp / "e.npz", _npy((2, 2, 2, 3), data=bytes(96)), patch=_encrypted),
        r"e\.npz: key 'velocity' is encrypted; load reads unencrypted members",
    ),
    "npz zip method": (
        lambda tmp: _npz(tmp / "m.npz", _npy((2, 2, 2, 3), data=bytes(96)), zipfile.ZIP_LZMA),
        r"m\.npz: key 'velocity' is compressed with zip method 14; load reads members stored or "
        r"deflated \(what np\.savez and np\.savez_compressed write\)",
    ),
    "npz not a zip": (
        lambda tmp: _write(tmp / "z.npz", b"not a zip archive"),
        r"z\.npz: not a \.npz file \(a zip archive of \.npy arrays; File is not a zip file\)",
    ),
    "npz bad offset": (
        lambda tmp: _npz(tmp / "o.npz", _npy((2, 2, 2, 3), data=bytes(96)), patch=_negative_offset),
        r"o\.npz: not a valid \.npz file \(\[Errno 22\] Invalid argument\)",
    ),
    "vti appended offset not a number": (
        lambda tmp: _vti(tmp / "o.vti", f'{_TAG} format="appended" offset="x"/>', appended=b""),
        r"o\.vti: appended DataArray 'v' needs an offset >= 0; got 'x'",
    ),
    "vti block shorter than its header": (
        lambda tmp: _compressed(
            tmp / "s.vti", [1, 96, 96, len(zlib.compress(bytes(92)))], zlib.compress(bytes(92))
        ),
        r"s\.vti: DataArray 'v': compressed block 0 holds 92 bytes; its header says 96",
    ),
    "vti doctype": (
        lambda tmp: _vti(tmp / "d.vti", _ASCII, prolog='<!DOCTYPE VTKFile [<!ENTITY a "b">]>'),
        r"d\.vti: the file has a DOCTYPE declaration; load refuses them \(VTK writes none, and "
        r"one can declare entities that expand without bound\)",
    ),
    "vti elements": (
        lambda tmp: _vti(tmp / "x.vti", _ASCII + '<DataArray Name="p"/>' * 100_000),
        r"x\.vti: more than 100000 XML elements; load refuses such files \(a VTK ImageData file "
        r"has a few per data array\)",
    ),
    "vti extent integers": (
        lambda tmp: _vti(tmp / "i.vti", _ASCII, extent="0 1 0 1 0 1.5"),
        r"i\.vti: Extent must be 6 finite numbers, all integers; got '0 1 0 1 0 1\.5'",
    ),
    "vti extent range": (
        lambda tmp: _vti(tmp / "r.vti", _ASCII, extent="0 1 0 1 0 9223372036854775808"),
        r"r\.vti: Extent values must be integers from -2\*\*63 to 2\*\*63-1; got "
        r"'0 1 0 1 0 9223372036854775808'",
    ),
    "vti appended offset": (
        lambda tmp: _vti(
            tmp / "o.vti", f'{_TAG} format="appended" offset="200"/>', appended=bytes(104)
        ),
        r"o\.vti: DataArray 'v': offset 200 is beyond the end of the appended data \(\d+ bytes\)",
    ),
    "vti compression last block": (
        lambda tmp: _compressed(tmp / "l.vti", [1, 64, 96, len(_BOMB)], _BOMB),
        r"l\.vti: DataArray 'v': its compression header says the last block holds 96 bytes, "
        r"more than the block size 64",
    ),
    "vti compression total": (
        lambda tmp: _compressed(tmp / "t.vti", [2, 64, 0, len(_BOMB), 0], _BOMB),
        r"t\.vti: DataArray 'v': expected 24 values \(96 bytes\); its compression header "
        r"describes 128 bytes \(2 blocks of 64 bytes, the last of 64\)",
    ),
    "vti compressed block too big": (
        lambda tmp: _compressed(tmp / "b.vti", [1, 96, 0, len(_BOMB)], _BOMB),
        r"b\.vti: DataArray 'v': compressed block 0 holds more than 96 bytes, the size its "
        r"header gives \(load inflates no further\)",
    ),
    "vti compressed block cut": (
        lambda tmp: _compressed(tmp / "c.vti", [1, 96, 0, 8], zlib.compress(bytes(96))[:8]),
        r"c\.vti: DataArray 'v': corrupt compressed block 0 \(the compressed stream is cut short\)",
    ),
    "npz geometry member size": (
        lambda tmp: _savez(tmp / "g.npz", velocity=np.ones((2, 2, 2, 3)), origin=np.zeros((2, 2))),
        r"g\.npz: key 'origin' must hold 3 numbers \(x, y, z\) or one for every axis; its header "
        r"gives shape \(2, 2\) and dtype float64",
    ),
    "npy long double": (
        lambda tmp: _long_double_npy(tmp / "l.npy"),
        r"l\.npy: the array has dtype float(96|128) \(long double\) and 1 of its 24 values is not "
        r"exactly representable in float64; load keeps at most float64: round it with "
        r"\.astype\(np\.float64\) and save it to load it",
    ),
}


def _write(path, data: bytes):
    path.write_bytes(data)
    return path


def _long_double_npy(path):
    data = np.zeros((2, 2, 2, 3), np.longdouble)
    data[0, 0, 0, 0] = 1 + np.longdouble(2) ** -60  # between two float64 values
    np.save(path, data)
    return path


def _savez(path, **arrays):
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("case", list(FILE_CASES))
def test_file_error_message(tmp_path, case):
    write, pattern = FILE_CASES[case]
    path = write(tmp_path)
    with pytest.raises(ValueError, match=pattern):
        lic3d.load(path)
