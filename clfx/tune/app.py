"""The tune page's web app (Starlette): token and origin checks, the routes, the WebSocket's messages."""
from __future__ import annotations

import asyncio
import json
import logging
import secrets
from typing import Any

from clfx import color
from clfx.errors import ClfxError, SettingsError, one_line, printable
from clfx.tune.frame import tune_dependencies
from clfx.tune.schema import ASSETS, MAX_MESSAGE, STATIC, flat_settings, schema
from clfx.tune.session import Rendered, TuneSession

log = logging.getLogger(__name__)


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
    # (here: Starlette is clfx[tune]'s; tune_dependencies() said how to install it)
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


def url_host(host: str) -> str:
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
