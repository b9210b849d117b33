"""Reading and writing a clfx.toml: :func:`read_config_text`, the one reader of a config's text (its tables
checked for shape), :func:`config_tables` / :func:`config_toml`, the one writer, and :func:`merge_graphics`, which
writes [graphics] into an existing file keeping its comments and other tables (the tune page's Save)."""
from __future__ import annotations

from pathlib import Path

import tomli_w

from clfx.config.fields import Validated, toml_loads
from clfx.config.options import CLUSTER_OPTIONS, DEPRECATED_IO, IO_OPTIONS, TABLES, ClusterOptions, IoOptions
from clfx.errors import SettingsError, one_line, shown
from clfx.files import read_input_text


def read_config_text(text: str, source: str) -> dict:
    """The tables of a config's TOML text, checked for shape: only [graphics], [io] and [cluster], known [io]
    and [cluster] keys. The one reader of a clfx.toml (files, the tune page, GraphicsSettings.from_toml)."""
    doc = toml_loads(text, f"config {source}")
    for table in TABLES:
        if table in doc and not isinstance(doc[table], dict):
            raise SettingsError(f"config {source}: [{table}] must be a table; got {type(doc[table]).__name__}")
    unknown = set(doc) - set(TABLES)
    if unknown:
        raise SettingsError(f"config {source}: unknown tables {sorted(unknown)}; use [graphics], [io] and [cluster]")
    for table, known in (("io", IO_OPTIONS + tuple(DEPRECATED_IO)), ("cluster", CLUSTER_OPTIONS)):
        bad = set(doc.get(table, {})) - set(known)
        if bad:
            raise SettingsError(f"config {source}: unknown [{table}] options {sorted(bad)}; known: "
                                f"{', '.join(known[:len(IO_OPTIONS)] if table == 'io' else known)}")
    return doc


#: the largest configuration file read (a clfx.toml is a few KiB)
MAX_CONFIG_BYTES = 4 << 20


def read_config_file(path: Path) -> dict:
    text = read_input_text(path, "config file", MAX_CONFIG_BYTES, error=SettingsError)
    return read_config_text(text, shown(path))


def config_tables(settings: Validated, io: IoOptions | None = None, cluster: ClusterOptions | None = None,
                  only_changes: bool = False) -> dict:
    """The tables of a clfx.toml holding these values (every value, or only those that differ from the
    defaults); the one writer of a config (``clfx config --dump``, the tune page's Save, ``GraphicsSettings``)."""
    pairs = [("graphics", settings, type(settings))] + [(t, v, type(v)) for t, v in (("io", io), ("cluster", cluster))
                                                           if v is not None]
    out = {}
    for table, value, kind in pairs:
        d = value.to_dict()
        out[table] = _nested_diff(d, kind().to_dict()) if only_changes else d
    return out


def config_toml(settings: Validated, io: IoOptions | None = None, cluster: ClusterOptions | None = None,
                only_changes: bool = False) -> str:
    return tomli_w.dumps(config_tables(settings, io, cluster, only_changes))


def _nested_diff(a: dict, b: dict) -> dict:
    """The entries of ``a`` that differ from ``b`` (nested tables compared key by key)."""
    out = {}
    for k, v in a.items():
        if isinstance(v, dict) and isinstance(b.get(k), dict):
            d = _nested_diff(v, b[k])
            if d:
                out[k] = d
        elif b.get(k) != v:
            out[k] = v
    return out


def settings_toml(s: Validated, everything: bool = False) -> str:
    """``clfx.toml`` text of ``s``: only what differs from the defaults, or every setting."""
    return s.to_toml(only_changes=not everything)


def merge_graphics(old_text: str, s: Validated, everything: bool = False) -> str:
    """``old_text`` (a clfx.toml, possibly empty) with its ``[graphics]`` table replaced by ``s`` (only what
    differs from the defaults, or ``everything``), keeping every other table, every comment and the layout
    (tomlkit). Keys of [graphics] that are now at their defaults are removed; a comment on a kept key stays."""
    import tomlkit  # (clfx[tune]'s: only saving from the tune page merges into an existing file)

    try:
        doc = tomlkit.parse(old_text)
    except Exception as exc:  # noqa: BLE001 - tomlkit's parse errors have no common base class
        raise SettingsError(f"the save file is not valid TOML ({one_line(exc)}); not overwritten") from None
    new = config_tables(s, only_changes=not everything)["graphics"]
    if "graphics" not in doc:
        if new:
            doc["graphics"] = tomlkit.table()
        else:
            return tomlkit.dumps(doc)
    _merge_table(doc["graphics"], new)
    return tomlkit.dumps(doc)


def _merge_table(table, new: dict) -> None:
    import tomlkit  # (clfx[tune]'s: only saving from the tune page merges into an existing file)

    for key in [k for k in table.keys() if k not in new]:
        del table[key]
    for key, value in new.items():
        if isinstance(value, dict):
            if key not in table or not isinstance(table[key], dict):
                table[key] = tomlkit.table()
            _merge_table(table[key], value)
        elif key not in table or table[key] != value:
            table[key] = value
