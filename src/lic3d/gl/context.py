"""The headless OpenGL context: EGL through moderngl, no window system needed."""

from __future__ import annotations

import moderngl

#: Lowest OpenGL version the shaders need (shader storage buffers and atomics, GL 4.3).
REQUIRED_GL = 430

INSTALL_HINT = (
    "lic3d renders through headless EGL and needs an OpenGL 4.3 driver. On Debian/Ubuntu install "
    "'libegl1' and 'libgl1-mesa-dri' (Mesa's llvmpipe works without a GPU): "
    "sudo apt-get install libegl1 libgl1-mesa-dri. On other systems install the EGL and "
    "OpenGL libraries of your GPU driver or of Mesa."
)


class GLUnavailableError(RuntimeError):
    """No usable OpenGL 4.3 context could be created through EGL."""


def create_context() -> moderngl.Context:
    """Create a standalone EGL context; :class:`GLUnavailableError` says what to install."""
    try:
        return moderngl.create_context(standalone=True, backend="egl", require=REQUIRED_GL)
    except Exception as exc:  # glcontext raises plain Exceptions with driver-specific text
        raise GLUnavailableError(f"{INSTALL_HINT}\n(underlying error: {exc})") from exc


_LIMITS = (
    "GL_MAX_TEXTURE_SIZE",
    "GL_MAX_3D_TEXTURE_SIZE",
    "GL_MAX_VIEWPORT_DIMS",
    "GL_MAX_TEXTURE_IMAGE_UNITS",
    "GL_MAX_FRAGMENT_UNIFORM_COMPONENTS",
)


def describe(ctx: moderngl.Context) -> dict[str, object]:
    """Vendor, renderer, version and the limits that matter to lic3d."""
    info = ctx.info
    out: dict[str, object] = {
        "GL_VENDOR": info.get("GL_VENDOR"),
        "GL_RENDERER": info.get("GL_RENDERER"),
        "GL_VERSION": info.get("GL_VERSION"),
        "GLSL": ctx.version_code,
    }
    for key in _LIMITS:
        if key in info:
            out[key] = info[key]
    return out
