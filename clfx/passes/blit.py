"""BlitPass: copy one image, with optional bilinear resample and format change."""
from __future__ import annotations

from clfx.graph import I32, Buf, Out, Pass, Read, Resource, Step
from clfx.plan import PassContext


class BlitPass(Pass):
    """Copy ``src`` to ``dst`` (seed names: ``input`` -> ``output``).

    ``scale`` or ``size`` resample bilinearly (pixel-centre mapping, edge clamp); ``channels`` and ``dtype``
    change the format (1 -> 4 channels gives (v, v, v, 1), fewer channels keep the first ones). A copy at
    the same size and format is exact.
    """

    def __init__(self, src: str = "input", dst: str = "output", *, scale: float = 1.0,
                 size: tuple[int, int] | None = None, channels: int = 4, dtype: str = "float32",
                 name: str | None = None) -> None:
        super().__init__(name)
        self.src, self.dst = src, dst
        self.reads = (Read(src),)
        self.writes = (Resource(dst, channels, dtype, scale, size),)

    def steps(self, ctx: PassContext) -> list[Step]:
        s, d = ctx.desc(self.src), ctx.desc(self.dst)
        opts = s.build_defines("SRC") + d.build_defines("DST")
        if (s.width, s.height) == (d.width, d.height):
            args = {"src": Buf(self.src), "dst": Out(self.dst), "width": I32(d.width), "height": I32(d.height)}
            return [Step("blit_copy", (d.width, d.height), args, kernel_file="blit.cl", options=opts)]
        args = {"src": Buf(self.src), "sw": I32(s.width), "sh": I32(s.height), "dst": Out(self.dst),
                "dw": I32(d.width), "dh": I32(d.height)}
        return [Step("blit_resample", (d.width, d.height), args, kernel_file="blit.cl", options=opts)]
