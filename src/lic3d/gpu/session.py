"""The GL session: the headless EGL context, the thread it is current on, allocation checks.

A :class:`Session` owns one standalone EGL context (moderngl, no window system) and carries the
thread rule of :class:`lic3d.Renderer`: "a Renderer belongs to one thread at a time". Every public
renderer method runs through :func:`exclusive`, which serialises calls with the session's lock and
makes the context current on the calling thread for the outermost call only.
"""

from __future__ import annotations

import functools
import os
import threading
from collections.abc import Callable, Iterator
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
# The process that created this process's first EGL context: EGL and the driver's threads do
# not survive fork, so a forked child of a process that used them must not touch GL at all.
_EGL_PID: int | None = None
FORK_MESSAGE = (
    "lic3d cannot use OpenGL in a process forked from a process that used EGL (the driver's "
    "threads and state do not survive fork: the context would hang). Start worker processes with "
    "multiprocessing.get_context('spawn') (or 'forkserver'), or fork before the parent creates "
    "any Renderer"
)


def check_not_forked() -> None:
    """Raise ``RuntimeError`` (:data:`FORK_MESSAGE`) in a forked child of an EGL process."""
    if _EGL_PID is not None and _EGL_PID != os.getpid():
        raise RuntimeError(FORK_MESSAGE)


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
    global _EGL_PID
    check_not_forked()
    stack = _CURRENT.__dict__.setdefault("stack", [])
    try:
        _EGL_PID = os.getpid()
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
    "GL_MAX_SHADER_STORAGE_BLOCK_SIZE",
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


def format_bytes(nbytes: int) -> str:
    for unit, size in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if nbytes >= size:
            return f"{nbytes / size:.3g} {unit}"
    return f"{nbytes} bytes"


#: Loop iterations one shader invocation may run on drivers that cap them (llvmpipe stops
#: every loop of an invocation after 65535 iterations in all, LP_MAX_TGSI_LOOP_ITERATIONS),
#: with a margin.
SOFTWARE_LOOP_BUDGET = 65000


class Session:
    """One EGL context, its limits and the thread rule of the renderer that owns it.

    Attributes
    ----------
    info : dict
        :func:`describe` of the context.
    loop_budget : int or None
        Loop iterations a shader invocation may run (software rasterisers), or None.
    """

    def __init__(self) -> None:
        self.lock = threading.RLock()  # the thread rule: see exclusive()
        self.depth = 0  # calls running on the thread that holds the lock
        self.in_callback = False  # user code (a progress callback) is running inside a call
        self._ctx: moderngl.Context | None = create_context()
        try:
            with current(self._ctx):
                self.info = describe(self._ctx)
        except BaseException:
            self._ctx.release()
            raise
        name = str(self.info.get("GL_RENDERER", "")).lower()
        software = any(n in name for n in ("llvmpipe", "softpipe"))
        self.loop_budget: int | None = SOFTWARE_LOOP_BUDGET if software else None

    @property
    def ctx(self) -> moderngl.Context:
        if self._ctx is None:
            raise RuntimeError("this Renderer is closed")
        return self._ctx

    @property
    def closed(self) -> bool:
        return self._ctx is None

    def limit(self, key: str, default: int) -> int:
        """An integer GL limit such as ``GL_MAX_TEXTURE_SIZE``."""
        return int(self.info.get(key) or default)

    def close(self, release: Callable[[], None]) -> None:
        """Run ``release()`` (the owner's resources) with the context current, then release the
        context; closing again does nothing."""
        if self._ctx is None:
            return
        ctx, self._ctx = self._ctx, None
        if _EGL_PID != os.getpid():  # a forked child: the parent's context is not ours to touch
            return
        try:
            with current(ctx):
                release()
        finally:
            ctx.release()

    def callback(self, function: Callable, *args) -> None:
        """Run user code from inside a call: the owner refuses to be used by it meanwhile."""
        self.in_callback = True
        try:
            function(*args)
        finally:
            self.in_callback = False

    def check_not_in_callback(self, name: str) -> None:
        if self.in_callback:
            raise RuntimeError(
                f"Renderer.{name} was called from inside a progress callback of the same "
                f"Renderer: a callback may not use the renderer that is calling it (it would "
                f"change the GL state of the draw in progress). Record what you need and call "
                f"it after render() returns, or use a second Renderer"
            )

    def check_error(self) -> None:
        """Raise ``RuntimeError`` if the GL error flag is set."""
        err = self.ctx.error
        if err != "GL_NO_ERROR":
            raise RuntimeError(f"OpenGL error: {err}")

    def allocate(self, make: Callable[[], object], what: str, nbytes: int, hint: str):
        """``make()`` a texture or buffer of about ``nbytes``, or raise :class:`GLMemoryError`.

        Drivers report a failed allocation only through the GL error flag (the object is made,
        without storage), so the flag is read right after. ``what`` may hold ``{bytes}``.
        """
        ctx = self.ctx
        failure = None
        try:
            resource = make()
        except moderngl.Error as exc:  # some drivers refuse instead
            resource, failure = None, exc
        error = ctx.error
        if error == "GL_NO_ERROR" and failure is None:
            return resource
        if resource is not None:
            resource.release()
        if error == "GL_OUT_OF_MEMORY":
            raise GLMemoryError(
                f"{what.format(bytes=format_bytes(nbytes))}, which the GL driver "
                f"({self.info.get('GL_RENDERER')}) could not allocate: {hint}"
            ) from failure
        if failure is not None:
            raise failure
        raise RuntimeError(f"OpenGL error {error} allocating {format_bytes(nbytes)}: {hint}")


def exclusive(method):
    """Run a public method of an object with a ``session`` under the session's thread rule.

    The one mechanism behind "a Renderer belongs to one thread at a time": the session's lock
    serialises calls from different threads, and the outermost call on the thread holding it
    makes the context current there (:func:`current`) and releases it afterwards, so the next
    call may come from any thread. Calls nested inside it (``render`` calling ``check_error``)
    run as they are; a call from inside a progress callback of the same renderer raises
    ``RuntimeError``: it would redo the GL state of the draw that is running. Any other
    ``moderngl.Error`` becomes a ``RuntimeError`` naming the method.
    """
    name = method.__name__

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        session: Session = self.session
        check_not_forked()
        with session.lock:
            session.check_not_in_callback(name)
            if session.depth:  # nested in a call of this renderer on this thread
                return method(self, *args, **kwargs)
            ctx = session.ctx
            session.depth = 1
            try:
                with current(ctx):
                    return method(self, *args, **kwargs)
            except moderngl.Error as exc:
                raise RuntimeError(
                    f"Renderer.{name} failed in the OpenGL driver ({exc}; GL renderer "
                    f"{session.info.get('GL_RENDERER')!r}). This is not expected from valid "
                    f"options: please report it with Renderer.info and the call's arguments"
                ) from exc
            finally:
                session.depth = 0

    return wrapper
