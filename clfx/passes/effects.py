"""EffectsPass (the built-in effects, one fused kernel) and custom effect kernels written by users.

Built-ins: see clfx/kernels/effects.cl for the order and every formula. Custom effects: an OpenCL C file (or
string) that defines ``float4 NAME(const clfx_fx* fx, float4 color, <params>)`` (helpers in
clfx/kernels/clfx_effect.h) and declares its parameters in comment lines::

    // clfx-effect: swirl                      (the function's name; default: the file's stem)
    // param: strength float 0.5 [0, 4]        (name, type, default, optional [lo, hi])
    // param: centre float2 0.5,0.5
    // param: steps int 8 [1, 64]

Types: float, int, float2, float4. clfx generates the kernel around the function, builds it with the same
headers, checks every value given for a parameter (name, type, range) and schedules the effect as a graph
pass; build errors name the user's file and line.
"""
from __future__ import annotations

import numpy as np

from clfx.graph import F2, F4, F32, FRAME, I32, U32, Buf, Out, Pass, Read, Resource, Step, Struct
from clfx.plan import PassContext
from clfx.custom_effects import CustomEffect, EffectParam
from clfx.settings import EffectsPlacement, GraphicsSettings

_EFFECTS_DTYPE = np.dtype([(n, np.float32) for n in (
    "shake", "wave", "heat", "vhs", "glitch", "chroma", "radial", "sharpen", "hue", "saturation", "grade_strength",
    "invert", "scanlines", "vignette", "vignette_radius", "vignette_soft", "grain", "letterbox")]
    + [(n, np.int32) for n in ("mirror", "kaleido", "pixelate", "grade", "posterize")])


def effects_struct(settings: GraphicsSettings) -> np.ndarray:
    """The kernel's ``clfx_effects`` argument (a packed struct of 18 floats and 5 ints)."""
    e = settings.effects
    a = np.zeros((), _EFFECTS_DTYPE)
    for key, val in dict(shake=e.screen_shake, wave=e.wave_distortion, heat=e.heat_distortion, vhs=e.vhs_distortion,
                         glitch=e.glitch_intensity, chroma=e.chromatic_aberration, radial=e.radial_blur,
                         sharpen=e.sharpen, hue=e.hue_rotation, saturation=e.saturation,
                         grade_strength=e.color_grade_strength, invert=e.invert, scanlines=e.crt_scanlines,
                         vignette=e.vignette_intensity, vignette_radius=e.vignette_radius,
                         vignette_soft=e.vignette_smoothness, grain=e.film_grain, letterbox=e.letterbox,
                         mirror=e.mirror_mode.kernel_id, kaleido=e.kaleidoscope_segments, pixelate=e.pixelate,
                         grade=e.color_grade_mode.kernel_id, posterize=e.color_posterize).items():
        a[key] = val
    return a


def effects_target(settings: GraphicsSettings) -> str:
    """The image the effects work on: ``output`` (display) or ``scene_color`` (HDR)."""
    return "scene_color" if settings.effects.placement is EffectsPlacement.Hdr else "output"


class _ImageEffectPass(Pass):
    """An effect that rewrites ``image`` (a new version of it) and clamps to [0, 1] when it is a display image.

    ``display`` defaults to "``image`` is not ``scene_color``" (the HDR image); configure_render_graph says it
    explicitly. Every such kernel starts with (src, dst, w, h) and ends its common part with (fps, frame, seed).
    """

    def __init__(self, settings: GraphicsSettings, image: str | None, dtype: str, name: str | None,
                 display: bool | None) -> None:
        super().__init__(name)
        self.settings = settings
        self.image = image or effects_target(settings)
        self.display = self.image != "scene_color" if display is None else display
        self.reads = (Read(self.image, channels=(4,)),)
        self.writes = (Resource(self.image, 4, dtype),)

    def _common(self, ctx: PassContext) -> tuple[tuple[int, int], tuple[str, ...], dict]:
        """The launch size, build options (storage, DISPLAY) and the leading src, dst, w, h arguments."""
        src, dst = ctx.desc(self.image), ctx.output_desc(self.image)
        opts = src.build_defines("SRC") + dst.build_defines("DST") + (f"-DDISPLAY={int(self.display)}",)
        args = {"src": Buf(self.image), "dst": Out(self.image), "w": I32(src.width), "h": I32(src.height)}
        return (src.width, src.height), opts, args

    def _time_args(self) -> dict:
        return {"fps": F32(self.settings.effects.fps), "frame": FRAME, "seed": U32(self.settings.noise_seed)}


class EffectsPass(_ImageEffectPass):
    """The built-in effects on ``image`` (default: by ``effects.placement``), writing a new version of it.

    An exact identity with every effect off, and culled then. On a display image every result is clamped
    to [0, 1]; on HDR values nothing is clamped. Time-dependent effects use frame / ``effects.fps``.
    """

    def __init__(self, settings: GraphicsSettings, image: str | None = None, dtype: str = "float32",
                 name: str | None = None, display: bool | None = None) -> None:
        super().__init__(settings, image, dtype, name, display)

    @property
    def enabled(self) -> bool:
        return self.settings.effects.any_builtin

    def steps(self, ctx: PassContext) -> list[Step]:
        size, opts, args = self._common(ctx)
        args.update({"e": Struct("clfx_effects", effects_struct(self.settings)), **self._time_args()})
        return [Step("effects_apply", size, args, kernel_file="effects.cl", options=opts)]


# ---------------------------------------------------------------------------------------------------
# custom effects
# ---------------------------------------------------------------------------------------------------
def _kernel_arg(param: EffectParam, vals: tuple[float, ...]):
    """The kernel argument of a custom effect's parameter value (its OpenCL type)."""
    if param.type == "int":
        return I32(int(vals[0]))
    if param.type == "float":
        return F32(vals[0])
    return F2(*vals) if param.type == "float2" else F4(*vals)


class CustomEffectPass(_ImageEffectPass):
    """One custom effect on ``image`` (a new version of it); results are clamped to [0, 1] on the display image."""

    def __init__(self, effect: CustomEffect, settings: GraphicsSettings, image: str | None = None,
                 dtype: str = "float32", name: str | None = None, display: bool | None = None) -> None:
        super().__init__(settings, image, dtype, name or f"CustomEffect:{effect.name}", display)
        self.effect = effect

    def steps(self, ctx: PassContext) -> list[Step]:
        size, opts, args = self._common(ctx)
        args.update(self._time_args())
        args.update({p.name: _kernel_arg(p, self.effect.values[p.name]) for p in self.effect.params})
        return [Step("clfx_custom_effect", size, args, source=self.effect.kernel_source(),
                     source_name=self.effect.filename, options=opts)]
