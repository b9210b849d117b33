"""SsaoPass: ambient occlusion (ssao.cl) by GTAO or the original design's normal-oriented hemisphere; its blur (the
edge-aware denoise of both) is in bilateral.py."""
from __future__ import annotations

import numpy as np

from clfx.graph import F32, I32, U32, Cam, Const, Out, Resource, Step
from clfx.passes.view import DEPTH, NORMALS, ScreenSpacePass
from clfx.plan import PassContext
from clfx.settings import SsaoMethod

#: seed of the SSAO hemisphere kernel (fixed, so every run and device uses the same vectors)
SSAO_KERNEL_SEED = 0x55A0


def ssao_kernel(n: int, seed: int = SSAO_KERNEL_SEED) -> np.ndarray:
    """The SSAO hemisphere: ``n`` float4 vectors (xyz, w = 0) with z >= 0 in tangent space.

    Directions are uniform in the upper half cube, normalised, given a uniform random length, then scaled
    by lerp(0.1, 1, (i/n)^2) so most samples fall close to the shaded point.
    """
    rng = np.random.default_rng(seed)
    v = rng.uniform((-1.0, -1.0, 0.0), (1.0, 1.0, 1.0), size=(n, 3))
    v /= np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-9)
    v *= rng.uniform(0.0, 1.0, size=(n, 1))
    i = np.arange(n, dtype=np.float64) / n
    v *= (0.1 + 0.9 * i * i)[:, None]
    out = np.zeros((n, 4), np.float32)
    out[:, :3] = v
    return out


class SsaoPass(ScreenSpacePass):
    """SSAO: depth, normals -> ``ssao_raw`` (visibility, 1 channel float16); sky pixels are 1.

    ``ssao_method`` gtao (default): ``ssao_slices`` x ``ssao_steps`` horizon samples within the AO distance
    ``ssao_radius`` (``ssao_falloff``, ``ssao_thickness``; see ssao.cl). hemisphere: ``ssao_sample_count``
    kernel vectors (:func:`ssao_kernel`) of radius ``ssao_radius`` with ``ssao_bias``. Both scale the
    occlusion by ``ssao_intensity``. With ``ssao_half_resolution`` the buffer is half size, each pixel
    standing for the full-res pixel under its centre; PostProcess upsamples it depth-aware.
    """

    switch = "ssao_enabled"
    label = "SSAO"
    needs_camera = True
    reads = (DEPTH, NORMALS)

    @property
    def writes(self) -> tuple[Resource, ...]:
        return (Resource("ssao_raw", 1, "float16", 0.5 if self.settings.ssao_half_resolution else 1.0),)

    def steps(self, ctx: PassContext) -> list[Step]:
        s = self.settings
        guides, opts = self.guides(ctx)
        out = ctx.output_desc("ssao_raw")
        if s.ssao_method is SsaoMethod.Bitmask:
            slices = self.per_frame("ssao", s.ssao_slices, least=min(2, s.ssao_slices))
            args = {**guides, "out": Out("ssao_raw"), "ow": I32(out.width), "oh": I32(out.height),
                    "cam": Cam(self.camera, self.name), "radius": F32(s.ssao_radius),
                    "thickness": F32(s.ssao_thickness), "slices": I32(slices), "steps": I32(s.ssao_steps),
                    "intensity": F32(s.ssao_intensity), "background": F32(s.background_depth),
                    "seed": U32(s.noise_seed), "frame_offset": self.frame_offset("ssao")}
            return [Step("ssao_bitmask", (out.width, out.height), args, kernel_file="ssao.cl",
                         options=opts + out.build_defines("OUT") + ("-DSSAO_GTAO=2",))]
        if s.ssao_method is SsaoMethod.Gtao:
            # temporal.split: GTAO keeps 2 slices a frame at least (docs/processing.md: with one its accumulated
            # ratio of sums drifts from the full estimate)
            slices = self.per_frame("ssao", s.ssao_slices, least=min(2, s.ssao_slices))
            args = {**guides, "out": Out("ssao_raw"), "ow": I32(out.width), "oh": I32(out.height),
                    "cam": Cam(self.camera, self.name), "radius": F32(s.ssao_radius), "falloff": F32(s.ssao_falloff),
                    "thickness": F32(s.ssao_thickness), "slices": I32(slices), "steps": I32(s.ssao_steps),
                    "intensity": F32(s.ssao_intensity), "background": F32(s.background_depth),
                    "seed": U32(s.noise_seed), "frame_offset": self.frame_offset("ssao")}
            return [Step("ssao_gtao", (out.width, out.height), args, kernel_file="ssao.cl",
                         options=opts + out.build_defines("OUT") + ("-DSSAO_GTAO=1",))]
        kv = ssao_kernel(self.per_frame("ssao", s.ssao_sample_count, least=4))
        args = {**guides, "kernel_vectors": Const(kv, "ssao hemisphere"), "n_samples": I32(len(kv)),
                "out": Out("ssao_raw"), "ow": I32(out.width), "oh": I32(out.height),
                "cam": Cam(self.camera, self.name), "radius": F32(s.ssao_radius), "bias": F32(s.ssao_bias),
                "intensity": F32(s.ssao_intensity), "background": F32(s.background_depth),
                "seed": U32(s.noise_seed), "frame_offset": self.frame_offset("ssao")}
        return [Step("ssao_compute", (out.width, out.height), args, kernel_file="ssao.cl",
                     options=opts + out.build_defines("OUT") + ("-DSSAO_GTAO=0",))]
