"""``motion_blur.*``: MotionBlurPass's settings (clfx/kernels/motion_blur.cl states the filter)."""
from __future__ import annotations

from dataclasses import dataclass

from clfx.config.fields import Validated, setting

#: where the exposure lies: centred on the frame's time, or ending at it
SHUTTER_POSITIONS = ("centred", "trailing")


@dataclass
class MotionBlur(Validated):
    """Motion blur from the renderer's motion vectors (MotionBlurPass: McGuire et al.'s reconstruction filter),
    after depth of field and before lens distortion and bloom. The vectors are read as the ``motion`` role says
    (``--motion``, ``--motion-convention``: now minus before, in pixels)."""

    enabled: bool = setting(False, "blur along the motion vectors (MotionBlurPass; needs the motion role)",
                            flag="motion-blur")
    shutter: float = setting(0.5, "the exposure as a fraction of a frame, centred on it (0.5: a 180-degree shutter; "
                             "Blender's Vector Blur 'Factor')", lo=0, hi=4, flag="mb-shutter")
    position: str = setting("centred", "centred: the exposure is centred on the frame's time (streaks both ways); "
                            "trailing: it ends there (streaks behind what moves)", kind="choice",
                            choices=SHUTTER_POSITIONS, flag="mb-shutter-position")
    samples: int = setting(16, "taps along each pixel's neighbourhood's longest motion", lo=2, hi=128,
                           flag="mb-samples")
    min_speed: float = setting(0.0, "streaks shorter than this are not blurred", unit="px", lo=0, hi=1024,
                               flag="mb-min-speed")
    max_speed: float = setting(64.0, "streaks are shortened to this (it sets the filter's tile: half of it)",
                               unit="px", lo=1, hi=512, flag="mb-max-speed")
    vector_frames: float = setting(1.0, "the frames the vectors span: 1 for Blender's Vector pass and Arnold's "
                                   "motionvector over a frame, 0.5 for vectors written over a half-frame shutter",
                                   lo=1e-3, hi=16, flag="mb-vector-frames")

    def scale(self) -> float:
        """The half-streak per unit of the motion vector: shutter / vector_frames / 2."""
        return self.shutter / self.vector_frames / 2.0

    def tile(self) -> int:
        """The filter's tile size: the longest half-streak, rounded up."""
        return max(1, int(-(-self.max_speed // 2)))
