"""Built-in graph passes, one module per kernel stem (``ssao.py`` for ``kernels/ssao.cl``), and the default
chain builder (``configure.py``)."""
from __future__ import annotations

from clfx.passes.bilateral import SsaoBlurPass, SsgiBlurPass, SsrBlurPass
from clfx.passes.blit import BlitPass
from clfx.passes.bloom import BloomPass
from clfx.passes.colorspace import ColorSpacePass
from clfx.passes.configure import configure_render_graph, required_inputs
from clfx.passes.demo_scene import DemoScenePass
from clfx.passes.dither import DitherPass
from clfx.passes.dof import DepthOfFieldPass
from clfx.passes.effects import CustomEffectPass, EffectsPass
from clfx.passes.glare import GlarePass
from clfx.passes.grayscale import ComputeGrayscalePass
from clfx.passes.lens import LensDistortionPass
from clfx.passes.motion_blur import MotionBlurPass
from clfx.passes.normals import NormalsFromDepthPass
from clfx.passes.outline import OutlinePass
from clfx.passes.postprocess import PostProcessPass
from clfx.passes.ssao import SsaoPass
from clfx.passes.ssgi import SsgiPass
from clfx.passes.ssr import SsrPass

__all__ = ["BlitPass", "BloomPass", "ColorSpacePass", "ComputeGrayscalePass", "CustomEffectPass", "DemoScenePass", "DepthOfFieldPass",
           "DitherPass", "EffectsPass", "GlarePass", "LensDistortionPass", "MotionBlurPass", "NormalsFromDepthPass", "OutlinePass", "PostProcessPass", "SsaoBlurPass",
           "SsaoPass", "SsgiBlurPass", "SsgiPass", "SsrBlurPass", "SsrPass", "configure_render_graph",
           "required_inputs"]
