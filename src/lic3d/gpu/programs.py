"""Shader programs: sources, a tiny preprocessor, one variant type per program, the cache.

The preprocessor does three things only: keeps ``#version`` on line 1, inserts the generated
``#define`` lines right after it, and replaces ``#include "name"`` by that package file (each file
once; nested includes allowed).

Each fragment shader has its own variant type, a frozen dataclass of the features a draw uses,
built from the resolved options (``of``). It owns its ``#define``s (what a scene does not use is
not compiled in) and its texture units. :class:`ProgramCache` compiles each distinct variant
once; :class:`Program` sets uniforms and binds textures by name.

Adding a feature to a program: add a field to its variant (and to ``of``), its ``#define`` in
``defines``, the ``#ifdef`` code in the shader, and the uniforms it needs to the bind function
of its concern (:mod:`lic3d.passes.bind`).
"""

from __future__ import annotations

import dataclasses
import functools
import re
import time
from dataclasses import dataclass
from importlib import resources
from typing import ClassVar

import moderngl

from ..boundary import glsl_mask
from ..derived import (
    COVER_CLASSES,
    COVER_COLS,
    COVER_LOG2_STEP,
    COVER_ROWS,
    MIN_RAY_SAMPLES,
    NOISE_LEVELS,
    PHI_TABLE,
    SKIP_BIAS,
    TINY_DIRECTION,
)
from ..importance import COMPONENTS
from ..lighting import BANKS_EXPONENT, LINE_LIGHTINGS, MALLO_TABLE
from ..obstacles import OBSTACLE_AMBIENT
from ..options import (
    BRICK_CELLS,
    LAYER_SAMPLES,
    LEVEL_COLORS,
    MIN_SPEED,
    SPEED_TABLE,
    SPEED_TABLE_SCALE,
    LicOptions,
    RenderOptions,
)
from ..slices import SLICE_TOLERANCE
from ..transfer import LUT_SIZE, Z_RANGE

#: Uniform blocks, by binding point.
BLOCKS = ("Kernel",)
#: Set by the test suite: setting a uniform that no variant of the program declares raises
#: (the compiler drops unused uniforms, so a misspelt name would otherwise be ignored silently).
STRICT = False

#: The vertex shader of every drawing program (one fullscreen triangle).
VERTEX = "fullscreen.vert"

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


@functools.cache
def declared_uniforms(main: str, vertex: str | None = "fullscreen.vert") -> frozenset[str]:
    """Uniform names that some variant of the program ``vertex`` + ``main`` (a fragment
    shader; a compute shader with ``vertex=None``) declares (its sources with every include and
    every ``#ifdef`` branch)."""
    return uniform_names((preprocess(vertex) if vertex else "") + preprocess(main))


def uniform_names(source: str) -> frozenset[str]:
    """The uniform (and uniform block) names a GLSL source declares: arrays, lists and block
    members included."""
    source = re.sub(r"//[^\n]*", "", source)
    names = set()
    # "uniform [qualifiers] type a[, b[N]];" and "uniform Block { type a[N]; ... };"
    for m in re.finditer(r"\buniform\s+(\w+)\s*\{([^}]*)\}|\buniform\s+([^;{]+);", source):
        if m.group(1):  # a block: its name and its members
            names.add(m.group(1))
            declarations = m.group(2).split(";")
        else:
            declarations = [m.group(3)]
        for declaration in declarations:
            words = re.sub(r"\[[^]]*\]", "", declaration).replace(",", " , ").split()
            # the names: the word before each comma and the last word
            names.update(
                w for i, w in enumerate(words) if i + 1 == len(words) or words[i + 1] == ","
            )
    names.discard(",")
    return frozenset(names)


# -- variants --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Variant:
    """Base of the variant types: the fragment shader and the samplers it may bind."""

    FRAGMENT: ClassVar[str]
    SAMPLERS: ClassVar[tuple[str, ...]]
    #: whether FRAGMENT is a compute shader (run over a grid of work groups, not drawn)
    COMPUTE: ClassVar[bool] = False
    #: the vertex shader of a drawing program: the fullscreen triangle, or the slicing
    #: renderer's polygons (``POLYGONS``: a vertex buffer of NDC positions ``a_ndc``)
    VERTEX: ClassVar[str] = VERTEX
    POLYGONS: ClassVar[bool] = False
    #: the first texture unit: programs drawn alternately (the slicing renderer's mask and
    #: colour passes) keep their textures bound on units of their own
    UNIT_BASE: ClassVar[int] = 0

    def defines(self) -> dict[str, object]:
        raise NotImplementedError

    @classmethod
    def units(cls, active=None) -> dict[str, int]:
        """Texture unit of each sampler of this program, or of those in ``active`` (the
        samplers a compiled variant really reads), numbered without gaps: a program takes as
        many units as it samples textures, whatever else other variants may bind (GL 4.5
        guarantees 16 per stage)."""
        names = cls.SAMPLERS if active is None else [n for n in cls.SAMPLERS if n in active]
        return {name: unit for unit, name in enumerate(names, cls.UNIT_BASE)}


def _field_defines(
    texture_format: str, interpolation: str, periodic=(False, False, False)
) -> dict[str, object]:
    """field.glsl (and filter.glsl); ``PERIODIC``, the bvec3 of the periodic axes, only where
    some axis is periodic."""
    return {
        "FIELD_RGBA8": texture_format == "rgba8",
        "INTERP_EXACT": interpolation == "exact",
        "PERIODIC": glsl_mask(periodic),
    }


#: vec4 entries of the kernel's uniform block: 16 KiB, the size every GL 4.3 driver allows, for
#: up to 4 * 1024 weights (lic_steps <= 2047); longer kernels are read from a texture.
KERNEL_VEC4 = 1024


def kernel_in_block(lic_steps: int) -> bool:
    """Whether the ``2 lic_steps + 1`` kernel weights fit the uniform block."""
    return 2 * lic_steps + 1 <= 4 * KERNEL_VEC4


@dataclass(frozen=True)
class LicVariant(Variant):
    """The fields of the programs that run the LIC (``lic.glsl``): probe and ray caster."""

    integrator: str
    texture_format: str
    interpolation: str
    noise_format: str
    gradient: bool
    kernel_texture: bool  # the kernel is longer than its uniform block
    counters: bool
    adaptive: bool  # noise_mode="adaptive": octave levels and scaled steps
    kernel_signed: bool  # negative weights or a centre <= 0 (kernels.is_signed)
    speed_steps: bool  # normalize=False: steps proportional to the speed
    orientation_line: bool  # orientation="line": node signs aligned before blending
    periodic: tuple[bool, bool, bool]  # boundary="periodic" on the axes x, y, z
    pathline: bool  # lines="pathline": two more field textures, the trace's time
    obstacles: bool  # obstacles="flow-stops" or "show" on a field with a mask

    @staticmethod
    def lic_fields(lic: LicOptions, counters: bool = False) -> dict[str, object]:
        """The values of the fields above, from the resolved LIC options."""
        return dict(
            integrator=lic.integrator,
            texture_format=lic.texture_format,
            interpolation=lic.interpolation,
            noise_format=lic.noise_format,
            gradient=lic.gradient,
            kernel_texture=not kernel_in_block(lic.lic_steps),
            counters=counters,
            adaptive=lic.noise_mode == "adaptive",
            kernel_signed=lic.signed,
            speed_steps=not lic.normalize,
            orientation_line=lic.orientation == "line",
            periodic=lic.periodic,
            pathline=lic.lines == "pathline",
            obstacles=lic.obstacles != "none",
        )

    def defines(self) -> dict[str, object]:
        """``lic.glsl``, ``noise.glsl`` and ``counters.glsl``."""
        return {
            **_field_defines(self.texture_format, self.interpolation, self.periodic),
            "PATHLINE": self.pathline,
            "KERNEL_TEXTURE": self.kernel_texture,
            "KERNEL_VEC4": KERNEL_VEC4,
            f"INTEGRATOR_{self.integrator.upper()}": True,
            "NOISE_UNORM8": self.noise_format == "unorm8",
            "NOISE_GRADIENT": self.gradient,
            "NOISE_ADAPTIVE": self.adaptive,
            "NOISE_LEVELS": NOISE_LEVELS,
            "PHI_TABLE": PHI_TABLE,
            "MIN_SPEED": f"{MIN_SPEED:.1e}",
            "COUNTERS": self.counters,
            "KERNEL_SIGNED": self.kernel_signed,
            "SPEED_STEPS": self.speed_steps,
            "SPEED_TABLE": SPEED_TABLE,
            "SPEED_TABLE_SCALE": SPEED_TABLE_SCALE,
            "ORIENT_LINE": self.orientation_line,
            "OBSTACLES": self.obstacles,
        }


@dataclass(frozen=True)
class RayVariant(Variant):
    """The fields of the programs that walk rays (``ray.glsl``): ray caster and layer pass."""

    texture_format: str
    interpolation: str
    perspective: bool
    jitter: bool
    counters: bool
    importance_volume: bool
    adaptive_steps: bool  # noise_mode="adaptive": ray steps follow the footprint
    clip_planes: int  # how many clipping planes (0: none compiled in)
    slices: int  # how many opaque slices, caps included (0: none compiled in)
    slices_only: bool  # the standalone slice: no volume samples
    periodic: tuple[bool, bool, bool]  # boundary="periodic" on the axes x, y, z
    obstacles_show: bool  # obstacles="show": the solid drawn as an opaque body

    @staticmethod
    def ray_fields(opts: RenderOptions) -> dict[str, object]:
        """The values of the fields above, from the resolved render options."""
        return dict(
            texture_format=opts.lic.texture_format,
            interpolation=opts.lic.interpolation,
            perspective=opts.camera.projection == "perspective",
            jitter=opts.jitter,
            counters=opts.counters,
            importance_volume=opts.importance.is_volume,
            adaptive_steps=opts.lic.noise_mode == "adaptive",
            clip_planes=len(opts.clipping.planes),
            slices=len(opts.slices),
            slices_only=opts.slices.only,
            periodic=opts.lic.periodic,
            obstacles_show=opts.obstacles_show,
        )

    def ray_defines(self) -> dict[str, object]:
        """``ray.glsl`` (and ``field.glsl``)."""
        return {
            **_field_defines(self.texture_format, self.interpolation, self.periodic),
            "PERSPECTIVE": self.perspective,
            "JITTER": self.jitter,
            "LAYER_SAMPLES": LAYER_SAMPLES,
            "LUT_SIZE": LUT_SIZE,
            "SKIP_BIAS": f"{SKIP_BIAS:g}",
            "TINY_DIRECTION": f"{TINY_DIRECTION:g}",
            "IMPORTANCE_VOLUME": self.importance_volume,
            "ADAPTIVE_STEPS": self.adaptive_steps,
            "MIN_RAY_SAMPLES": MIN_RAY_SAMPLES,
            "CLIP_PLANES": self.clip_planes,
            "COUNTERS": self.counters,
            "OBSTACLES_SHOW": self.obstacles_show,
            "OBSTACLE_AMBIENT": f"{OBSTACLE_AMBIENT!r}" if self.obstacles_show else None,
            **self.slice_defines(),
        }

    def slice_defines(self) -> dict[str, object]:
        """``ray.glsl``'s slices: nothing where there are none."""
        if not self.slices:
            return {}
        return {
            "SLICES": self.slices,
            "SLICES_ONLY": self.slices_only,
            "SLICE_TOLERANCE": f"{SLICE_TOLERANCE:g}",
        }


@dataclass(frozen=True)
class ProbeVariant(LicVariant):
    """probe.frag: rho (or (LIC(grad N), rho), or the forward trace) at a list of points."""

    FRAGMENT: ClassVar[str] = "probe.frag"
    SAMPLERS: ClassVar[tuple[str, ...]] = (
        "u_field",
        "u_noise",
        "u_kernel",
        "u_field_prev",
        "u_field_next",
        "u_obstacles",
    )
    trace: bool

    @classmethod
    def of(cls, lic: LicOptions, *, trace: bool) -> ProbeVariant:
        return cls(**cls.lic_fields(lic), trace=trace)

    def defines(self) -> dict[str, object]:
        return {**super().defines(), "TRACE": self.trace}


@dataclass(frozen=True)
class RaycastVariant(LicVariant, RayVariant):
    """raycast.frag: the ray caster with inline LIC."""

    FRAGMENT: ClassVar[str] = "raycast.frag"
    SAMPLERS: ClassVar[tuple[str, ...]] = (
        "u_field",
        "u_noise",
        "u_kernel",
        "u_jitter",
        "u_colors",
        "u_opacity",
        "u_density",
        "u_previous",
        "u_bricks",
        "u_layers",
        "u_lic_volume",
        "u_importance",
        "u_cover",
        "u_mallo",
        "u_color_volume",
        "u_field_prev",  # lines="pathline" only
        "u_field_next",
        "u_obstacles",
    )
    cull_ert: bool
    cull_importance: bool
    empty_space: str
    lic_volume: bool
    lighting: str
    debug_levels: bool
    #: where the colour scalar is read (:attr:`lic3d.options.RenderOptions.color_source`)
    color_source: str
    color_blend: bool  # color_mode="blend"
    surface_slices: bool  # a "surface" slice: the projection in lic.glsl's step direction

    @classmethod
    def of(cls, opts: RenderOptions, *, lic_volume: bool) -> RaycastVariant:
        return cls(
            **{**cls.lic_fields(opts.lic, opts.counters), **cls.ray_fields(opts)},  # shared: once
            cull_ert=opts.cull_ert,
            cull_importance=opts.cull_importance,
            empty_space=opts.empty_space,
            lic_volume=lic_volume,
            lighting=opts.lighting,
            debug_levels=opts.debug == "levels",
            color_source=opts.color_source,
            color_blend=opts.color_mode == "blend",
            surface_slices=opts.slices.surface,
        )

    def defines(self) -> dict[str, object]:
        source = self.color_source
        component = COMPONENTS.index(source) if source in COMPONENTS else None
        return {
            **LicVariant.defines(self),
            **self.ray_defines(),
            "Z_RANGE": f"{Z_RANGE:.1f}",
            "CULL_ERT": self.cull_ert,
            "CULL_IMPORTANCE": self.cull_importance,
            "ESS_BRICKS": self.empty_space == "bricks",
            "ESS_LAYERS": self.empty_space == "layers",
            "LIC_VOLUME": self.lic_volume,
            "LIGHTING_GRADIENT": self.lighting == "gradient",
            "LIGHTING_CENTRAL": self.lighting == "central",
            "LIGHTING_LINE": self.lighting in LINE_LIGHTINGS,
            "LINE_ZOECKLER": self.lighting == "zoeckler",
            "LINE_BANKS": self.lighting == "banks",
            "LINE_MALLO": self.lighting == "mallo",
            "BANKS_EXPONENT": f"{BANKS_EXPONENT:.1f}",
            "MALLO_TABLE": MALLO_TABLE,
            "DEBUG_LEVELS": self.debug_levels,
            "LEVEL_COLORS": len(LEVEL_COLORS),
            "LEVEL_PALETTE": ", ".join(f"vec3({r:g}, {g:g}, {b:g})" for r, g, b in LEVEL_COLORS),
            "COVER_ROWS": COVER_ROWS,
            "COVER_COLS": COVER_COLS,
            "COVER_CLASSES": COVER_CLASSES,
            "COVER_LOG2_STEP": f"{COVER_LOG2_STEP:.1f}",
            "COLOR_SCALAR": source != "importance",
            "COLOR_SPEED": source == "speed",
            "COLOR_COMPONENT": component,  # 0, 1 or 2 (#define COLOR_COMPONENT 0 for x)
            "COLOR_IMPORTANCE_VALUE": source == "importance-value",
            "COLOR_VOLUME": source == "volume",
            "COLOR_BLEND": self.color_blend,
            "SURFACE_SLICES": self.surface_slices,
        }


#: The samplers of a ray pass without LIC (the layer pass, the slicing renderer's mask): the
#: field, the jitter, the importance and its opacity table, the obstacles.
RAY_SAMPLERS = ("u_field", "u_jitter", "u_opacity", "u_importance", "u_obstacles")


@dataclass(frozen=True)
class SlicingVariant(RaycastVariant):
    """slicing.frag: the slicing renderer's pass per slab (lic3d/passes/slicing.py), the
    colour of each fragment's sample by the ray caster's sample.glsl, blended front to back.
    Its culling is the mask pass's (:class:`SlabMaskVariant`), through the early depth test:
    the pass itself compiles in no importance check and no early termination, so the LICs it
    counts are those of the fragments the mask kept."""

    FRAGMENT: ClassVar[str] = "slicing.frag"
    VERTEX: ClassVar[str] = "slab.vert"
    POLYGONS: ClassVar[bool] = True
    #: the ray caster's, less those of its passes and empty space (the mask's job here) and of
    #: the LIC volume (slicing evaluates the LIC inline)
    SAMPLERS: ClassVar[tuple[str, ...]] = tuple(
        n
        for n in RaycastVariant.SAMPLERS
        if n not in ("u_previous", "u_bricks", "u_layers", "u_lic_volume")
    )
    masked: bool  # a mask pass precedes each slab (culling "ert" or "full")

    @classmethod
    def of(cls, opts: RenderOptions) -> SlicingVariant:
        base = RaycastVariant.of(opts, lic_volume=False)
        fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
        fields.update(cull_ert=False, cull_importance=False, empty_space="none")
        return cls(**fields, masked=opts.culling != "none")

    def defines(self) -> dict[str, object]:
        return {**super().defines(), "SLICING": True, "MASKED": self.masked}


@dataclass(frozen=True)
class SlabMaskVariant(RayVariant):
    """slicing.frag with ``MASK``: the depth mask of one slab (or of the opaque slices),
    written before its colour pass: 0 where the fragment is culled, 1 where it is drawn."""

    FRAGMENT: ClassVar[str] = "slicing.frag"
    VERTEX: ClassVar[str] = "slab.vert"
    POLYGONS: ClassVar[bool] = True
    #: past the colour pass's units (at most 16 per stage), which stay bound between its draws
    UNIT_BASE: ClassVar[int] = 16
    SAMPLERS: ClassVar[tuple[str, ...]] = (*RAY_SAMPLERS, "u_accum")
    mask_ert: bool  # culled once the pixel's alpha reaches early_termination
    mask_importance: bool  # culled where the importance opacity is 0 (culling="full")

    @classmethod
    def of(cls, opts: RenderOptions) -> SlabMaskVariant:
        return cls(
            **cls.ray_fields(opts), mask_ert=opts.cull_ert, mask_importance=opts.cull_importance
        )

    def defines(self) -> dict[str, object]:
        return {
            **self.ray_defines(),
            "SLICING": True,
            "MASK": True,
            "MASK_ERT": self.mask_ert,
            "MASK_IMPORTANCE": self.mask_importance,
        }


@dataclass(frozen=True)
class LayerVariant(RayVariant):
    """empty.frag: the layered empty-space pass. It reads only the field and the importance
    (no LIC), so one variant serves every integrator and noise."""

    FRAGMENT: ClassVar[str] = "empty.frag"
    SAMPLERS: ClassVar[tuple[str, ...]] = RAY_SAMPLERS

    @classmethod
    def of(cls, opts: RenderOptions) -> LayerVariant:
        return cls(**cls.ray_fields(opts))

    def defines(self) -> dict[str, object]:
        return self.ray_defines()


@dataclass(frozen=True)
class EncodeVariant(Variant):
    """encode.comp: the field texture's texels from the float32 vectors of a slab of layers,
    four nodes per invocation."""

    FRAGMENT: ClassVar[str] = "encode.comp"
    SAMPLERS: ClassVar[tuple[str, ...]] = ()
    COMPUTE: ClassVar[bool] = True
    #: work group size (x, y, z)
    GROUP: ClassVar[tuple[int, int, int]] = (64, 1, 1)
    texture_format: str

    def defines(self) -> dict[str, object]:
        return {
            "FIELD_RGBA16F": self.texture_format == "rgba16f",
            "FIELD_RGBA8": self.texture_format == "rgba8",
        }


#: The image format each source of brick ranges is read through (GL enums): the field texture's
#: raw bits (GL_RG32UI, GL_R32UI, GL_RGBA32F) or an importance volume (GL_R32F).
BRICK_SOURCE_FORMATS = {"rgba16f": 0x823C, "rgba8": 0x8236, "rgba32f": 0x8814, "r32f": 0x822E}


@dataclass(frozen=True)
class BrickRangeVariant(Variant):
    """bricks.comp: the range of the importance over each brick's nodes, one axis per run:
    x from the texture (``source``: the field texture's format, whose speed channel is read,
    or "r32f" for an importance volume), then y and z (``source=None``) from the buffer the
    previous run wrote."""

    FRAGMENT: ClassVar[str] = "bricks.comp"
    SAMPLERS: ClassVar[tuple[str, ...]] = ()
    COMPUTE: ClassVar[bool] = True
    GROUP: ClassVar[tuple[int, int, int]] = (8, 8, 1)
    source: str | None

    def defines(self) -> dict[str, object]:
        return {
            **{f"SOURCE_{name.upper()}": self.source == name for name in BRICK_SOURCE_FORMATS},
            "BRICK_CELLS": BRICK_CELLS,
        }


# -- compiled programs -----------------------------------------------------------------------
class Program:
    """A compiled variant: its GL program, its vertex array (empty for the shaders that draw
    one fullscreen triangle from ``gl_VertexID``; none for a compute shader; for a
    ``POLYGONS`` variant, made per vertex buffer by :meth:`polygons`) and its texture units."""

    def __init__(self, ctx: moderngl.Context, gl, variant: Variant) -> None:
        self.ctx = ctx
        self.gl = gl
        self.variant = variant
        self.units = variant.units(active=gl)
        self.declared = declared_uniforms(
            variant.FRAGMENT, None if variant.COMPUTE else variant.VERTEX
        )
        self._set: set[str] = set()  # for the STRICT check that every active uniform is set
        for name, unit in self.units.items():
            self.set(name, unit)
        for binding, name in enumerate(BLOCKS):
            if name in gl:
                gl[name].binding = binding
        self.vao = None if variant.COMPUTE or variant.POLYGONS else ctx.vertex_array(gl, [])
        self._buffer = None  # the vertex buffer self.vao reads (POLYGONS)

    def set(self, name: str, value) -> None:
        """Set a uniform if this variant uses it (the compiler drops unused ones). An array
        (a list) is cut to the elements the variant uses: a compiler that sees only the first
        entries indexed reports a shorter array."""
        if STRICT and name not in self.declared:
            raise KeyError(
                f"{self.variant.FRAGMENT} declares no uniform {name!r} in any variant: a typo, or "
                f"a uniform set by the bind function of another program's concern"
            )
        if name in self.gl:
            uniform = self.gl[name]
            if isinstance(value, list):
                value = value[: uniform.array_length]
                uniform.value = value if uniform.array_length > 1 else value[0]
            else:
                uniform.value = value
            self._set.add(name)

    def texture(self, name: str, texture) -> None:
        """Bind ``texture`` to the unit of sampler ``name`` (nothing where this variant does
        not sample it)."""
        unit = self.units.get(name)
        if unit is None:
            if name not in self.variant.SAMPLERS:
                raise KeyError(f"{self.variant.FRAGMENT} has no sampler {name!r}")
            return
        texture.use(unit)

    def block(self, name: str, buffer) -> None:
        """Bind ``buffer`` to the uniform block ``name`` (binding point: its index in
        ``BLOCKS``)."""
        buffer.bind_to_uniform_block(BLOCKS.index(name))

    def _check_set(self) -> None:
        if STRICT:  # every uniform the variant uses must have been given a value
            unset = [
                name
                for name in self.gl
                if isinstance(self.gl[name], moderngl.Uniform) and name not in self._set
            ]
            if unset:
                raise KeyError(f"{self.variant.FRAGMENT}: uniforms used but never set: {unset}")

    def draw(self) -> None:
        """Draw the fullscreen triangle (into the bound framebuffer's scissor box)."""
        self._check_set()
        self.vao.render(moderngl.TRIANGLES, vertices=3)

    def polygons(self, buffer, first: int, count: int) -> None:
        """Draw ``count`` vertices from ``first`` of ``buffer`` (2 floats each: NDC x, y) as
        triangles: a ``POLYGONS`` variant's proxy geometry. The vertex array is remade only
        when the buffer changes."""
        self._check_set()
        if buffer is not self._buffer:
            if self.vao is not None:
                self.vao.release()
            self.vao = self.ctx.vertex_array(self.gl, [(buffer, "2f", "a_ndc")])
            self._buffer = buffer
        self.vao.render(moderngl.TRIANGLES, vertices=count, first=first)

    def run(self, size: tuple[int, int, int]) -> None:
        """Run a compute shader over ``size`` invocations (x, y, z), in work groups of the
        variant's ``GROUP``, and make its writes visible to what runs next."""
        self._check_set()
        groups = [-(-n // g) for n, g in zip(size, self.variant.GROUP, strict=True)]
        self.gl.run(*groups)
        self.ctx.memory_barrier()

    def release(self) -> None:
        if self.vao is not None:
            self.vao.release()
        self.gl.release()


class ProgramCache:
    """Compiled programs keyed by variant; each distinct variant compiles once."""

    VERTEX = VERTEX

    def __init__(self, ctx: moderngl.Context) -> None:
        self._ctx = ctx
        self._programs: dict[Variant, Program] = {}
        self.compiles = 0
        self.compile_ms = 0.0  # time spent compiling, all programs together

    def get(self, variant: Variant) -> Program:
        program = self._programs.get(variant)
        if program is None:
            start = time.perf_counter()
            if variant.COMPUTE:
                gl = self.compile_compute(variant.FRAGMENT, variant.defines())
            else:
                gl = self.compile(variant.FRAGMENT, variant.defines(), vertex=variant.VERTEX)
            program = Program(self._ctx, gl, variant)
            self.compile_ms += (time.perf_counter() - start) * 1e3
            self._programs[variant] = program
        return program

    def compile(
        self, fragment: str, defines: dict[str, object], *, vertex: str = VERTEX
    ) -> moderngl.Program:
        """Compile ``vertex`` + ``fragment`` with ``defines``; a failure raises
        :class:`ShaderCompileError` carrying the defines and the numbered source."""
        vs = preprocess(vertex, defines)
        fs = preprocess(fragment, defines)
        try:
            program = self._ctx.program(vertex_shader=vs, fragment_shader=fs)
        except Exception as exc:
            raise ShaderCompileError(
                f"compiling {vertex} + {fragment} with defines {dict(defines)} failed:\n"
                f"{exc}\n--- {fragment} ---\n{numbered(fs)}"
            ) from exc
        self.compiles += 1
        return program

    def compile_compute(self, compute: str, defines: dict[str, object]):
        """Compile the compute shader ``compute`` with ``defines`` (errors as :meth:`compile`)."""
        source = preprocess(compute, defines)
        try:
            program = self._ctx.compute_shader(source)
        except Exception as exc:
            raise ShaderCompileError(
                f"compiling {compute} with defines {dict(defines)} failed:\n{exc}\n"
                f"--- {compute} ---\n{numbered(source)}"
            ) from exc
        self.compiles += 1
        return program

    def release(self) -> None:
        for program in self._programs.values():
            program.release()
        self._programs.clear()
