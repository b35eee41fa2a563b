"""What the readers of several formats share.

- Opening files: :func:`_open` accepts regular files only (a device, pipe or socket could be
  read forever) and :func:`_os_error` gives every format the same OSError, naming the file as
  the caller gave it.
- Arrays and geometry: native byte order (byte-swapped in place for arrays of our own), and
  negative spacings turned positive by flipping axes.
- Parsing text: a fixed number of finite floats or exact integers from an attribute or a
  keyword line, splitting and counting words in linear time (one function for both), and a
  list of value tokens as one dtype (naming the first bad one).
- Messages: quotes of the file cut short, plurals, and lists of at most a few arrays or keys.
"""

from __future__ import annotations

import errno
import math
import os
import re
import stat
import sys
from pathlib import Path
from typing import IO

import numpy as np

from .. import _validate


# -- opening files ---------------------------------------------------------------------------------
def _os_error(exc: OSError, name: str) -> OSError:
    """``exc`` as the same OSError subclass with its errno and strerror, naming the file ``name``
    (the path as the caller gave it), so that every format reports OS errors alike."""
    if exc.errno is None:  # pragma: no cover - the system always gives an errno
        return type(exc)(f"{name}: {exc}")
    return type(exc)(exc.errno, exc.strerror, name)


def _open(file: Path, name: str) -> IO[bytes]:
    """``file`` opened for binary reading; it must be a regular file.

    A directory gives IsADirectoryError, as ``open`` would; a device, pipe or socket is refused
    before it is opened (reading one might never end) and checked again on the open descriptor.
    """
    not_regular = f"{name}: not a regular file; load reads files, not devices, pipes or sockets"
    try:
        mode = os.stat(file).st_mode
    except OSError as exc:
        raise _os_error(exc, name) from None
    if stat.S_ISDIR(mode):
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), name)
    if not stat.S_ISREG(mode):
        raise ValueError(not_regular)
    try:  # O_NONBLOCK: should the file have become a pipe since, opening it does not wait
        fd = os.open(file, os.O_RDONLY | getattr(os, "O_BINARY", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise _os_error(exc, name) from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise ValueError(not_regular)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def _read_all(file: Path, name: str) -> bytes:
    with _open(file, name) as f:
        try:
            return f.read()
        except OSError as exc:
            raise _os_error(exc, name) from None


# -- arrays and geometry ---------------------------------------------------------------------------
def _native(values: np.ndarray) -> np.ndarray:
    """The array in native byte order (VectorField keeps only native float64 as float64)."""
    return values.astype(values.dtype.newbyteorder("="), copy=False)


def _native_in_place(values: np.ndarray) -> np.ndarray:
    """``values``, an array that is ours alone and writable, in native byte order: byte-swapped
    in place (no second array of its size)."""
    if values.dtype.isnative:
        return values
    values.byteswap(inplace=True)
    return values.view(values.dtype.newbyteorder("="))


def _positive_spacing(data: np.ndarray, spacing: np.ndarray, origin: np.ndarray):
    """Reverse the data axes with negative spacing so that every spacing is positive."""
    spacing = spacing.copy()
    origin = origin.copy()
    for axis in range(3):
        if spacing[axis] < 0:
            n = data.shape[2 - axis]
            origin[axis] += (n - 1) * spacing[axis]
            spacing[axis] = -spacing[axis]
            data = np.flip(data, axis=2 - axis)
    return data, spacing, origin


# -- parsing text ----------------------------------------------------------------------------------
def _numbers(name: str, what: str, text: str | None, count: int) -> np.ndarray:
    """Parse ``count`` whitespace-separated finite floats of an attribute or keyword line."""
    parts = (text or "").split(maxsplit=count)
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name}: {what} must be {count} finite numbers; got {_show(text)}")
    return np.array(values, dtype=np.float64)


def _integers(name: str, what: str, text: str | None, count: int) -> list[int]:
    """Parse ``count`` whitespace-separated integers, exactly (Python ints, no overflow)."""
    parts = (text or "").split(maxsplit=count)
    try:
        values = [int(p) for p in parts]
    except ValueError:  # not an integer, or more digits than int() converts
        values = []
    if len(values) != count:
        raise ValueError(
            f"{name}: {what} must be {count} finite numbers, all integers; got {_show(text)}"
        )
    return values


_SPACE_BYTES = re.compile(rb"\s")  # what bytes.split splits on
_SPACE_STR = re.compile(r"\s")  # what str.split splits on (the characters of str.isspace)
_PIECE = 1 << 16  # characters split at a time (more for a word that is longer)


def _split_words(
    text: str | bytes,
    pos: int = 0,
    count: int = sys.maxsize,
    *,
    stop: int | None = None,
    keep: list | None = None,
) -> tuple[int, int]:
    """Skip ``count`` whitespace-separated words of ``text[pos:stop]``: the one way the readers
    split and count words.

    Returns a position ``end`` and the number of words found, ``count`` or fewer if
    ``text[pos:stop]`` holds fewer: ``text[pos:end]`` holds the words found and ``text[end:stop]``
    the rest (``end`` is at the next word if it is in the same piece). The text is split a piece
    at a time, never cut inside a word, pieces of about 16 characters per word wanted at first,
    doubling up to ``_PIECE``: the time is linear in what is skipped (little is looked at beyond
    it) and the memory bounded (no list of all the words, no copy of the rest); the words are
    appended to ``keep`` when given.
    """
    size = len(text) if stop is None else stop
    space = _SPACE_STR if isinstance(text, str) else _SPACE_BYTES
    got = 0
    step = min(16 + 16 * count, _PIECE)  # a guess, doubled while words are longer
    while got < count and pos < size:
        cut = space.search(text, min(pos + step, size), size)  # do not cut a word
        end = cut.start() if cut else size
        piece = text[pos:end]
        need = count - got
        words = piece.split(maxsplit=min(need, len(piece)))
        if len(words) > need:  # the last item is the rest of the piece, from the next word on
            if keep is not None:
                keep.extend(words[:-1])
            return end - len(words[-1]), count
        if keep is not None:
            keep.extend(words)
        got += len(words)
        pos = end
        step = min(2 * step, _PIECE)
    return pos, got


def _count_words(text: str | bytes, pos: int = 0, stop: int | None = None) -> int:
    """The number of whitespace-separated words in ``text[pos:stop]`` (see :func:`_split_words`)."""
    return _split_words(text, pos, stop=stop)[1]


def _parse_tokens(name: str, label: str, tokens: list, dtype: np.dtype) -> np.ndarray:
    try:
        return np.array(tokens, dtype=dtype)
    except (ValueError, OverflowError):
        for i, token in enumerate(tokens):
            try:
                np.array([token], dtype=dtype)
            except (ValueError, OverflowError):
                text = token.decode(errors="replace") if isinstance(token, bytes) else token
                raise ValueError(
                    f"{name}: {label}: value {i} is {_show(text)}, not a number of type {dtype}"
                ) from None
        raise  # pragma: no cover - some token failed above


# -- messages --------------------------------------------------------------------------------------
_show = _validate._show  # repr, cut to 80 characters: messages quote at most that of a file


def _cut(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


_LISTED = 8  # messages list at most this many arrays or keys of a file


def _listing(items: list[str]) -> str:
    """``items`` joined by commas, the first few only: a file may hold very many."""
    text = ", ".join(items[:_LISTED])
    return text if len(items) <= _LISTED else f"{text}, ... ({len(items) - _LISTED} more)"
