#!/usr/bin/env python3
"""Image quality against ground truth: every light-transport pass scored against the ray-traced reference.

On the demo scene (``--size``, default 640x360) with the default settings, AO distance = ``ssao_radius`` = 1 m:

* **AO**: SSAO visibility (``ssao``) vs the reference AO (Cycles' AO pass semantics): Pearson r and MAE over
  non-sky pixels; baseline: no AO (visibility 1).
* **SSGI**: indirect light ``ssgi_intensity * ssgi * albedo`` vs ``albedo * E`` of the one-bounce reference,
  MAE over surface pixels (RGB, scene-linear); baseline: no SSGI (0).
* **SSR**: over reflective pixels, for the march alone (the G-buffer as inputs, no environment map):
  coverage (share of reference-visible reflections with confidence > 0.5), false hits (confidence > 0.5 where
  the reference reflection is off screen or sky) and the colour MAE where both have one; and the reflected
  radiance (colour x confidence) against the mirror reference over every reflective pixel, for the march alone
  and with the environment fallback of the demo chain; baseline: no SSR (black).
* **DoF**: PSNR of the display image (PostProcess tonemap and sRGB on both, no dither) of DepthOfFieldPass
  in physical mode vs the thin-lens reference, at f/1.8 and f/0.5 (50 mm, 24 mm sensor, focus 5 m);
  baseline: no DoF.

Beside these, what the eye sees: **FLIP** (NVIDIA's perceptual error, ``flip-evaluator``; mean over the frame,
0 = identical) of each pass - LDR-FLIP of its display picture (AO as grey; SSGI and SSR light as
``(x / (1 + x))^(1/2.2)``; DoF's display image) and HDR-FLIP of its scene-linear values (SSGI, SSR) - with the
FLIP error maps among the ``--images``; and the **flat-region noise** of SSGI: the standard deviation, relative
to the local mean, of the luminance minus its 31 px box blur, over pixels whose 31 px window lies on one surface
where the reference is smooth - for clfx and for the reference's own (Monte Carlo) noise.

On ``blender-small`` (``--blender DIR``): SSAO on the Cycles G-buffer against its Cycles AO pass (1 m);
``--cycles-exr FILE`` scores another Cycles render of the same scene and camera instead (any size; one with an
overscan, tools/blender_scene.py --overscan, is scored twice: the display window alone, and traced over the
overscan).
``--convergence`` prints the reference's own error against a 8x denser render. ``--images DIR`` writes
side-by-side pictures (reference | clfx) with ``--tag`` in their names. A second column scores the
half-resolution options (``ssao_half_resolution``, ``ssr_half_resolution``, ``depth_of_field.half_resolution``;
``--no-half`` skips it). Run from the repository root:
``python -m tools.quality [--json q.json] [--images docs/quality --tag after]``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from clfx.camera import Camera
from clfx.device import Runtime
from clfx.graph import RenderGraph
from clfx.io import display_window
from clfx.passes.demo_scene import DemoScenePass, demo_camera
from clfx.passes.postprocess import PostProcessPass
from clfx.passes.reference import ReferencePass
from clfx.pipeline import FrameProcessor
from clfx.settings import GraphicsSettings

AO_DISTANCE = 1.0


def _run(rt: Runtime, passes, outputs, w: int, h: int) -> dict[str, np.ndarray]:
    g = RenderGraph()
    for p in passes:
        g.add_pass(p)
    for o in outputs:
        g.add_output(o)
    return g.compile(rt, w, h).execute()


def _up(a: np.ndarray, w: int, h: int) -> np.ndarray:
    """Nearest upsample of a half-resolution buffer to (h, w) (the scores take the pass's own samples)."""
    if a.shape[:2] == (h, w):
        return a
    ys = np.minimum((np.arange(h) + 0.5) * a.shape[0] / h, a.shape[0] - 1).astype(int)
    xs = np.minimum((np.arange(w) + 0.5) * a.shape[1] / w, a.shape[1] - 1).astype(int)
    return a[ys][:, xs]


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a - a.mean(), b - b.mean()
    den = np.sqrt((a * a).sum() * (b * b).sum())
    return float((a * b).sum() / den) if den > 0 else 0.0


def halo_region(depth: np.ndarray, radius_px: int = 8, gap: float = 1.0) -> np.ndarray:
    """Background pixels within ``radius_px`` of a silhouette at least ``gap`` (m) nearer: where SSAO halos
    show. A min filter over a square window, separable."""
    d = np.where(np.isfinite(depth) & (depth < 1e9), depth, 1e9).astype(np.float64)
    near = d.copy()
    for axis in (0, 1):
        pad = [(0, 0), (0, 0)]
        pad[axis] = (radius_px, radius_px)
        e = np.pad(near, pad, mode="edge")
        near = np.min(np.stack([np.take(e, np.arange(k, k + d.shape[axis]), axis=axis)
                                for k in range(2 * radius_px + 1)]), axis=0)
    return (d < 1e9) & (near < d - gap)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a - b) ** 2))
    return float("inf") if mse == 0 else 10.0 * np.log10(1.0 / mse)


def flip_scores(ref_ldr: np.ndarray, got_ldr: np.ndarray, ref_hdr: np.ndarray | None = None,
                got_hdr: np.ndarray | None = None, error_map: Path | None = None) -> dict:
    """Mean LDR-FLIP of two display pictures (RGB in [0, 1], sRGB-encoded) and, with the linear values, mean
    HDR-FLIP (RGB >= 0); ``error_map``: write the LDR-FLIP error map (magma) there."""
    import flip_evaluator as flip

    rgb = lambda a: np.ascontiguousarray(np.clip(a, 0, None)[..., :3], dtype=np.float32)  # noqa: E731
    err, mean, _p = flip.evaluate(np.clip(rgb(ref_ldr), 0, 1), np.clip(rgb(got_ldr), 0, 1), "LDR",
                                  applyMagma=error_map is not None)
    out = {"ldr_flip": float(mean)}
    if error_map is not None:
        from clfx.io import write_image

        error_map.parent.mkdir(parents=True, exist_ok=True)
        e = np.asarray(err, np.float32)
        e = e if e.ndim == 3 else np.repeat(e[..., None], 3, -1)
        write_image(str(error_map), np.concatenate([e[..., :3], np.ones(e.shape[:2] + (1,), np.float32)], -1), 8)
    if ref_hdr is not None and got_hdr is not None:
        _e, hmean, _p = flip.evaluate(rgb(ref_hdr), rgb(got_hdr), "HDR", applyMagma=False)
        out["hdr_flip"] = float(hmean)
    return out


def _box(a: np.ndarray, r: int) -> np.ndarray:
    """The mean over (2r+1)^2 windows (edges: the window clipped to the image)."""
    pad = np.pad(a, r, mode="edge").astype(np.float64)
    c = pad.cumsum(0).cumsum(1)
    c = np.pad(c, ((1, 0), (1, 0)))
    k = 2 * r + 1
    return (c[k:, k:] - c[:-k, k:] - c[k:, :-k] + c[:-k, :-k]) / (k * k)


def flat_noise(got: np.ndarray, ref: np.ndarray, ids: np.ndarray, r: int = 15) -> dict:
    """Noise on flat surfaces: std of (luminance - its box blur) / local mean, over pixels whose window holds one
    object id and where the reference varies little (its own relative residual below 0.1), for clfx and for
    the reference itself; None where no such pixel exists."""
    lum = lambda a: a[..., 0] * 0.2126 + a[..., 1] * 0.7152 + a[..., 2] * 0.0722  # noqa: E731
    g, f = lum(got).astype(np.float64), lum(ref).astype(np.float64)
    one = np.abs(_box(ids.astype(np.float64), r) - ids) < 1e-6
    mg, mf = _box(g, r), _box(f, r)
    ok = one & (ids > 0) & (mf > 1e-4)
    rel_f = np.where(ok, (f - mf) / np.maximum(mf, 1e-6), 0.0)
    flat = ok & (np.abs(_box(np.abs(rel_f), r)) < 0.1)
    if flat.sum() < 100:
        return {"clfx": None, "reference": None, "pixels": int(flat.sum())}
    rel_g = (g - mg) / np.maximum(mg, 1e-6)
    return {"clfx": float(rel_g[flat].std()), "reference": float(rel_f[flat].std()), "pixels": int(flat.sum())}


def settings_for_scoring(quality: str | None = None) -> GraphicsSettings:
    """The defaults (or the ``quality`` preset: low, medium, high) with SSAO, SSGI and SSR on, AO distance 1 m."""
    s = GraphicsSettings.preset(quality) if quality else GraphicsSettings()
    s.ssao_enabled = s.ssgi_enabled = s.ssr_enabled = True
    s.ssao_radius = AO_DISTANCE
    s.color_grading.dither = False
    return s


def _error_maps(images: Path | None, tag: str):
    """name -> where its FLIP error map goes (None without --images)."""
    return lambda name: images / f"flip_{name}_{tag}.png" if images is not None else None


def _margins(w: int, h: int, overscan: float) -> tuple[int, int, int, int]:
    """The overscan margins (left, top, right, bottom) that widen a w x h frame by about ``overscan`` per axis, in
    multiples of 4 pixels (so that the noise tiles and the half-resolution grid line up with the centre's)."""
    mx, my = 4 * round(w * (overscan - 1) / 8), 4 * round(h * (overscan - 1) / 8)
    return (mx, my, mx, my)


def _display(a: np.ndarray, margins: tuple[int, int, int, int], w: int, h: int) -> np.ndarray:
    """The w x h display window of an overscanned array (of the canvas's size or a fraction of it): the crop
    clfx writes an overscanned frame with (clfx.io.display_window)."""
    return display_window(a, margins, (w, h))


def score_demo(rt: Runtime, w: int, h: int, images: Path | None, tag: str, half: bool = False,
               quality: str | None = None, overscan: float = 1.0) -> dict:
    """Every score at the default settings (or at the ``quality`` preset's); with ``half``, at the
    half-resolution options (SSAO, SSR, the DoF gather) instead. ``overscan`` > 1: the screen-space passes trace a
    demo frame widened by that factor per axis (its camera too) and the w x h centre is scored."""
    s = settings_for_scoring(quality)
    s.ssao_half_resolution = s.ssr_half_resolution = half
    proc = FrameProcessor(rt, s, dither_bits=0)
    m4 = _margins(w, h, overscan)
    canvas = demo_camera(w, h).overscanned(m4)
    res = proc.demo(canvas.width, canvas.height, camera=canvas,
                    capture=("ssao", "ssgi", "ssr", "albedo", "reflectivity", "object_id", "depth"))
    cap = {k: _display(v, m4, w, h) for k, v in res.intermediates.items()}
    surface = cap["object_id"] > 0
    out: dict = {}

    ao_ref = _run(rt, [ReferencePass("ao", ao_distance=AO_DISTANCE)], ["reference"], w, h)["reference"][..., 0]
    ao = _up(cap["ssao"].astype(np.float32), w, h)
    m = surface
    halo = halo_region(cap["depth"]) & m
    out["ao"] = {"r": pearson(ao[m], ao_ref[m]), "mae": float(np.abs(ao[m] - ao_ref[m]).mean()),
                 "baseline_mae": float(np.abs(1.0 - ao_ref[m]).mean()), "method": s.ssao_method.value,
                 "halo_bias": float((ao_ref[halo] - ao[halo]).mean()), "halo_pixels": int(halo.sum())}
    grey = lambda a: np.repeat(a[..., None], 3, -1)  # noqa: E731
    tone = lambda a: np.clip(a / (1 + a), 0, 1) ** (1 / 2.2)  # noqa: E731 - a fixed display for light buffers
    maps = _error_maps(images, tag)
    out["ao"]["flip"] = flip_scores(grey(ao_ref), grey(ao), error_map=maps("ao"))

    gi_ref = _run(rt, [ReferencePass("gi")], ["reference"], w, h)["reference"][..., :3]
    alb = cap["albedo"][..., :3]
    gi = s.ssgi_intensity * _up(cap["ssgi"], w, h)[..., :3] * alb
    want = gi_ref * alb
    m = surface & (cap["object_id"] != 13)  # not the emitter
    out["ssgi"] = {"mae": float(np.abs(gi[m] - want[m]).mean()), "baseline_mae": float(np.abs(want[m]).mean()),
                   "flip": flip_scores(tone(want * m[..., None]), tone(gi * m[..., None]), want * m[..., None],
                                       gi * m[..., None], error_map=maps("ssgi")),
                   "flat_noise": flat_noise(gi, want, np.where(m, cap["object_id"], 0))}

    refl = _run(rt, [ReferencePass("reflections")], ["reference"], w, h)["reference"]
    m = cap["reflectivity"] > 0
    vis = m & (refl[..., 3] > 0.5)
    # the same chain on the same G-buffer given as inputs, with no environment map: SSR's march alone
    gbuf = _run(rt, [DemoScenePass(camera=canvas)], ["scene_color", "depth", "normals", "reflectivity", "albedo"],
                canvas.width, canvas.height)
    bare = FrameProcessor(rt, s, dither_bits=0).process(gbuf, camera=canvas, capture=("ssr",))
    ssr = _up(cap["ssr"], w, h)  # half resolution: each pixel scored by the ray it stands for
    out["ssr_march"] = _ssr_scores(_up(_display(bare.intermediates["ssr"], m4, w, h), w, h), refl, m, vis)
    out["ssr"] = _ssr_scores(ssr, refl, m, vis)
    found = ssr[..., 3] > 0.5
    want_r, got_r = refl[..., :3] * m[..., None], ssr[..., :3] * (m & found)[..., None]
    out["ssr"]["flip"] = flip_scores(tone(want_r), tone(got_r), want_r, got_r, error_map=maps("ssr"))

    out["dof"] = score_dof(rt, w, h, images, tag, half, quality)

    if images is not None:
        _side_by_side(images / f"ao_{tag}.png", grey(ao_ref), grey(ao), "reference AO (1 m)", f"clfx SSAO {tag}")
        _side_by_side(images / f"ssgi_{tag}.png", tone(want), tone(gi), "reference indirect", f"clfx SSGI {tag}")
        _side_by_side(images / f"ssr_{tag}.png", tone(refl[..., :3] * m[..., None]),
                      tone(ssr[..., :3] * (m & found)[..., None]), "reference mirror", f"clfx SSR {tag}")
    return out


def score_dof(rt: Runtime, w: int, h: int, images: Path | None, tag: str, half: bool = False,
              quality: str | None = None) -> dict:
    """DoF against the thin-lens reference at f/1.8 and f/0.5 (physical, focus 5 m, max_r 64): PSNR of the
    display image, the no-DoF baseline's, LDR-FLIP, and the DoF pass's device time (ms, median of 5)."""
    maps = _error_maps(images, tag)
    out = {}
    for f_stop in (1.8, 0.5):
        d = GraphicsSettings()  # only the preset's depth of field: no SSAO or bloom, which the reference lacks
        if quality:
            d.depth_of_field = dataclasses.replace(GraphicsSettings.preset(quality).depth_of_field)
        d.color_grading.dither = False
        d.depth_of_field.enabled = True
        d.depth_of_field.physical = True
        d.depth_of_field.f_stop = f_stop
        d.depth_of_field.focus_distance = 5.0
        d.depth_of_field.max_blur_radius = 64.0
        d.depth_of_field.half_resolution = half
        proc = FrameProcessor(rt, d, dither_bits=0)
        clfx = proc.demo(w, h).image[..., :3]
        times = [proc.demo(w, h).pass_times_ms.get("DepthOfFieldPass", 0.0) for _ in range(5)]
        ref = _run(rt, [ReferencePass("dof", d), PostProcessPass(d, dither_bits=0)], ["output"], w, h)["output"][..., :3]
        d.depth_of_field.enabled = False
        sharp = FrameProcessor(rt, d, dither_bits=0).demo(w, h).image[..., :3]
        out[f"f/{f_stop:g}"] = {"psnr": psnr(clfx, ref), "baseline_psnr": psnr(sharp, ref),
                                       "flip": flip_scores(ref, clfx, error_map=maps(f"dof_f{f_stop:g}")),
                                "device_ms": float(np.median(times))}
        if images is not None:
            _side_by_side(images / f"dof_f{f_stop:g}_{tag}.png", ref, clfx, "thin-lens reference", f"clfx {tag}")

    return out


def _ssr_scores(ssr: np.ndarray, refl: np.ndarray, m: np.ndarray, vis: np.ndarray) -> dict:
    """Coverage and false hits of the march (confidence > 0.5 against the reference's on-screen mask), the
    colour error where both reflect, and the reflected radiance's error over every reflective pixel (a
    missing reflection counts as black)."""
    found = ssr[..., 3] > 0.5
    both = vis & found
    got = ssr[..., :3] * ssr[..., 3:4]
    return {"coverage": float((found & vis).sum() / max(vis.sum(), 1)),
            "false_hits": float((found & m & ~vis).sum() / max((m & ~vis).sum(), 1)),
            "colour_mae": float(np.abs(ssr[..., :3][both] - refl[..., :3][both]).mean()) if both.any() else None,
            "radiance_mae": float(np.abs(got[m] - refl[..., :3][m]).mean()),
            "baseline_radiance_mae": float(np.abs(refl[..., :3][m]).mean()),
            "reference_visible_share": float(vis.sum() / max(m.sum(), 1))}


def _cycles_ao(exr: Path) -> np.ndarray:
    """The Cycles AO pass of a G-buffer EXR (its data window: the whole render, an overscan included)."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(exr))
    ao_ref, k = None, 0
    while inp.seek_subimage(k, 0):
        names = list(inp.spec().channelnames)
        if any("Ambient Occlusion" in n for n in names):
            px = inp.read_image(format="float")
            ao_ref = px[..., names.index(next(n for n in names if n.endswith("Ambient Occlusion.R")))]
        k += 1
    inp.close()
    return ao_ref


def score_blender(rt: Runtime, folder: Path, exr: Path | None = None, quality: str | None = None,
                  overscan: bool = True, **overrides) -> dict:
    """SSAO on a Cycles G-buffer against its own AO pass, over the display window's surface pixels. An EXR with
    an overscan (tools/blender_scene.py --overscan) is traced over its whole data window when ``overscan``, else
    over the display window alone. ``overrides``: settings to change (ssao_method, ssao_thickness...)."""
    from clfx.io import image_size, read_frame

    exr, cam_path = exr or folder / "gbuffer_64x48.exr", folder / "camera.json"
    w, h = image_size(exr)
    cam = Camera.from_json(str(cam_path), w, h)
    frame = read_frame([str(exr)], camera=cam, require=("color", "depth", "normals"), overscan=overscan)
    ao_ref = _cycles_ao(exr)
    if ao_ref.shape != frame.depth.shape:  # an overscan read as its display window: the reference's centre
        left, top = (ao_ref.shape[1] - w) // 2, (ao_ref.shape[0] - h) // 2
        ao_ref = ao_ref[top:top + h, left:left + w]
    s = settings_for_scoring(quality)
    s.ssgi_enabled = s.ssr_enabled = False
    for k, v in overrides.items():
        s.set_path(k, v)
    res = FrameProcessor(rt, s, dither_bits=0).process(frame.graph_inputs(), camera=frame.camera, capture=("ssao",))
    ao = _up(res.intermediates["ssao"].astype(np.float32), frame.width, frame.height)
    ao, ao_ref, depth = frame.display(ao), frame.display(ao_ref), frame.display(frame.depth)
    m = np.isfinite(depth) & (depth < 1e9) & (ao_ref > 0)  # Cycles: sky is 1e10 deep, AO 0
    return {"ao": {"r": pearson(ao[m], ao_ref[m]), "mae": float(np.abs(ao[m] - ao_ref[m]).mean()),
                   "baseline_mae": float(np.abs(1.0 - ao_ref[m]).mean())}}


def convergence(rt: Runtime, w: int, h: int) -> dict:
    """RMSE of the AO and GI references at several spp against one with 8x the largest."""
    out = {}
    for mode, counts in (("ao", (64, 128, 256, 512, 1024)), ("gi", (64, 128, 256, 512, 1024))):
        truth = _run(rt, [ReferencePass(mode, spp=8 * counts[-1], seed=99)], ["reference"], w, h)["reference"][..., :3]
        m = truth.sum(-1) > 0
        rows = {}
        for n in counts:
            t0 = time.perf_counter()
            img = _run(rt, [ReferencePass(mode, spp=n)], ["reference"], w, h)["reference"][..., :3]
            rows[n] = {"rmse": float(np.sqrt(np.mean((img[m] - truth[m]) ** 2))), "seconds": time.perf_counter() - t0}
        out[mode] = rows
    return out


def _side_by_side(path: Path, left: np.ndarray, right: np.ndarray, a: str, b: str) -> None:
    from clfx.io import write_image

    path.parent.mkdir(parents=True, exist_ok=True)
    gap = np.ones((left.shape[0], 4, 3), np.float32)
    img = np.concatenate([np.clip(left, 0, 1), gap, np.clip(right, 0, 1)], axis=1).astype(np.float32)
    rgba = np.concatenate([img, np.ones(img.shape[:2] + (1,), np.float32)], -1)
    write_image(str(path), rgba, 8, {"clfx:left": a, "clfx:right": b})


def table(demo: dict, blender: dict | None, half: dict | None = None) -> str:
    """The scores as a Markdown table; with ``half`` (score_demo at the half-resolution options) a column of
    those beside the full-resolution ones (SSGI is half resolution in both)."""
    f = lambda v, spec=".3f": "-" if v is None else format(v, spec)  # noqa: E731
    hv = (lambda get, spec=".3f": f" {f(get(half), spec)} |") if half else (lambda get, spec=".3f": "")  # noqa: E731
    head = "| pass | metric | clfx |" + (" clfx, half resolution |" if half else "") + " no effect |"
    lines = [head, "|---|---|---|" + ("---|" if half else "") + "---|"]
    a = demo["ao"]
    lines += [f"| SSAO ({a['method']}) | Pearson r (non-sky) | {f(a['r'])} |{hv(lambda d: d['ao']['r'])} - |",
              f"| SSAO ({a['method']}) | MAE | {f(a['mae'])} |{hv(lambda d: d['ao']['mae'])} {f(a['baseline_mae'])} |",
              f"| SSAO ({a['method']}) | too dark behind silhouettes (mean, {a['halo_pixels']} px) | "
              f"{f(a['halo_bias'])} |{hv(lambda d: d['ao']['halo_bias'])} - |"]
    lines.append(f"| SSAO ({a['method']}) | LDR-FLIP (AO as grey) | {f(a['flip']['ldr_flip'])} |"
                 f"{hv(lambda d: d['ao']['flip']['ldr_flip'])} - |")
    lines.append(f"| SSGI | indirect light MAE | {f(demo['ssgi']['mae'], '.4f')} |"
                 f"{hv(lambda d: d['ssgi']['mae'], '.4f')} {f(demo['ssgi']['baseline_mae'], '.4f')} |")
    g = demo["ssgi"]
    lines += [f"| SSGI | LDR-FLIP / HDR-FLIP | {f(g['flip']['ldr_flip'])} / {f(g['flip']['hdr_flip'])} |"
              f"{hv(lambda d: d['ssgi']['flip']['ldr_flip'])} - |",
              f"| SSGI | flat-region noise (reference's own: {f(g['flat_noise']['reference'])}) | "
              f"{f(g['flat_noise']['clfx'])} |{hv(lambda d: d['ssgi']['flat_noise']['clfx'])} - |"]
    r, rm = demo["ssr"], demo["ssr_march"]
    lines += [f"| SSR | coverage of on-screen reflections (march) | {f(rm['coverage'])} |"
              f"{hv(lambda d: d['ssr_march']['coverage'])} 0 |",
              f"| SSR | false hits (march) | {f(rm['false_hits'])} |{hv(lambda d: d['ssr_march']['false_hits'])} 0 |",
              f"| SSR | colour MAE where both reflect (march) | {f(rm['colour_mae'])} |"
              f"{hv(lambda d: d['ssr_march']['colour_mae'])} - |",
              f"| SSR | reflected radiance MAE, march only | {f(rm['radiance_mae'])} |"
              f"{hv(lambda d: d['ssr_march']['radiance_mae'])} {f(rm['baseline_radiance_mae'])} |",
              f"| SSR | reflected radiance MAE, with the environment fallback | {f(r['radiance_mae'])} |"
              f"{hv(lambda d: d['ssr']['radiance_mae'])} {f(r['baseline_radiance_mae'])} |",
              f"| SSR | LDR-FLIP / HDR-FLIP | {f(r['flip']['ldr_flip'])} / {f(r['flip']['hdr_flip'])} |"
              f"{hv(lambda d: d['ssr']['flip']['ldr_flip'])} - |"]
    for k, v in demo["dof"].items():
        lines.append(f"| DoF {k} | PSNR, display [dB] | {f(v['psnr'], '.2f')} |"
                     f"{hv(lambda d, k=k: d['dof'][k]['psnr'], '.2f')} {f(v['baseline_psnr'], '.2f')} |")
        lines.append(f"| DoF {k} | LDR-FLIP | {f(v['flip']['ldr_flip'])} |"
                     f"{hv(lambda d, k=k: d['dof'][k]['flip']['ldr_flip'])} - |")
    if blender:
        b = blender["ao"]
        gap = " - |" if half else ""
        lines += [f"| blender-small SSAO vs Cycles AO | Pearson r | {f(b['r'])} |{gap} - |",
                  f"| blender-small SSAO vs Cycles AO | MAE | {f(b['mae'])} |{gap} {f(b['baseline_mae'])} |"]
        if "overscan" in blender:
            o = blender["overscan"]
            lines += [f"| blender-small SSAO vs Cycles AO, traced over the overscan | Pearson r | {f(o['r'])} |{gap} - |",
                      f"| blender-small SSAO vs Cycles AO, traced over the overscan | MAE | {f(o['mae'])} |{gap} "
                      f"{f(o['baseline_mae'])} |"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--device", default=None, help="OpenCL device selector")
    ap.add_argument("--size", default="640x360", help="demo frame size WxH")
    ap.add_argument("--blender", default=None, help="folder of the blender-small frame (gbuffer_64x48.exr, camera.json)")
    ap.add_argument("--cycles-exr", default=None,
                    help="with --blender: another Cycles render of that scene and camera (e.g. larger) to score SSAO on")
    ap.add_argument("--convergence", action="store_true", help="also measure the reference's own error vs spp")
    ap.add_argument("--images", default=None, help="write side-by-side pictures into this folder")
    ap.add_argument("--tag", default="clfx", help="name part of the pictures (e.g. before, after)")
    ap.add_argument("--json", default=None, help="also write the scores as JSON")
    ap.add_argument("--quality", default=None, choices=("low", "medium", "high"),
                    help="score a quality preset's settings instead of the defaults")
    ap.add_argument("--overscan", type=float, default=1.0,
                    help="trace the demo's screen-space passes over a frame this much wider per axis (e.g. 1.5) and "
                         "score its centre: what overscan gains")
    ap.add_argument("--no-half", action="store_true",
                    help="skip the column of the half-resolution options (SSAO, SSR, DoF gather)")
    ap.add_argument("--only", choices=("dof",), default=None,
                    help="score only this pass (dof: PSNR, FLIP and device time at f/1.8 and f/0.5)")
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.lower().split("x"))
    rt = Runtime.create(a.device)
    t0 = time.perf_counter()
    if a.only == "dof":
        res = {"full": score_dof(rt, w, h, Path(a.images) if a.images else None, a.tag, quality=a.quality)}
        if not a.no_half:
            res["half"] = score_dof(rt, w, h, None, a.tag, half=True, quality=a.quality)
        print(f"clfx quality (DoF only) on {rt.info.short()}, demo {w}x{h}, {a.quality or 'default'} settings")
        for col, v in res.items():
            for k, r in v.items():
                print(f"| DoF {k} {col} | PSNR {r['psnr']:.2f} dB (no DoF {r['baseline_psnr']:.2f}) | LDR-FLIP "
                      f"{r['flip']['ldr_flip']:.4f} | {r['device_ms']:.1f} ms |")
        if a.json:
            Path(a.json).write_text(json.dumps({"device": rt.info.short(), "dof": res}, indent=2))
        return 0
    demo = score_demo(rt, w, h, Path(a.images) if a.images else None, a.tag, quality=a.quality, overscan=a.overscan)
    half = None if a.no_half else score_demo(rt, w, h, None, a.tag, half=True, quality=a.quality,
                                             overscan=a.overscan)
    blender = None
    if a.blender:
        exr = Path(a.cycles_exr) if a.cycles_exr else None
        blender = score_blender(rt, Path(a.blender), exr, a.quality, overscan=False)
        over = score_blender(rt, Path(a.blender), exr, a.quality, overscan=True)
        if over != blender:  # the EXR has an overscan: scored traced over it as well
            blender["overscan"] = over["ao"]
    print(f"clfx quality on {rt.info.short()}, demo {w}x{h}"
          f"{f' traced over {a.overscan:g}x overscan' if a.overscan != 1.0 else ''}, {a.quality or 'default'} "
          f"settings, AO distance {AO_DISTANCE} m ({time.perf_counter() - t0:.1f} s)")
    print(table(demo, blender, half))
    conv = None
    if a.convergence:
        conv = convergence(rt, w // 2, h // 2)
        for mode, rows in conv.items():
            print(f"reference {mode} at {w // 2}x{h // 2}: " + ", ".join(
                f"{n} spp RMSE {r['rmse']:.4f} ({r['seconds']:.1f} s)" for n, r in rows.items()))
    if a.json:
        Path(a.json).write_text(json.dumps({"device": rt.info.short(), "demo": demo, "half_resolution": half,
                                            "blender": blender, "convergence": conv}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
