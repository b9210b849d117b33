"""The configuration wing: the typed tables of a run and how they are merged.

* :mod:`clfx.config.fields` - the field machinery (``setting()``, kinds, :class:`Validated`, groups, safe TOML
  and scalar parsing); it imports only clfx.errors.
* :mod:`clfx.config.enums` - the settings' choices that kernels and flags share.
* :mod:`clfx.config.graphics` - :class:`GraphicsSettings` and its nested tables, the quality presets, the flag
  specs.
* :mod:`clfx.config.options` - the ``[io]`` and ``[cluster]`` tables (:class:`IoOptions`, :class:`ClusterOptions`).
* :mod:`clfx.config.toml` - reading and writing a clfx.toml.
* :mod:`clfx.config.layers` - the layers (defaults < user config < ./clfx.toml < environment < --config < flags)
  and :func:`load_config`.

``from clfx.config import load_config, IoOptions, ...`` and ``from clfx.settings import GraphicsSettings`` keep
working; the names below are the wing's public ones.
"""
from __future__ import annotations

from clfx.config.layers import Config, Flags, load_config, user_config_path
from clfx.config.options import (CLUSTER_OPTIONS, DEPRECATED_IO, IO_OPTIONS, OUTPUT_BITS, TABLES, ClusterOptions,
                                 IoOptions, parse_memory_size)
from clfx.config.toml import MAX_CONFIG_BYTES, config_tables, config_toml, read_config_text

__all__ = ["CLUSTER_OPTIONS", "DEPRECATED_IO", "IO_OPTIONS", "MAX_CONFIG_BYTES", "OUTPUT_BITS", "TABLES", "ClusterOptions", "Config",
           "Flags", "IoOptions", "config_tables", "config_toml", "load_config", "parse_memory_size",
           "read_config_text", "user_config_path"]
