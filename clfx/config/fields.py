"""The field machinery of clfx's typed tables (GraphicsSettings, [io], [cluster]): ``setting()`` fields with
their documentation, unit, range and kind in the metadata; :class:`Validated`, which checks every assignment;
the groups settings are shown in; safe TOML and scalar parsing. It imports only clfx.errors."""
from __future__ import annotations

import dataclasses
import difflib
import enum
import math
import sys
from dataclasses import field
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

from clfx.errors import SettingsError, did_you_mean


def _parse_enum(cls: type[enum.Enum], value: Any, name: str) -> enum.Enum:
    if isinstance(value, cls):
        return value
    if isinstance(value, str):
        for m in cls:
            if value.lower() in (m.value.lower(), m.name.lower()):
                return m
    if value is None and "NONE" in cls.__members__:
        return cls.NONE
    choices = ", ".join(m.value for m in cls)
    near = did_you_mean(value, [m.value for m in cls]) if isinstance(value, str) else ""
    raise SettingsError(f"{name} must be one of {choices}; got {value!r}{near}")


def _f(default: Any, doc: str, *, unit: str = "", lo: float | None = None, hi: float | None = None,
       kind: str = "", flag: str | None = None, external: bool = False, choices: tuple = (),
       check: Any = None) -> Any:
    """A settings field with its documentation and range in the metadata. ``external``: its value names a file
    or code that clfx opens or compiles (a LUT file, an OCIO config, custom kernels); what only the user's own
    config and command line may set, never a web page (clfx tune keeps them read-only). ``choices``: the values
    a ``choice`` field takes (text compared without case; numbers as they are). ``check(value, label)``: a
    ``checked`` field's own parser (a memory size), returning the value to keep or raising SettingsError."""
    meta = {"doc": doc, "unit": unit, "lo": lo, "hi": hi, "kind": kind, "flag": flag, "external": external,
            "choices": tuple(choices), "check": check}
    if isinstance(default, (list, tuple)):
        return field(default_factory=lambda d=tuple(default): d, metadata=meta)
    return field(default=default, metadata=meta)


def kind_of(f: dataclasses.Field) -> str:
    if f.metadata.get("kind"):
        return f.metadata["kind"]
    d = f.default
    if isinstance(d, bool):
        return "bool"
    if isinstance(d, int):
        return "int"
    if isinstance(d, float):
        return "float"
    if isinstance(d, enum.Enum):
        return "enum"
    return "any"


def _range_text(lo: float | None, hi: float | None) -> str:
    return f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"


def _custom_effects(value: Any, label: str) -> tuple:
    """A list of {path (or source + name), params} tables, checked for shape (the kernel checks the rest)."""
    if isinstance(value, dict):
        value = [value]
    if not isinstance(value, (list, tuple)):
        raise SettingsError(f"{label} must be a list of tables like {{path = 'fx.cl', params = {{...}}}}")
    out = []
    for i, item in enumerate(value):
        if not isinstance(item, dict):
            raise SettingsError(f"{label}[{i}] must be a table with a path; got {item!r}")
        unknown = set(item) - {"path", "source", "name", "params"}
        if unknown:
            raise SettingsError(f"{label}[{i}] has unknown keys {sorted(unknown)}; use path, source, name, params")
        if not (isinstance(item.get("path"), str) or isinstance(item.get("source"), str)):
            raise SettingsError(f"{label}[{i}] needs a path (an OpenCL C file) or a source string")
        params = item.get("params", {})
        if not isinstance(params, dict):
            raise SettingsError(f"{label}[{i}].params must be a table of name = value")
        out.append(dict(item, params=dict(params)))
    return tuple(out)


class _Validated:
    """Checks every assignment against the field's kind and range."""

    def __setattr__(self, name: str, value: Any) -> None:
        fields = {f.name: f for f in dataclasses.fields(self)}
        if name not in fields:
            close = difflib.get_close_matches(name, fields, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise SettingsError(f"{type(self).__name__} has no setting {name!r}{hint}")
        object.__setattr__(self, name, self._coerce(fields[name], value))

    #: how errors name a field: "GraphicsSettings.ssao_radius", or a config table's "[io] bits"
    _table = ""

    def _coerce(self, f: dataclasses.Field, value: Any) -> Any:
        kind = kind_of(f)
        label = f"[{self._table}] {f.name}" if self._table else f"{type(self).__name__}.{f.name}"
        if value is None and f.default is None and kind in ("choice", "strlist", "checked", "optint", "optstr",
                                                              "optfloat"):
            return None  # unset: the command's own default applies
        return _PARSERS.get(kind, _parse_number)(f, value, label, kind)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, _Validated):
                out[f.name] = v.to_dict()
            elif isinstance(v, enum.Enum):
                out[f.name] = v.value
            elif isinstance(v, tuple):
                out[f.name] = list(v)
            elif v is not None:
                out[f.name] = v
        return out

    def get_path(self, dotted: str) -> Any:
        """The value of ``"bloom_intensity"`` or ``"color_grading.exposure"`` (the reading twin of set_path)."""
        obj: Any = self
        for part in dotted.split("."):
            if not dataclasses.is_dataclass(obj) or part not in {f.name for f in dataclasses.fields(obj)}:
                raise SettingsError(f"{dotted!r}: no setting {part!r}")
            obj = getattr(obj, part)
        return obj

    def set_path(self, dotted: str, value: Any) -> None:
        """Set ``"bloom_intensity"`` or ``"color_grading.exposure"`` (used by ``--set key=value``)."""
        obj: Any = self
        parts = dotted.split(".")
        for part in parts[:-1]:
            sub = getattr(obj, part, None) if part in {f.name for f in dataclasses.fields(obj)} else None
            if not isinstance(sub, _Validated):
                raise SettingsError(f"{dotted!r}: {part!r} is not a settings group")
            obj = sub
        setattr(obj, parts[-1], value)

    def update(self, values: dict[str, Any]) -> None:
        """Set fields from a (nested) dict, as read from TOML; unknown keys are errors."""
        if not isinstance(values, dict):
            raise SettingsError(f"{type(self).__name__} settings must be a table; got {values!r}")
        for key, val in values.items():
            cur = getattr(self, key) if key in {f.name for f in dataclasses.fields(self)} else None
            if isinstance(cur, _Validated):
                cur.update(val)
            else:
                setattr(self, key, val)


# -- one parser per field kind: (field, value, label, kind) -> the value to keep, or a SettingsError ---------------
def _parse_choice(f: dataclasses.Field, value: Any, label: str, kind: str) -> Any:
    choices = f.metadata["choices"]
    for c in choices:
        if (isinstance(c, str) and isinstance(value, str) and value.strip().lower() == c.lower()) or (
                not isinstance(c, str) and not isinstance(value, bool) and value == c) or (
                not isinstance(c, str) and isinstance(value, str) and value.strip() == str(c)):
            return c  # (a number choice may come as its text: --bits 8)
    near = did_you_mean(value, [str(c) for c in choices]) if isinstance(value, str) else ""
    raise SettingsError(f"{label} must be one of {', '.join(map(str, choices))}; got {value!r}{near}")


def _parse_names(f: dataclasses.Field, value: Any, label: str, kind: str) -> tuple:
    """Texts kept whole (a Cryptomatte name may hold commas; clfx.cryptomatte splits them)."""
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, (list, tuple)) or not all(isinstance(v, str) for v in items):
        raise SettingsError(f"{label} must be a name or a list of names; got {value!r}")
    return tuple(v for v in items if v.strip())


def _parse_strlist(f: dataclasses.Field, value: Any, label: str, kind: str) -> tuple:
    items = value.split(",") if isinstance(value, str) else value
    if not isinstance(items, (list, tuple)) or not all(isinstance(v, str) for v in items):
        raise SettingsError(f"{label} must be a list of names (or one comma-separated text); got {value!r}")
    return tuple(v.strip() for v in items if v.strip())


def _parse_nested(f: dataclasses.Field, value: Any, label: str, kind: str) -> Any:
    if not isinstance(value, type(f.default_factory())):
        raise SettingsError(f"{label} must be a {type(f.default_factory()).__name__}")
    return value


def _parse_bool(f: dataclasses.Field, value: Any, label: str, kind: str) -> bool:
    if not isinstance(value, bool):
        raise SettingsError(f"{label} must be true or false; got {value!r}")
    return value


def _parse_color(f: dataclasses.Field, value: Any, label: str, kind: str) -> tuple:
    try:
        vals = tuple(float(v) for v in value)
    except (TypeError, ValueError, OverflowError):
        raise SettingsError(f"{label} must be 4 numbers (r, g, b, a); got {value!r}") from None
    if len(vals) != 4 or not all(0.0 <= v <= 1.0 for v in vals):
        raise SettingsError(f"{label} must be 4 numbers in [0, 1] (r, g, b, a); got {value!r}")
    return vals


def _parse_ids(f: dataclasses.Field, value: Any, label: str, kind: str) -> tuple:
    if isinstance(value, str):
        value = [v for v in value.replace(",", " ").split()]
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value]
    try:
        ids = tuple(int(v) for v in value)
    except (TypeError, ValueError, OverflowError):
        raise SettingsError(f"{label} must be a list of whole-number ids, e.g. 12,40; got {value!r}") from None
    if any(float(v) != int(v) for v in value if not isinstance(v, str)) or any(i < 0 for i in ids):
        raise SettingsError(f"{label} must be non-negative whole numbers; got {value!r}")
    return ids


def _parse_text(f: dataclasses.Field, value: Any, label: str, kind: str) -> str | None:
    if value is None and kind == "optstr":
        return None
    if not isinstance(value, str):
        raise SettingsError(f"{label} must be text; got {value!r}")
    value = value.strip()
    if not value and kind == "str":
        raise SettingsError(f"{label} must not be empty")
    return value or None


def _parse_number(f: dataclasses.Field, value: Any, label: str, kind: str) -> Any:
    """int, optint, float, optfloat (and a field of no other kind): a finite number within [lo, hi]."""
    if kind == "optfloat" and value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SettingsError(f"{label} must be a number; got {value!r}")
    lo, hi = f.metadata.get("lo"), f.metadata.get("hi")
    if isinstance(value, int) and abs(value) > 2**53:  # a 400-digit number: out of range, not an OverflowError
        raise SettingsError(f"{label} = {str(value)[:12]}... is outside its range {_range_text(lo, hi)}")
    if not math.isfinite(value):
        raise SettingsError(f"{label} must be a finite number; got {value!r}")
    if kind in ("int", "optint"):
        if float(value) != int(value):
            raise SettingsError(f"{label} must be a whole number; got {value!r}")
        value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise SettingsError(f"{label} must be finite; got {value!r}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise SettingsError(f"{label} = {value!r} is outside its range {_range_text(lo, hi)}")
    return value


_PARSERS = {"choice": _parse_choice, "names": _parse_names, "strlist": _parse_strlist,
            "checked": lambda f, value, label, kind: f.metadata["check"](value, label), "nested": _parse_nested,
            "bool": _parse_bool, "enum": lambda f, value, label, kind: _parse_enum(type(f.default), value, label),
            "color": _parse_color, "custom": lambda f, value, label, kind: _custom_effects(value, label),
            "ids": _parse_ids, "str": _parse_text, "optstr": _parse_text}


#: the groups settings are shown in (the tune page's panels, ``clfx process --help``'s sections), by name prefix
GROUPS = (("bloom", "Bloom"), ("ssao", "SSAO"), ("ssgi", "SSGI"), ("ssr", "SSR"), ("depth_of_field", "Depth of field"),
          ("motion_blur", "Motion blur"), ("lens", "Lens"), ("glare", "Glare"), ("color_grading", "Grading"),
          ("color_management", "Colour management"), ("effects", "Effects"), ("outline", "Outline"))


def group_of(dotted: str) -> str:
    """The group label of a dotted setting ("General" for those of no group)."""
    for prefix, label in GROUPS:
        if dotted == prefix or dotted.startswith(prefix + "_") or dotted.startswith(prefix + "."):
            return label
    return "General"


#: the deepest key path a configuration may name (``[a.b.c]`` is 3): clfx's tables are 3 deep; a 100,000-part
#: dotted header would take the TOML reader half a minute
MAX_KEY_PARTS = 16


def _key_parts(line: str) -> int:
    """How many dotted parts the table header or key of one TOML line names (quoted parts may over-count:
    harmless against a bound of 16)."""
    line = line.strip()
    if line.startswith("["):
        head = line.lstrip("[").split("]", 1)[0]
    elif "=" in line:
        head = line.split("=", 1)[0]
    else:
        return 1
    return head.count(".") + 1


def toml_loads(text: str, source: str) -> dict:
    """``tomllib.loads`` with every way a hostile text breaks it made one SettingsError naming ``source``: invalid
    TOML, nesting deeper than Python's stack (a 50,000-deep array), a number of a million digits, a key path of
    more than :data:`MAX_KEY_PARTS` parts."""
    deep = next((k for k, line in enumerate(text.splitlines()) if _key_parts(line) > MAX_KEY_PARTS), None)
    if deep is not None:
        raise SettingsError(f"{source}: line {deep + 1} names a key path of more than {MAX_KEY_PARTS} parts; clfx's "
                            f"tables are at most 3 deep")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(f"{source} is not valid TOML: {exc}") from None
    except RecursionError:
        raise SettingsError(f"{source} is nested too deeply to be a clfx setting") from None
    except ValueError as exc:  # a number too long to convert (Python's 4300-digit limit)
        raise SettingsError(f"{source}: {str(exc).split(':')[0]}") from None


def parse_scalar(raw: str, source: str = "a value") -> Any:
    """A value typed as text (``--set``, ``--effect-param``, ``CLFX_*``): a TOML scalar or array when it reads as
    one (``0.5``, ``true``, ``[1, 2]``, ``"x"``), else the text itself. A value that breaks the reader (nested
    too deeply, a number too long) is a SettingsError naming ``source``."""
    if "\n" in raw or "\r" in raw:
        return raw
    try:
        return toml_loads(f"v = {raw}", source)["v"]
    except SettingsError as exc:
        if "is not valid TOML" in str(exc):
            return raw
        raise


#: the public names of the machinery, for the other typed tables (clfx.config's [io] and [cluster])
Validated = _Validated
setting = _f


def walk_fields(obj: _Validated, prefix: str = ""):
    """(dotted name, field, owner) for every leaf setting of a typed table, nested tables walked, for docs and
    command-line flags."""
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, _Validated):
            yield from walk_fields(v, f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}", f, obj


def flags_of(obj: _Validated) -> list[tuple[str, str, Any]]:
    """(dotted field, command-line flag name, field) for every setting of ``obj``: the field's ``flag``, else its
    name without ``_enabled``, with dashes (``bloom_enabled`` -> ``bloom``, ``ssao_radius`` -> ``ssao-radius``)."""
    specs = []
    for dotted, f, _owner in walk_fields(obj):
        flag = f.metadata.get("flag")
        if flag is None:
            flag = f.name[: -len("_enabled")] if f.name.endswith("_enabled") else f.name
            flag = flag.replace("_", "-")
        specs.append((dotted, flag, f))
    return specs


def describe_fields(obj: _Validated) -> str:
    """A table of every setting of ``obj``: name, default, unit, range or choices, and meaning."""
    rows = []
    for name, f, owner in walk_fields(obj):
        d = getattr(owner, f.name)
        d = d.value if isinstance(d, enum.Enum) else d
        m = f.metadata
        rng = ""
        if m.get("lo") is not None or m.get("hi") is not None:
            rng = f"[{m.get('lo', '')}, {m.get('hi', '')}]"
        elif isinstance(f.default, enum.Enum):
            rng = "|".join(x.value for x in type(f.default))
        elif m.get("choices"):
            rng = "|".join(map(str, m["choices"]))
        rows.append(f"{name:40s} {str(d):24s} {m.get('unit', ''):18s} {rng:22s} {m.get('doc', '')}")
    return "\n".join(rows)
