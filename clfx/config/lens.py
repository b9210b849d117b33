"""``lens.*``: the lens model of LensDistortionPass (clfx/kernels/lens.cl states the formulas)."""
from __future__ import annotations

from dataclasses import dataclass

from clfx.config.fields import Validated, setting

#: the models: Brown-Conrady (k1, k2, k3 radial, p1, p2 tangential) and 3DE's classic radial terms
LENS_MODELS = ("brown", "classic")
#: distort: give an undistorted (CG) frame the lens; undistort: take the lens out of a plate
LENS_DIRECTIONS = ("distort", "undistort")
LENS_FILTERS = ("bilinear", "bicubic")


@dataclass
class LensDistortion(Validated):
    """Lens distortion (LensDistortionPass), on the scene-linear frame after depth of field and before bloom.
    Positions are normalised by the frame's half-diagonal about its centre (1 at the corners, y down)."""

    enabled: bool = setting(False, "apply the lens model (LensDistortionPass)", flag="lens-distortion")
    model: str = setting("brown", "brown: Brown-Conrady k1, k2, k3, p1, p2; classic: 3DE's classic model's radial "
                         "terms distortion and quartic", kind="choice", choices=LENS_MODELS, flag="lens-model")
    direction: str = setting("distort", "distort: give an undistorted (CG) frame the lens; undistort: take it out of "
                             "a plate", kind="choice", choices=LENS_DIRECTIONS, flag="lens-direction")
    k1: float = setting(0.0, "Brown-Conrady r^2 coefficient (< 0 barrel, > 0 pincushion)", lo=-2, hi=2,
                        flag="lens-k1")
    k2: float = setting(0.0, "Brown-Conrady r^4 coefficient", lo=-2, hi=2, flag="lens-k2")
    k3: float = setting(0.0, "Brown-Conrady r^6 coefficient", lo=-2, hi=2, flag="lens-k3")
    p1: float = setting(0.0, "Brown-Conrady tangential coefficient (y)", lo=-0.5, hi=0.5, flag="lens-p1")
    p2: float = setting(0.0, "Brown-Conrady tangential coefficient (x)", lo=-0.5, hi=0.5, flag="lens-p2")
    distortion: float = setting(0.0, "classic model: r^2 coefficient", lo=-2, hi=2, flag="lens-c2")
    quartic: float = setting(0.0, "classic model: r^4 coefficient", lo=-2, hi=2, flag="lens-c4")
    dispersion: float = setting(0.0, "per-channel scale: red samples (1 + d), blue (1 - d) of the radius, green as "
                                "is (lateral chromatic aberration)", lo=-0.2, hi=0.2, flag="lens-dispersion")
    filter: str = setting("bicubic", "resampling filter", kind="choice", choices=LENS_FILTERS, flag="lens-filter")
    stmap: str | None = setting(None, "an ST map (Nuke's convention: R = x / width, G = y / height from the bottom) "
                                "to read the frame through instead of the model; the frame's size (turns the pass on)",
                                kind="optstr", flag="stmap", external=True)

    def coefficients(self) -> tuple[float, float, float, float, float]:
        """(k1, k2, k3, p1, p2) of the kernel's Brown-Conrady form; the classic model is its radial part."""
        if self.model == "classic":
            return (self.distortion, self.quartic, 0.0, 0.0, 0.0)
        return (self.k1, self.k2, self.k3, self.p1, self.p2)
