"""PostProcessPass: compositing of the lighting buffers, tonemapping, grading and display encoding."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from clfx import color
from clfx.agx import agx_bake
from clfx.agx_data import PUNCHY_LOG_CURVE
from clfx.custom_effects import CustomEffect
from clfx.graph import F32, FRAME, I32, U32, Buf, Const, Out, Pass, Read, Resource, Step
from clfx.passes.lens import load_stmap
from clfx.plan import PassContext
from clfx.settings import AgxLook, GraphicsSettings, TonemapAlgorithm
from clfx.shot import ShotAnalysis

#: PostProcessPass stages (see its constructor)
STAGES = ("all", "lighting", "display")

#: optional inputs: resource name -> kernel define prefix
OPTIONAL_INPUTS = {"ssgi": "SSGI", "ssr": "SSR", "reflectivity": "REFLECTIVITY", "ssao": "SSAO", "bloom": "BLOOM",
                   "albedo": "ALBEDO"}


@dataclass(frozen=True)
class ChainFiles:
    """What the chain reads from files, loaded before it is planned (:func:`load_chain_files`; passes receive
    this, not paths): the display transform's bake (an OCIO view or a LUT file; None: the analytic tonemap),
    the auto-exposure table of the shot analysis (2^EV per frame from ``exposure_first``; None: off) and the
    custom effects (their sources read and parameters checked), and the lens's ST map (float32 (h, w, 2); None:
    none)."""

    bake: Any = None
    exposure: Any = None
    exposure_first: int = 0
    customs: tuple = ()
    stmap: Any = None


def load_chain_files(s: GraphicsSettings) -> ChainFiles:
    """Read what ``s`` names: the OCIO config or LUT file it bakes, its shot analysis, its custom effects."""
    ae = s.auto_exposure
    exposure, first = None, 0
    if ae.enabled and ae.shot_analysis:
        shot = ShotAnalysis.load_cached(ae.shot_analysis)
        first, last = min(shot.frames), max(shot.frames)
        exposure = np.ones(last - first + 1, np.float32)
        for f, ev in zip(shot.frames, shot.exposure):
            exposure[f - first] = 2.0 ** ev
    stmap = load_stmap(s.lens.stmap) if s.lens.stmap else None
    return ChainFiles(color_bake(s), exposure, first, tuple(CustomEffect.from_spec(c) for c in s.effects.custom),
                      stmap)


def chain_file_stamps(s: GraphicsSettings) -> tuple:
    """(path, size, modification time) of each file ``s`` names, so that a cache of :func:`load_chain_files`
    reads a file again when it changes."""
    paths = [s.color_grading.lut_file, s.auto_exposure.shot_analysis, s.color_management.config, s.lens.stmap]
    paths += [c.get("path") for c in s.effects.custom if isinstance(c, dict)]
    out = []
    for p in paths:
        try:
            st = Path(p).stat() if p else None
        except (OSError, ValueError):
            st = None
        out.append((p, st.st_size, st.st_mtime_ns) if st else (p,))
    return tuple(out)


class PostProcessPass(Pass):
    """Final tonemapping and compositing (docs/conventions.md, section 4, steps 1-10), one fused kernel.

    Reads ``scene_color`` (full resolution, RGBA) and, when the graph has them, ``ssgi`` (times an optional
    ``albedo``), ``ssr`` (+ a 1-channel ``reflectivity``), ``ssao`` (visibility) and ``bloom``. When the graph
    has ``depth`` (full-res float32), half-resolution ``ssgi``, ``ssr`` and ``ssao`` are upsampled depth-aware (joint
    bilateral over the four bilinear taps, weight exp(-|dz| / (0.05 z))) and sky pixels get no SSGI, SSR or
    AO; other buffers (and all of them without depth) are sampled bilinearly at the output pixel centre.
    A missing input is neutral: no AO = visibility 1, no bloom/SSGI = black, no SSR = no mix.
    Writes ``output``: display-encoded RGBA in [0, 1], alpha copied from scene_color.

    ``dither_bits``: the bit depth the output will be quantised to; with ``color_grading.dither`` and 8 bits
    a triangular dither of +-0.5 LSB (hashed from pixel, frame and ``noise_seed``) is added. With
    ``ssao_visualization`` the output is the AO visibility as grey (no tonemap or encoding).
    Tonemap input is clamped at 0 (negative, out-of-gamut colour is treated as black). ``linear=True`` writes
    scene-linear values instead (steps 1-6: lighting and exposure; no tonemap, grading, encoding or dither),
    for EXR outputs that go on to compositing.
    """

    def __init__(self, settings: GraphicsSettings, output: str = "output", dtype: str = "float32",
                 dither_bits: int = 8, name: str | None = None, linear: bool = False, stage: str = "all",
                 files: ChainFiles | None = None) -> None:
        """``stage``: "all" (steps 1-10), or the two halves the default chain uses with depth of field on, so
        that the lens blurs the screen-space lighting too: "lighting" (steps 1-4: scene colour with SSGI, SSR
        and AO, scene-linear, written to ``output``, e.g. a new ``scene_color`` before DoF) and "display" (steps
        1 and 5-10 on a scene colour that already holds them). ``files``: what the chain read from files before
        planning (:func:`load_chain_files`); without it, the pass reads them when it is planned."""
        if stage not in STAGES:
            raise ValueError(f"PostProcessPass stage must be one of {', '.join(STAGES)}; got {stage!r}")
        super().__init__(name)
        self.stage = stage
        self.linear = linear or stage == "lighting"
        self.settings = settings
        self.output = output
        self.writes = (Resource(output, 4, dtype),)
        self.dither_bits = dither_bits
        self.files = files

    @property
    def inputs(self) -> tuple[str, ...]:
        """The optional inputs this stage reads."""
        if self.stage == "lighting":
            return tuple(n for n in OPTIONAL_INPUTS if n != "bloom")
        if self.stage == "display":
            return ("bloom",)
        return tuple(OPTIONAL_INPUTS)

    @property
    def reads(self) -> tuple[Read, ...]:
        return (Read("scene_color", scale=1.0, channels=(4,)),) + tuple(
            Read(n, optional=True, channels=(1,) if n in ("ssao", "reflectivity") else None) for n in self.inputs
        ) + ((Read("depth", optional=True, channels=(1,)),) if self.stage != "display" else ())

    def steps(self, ctx: PassContext) -> list[Step]:
        s, g = self.settings, self.settings.color_grading
        opts = ctx.desc("scene_color").build_defines("SCENE") + ctx.desc(self.output).build_defines("OUT")
        args: dict = {"scene": Buf("scene_color"), "width": I32(ctx.width), "height": I32(ctx.height)}
        for name, prefix in OPTIONAL_INPUTS.items():
            param = "refl" if name == "reflectivity" else name
            if name in self.inputs:
                opts += ctx.defines(name, prefix)
                w, h = ctx.size_args(name)
                args.update({param: Buf(name), f"{param}_w": w, f"{param}_h": h})
            else:  # not this stage's: absent (bound to a dummy, never read)
                opts += (f"-DHAS_{prefix}=0", f"-D{prefix}_CH=4", f"-D{prefix}_HALF=0")
                args.update({param: Buf("scene_color"), f"{param}_w": I32(0), f"{param}_h": I32(0)})
        depth = self.stage != "display" and _is_full_res_depth(ctx)  # only a full-res float32 depth guides it
        opts += (f"-DHAS_DEPTH={int(depth)}",)
        dw, dh = ctx.size_args("depth") if self.stage != "display" else (I32(0), I32(0))
        args.update({"depth": Buf("depth") if depth else Buf("scene_color"), "depth_w": dw, "depth_h": dh,
                     "background": F32(s.background_depth)})
        dither = g.dither and self.dither_bits == 8 and not self.linear
        # the lighting stage writes scene-linear colour before exposure: it uses none of the chain's files
        files = ChainFiles() if self.stage == "lighting" else (
            self.files if self.files is not None else load_chain_files(s))
        bake = None if self.linear or s.ssao_visualization else files.bake
        agx_baked = bake is None and g.tonemap_algorithm is TonemapAlgorithm.AgX and not g.agx_exact
        lut = agx_bake(g.agx_look.value) if agx_baked else bake
        args.update({
            "out": Out(self.output), "ssgi_intensity": F32(s.ssgi_intensity), "ssr_intensity": F32(s.ssr_intensity),
            "bloom_intensity": F32(s.bloom_intensity),
            "exposure_scale": F32(1.0 if self.stage == "lighting" else 2.0 ** g.exposure),
            **_exposure_table(files),
            "white_point": F32(g.white_point), **_agx_lut(g.agx_look), **_lut_args(lut),
            "saturation": F32(g.saturation), "contrast": F32(g.contrast),
            "brightness": F32(g.brightness), "inv_gamma": F32(0.0 if g.gamma is None else 1.0 / g.gamma),
            "dither_levels": F32(255.0 if dither else 0.0), "frame": FRAME, "seed": U32(s.noise_seed),
        })
        # the curve and what is written are compile-time choices (a new tonemap builds a variant once)
        output = 2 if s.ssao_visualization and self.stage != "lighting" else 1 if self.linear else 0
        tonemap = TonemapAlgorithm.Lut if bake is not None else g.tonemap_algorithm
        opts += (f"-DTONEMAP={tonemap.kernel_id}", f"-DAGX_LOOK={g.agx_look.kernel_id}",
                 f"-DPP_OUTPUT={output}", f"-DLUT_SHAPER={0 if lut is None else lut.shaper}",
                 f"-DAGX_BAKED={int(agx_baked)}")
        return [Step("postprocess_composite", ctx.grid(), args, kernel_file="postprocess.cl", options=opts)]


def color_bake(s: GraphicsSettings):
    """The baked OCIO transform PostProcess applies instead of the analytic tonemap: the display/view (and
    look) of ``s.color_management`` when one is set, the LUT file of ``tonemap_algorithm = Lut``; else None."""
    cm, g = s.color_management, s.color_grading
    if cm.uses_view:
        return color.bake_view(cm.config, cm.working_space, cm.display, cm.view, cm.look, cm.lut_size)
    if g.tonemap_algorithm is TonemapAlgorithm.Lut:
        return color.bake_file(g.lut_file, cm.lut_size)
    return None


def _lut_args(bake) -> dict:
    """Kernel arguments of a bake: its 16 parameters and tables; a missing table is one unread float, size 0."""
    out = {"lut_params": Const(np.zeros(16, np.float32) if bake is None else bake.params(), "LUT params")}
    for key, what in (("lut1d", "1D LUT"), ("lut3d", "3D LUT")):
        table = None if bake is None else getattr(bake, key)
        data = np.zeros(1, np.float32) if table is None else np.ascontiguousarray(table, np.float32).ravel()
        out.update({key: Const(data, what), f"{key}_n": I32(0 if table is None else len(table))})
    return out


def _exposure_table(files: ChainFiles) -> dict:
    """auto_exposure: 2^EV per frame from first to last of the shot analysis (frames it lacks: 1, and the
    FrameProcessor refuses them before they run); off (or the lighting stage): an empty table."""
    if files.exposure is None:
        return {"exposure_table": Const(np.ones(1, np.float32), "auto-exposure"), "exposure_first": I32(0),
                "exposure_n": I32(0)}
    return {"exposure_table": Const(files.exposure, "auto-exposure"), "exposure_first": I32(files.exposure_first),
            "exposure_n": I32(len(files.exposure))}


def _agx_lut(look: AgxLook) -> dict:
    """The AgX look's curve table (Blender's Punchy, see clfx_color.h), or a 2-entry identity."""
    table = PUNCHY_LOG_CURVE if look is AgxLook.Punchy else (0.0, 1.0)
    return {"agx_lut": Const(np.asarray(table, np.float32), "AgX look curve"), "agx_lut_n": I32(len(table))}


def _is_full_res_depth(ctx: PassContext) -> bool:
    """The composite reads ``depth`` as a guide only when it is a float32 image at the frame size."""
    d = ctx.desc("depth")
    return d is not None and d.dtype == "float32" and (d.width, d.height) == (ctx.width, ctx.height)
