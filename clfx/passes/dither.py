"""DitherPass: the 8-bit output dither as a pass of its own (dither.cl)."""
from __future__ import annotations

from clfx.graph import F32, FRAME, I32, U32, Buf, Out, Pass, Read, Resource, Step
from clfx.plan import PassContext
from clfx.settings import GraphicsSettings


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
        args = {"img": Buf(self.image), "out": Out(self.image), "w": I32(src.width), "h": I32(src.height),
                "levels": F32(255.0), "frame": FRAME, "seed": U32(self.settings.noise_seed)}
        return [Step("dither_apply", (src.width, src.height), args, kernel_file="dither.cl", options=opts)]
