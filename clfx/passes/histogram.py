"""LuminanceHistogramPass: the luminance histogram of a frame (histogram.cl), for shot analysis (clfx.shot)."""
from __future__ import annotations

from clfx.graph import F32, I32, Buf, Out, Pass, Read, Resource, Step
from clfx.plan import PassContext


class LuminanceHistogramPass(Pass):
    """``src`` -> ``dst``: ``bins`` counts of log2 Rec.709 luminance over [lo, hi) (black, negative and
    non-finite pixels in bin 0), stored as uint32 bits in a (bins x 1) float32 resource: read it back with
    ``.view(numpy.uint32)``."""

    label = "luminance histogram"

    def __init__(self, bins: int, lo: float, hi: float, src: str = "scene_color", dst: str = "luma_histogram",
                 name: str | None = None) -> None:
        super().__init__(name)
        if not 1 <= bins <= 256:
            raise ValueError(f"bins must be within 1..256; got {bins}")
        self.bins, self.lo, self.hi = int(bins), float(lo), float(hi)
        self.src, self.dst = src, dst
        self.reads = (Read(src, scale=None),)
        self.writes = (Resource(dst, 1, "float32", size=(self.bins, 1)),)

    def steps(self, ctx: PassContext) -> list[Step]:
        s = ctx.desc(self.src)
        opts = s.build_defines("SRC")
        clear = Step("histogram_clear", (self.bins, 1), {"counts": Out(self.dst), "bins": I32(self.bins)},
                     kernel_file="histogram.cl", options=opts)
        count = Step("luma_histogram", (s.width, s.height),
                     {"colour": Buf(self.src), "w": I32(s.width), "h": I32(s.height), "counts": Out(self.dst),
                      "bins": I32(self.bins), "lo": F32(self.lo), "hi": F32(self.hi)},
                     kernel_file="histogram.cl", options=opts)
        return [clear, count]
