"""OpenGL plumbing: the headless EGL context and the shader preprocessor / program cache."""

from .context import GLUnavailableError, create_context, describe
from .shaders import ProgramCache, ShaderCompileError, preprocess

__all__ = [
    "GLUnavailableError",
    "ProgramCache",
    "ShaderCompileError",
    "create_context",
    "describe",
    "preprocess",
]
