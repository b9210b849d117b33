"""The tune session: the settings being tuned, latest-wins renders on one thread, saving."""
from __future__ import annotations

import dataclasses
import logging
import shlex
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from clfx.config.toml import merge_graphics
from clfx.cryptomatte import pick
from clfx.errors import ClfxError, SettingsError, UsageError
from clfx.files import write_file_atomically
from clfx.graph import RenderGraph
from clfx.io import write_image
from clfx.passes import DemoScenePass
from clfx.settings import QUALITY_PRESETS, DepthOfField, Effects, GraphicsSettings, external_settings
from clfx.sheet import display_tile
from clfx.tune.frame import flag_command
from clfx.tune.schema import VIEWS, read_only_message, settings_from_toml

log = logging.getLogger(__name__)


@dataclasses.dataclass
class Rendered:
    version: int
    view: str
    png: bytes
    ms: float
    passes: dict[str, float]
    loads: int
    rebinds: int
    error: str = ""
    preview: bool = False  # the quick reduced-size render that comes before the full frame


#: the preview's reduction: a quarter of the width and height (1/16 of the pixels), taken only where the preview
#: keeps at least PREVIEW_MIN pixels on its short side (small frames render fast enough in full)
PREVIEW_FACTOR, PREVIEW_MIN = 4, 64
#: inputs averaged over each block for the preview; the others (depth, normals, ids, masks) take the block's centre
_AVERAGED = ("scene_color", "albedo")


def reduce_frame(inputs: dict[str, np.ndarray] | None, camera, size: tuple[int, int], f: int):
    """(inputs, camera, size) of the preview: colour averaged over f x f blocks, geometry sampled at their centres
    (an average of depths or normals across an edge would invent surfaces), the camera scaled to the new size."""
    w, h = size[0] // f, size[1] // f
    if inputs is None:
        return None, None, (w, h)
    out = {}
    for name, a in inputs.items():
        a = np.asarray(a)
        if a.ndim < 2 or a.shape[:2] != (size[1], size[0]):
            out[name] = a  # not a per-pixel input (an environment map): as it is
        elif name in _AVERAGED:
            block = a[:h * f, :w * f].reshape(h, f, w, f, *a.shape[2:])
            out[name] = block.mean(axis=(1, 3)).astype(a.dtype)
        else:
            out[name] = np.ascontiguousarray(a[f // 2:h * f:f, f // 2:w * f:f])
    if camera is not None:  # exactly 1/f (the crop to whole blocks takes pixels off the right and bottom only)
        camera = dataclasses.replace(camera, width=w, height=h, fx=camera.fx / f, fy=camera.fy / f,
                                     cx=camera.cx / f, cy=camera.cy / f)
    return out, camera, (w, h)


class TuneSession:
    """One frame (file G-buffer or the demo scene) on one device, with the settings being tuned.

    ``baseline`` is what the split view compares against (the config given at start, or the defaults);
    ``save_path`` is the one file Save writes; ``command`` is the ``clfx process``/``clfx demo`` line (without
    settings) that reproduces the page's image.
    """

    def __init__(self, runtime, settings: GraphicsSettings, *, inputs: dict[str, np.ndarray] | None = None,
                 camera=None, size: tuple[int, int] | None = None, frame: int = 0,
                 baseline: GraphicsSettings | None = None, save_path: str | Path = "clfx.toml",
                 command: list[str] | None = None, preview: int = PREVIEW_FACTOR, crypto=None) -> None:
        from clfx.pipeline import FrameProcessor  # (here: pyopencl; the package imports without OpenCL)

        self.crypto = crypto  # (CryptoLayer, ranks) of the frame, for picking objects by a click

        if inputs is None and size is None:
            raise UsageError("a tune session needs inputs or a demo size")
        self.inputs, self.camera, self.frame = inputs, camera, frame
        self.size = size or (inputs["scene_color"].shape[1], inputs["scene_color"].shape[0])
        # progressive rendering: a 1/preview-size image first, then the full frame (unless a newer change came)
        self.preview = preview if preview > 1 and min(self.size) // preview >= PREVIEW_MIN else 1
        self._preview_proc = FrameProcessor(runtime, settings.copy(), dither_bits=8) if self.preview > 1 else None
        self._preview_frame = (reduce_frame(inputs, camera, self.size, self.preview) if self.preview > 1
                               else (inputs, camera, self.size))
        self.settings = settings.copy().validate()
        self.baseline = (baseline or GraphicsSettings()).copy()
        self.save_path = Path(save_path)
        self.command = command or []
        self.view = "output"
        self.version = 0
        self.proc = FrameProcessor(runtime, self.settings.copy(), dither_bits=8)
        self._before_proc = FrameProcessor(runtime, self.baseline.copy(), dither_bits=8)
        self._cond = threading.Condition()
        self._want: tuple | None = None
        self._stop = False
        self.latest: dict[str, Rendered] = {}
        self.listeners: list = []  # callables(kind, Rendered), called from the render thread
        self.renders = 0
        self._busy = False  # a render is running (wait_idle)
        self._tmp = tempfile.TemporaryDirectory(prefix="clfx-tune-")
        self._thread = threading.Thread(target=self._loop, name="clfx-tune-render", daemon=True)
        self._thread.start()
        self.request(before=True)

    # -- changes ------------------------------------------------------------------------------------
    def apply(self, changes: dict[str, Any]) -> GraphicsSettings:
        """Apply dotted-name changes (JSON values) on a copy; the settings' own error for a bad one (nothing
        applied then), else the new settings, and a render is requested."""
        s = self.settings.copy()
        for dotted, value in changes.items():
            if not isinstance(dotted, str):
                raise SettingsError(f"setting names are text; got {dotted!r}")
            if dotted in external_settings():
                raise SettingsError(read_only_message(dotted))
            if isinstance(value, list):
                value = tuple(value)
            s.set_path(dotted, value)
        self.replace(s.validate())
        return s

    def preset(self, kind: str, name: str) -> GraphicsSettings:
        s = self.settings.copy()
        if kind == "quality" and name in QUALITY_PRESETS:
            QUALITY_PRESETS[name](s)
        elif kind == "looks" and name in Effects.LOOKS:
            s.effects.look(name)
        elif kind == "dof" and name in DepthOfField.PRESETS:
            s.depth_of_field = getattr(DepthOfField, name)()
        elif kind == "reset":
            s = self.baseline.copy() if name == "saved" else GraphicsSettings()
        else:
            raise SettingsError(f"unknown preset {kind}/{name}")
        self.replace(self.keep_external(s).validate())
        return s

    def keep_external(self, s: GraphicsSettings) -> GraphicsSettings:
        """``s`` with the current values of the settings that name files or code (the page never changes them)."""
        for dotted in external_settings():
            s.set_path(dotted, self.settings.get_path(dotted))
        return s

    def load(self, text: str) -> GraphicsSettings:
        """Settings from a config's text, over the defaults; refused (SettingsError) when it would change a
        setting that names a file or code."""
        s = settings_from_toml(text)
        changed = [d for d in external_settings() if s.get_path(d) != self.settings.get_path(d)]
        if changed:
            raise SettingsError(read_only_message(changed[0]) + "; this file was not loaded")
        self.replace(s)
        return s

    def replace(self, s: GraphicsSettings) -> None:
        with self._cond:
            self.settings = s
            self.version += 1
        self.request()

    def set_view(self, view: str) -> None:
        if view not in VIEWS:
            raise SettingsError(f"unknown view {view!r}; choose from {', '.join(VIEWS)}")
        self.view = view
        self.request()

    def depth_at(self, x: int, y: int) -> float:
        """The linear depth at pixel (x, y) of the frame (for a click that sets the focus distance)."""
        w, h = self.size
        if not (0 <= x < w and 0 <= y < h):
            raise SettingsError(f"pixel ({x}, {y}) is outside the {w}x{h} frame")
        if self.inputs is not None:
            d = self.inputs.get("depth")
            if d is None:
                raise SettingsError("this frame has no depth channel to focus on")
        else:
            d = self._demo_depth()
        v = float(np.asarray(d)[y, x])
        if not np.isfinite(v) or v <= 0 or v >= self.settings.background_depth:
            raise SettingsError(f"pixel ({x}, {y}) is sky: no distance to focus on")
        return v

    def pick_at(self, x: int, y: int) -> dict:
        """The object under pixel (x, y) of the frame's Cryptomatte layer: the id of highest coverage there and
        its manifest name (and the --matte flag that selects it)."""
        if self.crypto is None:
            raise SettingsError("this frame has no Cryptomatte layer to pick an object from")

        layer, ranks = self.crypto
        if not (0 <= x < ranks.shape[2] and 0 <= y < ranks.shape[1]):
            raise SettingsError(f"pixel ({x}, {y}) is outside the frame")
        name, bits, cov = pick(layer, ranks, x, y)
        if bits is None:
            return {"type": "picked", "x": x, "y": y, "layer": layer.name, "name": None, "coverage": 0.0}
        return {"type": "picked", "x": x, "y": y, "layer": layer.name, "name": name, "id": f"{bits:08x}",
                "coverage": round(cov, 4), "flag": f"--matte-layer {layer.name} --matte {shlex.quote(name or '')}"}

    def focus_at(self, x: int, y: int) -> GraphicsSettings:
        d = self.depth_at(x, y)
        return self.apply({"depth_of_field.focus_distance": round(d, 4), "depth_of_field.enabled": True})

    def _demo_depth(self):
        if not hasattr(self, "_depth"):
            g = RenderGraph()
            g.add_pass(DemoScenePass())
            g.add_output("depth")
            self._depth = g.compile(self.proc.runtime, *self.size).execute()["depth"]
        return self._depth

    # -- rendering ----------------------------------------------------------------------------------
    def request(self, before: bool = False) -> None:
        """Ask for a render of the current settings and view (latest wins); ``before`` also renders the baseline."""
        with self._cond:
            prev_before = bool(self._want and self._want[3])
            self._want = (self.version, self.settings.copy(), self.view, before or prev_before)
            self._cond.notify()

    def wait_idle(self, timeout: float = 60.0) -> bool:
        """Block until no render is pending or running (tests, tools)."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            with self._cond:
                if self._want is None and not self._busy:
                    return True
            time.sleep(0.01)
        return False

    def close(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify()
        self._thread.join(timeout=30)
        self._tmp.cleanup()

    def _loop(self) -> None:
        while True:
            with self._cond:
                while self._want is None and not self._stop:
                    self._cond.wait()
                if self._stop:
                    return
                version, s, view, before = self._want
                self._want = None
                self._busy = True
            try:
                if before:
                    self._publish("before", self._render(self._before_proc, self.baseline.copy(), "output", -1))
                if self._preview_proc is not None and view == "output":
                    self._publish("current", self._render(self._preview_proc, s, view, version, preview=True))
                    with self._cond:
                        newer = self._want is not None
                    if newer:  # a newer change came during the preview: its preview first, not this full frame
                        continue
                self._publish("current", self._render(self.proc, s, view, version))
            finally:
                with self._cond:
                    self._busy = False

    def _render(self, proc, s: GraphicsSettings, view: str, version: int, preview: bool = False) -> Rendered:
        inputs, camera, size = self._preview_frame if preview else (self.inputs, self.camera, self.size)
        proc.settings = s
        capture = () if view == "output" else (view,)
        t0 = time.perf_counter()
        try:
            if inputs is None:
                res = proc.demo(*size, frame=self.frame, capture=capture)
            else:
                res = proc.process(inputs, frame=self.frame, capture=capture, camera=camera)
        except ClfxError as exc:
            return Rendered(version, view, self.latest.get("current", Rendered(0, view, b"", 0, {}, 0, 0)).png,
                            0.0, {}, proc.loads, proc.rebinds, error=str(exc))
        ms = (time.perf_counter() - t0) * 1e3
        error = ""
        if view == "output":
            image = res.image
        elif view in res.intermediates:
            image = display_tile(view, res.intermediates[view])
        elif self.inputs is not None and view in self.inputs:
            image = display_tile(view, self.inputs[view])
        else:
            image, error = res.image, f"no {view} buffer: its pass is off (or the frame has no {view} channel)"
        path = Path(self._tmp.name) / f"view-{threading.get_ident()}.png"
        write_image(path, image, 8, alpha="unassociated" if view == "output" else "associated")
        self.renders += 1
        return Rendered(version, view, path.read_bytes(), ms, res.pass_times_ms, proc.loads, proc.rebinds, error,
                        preview)

    def _publish(self, kind: str, r: Rendered) -> None:
        self.latest[kind] = r
        for fn in list(self.listeners):
            try:
                fn(kind, r)
            except Exception:  # noqa: BLE001 - a closed socket must not stop the renderer
                log.debug("tune listener failed", exc_info=True)

    # -- save ---------------------------------------------------------------------------------------
    def save(self, everything: bool = False) -> dict:
        """Write the settings into the save file's ``[graphics]`` table; the file's other tables, comments and
        layout are kept (:func:`merge_graphics`). Atomic: the old file stays whole if the write fails."""
        old = self.save_path.read_text(encoding="utf-8") if self.save_path.is_file() else ""
        text = merge_graphics(old, self.settings, everything)
        write_file_atomically(self.save_path, text)
        self.baseline = self.settings.copy()
        self.request(before=True)
        base = self.command
        return {"path": str(self.save_path), "toml": text,
                "command": " ".join(base + ["--config", str(self.save_path)]),
                "flags": " ".join(flag_command(base, self.settings))}


# ---------------------------------------------------------------------------------------------------
# the web app
# ---------------------------------------------------------------------------------------------------
