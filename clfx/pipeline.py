"""``FrameProcessor``: the default chain for a runtime and settings, compiled once per frame layout.

This is what the CLI and most Python users call. A plan is compiled per (settings, frame size, input
formats, device) and cached; processing a frame then only uploads, enqueues and downloads.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from clfx.camera import Camera
from clfx.graph import CompiledGraph, RenderGraph
from clfx.images import BufferPool
from clfx.passes.configure import configure_render_graph
from clfx.passes.demo import demo_camera
from clfx.settings import GraphicsSettings

log = logging.getLogger(__name__)


@dataclass
class Result:
    """One processed frame: the display image (H, W, 4 float32 in [0, 1]) and any captured intermediates."""

    image: np.ndarray
    intermediates: dict[str, np.ndarray]
    pass_times_ms: dict[str, float]


class FrameProcessor:
    """Run the default chain (``configure_render_graph``) on frames or on the built-in demo scene."""

    def __init__(self, runtime, settings: GraphicsSettings | None = None, dither_bits: int = 8,
                 floor_reflectivity: float = 0.5, linear_output: bool = False) -> None:
        self.runtime = runtime
        self.linear_output = linear_output  # scene-linear output (no display encode), for EXR
        self.floor_reflectivity = floor_reflectivity  # the demo scene's floor
        self.settings = settings or GraphicsSettings()
        self.dither_bits = dither_bits
        self._plans: dict[tuple, CompiledGraph] = {}
        self._pool = BufferPool(runtime)

    def plan(self, width: int, height: int, inputs: tuple[str, ...] | None, camera: Camera | None = None,
             keep: tuple[str, ...] = ()) -> CompiledGraph:
        """The compiled graph for this layout (``inputs=None`` means the demo scene)."""
        self.settings.validate()
        key = (self.settings.cache_key(), width, height, inputs, keep, self.dither_bits, self.floor_reflectivity, self.linear_output,
               None if camera is None else (camera.fx, camera.fy, camera.cx, camera.cy))
        plan = self._plans.get(key)
        if plan is None:
            for old in self._plans.values():
                old.release()
            self._plans.clear()
            graph = RenderGraph()
            if inputs is None:
                configure_render_graph(graph, self.settings, source="demo", camera=camera,
                                       dither_bits=self.dither_bits, floor_reflectivity=self.floor_reflectivity,
                                       linear_output=self.linear_output)
            else:
                configure_render_graph(graph, self.settings, source="inputs", inputs=inputs, camera=camera,
                                       dither_bits=self.dither_bits, linear_output=self.linear_output)
            plan = graph.compile(self.runtime, width, height, keep=keep, pool=self._pool)
            log.debug("compiled plan:\n%s", plan.plan_text())
            self._plans[key] = plan
        return plan

    def process(self, inputs: dict[str, np.ndarray], frame: int = 0, capture: tuple[str, ...] = (),
                camera: Camera | None = None) -> Result:
        """Process one frame given as graph inputs (``scene_color`` required; ``depth``, ``normals``...).

        ``camera`` is needed by SSAO, SSGI and SSR (and world-space normals are converted before this).
        """
        if "scene_color" not in inputs:
            raise ValueError("inputs must contain 'scene_color'")
        h, w = np.asarray(inputs["scene_color"]).shape[:2]
        plan = self.plan(w, h, tuple(sorted(inputs)), camera)
        out = plan.execute(inputs, frame=frame, capture=capture)
        return Result(out.pop("output"), out, plan.pass_times_ms())

    def demo(self, width: int, height: int, frame: int = 0, capture: tuple[str, ...] = ()) -> Result:
        """Render the built-in demo scene on the device and process it."""
        plan = self.plan(width, height, None, demo_camera(width, height))
        out = plan.execute(frame=frame, capture=capture)
        return Result(out.pop("output"), out, plan.pass_times_ms())
