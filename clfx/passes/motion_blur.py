"""MotionBlurPass: motion blur from motion vectors by McGuire et al.'s reconstruction filter (motion_blur.cl)."""
from __future__ import annotations

from clfx.graph import F32, I32, U32, Buf, Out, Read, Resource, Step
from clfx.passes.inplace import SceneColorPass
from clfx.plan import PassContext


class MotionBlurPass(SceneColorPass):
    """``scene_color``, ``depth``, ``motion`` -> ``scene_color`` blurred along the motion: the longest half-streak
    per tile of ``motion_blur.tile()`` px (``mb_tiles``) and of each tile's 3x3 neighbours (``mb_neighbours``),
    then ``motion_blur.samples`` depth-weighted taps along the neighbourhood's motion (the formulas are in
    motion_blur.cl). Runs after depth of field, before lens distortion (the vectors are in the undistorted
    frame's pixels) and bloom; needs the ``motion`` role."""

    label = "motion blur"
    reads = (Read("scene_color", channels=(4,)), Read("depth", channels=(1,)), Read("motion", channels=(2,)))

    @property
    def enabled(self) -> bool:
        return bool(self.settings.motion_blur.enabled)

    def _tiles(self, width: int, height: int) -> tuple[int, int, int]:
        k = self.settings.motion_blur.tile()
        return k, -(-width // k), -(-height // k)

    def internal_resources(self, width: int, height: int) -> tuple[Resource, ...]:
        _, tw, th = self._tiles(width, height)
        return (Resource("mb_tiles", 2, "float32", size=(tw, th)), Resource("mb_neighbours", 2, "float32", size=(tw, th)))

    def steps(self, ctx: PassContext) -> list[Step]:
        mb = self.settings.motion_blur
        k, tw, th = self._tiles(ctx.width, ctx.height)
        speed = {"scale": F32(mb.scale()), "min_speed": F32(mb.min_speed), "max_speed": F32(mb.max_speed)}
        opts = ctx.desc("scene_color").build_defines("SRC") + ctx.output_desc("scene_color").build_defines("DST")
        w, h = I32(ctx.width), I32(ctx.height)
        return [
            Step("mb_tile_max", (tw, th), {"motion": Buf("motion"), "w": w, "h": h, "tiles": Out("mb_tiles"),
                                           "tw": I32(tw), "th": I32(th), "k": I32(k), **speed},
                 kernel_file="motion_blur.cl", options=opts),
            Step("mb_neighbor_max", (tw, th), {"tiles": Buf("mb_tiles"), "neighbours": Out("mb_neighbours"),
                                               "tw": I32(tw), "th": I32(th)},
                 kernel_file="motion_blur.cl", options=opts),
            Step("mb_gather", (ctx.width, ctx.height),
                 {"src": Buf("scene_color"), "depth": Buf("depth"), "motion": Buf("motion"),
                  "neighbours": Buf("mb_neighbours"), "dst": Out("scene_color"), "w": w, "h": h, "tw": I32(tw),
                  "k": I32(k), **speed, "samples": I32(mb.samples),
                  "background": F32(self.settings.background_depth), "seed": U32(self.settings.noise_seed),
                  "trailing": I32(int(mb.position == "trailing"))},
                 kernel_file="motion_blur.cl", options=opts),
        ]
