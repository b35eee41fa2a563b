"""Shader sources: loading, a tiny preprocessor and a program cache keyed by feature variant.

The preprocessor does three things only: keeps ``#version`` on line 1, inserts the generated
``#define`` lines right after it, and replaces ``#include "name"`` by that package file (each file
once; nested includes allowed).
"""

from __future__ import annotations

import functools
import re
from importlib import resources

import moderngl

_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$')


class ShaderCompileError(RuntimeError):
    """A shader failed to compile or link; the message carries the defines and numbered source."""


@functools.cache
def load(name: str) -> str:
    """Text of the package shader file ``lic3d/shaders/<name>``."""
    return resources.files("lic3d").joinpath("shaders", name).read_text(encoding="utf-8")


def _expand(name: str, seen: set[str]) -> list[str]:
    if name in seen:
        return []
    seen.add(name)
    out: list[str] = []
    for line in load(name).splitlines():
        match = _INCLUDE.match(line)
        if match:
            out.extend(_expand(match.group(1), seen))
        elif line.lstrip().startswith("#version"):
            raise ShaderCompileError(f"{name}: #version is only allowed on line 1 of a main shader")
        else:
            out.append(line)
    return out


def preprocess(name: str, defines: dict[str, object] | None = None) -> str:
    """Full source of shader ``name`` with its includes resolved and ``defines`` inserted.

    ``defines`` maps names to values; ``True`` gives a bare ``#define NAME``, ``False`` or ``None``
    leaves the name undefined.
    """
    lines = load(name).splitlines()
    if not lines or not lines[0].startswith("#version"):
        raise ShaderCompileError(f"{name}: the first line must be #version")
    body: list[str] = []
    seen = {name}
    for line in lines[1:]:
        match = _INCLUDE.match(line)
        body.extend(_expand(match.group(1), seen) if match else [line])
    head = [lines[0]]
    for key, value in sorted((defines or {}).items()):
        if value is True:
            head.append(f"#define {key}")
        elif value is not False and value is not None:
            head.append(f"#define {key} {value}")
    return "\n".join(head + body) + "\n"


def numbered(source: str) -> str:
    return "\n".join(f"{i:4d}  {line}" for i, line in enumerate(source.splitlines(), 1))


class ProgramCache:
    """Compiled programs keyed by ``(vertex, fragment, defines)``; each variant compiles once."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self._ctx = ctx
        self._programs: dict[tuple, moderngl.Program] = {}
        self.compiles = 0

    def get(self, vertex: str, fragment: str, defines: dict[str, object]) -> moderngl.Program:
        key = (vertex, fragment, tuple(sorted(defines.items())))
        program = self._programs.get(key)
        if program is None:
            vs = preprocess(vertex, defines)
            fs = preprocess(fragment, defines)
            try:
                program = self._ctx.program(vertex_shader=vs, fragment_shader=fs)
            except Exception as exc:
                raise ShaderCompileError(
                    f"compiling {vertex} + {fragment} with defines {dict(defines)} failed:\n{exc}\n"
                    f"--- {fragment} ---\n{numbered(fs)}"
                ) from exc
            self._programs[key] = program
            self.compiles += 1
        return program

    def release(self) -> None:
        for program in self._programs.values():
            program.release()
        self._programs.clear()
