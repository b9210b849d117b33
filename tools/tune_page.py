"""The ``clfx tune`` page in headless Chromium: update latency (slider release to new image) and a screenshot.

    python -m tools.tune_page [--sizes 640x360,1280x720] [--moves 10] [--device pocl] [--no-preview]
        [--screenshot docs/tune.png]

For each size, the demo scene with SSAO, bloom and DoF is served on 127.0.0.1. The SSAO radius slider is dragged
and released ``--moves`` times, each time to a new value, and the page's own clock measures from the release
(the input's change event) to the load of the first new image (the quarter-size preview, on frames large enough
to have one) and to the full frame: render, PNG encode, transfer and decode. Each move waits for the full frame. The last
size's page, split view on, is the screenshot.
"""
from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def measure(size: tuple[int, int], moves: int, device: str | None, screenshot: str | None,
            preview: bool = True) -> dict:
    from playwright.sync_api import sync_playwright

    from clfx.device import Runtime
    from clfx.settings import GraphicsSettings
    from clfx.tune import TuneServer, TuneSession

    s = GraphicsSettings()
    s.ssao_enabled = s.bloom_enabled = s.depth_of_field.enabled = True
    s.depth_of_field.focus_distance = 5.0
    sess = TuneSession(Runtime.create(device), s, size=size, save_path="/dev/null",
                       command=["clfx", "demo", "--size", f"{size[0]}x{size[1]}"], preview=4 if preview else 1)
    server = TuneServer(sess).start()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    lat, full = [], []
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, headless=True, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1600, "height": 900})
            page.goto(server.url)
            page.wait_for_function("window.clfx && window.clfx.renders >= 1", timeout=120000)
            box = page.locator("#ctl-ssao_radius-slider").bounding_box()
            y = box["y"] + box["height"] / 2
            for k in range(moves + 1):
                v = page.evaluate("window.clfx.version")
                page.mouse.move(box["x"] + 3, y)
                page.mouse.down()
                page.mouse.move(box["x"] + box["width"] * (0.2 + 0.6 * ((k * 7) % 10) / 10), y, steps=4)
                page.mouse.up()
                # a user looks at the full frame before the next move: wait for it (after the preview, if any)
                page.wait_for_function(f"window.clfx.fullVersion > {v} && window.clfx.t0 === null", timeout=120000)
                if k:  # the first is a warm-up (the plan binds)
                    lat.append(page.evaluate("window.clfx.lastLatencyMs"))
                    full.append(page.evaluate("window.clfx.lastFullLatencyMs ?? window.clfx.lastLatencyMs"))
            if screenshot:
                page.check("#split")
                page.wait_for_timeout(300)
                page.screenshot(path=screenshot)
            browser.close()
    finally:
        server.stop()
    r = sess.latest["current"]
    return {"size": f"{size[0]}x{size[1]}", "device": sess.proc.runtime.info.short(), "moves": len(lat),
            "preview": f"1/{sess.preview}" if sess.preview > 1 else "none",
            "latency_ms_median": statistics.median(lat), "latency_ms_max": max(lat),
            "full_frame_ms_median": statistics.median(full), "render_ms_last": r.ms,
            "loads": r.loads, "rebinds": r.rebinds}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="640x360,1280x720")
    ap.add_argument("--moves", type=int, default=10)
    ap.add_argument("--device", default=None)
    ap.add_argument("--screenshot", default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--no-preview", action="store_true", help="render the full frame only (the comparison)")
    a = ap.parse_args(argv)
    sizes = [tuple(int(v) for v in s.split("x")) for s in a.sizes.split(",")]
    rows = []
    for k, size in enumerate(sizes):
        rows.append(measure(size, a.moves, a.device, a.screenshot if k == len(sizes) - 1 else None,
                            preview=not a.no_preview))
        r = rows[-1]
        print(f"{r['size']}: slider release -> first new image {r['latency_ms_median']:.0f} ms median (preview "
              f"{r['preview']}; max {r['latency_ms_max']:.0f}), full frame {r['full_frame_ms_median']:.0f} ms median "
              f"({r['moves']} moves; render {r['render_ms_last']:.0f} ms; plans built {r['loads']}, re-bound "
              f"{r['rebinds']}) on {r['device']}")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
