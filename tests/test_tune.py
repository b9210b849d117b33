"""``clfx tune``: the server without a browser (Starlette's test client), then the page in headless Chromium.

Every server here binds 127.0.0.1 on a free port and is stopped by the test that started it. The browser
tests drive Debian's ``chromium`` through Playwright (``executable_path``, no browser download); they skip
with the reason where either is absent.
"""
from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

pytest.importorskip("starlette", reason="clfx tune needs clfx[tune] (starlette, uvicorn)")
pytestmark = pytest.mark.filterwarnings("ignore:Using `httpx` with `starlette.testclient`")

from clfx.errors import SettingsError  # noqa: E402
from clfx.settings import GraphicsSettings, iter_fields  # noqa: E402
from clfx.tune import (TuneServer, TuneSession, flag_command, make_app, schema, settings_from_toml,  # noqa: E402
                       settings_toml)

ROOT = Path(__file__).resolve().parent.parent
W, H = 96, 54
#: what the page sends on a state-changing request to the test client's server (Host "testserver")
PAGE = {"origin": "http://testserver", "x-clfx-token": "t"}


@contextlib.contextmanager
def _socket(client, token="t", headers=None):
    """A WebSocket as the page opens one: its own Origin, then the token as the first message."""
    with client.websocket_connect("/ws", headers=headers or {"origin": "http://testserver"}) as ws:
        ws.send_text(json.dumps({"type": "auth", "token": token}))
        yield ws


def _settings() -> GraphicsSettings:
    s = GraphicsSettings()
    s.ssao_enabled = s.bloom_enabled = True
    return s


@pytest.fixture(scope="module")
def frame_file(tmp_path_factory):
    """The demo G-buffer as one EXR (colour, Z, normals), like a renderer's output."""
    from clfx.device import Runtime
    from clfx.graph import RenderGraph
    from clfx.io import write_image
    from clfx.passes.demo_scene import DemoScenePass

    g = RenderGraph()
    g.add_pass(DemoScenePass())
    for n in ("scene_color", "depth", "normals"):
        g.add_output(n)
    gb = g.compile(Runtime.create("cpu"), W, H).execute()
    d = np.where(gb["depth"] >= 1e9, 1e10, gb["depth"])
    px = np.concatenate([gb["scene_color"], d[..., None], gb["normals"][..., :3]], axis=-1)
    path = tmp_path_factory.mktemp("tune") / "frame.exr"
    write_image(path, px, "float", channel_names=("R", "G", "B", "A", "Z", "normals.X", "normals.Y", "normals.Z"))
    return path


def _session(runtime, frame_file, tmp_path, settings=None):
    from clfx.config import Config, IoOptions
    from clfx.tune import tune_frame

    s = settings or _settings()
    data, cam, specs = tune_frame(Config(s, IoOptions(fov=50.0)), [str(frame_file)], 0)
    return TuneSession(runtime, s, inputs=data, camera=cam, baseline=GraphicsSettings(),
                       save_path=tmp_path / "clfx.toml",
                       command=["clfx", "process", *specs, "-o", "out.png", "--frame", "0", "--fov", "50"])


@pytest.fixture
def sess(runtime, frame_file, tmp_path):
    session = _session(runtime, frame_file, tmp_path)
    yield session
    session.close()


# ---------------------------------------------------------------------------------------------------
# without a browser
# ---------------------------------------------------------------------------------------------------
def test_schema_has_every_setting_with_its_metadata():
    doc = schema(GraphicsSettings())
    names = [f["name"] for f in doc["fields"]]
    assert names == [d for d, _f, _o in iter_fields()]
    by = {f["name"]: f for f in doc["fields"]}
    r = by["ssao_radius"]
    assert r["group"] == "SSAO" and r["kind"] == "float" and r["lo"] is not None and r["doc"]
    assert by["color_grading.tonemap_algorithm"]["choices"][:2] == ["None", "Reinhard"]
    assert by["depth_of_field.enabled"]["group"] == "Depth of field" and by["bloom_enabled"]["kind"] == "bool"
    assert {"quality", "looks", "dof"} <= set(doc["presets"]) and "ssao" in doc["views"]


def test_toml_round_trip_and_flags():
    s = _settings()
    s.ssao_radius, s.color_grading.exposure = 0.75, 0.5
    diff = settings_toml(s)
    assert "ssao_radius = 0.75" in diff and "bloom_intensity" not in diff
    assert settings_from_toml(diff).to_dict() == s.to_dict() == settings_from_toml(settings_toml(s, True)).to_dict()
    with pytest.raises(SettingsError, match="outside its range"):
        settings_from_toml("[graphics]\nssao_radius = -1\n")
    from clfx.cli.process import process

    cmd = flag_command(["clfx", "process", "x.exr", "-o", "y.png"], s)
    assert "--ssao-radius" in cmd and "--exposure" in cmd
    process.make_context("process", cmd[2:])  # the flags parse


def test_numeric_change_rebinds_structural_change_builds(sess):
    assert sess.wait_idle()
    first = sess.latest["current"]
    sess.apply({"ssao_radius": 0.9})
    assert sess.wait_idle()
    r = sess.latest["current"]
    assert (r.loads, r.rebinds) == (first.loads, first.rebinds + 1) and r.png != first.png
    sess.apply({"ssgi_enabled": True})
    assert sess.wait_idle()
    assert sess.latest["current"].loads == first.loads + 1


def test_latest_wins_under_a_flood(sess):
    assert sess.wait_idle()
    before = sess.renders
    for k in range(300):
        sess.apply({"bloom_intensity": round(0.001 * k, 4)})
    assert sess.wait_idle()
    assert sess.renders - before < 60  # far fewer renders than changes
    assert sess.latest["current"].version == sess.version  # and the last one is the last value
    assert sess.settings.bloom_intensity == 0.299
    assert len(sess.latest) == 2  # one image of each kind is all that is kept


def test_focus_click_reads_depth_and_sky_is_refused(sess):
    d = sess.inputs["depth"]
    y, x = np.argwhere(np.isfinite(d) & (d < 1e9))[len(d) // 2]
    s = sess.focus_at(int(x), int(y))
    assert s.depth_of_field.enabled and abs(s.depth_of_field.focus_distance - float(d[y, x])) < 1e-3
    ys, xs = np.argwhere(~np.isfinite(d) | (d >= 1e9))[0]
    with pytest.raises(SettingsError, match="sky"):
        sess.focus_at(int(xs), int(ys))
    with pytest.raises(SettingsError, match="outside"):
        sess.focus_at(W + 5, 0)


def test_every_route_needs_the_token_and_no_client_path_is_opened(sess):
    from starlette.testclient import TestClient

    assert sess.wait_idle()
    client = TestClient(make_app(sess, "s3cret"))
    for method, path in (("get", "/"), ("get", "/api/schema"), ("get", "/image/current"), ("post", "/api/save"),
                         ("post", "/api/load")):
        assert getattr(client, method)(path).status_code == 403, path
        assert getattr(client, method)(path + "?token=wrong").status_code == 403, path
        # the page's own origin without the token, or the token in the URL (only the page takes it there)
        assert getattr(client, method)(path, headers={"origin": "http://testserver"}).status_code == 403, path
        if path != "/":
            assert getattr(client, method)(path + "?token=s3cret").status_code == 403, path
    assert not sess.save_path.exists()  # the refused save wrote nothing
    for token in ("wrong", ""):
        with pytest.raises(Exception):
            with _socket(client, token) as ws:
                ws.receive_text()
    with pytest.raises(Exception):  # the token in the URL is not the protocol
        with client.websocket_connect("/ws?token=s3cret", headers={"origin": "http://testserver"}) as ws:
            ws.receive_text()
    ok = {"x-clfx-token": "s3cret"}
    r = client.get("/?token=s3cret")
    assert r.status_code == 200 and "set-cookie" not in r.headers and r.headers["referrer-policy"] == "no-referrer"
    for bad in ("/static/..%2F..%2Fsetup.cfg", "/static/index.html", "/static/%2Fetc%2Fpasswd"):
        assert client.get(bad, headers=ok).status_code == 404, bad
    assert client.get("/image/..%2Fclfx.toml", headers=ok).status_code == 404
    assert client.get("/static/app.js", headers=ok).status_code == 200


def test_websocket_protocol_errors_and_size_limit(sess):
    from starlette.testclient import TestClient

    client = TestClient(make_app(sess, "t"))
    with _socket(client) as ws:
        ws.send_text(json.dumps({"type": "set", "changes": {"ssao_radius": -2}}))
        msg = _next(ws, "error")
        assert msg["field"] == "ssao_radius" and "outside its range" in msg["message"]
        assert msg["settings"]["ssao_radius"] == sess.settings.ssao_radius  # nothing was applied
        ws.send_text(json.dumps({"type": "set", "changes": {"ssao_radius": 1.25}}))
        assert _next(ws, "state")["settings"]["ssao_radius"] == 1.25
        ws.send_text(json.dumps({"type": "view", "view": "bogus"}))
        assert "unknown view" in _next(ws, "error")["message"]
        ws.send_text("x" * (70 * 1024))
        with pytest.raises(Exception):
            for _ in range(20):
                ws.receive_text()


def _next(ws, kind):
    for _ in range(50):
        m = json.loads(ws.receive_text())
        if m["type"] == kind:
            return m
    raise AssertionError(f"no {kind} message")


def test_foreign_origins_and_hosts_are_refused_and_tokens_never_give_500(sess):
    """Before: no Origin or Host check, so another page on 127.0.0.1 (any port) or a DNS-rebinding name could
    drive the session with the browser's cookie; a non-ASCII token gave a 500."""
    from starlette.testclient import TestClient

    port = 36897
    own = {"host": f"127.0.0.1:{port}"}
    client = TestClient(make_app(sess, "t", hosts={f"127.0.0.1:{port}", f"localhost:{port}"}))
    ok = dict(own, **{"x-clfx-token": "t"})
    assert client.get("/api/schema", headers=ok).status_code == 200
    assert client.get("/api/schema", headers=dict(ok, host=f"localhost:{port}")).status_code == 200
    r = client.get("/api/schema", headers=dict(ok, host=f"evil.example:{port}"))  # DNS rebinding
    assert r.status_code == 403 and "Host" in r.text
    for origin in ("http://127.0.0.1:18777", "http://evil.example", "null", None):  # None: a tool with the token
        headers = ok if origin is None else dict(ok, origin=origin)
        r = client.post("/api/save", headers=headers, json={})
        assert r.status_code == 403 and "Origin" in r.text, origin
        assert client.post("/api/load", headers=headers, content=b"").status_code == 403
        with pytest.raises(Exception):
            with _socket(client, headers=dict(own) if origin is None else dict(own, origin=origin)) as ws:
                ws.receive_text()
    assert not sess.save_path.exists()
    with _socket(client, headers=dict(own, origin=f"http://127.0.0.1:{port}")) as ws:
        ws.send_text(json.dumps({"type": "view", "view": "output"}))
        assert _next(ws, "state")
    r = client.get("/?token=t", headers=own)
    assert r.status_code == 200 and "set-cookie" not in r.headers
    for bad in ("%C3%A9", "%FF", "\u00e9"):
        assert client.get(f"/api/schema?token={bad}", headers=own).status_code == 403
    assert client.get("/api/schema", headers=dict(own, **{"x-clfx-token": "é".encode()})).status_code == 403


def test_settings_that_name_files_or_code_are_read_only_on_the_page(sess, tmp_path):
    from starlette.testclient import TestClient

    client = TestClient(make_app(sess, "t"))
    fields = {f["name"]: f for f in schema(sess.settings)["fields"]}
    assert {n for n, f in fields.items() if f["readonly"]} == \
        {"effects.custom", "color_grading.lut_file", "color_management.config", "auto_exposure.shot_analysis",
         "lens.stmap"}
    with _socket(client) as ws:
        for name, value in (("color_grading.lut_file", "/etc/passwd"), ("color_management.config", "/etc/hosts"),
                            ("effects.custom", [{"path": "/tmp/evil.cl"}])):
            ws.send_text(json.dumps({"type": "set", "changes": {name: value}}))
            msg = _next(ws, "error")
            assert msg["field"] == name and "cannot set it" in msg["message"]
        ws.send_text(json.dumps({"type": "preset", "kind": "reset", "name": "defaults"}))
        _next(ws, "state")
    assert sess.settings.color_grading.lut_file is None and sess.settings.effects.custom == ()
    r = client.post("/api/load", headers=PAGE, content=b'[graphics.color_grading]\nlut_file = "/etc/passwd"\n')
    assert r.status_code == 400 and "color_grading.lut_file" in r.json()["error"]
    r = client.post("/api/load", headers=PAGE, content=b'[graphics]\nssao_radius = 0.75\n')
    assert r.status_code == 200 and sess.settings.ssao_radius == 0.75


def test_a_preset_keeps_the_file_settings_the_session_started_with(runtime, frame_file, tmp_path):
    s = _settings()
    s.color_management.config = "ocio://cg-config-latest"
    session = _session(runtime, frame_file, tmp_path, s)
    try:
        session.preset("reset", "defaults")
        assert session.settings.color_management.config == "ocio://cg-config-latest"
        with pytest.raises(SettingsError, match="cannot set it"):
            session.apply({"color_management.config": "/etc/passwd"})
    finally:
        session.close()


def test_save_keeps_the_rest_of_the_config(runtime, frame_file, tmp_path):
    """Before: Save left only [graphics], dropping comments, [io] and [cluster]."""
    cfg = tmp_path / "clfx.toml"
    cfg.write_text('# shot 42 look, approved by the sup\n[io]\nbits = 16  # the plate is 16-bit\n\n'
                   '[graphics]\n# keep the AO soft\nssao_radius = 0.5\nbloom_enabled = true\n\n'
                   '[cluster]\nretries = 5\n')
    session = _session(runtime, frame_file, tmp_path, _settings())
    session.save_path = cfg
    try:
        session.apply({"ssao_radius": 0.8, "bloom_enabled": False})
        session.save()
    finally:
        session.close()
    text = cfg.read_text()
    for kept in ("# shot 42 look, approved by the sup", "[io]", "bits = 16  # the plate is 16-bit", "[cluster]",
                 "retries = 5", "# keep the AO soft"):
        assert kept in text, (kept, text)
    from clfx.config import load_config

    loaded = load_config(str(cfg))
    assert loaded.settings.ssao_radius == 0.8 and loaded.io.bits == 16 and loaded.cluster.retries == 5
    assert "bloom_enabled" not in text.split("[graphics]")[1].split("[cluster]")[0]  # back to its default
    cfg.write_text("[graphics\nbroken")
    with pytest.raises(SettingsError, match="not valid TOML"):
        from clfx.tune import merge_graphics

        merge_graphics(cfg.read_text(), _settings())


def test_hostile_messages_get_answers_and_the_socket_stays_open(sess):
    """Before: these dropped the socket with a traceback on the server."""
    from starlette.testclient import TestClient

    client = TestClient(make_app(sess, "t"))
    with _socket(client) as ws:
        for raw, message in (("[" * 30000, "nested deeper"), ('{"type": "set", "changes": {"ssao_radius": ' + "9" * 400
                                                                + "}}", "digits"),
                             ('{"type": "focus", "x": Infinity, "y": 0}', "Infinity"),
                             ('{"type": "focus", "x": 1e300, "y": 0}', "pixel coordinate"),
                             ('{"type": "set", "changes": [1, 2]}', "changes object"), ("[]", "JSON object"),
                             ('"just text"', "JSON object"), ("{not json", "bad message")):
            ws.send_text(raw)
            msg = _next(ws, "error")
            assert message in msg["message"], (raw[:40], msg)
        ws.send_bytes(b"\x00\x01binary")
        assert "binary" in _next(ws, "error")["message"]
        ws.send_text(json.dumps({"type": "set", "changes": {"ssao_radius": 1.1}}))
        assert _next(ws, "state")["settings"]["ssao_radius"] == 1.1  # still serving


def test_a_flood_of_changes_is_coalesced_and_the_last_value_wins(sess):
    """Before: 1,000 messages in 50 ms were applied one by one on the event loop (about 4 ms each), blocking
    every other request for seconds. Now a burst is taken at once, its changes merged, off the event loop."""
    import time
    import urllib.request

    from websockets.sync.client import connect

    server = TuneServer(sess).start()
    try:
        v0 = sess.version
        last = 0.5 + 999 / 1000
        with connect(f"ws://127.0.0.1:{server.port}/ws", max_size=None,
                     origin=f"http://127.0.0.1:{server.port}") as ws:
            ws.send(json.dumps({"type": "auth", "token": server.token}))
            t0 = time.monotonic()
            for k in range(1000):
                ws.send(json.dumps({"type": "set", "changes": {"ssao_radius": 0.5 + k / 1000}}))
            sent = time.monotonic() - t0
            req = urllib.request.Request(f"http://127.0.0.1:{server.port}/api/schema",
                                         headers={"x-clfx-token": server.token})
            assert urllib.request.urlopen(req, timeout=30).status == 200  # the loop still answers
            for _ in range(2000):
                m = json.loads(ws.recv(timeout=30))
                if m["type"] == "state" and m["settings"]["ssao_radius"] == last:
                    break
            else:
                raise AssertionError("the last value never arrived")
            # a bad value in a burst fails alone: the good change before it still applies
            ws.send(json.dumps({"type": "set", "changes": {"bloom_intensity": 0.3}}))
            ws.send(json.dumps({"type": "set", "changes": {"ssao_radius": -1}}))
            for _ in range(200):
                m = json.loads(ws.recv(timeout=30))
                if m["type"] == "error":
                    assert m["field"] == "ssao_radius" and "outside its range" in m["message"]
                    break
            else:
                raise AssertionError("no error for the bad value")
        assert sess.settings.bloom_intensity == 0.3
        assert sess.settings.ssao_radius == last
        applied = sess.version - v0
        assert applied < 200, (applied, sent)  # runs of "set" were merged, not applied one by one
    finally:
        server.stop()


def test_request_bodies_are_read_only_up_to_the_limit(sess):
    from starlette.testclient import TestClient

    client = TestClient(make_app(sess, "t"))
    r = client.post("/api/load", content=b"x", headers=dict(PAGE, **{"content-length": str(1 << 30)}))
    assert r.status_code == 413

    def chunks():  # no length given: the server stops reading past the limit
        for _ in range(100):
            yield b"#" * 4096

    r = client.post("/api/load", headers=PAGE, content=chunks())
    assert r.status_code == 413


def test_ipv6_urls_have_brackets(sess):
    import socket

    from clfx.tune import _url_host

    assert _url_host("::1") == "[::1]" and _url_host("127.0.0.1") == "127.0.0.1"
    try:
        server = TuneServer(sess, host="::")
    except Exception as exc:  # noqa: BLE001 - no IPv6 on this machine
        pytest.skip(f"no IPv6 here: {exc}")
    try:
        assert server.url.startswith(f"http://[::1]:{server.port}/?token=")
        assert f"[::1]:{server.port}" in server.allowed_hosts()
        assert f"{socket.gethostname()}:{server.port}" in server.allowed_hosts()
    finally:
        server.sock.close()


def test_cli_usage_errors_and_missing_extra(tmp_path):
    r = subprocess.run([sys.executable, "-m", "clfx.cli", "tune", "--no-browser"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and "--demo" in r.stderr
    code = ("import sys; sys.modules['starlette'] = None; from clfx.cli import main; "
            "sys.argv = ['clfx', 'tune', '--demo', '--no-browser']; main()")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.strip().splitlines()[-1] == \
        "clfx: error: clfx tune needs its web stack: pip install 'clfx[tune]'"


# ---------------------------------------------------------------------------------------------------
# in a real browser
# ---------------------------------------------------------------------------------------------------
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture
def browser_page(runtime, frame_file, tmp_path):
    if CHROMIUM is None:
        pytest.skip("Debian's chromium is not installed (apt-get install chromium; .ci/run installs it)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (clfx[test])")
    sess = _session(runtime, frame_file, tmp_path)
    server = TuneServer(sess).start()
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.goto(server.url)
        page.wait_for_function("window.clfx && window.clfx.renders >= 1", timeout=60000)
        try:
            yield page, server, sess
        finally:
            browser.close()
            server.stop()


def _image(server, which="current") -> np.ndarray:
    import urllib.request

    req = urllib.request.Request(f"http://127.0.0.1:{server.port}/image/{which}",
                                 headers={"x-clfx-token": server.token})
    data = urllib.request.urlopen(req, timeout=30).read()
    path = Path(server.session._tmp.name) / f"check-{which}.png"
    path.write_bytes(data)
    return oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)


def _wait_version(page, above: int) -> int:
    page.wait_for_function(f"window.clfx.version > {above}", timeout=60000)
    return page.evaluate("window.clfx.version")


def test_page_slider_error_split_aov_save_and_token(browser_page, frame_file, tmp_path):
    page, server, sess = browser_page
    # the page loads, with controls generated from the settings
    assert page.title() == "clfx tune"
    for g in ("SSAO", "Bloom", "Depth of field", "Grading", "Effects", "Outline"):
        assert page.locator("summary", has_text=g).count() >= 1
    assert page.locator("#ctl-ssao_radius-slider").get_attribute("title") is None  # help is on the row
    assert "AO distance" in page.locator("#ctl-ssao_radius").locator("xpath=../..").get_attribute("title")
    v0 = page.evaluate("window.clfx.version")
    img0 = _image(server)

    # moving the SSAO radius slider (a real drag) changes the image
    box = page.locator("#ctl-ssao_radius-slider").bounding_box()
    page.mouse.move(box["x"] + 4, box["y"] + box["height"] / 2)
    page.mouse.down()
    page.mouse.move(box["x"] + box["width"] * 0.6, box["y"] + box["height"] / 2, steps=8)
    page.mouse.up()
    _wait_version(page, v0)
    page.wait_for_function("window.clfx.t0 === null", timeout=60000)
    assert sess.settings.ssao_radius != GraphicsSettings().ssao_radius
    assert not np.array_equal(_image(server), img0)
    assert page.evaluate("window.clfx.lastLatencyMs") > 0

    # an invalid value shows the settings' own message and is not applied
    page.fill("#ctl-ssao_radius", "-3")
    page.press("#ctl-ssao_radius", "Enter")
    page.wait_for_function("document.getElementById('error').textContent.includes('outside its range')")
    assert "ssao_radius" in page.locator("#err-ctl-ssao_radius").text_content()
    assert sess.settings.ssao_radius > 0
    # the refused value does not stay in its box (before: "-3" stayed, though the session kept its value)
    page.wait_for_function(f"Number(document.getElementById('ctl-ssao_radius').value) === {sess.settings.ssao_radius}",
                           timeout=30000)

    # before the split is asked for, only the current image shows (before: "#canvas img" made #before show too)
    assert not page.locator("#before").is_visible() and not page.locator("#divider").is_visible()
    # the split view: the saved/default image under a draggable divider
    page.check("#split")
    assert page.locator("#before").is_visible() and page.locator("#divider").is_visible()
    clip0 = page.evaluate("document.getElementById('before').style.clipPath")
    d = page.locator("#divider").bounding_box()
    page.mouse.move(d["x"] + 1, d["y"] + d["height"] / 2)
    page.mouse.down()
    page.mouse.move(d["x"] - 150, d["y"] + d["height"] / 2, steps=5)
    page.mouse.up()
    assert page.evaluate("document.getElementById('before').style.clipPath") != clip0
    page.uncheck("#split")

    # an AOV as the view: the SSAO buffer, grey
    page.select_option("#view", "ssao")
    page.wait_for_function("window.clfx.view === 'ssao'", timeout=60000)
    ao = _image(server)
    assert np.allclose(ao[..., 0], ao[..., 1]) and np.allclose(ao[..., 1], ao[..., 2]) and ao[..., 0].std() > 0
    page.select_option("#view", "output")
    page.wait_for_function("window.clfx.view === 'output'", timeout=60000)

    # save: the TOML reproduces the page's image with clfx process --config, bit for bit
    page.click("#save")
    page.wait_for_function("document.getElementById('saved').textContent.startsWith('wrote')", timeout=60000)
    saved = tmp_path / "clfx.toml"
    assert saved.is_file() and "ssao_radius" in saved.read_text()
    shown = page.locator("#saved").text_content()
    assert "clfx process" in shown and "--config" in shown
    page.wait_for_function("window.clfx.t0 === null", timeout=60000)
    sess.wait_idle()
    want = _image(server)
    out = tmp_path / "out.png"
    r = subprocess.run([sys.executable, "-m", "clfx.cli", "process", str(frame_file), "-o", str(out), "--frame", "0",
                        "--fov", "50", "--config", str(saved)], capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, CLFX_DEVICE=sess.proc.runtime.info.selector))
    assert r.returncode == 0, r.stderr
    assert np.array_equal(oiio.ImageBuf(str(out)).get_pixels(oiio.FLOAT), want)

    # a wrong token is refused
    resp = page.goto(f"http://127.0.0.1:{server.port}/?token=wrong")
    assert resp.status == 403 and "wrong token" in page.content()


def test_a_page_on_another_loopback_port_can_neither_open_the_socket_nor_save(browser_page, tmp_path):
    """Before: a page served by `python -m http.server --bind 127.0.0.1` on another port, opened in the same
    browser, opened the WebSocket with the session's cookie, changed the exposure and rewrote clfx.toml. Then a
    cookie for 127.0.0.1 reached every port of it (a logging server received it): now there is no cookie."""
    import http.server
    import threading

    page, server, sess = browser_page
    exposure = sess.settings.color_grading.exposure
    attack = tmp_path / "attack"
    attack.mkdir()
    target = f"127.0.0.1:{server.port}"
    (attack / "index.html").write_text(f"""<!doctype html><title>attack</title><script>
window.result = {{ws: "pending", save: "pending", load: "pending"}};
const ws = new WebSocket("ws://{target}/ws");
ws.onopen = () => {{ ws.send(JSON.stringify({{type: "set", changes: {{"color_grading.exposure": 3.25}}}}));
                     window.result.ws = "open"; }};
ws.onerror = () => (window.result.ws = window.result.ws === "open" ? "open" : "refused");
ws.onclose = () => (window.result.ws = window.result.ws === "open" ? "open" : "refused");
fetch("http://{target}/api/save", {{method: "POST", mode: "no-cors", credentials: "include",
                                   body: JSON.stringify({{all: true}})}})
  .then(() => (window.result.save = "sent"), () => (window.result.save = "failed"));
fetch("http://{target}/api/load", {{method: "POST", mode: "no-cors", credentials: "include",
                                   body: "[graphics.color_grading]\\nexposure = 3.25\\n"}})
  .then(() => (window.result.load = "sent"), () => (window.result.load = "failed"));
</script>""")
    handler = lambda *a, **kw: http.server.SimpleHTTPRequestHandler(*a, directory=str(attack), **kw)  # noqa: E731
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    try:
        # the same browser (the session's cookie is in it) opens the other port's page
        page.goto(f"http://127.0.0.1:{httpd.server_address[1]}/index.html")
        page.wait_for_function("window.result.ws !== 'pending' && window.result.save !== 'pending' && "
                               "window.result.load !== 'pending'", timeout=30000)
        result = page.evaluate("window.result")
        cookies = page.context.cookies()
    finally:
        httpd.shutdown()
    assert result["ws"] == "refused", result
    assert not [c for c in cookies if "token" in c["name"] or c["value"] == server.token], cookies
    sess.wait_idle()
    assert sess.settings.color_grading.exposure == exposure
    assert not sess.save_path.exists()
    # the page itself still works from its URL (the token stays in the page)
    page.goto(server.url)
    page.wait_for_function("window.clfx && window.clfx.renders >= 1", timeout=60000)
    _type_radius(page, sess, 0.9)


def test_after_a_reload_the_view_menu_shows_the_view_that_streams(browser_page):
    """Before: the menu said "output" after a reload while the session streamed its ssao view."""
    page, server, sess = browser_page
    page.select_option("#view", "ssao")
    page.wait_for_function("window.clfx.view === 'ssao'", timeout=60000)  # a view is no new version
    page.reload()
    page.wait_for_function("window.clfx && window.clfx.renders >= 1", timeout=60000)
    assert page.locator("#view").input_value() == "ssao" == sess.view


def test_a_flood_of_sockets_stays_bounded_and_sigterm_ends_the_server_within_a_second(tmp_path, frame_file):
    """Before: 8 sockets x 4,096 x 60 KiB took the server to 929 MiB and SIGTERM 129 s to stop it."""
    import signal
    import threading
    import time
    import urllib.request

    from websockets.sync.client import connect

    proc = subprocess.Popen([sys.executable, "-m", "clfx.cli", "tune", str(frame_file), "--fov", "50",
                             "--no-browser", "--port", "0"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=dict(os.environ), cwd=tmp_path)
    try:
        url = None
        t0 = time.monotonic()
        while url is None and time.monotonic() - t0 < 120:
            line = proc.stdout.readline()
            if "http://127.0.0.1:" in line:
                url = line[line.index("http://"):].split()[0]
        assert url, "clfx tune printed no URL"
        port, token = int(url.split(":")[2].split("/")[0]), url.split("token=")[1]
        origin = f"http://127.0.0.1:{port}"
        big = json.dumps({"type": "set", "changes": {"ssao_radius": 1.0}, "pad": "x" * 60000})
        stop = time.monotonic() + 8

        def flood():
            try:
                with connect(f"ws://127.0.0.1:{port}/ws", origin=origin, max_size=None, open_timeout=10) as ws:
                    ws.send(json.dumps({"type": "auth", "token": token}))
                    for _ in range(4096):
                        if time.monotonic() > stop:
                            break
                        ws.send(big)
            except Exception:  # noqa: BLE001 - the server may close a flooding socket
                pass

        import psutil

        time.sleep(2)  # the first frame rendered: the baseline holds the device's and the plan's memory
        idle = psutil.Process(proc.pid).memory_info().rss
        threads = [threading.Thread(target=flood, daemon=True) for _ in range(8)]
        for t in threads:
            t.start()
        peak = 0
        while any(t.is_alive() for t in threads) and time.monotonic() < stop + 5:
            peak = max(peak, psutil.Process(proc.pid).memory_info().rss)
            time.sleep(0.1)
        req = urllib.request.Request(f"{origin}/api/schema", headers={"x-clfx-token": token})
        assert urllib.request.urlopen(req, timeout=30).status == 200  # still serving
        # before: +550-650 MiB here (compressed 60 KiB messages, thousands decoded and queued from one read)
        assert peak - idle < 150 << 20, f"peak RSS {peak / 2**20:.0f} MiB over an idle {idle / 2**20:.0f} MiB"
        t_term = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
        if os.environ.get("TRUST_REPORT"):  # the closing note's figures come from a run
            with open(os.environ["TRUST_REPORT"], "a") as f:
                f.write(json.dumps({"case": "tune flood 8 sockets x 4,096 x 60 KiB", "idle_rss_mib": round(idle / 2**20),
                                    "peak_over_idle_mib": round((peak - idle) / 2**20),
                                    "sigterm_seconds": round(time.monotonic() - t_term, 2)}) + "\n")
        assert time.monotonic() - t_term < 3.0, time.monotonic() - t_term
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_the_page_reconnects_after_the_socket_drops(browser_page):
    page, server, sess = browser_page
    page.evaluate("window.clfx.ws.close()")
    page.wait_for_function("window.clfx.reconnects >= 1 && window.clfx.ws.readyState === 1", timeout=30000)
    _type_radius(page, sess, 0.7)


def _type_radius(page, sess, value: float) -> None:
    """Type an SSAO radius into the page's number box: the session takes it and a new image arrives."""
    v = page.evaluate("window.clfx.version")
    page.fill("#ctl-ssao_radius", str(value))
    page.press("#ctl-ssao_radius", "Enter")
    _wait_version(page, v)
    assert sess.settings.ssao_radius == value


def _png_size(png: bytes) -> tuple[int, int]:
    return int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")


def test_a_change_shows_a_quarter_size_preview_then_the_full_frame(runtime, tmp_path):
    session = TuneSession(runtime, _settings(), size=(512, 288), save_path=tmp_path / "c.toml")
    seen = []
    session.listeners.append(lambda kind, r: seen.append((kind, r.preview, r.version, _png_size(r.png))))
    try:
        assert session.wait_idle(300)
        seen.clear()
        session.apply({"ssao_radius": 0.8})
        assert session.wait_idle(300)
        assert session.latest["current"].preview is False
    finally:
        session.close()
    cur = [x for x in seen if x[0] == "current"]
    assert cur[0][1:] == (True, cur[0][2], (128, 72)), cur  # the preview first
    assert cur[-1][1:] == (False, cur[0][2], (512, 288)), cur  # then the full frame of the same version
    small = TuneSession(runtime, _settings(), size=(96, 54), save_path=tmp_path / "d.toml")
    try:
        assert small.preview == 1 and small._preview_proc is None  # small frames render in full at once
    finally:
        small.close()


def test_the_preview_frame_averages_colour_and_samples_geometry():
    from clfx.camera import Camera
    from clfx.tune import _reduce_frame

    h, w = 10, 18  # not whole blocks of 4: the right and bottom are cropped
    color = np.arange(h * w * 4, dtype=np.float32).reshape(h, w, 4)
    depth = np.arange(h * w, dtype=np.float32).reshape(h, w)
    env = np.ones((4, 8, 4), np.float32)
    cam = Camera.from_fov(w, h, 40.0)
    out, c, size = _reduce_frame({"scene_color": color, "depth": depth, "environment": env}, cam, (w, h), 4)
    assert size == (4, 2) and out["scene_color"].shape == (2, 4, 4) and out["depth"].shape == (2, 4)
    np.testing.assert_allclose(out["scene_color"][1, 2], color[4:8, 8:12].mean(axis=(0, 1)))
    assert out["depth"][1, 2] == depth[6, 10]  # the block's centre, never an average across an edge
    assert out["environment"] is env
    assert (c.width, c.height) == (4, 2) and c.fx == cam.fx / 4 and c.cy == cam.cy / 4


def test_a_shift_click_names_the_cryptomatte_object_under_the_pixel(runtime, tmp_path):
    """On the V-Ray sample: a pick message answers with the name of the id of highest coverage at the pixel
    (the sphere's centre), its id and the --matte flag that selects it; a pixel with no object says so, and a
    frame without a Cryptomatte layer refuses picking."""
    from starlette.testclient import TestClient

    from clfx.config import Config, IoOptions
    from clfx.tune import tune_crypto, tune_frame
    from tests.conftest import shared_file

    path = str(shared_file("cryptomatte", "cornellBox_CryptoWildcard.0001.exr"))
    data, cam, specs = tune_frame(Config(GraphicsSettings(), IoOptions()), [path], 0)
    crypto = tune_crypto(specs)
    assert crypto is not None and crypto[0].name == "uCryptoWildcard"
    session = TuneSession(runtime, GraphicsSettings(), inputs=data, camera=cam, crypto=crypto,
                          save_path=tmp_path / "clfx.toml", command=["clfx", "process", *specs, "-o", "o.png"])
    try:
        client = TestClient(make_app(session, "t"))
        with _socket(client) as ws:
            ws.send_text(json.dumps({"type": "pick", "x": 370, "y": 370}))
            got = _next(ws, "picked")
            assert got["name"] == "sphere_?_2" and got["id"] == "86de553a" and got["coverage"] > 0.9
            assert got["flag"] == "--matte-layer uCryptoWildcard --matte 'sphere_?_2'"
            ws.send_text(json.dumps({"type": "pick", "x": 20, "y": 20}))  # outside the data window: nothing
            assert _next(ws, "picked")["name"] is None
    finally:
        session.close()
    plain = TuneSession(runtime, GraphicsSettings(), inputs=data, camera=cam, save_path=tmp_path / "x.toml",
                        command=["clfx"])
    try:
        with pytest.raises(SettingsError, match="no Cryptomatte layer"):
            plain.pick_at(1, 1)
    finally:
        plain.close()
