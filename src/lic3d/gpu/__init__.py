"""The GPU side: the GL session (context, thread rule), resources (textures, caches, uploads) and
programs (shader preprocessor, one variant type per program, program cache).

The passes (:mod:`lic3d.passes`) draw with these; :class:`lic3d.Renderer` ties them together.
"""

from .programs import ProgramCache, ShaderCompileError, preprocess
from .session import GLMemoryError, GLUnavailableError, Session, create_context, current, describe

__all__ = [
    "GLMemoryError",
    "GLUnavailableError",
    "ProgramCache",
    "Session",
    "ShaderCompileError",
    "create_context",
    "current",
    "describe",
    "preprocess",
]
