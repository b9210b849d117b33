"""OutlinePass: an outline of ``outline_width`` px around the selection, blended over an image (outline.cl)."""
from __future__ import annotations

import numpy as np
import pyopencl as cl
import pyopencl.cltypes as cltypes

from clfx.graph import Pass, PassContext, Read, Resource, Step
from clfx.settings import GraphicsSettings


class OutlinePass(Pass):
    """Reads ``selection_mask`` (selected where > 0.5), or ``object_id`` when ``outline_select`` lists ids, and
    draws ``outline_color`` (RGBA, alpha-blended) on ``image`` (default ``output``) where the disc-dilated
    selection is set and the pixel itself is not. Writes a new version of ``image``."""

    def __init__(self, settings: GraphicsSettings, image: str = "output", dtype: str = "float32",
                 name: str | None = None) -> None:
        super().__init__(name)
        self.settings = settings
        self.image = image
        self.writes = (Resource(image, 4, dtype),)

    @property
    def enabled(self) -> bool:
        return bool(self.settings.outline_enabled)

    @property
    def source(self) -> str:
        return "object_id" if self.settings.outline_select else "selection_mask"

    @property
    def reads(self) -> tuple[Read, ...]:
        return (Read(self.image, channels=(4,)), Read(self.source, channels=(1,)))

    def steps(self, ctx: PassContext) -> list[Step]:
        s = self.settings
        ids = np.asarray(s.outline_select or (0,), np.float32)
        self._ids = cl.Buffer(ctx.runtime.context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR, hostbuf=ids)
        img, sel, out = ctx.desc(self.image), ctx.desc(self.source), ctx.output_desc(self.image)
        opts = img.build_defines("IMG") + sel.build_defines("MASK") + out.build_defines("OUT") + (
            f"-DFROM_IDS={int(bool(s.outline_select))}",)
        args = [ctx.buffer(self.image), ctx.buffer(self.source), self._ids, np.int32(len(s.outline_select)),
                np.int32(img.width), np.int32(img.height), ctx.output(self.image), np.int32(s.outline_width),
                cltypes.make_float4(*s.outline_color)]
        return [Step("outline_draw", (img.width, img.height), args, kernel_file="outline.cl", options=opts)]
