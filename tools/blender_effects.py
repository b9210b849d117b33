#!/usr/bin/env python3
"""Motion blur, lens distortion and glare beside Blender's compositor (Vector Blur, Lens Distortion, Glare).

The frame is the demo G-buffer (colour, depth) with the motion vectors of a sideways camera move: every pixel
moves ``--speed`` / depth px a frame to the right and a fifth of that up, so that near things streak farther
(parallax), the sky not at all. Blender 5's compositor (``bpy`` in its own interpreter: ``--blender-python``,
default ``$CLFX_BPY_PYTHON`` or ``python3``) runs three nodes:

* Vector Blur: the Speed input (x, y, x, y), the same motion before and after the frame; Z the depth;
  ``--samples``; shutter 0.5.
* Lens Distortion: Radial, ``--distortion``, no dispersion, jitter or fit.
* Glare in Streaks, Simple Star, Ghosts and Fog Glow: quality Medium (half size, as clfx's default), colour modulation 0, and the node's other
  defaults, which are clfx's glare defaults.

Lens Distortion also runs on a coordinate ramp, which gives Blender's mapping pixel by pixel. That mapping is
fitted by Brown-Conrady's radial terms (least squares, in clfx's normalisation) and also written as an ST map.

clfx is compared five ways: its MotionBlurPass; its LensDistortionPass with the fitted k1..k3 (undistort:
out(q) = in(D(q)), as Blender samples); ``--stmap`` of Blender's own mapping; and GlarePass in each mode.

Scores are PSNR and LDR-FLIP of the display picture (x / (1 + x))^(1/2.2) against Blender's. Times are
Blender's render with the node minus the render without it (median of ``--runs``), against clfx's device time
of the pass (median), alternated round by round. Run from the repository root:
``python -m tools.blender_effects --device intel --blender-python /path/to/python-with-bpy``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

_BLENDER = r"""
import bpy, json, statistics, sys, time
folder, w, h, threads, runs, samples, distortion = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), \
    int(sys.argv[4]), int(sys.argv[5]), int(sys.argv[6]), float(sys.argv[7])
sc = bpy.context.scene
sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = w, h, 100
sc.render.threads_mode, sc.render.threads = "FIXED", threads
sc.render.engine = "BLENDER_WORKBENCH"
sc.render.use_compositing = True
sc.view_settings.view_transform, sc.view_settings.look = "Standard", "None"
sc.render.image_settings.file_format, sc.render.image_settings.color_depth = "OPEN_EXR", "32"
for o in sc.objects:
    o.hide_render = True
images = {n: bpy.data.images.load(folder + f"/{n}.exr") for n in ("color", "depth", "speed", "coords")}
result = {"version": bpy.app.version_string}
GLARE = {"glare_streaks": "Streaks", "glare_simple_star": "Simple Star", "glare_ghosts": "Ghosts",
         "glare_fog_glow": "Fog Glow"}
for mode in ("none", "vecblur", "lens", "lens_coords", *GLARE):
    tree = bpy.data.node_groups.new(mode, "CompositorNodeTree")
    tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    out = tree.nodes.new("NodeGroupOutput")
    img = tree.nodes.new("CompositorNodeImage")
    img.image = images["coords" if mode == "lens_coords" else "color"]
    src = img.outputs["Image"]
    if mode == "vecblur":
        v = tree.nodes.new("CompositorNodeVecBlur")
        z, sp = tree.nodes.new("CompositorNodeImage"), tree.nodes.new("CompositorNodeImage")
        z.image, sp.image = images["depth"], images["speed"]
        v.inputs["Samples"].default_value, v.inputs["Shutter"].default_value = samples, 0.5
        tree.links.new(src, v.inputs["Image"])
        tree.links.new(z.outputs["Image"], v.inputs["Z"])
        tree.links.new(sp.outputs["Image"], v.inputs["Speed"])
        src = v.outputs["Image"]
    elif mode in GLARE:
        g = tree.nodes.new("CompositorNodeGlare")
        g.inputs["Type"].default_value, g.inputs["Quality"].default_value = GLARE[mode], "Medium"
        g.inputs["Color Modulation"].default_value = 0.0  # clfx's streaks and ghosts carry no colour modulation
        tree.links.new(src, g.inputs["Image"])
        src = g.outputs["Image"]
    elif mode.startswith("lens"):
        d = tree.nodes.new("CompositorNodeLensdist")
        d.inputs["Distortion"].default_value = distortion
        tree.links.new(src, d.inputs["Image"])
        src = d.outputs["Image"]
    tree.links.new(src, out.inputs[0])
    sc.compositing_node_group = tree
    bpy.ops.render.render(write_still=False)
    bpy.data.images["Render Result"].save_render(filepath=folder + f"/blender_{mode}.exr")
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        bpy.ops.render.render(write_still=False)
        times.append(time.perf_counter() - t)
    result[mode] = statistics.median(times) * 1e3
print("CLFX_BLENDER " + json.dumps(result))
"""


def _write(path: Path, a: np.ndarray) -> None:
    import OpenImageIO as oiio

    a = np.ascontiguousarray(a, np.float32)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(a.shape[1], a.shape[0], a.shape[2], "float"))
    out.write_image(a)
    out.close()


def _read(path: Path) -> np.ndarray:
    import OpenImageIO as oiio

    return np.asarray(oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT), np.float32)


def frame(rt, w: int, h: int, speed: float, folder: Path) -> dict[str, np.ndarray]:
    """The demo colour and depth, the camera move's motion (clfx's axes: x right, y down), and Blender's files."""
    from tools.bench import _demo_gbuffer

    gb = _demo_gbuffer(rt, w, h)
    colour = np.ascontiguousarray(gb["scene_color"], np.float32)
    d = gb["depth"].astype(np.float32)
    sky = ~(np.isfinite(d) & (d > 0) & (d < 1e9))
    per = np.where(sky, 0.0, speed / np.where(sky, 1.0, d))
    motion = np.stack([per, -0.2 * per], axis=-1).astype(np.float32)
    y, x = np.mgrid[0:h, 0:w] + 0.5
    _write(folder / "color.exr", colour)
    _write(folder / "depth.exr", np.repeat(np.where(sky, 1e10, d)[..., None], 4, -1))
    up = np.stack([motion[..., 0], -motion[..., 1]], -1)  # Blender's vectors point y up
    _write(folder / "speed.exr", np.concatenate([up, up], -1))
    _write(folder / "coords.exr", np.stack([x / w, y / h, np.zeros_like(x), np.ones_like(x)], -1))
    return {"scene_color": colour, "depth": gb["depth"], "motion": motion}


def _run(rt, passes, inputs: dict, w: int, h: int) -> np.ndarray:
    from clfx.graph import RenderGraph

    g = RenderGraph()
    for n, arr in inputs.items():
        g.add_input(n, channels=1 if arr.ndim == 2 else arr.shape[2])
    for p in passes:
        g.add_pass(p)
    g.add_output("scene_color")
    return g.compile(rt, w, h).execute(inputs)["scene_color"]


def fit_brown(src_px: np.ndarray, valid: np.ndarray, w: int, h: int) -> tuple[tuple[float, float, float], float]:
    """k1, k2, k3 of the radial map q -> q (1 + k1 r^2 + k2 r^4 + k3 r^6) nearest to a pixel mapping (least squares
    over the ``valid`` positions, clfx's normalisation), and the largest residual there in pixels."""
    y, x = np.mgrid[0:h, 0:w] + 0.5
    radius = np.hypot(w, h) / 2
    q = np.stack([(x - w / 2) / radius, (y - h / 2) / radius], -1)[valid]
    s = np.stack([(src_px[..., 0] - w / 2) / radius, (src_px[..., 1] - h / 2) / radius], -1)[valid]
    r2 = np.sum(q * q, -1)
    a = np.stack([(q * (r2 ** k)[:, None]).reshape(-1) for k in (1, 2, 3)], -1)
    k, *_ = np.linalg.lstsq(a, (s - q).reshape(-1), rcond=None)
    fitted = q + (a @ k).reshape(-1, 2)
    return tuple(float(v) for v in k), float(np.abs(fitted - s).max() * radius)


def scores(ref: np.ndarray, got: np.ndarray) -> dict:
    from tools.quality import flip_scores, psnr

    tone = lambda a: np.clip(np.maximum(a[..., :3], 0) / (1 + np.maximum(a[..., :3], 0)), 0, 1) ** (1 / 2.2)  # noqa: E731
    return {"psnr": psnr(tone(ref), tone(got)), **flip_scores(tone(ref), tone(got))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--device", default=None, help="OpenCL device selector (see clfx devices)")
    ap.add_argument("--size", default="640x360", help="frame size WxH")
    ap.add_argument("--speed", type=float, default=60.0, help="the camera move: px a frame at 1 m depth")
    ap.add_argument("--samples", type=int, default=32, help="Vector Blur samples (clfx: the same taps)")
    ap.add_argument("--distortion", type=float, default=0.1, help="Lens Distortion's Distortion")
    ap.add_argument("--threads", type=int, default=None, help="Blender's threads (default: the device's compute units)")
    ap.add_argument("--runs", type=int, default=5, help="timed runs per round, each side (median)")
    ap.add_argument("--rounds", type=int, default=2, help="rounds: Blender then clfx, alternating")
    ap.add_argument("--blender-python", default=os.environ.get("CLFX_BPY_PYTHON", "python3"),
                    help="a Python that can import bpy")
    ap.add_argument("--images", default=None, help="write Blender | clfx | difference pictures into this folder")
    ap.add_argument("--json", default=None, help="also write the numbers as JSON")
    a = ap.parse_args(argv)

    from clfx.device import Runtime
    from clfx.passes.glare import GlarePass
    from clfx.passes.lens import LensDistortionPass
    from clfx.passes.motion_blur import MotionBlurPass
    from clfx.settings import GraphicsSettings
    from tools.blender_peer import _clfx_ms, run_blender

    rt = Runtime.create(a.device)
    threads = a.threads or rt.info.compute_units
    w, h = (int(v) for v in a.size.lower().split("x"))
    mb = GraphicsSettings()
    mb.motion_blur.enabled, mb.motion_blur.samples, mb.motion_blur.shutter = True, a.samples, 0.5
    bl_rounds = []
    times: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory(prefix="clfx-blender-effects-") as tmp:
        folder = Path(tmp)
        f = frame(rt, w, h, a.speed, folder)
        for _round in range(a.rounds):
            got = run_blender(a.blender_python, _BLENDER, [tmp, w, h, threads, a.runs, a.samples, a.distortion],
                              "blender_effects")
            if got is None:
                return 2
            bl_rounds.append(got)
            if _round == 0:
                blender = {m: _read(folder / f"blender_{m}.exr") for m in bl_rounds[0] if m not in ("version", "none")}
                src_px = np.stack([blender["lens_coords"][..., 0] * w, blender["lens_coords"][..., 1] * h], -1)
                inside = blender["lens_coords"][..., 3] > 0.999  # Blender's alpha: 0 where it read outside
                k, residual = fit_brown(src_px, inside, w, h)
                lens = GraphicsSettings()
                lens.lens.enabled, lens.lens.direction, lens.lens.filter = True, "undistort", "bilinear"
                lens.lens.k1, lens.lens.k2, lens.lens.k3 = k
                st = np.stack([src_px[..., 0] / w, 1 - src_px[..., 1] / h], -1).astype(np.float32)
                glares = {}
                for mode in ("streaks", "simple_star", "ghosts", "fog_glow"):
                    gs = GraphicsSettings()
                    gs.glare.mode = mode  # Blender's Glare node's defaults are clfx's (threshold 1, fade 0.9...)
                    glares[f"glare {mode}"] = ([GlarePass(gs)], {"scene_color": f["scene_color"]})
                passes = {**glares, "motion blur": ([MotionBlurPass(mb)], f),
                          "lens (fitted)": ([LensDistortionPass(lens)], {"scene_color": f["scene_color"]}),
                          "lens (ST map)": ([LensDistortionPass(lens, stmap=st)], {"scene_color": f["scene_color"]})}
            for label, (ps, inputs) in passes.items():
                times.setdefault(label, []).append(_clfx_ms(rt, inputs, w, h, ps, "scene_color", a.runs))
        outs = {label: _run(rt, ps, inputs, w, h) for label, (ps, inputs) in passes.items()}
    bl = {m: statistics.median(b[m] for b in bl_rounds) - statistics.median(b["none"] for b in bl_rounds)
          for m in bl_rounds[0] if m not in ("version", "none", "lens_coords")}
    rows = []
    pairs = [("motion blur", "vecblur"), ("lens (fitted)", "lens"), ("lens (ST map)", "lens")]
    pairs += [(f"glare {m}", f"glare_{m}") for m in ("streaks", "simple_star", "ghosts", "fog_glow")]
    names = {"vecblur": "Vector Blur", "lens": "Lens Distortion", "glare_streaks": "Glare Streaks",
             "glare_simple_star": "Glare Simple Star", "glare_ghosts": "Glare Ghosts", "glare_fog_glow": "Glare Fog Glow"}
    for label, peer in pairs:
        inner = (slice(2, -2), slice(2, -2))  # the frame's outermost pixels: edge rules differ
        keep = (blender[peer][..., 3:4] > 0.999) & (outs[label][..., 3:4] > 0.999)  # both read inside the frame
        sc = scores((blender[peer] * keep)[inner], (outs[label] * keep)[inner])
        ms = statistics.median(times[label])
        rows.append({"pass": label, "blender_node": names[peer],
                     **sc, "clfx_device_ms": ms, "blender_ms": bl[peer], "blender_over_clfx": bl[peer] / ms})
    print(f"Blender {bl_rounds[0]['version']} compositor ({threads} threads) vs clfx on {rt.info.short()}, {w}x{h}, "
          f"{a.rounds} alternating rounds of {a.runs} runs; Lens Distortion {a.distortion} fitted as Brown-Conrady "
          f"k = {', '.join(f'{v:.4f}' for v in k)} (largest residual {residual:.2f} px)")
    print(f"{'clfx pass':18s} {'Blender node':18s} {'PSNR dB':>8s} {'LDR-FLIP':>9s} {'clfx ms':>8s} {'Blender ms':>11s} "
          f"{'ratio':>7s}")
    for row in rows:
        print(f"{row['pass']:18s} {row['blender_node']:18s} {row['psnr']:8.2f} {row['ldr_flip']:9.4f} "
              f"{row['clfx_device_ms']:8.1f} {row['blender_ms']:11.1f} {row['blender_over_clfx']:7.1f}")
    if a.images:
        from clfx.sheet import display_tile, write_contact_sheet

        tone = lambda a: np.clip(np.maximum(a, 0) / (1 + np.maximum(a, 0)), 0, 1) ** (1 / 2.2)  # noqa: E731
        for label, peer, name in (("motion blur", "vecblur", "motion_blur_vs_blender.png"),
                                  ("lens (fitted)", "lens", "lens_vs_blender.png"),
                                  *((f"glare {m}", f"glare_{m}", f"glare_{m}_vs_blender.png")
                                    for m in ("streaks", "simple_star", "ghosts", "fog_glow"))):
            diff = np.abs(tone(blender[peer][..., :3]) - tone(outs[label][..., :3])) * 4
            tiles = [("input", display_tile("scene_color", f["scene_color"])),
                     (f"Blender {bl_rounds[0]['version']}", display_tile("scene_color", blender[peer])),
                     (f"clfx {label}", display_tile("scene_color", outs[label])),
                     ("|difference| x 4", display_tile("output", diff))]
            write_contact_sheet(Path(a.images) / name, tiles, cols=4)
    if a.json:
        Path(a.json).write_text(json.dumps({"device": rt.info.short(), "blender": bl_rounds[0]["version"],
                                            "threads": threads, "size": a.size, "fitted_k": k,
                                            "fit_residual_px": residual, "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
