#!/usr/bin/env python3
"""Bloom and depth of field beside Blender's compositor, the peer a Blender user would pick, on the same frame.

The demo frame (colour, and depth for the lens) is written as EXR; Blender's compositor (``bpy``, Blender 5 as a
Python module, in its own interpreter: ``--blender-python``, default ``$CLFX_BPY_PYTHON`` or ``python3``) runs
Glare in Bloom mode (quality High) and Defocus (Z buffer, the scene camera's lens: f/1.8, 50 mm, a 24 mm sensor
height, focus 5 m, ``--blur-max`` px) with ``--threads`` threads. Its time is the median of ``--runs`` renders of
the compositor tree minus the median of the same render with an empty tree (the image passed through), so the
scene render and the file load are not counted. clfx runs BloomPass (default settings) and DepthOfFieldPass in
physical mode with the same lens and the same largest radius, at each ``--dof-quality``, on ``--device``:
device time from profiling events (median, timed as tools/bench.py times a pass). Ratios are Blender's time over
clfx's. Run from the repository root: ``python -m tools.blender_peer --device intel``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

_BLENDER = r"""
import bpy, json, statistics, sys, time
folder, w, h, threads, runs, blur_max = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), \
    int(sys.argv[5]), float(sys.argv[6])
sc = bpy.context.scene
sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = w, h, 100
sc.render.threads_mode, sc.render.threads = "FIXED", threads
sc.render.engine = "BLENDER_WORKBENCH"
sc.render.use_compositing = True
cam = bpy.data.objects["Camera"]
cam.data.lens, cam.data.sensor_fit, cam.data.sensor_height = 50.0, "VERTICAL", 24.0
cam.data.dof.use_dof, cam.data.dof.focus_distance, cam.data.dof.aperture_fstop = True, 5.0, 1.8
sc.camera = cam
for o in sc.objects:
    o.hide_render = o.type != "CAMERA"  # nothing to render: the compositor is what is timed
colour = bpy.data.images.load(folder + "/color.exr")
depth = bpy.data.images.load(folder + "/depth.exr")
result = {}
for mode in ("none", "bloom", "dof"):
    tree = bpy.data.node_groups.new(mode, "CompositorNodeTree")
    tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    out = tree.nodes.new("NodeGroupOutput")
    img = tree.nodes.new("CompositorNodeImage")
    img.image = colour
    src = img.outputs["Image"]
    if mode == "bloom":
        g = tree.nodes.new("CompositorNodeGlare")
        g.inputs["Type"].default_value = "Bloom"
        g.inputs["Quality"].default_value = "High"
        tree.links.new(src, g.inputs["Image"])
        src = g.outputs["Image"]
    elif mode == "dof":
        z = tree.nodes.new("CompositorNodeImage")
        z.image = depth
        d = tree.nodes.new("CompositorNodeDefocus")
        d.use_zbuffer, d.f_stop, d.blur_max, d.scene = True, 1.8, blur_max, sc
        tree.links.new(src, d.inputs["Image"])
        tree.links.new(z.outputs["Image"], d.inputs["Z"])
        src = d.outputs["Image"]
    tree.links.new(src, out.inputs[0])
    sc.compositing_node_group = tree
    bpy.ops.render.render(write_still=False)  # the first: loads the images, builds what the tree needs
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        bpy.ops.render.render(write_still=False)
        times.append(time.perf_counter() - t)
    result[mode] = statistics.median(times) * 1e3
print("CLFX_BLENDER " + json.dumps({"version": bpy.app.version_string, **result}))
"""


def run_blender(python: str, script: str, args: list, tool: str) -> dict | None:
    """``script`` (printing one ``CLFX_BLENDER {json}`` line) in the Python that has bpy; its JSON, or None after
    saying on stderr why Blender did not run."""
    r = subprocess.run([python, "-c", script, *map(str, args)], capture_output=True, text=True, timeout=3600)
    line = next((ln for ln in r.stdout.splitlines() if ln.startswith("CLFX_BLENDER ")), None)
    if line is None:
        print(f"{tool}: Blender did not run ({python}): {r.stderr.strip()[-400:]}", file=sys.stderr)
        return None
    return json.loads(line.split(" ", 1)[1])


def _demo_frame(rt, w: int, h: int, folder: Path) -> dict[str, np.ndarray]:
    """The demo G-buffer's colour and depth, and both as EXR for Blender (sky 1e10 deep, as Cycles writes it)."""
    import OpenImageIO as oiio

    from tools.bench import _demo_gbuffer

    gb = _demo_gbuffer(rt, w, h)
    colour = np.ascontiguousarray(gb["scene_color"], np.float32)
    d = gb["depth"].astype(np.float32)
    d = np.where(np.isfinite(d) & (d > 0) & (d < 1e9), d, 1e10).astype(np.float32)
    for name, arr in (("color", colour), ("depth", np.repeat(d[..., None], 4, -1))):
        out = oiio.ImageOutput.create(str(folder / f"{name}.exr"))
        out.open(str(folder / f"{name}.exr"), oiio.ImageSpec(w, h, 4, "float"))
        out.write_image(np.ascontiguousarray(arr))
        out.close()
    return {"scene_color": colour, "depth": gb["depth"]}


def _clfx_ms(rt, frame: dict, w: int, h: int, passes, output: str, runs: int) -> float:
    """Device ms (median over ``runs``) of one plan of ``passes`` on ``frame``: tools.bench's own pass timing."""
    from tools.bench import _pass_rows

    rows, _ = _pass_rows(rt, w, h, frame, passes, (output,), {p.name: 0 for p in passes}, runs)
    return sum(r["device_ms_median"] for r in rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--device", default=None, help="OpenCL device selector (see clfx devices)")
    ap.add_argument("--sizes", default="1280x720", help="comma list of WxH")
    ap.add_argument("--threads", type=int, default=None, help="Blender's threads (default: the device's compute units)")
    ap.add_argument("--runs", type=int, default=5, help="timed runs per round, each side (median)")
    ap.add_argument("--rounds", type=int, default=3, help="rounds: Blender then clfx, alternating")
    ap.add_argument("--blur-max", type=float, default=16.0, help="largest blur radius of both, px")
    ap.add_argument("--dof-quality", default="Medium,High", help="clfx DoF qualities to time")
    ap.add_argument("--blender-python", default=os.environ.get("CLFX_BPY_PYTHON", "python3"),
                    help="a Python that can import bpy")
    ap.add_argument("--json", default=None, help="also write the numbers as JSON")
    a = ap.parse_args(argv)

    from clfx.device import Runtime
    from clfx.passes.bloom import BloomPass
    from clfx.passes.dof import DepthOfFieldPass
    from clfx.settings import DofQuality, GraphicsSettings

    rt = Runtime.create(a.device)
    threads = a.threads or rt.info.compute_units
    rows = []
    for size in a.sizes.split(","):
        w, h = (int(v) for v in size.lower().split("x"))
        s = GraphicsSettings(bloom_enabled=True)
        dofs = []
        for q in a.dof_quality.split(","):
            for half in (False, True):
                d = GraphicsSettings()
                dof = d.depth_of_field
                dof.enabled = dof.physical = True
                dof.f_stop, dof.focal_length, dof.sensor_height, dof.focus_distance = 1.8, 50.0, 24.0, 5.0
                dof.max_blur_radius, dof.quality, dof.half_resolution = a.blur_max, DofQuality(q), half
                dofs.append((f"DoF {q}" + (" half-res" if half else ""), d))
        # Blender and clfx alternate, round by round, so that a change of the machine's load or clock during
        # the run falls on both alike; each figure is the median of its rounds' medians
        bl_rounds: list[dict] = []
        clfx_rounds: dict[str, list[float]] = {}
        with tempfile.TemporaryDirectory(prefix="clfx-blender-peer-") as tmp:
            frame = _demo_frame(rt, w, h, Path(tmp))
            for _round in range(a.rounds):
                got = run_blender(a.blender_python, _BLENDER, [tmp, w, h, threads, a.runs, a.blur_max],
                                  "clfx blender_peer")
                if got is None:
                    return 2
                bl_rounds.append(got)
                clfx_rounds.setdefault("bloom", []).append(
                    _clfx_ms(rt, frame, w, h, [BloomPass(s)], "bloom", a.runs))
                for label, d in dofs:
                    clfx_rounds.setdefault(label, []).append(
                        _clfx_ms(rt, frame, w, h, [DepthOfFieldPass(d)], "scene_color", a.runs))
        bl = {k: statistics.median(b[k] for b in bl_rounds) for k in ("none", "bloom", "dof")}
        bl["version"] = bl_rounds[0]["version"]
        rows.append({"size": f"{w}x{h}", "pass": "bloom", "clfx_device_ms": statistics.median(clfx_rounds["bloom"]),
                     "blender_ms": bl["bloom"] - bl["none"], "blender": "Glare (Bloom, High)", "rounds": a.rounds})
        for label, _d in dofs:
            rows.append({"size": f"{w}x{h}", "pass": label, "clfx_device_ms": statistics.median(clfx_rounds[label]),
                         "blender_ms": bl["dof"] - bl["none"], "blender": "Defocus (Z buffer)", "rounds": a.rounds})
        print(f"Blender {bl['version']} compositor, {threads} threads; clfx on {rt.info.short()}; {w}x{h}; "
              f"{a.rounds} alternating rounds of {a.runs} runs")
    print(f"{'size':10s} {'pass':20s} {'clfx dev ms':>12s} {'Blender ms':>11s} {'Blender/clfx':>13s}")
    for row in rows:
        row["blender_over_clfx"] = row["blender_ms"] / row["clfx_device_ms"]
        print(f"{row['size']:10s} {row['pass']:20s} {row['clfx_device_ms']:12.1f} {row['blender_ms']:11.1f} "
              f"{row['blender_over_clfx']:13.2f}")
    if a.json:
        Path(a.json).write_text(json.dumps({"device": rt.info.short(), "threads": threads, "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
