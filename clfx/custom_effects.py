"""Custom effect sources: the parameters a custom effect kernel declares in its comment lines, the values
given for them (checked by name, type and range), and the kernel clfx generates around the user's function.
Pure Python (no OpenCL): the configuration checks ``--effect-param`` values with it before any device opens;
:class:`clfx.passes.effects.CustomEffectPass` schedules the kernel. The declaration syntax::

    // clfx-effect: swirl                      (the function's name; default: the file's stem)
    // param: strength float 0.5 [0, 4]        (name, type, default, optional [lo, hi])
"""
from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from clfx.errors import SettingsError
from clfx.files import read_input_text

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
        if not all(math.isfinite(v) for v in nums):
            raise SettingsError(f"{label} must be finite; got {value!r}")
        for v in nums:
            if (self.lo is not None and v < self.lo) or (self.hi is not None and v > self.hi):
                raise SettingsError(f"{label} = {value!r} is outside its range [{self.lo}, {self.hi}]")
        return tuple(nums)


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
            source = read_input_text(path, "custom effect", 4 << 20, error=SettingsError)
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
