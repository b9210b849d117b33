#!/usr/bin/env python3
"""Run the demo chain on two OpenCL devices and compare every intermediate and the output.

    python tools/compare_devices.py gpu cpu --size 1280x720 --ssao --ssgi --ssr --bloom --dof

The demo G-buffer is rendered on both devices and compared; then the G-buffer rendered on device A is
processed on both devices, so the passes are compared on identical inputs. Prints, per resource:
max |a - b|, mean |a - b| and the share of pixels that differ by more than 1e-3.
Screen-space passes make discrete decisions (a sample occluded or not, a ray hit or not), so a float32
rounding difference between devices can flip one; the share of such pixels is what to look at.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from clfx.pipeline import FrameProcessor
from clfx.device import Runtime
from clfx.settings import GraphicsSettings

GBUFFER = ("scene_color", "depth", "normals", "reflectivity", "albedo")
PASSES = {"ssao": ("ssao_raw", "ssao"), "ssgi": ("ssgi_raw", "ssgi"), "ssr": ("ssr_raw", "ssr"), "dof": ("coc",),
          "bloom": ("bloom",)}


def _table(title: str, a: dict, b: dict) -> None:
    print(title)
    print(f"  {'resource':12s} {'max|A-B|':>10s} {'mean|A-B|':>10s} {'px >1e-3':>9s}")
    for name in a:
        x, y = np.asarray(a[name], np.float64), np.asarray(b[name], np.float64)
        finite = np.isfinite(x) & np.isfinite(y)
        d = np.where(finite, np.abs(x - y), np.where(x == y, 0.0, np.inf))
        if d.ndim == 3:
            d = d.max(axis=-1)
        print(f"  {name:12s} {d.max():10.3g} {d.mean():10.3g} {np.mean(d > 1e-3):9.3%}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("device_a")
    ap.add_argument("device_b")
    ap.add_argument("--size", default="1280x720")
    for flag in PASSES:
        ap.add_argument(f"--{flag}", action="store_true")
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.split("x"))
    from clfx.passes.demo_scene import demo_camera

    s = GraphicsSettings(ssao_enabled=a.ssao, ssgi_enabled=a.ssgi, ssr_enabled=a.ssr, bloom_enabled=a.bloom)
    s.depth_of_field.enabled = a.dof
    s.depth_of_field.focus_distance = 8.5
    s.color_grading.dither = False
    capture = tuple(r for k, names in PASSES.items() if getattr(a, k) for r in names)
    rts = [Runtime.create(sel) for sel in (a.device_a, a.device_b)]
    print(f"A = {rts[0].info.short()}\nB = {rts[1].info.short()}\n{w}x{h}, passes: "
          f"{', '.join(k for k in PASSES if getattr(a, k)) or 'none'}")
    scenes = [FrameProcessor(rt, GraphicsSettings()).demo(w, h, capture=GBUFFER).intermediates for rt in rts]
    _table("demo G-buffer rendered on each device:", scenes[0], scenes[1])
    inputs = {k: scenes[0][k] for k in GBUFFER}
    cam = demo_camera(w, h)
    res = [FrameProcessor(rt, s).process(inputs, camera=cam, capture=capture) for rt in rts]
    outs = [dict(r.intermediates, output=r.image) for r in res]
    _table("device A's G-buffer processed on each device:", outs[0], outs[1])
    return 0


if __name__ == "__main__":
    sys.exit(main())
