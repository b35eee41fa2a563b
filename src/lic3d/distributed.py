"""Frames rendered across processes: a sweep on a dask.distributed cluster.

:func:`render_frames` renders the same sweep as :meth:`lic3d.Renderer.render_frames` (cameras,
ripple phases, the time steps of a :class:`~lic3d.FieldSequence`) with one
:class:`~lic3d.Renderer` per worker thread (an EGL context belongs to one thread), and returns
the frames in order. A static field is sent to each worker once (``scatter(broadcast=True)``);
the frames of a sequence go to the worker that renders them, once each, or, for a sequence made
by a function, the function is sent and each worker makes its own frames. A worker that dies
mid-sweep has its frames re-run elsewhere by the scheduler, so none is lost. The one value
range a sequence's frames share (:meth:`lic3d.FieldSequence.value_range`, ``color_range``) is
found here first, making every frame once in this process, unless ``transfer`` has a
``value_range`` (and ``color_range`` is given for a named ``color_by``).

Needs ``dask[distributed]`` (``pip install 'lic3d[distributed]'``). With no ``client`` a
``LocalCluster`` of one single-threaded worker process per CPU is started for the call.
"""

from __future__ import annotations

import os
import secrets
import threading
from collections.abc import Sequence

from . import _validate
from .animation import Animation, _progress, plan
from .camera import Camera
from .field import VectorField
from .sequence import FieldSequence

__all__ = ["render_frames", "worker_renderer"]

_LOCAL = threading.local()


def worker_renderer(size: tuple[int, int]):
    """The :class:`~lic3d.Renderer` of this thread for images of ``size``: made on first use
    and kept (textures and shaders stay between frames) until a sweep of another size, which
    closes it and makes its own, so a long-lived worker holds one EGL context per thread."""
    from .renderer import Renderer

    size = tuple(size)
    kept = getattr(_LOCAL, "renderer", None)
    if kept is not None and kept.size == size and not kept.session.closed:
        return kept
    _LOCAL.renderer = None
    if kept is not None:
        kept.close()
    _LOCAL.renderer = Renderer(size=size)
    return _LOCAL.renderer


def _render(field, k: int | None, size, common: dict, options: dict):
    """One frame on a worker: ``field`` is a VectorField, or a FieldSequence and ``k`` the
    time step to draw of it; ``common`` the options every frame shares (sent once per worker,
    so their objects, and the textures cached by them, stay the same from frame to frame),
    ``options`` this frame's own."""
    step = {} if k is None else {"frame": k}
    return worker_renderer(size).render(field, **step, **common, **options)


def _split(per_frame: list[dict]) -> tuple[dict, list[dict]]:
    """``(the options that are the same object in every frame, each frame's others)``."""
    first = per_frame[0]
    common = {k: v for k, v in first.items() if all(k in o and o[k] is v for o in per_frame)}
    return common, [{k: v for k, v in o.items() if k not in common} for o in per_frame]


def _client(client):
    try:
        import distributed
    except ImportError as exc:
        raise ImportError(
            "lic3d.distributed needs dask.distributed: pip install 'lic3d[distributed]'"
        ) from exc
    if client is not None:
        if not isinstance(client, distributed.Client):
            raise ValueError(
                f"client must be a dask.distributed.Client or None (a LocalCluster for the "
                f"call); got {type(client).__name__}"
            )
        return client, None
    cluster = distributed.LocalCluster(
        n_workers=os.cpu_count() or 1, threads_per_worker=1, processes=True
    )
    try:
        return distributed.Client(cluster), cluster
    except BaseException:
        cluster.close()
        raise


def render_frames(
    field: VectorField | FieldSequence,
    *,
    cameras: Sequence[Camera] | None = None,
    phases: Sequence[float] | None = None,
    client=None,
    size=(512, 512),
    fps: float = 12.0,
    progress=None,
    **options,
) -> Animation:
    """Render a sweep on a dask cluster; the frames equal those of
    :meth:`lic3d.Renderer.render_frames` with the same arguments, pixel for pixel.

    Parameters
    ----------
    field : VectorField or FieldSequence
    cameras, phases, fps, progress, **options
        As for :meth:`lic3d.Renderer.render_frames`; ``progress`` counts frames as they come
        back (in any order).
    client : dask.distributed.Client, optional
        Where to render. Default: a ``LocalCluster`` with one single-threaded worker process
        per CPU, closed afterwards. On a given client, a sweep that fails (a frame's error, the
        progress callback's, an interrupt) cancels its remaining frames and data there. On a
        multi-GPU node start one worker per GPU (each with its own ``CUDA_VISIBLE_DEVICES``
        or EGL device) and ``threads_per_worker=1``.
    size : int or (int, int), default (512, 512)
        Pixels of each frame.

    Returns
    -------
    lic3d.animation.Animation
    """
    size = _validate.size2("size", size)
    if not isinstance(field, (VectorField, FieldSequence)):
        raise ValueError(
            f"field must be a lic3d.VectorField or lic3d.FieldSequence; got {type(field).__name__}"
        )
    sequence, per_frame, fps = plan(field, cameras, phases, fps, options)
    report, end = _progress(progress, len(per_frame))  # checked before a cluster starts
    try:
        client, cluster = _client(client)
    except BaseException:
        end()
        raise
    token = secrets.token_hex(4)
    sent = []  # what went to the cluster: cancelled should the sweep not complete
    try:
        if sequence is None:
            sources = [(client.scatter(field, broadcast=True, hash=False), None)] * len(per_frame)
        elif sequence.made_by_function or options.get("lines") == "pathline":
            # the sequence itself (its function, or for pathlines the neighbouring steps too)
            shared = client.scatter(sequence, broadcast=True, hash=False)
            sources = [(shared, k) for k in range(len(sequence))]
        else:
            sources = [(f, None) for f in client.scatter(list(sequence), hash=False)]
        sent += {id(src): src for src, _ in sources}.values()
        common, own = _split(per_frame)
        [shared_options] = client.scatter([common], broadcast=True, hash=False)
        sent.append(shared_options)
        futures = [
            client.submit(
                _render,
                src,
                k,
                size,
                shared_options,
                opts,
                key=f"lic3d-frame-{i}-{token}",
                pure=False,
            )
            for i, ((src, k), opts) in enumerate(zip(sources, own, strict=True))
        ]
        sent += futures
        if report is not None:
            import distributed

            for done, _ in enumerate(distributed.as_completed(futures), start=1):
                report(done, len(futures))
        frames = client.gather(futures)
        sent.clear()
    finally:
        end()
        try:
            if sent and cluster is None:  # a failure (a frame's error, the callback's, ^C)
                client.cancel(sent, force=True)  # on the caller's cluster: stop the rest
        finally:
            sent.clear()
            if cluster is not None:
                client.close()
                cluster.close()
    return Animation(frames, fps)
