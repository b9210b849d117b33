"""SsrPass: screen-space reflections by a perspective-correct ray march with bisection (ssr.cl); its blur
is in bilateral.py."""
from __future__ import annotations

import numpy as np

from clfx.graph import F32, I32, Buf, Cam, Const, Out, Read, Resource, Step
from clfx.passes.view import DEPTH, NORMALS, SCENE, ScreenSpacePass
from clfx.plan import PassContext


class SsrPass(ScreenSpacePass):
    """Screen-space reflections: scene_color, depth, normals -> ``ssr_raw`` = (hit colour, confidence).

    Steps of at least ``ssr_stride`` px (longer where ``ssr_max_steps`` would not reach the end of the
    clipped ray), up to ``ssr_max_distance``; hits within
    ``ssr_thickness``, 6 bisection steps, back faces rejected; confidence fades between ``ssr_fade_start``
    and ``ssr_fade_end`` towards the screen edge and over the second half of ``ssr_max_distance``.
    With ``ssr_half_resolution`` the buffer is half size (each pixel marches from its centre; the blur runs
    there and PostProcess upsamples depth-aware).
    With an ``environment`` (a lat-long map in the camera's world space; the demo has its sky) and a
    ``reflectivity`` input, the reflection falls back to it where the march finds less:
    (conf * hit + (1 - conf) * env, 1).
    """

    switch = "ssr_enabled"
    label = "SSR"
    needs_camera = True
    reads = (SCENE, DEPTH, NORMALS, Read("environment", optional=True, channels=(4,)),
             Read("reflectivity", optional=True, channels=(1,)))

    @property
    def writes(self) -> tuple[Resource, ...]:
        return (Resource("ssr_raw", 4, "float32", 0.5 if self.settings.ssr_half_resolution else 1.0),)

    def steps(self, ctx: PassContext) -> list[Step]:
        s = self.settings
        guides, opts = self.guides(ctx)
        opts += ctx.desc("scene_color").build_defines("SCENE") + ctx.output_desc("ssr_raw").build_defines("OUT")
        # the fallback needs a reflectivity: without one PostProcess mixes every surface by the SSR confidence,
        # and a confidence of 1 everywhere would turn every surface into a mirror of the sky
        use_env = ctx.has("environment") and ctx.has("reflectivity")
        env = ctx.desc("environment")
        opts += (f"-DHAS_ENV={int(use_env)}",) + (env.build_defines("ENV") if env else ("-DENV_CH=4", "-DENV_HALF=0"))
        env_w, env_h = ctx.size_args("environment")
        raw = ctx.output_desc("ssr_raw")
        args = {"scene": Buf("scene_color"), **guides, "out": Out("ssr_raw"), "ow": I32(raw.width),
                "oh": I32(raw.height), "cam": Cam(self.camera, self.name),
                "max_steps": I32(s.ssr_max_steps), "stride": F32(s.ssr_stride),
                "max_distance": F32(s.ssr_max_distance), "thickness": F32(s.ssr_thickness),
                "fade_start": F32(s.ssr_fade_start), "fade_end": F32(s.ssr_fade_end),
                "background": F32(s.background_depth), "env": Buf("environment"), "env_w": env_w, "env_h": env_h,
                "c2w": Const(self._camera_to_world(ctx), "camera to world")}
        return [Step("ssr_compute", (raw.width, raw.height), args, kernel_file="ssr.cl", options=opts)]

    def _camera_to_world(self, ctx: PassContext) -> np.ndarray:
        """The camera's row-major 4x4 camera-to-world (identity without a camera: the ``cam`` argument then
        reports the missing camera)."""
        if self.camera is None:
            return np.eye(4, dtype=np.float32).reshape(-1)
        return Cam(self.camera, self.name).camera_for(ctx.width, ctx.height).c2w_array()
