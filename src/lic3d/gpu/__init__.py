"""The GPU side: the GL session (context, thread rule), resources (textures, caches, uploads) and
programs (shader preprocessor, one variant type per program, program cache).

The passes (:mod:`lic3d.passes`) draw with these; :class:`lic3d.Renderer` ties them together.
"""

from dataclasses import dataclass

from .programs import ProgramCache, ShaderCompileError, preprocess
from .resources import Resources
from .session import GLMemoryError, GLUnavailableError, Session, create_context, current, describe


@dataclass(frozen=True)
class Gpu:
    """What every pass draws with: the session, its resources and programs, the image size."""

    session: Session
    resources: Resources
    programs: ProgramCache
    size: tuple[int, int]


__all__ = [
    "GLMemoryError",
    "GLUnavailableError",
    "Gpu",
    "ProgramCache",
    "Resources",
    "Session",
    "ShaderCompileError",
    "create_context",
    "current",
    "describe",
    "preprocess",
]
