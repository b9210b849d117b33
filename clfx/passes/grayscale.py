"""ComputeGrayscalePass: Rec.709 luminance into R, G and B, alpha kept."""
from __future__ import annotations

from clfx.errors import GraphError
from clfx.graph import I32, Buf, Out, Pass, Read, Resource, Step
from clfx.plan import PassContext


class ComputeGrayscalePass(Pass):
    """``src`` -> ``dst`` with r = g = b = 0.2126 R + 0.7152 G + 0.0722 B (ITU-R BT.709), alpha kept.

    The output has the input's size; ``dtype`` picks its storage (default: the input's).
    """

    def __init__(self, src: str = "input", dst: str = "output", dtype: str = "float32",
                 name: str | None = None) -> None:
        super().__init__(name)
        self.src, self.dst = src, dst
        self.reads = (Read(src, scale=None),)
        self.writes = (Resource(dst, 4, dtype),)

    def steps(self, ctx: PassContext) -> list[Step]:
        s, d = ctx.desc(self.src), ctx.desc(self.dst)
        if (s.width, s.height) != (d.width, d.height):
            raise GraphError(f"pass {self.name} needs {self.src!r} at the frame size; it is {s.width}x{s.height}")
        opts = s.build_defines("SRC") + d.build_defines("DST")
        args = {"src": Buf(self.src), "dst": Out(self.dst), "width": I32(d.width), "height": I32(d.height)}
        return [Step("grayscale_luma", (d.width, d.height), args, kernel_file="grayscale.cl", options=opts)]
