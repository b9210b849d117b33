"""Bit-identity check of a refactor: run a fixed set of ``clfx`` commands and print a hash of every output's
pixels (and of its metadata, without the volatile keys), so two checkouts can be compared line by line.

    python -m tools.identity --work /tmp/id-before > before.txt   # on the old commit
    python -m tools.identity --work /tmp/id-after > after.txt     # on the new one
    diff before.txt after.txt

The commands cover the demo (three quality presets, AOVs, EXR), a five-frame EXR sequence (default chain,
SSAO + bloom with a camera, scene-linear EXR, AOV layers, a TOML config with [io] and [cluster] keys and
CLFX_* variables), the Blender multipart file of the shared test data with its camera, a ray-traced
reference, and the text of ``clfx graph``, ``clfx settings --toml`` and ``clfx config --dump``.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

VOLATILE = {"clfx:device", "DateTime", "Software", "clfx:kernels", "clfx:frame", "clfx:run", "clfx:host"}


def _clfx(work: Path, *args, env=None) -> str:
    e = dict(os.environ, **(env or {}))
    r = subprocess.run([sys.executable, "-m", "clfx.cli", *map(str, args)], capture_output=True, text=True,
                       cwd=work, env=e)
    return f"exit {r.returncode}\n{r.stdout}"


def _digest(path: Path) -> str:
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    lines = []
    sub = 0
    while inp.seek_subimage(sub, 0):
        spec = inp.spec()
        px = np.ascontiguousarray(inp.read_image(0, 0, 0, spec.nchannels, "float"))
        meta = {a.name: str(a.value) for a in spec.extra_attribs if a.name not in VOLATILE}
        lines.append(f"{sub} {spec.width}x{spec.height} {','.join(spec.channelnames)} "
                     f"px={hashlib.sha256(px.tobytes()).hexdigest()[:16]} "
                     f"meta={hashlib.sha256(json.dumps(meta, sort_keys=True).encode()).hexdigest()[:16]}")
        sub += 1
    inp.close()
    return "; ".join(lines)


def _sequence(work: Path) -> Path:
    from clfx.device import Runtime
    from clfx.graph import RenderGraph
    from clfx.io import write_image
    from clfx.passes.demo_scene import DemoScenePass

    g = RenderGraph()
    g.add_pass(DemoScenePass())
    for n in ("scene_color", "depth", "normals"):
        g.add_output(n)
    gb = g.compile(Runtime.create("cpu"), 96, 54).execute()
    src = work / "in"
    src.mkdir(parents=True)
    for f in range(1, 6):
        c = gb["scene_color"].copy()
        c[..., :3] *= 1.0 + 0.01 * f
        d = np.where(gb["depth"] >= 1e9, 1e10, gb["depth"])
        px = np.concatenate([c, d[..., None], gb["normals"][..., :3]], axis=-1)
        write_image(src / f"shot.{f:04d}.exr", px, "float",
                    channel_names=("R", "G", "B", "A", "Z", "normals.X", "normals.Y", "normals.Z"))
    return src


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", required=True, help="an empty (or new) folder for the outputs")
    beside = Path(__file__).resolve().parents[1].parent / "shared"  # where the tests find it too
    ap.add_argument("--shared", default=os.environ.get("CLFX_SHARED_DATA", str(beside)))
    args = ap.parse_args(argv)
    work = Path(args.work).resolve()
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    _sequence(work)
    blender = Path(args.shared) / "data/blender-small"
    (work / "cfg.toml").write_text('[graphics]\nbloom_enabled = true\n[graphics.color_grading]\nexposure = 0.5\n'
                                   '[io]\nhash_style = "nuke"\nfov = 45.0\n[cluster]\nretries = 1\n')
    seq = ["in/shot.%04d.exr", "--frames", "1-5"]
    runs = [
        ("demo", ["demo", "-o", "demo.png", "--size", "160x90"]),
        ("demo-high", ["demo", "-o", "demo_high.exr", "--size", "160x90", "--quality", "high", "--aov", "ssao"]),
        ("demo-low", ["demo", "-o", "demo_low.tif", "--size", "160x90", "--quality", "low", "--bits", "16"]),
        ("seq", ["process", *seq, "-o", "seq/a.%04d.png"]),
        ("seq-ssao", ["process", *seq, "-o", "seq/b.%04d.png", "--ssao", "--bloom", "--fov", "50",
                      "--ssao-radius", "0.8", "--set", "color_grading.exposure=-0.25"]),
        ("seq-linear", ["process", *seq, "-o", "seq/c.%04d.exr", "--linear", "--ssao", "--fov", "50"]),
        ("seq-aov", ["process", *seq, "-o", "seq/d.%04d.exr", "--ssao", "--fov", "40", "--aov", "ssao,bloom",
                     "--bloom"]),
        ("seq-config", ["process", *seq, "-o", "seq/e.%04d.png", "--config", "cfg.toml", "--ssao"]),
        ("seq-env", ["process", *seq, "-o", "seq/f.%04d.png", "--ssao"],
         {"CLFX_IO_FOV": "55", "CLFX_SSAO_INTENSITY": "2.0"}),
        ("blender", ["process", str(blender / "gbuffer_64x48.exr"), "--preset", "blender", "--camera",
                     str(blender / "camera.json"), "--quality", "high", "-o", "bl/b.png"]),
        ("blender-ocio", ["process", str(blender / "gbuffer_64x48.exr"), "--preset", "blender", "--camera",
                          str(blender / "camera.json"), "--display", "sRGB - Display", "--view",
                          "ACES 2.0 - SDR 100 nits (Rec.709)", "-o", "bl/o.png"]),
        ("reference", ["reference", "ao", "-o", "ref.exr", "--size", "64x36", "--spp", "16"]),
    ]
    for run in runs:
        name, cmd = run[0], run[1]
        text = _clfx(work, *cmd, env=run[2] if len(run) > 2 else None)
        print(f"## {name}: {text.splitlines()[0]}")
    for sub in ("graph", "settings --toml", "config --dump"):
        text = _clfx(work, *sub.split(), "--quality", "medium")
        print(f"## {sub}: {hashlib.sha256(text.encode()).hexdigest()[:16]}")
    for p in sorted(work.rglob("*")):
        if p.is_file() and p.suffix in (".png", ".exr", ".tif") and not p.parent.name == "in":
            print(f"{p.relative_to(work)} {_digest(p)}")


if __name__ == "__main__":
    main()
