"""Reading and writing a clfx.toml: :func:`read_config_text`, the one reader of a config's text (its tables
checked for shape), and :func:`config_tables` / :func:`config_toml`, the one writer."""
from __future__ import annotations

from pathlib import Path

import tomli_w

from clfx.config.fields import Validated, toml_loads
from clfx.config.options import CLUSTER_OPTIONS, DEPRECATED_IO, IO_OPTIONS, TABLES, ClusterOptions, IoOptions
from clfx.errors import SettingsError, shown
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
