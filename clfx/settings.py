"""``GraphicsSettings`` and its tables, presets and flag specs, at their documented import path: they live in the
configuration wing (:mod:`clfx.config.graphics`, the field machinery in :mod:`clfx.config.fields`)."""
from __future__ import annotations

# The settings live in the configuration wing (clfx/config/); this module keeps the documented import path.
from clfx.config.enums import (AgxLook, ColorGradeMode, DofQuality, EffectsPlacement, MirrorMode, SsaoMethod,
                               SsgiMethod, TonemapAlgorithm)
from clfx.config.fields import GROUPS, Validated, group_of, kind_of, parse_scalar, setting, tomllib, toml_loads
from clfx.config.graphics import (BUILTIN_EFFECTS, QUALITY_PRESETS, AutoExposure, ColorGrading, ColorManagement,
                                  DepthOfField, Effects, GraphicsSettings, Temporal, demo_showcase, describe,
                                  external_settings, flag_specs, iter_fields, set_quality_high, set_quality_low,
                                  set_quality_medium)

__all__ = ["AgxLook", "AutoExposure", "BUILTIN_EFFECTS", "ColorGradeMode", "ColorGrading", "ColorManagement",
           "DepthOfField", "DofQuality", "Effects", "EffectsPlacement", "GROUPS", "GraphicsSettings", "MirrorMode",
           "QUALITY_PRESETS", "SsaoMethod", "SsgiMethod", "Temporal", "TonemapAlgorithm", "Validated", "demo_showcase", "describe",
           "external_settings", "flag_specs", "group_of", "iter_fields", "kind_of", "parse_scalar",
           "set_quality_high", "set_quality_low", "set_quality_medium", "setting", "toml_loads", "tomllib"]
