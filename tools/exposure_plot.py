#!/usr/bin/env python3
"""Plot a shot analysis (clfx analyze): per frame the exposure target (grey), the exposure curve (blue) and
the cuts (red), EV against frame number, as a PNG.

    python -m tools.exposure_plot shot.json -o docs/shot_exposure.png [--size 900x300]
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np


def _line(img: np.ndarray, x0: float, y0: float, x1: float, y1: float, colour, width: int = 2) -> None:
    n = int(max(abs(x1 - x0), abs(y1 - y0)) * 2) + 2
    h, w = img.shape[:2]
    for t in np.linspace(0.0, 1.0, n):
        x, y = int(round(x0 + (x1 - x0) * t)), int(round(y0 + (y1 - y0) * t))
        img[max(y - width // 2, 0):min(y + (width + 1) // 2, h), max(x - width // 2, 0):min(x + (width + 1) // 2, w)] = colour


def plot(shot, width: int = 900, height: int = 300) -> np.ndarray:
    """The plot as an (H, W, 3) float image."""
    import OpenImageIO as oiio

    frames = np.asarray(shot.frames, np.float64)
    m = shot.metering
    target = np.clip(m.compensation + math.log2(0.18) - np.asarray(shot.metered), m.min_ev, m.max_ev)
    expo = np.asarray(shot.exposure)
    lo, hi = math.floor(min(target.min(), expo.min())) - 0.5, math.ceil(max(target.max(), expo.max())) + 0.5
    left, right, top, bottom = 60, 20, 20, 40
    img = np.ones((height, width, 3), np.float32)
    fx = lambda f: left + (f - frames[0]) / max(frames[-1] - frames[0], 1) * (width - left - right)  # noqa: E731
    fy = lambda ev: top + (hi - ev) / (hi - lo) * (height - top - bottom)  # noqa: E731
    for ev in range(int(math.ceil(lo)), int(math.floor(hi)) + 1):  # grid: one line per EV
        _line(img, left, fy(ev), width - right, fy(ev), (0.88, 0.88, 0.88), 1)
    _line(img, left, top, left, height - bottom, (0.2, 0.2, 0.2), 1)
    _line(img, left, height - bottom, width - right, height - bottom, (0.2, 0.2, 0.2), 1)
    for c in shot.cuts:
        _line(img, fx(c), top, fx(c), height - bottom, (0.85, 0.15, 0.1), 2)
    for series, colour in ((target, (0.55, 0.55, 0.55)), (expo, (0.1, 0.35, 0.85))):
        for k in range(1, len(frames)):
            _line(img, fx(frames[k - 1]), fy(series[k - 1]), fx(frames[k]), fy(series[k]), colour, 2)
    buf = oiio.ImageBuf(np.ascontiguousarray(img))
    text = oiio.ImageBufAlgo.render_text
    for ev in range(int(math.ceil(lo)), int(math.floor(hi)) + 1):
        text(buf, 8, int(fy(ev)) + 5, f"{ev:+d} EV", 13, "", (0.2, 0.2, 0.2))
    text(buf, left, height - 12, f"frame {int(frames[0])}", 13, "", (0.2, 0.2, 0.2))
    text(buf, width - right - 90, height - 12, f"frame {int(frames[-1])}", 13, "", (0.2, 0.2, 0.2))
    text(buf, left + 10, top + 16, "grey: target   blue: exposure   red: cut", 13, "", (0.2, 0.2, 0.2))
    return buf.get_pixels(oiio.FLOAT)[..., :3]


def main(argv: list[str] | None = None) -> int:
    from clfx.errors import InputError
    from clfx.io import write_image
    from clfx.shot import ShotAnalysis

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("analysis")
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--size", default="900x300")
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.lower().split("x"))
    try:
        shot = ShotAnalysis.load(a.analysis)
    except InputError as exc:
        print(f"exposure_plot: {exc}", file=sys.stderr)
        return 1
    write_image(a.output, plot(shot, w, h), 8)
    print(f"wrote {a.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
