#!/usr/bin/env python3
"""Soak test: process N frames in one run and report how resident memory and open descriptors grow.

It renders one demo G-buffer, links it under N frame names (no N-fold disk use), and runs ``clfx process``'s
batch runner on them in this process (the default chain plus SSAO, bloom and an AOV file, PNG out). After each
frame it samples the resident set size (``/proc/self/statm``) and the number of open file descriptors. The
report gives the least-squares slope of RSS per frame over the frames after a warm-up (the first quarter: plan
binding, program builds, allocator pools), the first and last RSS, and the descriptor count after warm-up and
at the end.

A leak of one frame-sized array per frame shows as about ``W x H x 16`` bytes a frame (147 KiB at 128x72); the
default bound is a fifth of that, and descriptors must not grow at all.

Usage: ``python -m tools.soak [--frames 300] [--size 128x72] [--max-slope-kib F] [--json report.json]``
(exit 1 when the slope or the descriptors exceed their bounds; tests/test_soak.py runs a short one in CI).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def soak(frames: int = 300, size: tuple[int, int] = (128, 72), device: str | None = None, leak_kib: int = 0) -> dict:
    """The soak report; ``leak_kib`` keeps that much memory per frame on purpose (checks the measurement)."""
    from clfx.batch import BatchRunner
    from clfx.job import Job
    from clfx.camera import Camera
    from clfx.device import Runtime
    from clfx.graph import RenderGraph
    from clfx.io import ReadRequest, write_image
    from clfx.passes.demo_scene import DemoScenePass
    from clfx.settings import GraphicsSettings

    w, h = size
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        g = RenderGraph()
        g.add_pass(DemoScenePass())
        for o in ("scene_color", "depth", "normals"):
            g.add_output(o)
        gb = g.compile(Runtime.create(device), w, h).execute()
        px = np.concatenate([gb["scene_color"], gb["depth"][..., None], gb["normals"][..., :3]], axis=-1)
        src = tmp / "frame.exr"
        write_image(src, px, "float", channel_names=("R", "G", "B", "A", "Z", "normals.X", "normals.Y", "normals.Z"))
        (tmp / "in").mkdir()
        (tmp / "out").mkdir()
        for f in range(1, frames + 1):
            os.symlink(src, tmp / "in" / f"f.{f:05d}.exr")
        s = GraphicsSettings()
        s.ssao_enabled = s.bloom_enabled = True
        job = Job(inputs=[str(tmp / "in" / "f.%05d.exr")], output=str(tmp / "out" / "o.%05d.png"),
                  frames=list(range(1, frames + 1)), settings=s, bits=8, aovs=("ssao",), devices=(device,),
                  read_request=ReadRequest(require=("color", "depth", "normals")))
        job.camera_builder = lambda cw, ch: Camera.from_fov(cw, ch, 50.0)
        samples: list[tuple[int, int, int]] = []  # (frames done, rss, fds)
        kept: list[np.ndarray] = []

        def on_result(r) -> None:
            if r.status != "ok":
                raise RuntimeError(f"frame {r.frame} {r.status}: {r.error}")
            if leak_kib:
                kept.append(np.ones(leak_kib * 256, np.float32))  # touched, so resident
            samples.append((len(samples) + 1, rss_bytes(), open_fds()))

        t0 = time.perf_counter()
        BatchRunner(job, on_result).run()
        seconds = time.perf_counter() - t0
    n = np.array([s[0] for s in samples], np.float64)
    rss = np.array([s[1] for s in samples], np.float64)
    warm = max(len(samples) // 4, 1)
    x, y = n[warm:], rss[warm:]
    slope = float(np.polyfit(x, y, 1)[0]) if len(x) >= 2 else 0.0
    return {"frames": frames, "size": f"{w}x{h}", "seconds": seconds, "warmup_frames": warm,
            "rss_slope_kib_per_frame": slope / 1024.0, "rss_first_mib": rss[0] / 2**20,
            "rss_after_warmup_mib": rss[warm] / 2**20 if len(rss) > warm else rss[-1] / 2**20,
            "rss_last_mib": rss[-1] / 2**20, "fds_after_warmup": samples[warm][2] if len(samples) > warm else
            samples[-1][2], "fds_last": samples[-1][2], "frame_bytes": w * h * 16}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--size", default="128x72")
    ap.add_argument("--device", default=None)
    ap.add_argument("--max-slope-kib", type=float, default=None,
                    help="bound on the RSS slope per frame (default: a fifth of a float RGBA frame)")
    ap.add_argument("--json", help="also write the report as JSON")
    ap.add_argument("--leak-kib", type=int, default=0, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    w, h = (int(v) for v in a.size.split("x"))
    rep = soak(a.frames, (w, h), a.device, a.leak_kib)
    bound = a.max_slope_kib if a.max_slope_kib is not None else rep["frame_bytes"] / 5 / 1024
    rep["bound_kib_per_frame"] = bound
    print(f"{rep['frames']} frames {rep['size']} in {rep['seconds']:.1f} s: RSS {rep['rss_first_mib']:.1f} -> "
          f"{rep['rss_after_warmup_mib']:.1f} (after {rep['warmup_frames']} frames) -> {rep['rss_last_mib']:.1f} MiB; "
          f"slope {rep['rss_slope_kib_per_frame']:+.2f} KiB/frame (bound {bound:.1f}); open descriptors "
          f"{rep['fds_after_warmup']} -> {rep['fds_last']}")
    if a.json:
        Path(a.json).write_text(json.dumps(rep, indent=1))
    ok = rep["rss_slope_kib_per_frame"] <= bound and rep["fds_last"] <= rep["fds_after_warmup"]
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
