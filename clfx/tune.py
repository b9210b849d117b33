"""``clfx tune``: a live web page to tune the chain on one real frame.

The page (``clfx/tune_static/``: one HTML file, one script, one style sheet; no build step) is served by
Starlette on Uvicorn. Its controls are generated from :class:`~clfx.settings.GraphicsSettings`' own field
metadata (:func:`schema`). A change goes over a WebSocket, is checked by the settings themselves, and re-renders
the frame on the device. :class:`TuneSession` renders latest-wins on one thread, so a burst of slider moves
renders only the last value. A numeric change re-binds the plan's arguments, and only a structural change (a
pass on or off, another tonemap curve) builds a new plan.

Safety: the server binds 127.0.0.1 by default. Every request (page, assets, images, API, WebSocket) must carry
the session's token: the printed URL holds it, and the page keeps it in a same-site cookie. The server serves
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
import os
import secrets
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from clfx.errors import ClfxError, SettingsError, UsageError
from clfx.settings import (QUALITY_PRESETS, DepthOfField, Effects, GraphicsSettings, _kind_of, flag_specs,
                           iter_fields, tomllib)

log = logging.getLogger(__name__)

STATIC = Path(__file__).resolve().parent / "tune_static"
ASSETS = {"app.js": "text/javascript", "style.css": "text/css"}  # the only files served besides the page
VIEWS = ("output", "ssao", "ssgi", "ssr", "bloom", "coc", "depth", "normals")
MAX_MESSAGE = 64 * 1024  # a WebSocket message larger than this closes the socket

#: the group of a setting in the page, by name prefix (the order is the page's)
GROUPS = (("bloom", "Bloom"), ("ssao", "SSAO"), ("ssgi", "SSGI"), ("ssr", "SSR"), ("depth_of_field", "Depth of field"),
          ("color_grading", "Grading"), ("color_management", "Colour management"), ("effects", "Effects"),
          ("outline", "Outline"))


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


def group_of(dotted: str) -> str:
    for prefix, label in GROUPS:
        if dotted == prefix or dotted.startswith(prefix + "_") or dotted.startswith(prefix + "."):
            return label
    return "General"


def schema(s: GraphicsSettings, color_choices: dict[str, list[str]] | None = None) -> dict:
    """What the page builds its controls from: every setting (group, kind, range, unit, help, choices,
    default, value) and the presets."""
    defaults = flat_settings(GraphicsSettings())
    values = flat_settings(s)
    fields = []
    for dotted, f, _owner in iter_fields(s):
        kind = _kind_of(f)
        m = f.metadata
        item = {"name": dotted, "group": group_of(dotted), "kind": kind, "doc": m.get("doc", ""),
                "unit": m.get("unit") or "", "lo": m.get("lo"), "hi": m.get("hi"), "default": defaults[dotted],
                "value": values[dotted]}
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


def _nested_diff(a: dict, b: dict) -> dict:
    """The entries of ``a`` that differ from ``b`` (nested tables compared key by key)."""
    out = {}
    for k, v in a.items():
        if isinstance(v, dict) and isinstance(b.get(k), dict):
            d = _nested_diff(v, b[k])
            if d:
                out[k] = d
        elif b.get(k) != v:
            out[k] = v
    return out


def settings_toml(s: GraphicsSettings, everything: bool = False) -> str:
    """``clfx.toml`` text of ``s``: only what differs from the defaults, or every setting."""
    import tomli_w

    g = s.to_dict()
    return tomli_w.dumps({"graphics": g if everything else _nested_diff(g, GraphicsSettings().to_dict())})


def settings_from_toml(text: str) -> GraphicsSettings:
    """Settings from a config's text (its [graphics] table over the defaults); a SettingsError if it is bad."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(f"not valid TOML: {exc}") from None
    s = GraphicsSettings()
    s.update(doc.get("graphics", {}))
    return s.validate()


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


class TuneSession:
    """One frame (file G-buffer or the demo scene) on one device, with the settings being tuned.

    ``baseline`` is what the split view compares against (the config given at start, or the defaults);
    ``save_path`` is the one file Save writes; ``command`` is the ``clfx process``/``clfx demo`` line (without
    settings) that reproduces the page's image.
    """

    def __init__(self, runtime, settings: GraphicsSettings, *, inputs: dict[str, np.ndarray] | None = None,
                 camera=None, size: tuple[int, int] | None = None, frame: int = 0,
                 baseline: GraphicsSettings | None = None, save_path: str | Path = "clfx.toml",
                 command: list[str] | None = None) -> None:
        from clfx.pipeline import FrameProcessor

        if inputs is None and size is None:
            raise UsageError("a tune session needs inputs or a demo size")
        self.inputs, self.camera, self.frame = inputs, camera, frame
        self.size = size or (inputs["scene_color"].shape[1], inputs["scene_color"].shape[0])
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
        self.replace(s.validate())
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
                self._publish("current", self._render(self.proc, s, view, version))
            finally:
                with self._cond:
                    self._busy = False

    def _render(self, proc, s: GraphicsSettings, view: str, version: int) -> Rendered:
        from clfx.io import write_image
        from clfx.sheet import display_tile

        proc.settings = s
        capture = () if view == "output" else (view,)
        t0 = time.perf_counter()
        try:
            if self.inputs is None:
                res = proc.demo(*self.size, frame=self.frame, capture=capture)
            else:
                res = proc.process(self.inputs, frame=self.frame, capture=capture, camera=self.camera)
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
        return Rendered(version, view, path.read_bytes(), ms, res.pass_times_ms, proc.loads, proc.rebinds, error)

    def _publish(self, kind: str, r: Rendered) -> None:
        self.latest[kind] = r
        for fn in list(self.listeners):
            try:
                fn(kind, r)
            except Exception:  # noqa: BLE001 - a closed socket must not stop the renderer
                log.debug("tune listener failed", exc_info=True)

    # -- save ---------------------------------------------------------------------------------------
    def save(self, everything: bool = False) -> dict:
        from clfx.files import release_temporary, temporary_path

        text = settings_toml(self.settings, everything)
        tmp = temporary_path(self.save_path)  # clfx's temporaries: removed on SIGINT, or as stale later
        try:
            tmp.write_text(text)
            os.replace(tmp, self.save_path)
        finally:
            tmp.unlink(missing_ok=True)
            release_temporary(tmp)
        self.baseline = self.settings.copy()
        self.request(before=True)
        base = self.command
        return {"path": str(self.save_path), "toml": text,
                "command": " ".join(base + ["--config", str(self.save_path)]),
                "flags": " ".join(flag_command(base, self.settings))}


# ---------------------------------------------------------------------------------------------------
# the web app
# ---------------------------------------------------------------------------------------------------
def make_app(session: TuneSession, token: str):
    """The Starlette app of a session; every request must carry ``token`` (query, header or cookie)."""
    tune_dependencies()
    from starlette.applications import Starlette
    from starlette.responses import HTMLResponse, JSONResponse, PlainTextResponse, Response
    from starlette.routing import Route, WebSocketRoute
    from starlette.websockets import WebSocketDisconnect

    def authorised(conn) -> bool:
        got = conn.query_params.get("token") or conn.headers.get("x-clfx-token") or conn.cookies.get("clfx_token")
        return bool(got) and secrets.compare_digest(str(got), token)

    def refuse() -> Response:
        return PlainTextResponse("clfx tune: missing or wrong token (use the URL clfx tune printed)", 403)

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
        if not authorised(request):
            return refuse()
        resp = HTMLResponse((STATIC / "index.html").read_text())
        resp.set_cookie("clfx_token", token, httponly=True, samesite="strict")
        return resp

    async def asset(request):
        name = request.path_params["name"]
        if not authorised(request):
            return refuse()
        if name not in ASSETS:  # a fixed list: no client path is ever opened
            return PlainTextResponse("not found", 404)
        return Response((STATIC / name).read_bytes(), media_type=ASSETS[name])

    async def api_schema(request):
        if not authorised(request):
            return refuse()
        doc = schema(session.settings, color_choices())
        doc.update(version=session.version, view=session.view, size=list(session.size),
                   save_path=str(session.save_path), command=" ".join(session.command))
        return JSONResponse(doc)

    async def image(request):
        if not authorised(request):
            return refuse()
        r = session.latest.get(request.path_params["which"])
        if r is None:
            return PlainTextResponse("not rendered yet", 404)
        return Response(r.png, media_type="image/png", headers={"Cache-Control": "no-store"})

    async def save(request):
        if not authorised(request):
            return refuse()
        body = await _json_body(request)
        try:
            return JSONResponse(session.save(bool(body.get("all"))))
        except OSError as exc:
            return JSONResponse({"error": f"cannot write {session.save_path}: {exc.strerror or exc}"}, 500)

    async def load(request):
        if not authorised(request):
            return refuse()
        text = (await request.body())[:MAX_MESSAGE].decode("utf-8", "replace")
        try:
            session.replace(settings_from_toml(text))
        except SettingsError as exc:
            return JSONResponse({"error": str(exc)}, 400)
        return JSONResponse({"settings": flat_settings(session.settings), "version": session.version})

    async def _json_body(request) -> dict:
        raw = (await request.body())[:MAX_MESSAGE]
        try:
            v = json.loads(raw or b"{}")
        except ValueError:
            return {}
        return v if isinstance(v, dict) else {}

    sockets: set = set()

    def listener(kind: str, r: Rendered) -> None:
        msg = {"type": "rendered", "which": kind, "version": r.version, "view": r.view, "ms": round(r.ms, 2),
               "passes": {k: round(v, 3) for k, v in r.passes.items()}, "loads": r.loads, "rebinds": r.rebinds,
               "error": r.error, "url": f"/image/{kind}?v={session.renders}"}
        for q, loop in list(sockets):
            loop.call_soon_threadsafe(_offer, q, msg)

    session.listeners.append(listener)

    async def ws(websocket):
        if not authorised(websocket):
            await websocket.close(code=4403)
            return
        await websocket.accept()
        q: asyncio.Queue = asyncio.Queue(maxsize=8)
        entry = (q, asyncio.get_running_loop())
        sockets.add(entry)
        sender = asyncio.create_task(_send_loop(websocket, q))
        for kind in ("before", "current"):  # what is already rendered
            if kind in session.latest:
                listener(kind, session.latest[kind])
        try:
            while True:
                raw = await websocket.receive_text()
                if len(raw) > MAX_MESSAGE:
                    await websocket.close(code=1009)
                    break
                _offer(q, _handle(raw))
        except WebSocketDisconnect:
            pass
        finally:
            sockets.discard(entry)
            sender.cancel()

    def _handle(raw: str) -> dict:
        try:
            msg = json.loads(raw)
            kind = msg.get("type")
            if kind == "set":
                session.apply(dict(msg.get("changes") or {}))
            elif kind == "preset":
                session.preset(str(msg.get("kind")), str(msg.get("name")))
            elif kind == "view":
                session.set_view(str(msg.get("view")))
            elif kind == "focus":
                session.focus_at(int(msg.get("x")), int(msg.get("y")))
            else:
                raise SettingsError(f"unknown message type {kind!r}")
        except SettingsError as exc:
            return {"type": "error", "field": _field_of(msg if "msg" in locals() else {}), "message": str(exc),
                    "settings": flat_settings(session.settings)}
        except (ValueError, TypeError, AttributeError) as exc:
            return {"type": "error", "field": None, "message": f"bad message: {exc}",
                    "settings": flat_settings(session.settings)}
        return {"type": "state", "settings": flat_settings(session.settings), "version": session.version}

    routes = [Route("/", index), Route("/static/{name}", asset), Route("/api/schema", api_schema),
              Route("/image/{which}", image), Route("/api/save", save, methods=["POST"]),
              Route("/api/load", load, methods=["POST"]), WebSocketRoute("/ws", ws)]
    return Starlette(routes=routes)


def _field_of(msg: dict) -> str | None:
    changes = msg.get("changes") if isinstance(msg, dict) else None
    return next(iter(changes), None) if isinstance(changes, dict) and changes else None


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
    """Uvicorn serving :func:`make_app` on ``host``:``port`` (0 = a free port) in this thread or another."""

    def __init__(self, session: TuneSession, host: str = "127.0.0.1", port: int = 0, token: str | None = None):
        import socket

        _starlette, uvicorn = tune_dependencies()
        self.session, self.token = session, token or secrets.token_urlsafe(16)
        self.sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            raise UsageError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
        self.host, self.port = host, self.sock.getsockname()[1]
        config = uvicorn.Config(make_app(session, self.token), log_level="warning", ws_max_size=MAX_MESSAGE,
                                lifespan="off")
        self.server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        return f"http://{host}:{self.port}/?token={self.token}"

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
