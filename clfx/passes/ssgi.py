"""SsgiPass: screen-space global illumination by cosine-weighted ray marching (ssgi.cl); its blur is in
bilateral.py."""
from __future__ import annotations

from clfx.graph import F32, I32, U32, Buf, Cam, Out, Resource, Step
from clfx.passes.view import DEPTH, NORMALS, SCENE, ScreenSpacePass
from clfx.plan import PassContext
from clfx.settings import SsgiMethod


class SsgiPass(ScreenSpacePass):
    """Screen-space GI at half resolution: scene_color, depth, normals -> ``ssgi_raw`` (RGB light, 4 ch).

    ``ssgi_method`` rays: ``ssgi_ray_count`` cosine-weighted rays of ``ssgi_max_steps`` steps up to ``ssgi_radius``,
    hits within ``ssgi_thickness``; front-facing hits gather scene_color. bitmask: ``ssgi_slices`` x ``ssgi_steps``
    samples within ``ssgi_radius``, occluders ``ssgi_thickness`` thick, each lighting the sectors it is first to
    occlude (ssgi.cl). Sky pixels are 0.
    """

    switch = "ssgi_enabled"
    label = "SSGI"
    needs_camera = True
    reads = (SCENE, DEPTH, NORMALS)
    writes = (Resource("ssgi_raw", 4, "float32", 0.5),)

    def steps(self, ctx: PassContext) -> list[Step]:
        s = self.settings
        guides, opts = self.guides(ctx)
        opts += ctx.desc("scene_color").build_defines("SCENE")
        out = ctx.output_desc("ssgi_raw")
        if s.ssgi_method is SsgiMethod.Bitmask:
            args = {"scene": Buf("scene_color"), **guides, "out": Out("ssgi_raw"), "ow": I32(out.width),
                    "oh": I32(out.height), "cam": Cam(self.camera, self.name), "radius": F32(s.ssgi_radius),
                    "thickness": F32(s.ssgi_thickness),
                    "slices": I32(self.per_frame("ssgi", s.ssgi_slices, least=min(2, s.ssgi_slices))),
                    "steps": I32(s.ssgi_steps), "background": F32(s.background_depth), "seed": U32(s.noise_seed),
                    "frame_offset": self.frame_offset("ssgi")}
            return [Step("ssgi_bitmask", (out.width, out.height), args, kernel_file="ssgi.cl",
                         options=opts + out.build_defines("OUT"))]
        args = {"scene": Buf("scene_color"), **guides, "out": Out("ssgi_raw"), "ow": I32(out.width),
                "oh": I32(out.height), "cam": Cam(self.camera, self.name), "radius": F32(s.ssgi_radius),
                "thickness": F32(s.ssgi_thickness), "ray_count": I32(self.per_frame("ssgi", s.ssgi_ray_count)),
                "max_steps": I32(s.ssgi_max_steps), "background": F32(s.background_depth),
                "seed": U32(s.noise_seed), "frame_offset": self.frame_offset("ssgi")}
        return [Step("ssgi_compute", (out.width, out.height), args, kernel_file="ssgi.cl",
                     options=opts + out.build_defines("OUT"))]
