"""Accuracy of clfx's baked OpenColorIO views against OCIO's own CPU processor, on a device.

    python -m tools.ocio_accuracy [--device pocl] [--sizes 33,65,129] [--json out.json]

For each built-in config view (ACES 1.3 and ACES 2.0 CG configs; sRGB and Rec.1886 Rec.709 displays) it
runs PostProcessPass with the view on a dense grid of scene-linear Rec.709 colours (every combination of 24
levels per channel: 0 and 2^-12 .. 2^10, so greys, saturated primaries and secondaries and very bright
colours) and compares the display code values with OCIO's CPU processor on the same colours (clamped to
[0, 1], as an image stores them): max, mean and 99.9th percentile of the absolute difference, per LUT size.
The analytic tonemappers are scored against the view they approximate on the same grid, and on one whose
levels stop at 16.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from clfx import color  # noqa: E402
from clfx.graph import RenderGraph  # noqa: E402
from clfx.passes import PostProcessPass  # noqa: E402
from clfx.settings import GraphicsSettings, TonemapAlgorithm  # noqa: E402

ACES13 = "ocio://cg-config-v2.2.0_aces-v1.3_ocio-v2.4"
ACES20 = "ocio://cg-config-latest"

#: (config, display, view) scored by default
VIEWS = [
    (ACES13, "sRGB - Display", "ACES 1.0 - SDR Video"),
    (ACES13, "Rec.1886 Rec.709 - Display", "ACES 1.0 - SDR Video"),
    (ACES20, "sRGB - Display", "ACES 2.0 - SDR 100 nits (Rec.709)"),
    (ACES20, "Rec.1886 Rec.709 - Display", "ACES 2.0 - SDR 100 nits (Rec.709)"),
    (ACES20, "sRGB - Display", "Un-tone-mapped"),
    (ACES20, "Rec.1886 Rec.709 - Display", "Un-tone-mapped"),
    (ACES20, "sRGB - Display", "Video (colorimetric)"),
]

#: analytic tonemappers and the OCIO view each approximates
ANALYTIC = [("Aces", ACES13, "sRGB - Display", "ACES 1.0 - SDR Video"),
            ("AcesFitted", ACES13, "sRGB - Display", "ACES 1.0 - SDR Video"),
            ("None", ACES20, "sRGB - Display", "Un-tone-mapped")]


def grid(levels: int = 24, lo: float = -12.0, hi: float = 10.0) -> np.ndarray:
    """(levels^3, 3) scene-linear colours: every combination of 0 and 2^lo .. 2^hi per channel."""
    v = np.concatenate([[0.0], 2.0 ** np.linspace(lo, hi, levels - 1)])
    r, g, b = np.meshgrid(v, v, v, indexing="ij")
    return np.stack([r, g, b], -1).reshape(-1, 3).astype(np.float32)


def as_image(rgb: np.ndarray, width: int = 144) -> tuple[np.ndarray, int]:
    """Colours as an opaque RGBA image of ``width`` columns (padded with black); returns it and the count."""
    n = len(rgb)
    h = -(-n // width)
    img = np.zeros((h * width, 4), np.float32)
    img[:n, :3] = rgb
    img[:, 3] = 1.0
    return img.reshape(h, width, 4), n


def run_postprocess(runtime, settings: GraphicsSettings, rgb: np.ndarray) -> np.ndarray:
    """PostProcessPass (no dither) on colours (N, 3): the display colours (N, 3) the device computes."""
    s = settings.copy()
    s.color_grading.dither = False
    img, n = as_image(rgb)
    g = RenderGraph()
    g.add_input("scene_color")
    g.add_pass(PostProcessPass(s, dither_bits=0))
    g.add_output("output")
    out = g.compile(runtime, img.shape[1], img.shape[0]).execute({"scene_color": img})["output"]
    return out.reshape(-1, 4)[:n, :3]


def ocio_view(config: str, display: str, view: str, rgb: np.ndarray, look: str | None = None,
              working: str = "rec709") -> np.ndarray:
    """OCIO's CPU processor from the working space through the view, clamped to [0, 1]."""
    cfg = color.load_config(config)
    proc = color.view_processor(cfg, color.resolve_space(cfg, working), display, view, look)
    return np.clip(color._apply(proc, rgb), 0.0, 1.0)


def view_settings(config: str, display: str, view: str, size: int, look: str | None = None) -> GraphicsSettings:
    s = GraphicsSettings()
    cm = s.color_management
    cm.config, cm.display, cm.view, cm.lut_size, cm.look = config, display, view, size, look
    return s


def stats(a: np.ndarray, b: np.ndarray) -> dict:
    d = np.abs(a.astype(np.float64) - b).max(axis=1)
    return {"max": float(d.max()), "mean": float(d.mean()), "p999": float(np.quantile(d, 0.999)),
            "over_1e-3": float((d > 1e-3).mean())}


def measure(runtime, sizes=(33, 65, 129), views=VIEWS, levels: int = 24) -> dict:
    rgb = grid(levels)
    rows, analytic = [], []
    for config, display, view in views:
        ref = ocio_view(config, display, view, rgb)
        for n in sizes:
            got = run_postprocess(runtime, view_settings(config, display, view, n), rgb)
            rows.append({"config": config, "display": display, "view": view, "lut_size": n, **stats(got, ref)})
    moderate = grid(levels, hi=4.0)  # scene values up to 16: what a lit frame mostly holds
    for tonemap, config, display, view in ANALYTIC:
        s = GraphicsSettings()
        s.color_grading.tonemap_algorithm = TonemapAlgorithm(tonemap)
        for label, colours in (("full", rgb), ("up to 16", moderate)):
            got = run_postprocess(runtime, s, colours)
            analytic.append({"tonemap": tonemap, "config": config, "display": display, "view": view,
                             "grid": label, **stats(got, ocio_view(config, display, view, colours))})
    return {"device": runtime.info.short(), "colours": len(rgb), "views": rows, "analytic": analytic}


def main(argv: list[str] | None = None) -> int:
    from clfx.device import Runtime

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--device", default=None, help="OpenCL device selector (see clfx devices)")
    ap.add_argument("--sizes", default="33,65,129", help="LUT sizes to score")
    ap.add_argument("--levels", type=int, default=24, help="levels per channel of the test grid")
    ap.add_argument("--json", default=None, help="also write the table as JSON")
    a = ap.parse_args(argv)
    rt = Runtime.create(a.device)
    res = measure(rt, tuple(int(v) for v in a.sizes.split(",")), levels=a.levels)
    print(f"baked OCIO views vs OCIO CPU on {res['device']}; {res['colours']} colours; display code values")
    print(f"{'config':10s} {'display':27s} {'view':34s} {'LUT':>4s} {'max':>8s} {'mean':>9s} {'p99.9':>8s} {'>1e-3':>7s}")
    for r in res["views"]:
        cfg = "ACES 1.3" if r["config"] == ACES13 else "ACES 2.0"
        print(f"{cfg:10s} {r['display']:27s} {r['view']:34s} {r['lut_size']:4d} {r['max']:8.5f} {r['mean']:9.6f} "
              f"{r['p999']:8.5f} {100 * r['over_1e-3']:6.2f}%")
    print("analytic tonemappers vs the view they approximate:")
    for r in res["analytic"]:
        print(f"  {r['tonemap']:11s} vs {r['view']} ({r['display']}), grid {r['grid']}: max {r['max']:.4f} "
              f"mean {r['mean']:.4f} p99.9 {r['p999']:.4f}")
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
