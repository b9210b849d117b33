"""PostProcessPass: compositing of the lighting buffers, tonemapping, grading and display encoding."""
from __future__ import annotations

import numpy as np

from clfx.graph import FRAME, Pass, PassContext, Read, Resource, Step
from clfx.passes.screen_space import is_full_res_depth
from clfx.settings import GraphicsSettings

#: optional inputs: resource name -> kernel define prefix
OPTIONAL_INPUTS = {"ssgi": "SSGI", "ssr": "SSR", "reflectivity": "REFLECTIVITY", "ssao": "SSAO", "bloom": "BLOOM",
                   "albedo": "ALBEDO"}


class PostProcessPass(Pass):
    """Final tonemapping and compositing (guide/passes.md section 4, steps 1-10), one fused kernel.

    Reads ``scene_color`` (full resolution, RGBA) and, when the graph has them, ``ssgi`` (times an optional
    ``albedo``), ``ssr`` (+ a 1-channel ``reflectivity``), ``ssao`` (visibility) and ``bloom``. When the graph
    has ``depth`` (full-res float32), half-resolution ``ssgi`` and ``ssao`` are upsampled depth-aware (joint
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

    reads = (Read("scene_color", scale=1.0, channels=(4,)),) + tuple(
        Read(n, optional=True, channels=(1,) if n in ("ssao", "reflectivity") else None) for n in OPTIONAL_INPUTS
    ) + (Read("depth", optional=True, channels=(1,)),)

    def __init__(self, settings: GraphicsSettings, output: str = "output", dtype: str = "float32",
                 dither_bits: int = 8, name: str | None = None, linear: bool = False) -> None:
        super().__init__(name)
        self.linear = linear
        self.settings = settings
        self.output = output
        self.writes = (Resource(output, 4, dtype),)
        self.dither_bits = dither_bits

    def steps(self, ctx: PassContext) -> list[Step]:
        s, g = self.settings, self.settings.color_grading
        opts = ctx.desc("scene_color").build_defines("SCENE") + ctx.desc(self.output).build_defines("OUT")
        args: list = [ctx.buffer("scene_color"), np.int32(ctx.width), np.int32(ctx.height)]
        for name, prefix in OPTIONAL_INPUTS.items():
            opts += ctx.defines(name, prefix)
            args += [ctx.buffer(name), *ctx.size_args(name)]
        depth = is_full_res_depth(ctx)  # only a full-res float32 depth guides the upsample
        opts += (f"-DHAS_DEPTH={int(depth)}",)
        args += [ctx.buffer("depth") if depth else ctx.buffer("scene_color"),
                 *ctx.size_args("depth"), np.float32(s.background_depth)]
        dither = g.dither and self.dither_bits == 8 and not self.linear
        args += [
            ctx.output(self.output),
            np.float32(s.ssgi_intensity), np.float32(s.ssr_intensity), np.float32(s.bloom_intensity),
            np.float32(2.0 ** g.exposure),
            np.int32(g.tonemap_algorithm.kernel_id), np.float32(g.white_point), np.int32(g.agx_look.kernel_id),
            np.float32(g.saturation), np.float32(g.contrast), np.float32(g.brightness),
            np.float32(0.0 if g.gamma is None else 1.0 / g.gamma),
            np.float32(255.0 if dither else 0.0), FRAME, np.uint32(s.noise_seed),
            np.int32(1 if s.ssao_visualization else 0), np.int32(1 if self.linear else 0),
        ]
        return [Step("postprocess_composite", ctx.grid(), args, kernel_file="postprocess.cl", options=opts)]


class DitherPass(Pass):
    """The 8-bit output dither as a pass of its own: configure_render_graph puts it last when effects or the
    outline draw on the display image after PostProcess (which then does not dither), so quantisation noise
    is the very last thing added. Same noise as PostProcess's: hashed from pixel, frame and ``noise_seed``."""

    def __init__(self, settings: GraphicsSettings, image: str = "output", dtype: str = "float32",
                 name: str | None = None) -> None:
        super().__init__(name)
        self.settings = settings
        self.image = image
        self.reads = (Read(image, channels=(4,)),)
        self.writes = (Resource(image, 4, dtype),)

    @property
    def enabled(self) -> bool:
        return bool(self.settings.color_grading.dither)

    def steps(self, ctx: PassContext) -> list[Step]:
        src, dst = ctx.desc(self.image), ctx.output_desc(self.image)
        opts = src.build_defines("IMG") + dst.build_defines("OUT")
        args = [ctx.buffer(self.image), ctx.output(self.image), np.int32(src.width), np.int32(src.height),
                np.float32(255.0), FRAME, np.uint32(self.settings.noise_seed)]
        return [Step("dither_apply", (src.width, src.height), args, kernel_file="dither.cl", options=opts)]
