"""EffectsPass (the built-in effects, one fused kernel) and custom effect kernels written by users.

Built-ins: see clfx/kernels/effects.cl for the order and every formula. Custom effects: an OpenCL C file (or
string) that defines ``float4 NAME(const clfx_fx* fx, float4 color, <params>)`` (helpers in
clfx/kernels/clfx_effect.h) and declares its parameters in comment lines::

    // clfx-effect: swirl                      (the function's name; default: the file's stem)
    // param: strength float 0.5 [0, 4]        (name, type, default, optional [lo, hi])
    // param: centre float2 0.5,0.5
    // param: steps int 8 [1, 64]

Types: float, int, float2, float4. clfx generates the kernel around the function, builds it with the same
headers, checks every value given for a parameter (name, type, range) and schedules the effect as a graph
pass; build errors name the user's file and line.
"""
from __future__ import annotations

import difflib
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from clfx.errors import SettingsError
from clfx.graph import F2, F4, F32, FRAME, I32, U32, Buf, Out, Pass, Read, Resource, Step, Struct
from clfx.plan import PassContext
from clfx.settings import EffectsPlacement, GraphicsSettings

_EFFECTS_DTYPE = np.dtype([(n, np.float32) for n in (
    "shake", "wave", "heat", "vhs", "glitch", "chroma", "radial", "sharpen", "hue", "saturation", "grade_strength",
    "invert", "scanlines", "vignette", "vignette_radius", "vignette_soft", "grain", "letterbox")]
    + [(n, np.int32) for n in ("mirror", "kaleido", "pixelate", "grade", "posterize")])


def effects_struct(settings: GraphicsSettings) -> np.ndarray:
    """The kernel's ``clfx_effects`` argument (a packed struct of 18 floats and 5 ints)."""
    e = settings.effects
    a = np.zeros((), _EFFECTS_DTYPE)
    for key, val in dict(shake=e.screen_shake, wave=e.wave_distortion, heat=e.heat_distortion, vhs=e.vhs_distortion,
                         glitch=e.glitch_intensity, chroma=e.chromatic_aberration, radial=e.radial_blur,
                         sharpen=e.sharpen, hue=e.hue_rotation, saturation=e.saturation,
                         grade_strength=e.color_grade_strength, invert=e.invert, scanlines=e.crt_scanlines,
                         vignette=e.vignette_intensity, vignette_radius=e.vignette_radius,
                         vignette_soft=e.vignette_smoothness, grain=e.film_grain, letterbox=e.letterbox,
                         mirror=e.mirror_mode.kernel_id, kaleido=e.kaleidoscope_segments, pixelate=e.pixelate,
                         grade=e.color_grade_mode.kernel_id, posterize=e.color_posterize).items():
        a[key] = val
    return a


def effects_target(settings: GraphicsSettings) -> str:
    """The image the effects work on: ``output`` (display) or ``scene_color`` (HDR)."""
    return "scene_color" if settings.effects.placement is EffectsPlacement.Hdr else "output"


class _ImageEffectPass(Pass):
    """An effect that rewrites ``image`` (a new version of it) and clamps to [0, 1] when it is a display image.

    ``display`` defaults to "``image`` is not ``scene_color``" (the HDR image); configure_render_graph says it
    explicitly. Every such kernel starts with (src, dst, w, h) and ends its common part with (fps, frame, seed).
    """

    def __init__(self, settings: GraphicsSettings, image: str | None, dtype: str, name: str | None,
                 display: bool | None) -> None:
        super().__init__(name)
        self.settings = settings
        self.image = image or effects_target(settings)
        self.display = self.image != "scene_color" if display is None else display
        self.reads = (Read(self.image, channels=(4,)),)
        self.writes = (Resource(self.image, 4, dtype),)

    def _common(self, ctx: PassContext) -> tuple[tuple[int, int], tuple[str, ...], dict]:
        """The launch size, build options (storage, DISPLAY) and the leading src, dst, w, h arguments."""
        src, dst = ctx.desc(self.image), ctx.output_desc(self.image)
        opts = src.build_defines("SRC") + dst.build_defines("DST") + (f"-DDISPLAY={int(self.display)}",)
        args = {"src": Buf(self.image), "dst": Out(self.image), "w": I32(src.width), "h": I32(src.height)}
        return (src.width, src.height), opts, args

    def _time_args(self) -> dict:
        return {"fps": F32(self.settings.effects.fps), "frame": FRAME, "seed": U32(self.settings.noise_seed)}


class EffectsPass(_ImageEffectPass):
    """The built-in effects on ``image`` (default: by ``effects.placement``), writing a new version of it.

    An exact identity with every effect off, and culled then. On a display image every result is clamped
    to [0, 1]; on HDR values nothing is clamped. Time-dependent effects use frame / ``effects.fps``.
    """

    def __init__(self, settings: GraphicsSettings, image: str | None = None, dtype: str = "float32",
                 name: str | None = None, display: bool | None = None) -> None:
        super().__init__(settings, image, dtype, name, display)

    @property
    def enabled(self) -> bool:
        return self.settings.effects.any_builtin

    def steps(self, ctx: PassContext) -> list[Step]:
        size, opts, args = self._common(ctx)
        args.update({"e": Struct("clfx_effects", effects_struct(self.settings)), **self._time_args()})
        return [Step("effects_apply", size, args, kernel_file="effects.cl", options=opts)]


# ---------------------------------------------------------------------------------------------------
# custom effects
# ---------------------------------------------------------------------------------------------------
_TYPES = {"float": 1, "int": 1, "float2": 2, "float4": 4}
_PARAM_RE = re.compile(r"^\s*//\s*param:\s*(\w+)\s+(float2|float4|float|int)\s+([^\[\s]+)\s*(?:\[([^\]]*)\])?\s*$")
_NAME_RE = re.compile(r"^\s*//\s*clfx-effect:\s*(\w+)\s*$")


@dataclass(frozen=True)
class EffectParam:
    """One parameter of a custom effect: name, OpenCL type, default and optional range (per component)."""

    name: str
    type: str
    default: tuple[float, ...]
    lo: float | None = None
    hi: float | None = None

    def check(self, value: Any, effect: str) -> tuple[float, ...]:
        """``value`` as a tuple of the type's length, or a SettingsError saying what is wrong."""
        n = _TYPES[self.type]
        label = f"custom effect {effect}: parameter {self.name} ({self.type})"
        if isinstance(value, str):
            value = [v for v in value.replace(",", " ").split()]
        vals = list(value) if isinstance(value, (list, tuple)) else [value]
        try:
            nums = [float(v) for v in vals]
        except (TypeError, ValueError):
            raise SettingsError(f"{label} needs {n} number(s); got {value!r}") from None
        if len(nums) != n or isinstance(value, bool):
            raise SettingsError(f"{label} needs {n} number(s); got {value!r}")
        if self.type == "int" and nums[0] != int(nums[0]):
            raise SettingsError(f"{label} must be a whole number; got {value!r}")
        if not all(np.isfinite(nums)):
            raise SettingsError(f"{label} must be finite; got {value!r}")
        for v in nums:
            if (self.lo is not None and v < self.lo) or (self.hi is not None and v > self.hi):
                raise SettingsError(f"{label} = {value!r} is outside its range [{self.lo}, {self.hi}]")
        return tuple(nums)

    def kernel_arg(self, vals: tuple[float, ...]):
        if self.type == "int":
            return I32(int(vals[0]))
        if self.type == "float":
            return F32(vals[0])
        return F2(*vals) if self.type == "float2" else F4(*vals)


def parse_params(source: str, where: str) -> tuple[str | None, list[EffectParam]]:
    """The ``// clfx-effect:`` name and ``// param:`` declarations of a custom effect's source."""
    name, params = None, []
    for lineno, line in enumerate(source.splitlines(), 1):
        m = _NAME_RE.match(line)
        if m:
            name = m.group(1)
            continue
        if re.match(r"^\s*//\s*param:", line):
            m = _PARAM_RE.match(line)
            if not m:
                raise SettingsError(f"{where}:{lineno}: cannot read the parameter declaration {line.strip()!r}; "
                                    f"write '// param: NAME float|int|float2|float4 DEFAULT [LO, HI]'")
            pname, ptype, default, rng = m.groups()
            lo = hi = None
            if rng:
                try:
                    lo, hi = (float(v) for v in rng.split(","))
                except ValueError:
                    raise SettingsError(f"{where}:{lineno}: range must be [LO, HI]; got [{rng}]") from None
            p = EffectParam(pname, ptype, (), lo, hi)
            try:
                p = EffectParam(pname, ptype, p.check(default, name or Path(where).stem), lo, hi)
            except SettingsError as exc:
                raise SettingsError(f"{where}:{lineno}: default value: {exc}") from None
            if any(q.name == pname for q in params):
                raise SettingsError(f"{where}:{lineno}: parameter {pname} is declared twice")
            params.append(p)
    return name, params


class CustomEffect:
    """A user's effect function with its parameter declarations and the values chosen for them."""

    def __init__(self, path: str | Path | None = None, *, source: str | None = None, name: str | None = None,
                 params: dict[str, Any] | None = None) -> None:
        if (path is None) == (source is None):
            raise SettingsError("a custom effect needs a path or a source string (one of them)")
        if path is not None:
            try:
                source = Path(path).read_text()
            except OSError as exc:
                raise SettingsError(f"cannot read custom effect {path}: {exc}") from exc
            self.filename = str(path)
        else:
            self.filename = f"<custom effect {name or 'effect'}>"
        self.source = source
        declared, self.params = parse_params(source, self.filename)
        self.name = name or declared or (Path(path).stem if path is not None else None)
        if not self.name or not re.fullmatch(r"[A-Za-z_]\w*", self.name):
            raise SettingsError(f"{self.filename}: the effect needs a function name (a '// clfx-effect: NAME' line "
                                f"or name=); got {self.name!r}")
        if not re.search(rf"\b{self.name}\s*\(", source):
            raise SettingsError(f"{self.filename}: no function {self.name}(...) in the source; a custom effect "
                                f"defines float4 {self.name}(const clfx_fx* fx, float4 color, ...)")
        self.values = {p.name: p.default for p in self.params}
        for key, val in (params or {}).items():
            self.set(key, val)

    @classmethod
    def from_spec(cls, spec: dict) -> "CustomEffect":
        """From a ``effects.custom`` entry: {path | source, name?, params?}."""
        return cls(spec.get("path"), source=spec.get("source"), name=spec.get("name"), params=spec.get("params"))

    def set(self, key: str, value: Any) -> None:
        byname = {p.name: p for p in self.params}
        if key not in byname:
            close = difflib.get_close_matches(key, byname, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            have = ", ".join(f"{p.name} ({p.type})" for p in self.params) or "none"
            raise SettingsError(f"custom effect {self.name} has no parameter {key!r}{hint}; parameters: {have}")
        self.values[key] = byname[key].check(value, self.name)

    def kernel_source(self) -> str:
        decls = "".join(f", {p.type} {p.name}" for p in self.params)
        call = "".join(f", {p.name}" for p in self.params)
        return (f'#include "clfx_effect.h"\n#line 1 "{self.filename}"\n{self.source}\n'
                f'#line 1 "<clfx wrapper of {self.filename}>"\n'
                f"__kernel void clfx_custom_effect(__global const uchar* restrict src, __global uchar* restrict dst,\n"
                f"    int w, int h, float fps, uint frame, uint seed{decls})\n{{\n"
                f"    int x = get_global_id(0), y = get_global_id(1);\n"
                f"    if (x >= w || y >= h) return;\n"
                f"    clfx_fx fx;\n"
                f"    fx.src = src; fx.width = w; fx.height = h; fx.x = x; fx.y = y;\n"
                f"    fx.time = (float)frame / fps; fx.frame = frame; fx.seed = seed;\n"
                f"    float4 r = {self.name}(&fx, clfx_fx_pixel(&fx, x, y){call});\n"
                f"#if DISPLAY\n    r.xyz = clamp(r.xyz, 0.0f, 1.0f);\n#endif\n"
                f"    clfx_store(dst, y * w + x, r, DST_CH, DST_HALF);\n}}\n")


class CustomEffectPass(_ImageEffectPass):
    """One custom effect on ``image`` (a new version of it); results are clamped to [0, 1] on the display image."""

    def __init__(self, effect: CustomEffect, settings: GraphicsSettings, image: str | None = None,
                 dtype: str = "float32", name: str | None = None, display: bool | None = None) -> None:
        super().__init__(settings, image, dtype, name or f"CustomEffect:{effect.name}", display)
        self.effect = effect

    def steps(self, ctx: PassContext) -> list[Step]:
        size, opts, args = self._common(ctx)
        args.update(self._time_args())
        args.update({p.name: p.kernel_arg(self.effect.values[p.name]) for p in self.effect.params})
        return [Step("clfx_custom_effect", size, args, source=self.effect.kernel_source(),
                     source_name=self.effect.filename, options=opts)]
