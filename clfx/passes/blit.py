"""BlitPass: copy one image, with optional bilinear resample and format change."""
from __future__ import annotations

import numpy as np

from clfx.graph import Pass, PassContext, Read, Resource, Step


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
            args = [ctx.buffer(self.src), ctx.output(self.dst), np.int32(d.width), np.int32(d.height)]
            return [Step("blit_copy", (d.width, d.height), args, kernel_file="blit.cl", options=opts)]
        args = [ctx.buffer(self.src), np.int32(s.width), np.int32(s.height),
                ctx.output(self.dst), np.int32(d.width), np.int32(d.height)]
        return [Step("blit_resample", (d.width, d.height), args, kernel_file="blit.cl", options=opts)]
