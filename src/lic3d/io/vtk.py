"""Reading legacy VTK (``.vtk``) files.

Reads ``ASCII`` or ``BINARY`` (big-endian) files of ``DATASET STRUCTURED_POINTS`` with
``DIMENSIONS``, ``SPACING`` (or ``ASPECT_RATIO``) and ``ORIGIN``; the vectors are a
``POINT_DATA`` attribute or field array. The other attributes (``SCALARS``, ``FIELD``,
``CELL_DATA``, ``METADATA``, ...) are skipped: the file is read once, front to back, in time
linear in its size, and only the words of arrays that may be returned are kept.

Refuses a file whose first line is not ``# vtk DataFile Version x.x``, other dataset types,
unknown keywords and data types, cell data as the vectors, and counts of values that disagree
with the grid or the file.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ._common import (
    _count_words,
    _cut,
    _integers,
    _listing,
    _native,
    _numbers,
    _parse_tokens,
    _plural,
    _positive_spacing,
    _read_all,
    _show,
    _split_words,
)

_LEGACY_TYPES = {
    "unsigned_char": "u1",
    "char": "i1",
    "signed_char": "i1",
    "unsigned_short": "u2",
    "short": "i2",
    "unsigned_int": "u4",
    "int": "i4",
    "unsigned_long": "u8",
    "long": "i8",
    "vtktypeuint64": "u8",
    "vtktypeint64": "i8",
    "vtkidtype": "i4",  # VTK writes vtkIdType arrays as 32-bit int
    "float": "f4",
    "double": "f8",
}


class _Array(NamedTuple):
    kind: str  # VECTORS, NORMALS, SCALARS, FIELD, ...
    name: str
    components: int
    tuples: int
    values: Callable[[], np.ndarray]  # flat native-order values, parsed on demand


class _Legacy:
    """A cursor over a legacy VTK file: keyword lines and the data blocks after them.

    Every step moves forward from the current position and looks only at what it consumes, so
    reading the whole file takes time linear in its size.
    """

    def __init__(self, raw: bytes, name: str) -> None:
        self.raw = raw
        self.name = name
        self.pos = 0
        self.binary = False
        self.line_no = 0  # lines read: the number of newlines before self.pos

    def raw_line(self) -> str | None:
        if self.pos >= len(self.raw):
            return None
        end = self.raw.find(b"\n", self.pos)
        end = len(self.raw) if end < 0 else end
        line = self.raw[self.pos : end].decode("latin-1").rstrip("\r")
        self.pos = end + 1
        self.line_no += 1
        return line

    def line(self) -> list[str] | None:
        """The next non-blank line split into words (at most 6: the last holds the rest of the
        line), or None at the end of the file."""
        while (line := self.raw_line()) is not None:
            if line.strip():
                return line.split(maxsplit=5)
        return None

    def error(self, message: str) -> ValueError:
        return ValueError(f"{self.name}: line {self.line_no}: {message}")

    def values(
        self, label: str, count: int, type_name: str, keep: bool = False
    ) -> Callable[[], np.ndarray]:
        """Consume ``count`` values of a legacy type; return a function that parses them."""
        code = _LEGACY_TYPES.get(type_name.lower())
        if code is None:
            raise self.error(
                f"{label} has data type {_show(type_name)}; load reads {', '.join(_LEGACY_TYPES)}"
            )
        return self.values_of(label, count, np.dtype(code), keep)

    def values_of(
        self, label: str, count: int, dtype: np.dtype, keep: bool = False
    ) -> Callable[[], np.ndarray]:
        """Consume ``count`` values; return a function that parses them.

        ASCII values are split into words now only if ``keep`` (an array that may be the one
        returned); the others are split again if ever parsed, so that the words of arrays that
        are skipped are not held in memory.
        """
        name, raw, start = self.name, self.raw, self.pos
        if self.binary:
            end = start + count * dtype.itemsize
            if end > len(raw):
                raise self.error(
                    f"{label}: expected {count} values, got {(len(raw) - start) // dtype.itemsize} "
                    "(the file is truncated)"
                )
            self.pos = end
            self.line_no += raw.count(b"\n", start, end)
            chunk = memoryview(raw)[start:end]
            return lambda: _native(np.frombuffer(chunk, dtype.newbyteorder(">")))
        tokens: list[bytes] | None = [] if keep else None
        end, got = _split_words(raw, start, count, keep=tokens)
        # a keyword (a word that is not nan/inf) inside the values means they are cut short
        word = _WORD.search(raw, start, end)
        if word:
            got = _count_words(raw, start, word.start())
        if got < count:
            raise self.error(f"{label}: expected {count} values, got {got}")
        self.pos = end
        self.line_no += raw.count(b"\n", start, end)
        if tokens is not None:
            return lambda: _parse_tokens(name, label, tokens, dtype)
        return lambda: _parse_tokens(name, label, raw[start:end].split(), dtype)


_WORD = re.compile(rb"(?<!\S)(?!(?i:nan|inf|infinity)(?:\s|$))[A-Za-z_]")


def _line_text(words: list[str]) -> str:
    return _show(" ".join(words))


def _legacy_int(legacy: _Legacy, words: list[str], index: int, what: str) -> int:
    try:
        value = int(words[index])
    except (IndexError, ValueError):
        raise legacy.error(f"{what} must be an integer; line reads {_line_text(words)}") from None
    if value < 0:
        raise legacy.error(f"{what} must be >= 0; got {value}")
    return value


def _words(legacy: _Legacy, words: list[str], count: int) -> list[str]:
    if len(words) < count:
        raise legacy.error(
            f"{words[0]} needs {count - 1} arguments; line reads {_line_text(words)}"
        )
    return words


def _read_vtk(file: Path, name: str, array: str | None):
    legacy = _Legacy(_read_all(file, name), name)
    first = legacy.raw_line() or ""
    if not first.lower().startswith("# vtk datafile"):
        raise ValueError(
            f"{name}: not a legacy VTK file (the first line must be '# vtk DataFile Version "
            f"x.x'; got {_show(first[:60])})"
        )
    legacy.raw_line()  # title
    mode = (legacy.raw_line() or "").strip().upper()
    if mode not in ("ASCII", "BINARY"):
        raise legacy.error(f"the third line must be ASCII or BINARY; got {_show(mode)}")
    legacy.binary = mode == "BINARY"
    words = legacy.line()
    if not words or words[0].upper() != "DATASET":
        raise legacy.error("expected 'DATASET STRUCTURED_POINTS'")
    dataset = words[1] if len(words) > 1 else ""
    if dataset.upper() != "STRUCTURED_POINTS":
        raise ValueError(
            f"{name}: DATASET {_cut(dataset)} is not supported; load reads DATASET "
            "STRUCTURED_POINTS (uniform grids) only"
        )

    dims = None
    spacing = np.ones(3)
    origin = np.zeros(3)
    section = None  # "point" or "cell"
    counts = {"point": 0, "cell": 0}
    arrays: dict[str, list[_Array]] = {"point": [], "cell": []}

    def add(kind: str, aname: str, components: int, tuples: int, values) -> None:
        if section is not None:
            arrays[section].append(_Array(kind, aname, components, tuples, values))

    kept: set[str] = set()

    def keep(kind: str, aname: str, components: int, tuples: int) -> bool:
        """Whether to keep the words of an ASCII array: only of the first array of each kind
        that _choose_legacy_array may return (the others are split again if ever parsed)."""
        if section != "point" or tuples != counts["point"] or kind == "COLOR_SCALARS":
            return False
        if array is not None:
            slot = "named" if aname == array else None
        else:
            slot = "vectors" if kind == "VECTORS" else "other" if components == 3 else None
        if slot is None or slot in kept:
            return False
        kept.add(slot)
        return True

    def read(
        kind: str,
        aname: str,
        components: int,
        tuples: int,
        type_name: str,
        label: str | None = None,
    ) -> None:
        """Consume the values of an attribute (or, with its ``label``, a field array) and add
        it to the arrays of the current section."""
        wanted = keep(kind, aname, components, tuples)
        label = label or f"{kind} {aname}"
        values = legacy.values(label, components * tuples, type_name, wanted)
        add(kind, aname, components, tuples, values)

    while (words := legacy.line()) is not None:
        key = words[0].upper()
        n = counts[section] if section else 0
        if key == "DIMENSIONS":
            dims = _integers(name, "DIMENSIONS", " ".join(_words(legacy, words, 4)[1:4]), 3)
            if min(dims) < 1:
                raise legacy.error(f"DIMENSIONS must be >= 1; got {dims}")
        elif key in ("SPACING", "ASPECT_RATIO"):
            spacing = _numbers(name, key, " ".join(_words(legacy, words, 4)[1:4]), 3)
        elif key == "ORIGIN":
            origin = _numbers(name, key, " ".join(_words(legacy, words, 4)[1:4]), 3)
        elif key in ("POINT_DATA", "CELL_DATA"):
            section = "point" if key == "POINT_DATA" else "cell"
            counts[section] = _legacy_int(legacy, _words(legacy, words, 2), 1, key)
            if dims is None:
                raise legacy.error(f"{key} comes before DIMENSIONS")
            if section == "point" and counts[section] != math.prod(dims):
                raise legacy.error(
                    f"POINT_DATA {counts[section]} does not match DIMENSIONS {dims} "
                    f"({math.prod(dims)} points)"
                )
        elif key in ("VECTORS", "NORMALS"):
            _words(legacy, words, 3)
            read(key, words[1], 3, n, words[2])
        elif key == "SCALARS":
            _words(legacy, words, 3)
            comps = _legacy_int(legacy, words, 3, "SCALARS components") if len(words) > 3 else 1
            table = legacy.line()
            if not table or table[0].upper() != "LOOKUP_TABLE":
                raise legacy.error(f"SCALARS {words[1]} must be followed by LOOKUP_TABLE")
            read(key, words[1], comps, n, words[2])
        elif key == "COLOR_SCALARS":
            comps = _legacy_int(legacy, _words(legacy, words, 3), 2, "COLOR_SCALARS components")
            dtype = np.dtype("u1" if legacy.binary else "f4")
            add(key, words[1], comps, n, legacy.values_of(f"{key} {words[1]}", comps * n, dtype))
        elif key == "LOOKUP_TABLE":
            size = _legacy_int(legacy, _words(legacy, words, 3), 2, "LOOKUP_TABLE size")
            dtype = np.dtype("u1" if legacy.binary else "f4")
            legacy.values_of(f"LOOKUP_TABLE {words[1]}", 4 * size, dtype)
        elif key == "TEXTURE_COORDINATES":
            dim = _legacy_int(legacy, _words(legacy, words, 4), 2, "TEXTURE_COORDINATES dim")
            read(key, words[1], dim, n, words[3])
        elif key in ("TENSORS", "TENSORS6"):
            comps = 9 if key == "TENSORS" else 6
            _words(legacy, words, 3)
            read(key, words[1], comps, n, words[2])
        elif key == "FIELD":
            for _ in range(_legacy_int(legacy, _words(legacy, words, 3), 2, "FIELD arrays")):
                entry = legacy.line()
                if entry is None:
                    raise legacy.error(f"FIELD {words[1]} is truncated")
                if entry[0].upper() == "NULL_ARRAY":
                    continue
                _words(legacy, entry, 4)
                comps = _legacy_int(legacy, entry, 1, "FIELD array components")
                tuples = _legacy_int(legacy, entry, 2, "FIELD array tuples")
                read("FIELD", entry[0], comps, tuples, entry[3], f"FIELD array {entry[0]}")
        elif key == "METADATA":
            while (line := legacy.raw_line()) is not None and line.strip():
                pass
        else:
            raise legacy.error(f"unexpected {_show(' '.join(words)[:60])}")

    if dims is None:
        raise ValueError(f"{name}: no DIMENSIONS line")
    chosen = _choose_legacy_array(name, arrays, counts["point"], array)
    nx, ny, nz = dims
    data = chosen.values().reshape(nz, ny, nx, 3)
    return _positive_spacing(data, spacing, origin)


def _choose_legacy_array(name: str, arrays: dict[str, list[_Array]], n: int, array: str | None):
    points = [a for a in arrays["point"] if a.tuples == n and a.kind != "COLOR_SCALARS"]
    cells = arrays["cell"]
    need_points = (
        "load needs the vectors as POINT_DATA (values at the grid nodes); VTK's "
        "CellDataToPointData filter converts cell data"
    )

    def describe(items: list[_Array]) -> str:
        if not items:
            return "none"
        return _listing(
            [f"{a.kind} {_cut(a.name)} ({_plural(a.components, 'component')})" for a in items]
        )

    if array is not None:
        chosen = next((a for a in points if a.name == array), None)
        if chosen is None:
            if any(a.name == array for a in cells):
                raise ValueError(f"{name}: {array!r} is CELL_DATA; {need_points}")
            raise ValueError(
                f"{name}: no POINT_DATA array named {array!r}; point arrays: {describe(points)}"
            )
        if chosen.components != 3:
            raise ValueError(
                f"{name}: {chosen.kind} {chosen.name} has "
                f"{_plural(chosen.components, 'component')}; a vector field needs 3"
            )
        return chosen
    vectors = [a for a in points if a.kind == "VECTORS"]
    candidates = vectors or [a for a in points if a.components == 3]
    if len(candidates) == 1:
        return candidates[0]
    if candidates:
        raise ValueError(
            f"{name}: {len(candidates)} candidate vector arrays ({describe(candidates)}); "
            "choose one with array="
        )
    if any(a.kind == "VECTORS" or a.components == 3 for a in cells):
        raise ValueError(f"{name}: the only vectors are CELL_DATA; {need_points}")
    raise ValueError(
        f"{name}: no VECTORS (or other 3-component array) in POINT_DATA; point arrays: "
        f"{describe(points)}"
    )
