#!/usr/bin/env python3
"""Run the demo chain on two OpenCL devices and compare every intermediate and the output.

    python tools/compare_devices.py gpu cpu --size 1280x720 --ssao --ssgi --ssr

Prints, per resource: max |a - b|, mean |a - b| and the share of pixels that differ by more than 1e-3.
Screen-space passes make discrete decisions (a sample occluded or not, a ray hit or not), so a float32
rounding difference between devices can flip one; the share of such pixels is what to look at.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from clfx.pipeline import FrameProcessor
from clfx.runtime import Runtime
from clfx.settings import GraphicsSettings

RESOURCES = ("scene_color", "depth", "normals", "ssao_raw", "ssao", "ssgi_raw", "ssgi", "ssr_raw", "ssr")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("device_a")
    ap.add_argument("device_b")
    ap.add_argument("--size", default="1280x720")
    for flag in ("ssao", "ssgi", "ssr"):
        ap.add_argument(f"--{flag}", action="store_true")
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.split("x"))
    s = GraphicsSettings(ssao_enabled=a.ssao, ssgi_enabled=a.ssgi, ssr_enabled=a.ssr)
    s.color_grading.dither = False
    enabled = {"ssao": a.ssao, "ssgi": a.ssgi, "ssr": a.ssr}
    capture = tuple(r for r in RESOURCES if r.split("_")[0] not in enabled or enabled[r.split("_")[0]])
    results = []
    for sel in (a.device_a, a.device_b):
        rt = Runtime.create(sel)
        res = FrameProcessor(rt, s).demo(w, h, capture=capture)
        results.append((rt.info.short(), res))
    (na, ra), (nb, rb) = results
    print(f"A = {na}\nB = {nb}\n{w}x{h}, settings: ssao={a.ssao} ssgi={a.ssgi} ssr={a.ssr}")
    print(f"{'resource':12s} {'max|A-B|':>10s} {'mean|A-B|':>10s} {'px >1e-3':>9s}")
    for name in capture + ("output",):
        x = ra.image if name == "output" else ra.intermediates[name]
        y = rb.image if name == "output" else rb.intermediates[name]
        x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
        finite = np.isfinite(x) & np.isfinite(y)
        d = np.where(finite, np.abs(x - y), np.where(x == y, 0.0, np.inf))
        if d.ndim == 3:
            d = d.max(axis=-1)
        print(f"{name:12s} {d.max():10.3g} {d.mean():10.3g} {np.mean(d > 1e-3):9.3%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
