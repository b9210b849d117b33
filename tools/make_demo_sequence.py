#!/usr/bin/env python3
"""Write the demo scene as an EXR G-buffer sequence, to try ``clfx process`` on files.

    python tools/make_demo_sequence.py OUTDIR [--frames 24] [--size 640x360]

Each frame OUTDIR/demo.%04d.exr holds R G B A (scene-linear colour; the camera dollies forward 5 cm per
frame), Z (axial depth, sky 1e10), normals.X/Y/Z (view space) and mask; OUTDIR/demo.json is the camera for
the first frame (a fixed field of view: --fov 50 works for every frame). Then, for example:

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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("outdir")
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--size", default="640x360")
    ap.add_argument("--device", default=None)
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.lower().split("x"))
    out = Path(a.outdir)
    out.mkdir(parents=True, exist_ok=True)
    rt = Runtime.create(a.device)
    names = ("R", "G", "B", "A", "Z", "normals.X", "normals.Y", "normals.Z", "mask")
    for f in range(1, a.frames + 1):
        z = 5.5 - 0.05 * (f - 1)
        cam = Camera.look_at(w, h, 50.0, eye=(0.0, 1.5, z), target=(0.0, 0.9, -4.0))
        g = RenderGraph()
        g.add_pass(DemoScenePass(cam))
        for n in ("scene_color", "depth", "normals", "selection_mask"):
            g.add_output(n)
        gb = g.compile(rt, w, h).execute()
        px = np.concatenate([gb["scene_color"], np.where(gb["depth"] >= 1e9, 1e10, gb["depth"])[..., None],
                             gb["normals"][..., :3], gb["selection_mask"][..., None]], axis=-1)
        write_image(out / f"demo.{f:04d}.exr", px, "float", channel_names=names)
        if f == 1:
            (out / "demo.json").write_text(json.dumps({
                "resolution": [w, h], "intrinsics_px": {"fx": cam.fx, "fy": cam.fy, "cx": cam.cx, "cy": cam.cy},
                "world_to_camera": np.asarray(cam.world_to_view).tolist(), "convention": "blender"}, indent=2))
    print(f"wrote {a.frames} frames to {out}/demo.%04d.exr")
    return 0


if __name__ == "__main__":
    sys.exit(main())
