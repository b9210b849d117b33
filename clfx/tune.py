"""``clfx tune``: a live web page to tune the chain on one real frame.

The page (``clfx/tune_static/``: one HTML file, one script, one style sheet; no build step) is served by
Starlette on Uvicorn. Its controls are generated from :class:`~clfx.settings.GraphicsSettings`' own field
metadata (:func:`schema`). A change goes over a WebSocket, is checked by the settings themselves, and re-renders
the frame on the device. :class:`TuneSession` renders latest-wins on one thread, so a burst of slider moves
renders only the last value. A numeric change re-binds the plan's arguments, and only a structural change (a
pass on or off, another tonemap curve) builds a new plan.

Safety: the server binds 127.0.0.1 by default. Every request (page, assets, images, API, WebSocket) must carry
the session's token: the printed URL holds it, the page keeps it in itself and sends it as the ``X-Clfx-Token``
header and as the WebSocket's first message (never a cookie: a browser sends a cookie of 127.0.0.1 to every port
of it, another local server's included). Every state-changing request (the WebSocket, POSTs) must also carry
the page's own ``Origin``. The server serves
only its own three assets and the images it rendered, and opens no path a client names. Saving writes the
one config file given at start. Memory stays bounded under a flood of updates: one pending render, the latest
image of each kind, and small per-socket queues that drop stale messages.
"""
from __future__ import annotations

import asyncio
import dataclasses
import enum
import json
import logging
import secrets
import shlex
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from clfx.errors import ClfxError, InputError, SettingsError, UsageError, one_line, printable
from clfx.config import config_tables
from clfx.settings import (GROUPS, QUALITY_PRESETS, DepthOfField, Effects, GraphicsSettings, external_settings,
                           flag_specs, group_of, iter_fields, kind_of)

log = logging.getLogger(__name__)

STATIC = Path(__file__).resolve().parent / "tune_static"
ASSETS = {"app.js": "text/javascript", "style.css": "text/css"}  # the only files served besides the page
VIEWS = ("output", "ssao", "ssgi", "ssr", "bloom", "coc", "depth", "normals")
MAX_MESSAGE = 64 * 1024  # a WebSocket message larger than this closes the socket

#: the group of a setting in the page, by name prefix (the order is the page's)


def tune_dependencies():
    """(starlette, uvicorn), or a one-line UsageError that names the extra."""
    try:
        import starlette  # noqa: F401
        import uvicorn
    except ImportError:
        raise UsageError("clfx tune needs its web stack: pip install 'clfx[tune]'") from None
    return starlette, uvicorn


# ---------------------------------------------------------------------------------------------------
# settings <-> JSON
# ---------------------------------------------------------------------------------------------------
def _json_value(v: Any) -> Any:
    if isinstance(v, enum.Enum):
        return v.value
    if isinstance(v, tuple):
        return [_json_value(x) for x in v]
    return v


def flat_settings(s: GraphicsSettings) -> dict[str, Any]:
    """Every leaf setting by dotted name, as JSON values."""
    return {dotted: _json_value(getattr(owner, f.name)) for dotted, f, owner in iter_fields(s)}


def schema(s: GraphicsSettings, color_choices: dict[str, list[str]] | None = None) -> dict:
    """What the page builds its controls from: every setting (group, kind, range, unit, help, choices,
    default, value) and the presets."""
    defaults = flat_settings(GraphicsSettings())
    values = flat_settings(s)
    fields = []
    for dotted, f, _owner in iter_fields(s):
        kind = kind_of(f)
        m = f.metadata
        item = {"name": dotted, "group": group_of(dotted), "kind": kind, "doc": m.get("doc", ""),
                "unit": m.get("unit") or "", "lo": m.get("lo"), "hi": m.get("hi"), "default": defaults[dotted],
                "value": values[dotted], "readonly": bool(m.get("external"))}
        if kind == "enum":
            item["choices"] = [x.value for x in type(f.default)]
        leaf = dotted.rsplit(".", 1)[-1]
        if color_choices and leaf in color_choices:
            item["suggestions"] = color_choices[leaf]
        fields.append(item)
    return {"groups": [label for _p, label in GROUPS] + ["General"], "fields": fields,
            "presets": {"quality": list(QUALITY_PRESETS), "looks": list(Effects.LOOKS),
                        "dof": list(DepthOfField.PRESETS)},
            "views": list(VIEWS)}


def settings_toml(s: GraphicsSettings, everything: bool = False) -> str:
    """``clfx.toml`` text of ``s``: only what differs from the defaults, or every setting."""
    return s.to_toml(only_changes=not everything)


def read_only_message(dotted: str) -> str:
    return (f"{dotted} names a file or code that clfx would open: the page cannot set it; set it in the config "
            f"file or on the command line and start clfx tune again")


def merge_graphics(old_text: str, s: GraphicsSettings, everything: bool = False) -> str:
    """``old_text`` (a clfx.toml, possibly empty) with its ``[graphics]`` table replaced by ``s`` (only what
    differs from the defaults, or ``everything``), keeping every other table, every comment and the layout
    (tomlkit). Keys of [graphics] that are now at their defaults are removed; a comment on a kept key stays."""
    import tomlkit

    try:
        doc = tomlkit.parse(old_text)
    except Exception as exc:  # noqa: BLE001 - tomlkit's parse errors have no common base class
        raise SettingsError(f"the save file is not valid TOML ({one_line(exc)}); not overwritten") from None
    new = config_tables(s, only_changes=not everything)["graphics"]
    if "graphics" not in doc:
        if new:
            doc["graphics"] = tomlkit.table()
        else:
            return tomlkit.dumps(doc)
    _merge_table(doc["graphics"], new)
    return tomlkit.dumps(doc)


def _merge_table(table, new: dict) -> None:
    import tomlkit

    for key in [k for k in table.keys() if k not in new]:
        del table[key]
    for key, value in new.items():
        if isinstance(value, dict):
            if key not in table or not isinstance(table[key], dict):
                table[key] = tomlkit.table()
            _merge_table(table[key], value)
        elif key not in table or table[key] != value:
            table[key] = value


def settings_from_toml(text: str) -> GraphicsSettings:
    """Settings from a config's text (its [graphics] table over the defaults); a SettingsError if it is bad."""
    return GraphicsSettings.from_toml(text, "the loaded text")


def flag_command(base: list[str], s: GraphicsSettings) -> list[str]:
    """``base`` plus one flag per setting that differs from the defaults (``--set name=value`` where a
    setting has no flag of its own)."""
    import shlex

    flags = {dotted: (flag, f) for dotted, flag, f in flag_specs()}
    now, default = flat_settings(s), flat_settings(GraphicsSettings())
    out = list(base)
    for dotted, v in now.items():
        if v == default[dotted]:
            continue
        flag, f = flags[dotted]
        if isinstance(v, bool):
            out.append(f"--{flag}" if v else f"--no-{flag}")
        elif v is None or isinstance(v, list) or f.metadata.get("kind") == "custom":
            out.append(f"--set={dotted}={json.dumps(v)}" if v is not None else f"--set={dotted}=")
        else:
            out += [f"--{flag}", str(v)]
    return [shlex.quote(x) for x in out]


# ---------------------------------------------------------------------------------------------------
# the session: one frame, one device, latest-wins rendering
# ---------------------------------------------------------------------------------------------------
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


def _reduce_frame(inputs: dict[str, np.ndarray] | None, camera, size: tuple[int, int], f: int):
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
        from clfx.pipeline import FrameProcessor

        self.crypto = crypto  # (CryptoLayer, ranks) of the frame, for picking objects by a click

        if inputs is None and size is None:
            raise UsageError("a tune session needs inputs or a demo size")
        self.inputs, self.camera, self.frame = inputs, camera, frame
        self.size = size or (inputs["scene_color"].shape[1], inputs["scene_color"].shape[0])
        # progressive rendering: a 1/preview-size image first, then the full frame (unless a newer change came)
        self.preview = preview if preview > 1 and min(self.size) // preview >= PREVIEW_MIN else 1
        self._preview_proc = FrameProcessor(runtime, settings.copy(), dither_bits=8) if self.preview > 1 else None
        self._preview_frame = (_reduce_frame(inputs, camera, self.size, self.preview) if self.preview > 1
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
        from clfx.cryptomatte import pick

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
            from clfx.graph import RenderGraph
            from clfx.passes import DemoScenePass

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
        from clfx.io import write_image
        from clfx.sheet import display_tile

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
        from clfx.files import write_file_atomically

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
def make_app(session: TuneSession, token: str, hosts: set[str] | None = None):
    """The Starlette app of a session. The page (``/``) needs ``?token=``; its three static assets need nothing
    (they are the same for everyone); the API and images need the ``X-Clfx-Token`` header; a WebSocket sends
    ``{"type": "auth", "token": ...}`` as its first message within :data:`AUTH_SECONDS`.

    ``hosts`` is the set of ``Host`` values the server answers (``127.0.0.1:PORT``...; None: any, for test
    clients): another name is a DNS-rebinding page and gets 403. A WebSocket or POST must carry an ``Origin``,
    and it must be the page's own (``http://`` + its Host): another page, another port of the same machine
    included, and a client that sends none get 403.
    """
    tune_dependencies()
    from starlette.applications import Starlette
    from starlette.responses import HTMLResponse, JSONResponse, PlainTextResponse, Response
    from starlette.routing import Route, WebSocketRoute

    want = token.encode("utf-8")

    def token_ok(got) -> bool:
        if not got or not isinstance(got, str):
            return False
        return secrets.compare_digest(got.encode("utf-8", "surrogateescape"), want)  # bytes: never a 500

    def authorised(conn, query: bool = False) -> bool:
        return token_ok(conn.query_params.get("token") if query else conn.headers.get("x-clfx-token"))

    def foreign(conn, check_origin: bool) -> str:
        """Why ``conn`` comes from somewhere else ("" when it is the page's own)."""
        host = conn.headers.get("host", "")
        if hosts is not None and host not in hosts:
            return f"Host {host!r} is not this server's"
        origin = conn.headers.get("origin")
        if check_origin and origin is None:
            return "no Origin: a state-changing request must come from the page"
        if check_origin and origin != f"http://{host}":
            return f"Origin {origin!r} is not this page's"
        return ""

    def refuse(why: str = "") -> Response:
        return PlainTextResponse(f"clfx tune: {why or 'missing or wrong token (use the URL clfx tune printed)'}", 403)

    def guard(fn, check_origin: bool = False, query: bool = False, public: bool = False):
        async def route(request):
            why = foreign(request, check_origin)
            if why:
                log.warning("clfx tune refused a request: %s", printable(why))
                return refuse(why)
            if not public and not authorised(request, query):
                return refuse()
            return await fn(request)
        return route

    def color_choices() -> dict[str, list[str]]:
        try:
            from clfx import color

            cfg = color.load_config(session.settings.color_management.config)
            d = cfg.getDefaultDisplay()
            return {"display": list(cfg.getDisplays()), "view": list(cfg.getViews(d)),
                    "look": [lk.getName() for lk in cfg.getLooks()]}
        except Exception:  # noqa: BLE001 - suggestions only
            return {}

    async def index(request):
        # the URL holds the token: no page it links to may learn it from a Referer
        return HTMLResponse((STATIC / "index.html").read_text(),
                            headers={"Referrer-Policy": "no-referrer", "Cache-Control": "no-store"})

    async def asset(request):
        name = request.path_params["name"]
        if name not in ASSETS:  # a fixed list: no client path is ever opened
            return PlainTextResponse("not found", 404)
        return Response((STATIC / name).read_bytes(), media_type=ASSETS[name])

    async def api_schema(request):
        doc = schema(session.settings, color_choices())
        doc.update(version=session.version, view=session.view, size=list(session.size),
                   save_path=str(session.save_path), command=" ".join(session.command))
        return JSONResponse(doc)

    async def image(request):
        r = session.latest.get(request.path_params["which"])
        if r is None:
            return PlainTextResponse("not rendered yet", 404)
        return Response(r.png, media_type="image/png", headers={"Cache-Control": "no-store"})

    async def save(request):
        body = await _json_body(request)
        if isinstance(body, Response):
            return body
        try:
            return JSONResponse(session.save(bool(body.get("all"))))
        except ClfxError as exc:
            return JSONResponse({"error": str(exc)}, 500)
        except OSError as exc:
            return JSONResponse({"error": f"cannot write {session.save_path}: {exc.strerror or exc}"}, 500)

    async def load(request):
        raw = await _body(request)
        if isinstance(raw, Response):
            return raw
        try:
            session.load(raw.decode("utf-8", "replace"))
        except SettingsError as exc:
            return JSONResponse({"error": str(exc)}, 400)
        return JSONResponse({"settings": flat_settings(session.settings), "version": session.version})

    async def _body(request) -> bytes | Response:
        """The request body, read only up to MAX_MESSAGE bytes (413 beyond: nothing more is read)."""
        try:
            declared = int(request.headers.get("content-length") or 0)
        except ValueError:
            declared = 0
        if declared > MAX_MESSAGE:
            return JSONResponse({"error": f"the request is larger than {MAX_MESSAGE} bytes"}, 413)
        chunks, n = [], 0
        async for chunk in request.stream():
            n += len(chunk)
            if n > MAX_MESSAGE:
                return JSONResponse({"error": f"the request is larger than {MAX_MESSAGE} bytes"}, 413)
            chunks.append(chunk)
        return b"".join(chunks)

    async def _json_body(request) -> dict | Response:
        raw = await _body(request)
        if isinstance(raw, Response):
            return raw
        try:
            v = parse_message(raw or b"{}")
        except ValueError:
            return {}
        return v if isinstance(v, dict) else {}

    sockets: set = set()
    pending = [0]  # bytes of messages received and not yet handled, all sockets together

    def listener(kind: str, r: Rendered) -> None:
        msg = {"type": "rendered", "which": kind, "version": r.version, "view": r.view, "ms": round(r.ms, 2),
               "passes": {k: round(v, 3) for k, v in r.passes.items()}, "loads": r.loads, "rebinds": r.rebinds,
               "error": r.error, "preview": r.preview, "url": f"/image/{kind}?v={session.renders}"}
        for q, loop in list(sockets):
            loop.call_soon_threadsafe(_offer, q, msg)

    session.listeners.append(listener)

    async def ws(websocket):
        why = foreign(websocket, check_origin=True)
        if why:
            log.warning("clfx tune refused a WebSocket: %s", printable(why))
            await websocket.close(code=4403)
            return
        if len(sockets) >= MAX_SOCKETS:
            await websocket.close(code=1013)  # try again later
            return
        await websocket.accept()
        try:  # the token is the socket's first message: never in the URL or a cookie
            first = await asyncio.wait_for(websocket.receive_text(), AUTH_SECONDS)
            msg = parse_message(first) if len(first) <= 4096 else None
        except Exception:  # noqa: BLE001 - a timeout, a binary or broken first message: not authorised
            msg = None
        if not (isinstance(msg, dict) and msg.get("type") == "auth" and token_ok(msg.get("token"))):
            await websocket.close(code=4403)
            return
        q: asyncio.Queue = asyncio.Queue(maxsize=8)
        entry = (q, asyncio.get_running_loop())
        sockets.add(entry)
        sender = asyncio.create_task(_send_loop(websocket, q))
        inbox: list = []
        ready = asyncio.Event()
        handler = asyncio.create_task(_handle_loop(inbox, ready, q))
        for kind in ("before", "current"):  # what is already rendered
            if kind in session.latest:
                listener(kind, session.latest[kind])
        try:
            while True:
                event = await websocket.receive()
                if event["type"] == "websocket.disconnect":
                    break
                text, data = event.get("text"), event.get("bytes")
                size = len(text if text is not None else data or b"")
                if size > MAX_MESSAGE:
                    await websocket.close(code=1009)
                    break
                if text is None:
                    _offer(q, _error("binary messages are not part of the protocol; send JSON text"))
                    continue
                if len(inbox) >= MAX_INBOX or pending[0] + size > MAX_PENDING_BYTES:
                    # a flood faster than even coalescing keeps up with: memory stays bounded across all sockets
                    _offer(q, _error("too many messages waiting; slow down"))
                    continue
                inbox.append(text)
                pending[0] += size
                ready.set()
        except Exception:  # noqa: BLE001 - a broken connection ends this socket only
            log.debug("tune socket ended", exc_info=True)
        finally:
            sockets.discard(entry)
            sender.cancel()
            handler.cancel()

    async def _handle_loop(inbox: list, ready: asyncio.Event, q: asyncio.Queue) -> None:
        """Handle what the socket received, off the event loop: a burst of messages is taken at once, its runs
        of "set" merged into one change (the latest value wins), and answered with one state message."""
        while True:
            await ready.wait()
            ready.clear()
            batch = inbox[:]
            inbox.clear()
            pending[0] -= sum(len(t) for t in batch)
            for reply in await asyncio.to_thread(_handle_batch, batch):
                _offer(q, reply)

    def _handle_batch(batch: list[str]) -> list[dict]:
        replies, run = [], []  # run: consecutive "set" messages, applied as one change
        for raw in batch + [None]:
            msg = None
            if raw is not None:
                try:
                    msg = parse_message(raw)
                except ValueError as exc:
                    replies.append(_error(f"bad message: {exc}"))
                    continue
                if isinstance(msg, dict) and msg.get("type") == "set" and isinstance(msg.get("changes"), dict):
                    run.append(msg)
                    continue
            if run:
                merged = _handle({"type": "set", "changes": {k: v for m in run for k, v in m["changes"].items()}})
                if merged["type"] == "error" and len(run) > 1:  # one bad value: each message on its own again
                    merged = None
                    replies.extend(_handle(m) for m in run)
                replies += [merged] if merged else []
                run = []
            if msg is not None:
                replies.append(_handle(msg))
        errors = [r for r in replies if r["type"] == "error"]
        answers = [r for r in replies if r["type"] not in ("error", "state")]  # e.g. a picked object
        states = [r for r in replies if r["type"] == "state"]
        return errors + answers + states[-1:]

    def _error(message: str, field: str | None = None) -> dict:
        return {"type": "error", "field": field, "message": message, "settings": flat_settings(session.settings)}

    def _handle(msg) -> dict:
        try:
            if not isinstance(msg, dict):
                raise SettingsError(f"a message is a JSON object; got {type(msg).__name__}")
            kind = msg.get("type")
            if kind == "set":
                changes = msg.get("changes")
                if not isinstance(changes, dict):
                    raise SettingsError("a set message needs a changes object")
                session.apply(changes)
            elif kind == "preset":
                session.preset(str(msg.get("kind")), str(msg.get("name")))
            elif kind == "view":
                session.set_view(str(msg.get("view")))
            elif kind == "focus":
                session.focus_at(_pixel(msg.get("x")), _pixel(msg.get("y")))
            elif kind == "pick":
                return session.pick_at(_pixel(msg.get("x")), _pixel(msg.get("y")))
            else:
                raise SettingsError(f"unknown message type {printable(repr(kind))[:80]}")
        except SettingsError as exc:
            return _error(str(exc), _field_of(msg))
        except Exception as exc:  # noqa: BLE001 - any message's failure is an answer, never a dropped socket
            log.debug("tune message failed", exc_info=True)
            return _error(f"bad message: {one_line(f'{type(exc).__name__}: {exc}')[:200]}")
        return {"type": "state", "settings": flat_settings(session.settings), "version": session.version}

    routes = [Route("/", guard(index, query=True)), Route("/static/{name}", guard(asset, public=True)),
              Route("/api/schema", guard(api_schema)),
              Route("/image/{which}", guard(image)), Route("/api/save", guard(save, True), methods=["POST"]),
              Route("/api/load", guard(load, True), methods=["POST"]), WebSocketRoute("/ws", ws)]
    return Starlette(routes=routes)


#: messages a socket may have waiting before the server answers "slow down" (a burst is coalesced anyway)
MAX_INBOX = 4096
#: bytes of received, unhandled messages of all sockets together (a flood of 8 sockets stays within this)
MAX_PENDING_BYTES = 8 << 20
#: sockets open at once (a page has one; a few tabs more)
MAX_SOCKETS = 16
#: seconds a new WebSocket has to send its token
AUTH_SECONDS = 5.0
#: the deepest JSON nesting and the longest integer a message may hold
MAX_DEPTH, MAX_DIGITS = 16, 20


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_DIGITS:
        raise ValueError(f"a number of {len(text)} digits")
    return int(text)


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def parse_message(raw: str | bytes) -> Any:
    """JSON with bounded nesting (MAX_DEPTH), integers of at most MAX_DIGITS digits and no NaN/Infinity;
    ValueError for anything else (an answer to the client, never an exception on the server)."""
    text = raw.decode("utf-8", "replace") if isinstance(raw, bytes) else raw
    depth = 0
    in_str = esc = False
    for ch in text:  # the nesting outside strings, before the parser recurses into it
        if in_str:
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
        elif ch in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                raise ValueError(f"nested deeper than {MAX_DEPTH} levels")
        elif ch in "]}":
            depth -= 1
    return json.loads(text, parse_int=_bounded_int, parse_constant=_no_constant)


def _pixel(v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not float(v) == float(v) or abs(v) > 1 << 30:
        raise SettingsError(f"a pixel coordinate must be a number; got {printable(repr(v))[:40]}")
    return int(v)


def _url_host(host: str) -> str:
    """``host`` as a URL's host part: an IPv6 address in brackets."""
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def _field_of(msg) -> str | None:
    changes = msg.get("changes") if isinstance(msg, dict) else None
    return next(iter(changes), None) if isinstance(changes, dict) and len(changes) == 1 else None


def _offer(q: asyncio.Queue, msg: dict) -> None:
    """Queue ``msg``; when the queue is full (a slow client), the oldest message goes."""
    while q.full():
        try:
            q.get_nowait()
        except asyncio.QueueEmpty:
            break
    q.put_nowait(msg)


async def _send_loop(websocket, q: asyncio.Queue) -> None:
    try:
        while True:
            await websocket.send_text(json.dumps(await q.get()))
    except Exception:  # noqa: BLE001 - the socket closed
        return


class TuneServer:
    """Uvicorn serving :func:`make_app` on ``host``:``port`` (0 = a free port) in this thread or another. It
    answers only the Host names of its own address (and ``localhost`` on loopback, and ``host`` as the user
    gave it), and only its own origin on the WebSocket and POSTs."""

    def __init__(self, session: TuneSession, host: str = "127.0.0.1", port: int = 0, token: str | None = None):
        import socket

        _starlette, uvicorn = tune_dependencies()
        self.session, self.token = session, token or secrets.token_urlsafe(16)
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self.sock = socket.socket(family)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.sock.bind((host.strip("[]"), port))
        except OSError as exc:
            raise UsageError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
        self.host, self.port = host.strip("[]"), self.sock.getsockname()[1]
        config = uvicorn.Config(make_app(session, self.token, self.allowed_hosts()), log_level="warning",
                                ws_max_size=MAX_MESSAGE, lifespan="off", timeout_graceful_shutdown=1,
                                # no compression on loopback: a compressed flood packs thousands of 60 KiB
                                # messages into one read, which the server would decode and queue at once
                                ws_per_message_deflate=False,
                                limit_concurrency=64)
        self.server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None

    def allowed_hosts(self) -> set[str]:
        """The ``Host`` header values this server answers: its address as the URL names it, the name the user
        passed, ``localhost`` when bound to loopback, and this machine's names when bound to every interface."""
        import socket

        names = {self.host, _url_host(self.host), _url_host(self.url_host)}
        if self.host in ("127.0.0.1", "::1", "localhost"):
            names |= {"localhost", "127.0.0.1", "[::1]"}
        if self.host in ("0.0.0.0", "::", ""):
            names |= {"localhost", "127.0.0.1", "[::1]", socket.gethostname(), socket.getfqdn()}
        return {f"{_url_host(n)}:{self.port}" for n in names if n}

    @property
    def url_host(self) -> str:
        """The host part of the printed URL: loopback for a wildcard address, IPv6 in brackets."""
        host = {"0.0.0.0": "127.0.0.1", "": "127.0.0.1", "::": "::1"}.get(self.host, self.host)
        return _url_host(host)

    @property
    def url(self) -> str:
        return f"http://{self.url_host}:{self.port}/?token={self.token}"

    def serve(self) -> None:
        """Serve until Ctrl-C (or :meth:`stop`)."""
        self.server.run(sockets=[self.sock])

    def start(self) -> "TuneServer":
        """Serve on a background thread (tests, tools); returns once it accepts connections."""
        self._thread = threading.Thread(target=self.serve, name="clfx-tune-http", daemon=True)
        self._thread.start()
        t0 = time.monotonic()
        while not self.server.started and time.monotonic() - t0 < 30:
            time.sleep(0.02)
        return self

    def stop(self) -> None:
        self.server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=30)
        self.sock.close()
        self.session.close()


def tune_frame(config, inputs: list[str], frame: int):
    """The G-buffer of the frame ``clfx tune`` works on: (graph inputs, camera, the input specs of that frame),
    decoded by the job a ``clfx process`` run of that frame would build (so the page's image is the run's)."""
    from clfx.batch import BatchRunner
    from clfx.job import Job, frame_inputs
    from clfx.sequence import has_frame_token

    frames = [frame] if any(has_frame_token(s) for s in inputs) else None
    never_written = str(Path(tempfile.gettempdir()) / "clfx-tune-frame.png")  # the job's output is not written
    job = Job.from_config(config, list(inputs), never_written, frames=frames, frame=frame)
    try:
        data, cam, _ms = BatchRunner(job).decode(frame)
    except FileNotFoundError as exc:
        raise InputError(f"{exc.args[0]}: no such file (missing input)") from None
    return data.graph_inputs(), cam, frame_inputs(job, frame)


def tune_crypto(specs: list[str], layer: str | None = None):
    """(CryptoLayer, ranks) of the first Cryptomatte layer (or ``layer``) of a frame's files, for picking objects
    on the page; None when the files have none (or it cannot be decoded: a warning says why)."""
    from clfx.cryptomatte import CryptomatteError
    from clfx.io import parse_input_spec, read_cryptomatte, read_image_file

    files = [read_image_file(parse_input_spec(spec)[1]) for spec in specs]
    if not any(str(k).lower().startswith("cryptomatte/") for f in files for k in f.attrs):
        return None
    try:
        found, ranks, _f = read_cryptomatte(files, layer, "clfx tune")
    except CryptomatteError as exc:
        log.warning("%s; objects cannot be picked on the page", exc)
        return None
    return found, ranks


def tune_command(io, frame: int, specs: list[str] | None, size: tuple[int, int] | None = None) -> list[str]:
    """The command the page's settings extend (``flag_command``): ``clfx demo`` of that size, or ``clfx process``
    of the frame's inputs with the camera and preset of ``io``."""
    if specs is None:
        w, h = size or (1280, 720)
        return ["clfx", "demo", "--size", f"{w}x{h}", "--frame", str(frame), "-o", "demo.png"]
    command = ["clfx", "process", *specs, "-o", "out.png", "--frame", str(frame)]
    command += ["--camera", io.camera] if io.camera else (["--fov", f"{io.fov:g}"] if io.fov is not None else [])
    return command + (["--preset", io.preset] if io.preset else [])
