"""What the tune page shows of the settings: the flat values, the schema its controls are generated from."""
from __future__ import annotations

import enum
import logging
from pathlib import Path
from typing import Any


from clfx.settings import (GROUPS, QUALITY_PRESETS, DepthOfField, Effects, GraphicsSettings, group_of, iter_fields, kind_of)

log = logging.getLogger(__name__)


STATIC = Path(__file__).resolve().parent.parent / "tune_static"
ASSETS = {"app.js": "text/javascript", "style.css": "text/css"}  # the only files served besides the page
VIEWS = ("output", "ssao", "ssgi", "ssr", "bloom", "coc", "depth", "normals")
MAX_MESSAGE = 64 * 1024  # a WebSocket message larger than this closes the socket

def _json_value(v: Any) -> Any:
    if isinstance(v, enum.Enum):
        return v.value
    if isinstance(v, tuple):
        return [_json_value(x) for x in v]
    return v


def flat_settings(s: GraphicsSettings) -> dict[str, Any]:
    """Every leaf setting by dotted name, as JSON values."""
    return {dotted: _json_value(getattr(owner, f.name)) for dotted, f, owner in iter_fields(s)}


def schema(s: GraphicsSettings, color_choices: dict[str, list[str]] | None = None) -> dict:
    """What the page builds its controls from: every setting (group, kind, range, unit, help, choices,
    default, value) and the presets."""
    defaults = flat_settings(GraphicsSettings())
    values = flat_settings(s)
    fields = []
    for dotted, f, _owner in iter_fields(s):
        kind = kind_of(f)
        m = f.metadata
        item = {"name": dotted, "group": group_of(dotted), "kind": kind, "doc": m.get("doc", ""),
                "unit": m.get("unit") or "", "lo": m.get("lo"), "hi": m.get("hi"), "default": defaults[dotted],
                "value": values[dotted], "readonly": bool(m.get("external"))}
        if kind == "enum":
            item["choices"] = [x.value for x in type(f.default)]
        leaf = dotted.rsplit(".", 1)[-1]
        if color_choices and leaf in color_choices:
            item["suggestions"] = color_choices[leaf]
        fields.append(item)
    return {"groups": [label for _p, label in GROUPS] + ["General"], "fields": fields,
            "presets": {"quality": list(QUALITY_PRESETS), "looks": list(Effects.LOOKS),
                        "dof": list(DepthOfField.PRESETS)},
            "views": list(VIEWS)}

def read_only_message(dotted: str) -> str:
    return (f"{dotted} names a file or code that clfx would open: the page cannot set it; set it in the config "
            f"file or on the command line and start clfx tune again")


def settings_from_toml(text: str) -> GraphicsSettings:
    """Settings from a config's text (its [graphics] table over the defaults); a SettingsError if it is bad."""
    return GraphicsSettings.from_toml(text, "the loaded text")
