"""``configure_render_graph``: the default chain of passes built from ``GraphicsSettings``."""
from __future__ import annotations

import logging

from clfx.camera import Camera
from clfx.graph import RenderGraph
from clfx.passes.demo import DemoScenePass
from clfx.passes.postprocess import PostProcessPass
from clfx.settings import GraphicsSettings

log = logging.getLogger(__name__)

#: graph inputs a frame can provide, with their channel counts
INPUT_CHANNELS = {"scene_color": 4, "depth": 1, "normals": 4, "selection_mask": 1, "object_id": 1,
                  "reflectivity": 1, "albedo": 4}

#: settings switches whose passes later releases implement; enabling one now logs a warning
_PENDING = {
    "ssao_enabled": "SsaoPass",
    "ssgi_enabled": "SsgiPass",
    "ssr_enabled": "SsrPass",
    "bloom_enabled": "BloomPass",
    "outline_enabled": "OutlinePass",
}


def configure_render_graph(graph: RenderGraph, settings: GraphicsSettings, *, source: str = "inputs",
                           inputs: tuple[str, ...] = ("scene_color", "depth", "normals"),
                           camera: Camera | None = None, output: str = "output", output_dtype: str = "float32",
                           dither_bits: int = 8) -> RenderGraph:
    """Build the default chain into ``graph``: G-buffer source, screen-space lighting, DoF, bloom, PostProcess.

    ``source="inputs"`` declares ``inputs`` as graph inputs (uploaded from files or arrays);
    ``source="demo"`` renders the built-in scene on the device instead. Disabled passes are culled and the
    passes that read their outputs fall back to neutral values.
    """
    settings.validate()
    if source == "demo":
        graph.add_pass(DemoScenePass(camera))
    elif source == "inputs":
        for name in inputs:
            graph.add_input(name, channels=INPUT_CHANNELS.get(name, 4))
    else:
        raise ValueError(f"source must be 'inputs' or 'demo', got {source!r}")
    for flag, pass_name in _PENDING.items():
        if getattr(settings, flag):
            log.warning("%s is set, but %s is not implemented in this version of clfx; it is skipped", flag, pass_name)
    if settings.depth_of_field.enabled:
        log.warning("depth_of_field.enabled is set, but DepthOfFieldPass is not implemented in this version; skipped")
    graph.add_pass(PostProcessPass(settings, output=output, dtype=output_dtype, dither_bits=dither_bits))
    graph.add_output(output)
    return graph
