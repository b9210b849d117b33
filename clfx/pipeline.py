"""``FrameProcessor``: the default chain for a runtime and settings, planned per frame layout and bound once.

This is what the CLI and most Python users call. A plan is made (in pure Python) per (settings, frame
size, input formats, camera) and bound to the device; processing a frame then only uploads, enqueues and
downloads. When only numbers change (a radius, an intensity, the exposure, the camera), the new plan has
the same buffer layout and is *re-bound* in place: arguments are set again, no buffer is reallocated and no
program rebuilt. A structural change (a pass on or off, another size) binds a new plan, with buffers
recycled through the pool.
"""
from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np

from clfx.camera import Camera
from clfx.device import BufferPool, CompiledGraph, Runtime
from clfx.errors import InputError, SettingsError
from clfx.graph import RenderGraph
from clfx.passes.configure import configure_render_graph
from clfx.passes.demo_scene import demo_camera
from clfx.passes.postprocess import ChainFiles, chain_file_stamps, load_chain_files
from clfx.plan import Plan
from clfx.settings import GraphicsSettings
from clfx.shot import ShotAnalysis
from clfx.temporal import History, ShotHistory, TemporalFrame, accumulates

log = logging.getLogger(__name__)


@dataclass
class Result:
    """One processed frame: the image (H, W, 4 float32) and any captured intermediates.

    The display image (values in [0, 1]) holds unassociated colour, the scene-linear one (``linear_output``)
    associated colour; :attr:`alpha` says which, for :func:`clfx.io.write_image`.
    """

    image: np.ndarray
    intermediates: dict[str, np.ndarray]
    pass_times_ms: dict[str, float]
    alpha: str = "unassociated"


@dataclass(frozen=True)
class Layout:
    """What a frame's plan depends on besides the settings: its size, the graph inputs it has, the camera,
    the intermediates kept, the environment map's size, a Cryptomatte selection (the selected ids' bits, the
    rank planes) and its place in a shot."""

    width: int
    height: int
    inputs: tuple[str, ...] | None  # None: the demo scene
    camera: Camera | None = None
    keep: tuple[str, ...] = ()
    environment_size: tuple[int, int] | None = None
    cryptomatte: tuple[tuple[int, ...], int] | None = None
    temporal: TemporalFrame | None = None
    margins: tuple[int, int, int, int] = (0, 0, 0, 0)  # an overscan's: how far the frame reaches beyond the display

    def key(self) -> tuple:
        """A comparable key: the camera by its intrinsics and pose, the temporal frame by its own key."""
        cam = self.camera
        return (self.width, self.height, self.inputs, self.keep, self.environment_size, self.cryptomatte,
                None if cam is None else (cam.fx, cam.fy, cam.cx, cam.cy, cam.c2w_array().tobytes()),
                None if self.temporal is None else self.temporal.key(), self.margins)


class FrameProcessor:
    """Run the default chain (``configure_render_graph``) on frames or on the built-in demo scene.

    :attr:`rebinds` and :attr:`loads` count how often a settings change was taken in place and how often a
    new plan had to be bound.
    """

    def _alpha(self) -> str:
        return "associated" if self.linear_output else "unassociated"

    def __init__(self, runtime: Runtime, settings: GraphicsSettings | None = None, dither_bits: int = 8,
                 floor_reflectivity: float = 0.5, linear_output: bool = False) -> None:
        self.runtime = runtime
        self.linear_output = linear_output  # scene-linear output (no display encode), for EXR
        self.floor_reflectivity = floor_reflectivity  # the demo scene's floor
        self.settings = settings or GraphicsSettings()
        self.dither_bits = dither_bits
        self._key: tuple | None = None
        self._compiled: CompiledGraph | None = None
        self._pool = BufferPool(runtime)
        self._files: tuple | None = None  # (settings and file stamps, ChainFiles): chain_files()
        self.rebinds = 0
        self.loads = 0
        #: set by a process call whose frame had to drop its temporal history (a new graph: empty rings)
        self.history_lost = False

    @classmethod
    def create(cls, selector: str | None = None, settings: GraphicsSettings | None = None,
               max_memory: int | None = None, **kwargs) -> "FrameProcessor":
        """A processor on the device ``selector`` names (see :func:`clfx.device.select_device`);
        ``max_memory`` caps the bytes its graphs may take (``--max-memory``)."""
        return cls(Runtime.create(selector, max_memory), settings, **kwargs)

    def chain_files(self) -> ChainFiles:
        """What the settings name on disk (OCIO config or LUT, shot analysis, custom effects), read before the
        chain is planned and kept while the settings and those files stay the same."""
        key = (self.settings.cache_key(), chain_file_stamps(self.settings))
        if self._files is None or self._files[0] != key:
            self._files = (key, load_chain_files(self.settings))
        return self._files[1]

    def make_plan(self, width: int, height: int, inputs: tuple[str, ...] | None, camera: Camera | None = None,
                  keep: tuple[str, ...] = (), environment_size: tuple[int, int] | None = None,
                  cryptomatte: tuple[tuple[int, ...], int] | None = None,
                  temporal: TemporalFrame | None = None) -> Plan:
        """The device-independent plan of the chain for this layout (``inputs=None``: the demo scene)."""
        return self._plan(Layout(width, height, inputs, camera, keep, environment_size, cryptomatte, temporal))

    def _plan(self, lay: Layout) -> Plan:
        graph = RenderGraph()
        common = dict(camera=lay.camera, dither_bits=self.dither_bits, linear_output=self.linear_output,
                      temporal=lay.temporal, files=self.chain_files(), margins=lay.margins)
        if lay.inputs is None:
            configure_render_graph(graph, self.settings, source="demo", floor_reflectivity=self.floor_reflectivity,
                                   **common)
        else:
            configure_render_graph(graph, self.settings, source="inputs", inputs=lay.inputs,
                                   environment_size=lay.environment_size, cryptomatte=lay.cryptomatte, **common)
        return graph.plan(lay.width, lay.height, keep=lay.keep)

    def compiled(self, width: int, height: int, inputs: tuple[str, ...] | None, camera: Camera | None = None,
                 keep: tuple[str, ...] = (), environment_size: tuple[int, int] | None = None,
                 cryptomatte: tuple[tuple[int, ...], int] | None = None,
                 temporal: TemporalFrame | None = None,
                 margins: tuple[int, int, int, int] = (0, 0, 0, 0)) -> CompiledGraph:
        """The compiled graph for this layout and the current settings (re-bound in place when it can be);
        ``cryptomatte`` = (selected ids' bits, rank planes) of a ``--matte`` selection; ``temporal`` the frame's
        place in its shot (a :class:`FrameSequence` gives it). A frame whose graph had to be made anew (its
        temporal rings are empty) is planned without its history, and :attr:`history_lost` says so."""
        settings_key = self.settings.cache_key()  # (once a frame: the check and the plan's key share it)
        self.settings.check_once(settings_key)
        self.history_lost = False
        loads = self.loads
        lay = Layout(width, height, inputs, camera, keep, environment_size, cryptomatte, temporal, tuple(margins))
        compiled = self._compiled_for(lay, settings_key)
        if self.loads != loads and temporal is not None and temporal.history:
            self.history_lost = True
            compiled = self._compiled_for(dataclasses.replace(lay, temporal=temporal.without_history()), settings_key)
        return compiled

    def _compiled_for(self, lay: Layout, settings_key: str) -> CompiledGraph:
        key = (settings_key, self.dither_bits, self.floor_reflectivity, self.linear_output, lay.key())
        if key == self._key and self._compiled is not None:
            return self._compiled
        plan = self._plan(lay)
        if self._compiled is not None and self._compiled.plan.layout_key() == plan.layout_key():
            self._compiled.rebind(plan)
            self.rebinds += 1
        else:
            if self._compiled is not None:
                self._compiled.release()
                self._compiled = None
            self._compiled = self.runtime.load(plan, pool=self._pool)
            self.loads += 1
            log.debug("compiled plan:\n%s", self._compiled.plan_text())
        self._key = key
        return self._compiled

    def process(self, inputs: dict[str, np.ndarray], frame: int = 0, capture: tuple[str, ...] = (),
                camera: Camera | None = None, temporal: TemporalFrame | None = None,
                margins: tuple[int, int, int, int] = (0, 0, 0, 0)) -> Result:
        """Process one frame given as graph inputs (``scene_color`` required; ``depth``, ``normals``...).

        ``camera`` is needed by SSAO, SSGI and SSR (and world-space normals are converted before this). An
        ``environment`` (lat-long RGBA, any size, in the camera's world space) is what SSR falls back to.
        ``margins``: the inputs are an overscan's data window reaching this far beyond the display window (left,
        top, right, bottom); lens distortion centres and scales its model on the display window.
        """
        if "scene_color" not in inputs:
            raise InputError("inputs must contain 'scene_color'")
        h, w = np.asarray(inputs["scene_color"]).shape[:2]
        env = inputs.get("environment")
        env_size = None if env is None else (np.asarray(env).shape[1], np.asarray(env).shape[0])
        inputs = dict(inputs)
        ids = inputs.pop("cryptomatte_ids", None)
        crypto = None
        if "cryptomatte" in inputs:
            if ids is None or np.asarray(ids).size == 0:
                raise InputError("a cryptomatte input needs cryptomatte_ids (the selected ids' bits)")
            crypto = (tuple(int(i) for i in np.asarray(ids, np.uint32).reshape(-1)),
                      np.asarray(inputs["cryptomatte"]).shape[0] // h)
        self._check_exposure(frame)
        plan = self.compiled(w, h, tuple(sorted(inputs)), camera, environment_size=env_size, cryptomatte=crypto,
                             temporal=temporal, margins=margins)
        out = plan.execute(inputs, frame=frame, capture=capture)
        return Result(out.pop("output"), out, plan.pass_times_ms(), self._alpha())

    def sequence(self, cuts: tuple[int, ...] | None = None) -> "FrameSequence":
        """A :class:`FrameSequence` of this processor: the frames of one shot, given in order."""
        return FrameSequence(self, cuts)

    def _check_exposure(self, frame: int) -> None:
        """With auto-exposure, the frame must be one the shot analysis metered (never a guessed exposure)."""
        ae = self.settings.auto_exposure
        if ae.enabled:
            if not ae.shot_analysis:
                raise SettingsError("auto_exposure.enabled needs auto_exposure.shot_analysis (a shot analysis "
                                    "JSON, written by clfx analyze; clfx process writes one itself)")
            ShotAnalysis.load_cached(ae.shot_analysis).exposure_of(frame)

    def demo(self, width: int, height: int, frame: int = 0, capture: tuple[str, ...] = (),
             camera: Camera | None = None, temporal: TemporalFrame | None = None) -> Result:
        """Render the built-in demo scene (seen by ``camera``, default its own) on the device and process it."""
        self._check_exposure(frame)
        plan = self.compiled(width, height, None, camera or demo_camera(width, height), temporal=temporal)
        out = plan.execute(frame=frame, capture=capture)
        return Result(out.pop("output"), out, plan.pass_times_ms(), self._alpha())


class FrameSequence:
    """The frames of one shot through one :class:`FrameProcessor`, given in the shot's order. Its
    :class:`~clfx.temporal.ShotHistory` (:attr:`temporal`) owns the temporal state (``settings.temporal``;
    :mod:`clfx.temporal`): the rings' record, the resets, the frame order. With temporal accumulation off it is
    the processor itself, frame by frame.

    ``cuts``: the frames that start a new shot (a shot analysis's ``cuts``); None: a camera that jumps farther than
    ``auto_exposure.cut_camera`` starts one. :meth:`gap` says that a frame of the shot is missing (or failed):
    the next frame starts a new history, never one with a hole in it. A frame of another size, a frame whose
    graph had to be made anew (other inputs) and a cut do the same.
    """

    def __init__(self, processor: FrameProcessor, cuts: tuple[int, ...] | None = None) -> None:
        self.processor = processor
        self.temporal = ShotHistory(processor.settings, cuts, rings=processor.loads)

    @property
    def history(self) -> History:
        """The host's record of the rings (:attr:`temporal`'s)."""
        return self.temporal.history

    @property
    def active(self) -> bool:
        return accumulates(self.processor.settings)

    def gap(self) -> None:
        """A frame of the shot is missing: the next frame starts a new history."""
        self.temporal.gap()

    def _run(self, call, frame: int, camera: Camera | None) -> Result:
        """``call(temporal_state)`` for the shot's next frame, keeping the history in step with the rings."""
        try:
            return call(self.temporal.next(frame, camera, self.processor.loads) if self.active else None)
        except BaseException:
            self.gap()  # what the rings hold for this frame is unknown
            raise
        finally:
            self.temporal.processed(self.processor.loads, self.processor.history_lost)

    def process(self, inputs: dict[str, np.ndarray], frame: int, capture: tuple[str, ...] = (),
                camera: Camera | None = None, margins: tuple[int, int, int, int] = (0, 0, 0, 0)) -> Result:
        """:meth:`FrameProcessor.process` of the shot's next frame."""
        return self._run(lambda state: self.processor.process(inputs, frame=frame, capture=capture, camera=camera,
                                                              temporal=state, margins=margins), frame, camera)

    def demo(self, width: int, height: int, frame: int, camera: Camera | None = None,
             capture: tuple[str, ...] = ()) -> Result:
        """:meth:`FrameProcessor.demo` of the shot's next frame (the demo scene seen by ``camera``)."""
        camera = camera or demo_camera(width, height)
        return self._run(lambda state: self.processor.demo(width, height, frame=frame, capture=capture, camera=camera,
                                                           temporal=state), frame, camera)
