"""ColorSpacePass: colour inputs from their colour space into the working space, by OpenColorIO's 3x3 matrix."""
from __future__ import annotations

import numpy as np

from clfx.color import space_matrix
from clfx.graph import I32, Buf, Const, Out, Pass, Read, Resource, Step
from clfx.plan import PassContext
from clfx.settings import GraphicsSettings


class ColorSpacePass(Pass):
    """``image`` (scene_color, albedo) from ``settings.color_management.input_colorspace`` into the working space.

    The matrix comes from the OCIO config (:func:`clfx.color.space_matrix`), which refuses a transform that is
    not linear and invertible. The pass is culled when no input space is set or it is the working space.
    """

    def __init__(self, settings: GraphicsSettings, image: str = "scene_color", source: str | None = None,
                 name: str | None = None) -> None:
        super().__init__(name or f"ColorSpacePass:{image}")
        self.settings, self.image = settings, image
        self.source = source  # the space of ``image`` when it is not the settings' input space (the demo's)
        self.reads = (Read(image),)
        self.writes = (Resource(image, 4, "float32"),)

    @property
    def enabled(self) -> bool:
        src, cm = self.source_space, self.settings.color_management
        if not src or src.lower() == cm.working_space.lower():
            return False
        return not np.allclose(self.matrix(), np.eye(3), rtol=0, atol=1e-7)

    @property
    def source_space(self) -> str | None:
        return self.source or self.settings.color_management.input_colorspace

    def matrix(self) -> np.ndarray:
        cm = self.settings.color_management
        return space_matrix(self.source_space, cm.working_space, cm.config)

    def steps(self, ctx: PassContext) -> list[Step]:
        s, d = ctx.desc(self.image), ctx.output_desc(self.image)
        opts = s.build_defines("SRC") + d.build_defines("DST")
        args = {"src": Buf(self.image), "dst": Out(self.image), "width": I32(s.width), "height": I32(s.height),
                "m": Const(self.matrix().astype(np.float32).ravel(), "colour matrix")}
        return [Step("color_matrix", (s.width, s.height), args, kernel_file="colorspace.cl", options=opts)]
