"""What the screen-space passes share (``clfx_view.h`` on the kernel side): the G-buffer guides they read
and the common base of SSAO, SSGI, SSR and their blurs.

Every such pass reads the G-buffer's ``depth`` (1 channel, float32, linear view depth, full resolution) and
``normals`` (4 channels, view space, full resolution) - declared as :data:`DEPTH` and :data:`NORMALS`, so
the plan refuses anything else with an error naming the pass - and the passes that place pixels in view
space take the frame's pinhole camera (:class:`clfx.camera.Camera`, scaled to the frame when it was given
for another size of the same aspect) as a :class:`clfx.graph.Cam` argument.
"""
from __future__ import annotations

from clfx.camera import Camera
from clfx.graph import F2, I32, Buf, Pass, Read, Scalar
from clfx.plan import PassContext
from clfx.settings import GraphicsSettings
from clfx.temporal import TemporalFrame, accumulates

#: the depth guide: linear view depth, float32, one channel, at the frame size
DEPTH = Read("depth", scale=1.0, channels=(1,), dtype="float32")
#: the normal guide: view-space normals, four channels, at the frame size
NORMALS = Read("normals", scale=1.0, channels=(4,))
#: the lit colour the ray marchers gather, at the frame size
SCENE = Read("scene_color", scale=1.0)


def temporal_active(settings: GraphicsSettings, state: TemporalFrame | None, effect: str) -> bool:
    """Whether ``effect`` ("ssao" or "ssgi") is accumulated over the shot: temporal on, that effect on and chosen,
    and the frame's temporal state given (a :class:`clfx.pipeline.FrameSequence` gives it)."""
    return state is not None and accumulates(settings, effect)


class ScreenSpacePass(Pass):
    """Common part: the settings object (read when the graph is planned), the camera and the on switch;
    :attr:`temporal` is the frame's temporal state, when the frame is part of a sequence."""

    switch = ""  # the GraphicsSettings flag that enables the pass
    temporal: TemporalFrame | None = None

    def frame_offset(self, effect: str) -> Scalar:
        """What turns ``effect``'s noise this frame (a float2): 0, or the frame's own under temporal
        accumulation (clfx.temporal.frame_offset)."""
        if temporal_active(self.settings, self.temporal, effect):
            return F2(*self.temporal.offset)
        return F2(0.0, 0.0)

    def per_frame(self, effect: str, count: int, least: int = 1) -> int:
        """How many of ``count`` samples ``effect`` spends this frame: all, or 1/temporal.split of them (at
        least ``least``) under temporal accumulation."""
        if temporal_active(self.settings, self.temporal, effect):
            return max(least, -(-count // self.settings.temporal.split))
        return count

    def __init__(self, settings: GraphicsSettings, camera: Camera | None = None, name: str | None = None,
                 temporal: TemporalFrame | None = None) -> None:
        """``temporal``: the frame's place in its shot (a FrameSequence's), given when the pass is made."""
        super().__init__(name)
        self.settings = settings
        self.camera = camera
        self.temporal = temporal

    @property
    def enabled(self) -> bool:
        return bool(getattr(self.settings, self.switch))

    @property
    def if_missing(self) -> tuple[str, ...]:
        return (f"--no-{self.switch.removesuffix('_enabled')}",)

    def guides(self, ctx: PassContext) -> tuple[dict, tuple[str, ...]]:
        """The depth and normal guide arguments (``depth, normals, fw, fh``) and the normals' storage defines."""
        args = {"depth": Buf("depth"), "normals": Buf("normals"), "fw": I32(ctx.width), "fh": I32(ctx.height)}
        return args, ctx.desc("normals").build_defines("NORMALS")
