"""lic3d: output-sensitive 3D line integral convolution on the GPU.

Ray casting with the LIC integral evaluated inline, only at samples that can reach the image
(Falk & Weiskopf, IEEE TVCG 14(4), 2008).

>>> import lic3d
>>> field = lic3d.datasets.tornado((64, 64, 64))
>>> frame = lic3d.render(field, size=(256, 256))   # doctest: +SKIP
>>> frame.save("tornado.png")                      # doctest: +SKIP
"""

from . import (
    animation,
    contrast,
    datasets,
    distributed,
    features,
    importance,
    interop,
    kernels,
    lighting,
    metrics,
    noise,
    reference,
    slices,
    transfer,
    viewing,
)
from .animation import animate
from .camera import Camera
from .field import NonFiniteWarning, VectorField
from .frame import Frame
from .gpu import GLMemoryError, GLUnavailableError, ShaderCompileError
from .io import load
from .lighting import Light
from .noise import NoiseTemplate
from .renderer import Renderer, render
from .sequence import FieldSequence
from .slices import Slice, slice
from .transfer import TransferFunction
from .viewing import Viewer, viewer

__version__ = "0.1.0"

__all__ = [
    "Camera",
    "FieldSequence",
    "Frame",
    "GLMemoryError",
    "GLUnavailableError",
    "Light",
    "NoiseTemplate",
    "NonFiniteWarning",
    "Renderer",
    "ShaderCompileError",
    "Slice",
    "TransferFunction",
    "VectorField",
    "Viewer",
    "animate",
    "animation",
    "contrast",
    "datasets",
    "distributed",
    "features",
    "importance",
    "interop",
    "kernels",
    "lighting",
    "load",
    "metrics",
    "noise",
    "reference",
    "render",
    "slice",
    "slices",
    "transfer",
    "viewer",
    "viewing",
]
