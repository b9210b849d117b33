"""SsrPass: screen-space reflections by a perspective-correct ray march with bisection (ssr.cl); its blur
is in bilateral.py."""
from __future__ import annotations

from clfx.graph import F32, I32, Buf, Cam, Out, Resource, Step
from clfx.passes.view import DEPTH, NORMALS, SCENE, ScreenSpacePass
from clfx.plan import PassContext


class SsrPass(ScreenSpacePass):
    """Screen-space reflections: scene_color, depth, normals -> ``ssr_raw`` = (hit colour, confidence).

    ``ssr_stride`` px steps, at most ``ssr_max_steps`` and ``ssr_max_distance``; hits within
    ``ssr_thickness``, 6 bisection steps, back faces rejected; confidence fades between ``ssr_fade_start``
    and ``ssr_fade_end`` towards the screen edge and over the second half of ``ssr_max_distance``.
    """

    switch = "ssr_enabled"
    label = "SSR"
    needs_camera = True
    reads = (SCENE, DEPTH, NORMALS)
    writes = (Resource("ssr_raw", 4, "float32"),)

    def steps(self, ctx: PassContext) -> list[Step]:
        s = self.settings
        guides, opts = self.guides(ctx)
        opts += ctx.desc("scene_color").build_defines("SCENE") + ctx.output_desc("ssr_raw").build_defines("OUT")
        args = {"scene": Buf("scene_color"), **guides, "out": Out("ssr_raw"), "cam": Cam(self.camera, self.name),
                "max_steps": I32(s.ssr_max_steps), "stride": F32(s.ssr_stride),
                "max_distance": F32(s.ssr_max_distance), "thickness": F32(s.ssr_thickness),
                "fade_start": F32(s.ssr_fade_start), "fade_end": F32(s.ssr_fade_end),
                "background": F32(s.background_depth)}
        return [Step("ssr_compute", ctx.grid(), args, kernel_file="ssr.cl", options=opts)]
