"""SsaoTemporalPass and SsgiTemporalPass: temporal accumulation of the SSAO / SSGI results (temporal.cl).

Each comes after its pass's blur: it reads the frame's denoised buffer (``ssao``, ``ssgi``: still the frame's
own result, a function of its inputs alone) and writes the accumulated one under the same name (what
PostProcess reads), averaging it with the results of the earlier frames in its ring; the frame's own result
goes into the ring. (Accumulating after the spatial denoise, as XeGTAO does, flickers less than before it: a
reprojected pixel that lands on the neighbour of last frame's does not bring that neighbour's raw noise.)
What a frame may average - which earlier frames, in
which ring slots, with which cameras - is a :class:`clfx.temporal.TemporalFrame` the caller gives (a
:class:`clfx.pipeline.FrameSequence` keeps it); without one (a single frame) the passes are culled. With a
``motion`` input (a renderer's motion vectors) the pixels are followed back along them instead of the cameras.
"""
from __future__ import annotations

import math

from clfx.graph import F32, I32, Buf, Cam, Const, Out, Read, Resource, Ring, Step
from clfx.passes.view import DEPTH, NORMALS, ScreenSpacePass, temporal_active
from clfx.plan import PassContext

#: a renderer's motion vectors (2 channels: pixels from the previous frame's position, x right, y down), optional
MOTION = Read("motion", optional=True, scale=1.0, channels=(2,))


class TemporalPass(ScreenSpacePass):
    """Accumulate ``src`` over the ring (see the module docstring); the first enabled one also stores the
    frame's guide (depth and normal) into the shared guide ring."""

    effect = ""
    src = ""
    stores_guide = True

    @property
    def enabled(self) -> bool:
        return temporal_active(self.settings, self.temporal, self.effect)

    @property
    def reads(self) -> tuple[Read, ...]:
        return (Read(self.src), DEPTH, NORMALS, MOTION)

    def out_resource(self) -> Resource:
        raise NotImplementedError

    @property
    def writes(self) -> tuple[Resource, ...]:
        return (self.out_resource(),)

    def steps(self, ctx: PassContext) -> list[Step]:
        s, st = self.settings, self.temporal
        guides, opts = self.guides(ctx)
        src = ctx.desc(self.src)
        out = ctx.output_desc(self.src)
        slots = st.slots
        guide_ring = Ring("temporal_guide", slots * ctx.width * ctx.height * 8)
        ring = Ring(f"temporal_{self.effect}", slots * src.width * src.height * src.channels * 2)
        motion = {}
        if ctx.has("motion"):  # a renderer's motion vectors: follow them instead of the cameras
            motion = {"motion": Buf("motion"), "motion_ring": Ring("temporal_motion", slots * ctx.width * ctx.height * 4)}
            opts += ("-DMOTION=1",) + ctx.desc("motion").build_defines("MOTION")
        else:
            opts += ("-DMOTION=0",)
        steps = []
        if self.stores_guide:
            steps.append(Step("temporal_store_guide", (ctx.width, ctx.height),
                              {"depth": guides["depth"], "normals": guides["normals"], "fw": guides["fw"],
                               "fh": guides["fh"], "guide_ring": guide_ring, "slot": I32(st.slot), **motion},
                              kernel_file="temporal.cl", options=opts + src.build_defines("SRC") +
                              out.build_defines("OUT")))
        cam = Cam(self.camera, self.name).camera_for(ctx.width, ctx.height)
        t = s.temporal
        args = {"src": Buf(self.src), **guides, "out": Out(self.src), "ow": I32(out.width), "oh": I32(out.height),
                "cam": Cam(cam, self.name), "ring": ring, "guide_ring": guide_ring,
                "table": Const(st.table(cam), "temporal history"), "n_entries": I32(len(st.history)),
                "slot": I32(st.slot),
                "depth_tol": F32(t.motion_depth_tolerance if motion else t.depth_tolerance),
                "cos_tol": F32(math.cos(math.radians(t.normal_tolerance))), "clip": F32(t.clip),
                "background": F32(s.background_depth),
                **({"motion": motion["motion"], "motion_ring": motion["motion_ring"]} if motion else {})}
        steps.append(Step("temporal_accumulate", (out.width, out.height), args, kernel_file="temporal.cl",
                          options=opts + src.build_defines("SRC") + out.build_defines("OUT")))
        return steps


class SsaoTemporalPass(TemporalPass):
    """``ssao`` accumulated over the shot (1 channel float16, SSAO's resolution)."""

    switch = "ssao_enabled"
    label = "SSAO"
    needs_camera = True
    effect, src = "ssao", "ssao"

    def out_resource(self) -> Resource:
        return Resource("ssao", 1, "float16", 0.5 if self.settings.ssao_half_resolution else 1.0)


class SsgiTemporalPass(TemporalPass):
    """``ssgi`` accumulated over the shot (4 channels float32, half resolution); it stores the guide when SSAO is
    not accumulated."""

    switch = "ssgi_enabled"
    label = "SSGI"
    needs_camera = True
    effect, src = "ssgi", "ssgi"

    @property
    def stores_guide(self) -> bool:  # type: ignore[override]
        return not temporal_active(self.settings, self.temporal, "ssao")

    def out_resource(self) -> Resource:
        return Resource("ssgi", 4, "float32", 0.5)
