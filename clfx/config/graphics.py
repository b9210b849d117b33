"""``GraphicsSettings``: every post-processing setting, validated, with presets and a TOML round trip.

Field names mirror the original design's ``world.resources.graphics`` (docs/design.md) (``bloom_enabled``, ``ssao_radius``,
``color_grading.tonemap_algorithm``, ``depth_of_field.focus_distance``...). Each field documents its
meaning, unit, default and range in its metadata (``clfx.settings.describe()`` prints them all) and is
checked on assignment: an unknown name, a wrong type or a value out of range raises
:class:`~clfx.errors.SettingsError` at once.

Passes that are not implemented yet read their fields without error; the graph culls them when disabled.
"""
from __future__ import annotations

import dataclasses
import functools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from clfx.config.enums import (AgxLook, ColorGradeMode, DofQuality, EffectsPlacement, MirrorMode, SsaoMethod,
                               SsgiMethod,
                               TonemapAlgorithm)
from clfx.config.fields import Validated, describe_fields, flags_of, setting, walk_fields
from clfx.config.glare import Glare
from clfx.config.lens import LensDistortion
from clfx.config.motion import MotionBlur
from clfx.config.toml import config_toml, read_config_text
from clfx.errors import SettingsError, shown
from clfx.files import read_input_text, write_file_atomically

_f = setting  # (a short name for the many fields below)
_Validated = Validated












@dataclass
class AutoExposure(_Validated):
    """Exposure that follows the shot (clfx.shot): metered from each frame's luminance histogram, adapting at
    a set speed, reset at scene cuts; applied by PostProcessPass before the tonemap, on top of
    color_grading.exposure. A run takes the per-frame exposure from a shot analysis (``clfx analyze``)."""

    enabled: bool = _f(False, "apply the shot analysis's exposure curve (needs shot_analysis)", flag="auto-exposure")
    shot_analysis: str | None = _f(None, "the shot analysis JSON (clfx analyze) whose exposure curve is applied",
                                   kind="optstr", flag="shot-analysis", external=True)
    low_percentile: float = _f(0.1, "metering ignores the darkest share of the pixels", lo=0, hi=1,
                               flag="ae-low-percentile")
    high_percentile: float = _f(0.9, "and the brightest above this share", lo=0, hi=1, flag="ae-high-percentile")
    compensation: float = _f(0.0, "EV added to the metered exposure", unit="EV", lo=-20, hi=20,
                             flag="ae-compensation")
    min_ev: float = _f(-10.0, "the lowest exposure", unit="EV", lo=-40, hi=40, flag="ae-min-ev")
    max_ev: float = _f(10.0, "the highest exposure", unit="EV", lo=-40, hi=40, flag="ae-max-ev")
    speed_up: float = _f(3.0, "how fast the exposure may rise", unit="EV/s", lo=1e-3, hi=1e3, flag="ae-speed-up")
    speed_down: float = _f(1.0, "how fast the exposure may fall", unit="EV/s", lo=1e-3, hi=1e3,
                           flag="ae-speed-down")
    look_ahead: int = _f(0, "frames of the shot ahead that the exposure's goal averages over", lo=0, hi=10000,
                         flag="ae-look-ahead")
    fps: float = _f(24.0, "frames per second of the shot (for the speeds)", lo=1e-3, hi=1e4, flag="ae-fps")
    cut_histogram: float = _f(0.2, "a cut where two frames' luminance histograms differ in shape by more (earth "
                              "mover's distance after aligning their brightness)", unit="EV", lo=0, hi=32,
                              flag="cut-histogram")
    cut_depth: float = _f(1.0, "a cut where the median depth changes by more stops (|log2 ratio|)", lo=0, hi=100,
                          flag="cut-depth")
    cut_camera: float = _f(1.0, "a cut where the camera moves farther", unit="scene units", lo=0, hi=1e9,
                           flag="cut-camera")

    def check(self) -> "AutoExposure":
        """The checks that span fields."""
        if not self.low_percentile < self.high_percentile:
            raise SettingsError(f"auto_exposure.low_percentile ({self.low_percentile}) must be below "
                                f"high_percentile ({self.high_percentile})")
        if self.min_ev > self.max_ev:
            raise SettingsError(f"auto_exposure.min_ev ({self.min_ev}) must not exceed max_ev ({self.max_ev})")
        return self


@dataclass
class Temporal(_Validated):
    """Temporal accumulation of SSAO and SSGI over a shot (clfx.temporal, temporal.cl): with it on, the noise of
    both turns per frame and each frame averages its raw result with the raw results of up to ``frames`` earlier
    frames of the shot, reprojected with the cameras and depth and rejected where depth or normal disagree.
    A frame's output depends on that window only, so a chunk that starts ``frames`` frames early reproduces a
    sequential run bit for bit; a cut, a missing frame or a change of frame size starts a new history."""

    enabled: bool = _f(False, "accumulate SSAO and SSGI over the earlier frames of the shot (needs a camera per "
                       "frame)", flag="temporal")
    frames: int = _f(7, "earlier frames each frame averages with its own (the window: a chunk starts this many "
                     "frames early)", lo=1, hi=15, flag="temporal-frames")
    weights: str = _f("box", "how the earlier frames weigh: box (all alike: the least noise and flicker) or tapered "
                      "(less with age: the recent frames count more, so the result lags the moving view less)",
                      kind="choice", choices=("box", "tapered"), flag="temporal-weights")
    split: int = _f(1, "each frame spends 1/split of SSGI's rays and SSAO's hemisphere samples (at least 1 ray, 4 "
                    "samples) and of GTAO's slices (at least 2); the noise turns per frame, so consecutive frames "
                    "take the others and the accumulation averages them (cheaper per frame; noisier until the "
                    "window has filled)", lo=1, hi=8, flag="temporal-split")
    clip: float = _f(0.0, "variance clipping: an earlier frame's value is clamped to this frame's 5x5 neighbourhood "
                     "mean +- clip standard deviations, which rejects shading changes and disocclusions the depth "
                     "and normal tests miss (0: off)", lo=0, hi=16, flag="temporal-clip")
    ssao: bool = _f(True, "accumulate SSAO (when temporal is on)", flag="temporal-ssao")
    ssgi: bool = _f(True, "accumulate SSGI (when temporal is on)", flag="temporal-ssgi")
    depth_tolerance: float = _f(0.02, "an earlier frame's pixel is rejected when it lies farther than this share "
                                "of the depth off the surface's plane", lo=1e-4, hi=1, flag="temporal-depth-tolerance")
    normal_tolerance: float = _f(25.0, "and when its normal differs by more", unit="degrees", lo=0, hi=180,
                                 flag="temporal-normal-tolerance")
    motion_depth_tolerance: float = _f(0.1, "with motion vectors: the largest change of depth from one frame to the "
                                       "next along a pixel's trail (a share of the depth; more ends the trail)",
                                       lo=1e-4, hi=1, flag="temporal-motion-depth-tolerance")


@dataclass
class ColorGrading(_Validated):
    """Tonemapping and grading of PostProcessPass, in the order of docs/conventions.md, section 4 steps 6-10."""

    tonemap_algorithm: TonemapAlgorithm = _f(TonemapAlgorithm.AgX, "tonemapping curve (AgX: Blender's default "
                                             "view; Aces: Narkowicz's fit)", flag="tonemap")
    exposure: float = _f(0.0, "exposure applied before tonemapping (colour *= 2^exposure)", unit="EV",
                         lo=-20, hi=20, flag="exposure")
    saturation: float = _f(1.0, "saturation around Rec.709 luma after tonemapping (0 = grey)", lo=0, hi=4,
                           flag="saturation")
    contrast: float = _f(1.0, "contrast around 0.5 after tonemapping", lo=0, hi=4, flag="contrast")
    brightness: float = _f(0.0, "offset added after contrast", lo=-1, hi=1, flag="brightness")
    gamma: float | None = _f(None, "display encoding: unset = sRGB piecewise OETF; a number = pure power 1/gamma",
                             lo=0.1, hi=10, kind="optfloat", flag="gamma")
    white_point: float = _f(4.0, "scene value that maps to white in ReinhardExtended", lo=1e-3, hi=1e4,
                            flag="white-point")
    agx_look: AgxLook = _f(AgxLook.NONE, "AgX look (only with tonemap_algorithm = AgX)", flag="agx-look")
    agx_exact: bool = _f(False, "AgX from its formula per pixel instead of its baked 65^3 lattice (within 3.3 "
                         "8-bit code values of it; several times the cost)", flag="agx-exact")
    dither: bool = _f(True, "triangular +-0.5 LSB dither before 8-bit quantisation (8-bit outputs only)",
                      flag="dither")
    lut_file: str | None = _f(None, "LUT file for tonemap_algorithm = Lut (.cube 1D/3D, .spi1d, .spi3d, .csp...; "
                              "read by OpenColorIO); its output is taken as display code values", kind="optstr",
                              flag="lut", external=True)


@dataclass
class ColorManagement(_Validated):
    """OpenColorIO colour management (clfx.color): the input and working colour spaces, and the display, view
    and look that replace PostProcess's analytic tonemap and encoding when a display or view is set."""

    config: str | None = _f(None, "OCIO config: a config.ocio path or ocio://NAME; unset = $OCIO, else OCIO's "
                            "built-in CG config (ocio://cg-config-latest)", kind="optstr", flag="ocio-config",
                            external=True)
    working_space: str = _f("rec709", "working colour space: rec709 (linear Rec.709/sRGB primaries), acescg, or "
                            "a linear colour space of the config", kind="str", flag="working-space")
    input_colorspace: str | None = _f(None, "colour space of the colour inputs (scene_color, albedo), converted to "
                                      "the working space by a 3x3 matrix; unset = already in the working space "
                                      "(the CLI reads it from the file's metadata)", kind="optstr",
                                      flag="input-colorspace")
    display: str | None = _f(None, "OCIO display; with a display or view set, OCIO's display/view replaces the "
                             "tonemap and encoding (unset view = the display's default)", kind="optstr",
                             flag="display")
    view: str | None = _f(None, "OCIO view of the display (unset display = the config's default)", kind="optstr",
                          flag="view")
    look: str | None = _f(None, "OCIO look(s) applied with the view, e.g. 'ACES 1.3 Reference Gamut Compression'",
                          kind="optstr", flag="ocio-look")
    lut_size: int = _f(65, "lattice points per side of the baked display/view LUT", lo=2, hi=129,
                       flag="ocio-lut-size")

    @property
    def uses_view(self) -> bool:
        """An OCIO display/view replaces the analytic tonemap."""
        return bool(self.display or self.view)


@dataclass
class DepthOfField(_Validated):
    """Bokeh depth of field (DepthOfFieldPass). Presets: portrait, cinematic, macro_shot, landscape, tilt_shift."""

    enabled: bool = _f(False, "enable depth of field", flag="dof")
    focus_distance: float = _f(10.0, "distance in focus", unit="scene units", lo=1e-4, hi=1e7, flag="focus-distance")
    focus_range: float = _f(5.0, "depth range around the focus that stays sharp", unit="scene units", lo=1e-4,
                            hi=1e7, flag="focus-range")
    max_blur_radius: float = _f(10.0, "largest circle of confusion radius", unit="px", lo=0, hi=64,
                                flag="max-blur-radius")
    bokeh_threshold: float = _f(1.0, "luminance above which taps are emphasised", lo=0, hi=1e6,
                                flag="bokeh-threshold")
    bokeh_intensity: float = _f(1.0, "bokeh emphasis: weight 1 + intensity*(luma - threshold)", lo=0, hi=10,
                                flag="bokeh-intensity")
    quality: DofQuality = _f(DofQuality.Medium, "gather taps at half resolution, and of the full-resolution gather of "
                             "nearly-in-focus pixels: Low 16/8, Medium 32/24, High 48/24", flag="dof-quality")
    half_resolution: bool = _f(False, "nearly-in-focus pixels (discs under 4 px) from the half-resolution gather too, "
                               "instead of their own full-resolution one: faster, softer near the focus",
                               flag="dof-half-resolution")
    highlight_scatter: bool = _f(True, "spread isolated highlights (a pixel over bokeh_threshold and twice the mean "
                                 "of the ring 2 px around it) as exact discs instead of gathering them: smooth bokeh "
                                 "from small lights", flag="dof-highlight-scatter")
    visualize_coc: bool = _f(False, "debug: show the circle of confusion (near blue, far red)", flag="visualize-coc")
    tilt_shift_enabled: bool = _f(False, "CoC from the distance to a screen-space band instead of depth",
                                  flag="tilt-shift")
    tilt_shift_angle: float = _f(0.0, "rotation of the sharp band", unit="rad", lo=-math.pi, hi=math.pi,
                                 flag="tilt-shift-angle")
    tilt_shift_center: float = _f(0.0, "band centre, -1 (top) .. 1 (bottom)", lo=-1, hi=1, flag="tilt-shift-center")
    tilt_shift_blur_amount: float = _f(1.0, "blur strength away from the band (x max_blur_radius)", lo=0, hi=4,
                                       flag="tilt-shift-blur-amount")
    visualize_tilt_shift: bool = _f(False, "debug: show the tilt-shift band", flag="visualize-tilt-shift")
    physical: bool = _f(False, "thin-lens CoC from f_stop, focal_length and sensor_height", flag="dof-physical")
    f_stop: float = _f(2.8, "aperture f-number (physical mode)", lo=0.5, hi=128, flag="f-stop")
    focal_length: float = _f(50.0, "lens focal length (physical mode)", unit="mm", lo=1, hi=2000,
                             flag="dof-focal-length")
    sensor_height: float = _f(24.0, "sensor height (physical mode)", unit="mm", lo=1, hi=200,
                              flag="dof-sensor-height")

    @classmethod
    def portrait(cls) -> "DepthOfField":
        return cls(enabled=True, focus_distance=2.5, focus_range=1.0, max_blur_radius=12.0, quality=DofQuality.High)

    @classmethod
    def cinematic(cls) -> "DepthOfField":
        return cls(enabled=True, focus_distance=8.0, focus_range=3.0, max_blur_radius=16.0, bokeh_intensity=1.5)

    @classmethod
    def macro_shot(cls) -> "DepthOfField":
        return cls(enabled=True, focus_distance=0.3, focus_range=0.1, max_blur_radius=20.0, quality=DofQuality.High)

    @classmethod
    def landscape(cls) -> "DepthOfField":
        return cls(enabled=True, focus_distance=100.0, focus_range=200.0, max_blur_radius=4.0, quality=DofQuality.Low)

    @classmethod
    def tilt_shift(cls) -> "DepthOfField":
        return cls(enabled=True, tilt_shift_enabled=True, tilt_shift_center=0.1, tilt_shift_blur_amount=1.0,
                   max_blur_radius=12.0)

    PRESETS = ("portrait", "cinematic", "macro_shot", "landscape", "tilt_shift")








@dataclass
class Effects(_Validated):
    """EffectsPass: built-in effects, each off at 0 (the pass is culled when all are off), applied in the fixed
    order of clfx/kernels/effects.cl, plus custom effect kernels (``custom``)."""

    placement: EffectsPlacement = _f(EffectsPlacement.Display, "display (after PostProcess) or hdr (before it)",
                                     flag="effects-placement")
    fps: float = _f(24.0, "frames per second: time = frame / fps for animated effects", lo=1e-3, hi=1e4,
                    flag="effects-fps")
    screen_shake: float = _f(0.0, "whole-frame shake per frame", unit="px", lo=0, hi=200)
    mirror_mode: MirrorMode = _f(MirrorMode.NONE, "mirror one half of the frame onto the other")
    kaleidoscope_segments: int = _f(0, "kaleidoscope mirror segments (0 = off)", lo=0, hi=64)
    pixelate: int = _f(0, "pixel block size (0 or 1 = off)", unit="px", lo=0, hi=512)
    wave_distortion: float = _f(0.0, "horizontal sine wave amplitude", unit="px", lo=0, hi=200)
    heat_distortion: float = _f(0.0, "heat-haze shimmer amplitude", unit="px", lo=0, hi=50)
    vhs_distortion: float = _f(0.0, "VHS line jitter and colour bleed", lo=0, hi=1)
    glitch_intensity: float = _f(0.0, "block glitch: share and size of shifted bands", lo=0, hi=1)
    chromatic_aberration: float = _f(0.0, "red/blue split at the frame corner", unit="px", lo=0, hi=100)
    radial_blur: float = _f(0.0, "zoom blur towards the centre", lo=0, hi=1)
    sharpen: float = _f(0.0, "unsharp-mask amount (4-neighbour Laplacian)", lo=0, hi=10)
    hue_rotation: float = _f(0.0, "hue rotation about the grey axis", unit="rad", lo=-math.pi, hi=math.pi)
    saturation: float = _f(0.0, "saturation change: colour = mix(luma, colour, 1 + saturation)", lo=-1, hi=4,
                           flag="effect-saturation")
    color_grade_mode: ColorGradeMode = _f(ColorGradeMode.NONE, "colour look")
    color_grade_strength: float = _f(1.0, "mix of the colour look", lo=0, hi=1)
    invert: float = _f(0.0, "mix towards the inverted image (1 - colour)", lo=0, hi=1)
    color_posterize: int = _f(0, "posterize levels per channel (0 = off)", lo=0, hi=256)
    crt_scanlines: float = _f(0.0, "darkening of every other row", lo=0, hi=1)
    vignette_intensity: float = _f(0.0, "vignette darkening at the corners", lo=0, hi=1)
    vignette_radius: float = _f(0.75, "vignette start, as a share of the half-diagonal", lo=0, hi=2)
    vignette_smoothness: float = _f(0.5, "vignette falloff width", lo=1e-3, hi=2)
    film_grain: float = _f(0.0, "film grain amplitude (seeded per frame)", lo=0, hi=1)
    letterbox: float = _f(0.0, "share of the height covered by black bars", lo=0, hi=0.9)
    custom: tuple = _f((), "custom effects: [{path = 'x.cl', params = {name = value}}], applied in order",
                       kind="custom", external=True)

    LOOKS = ("retro", "vhs", "cinematic_bars", "dream", "noir", "glitch")

    @property
    def any_builtin(self) -> bool:
        """True when any built-in effect is on."""
        return any(getattr(self, n) not in (0, 0.0, MirrorMode.NONE, ColorGradeMode.NONE) for n in BUILTIN_EFFECTS
                   if n not in ("pixelate", "color_posterize")) or self.pixelate > 1 or self.color_posterize > 1

    def look(self, name: str) -> "Effects":
        """Apply a named look (``Effects.LOOKS``) on top of the current values; returns self."""
        looks = {
            "retro": dict(crt_scanlines=0.35, film_grain=0.08, vignette_intensity=0.5, color_grade_mode="Sepia",
                          color_grade_strength=0.35),
            "vhs": dict(vhs_distortion=0.6, chromatic_aberration=2.0, film_grain=0.06, crt_scanlines=0.2),
            "cinematic_bars": dict(letterbox=0.24, vignette_intensity=0.3, saturation=-0.1),
            "dream": dict(radial_blur=0.15, saturation=0.3, vignette_intensity=0.25, hue_rotation=0.15),
            "noir": dict(color_grade_mode="Grayscale", vignette_intensity=0.6, film_grain=0.1, sharpen=0.4),
            "glitch": dict(glitch_intensity=0.4, chromatic_aberration=4.0, crt_scanlines=0.25),
        }
        if name not in looks:
            raise SettingsError(f"unknown effects look {name!r}; choose from {', '.join(looks)}")
        for k, v in looks[name].items():
            setattr(self, k, v)
        return self


#: the built-in effect parameters that switch an effect on, in the kernel's order
BUILTIN_EFFECTS = ("screen_shake", "mirror_mode", "kaleidoscope_segments", "pixelate", "wave_distortion",
                   "heat_distortion", "vhs_distortion", "glitch_intensity", "chromatic_aberration", "radial_blur",
                   "sharpen", "hue_rotation", "saturation", "color_grade_mode", "invert", "color_posterize",
                   "crt_scanlines", "vignette_intensity", "film_grain", "letterbox")


@dataclass
class GraphicsSettings(_Validated):
    """All post-processing settings (the original design's ``world.resources.graphics``, docs/design.md).
    Defaults: that design's, except SSAO's method (GTAO) and SSGI's ray settings, which are the ones scored
    against the reference renderer."""

    # bloom
    bloom_enabled: bool = _f(False, "enable HDR bloom")
    bloom_intensity: float = _f(0.3, "bloom added in PostProcess (bloom * intensity)", lo=0, hi=10)
    bloom_threshold: float = _f(1.0, "soft-threshold point on max(r, g, b)", unit="scene-linear", lo=0, hi=1e6)
    bloom_knee: float = _f(0.5, "soft-threshold knee width", lo=0, hi=1e6)
    bloom_mip_count: int = _f(6, "mip levels (clamped so the smallest mip is >= 2 px)", lo=1, hi=12)
    bloom_filter_radius: float = _f(1.0, "upsample tent radius", unit="destination texels", lo=0, hi=16)
    # ssao
    ssao_enabled: bool = _f(False, "enable screen-space ambient occlusion")
    ssao_method: SsaoMethod = _f(SsaoMethod.Bitmask, "AO estimator: bitmask (GTAO's slices with a visibility bitmask: "
                                 "occluders ssao_thickness thick; the default), gtao (horizons: occluders as walls) or "
                                 "hemisphere")
    ssao_radius: float = _f(1.0, "AO distance: occluders within it darken (gtao), hemisphere radius (hemisphere)",
                            unit="world units", lo=1e-6, hi=1e6)
    ssao_intensity: float = _f(1.0, "multiplier on the occlusion factor", lo=0, hi=10)
    ssao_bias: float = _f(0.025, "depth offset against self-occlusion", unit="world units", lo=0, hi=1e6)
    ssao_sample_count: int = _f(32, "hemisphere samples per pixel (hemisphere)", lo=4, hi=64)
    ssao_slices: int = _f(4, "slices (directions) per pixel (bitmask, gtao)", lo=1, hi=16)
    ssao_steps: int = _f(12, "depth samples per slice side (bitmask, gtao)", lo=1, hi=64)
    ssao_thickness: float = _f(0.4, "how far behind its visible surface an occluder is solid (bitmask: light passes "
                               "behind thinner objects; gtao: occluders far in front of the point count less)",
                               unit="world units", lo=1e-4, hi=1e6)
    ssao_falloff: float = _f(0.0, "share of the radius over which an occluder's weight fades to 0 (gtao)", lo=0,
                             hi=1)
    ssao_blur_radius: int = _f(4, "bilateral blur radius", unit="px", lo=0, hi=16)
    ssao_half_resolution: bool = _f(False, "compute SSAO at half resolution and upsample depth-aware")
    ssao_visualization: bool = _f(False, "debug: output the AO buffer as grey")
    # ssgi
    ssgi_enabled: bool = _f(False, "enable screen-space global illumination (half resolution)")
    ssgi_method: SsgiMethod = _f(SsgiMethod.Rays, "indirect light by rays (marched) or bitmask (slices, each sample "
                                 "lighting the sectors it is first to occlude)")
    ssgi_radius: float = _f(8.0, "ray length (rays), sample distance (bitmask)", unit="world units", lo=1e-6, hi=1e6)
    ssgi_intensity: float = _f(1.0, "indirect light added in PostProcess (1: one physical bounce)", lo=0, hi=10)
    ssgi_max_steps: int = _f(32, "march steps per ray", lo=1, hi=256)
    ssgi_ray_count: int = _f(8, "cosine-weighted rays per pixel", lo=1, hi=64)
    ssgi_thickness: float = _f(1.0, "depth thickness of a hit (rays), of an occluder (bitmask)", unit="world units",
                               lo=1e-6, hi=1e6)
    ssgi_slices: int = _f(4, "slices (directions) per pixel (bitmask)", lo=1, hi=16)
    ssgi_steps: int = _f(16, "depth samples per slice side (bitmask)", lo=1, hi=64)
    ssgi_blur_radius: int = _f(16, "bilateral denoise radius at half resolution (16: SSGI's noise on flat "
                                   "surfaces at the reference's own level)", unit="px", lo=0, hi=32)
    # ssr
    ssr_enabled: bool = _f(False, "enable screen-space reflections")
    ssr_max_steps: int = _f(64, "march steps", lo=1, hi=4096)
    ssr_thickness: float = _f(0.15, "depth thickness of a hit", unit="world units", lo=1e-6, hi=1e6)
    ssr_max_distance: float = _f(50.0, "longest reflection ray", unit="view units", lo=1e-6, hi=1e7)
    ssr_stride: float = _f(1.0, "screen-space step (the shortest; longer rays take longer steps so that "
                           "ssr_max_steps reach the end)", unit="px", lo=0.1, hi=64)
    ssr_fade_start: float = _f(0.8, "edge fade start (fraction of the half-screen; 0.8 scored: docs/quality.md)",
                               lo=0, hi=1)
    ssr_fade_end: float = _f(1.0, "edge fade end (fraction of the half-screen)", lo=0, hi=1)
    ssr_intensity: float = _f(1.0, "reflection mix strength", lo=0, hi=1)
    ssr_half_resolution: bool = _f(False, "march SSR at half resolution (about 4x faster), blur there and upsample "
                                   "depth-aware")
    bilateral_separable: bool = _f(True, "SSAO/SSGI/SSR blurs as a row pass then a column pass (2 (2r + 1) taps "
                                   "instead of (2r + 1)^2; an approximation of the square)")
    bilateral_edges: bool = _f(True, "the separable blurs weigh each tap by the edges crossed on the way to it, "
                               "computed once per pixel (no per-tap exp or guide read); off: each tap against the "
                               "centre")
    reconstruct_normals: bool = _f(False, "SSAO/SSGI/SSR: reconstruct view-space normals from depth when the "
                                   "input has none (exact on planes, one-pixel errors at silhouettes)")
    # depth of field and grading
    depth_of_field: DepthOfField = field(default_factory=DepthOfField, metadata={"kind": "nested", "doc": "depth of field"})
    motion_blur: MotionBlur = field(default_factory=MotionBlur, metadata={"kind": "nested", "doc": "motion blur"})
    lens: LensDistortion = field(default_factory=LensDistortion, metadata={"kind": "nested", "doc": "lens distortion"})
    glare: Glare = field(default_factory=Glare, metadata={"kind": "nested", "doc": "glare (GlarePass)"})
    effects: Effects = field(default_factory=Effects, metadata={"kind": "nested", "doc": "EffectsPass"})
    color_grading: ColorGrading = field(default_factory=ColorGrading, metadata={"kind": "nested", "doc": "tonemapping and grading"})
    color_management: ColorManagement = field(default_factory=ColorManagement,
                                              metadata={"kind": "nested", "doc": "OpenColorIO colour management"})
    auto_exposure: AutoExposure = field(default_factory=AutoExposure,
                                        metadata={"kind": "nested", "doc": "exposure that follows the shot"})
    temporal: Temporal = field(default_factory=Temporal,
                               metadata={"kind": "nested", "doc": "temporal accumulation of SSAO and SSGI"})
    # outline
    outline_enabled: bool = _f(False, "draw an outline around the selection mask")
    outline_color: tuple[float, float, float, float] = _f((1.0, 0.45, 0.0, 1.0), "outline RGBA (display values)",
                                                          kind="color")
    outline_width: int = _f(2, "outline width", unit="px", lo=0, hi=64)
    outline_select: tuple = _f((), "object ids to outline (from an object-id channel) instead of the selection mask",
                               kind="ids", flag="select")
    # Cryptomatte
    matte: tuple = _f((), "Cryptomatte names (wildcards * and ?) whose summed coverage is the selection mask",
                      kind="names")
    matte_layer: str | None = _f(None, "the Cryptomatte layer --matte selects in (default: the first)",
                                 kind="optstr")
    # conventions
    background_depth: float = _f(1e9, "depth at or beyond which a pixel is sky", unit="scene units", lo=1e-6, hi=1e38)
    noise_seed: int = _f(0, "seed of every noise source (with pixel and frame number)", lo=0, hi=2**32 - 1)

    def __post_init__(self) -> None:
        # the defaults are valid by construction; values given to the constructor are checked together here
        if any(getattr(self, f.name) != (f.default if f.default is not dataclasses.MISSING else f.default_factory())
               for f in dataclasses.fields(self)):
            self.validate()

    def check_once(self, key: str | None = None) -> "GraphicsSettings":
        """:meth:`validate`, unless these very values were validated already (the configuration validates once,
        when it is merged; a frame processor calls this before planning, so a change made since is checked).
        ``key``: :meth:`cache_key` of these values, when the caller has it already."""
        if getattr(self, "_checked", None) != (self.cache_key() if key is None else key):
            self.validate()
        return self

    def validate(self) -> "GraphicsSettings":
        """Checks that span fields (each field is checked on assignment)."""
        g, cm = self.color_grading, self.color_management
        if g.tonemap_algorithm is TonemapAlgorithm.Lut and not g.lut_file:
            raise SettingsError("tonemap_algorithm = Lut needs color_grading.lut_file (--lut FILE.cube)")
        if g.tonemap_algorithm is TonemapAlgorithm.Lut and cm.uses_view:
            raise SettingsError("choose one of an OCIO display/view and tonemap_algorithm = Lut, not both")
        self.auto_exposure.check()
        if self.ssr_fade_start > self.ssr_fade_end:
            raise SettingsError(
                f"ssr_fade_start ({self.ssr_fade_start}) must not exceed ssr_fade_end ({self.ssr_fade_end})"
            )
        object.__setattr__(self, "_checked", self.cache_key())  # (not a setting: what check_once compares)
        return self

    def copy(self) -> "GraphicsSettings":
        return GraphicsSettings.from_dict(self.to_dict())

    def cache_key(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    # -- presets -----------------------------------------------------------------------------------------
    def set_quality_low(self) -> "GraphicsSettings":
        return set_quality_low(self)

    def set_quality_medium(self) -> "GraphicsSettings":
        return set_quality_medium(self)

    def set_quality_high(self) -> "GraphicsSettings":
        return set_quality_high(self)

    @classmethod
    def preset(cls, name: str) -> "GraphicsSettings":
        fn = QUALITY_PRESETS.get(name.lower())
        if fn is None:
            raise SettingsError(f"unknown quality preset {name!r}; choose one of {', '.join(QUALITY_PRESETS)}")
        return fn(cls())

    # -- TOML --------------------------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> "GraphicsSettings":
        s = cls()
        s.update(values)
        return s.validate()

    def to_toml(self, only_changes: bool = False) -> str:
        """A clfx.toml ``[graphics]`` table of these settings (every one, or only those not at their defaults)."""
        return config_toml(self, only_changes=only_changes)

    @classmethod
    def from_toml(cls, text: str, source: str = "<string>") -> "GraphicsSettings":
        """Read ``[graphics]`` (with ``[graphics.color_grading]`` and ``[graphics.depth_of_field]``) over the
        defaults; the other tables of a clfx.toml are checked for shape and left to clfx.config."""
        table = read_config_text(text, source).get("graphics", {})
        try:
            return cls.from_dict(table)
        except SettingsError as exc:
            raise SettingsError(f"{source}: {exc}") from exc

    @classmethod
    def load(cls, path: str | Path) -> "GraphicsSettings":
        text = read_input_text(path, "settings file", 4 << 20, error=SettingsError)
        return cls.from_toml(text, shown(path))

    def save(self, path: str | Path) -> None:
        write_file_atomically(path, self.to_toml())


def demo_showcase() -> GraphicsSettings:
    """What ``clfx demo`` starts from (below every config layer and flag, so each can change it; ``--plain``
    starts from the defaults): the passes a first look at clfx should show - GTAO, bloom, a depth of field
    focused on the near sphere (4.3 m, 3 m in focus, up to 6 px of blur behind) and SSR on the floor."""
    s = GraphicsSettings()  # (the layers above it validate the result once, when they are merged)
    s.ssao_enabled = s.bloom_enabled = s.ssr_enabled = True
    dof = s.depth_of_field
    dof.enabled, dof.focus_distance, dof.focus_range, dof.max_blur_radius = True, 4.3, 3.0, 6.0
    return s


def _screen_space_counts(s: GraphicsSettings, ao: int, rays: int, gi_steps: int, ssr_steps: int,
                         stride: float, slices: int = 4, steps: int = 12) -> None:
    s.ssao_sample_count = ao
    s.ssao_slices, s.ssao_steps = slices, steps
    s.ssgi_ray_count, s.ssgi_max_steps = rays, gi_steps
    s.ssr_max_steps, s.ssr_stride = ssr_steps, stride


def set_quality_low(s: GraphicsSettings) -> GraphicsSettings:
    """The original design's low preset (SSAO and bloom off), and the other expensive passes off too; sample and step
    counts drop (AO 2 slices x 6 steps, 8 hemisphere samples, 4 GI rays x 12 steps, 24 SSR steps of 3 px) for
    passes enabled afterwards, which run SSR at half resolution; the DoF at its fewest taps (its gather is at half
    resolution in every preset, and at this cost the full-resolution gather of nearly-in-focus pixels scores
    higher than depth_of_field.half_resolution did before: docs/passes.md)."""
    s.ssao_enabled = False
    s.bloom_enabled = False
    s.ssgi_enabled = False
    s.ssr_enabled = False
    _screen_space_counts(s, 8, 4, 12, 24, 3.0, 2, 6)
    s.ssr_half_resolution = True
    s.depth_of_field.quality = DofQuality.Low
    s.depth_of_field.half_resolution = False
    return s


def set_quality_medium(s: GraphicsSettings) -> GraphicsSettings:
    """SSAO (3 slices x 8 steps or 16 hemisphere samples, half resolution) and bloom (5 mips) on;
    SSGI/SSR left on or off as they are, at 4 rays x 24 steps and 32 steps of 2 px; SSR at half resolution (its
    cost in tools/quality.py's table); the DoF at Medium taps."""
    _screen_space_counts(s, 16, 4, 24, 32, 2.0, 3, 8)
    return _ssao_and_bloom(s, half=True, mips=5, dof=DofQuality.Medium)


def set_quality_high(s: GraphicsSettings) -> GraphicsSettings:
    """The original design's high preset (SSAO and bloom on) at full sample counts (AO 4 slices x 12 steps, 32
    hemisphere samples); SSGI/SSR left on or off as they are, at the defaults (8 rays x 32 steps; 64 steps of 1 px); every
    pass at full resolution."""
    _screen_space_counts(s, 32, 8, 32, 64, 1.0)
    return _ssao_and_bloom(s, half=False, mips=6, dof=DofQuality.High)


def _ssao_and_bloom(s: GraphicsSettings, half: bool, mips: int, dof: DofQuality) -> GraphicsSettings:
    """What the medium and high presets share: SSAO and bloom on, SSAO and SSR at half resolution or not, the
    bloom's mips, the DoF's taps (its gather at half resolution in every preset)."""
    s.ssao_enabled = s.bloom_enabled = True
    s.ssao_half_resolution = s.ssr_half_resolution = half
    s.bloom_mip_count = mips
    s.depth_of_field.quality = dof
    s.depth_of_field.half_resolution = False
    return s


QUALITY_PRESETS = {"low": set_quality_low, "medium": set_quality_medium, "high": set_quality_high}


def iter_fields(obj: _Validated | None = None, prefix: str = ""):
    """(dotted name, field, owner) for every leaf setting of ``obj`` (GraphicsSettings by default)."""
    return walk_fields(obj or GraphicsSettings(), prefix)


@functools.lru_cache(maxsize=1)
def external_settings() -> tuple[str, ...]:
    """The dotted names of the settings whose values name files or code (``external`` in their metadata); the
    fields are fixed, so this is computed once (clfx tune asks on every message)."""
    return tuple(dotted for dotted, f, _o in iter_fields() if f.metadata.get("external"))


def flag_specs() -> list[tuple[str, str, Any]]:
    """(dotted field, command-line flag name, field) for every graphics setting (clfx.config.fields.flags_of)."""
    return flags_of(GraphicsSettings())


def describe(obj: _Validated | None = None) -> str:
    """A table of every setting of ``obj`` (GraphicsSettings by default; any typed table, e.g. IoOptions)."""
    return describe_fields(obj or GraphicsSettings())
