"""``clfx tune``: the server without a browser (Starlette's test client), then the page in headless Chromium.

Every server here binds 127.0.0.1 on a free port and is stopped by the test that started it. The browser
tests drive Debian's ``chromium`` through Playwright (``executable_path``, no browser download); they skip
with the reason where either is absent.
"""
from __future__ import annotations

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
    from clfx.cli import _tune_frame

    s = settings or _settings()
    data, cam, specs = _tune_frame([str(frame_file)], 0, None, 50.0, None, s)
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
    from clfx.cli import process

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
    for method, path in (("get", "/"), ("get", "/static/app.js"), ("get", "/api/schema"),
                         ("get", "/image/current"), ("post", "/api/save"), ("post", "/api/load")):
        assert getattr(client, method)(path).status_code == 403, path
        assert getattr(client, method)(path + "?token=wrong").status_code == 403, path
    assert not sess.save_path.exists()  # the refused save wrote nothing
    with pytest.raises(Exception):
        with client.websocket_connect("/ws?token=wrong") as ws:
            ws.receive_text()
    ok = {"x-clfx-token": "s3cret"}
    r = client.get("/?token=s3cret")
    assert r.status_code == 200 and "clfx_token" in r.headers.get("set-cookie", "")
    for bad in ("/static/..%2F..%2Fsetup.cfg", "/static/index.html", "/static/%2Fetc%2Fpasswd"):
        assert client.get(bad, headers=ok).status_code == 404, bad
    assert client.get("/image/..%2Fclfx.toml", headers=ok).status_code == 404
    assert client.get("/static/app.js", headers=ok).status_code == 200


def test_websocket_protocol_errors_and_size_limit(sess):
    from starlette.testclient import TestClient

    client = TestClient(make_app(sess, "t"))
    with client.websocket_connect("/ws?token=t") as ws:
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
