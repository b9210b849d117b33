"""LensDistortionPass: a lens model applied to the scene-linear frame or taken out of it (lens.cl)."""
from __future__ import annotations

from clfx.graph import F32, I32, Buf, Out, Pass, Read, Resource, Step
from clfx.plan import PassContext
from clfx.settings import GraphicsSettings


class LensDistortionPass(Pass):
    """``scene_color`` -> ``scene_color`` through the ``lens`` settings' model (Brown-Conrady or 3DE's classic
    radial terms), distorting (``lens.direction = distort``: CG given the plate's lens) or undistorting, with
    per-channel dispersion and a bilinear or bicubic filter; where the model reaches beyond the frame the output
    is 0. Runs after depth of field and before bloom, with the
    screen-space lighting already composited (the lens bends the finished image)."""

    reads = (Read("scene_color", channels=(4,)),)

    def __init__(self, settings: GraphicsSettings, name: str | None = None) -> None:
        super().__init__(name)
        self.settings = settings
        self.writes = (Resource("scene_color", 4, "float32"),)

    @property
    def enabled(self) -> bool:
        return bool(self.settings.lens.enabled)

    def steps(self, ctx: PassContext) -> list[Step]:
        lens = self.settings.lens
        src, dst = ctx.desc("scene_color"), ctx.output_desc("scene_color")
        opts = src.build_defines("SRC") + dst.build_defines("DST") + (
            f"-DUNDISTORT={int(lens.direction == 'undistort')}", f"-DFILTER={int(lens.filter == 'bicubic')}")
        k1, k2, k3, p1, p2 = lens.coefficients()
        args = {"src": Buf("scene_color"), "dst": Out("scene_color"), "w": I32(ctx.width), "h": I32(ctx.height),
                "k1": F32(k1), "k2": F32(k2), "k3": F32(k3), "p1": F32(p1), "p2": F32(p2),
                "dispersion": F32(lens.dispersion)}
        return [Step("lens_distortion", (ctx.width, ctx.height), args, kernel_file="lens.cl", options=opts)]
