#!/usr/bin/env python3
"""Temporal accumulation against the converged reference, on a moving shot of the demo scene.

The shot: ``--frames`` frames of ``--size`` whose camera dollies forward 5 cm and pans 3 cm a frame (the test
shot of tools/make_demo_sequence.py with ``--pan 0.03``), cut to another view at ``--cut``. Per frame, the
ray-traced reference (AO at 1 m; GI's indirect light albedo x E) at ``--spp`` samples, and these runs of the
chain (SSAO, SSGI at their defaults otherwise):

* ``single``: each frame alone (temporal off: the same noise every frame, as before);
* ``single 2x``, ``single 4x``: each frame alone at two and four times the samples (``ssao_slices`` and
  ``ssgi_ray_count`` x2, x4);
* ``temporal``: ``temporal.enabled`` at the default samples, the shot in order through one FrameSequence;
* ``temporal 1/4``: the same with ``temporal.split = 4``: each frame spends a quarter of the slices and rays
  (the speed lever: compare its time and scores with ``single``, full samples without accumulation).

Scores (surface pixels; SSGI without the emitter), each the mean over the shot's frames and the mean over its
last frames (``--settled``: those with a full history; the frames right after the cut build theirs):

* ``mae``: mean |out - reference| (AO visibility; GI indirect RGB);
* ``noise``: mean |out - the estimator's own converged result| (the same settings averaged over ``--seeds``
  noise seeds at 4x samples): the part of the error that more samples remove - the screen-space method's own
  bias is common to all three and stays;
* ``flicker``: mean |out_t - out_(t-1)| over pixels where the reference changes by less than ``--still``
  between the two frames (not across the cut).

A fourth row scores that converged estimator itself: its flicker is what the surfaces' own change (the view
moves) leaves when there is no noise at all.

``--locked-off`` holds the first frame's camera for the whole shot: then the noise column is the noise alone
(the view does not change, so the average over frames converges to the estimator's own converged result) and
the flicker is what the turning noise leaves (a still camera with the old fixed noise does not flicker at all).

Device time: each pass's mean over the shot (OpenCL profiling), for each run. ``--json`` writes everything.
Run from the repository root: ``python -m tools.temporal_quality [--device 1:0] [--json t.json]``.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from clfx.camera import Camera
from clfx.device import Runtime
from clfx.passes.reference import ReferencePass
from clfx.pipeline import FrameProcessor
from clfx.settings import GraphicsSettings
from tools.make_demo_sequence import shot_camera
from tools.quality import AO_DISTANCE, _run, _up



#: temporal.* values the runs take (--window, --weights)
TEMPORAL: dict = {}


def settings(temporal: bool = False, samples: int = 1, seed: int = 0, split: int = 1) -> GraphicsSettings:
    s = GraphicsSettings()
    for k, v in TEMPORAL.items():
        setattr(s.temporal, k, v)
    s.ssao_enabled = s.ssgi_enabled = True
    s.ssao_radius = AO_DISTANCE
    s.ssao_slices *= samples
    s.ssgi_ray_count *= samples
    s.noise_seed = seed
    s.temporal.enabled = temporal
    s.temporal.split = split
    s.color_grading.dither = False
    return s


def reference(rt: Runtime, mode: str, cam: Camera, spp: int) -> np.ndarray:
    passes = [ReferencePass(mode, camera=cam, spp=spp, ao_distance=AO_DISTANCE)]
    return _run(rt, passes, ["reference"], cam.width, cam.height)["reference"]


def run_shot(rt: Runtime, s: GraphicsSettings, cams: list[Camera], cut: int | None):
    """Each frame's (AO, GI indirect, albedo, ids) and the per-pass device times, the shot run in order."""
    proc = FrameProcessor(rt, s, dither_bits=0)
    seq = proc.sequence(cuts=(cut,) if cut else ())
    out, times = [], []
    for f, cam in enumerate(cams, start=1):
        r = seq.demo(cam.width, cam.height, f, camera=cam, capture=("ssao", "ssgi", "albedo", "object_id"))
        c = r.intermediates
        w, h = cam.width, cam.height
        alb = c["albedo"][..., :3]
        out.append((_up(c["ssao"].astype(np.float32), w, h),
                    s.ssgi_intensity * _up(c["ssgi"], w, h)[..., :3] * alb, alb, c["object_id"]))
        times.append(r.pass_times_ms)
    mean_t = {k: float(np.mean([t.get(k, 0.0) for t in times[1:] or times])) for k in times[0]}
    return out, mean_t


def scores(runs, refs, converged, cut: int | None, still: float, settled: list[int]) -> dict:
    res = {}
    for name, frames in runs.items():
        per = {"ao": {"mae": [], "noise": [], "flicker": []}, "gi": {"mae": [], "noise": [], "flicker": []}}
        for k, (ao, gi, alb, ids) in enumerate(frames):
            surf = ids > 0
            gsurf = surf & (ids != 13)
            ao_ref, gi_ref = refs[k]
            per["ao"]["mae"].append(float(np.abs(ao - ao_ref)[surf].mean()))
            per["gi"]["mae"].append(float(np.abs(gi - gi_ref)[gsurf].mean()))
            per["ao"]["noise"].append(float(np.abs(ao - converged[k][0])[surf].mean()))
            per["gi"]["noise"].append(float(np.abs(gi - converged[k][1])[gsurf].mean()))
            if k == 0 or (cut and k + 1 == cut):
                per["ao"]["flicker"].append(np.nan)
                per["gi"]["flicker"].append(np.nan)
                continue
            pao, pgi, _, pids = frames[k - 1]
            both = surf & (pids > 0)
            m = both & (np.abs(ao_ref - refs[k - 1][0]) < still)
            per["ao"]["flicker"].append(float(np.abs(ao - pao)[m].mean()) if m.any() else np.nan)
            gboth = both & (ids != 13) & (pids != 13)
            gm = gboth & (np.abs(gi_ref - refs[k - 1][1]).max(axis=-1) < still)
            per["gi"]["flicker"].append(float(np.abs(gi - pgi).max(axis=-1)[gm].mean()) if gm.any() else np.nan)
        res[name] = {eff: {metric: {"all": float(np.nanmean(v)), "settled": float(np.nanmean([v[i] for i in settled])),
                                    "per_frame": v}
                           for metric, v in d.items()} for eff, d in per.items()}
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", default="320x180")
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--cut", type=int, default=17, help="the frame that cuts to another view (0: none)")
    ap.add_argument("--spp", type=int, default=1024, help="reference samples per pixel")
    ap.add_argument("--seeds", type=int, default=16, help="noise seeds of the converged estimator")
    ap.add_argument("--converged-samples", type=int, default=4, help="its samples (times the defaults)")
    ap.add_argument("--still", type=float, default=0.001, help="the flicker mask's largest reference change")
    ap.add_argument("--device", default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--cache", default=None, help="keep the references in this .npz (reused when it matches)")
    ap.add_argument("--runs", default="single,single 2x,single 4x,temporal,temporal 1/4",
                    help="which runs (comma-separated)")
    ap.add_argument("--window", type=int, default=None, help="temporal.frames of the temporal run")
    ap.add_argument("--locked-off", action="store_true", help="a still camera (the first frame's) for every frame: "
                    "the noise alone, no view change")
    ap.add_argument("--weights", default=None, help="temporal.weights of the temporal run")
    ap.add_argument("--clip", type=float, default=None, help="temporal.clip (variance clipping) of the temporal runs")
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.lower().split("x"))
    rt = Runtime.create(a.device)
    if a.window:
        TEMPORAL["frames"] = a.window
    if a.weights:
        TEMPORAL["weights"] = a.weights
    if a.clip is not None:
        TEMPORAL["clip"] = a.clip
    cut = a.cut or None
    if a.locked_off:
        cut = None
    cams = [shot_camera(1 if a.locked_off else f, w, h, pan=0.03, cut_frame=cut) for f in range(1, a.frames + 1)]
    t0 = time.perf_counter()
    refs = []
    key = f"{w}x{h}-{a.frames}-{cut}-{a.spp}-{a.locked_off}"
    if a.cache and Path(a.cache).exists() and str(np.load(a.cache)["key"]) == key:
        z = np.load(a.cache)
        refs = [[z["ao"][k], z["e"][k]] for k in range(a.frames)]
    else:
        for k, cam in enumerate(cams):
            if a.locked_off and k:  # the same view: the same reference
                refs.append([refs[0][0], refs[0][1]])
                continue
            ao = reference(rt, "ao", cam, a.spp)[..., 0]
            e = reference(rt, "gi", cam, a.spp)[..., :3]
            refs.append([ao, e])
        if a.cache:
            np.savez(a.cache, key=key, ao=np.stack([r[0] for r in refs]), e=np.stack([r[1] for r in refs]))
    print(f"references: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    runs, times = {}, {}
    chosen = a.runs.split(",")
    for name, s in (("single", settings()), ("single 2x", settings(samples=2)), ("single 4x", settings(samples=4)),
                    ("temporal", settings(True)), ("temporal 1/4", settings(True, split=4))):
        if name in chosen or name == "single":
            runs[name], times[name] = run_shot(rt, s, cams, cut)
    for k, (_, _, alb, _) in enumerate(runs["single"]):
        refs[k][1] = refs[k][1] * alb
    conv = None
    for seed in range(a.seeds):
        frames, _ = run_shot(rt, settings(samples=a.converged_samples, seed=seed + 1), cams, cut)
        if conv is None:
            conv = [[ao.astype(np.float64), gi.astype(np.float64)] for ao, gi, _, _ in frames]
        else:
            for c, (ao, gi, _, _) in zip(conv, frames):
                c[0] += ao
                c[1] += gi
    conv = [[c[0] / a.seeds, c[1] / a.seeds] for c in conv]
    runs["converged"] = [(c[0], c[1], f[2], f[3]) for c, f in zip(conv, runs["single"])]
    window = settings().temporal.frames
    settled = [k for k in range(a.frames) if k >= window and (not cut or not (cut - 1 <= k < cut - 1 + window))]
    res = {"device": rt.info.short(), "size": [w, h], "frames": a.frames, "cut": cut, "spp": a.spp,
           "locked_off": a.locked_off,
           "seeds": a.seeds, "settled_frames": [k + 1 for k in settled],
           "scores": scores(runs, refs, conv, cut, a.still, settled), "device_ms": times}
    print(table(res))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=1)
    return 0


def table(res: dict) -> str:
    lines = [f"{res['device']}, {res['size'][0]}x{res['size'][1]}, {res['frames']} frames (cut at {res['cut']}), "
             f"reference {res['spp']} spp; all frames / settled frames",
             "", "| run | AO MAE | AO noise | AO flicker | GI MAE | GI noise | GI flicker |", "|---|---|---|---|---|---|---|"]
    for name, d in res["scores"].items():
        if name == "converged":
            name = f"converged ({res['seeds']} seeds)"
        cells = [f"{d[e][m]['all']:.4f} / {d[e][m]['settled']:.4f}" for e in ("ao", "gi")
                 for m in ("mae", "noise", "flicker")]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    last = list(res["device_ms"].values())[-1]
    passes = [p for p in last if p.startswith(("Ssao", "Ssgi"))]
    lines += ["", "| run | " + " | ".join(passes) + " | sum | chain |", "|---|" + "---|" * (len(passes) + 2)]
    for name, t in res["device_ms"].items():  # (the converged estimator is not timed)
        lines.append(f"| {name} | " + " | ".join(f"{t.get(p, 0.0):.1f}" for p in passes) +
                     f" | {sum(t.get(p, 0.0) for p in passes):.1f} | {sum(t.values()):.1f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
