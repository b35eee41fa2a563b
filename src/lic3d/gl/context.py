"""The headless OpenGL context: EGL through moderngl, no window system needed."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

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


class GLMemoryError(MemoryError):
    """The GL driver could not allocate a texture or buffer; the message says how much memory it
    needed and what to make smaller."""


# The contexts made current by :func:`current` on this thread, innermost last.
_CURRENT = threading.local()


@contextmanager
def current(ctx: moderngl.Context) -> Iterator[moderngl.Context]:
    """Make ``ctx`` current on this thread for the block, then release it.

    An EGL context is current on at most one thread, so it must be released before another
    thread can make it current: each block makes it current on entry and releases it on exit.
    Blocks nest: leaving an inner block for another context makes the outer block's context
    current again (a renderer used inside another renderer's progress callback, or collected
    during its call, does not leave the outer one without its context).
    """
    stack = _CURRENT.__dict__.setdefault("stack", [])
    if stack and stack[-1] is ctx:  # already current here
        yield ctx
        return
    ctx.__enter__()
    stack.append(ctx)
    try:
        yield ctx
    finally:
        stack.pop()
        ctx.__exit__(None, None, None)
        if stack:
            stack[-1].__enter__()


def create_context() -> moderngl.Context:
    """Create a standalone EGL context; :class:`GLUnavailableError` says what to install.

    The new context is current on no thread (use it inside :func:`current`); a context that
    :func:`current` made current on this thread is current again afterwards.
    """
    stack = _CURRENT.__dict__.setdefault("stack", [])
    try:
        ctx = moderngl.create_context(standalone=True, backend="egl", require=REQUIRED_GL)
    except Exception as exc:  # glcontext raises plain Exceptions with driver-specific text
        raise GLUnavailableError(f"{INSTALL_HINT}\n(underlying error: {exc})") from exc
    else:
        ctx.__exit__(None, None, None)  # creating it made it current on this thread
    finally:
        if stack:
            stack[-1].__enter__()
    return ctx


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
