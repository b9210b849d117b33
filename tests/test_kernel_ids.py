"""The enum members that reach kernels as numbers (settings._KernelEnum.kernel_id: their position) against the
kernel side's own numbers: the #defines of clfx_color.h, and the commented cases of effects.cl. Reordering an
enum, or a define, fails here instead of silently picking another tonemapper."""
from __future__ import annotations

import re

from clfx.device.runtime import KERNEL_DIR
from clfx.settings import AgxLook, ColorGradeMode, MirrorMode, TonemapAlgorithm


def _snake(name: str) -> str:
    return re.sub(r"(?<=[a-z0-9])(?=[A-Z][a-z])", "_", name).upper()  # AcesFitted -> ACES_FITTED, AgX -> AGX


def _defines(prefix: str) -> dict[str, int]:
    text = (KERNEL_DIR / "clfx_color.h").read_text()
    return {m.group(1): int(m.group(2)) for m in re.finditer(rf"#define {prefix}(\w+) (\d+)\b", text)}


def test_tonemap_and_agx_look_ids_are_the_header_defines():
    for enum_cls, prefix in ((TonemapAlgorithm, "CLFX_TM_"), (AgxLook, "CLFX_AGX_LOOK_")):
        defines = _defines(prefix)
        assert set(defines) == {_snake(m.name) for m in enum_cls}, (enum_cls, defines)
        for m in enum_cls:
            assert defines[_snake(m.name)] == m.kernel_id, (m, defines)


def test_colour_grade_ids_are_the_kernel_cases():
    text = (KERNEL_DIR / "effects.cl").read_text()
    cases = {m.group(2): int(m.group(1)) for m in re.finditer(r"case (\d+): /\* (\w+)", text)}
    for m in ColorGradeMode:
        if m.name != "NONE":
            assert cases[m.value] == m.kernel_id, (m, cases)
    assert ColorGradeMode.NONE.kernel_id == 0  # effects.cl grades only when grade > 0


def test_mirror_ids_are_what_effects_cl_tests():
    text = (KERNEL_DIR / "effects.cl").read_text()
    # 1: mirror x, 2: mirror y, 3: both (effects.cl tests e.mirror == 1 || 3 for x, == 2 || 3 for y)
    assert "e.mirror == 1 || e.mirror == 3" in text and "e.mirror == 2 || e.mirror == 3" in text
    assert [m.kernel_id for m in MirrorMode] == list(range(len(MirrorMode)))
    assert MirrorMode.NONE.kernel_id == 0 and MirrorMode.Horizontal.kernel_id == 1
