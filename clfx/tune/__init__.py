"""``clfx tune``: a live web page to tune the chain on one real frame.

* :mod:`clfx.tune.schema` - what the page shows of the settings (flat values, the controls' schema).
* :mod:`clfx.tune.session` - :class:`TuneSession`: the settings being tuned, latest-wins renders, saving; testable
  without a server.
* :mod:`clfx.tune.app` - the Starlette app: token and origin checks, routes, the WebSocket's messages.
* :mod:`clfx.tune.server` - :class:`TuneServer`: Uvicorn on loopback, from a thread.
* :mod:`clfx.tune.frame` - the frame a session works on, and the command line that reproduces its settings.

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

from clfx.config.toml import merge_graphics, settings_toml
from clfx.tune.app import AUTH_SECONDS, MAX_INBOX, MAX_PENDING_BYTES, MAX_SOCKETS, make_app, parse_message, url_host
from clfx.tune.frame import flag_command, tune_command, tune_crypto, tune_dependencies, tune_frame
from clfx.tune.schema import (ASSETS, MAX_MESSAGE, STATIC, VIEWS, flat_settings, read_only_message, schema,
                              settings_from_toml)
from clfx.tune.server import TuneServer
from clfx.tune.session import Rendered, TuneSession, reduce_frame

# the names these had before the package (tests and scripts import them)
_reduce_frame = reduce_frame
_url_host = url_host

__all__ = ["ASSETS", "AUTH_SECONDS", "MAX_INBOX", "MAX_MESSAGE", "MAX_PENDING_BYTES", "MAX_SOCKETS", "Rendered", "STATIC",
           "TuneServer", "TuneSession", "VIEWS", "flag_command", "flat_settings", "make_app", "merge_graphics",
           "parse_message", "read_only_message", "reduce_frame", "schema", "settings_from_toml", "settings_toml",
           "tune_command", "tune_crypto", "tune_dependencies", "tune_frame", "url_host"]
