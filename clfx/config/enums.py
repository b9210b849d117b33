"""The choices of clfx's settings that kernels and the command line share: each an enum whose values are
what a config file and a flag say (and, for the kernel enums, the id the kernel's header defines)."""
from __future__ import annotations

import enum


class _KernelEnum(enum.Enum):
    """An enum whose members are passed to kernels as their position (see the CLFX_* ids in the headers)."""

    @property
    def kernel_id(self) -> int:
        return list(type(self)).index(self)


class TonemapAlgorithm(_KernelEnum):
    """Tonemapping curve of PostProcessPass (see clfx/kernels/clfx_color.h for the formulas)."""

    NONE = "None"
    Reinhard = "Reinhard"
    ReinhardExtended = "ReinhardExtended"
    Aces = "Aces"
    AcesFitted = "AcesFitted"
    Uncharted2 = "Uncharted2"
    AgX = "AgX"
    Neutral = "Neutral"
    Lut = "Lut"  # a LUT file (color_grading.lut_file) read through OpenColorIO


class AgxLook(_KernelEnum):
    """Optional AgX look: Punchy is Blender 5.0's "AgX - Punchy" (its curve in AgX Log space, from Blender's
    config); Golden is the minimal-AgX look (slope (1, 0.9, 0.5), power 0.8, saturation 0.8; Blender has none)."""

    NONE = "None"
    Golden = "Golden"
    Punchy = "Punchy"


class SsaoMethod(_KernelEnum):
    """How SsaoPass estimates ambient occlusion: GTAO (Jimenez et al. 2016, horizon search with the cosine-
    weighted analytic integral), its visibility-bitmask form (Therrien et al. 2023: occluders of a finite
    thickness, ssao_thickness) or the original design's normal-oriented hemisphere samples."""

    Gtao = "gtao"
    Hemisphere = "hemisphere"
    Bitmask = "bitmask"


class SsgiMethod(_KernelEnum):
    """How SsgiPass gathers indirect light: cosine-weighted rays marched through the depth buffer, or slices with
    a visibility bitmask (Therrien et al. 2023: each sample lights the sectors it is the first to occlude)."""

    Rays = "rays"
    Bitmask = "bitmask"


class DofQuality(enum.Enum):
    """Depth-of-field gather taps (half resolution; and the full-resolution gather of nearly-in-focus pixels):
    Low 16 (8), Medium 32 (24), High 48 (24)."""

    Low = "Low"
    Medium = "Medium"
    High = "High"

    @property
    def taps(self) -> int:
        """Taps of the half-resolution gather."""
        return {"Low": 16, "Medium": 32, "High": 48}[self.value]

    @property
    def small_taps(self) -> int:
        """Taps of the composite's full-resolution gather of nearly-in-focus pixels (discs under 4 px)."""
        return {"Low": 8, "Medium": 24, "High": 24}[self.value]


class ColorGradeMode(_KernelEnum):
    """EffectsPass colour looks (matrices and maps in clfx/kernels/effects.cl)."""
    NONE = "None"
    Cyberpunk = "Cyberpunk"
    Sunset = "Sunset"
    Grayscale = "Grayscale"
    Sepia = "Sepia"
    Matrix = "Matrix"
    HotMetal = "HotMetal"


class MirrorMode(_KernelEnum):
    """EffectsPass mirror: the left half onto the right (Horizontal), the top onto the bottom (Vertical), or both."""
    NONE = "None"
    Horizontal = "Horizontal"
    Vertical = "Vertical"
    Both = "Both"


class EffectsPlacement(enum.Enum):
    """Where EffectsPass runs: on the display image after PostProcess, or on HDR scene colour before it."""
    Display = "display"
    Hdr = "hdr"
