"""OpenGL plumbing: the headless EGL context and the shader preprocessor / program cache."""

from .context import GLMemoryError, GLUnavailableError, create_context, current, describe
from .shaders import ProgramCache, ShaderCompileError, preprocess

__all__ = [
    "GLMemoryError",
    "GLUnavailableError",
    "ProgramCache",
    "ShaderCompileError",
    "create_context",
    "current",
    "describe",
    "preprocess",
]
