#!/usr/bin/env python3
"""The AO pictures of docs/quality.md: the path-traced AO beside clfx's GTAO (horizons, the earlier default) and
its visibility bitmask (now the default), on the demo scene against ``clfx reference ao`` (and 3x crops of the
README's showcase, ao_showcase.png beside the output) and, with
``--blender DIR`` (tools/blender_scene.py's output), on the Cycles rebuild of the blender-small scene against
Cycles' own AO pass, with and without its 1.5x overscan.

Usage: ``python -m tools.ao_pictures [--blender DIR] [-o docs/quality/ao_methods.png] [--size 480x360]``
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from clfx.camera import Camera
from clfx.device import Runtime
from clfx.io import read_frame
from clfx.passes.reference import ReferencePass
from clfx.pipeline import FrameProcessor
from clfx.settings import demo_showcase
from clfx.sheet import display_tile, write_contact_sheet
from tools.quality import AO_DISTANCE, _cycles_ao, _run, _up, pearson, settings_for_scoring

#: the two methods compared: the earlier default (GTAO 4 x 8, its 10 m thickness heuristic) and today's
METHODS = {"GTAO before": {"ssao_method": "gtao", "ssao_slices": 4, "ssao_steps": 8, "ssao_thickness": 10.0},
           "bitmask now": {}}


def _ao(rt: Runtime, run, overrides: dict) -> np.ndarray:
    s = settings_for_scoring()
    s.ssgi_enabled = s.ssr_enabled = False
    for k, v in overrides.items():
        s.set_path(k, v)
    return run(FrameProcessor(rt, s, dither_bits=0))


def _score(ao: np.ndarray, ref: np.ndarray, m: np.ndarray) -> str:
    return f"r {pearson(ao[m], ref[m]):.3f} MAE {np.abs(ao[m] - ref[m]).mean():.3f}"


def showcase_crops(rt: Runtime, path: Path, w: int = 1280, h: int = 720) -> None:
    """The README's showcase (clfx demo) before and after, 3x crops of the 200x112 window where the AO changed
    most: the AO buffer and the finished frame."""
    frames = {}
    for label, kw in METHODS.items():
        s = demo_showcase()
        s.color_grading.dither = False
        for k, v in kw.items():
            s.set_path(k, v)
        r = FrameProcessor(rt, s, dither_bits=0).demo(w, h, capture=("ssao",))
        frames[label] = (_up(r.intermediates["ssao"].astype(np.float32), w, h), r.image)
    (ao0, _), (ao1, _) = frames.values()
    diff = np.abs(ao0 - ao1)
    cw, ch = 200, 112
    best = max(((diff[y:y + ch, x:x + cw].sum(), y, x) for y in range(0, h - ch, 16) for x in range(0, w - cw, 16)))
    _, y, x = best

    def crop(a):
        return np.repeat(np.repeat(a[y:y + ch, x:x + cw], 3, 0), 3, 1)

    tiles = [(f"AO, {label}", display_tile("ao", crop(ao))) for label, (ao, _) in frames.items()]
    tiles += [(f"frame, {label}", display_tile("output", crop(img))) for label, (_, img) in frames.items()]
    write_contact_sheet(path, tiles, cols=2)
    print(path, f"(crop at x {x}, y {y})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default=None)
    ap.add_argument("--size", default="480x360", help="demo frame size (4:3, as the Cycles rebuild)")
    ap.add_argument("--blender", default=None, help="tools/blender_scene.py's folder (gbuffer_320x240*.exr)")
    ap.add_argument("-o", "--output", default="docs/quality/ao_methods.png")
    a = ap.parse_args(argv)
    rt = Runtime.create(a.device)
    w, h = (int(v) for v in a.size.lower().split("x"))
    tiles: list = []
    demo_tiles: list = []
    ref = _run(rt, [ReferencePass("ao", ao_distance=AO_DISTANCE)], ["reference"], w, h)["reference"][..., 0]
    demo_tiles.append(("demo: ray-traced", display_tile("ao", ref)))
    for label, kw in METHODS.items():
        cap = _ao(rt, lambda p: p.demo(w, h, capture=("ssao", "object_id")).intermediates, kw)
        ao = _up(cap["ssao"].astype(np.float32), w, h)
        demo_tiles.append((f"{label}: {_score(ao, ref, cap['object_id'] > 0)}", display_tile("ao", ao)))
    if a.blender:
        folder = Path(a.blender)
        for exr, overscan in (("gbuffer_320x240.exr", False), ("gbuffer_320x240_os1.5.exr", True)):
            frame = read_frame([str(folder / exr)], camera=Camera.from_json(str(folder / "camera.json"), 320, 240),
                               require=("color", "depth", "normals"), overscan=overscan)
            cyc = frame.display(_cycles_ao(folder / exr))
            depth = frame.display(frame.depth)
            m = np.isfinite(depth) & (depth < 1e9) & (cyc > 0)
            if not overscan:
                tiles.append(("Cycles AO (1 m)", display_tile("ao", cyc)))
            for label, kw in METHODS.items():
                if overscan and "before" in label:
                    continue

                def run(p, frame=frame):
                    r = p.process(frame.graph_inputs(), camera=frame.camera, capture=("ssao",))
                    return _up(r.intermediates["ssao"].astype(np.float32), frame.width, frame.height)

                ao = frame.display(_ao(rt, run, kw))
                tag = "+ overscan" if overscan else label
                tiles.append((f"{tag}: {_score(ao, cyc, m)}", display_tile("ao", ao)))
    tiles += demo_tiles
    write_contact_sheet(a.output, tiles, cols=4)
    showcase_crops(rt, Path(a.output).with_name("ao_showcase.png"))
    print(a.output)
    for label, _ in tiles:
        print(" ", label)
    return 0


if __name__ == "__main__":
    sys.exit(main())
