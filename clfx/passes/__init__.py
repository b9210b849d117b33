"""Built-in graph passes, one module per effect family, and the default chain builder."""
from __future__ import annotations

from clfx.passes.blit import BlitPass
from clfx.passes.configure import configure_render_graph
from clfx.passes.demo import DemoScenePass
from clfx.passes.grayscale import ComputeGrayscalePass
from clfx.passes.postprocess import PostProcessPass

__all__ = ["BlitPass", "ComputeGrayscalePass", "DemoScenePass", "PostProcessPass", "configure_render_graph"]
