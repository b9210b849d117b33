#!/usr/bin/env python3
"""Write the demo scene as an EXR G-buffer sequence, to try ``clfx process`` on files.

    python tools/make_demo_sequence.py OUTDIR [--frames 24] [--size 640x360]

Each frame OUTDIR/demo.%04d.exr holds R G B A (scene-linear colour; the camera dollies forward 5 cm per
frame; ``--pan D`` moves it D m right a frame too), Z (axial depth, sky 1e10), normals.X/Y/Z (view space) and mask; OUTDIR/demo.%04d.json is each frame's
camera and OUTDIR/demo.json the first frame's (a fixed field of view: --fov 50 works for every frame).

A test shot for shot analysis: ``--light-frame N --light-stops S`` dims the light by S stops over the 8 frames
from N (the colour is scaled: a light change without a cut), and ``--cut-frame M`` jumps the camera to another
view from frame M (a cut: its histogram, depth and camera all change). Then, for example:

    clfx process OUTDIR/demo.%04d.exr -o out/demo.%04d.png --frames 1-24 --fov 50 --ssao --bloom \\
        --aov ssao,bloom --contact-sheet out/sheet.png
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from clfx.camera import Camera
from clfx.graph import RenderGraph
from clfx.io import write_image
from clfx.passes.demo_scene import DemoScenePass
from clfx.device import Runtime


def shot_camera(f: int, w: int, h: int, pan: float = 0.0, cut_frame: int | None = None) -> Camera:
    """Frame ``f``'s camera: a dolly forward of 5 cm a frame (and ``pan`` m a frame to the right, the target
    with it), or from ``cut_frame`` on the other view: low, from the side, looking across."""
    if cut_frame is not None and f >= cut_frame:
        return Camera.look_at(w, h, 50.0, eye=(2.6, 0.6, -1.0 - 0.05 * (f - cut_frame)), target=(-1.5, 0.7, -5.0))
    x = pan * (f - 1)
    return Camera.look_at(w, h, 50.0, eye=(x, 1.5, 5.5 - 0.05 * (f - 1)), target=(x, 0.9, -4.0))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("outdir")
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--size", default="640x360")
    ap.add_argument("--device", default=None)
    ap.add_argument("--light-frame", type=int, default=None, help="the light starts to dim at this frame")
    ap.add_argument("--light-stops", type=float, default=3.0, help="by this many stops over 8 frames")
    ap.add_argument("--cut-frame", type=int, default=None, help="the camera cuts to another view at this frame")
    ap.add_argument("--pan", type=float, default=0.0, help="the camera also moves this far right each frame [m]")
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.lower().split("x"))
    out = Path(a.outdir)
    out.mkdir(parents=True, exist_ok=True)
    rt = Runtime.create(a.device)
    names = ("R", "G", "B", "A", "Z", "normals.X", "normals.Y", "normals.Z", "mask")
    for f in range(1, a.frames + 1):
        cam = shot_camera(f, w, h, a.pan, a.cut_frame)
        light = 1.0
        if a.light_frame is not None and f > a.light_frame:
            light = 2.0 ** (-a.light_stops * min(f - a.light_frame, 8) / 8.0)
        g = RenderGraph()
        g.add_pass(DemoScenePass(cam))
        for n in ("scene_color", "depth", "normals", "selection_mask"):
            g.add_output(n)
        gb = g.compile(rt, w, h).execute()
        colour = gb["scene_color"] * np.array([light, light, light, 1.0], np.float32)
        px = np.concatenate([colour, np.where(gb["depth"] >= 1e9, 1e10, gb["depth"])[..., None],
                             gb["normals"][..., :3], gb["selection_mask"][..., None]], axis=-1)
        write_image(out / f"demo.{f:04d}.exr", px, "float", channel_names=names)
        text = json.dumps({"resolution": [w, h], "intrinsics_px": {"fx": cam.fx, "fy": cam.fy, "cx": cam.cx,
                                                                   "cy": cam.cy},
                           "world_to_camera": np.asarray(cam.world_to_view).tolist(), "convention": "blender"}, indent=2)
        (out / f"demo.{f:04d}.json").write_text(text)
        if f == 1:
            (out / "demo.json").write_text(text)
    print(f"wrote {a.frames} frames to {out}/demo.%04d.exr")
    return 0


if __name__ == "__main__":
    sys.exit(main())
