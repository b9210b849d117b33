"""``glare.*``: GlarePass's settings (clfx/kernels/glare.cl states the formulas)."""
from __future__ import annotations

from dataclasses import dataclass

from clfx.config.fields import Validated, setting

#: Blender's Glare node's modes that clfx has (Bloom is BloomPass; Sun Beams is not there)
GLARE_MODES = ("none", "streaks", "simple_star", "ghosts", "fog_glow")
#: the glare's resolution, as Blender's Glare node names it: the frame's, half, a quarter
GLARE_QUALITIES = ("high", "medium", "low")


@dataclass
class Glare(Validated):
    """Glare from the frame's highlights (GlarePass), in the modes of Blender's Glare node, added to the
    scene-linear frame after lens distortion and before bloom."""

    mode: str = setting("none", "none, streaks (N streaks at an angle), simple_star (4 streaks, + or x), ghosts (lens "
                        "ghosts mirrored through the centre) or fog_glow (a wide glow that keeps the highlights' "
                        "energy)", kind="choice", choices=GLARE_MODES, flag="glare")
    quality: str = setting("medium", "the glare's resolution: high (the frame's), medium (half) or low (a quarter)",
                           kind="choice", choices=GLARE_QUALITIES, flag="glare-quality")
    threshold: float = setting(1.0, "luminance above which a pixel glares", lo=0, hi=1e6, flag="glare-threshold")
    smoothness: float = setting(0.1, "soft knee around the threshold (a share of it)", lo=0, hi=1,
                                flag="glare-smoothness")
    maximum: float = setting(0.0, "clamp each channel of the highlights to this (0: no clamp)", lo=0, hi=1e6,
                             flag="glare-maximum")
    strength: float = setting(1.0, "how much of the glare is added", lo=0, hi=100, flag="glare-strength")
    streaks: int = setting(4, "streaks (streaks mode)", lo=1, hi=16, flag="glare-streaks")
    angle: float = setting(0.0, "the first streak's angle, counter-clockwise from +x", unit="degrees", lo=-360,
                           hi=360, flag="glare-angle")
    iterations: int = setting(3, "streak iterations: each reaches 4x as far (streaks, simple_star)", lo=1, hi=5,
                              flag="glare-iterations")
    fade: float = setting(0.9, "how slowly a streak fades (per pixel of its first iteration)", lo=0, hi=0.9999,
                          flag="glare-fade")
    diagonal: bool = setting(True, "simple_star: streaks along the diagonals (x) rather than the axes (+)",
                             flag="glare-diagonal")
    size: float = setting(0.5, "fog_glow: how wide (0 narrow .. 1 the widest, about a frame)", lo=0, hi=1,
                          flag="glare-size")

    def factor(self) -> int:
        """The glare's size as a divisor of the frame's."""
        return {"high": 1, "medium": 2, "low": 4}[self.quality]
