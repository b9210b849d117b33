"""The tune server: Uvicorn on loopback by default, started and stopped from a thread."""
from __future__ import annotations

import logging
import secrets
import socket
import threading
import time

from clfx.errors import UsageError
from clfx.tune.app import make_app, url_host
from clfx.tune.frame import tune_dependencies
from clfx.tune.schema import MAX_MESSAGE
from clfx.tune.session import TuneSession

log = logging.getLogger(__name__)


class TuneServer:
    """Uvicorn serving :func:`make_app` on ``host``:``port`` (0 = a free port) in this thread or another. It
    answers only the Host names of its own address (and ``localhost`` on loopback, and ``host`` as the user
    gave it), and only its own origin on the WebSocket and POSTs."""

    def __init__(self, session: TuneSession, host: str = "127.0.0.1", port: int = 0, token: str | None = None):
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
        names = {self.host, url_host(self.host), url_host(self.url_host)}
        if self.host in ("127.0.0.1", "::1", "localhost"):
            names |= {"localhost", "127.0.0.1", "[::1]"}
        if self.host in ("0.0.0.0", "::", ""):
            names |= {"localhost", "127.0.0.1", "[::1]", socket.gethostname(), socket.getfqdn()}
        return {f"{url_host(n)}:{self.port}" for n in names if n}

    @property
    def url_host(self) -> str:
        """The host part of the printed URL: loopback for a wildcard address, IPv6 in brackets."""
        host = {"0.0.0.0": "127.0.0.1", "": "127.0.0.1", "::": "::1"}.get(self.host, self.host)
        return url_host(host)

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
