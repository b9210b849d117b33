"""OutlinePass: an outline of ``outline_width`` px around the selection, blended over an image (outline.cl)."""
from __future__ import annotations

import numpy as np

from clfx.graph import F4, I32, Buf, Const, Out, Pass, Read, Resource, Step
from clfx.plan import PassContext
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

    label = "the outline"
    if_missing = ("--no-outline",)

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
        img, sel, out = ctx.desc(self.image), ctx.desc(self.source), ctx.output_desc(self.image)
        opts = img.build_defines("IMG") + sel.build_defines("MASK") + out.build_defines("OUT") + (
            f"-DFROM_IDS={int(bool(s.outline_select))}",)
        args = {"img": Buf(self.image), "sel": Buf(self.source),
                "ids": Const(np.asarray(s.outline_select or (0,), np.float32), "outline ids"),
                "n_ids": I32(len(s.outline_select)), "w": I32(img.width), "h": I32(img.height),
                "out": Out(self.image), "width": I32(s.outline_width), "colour": F4(*s.outline_color)}
        return [Step("outline_draw", (img.width, img.height), args, kernel_file="outline.cl", options=opts)]
