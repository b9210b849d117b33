#!/usr/bin/env python3
"""Before/after crops of the README's showcase (``clfx demo --ssgi``, 1280x720) for docs/quality.md: where SSR,
SSGI and AO show their artefacts, at 3x, from an older clfx tree (``--before``, e.g. a ``git archive`` of an
earlier commit unpacked into a folder) and from this one. Each tree runs its own ``clfx demo`` in a subprocess
and writes the frame with its ``ssr``, ``ssgi`` and ``ssao`` buffers (``--aov``); each row of the sheet is one
window: the buffer before | after, the frame before | after.

Usage: ``python -m tools.showcase_crops --before DIR [-o docs/quality/showcase_crops.png]``
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from clfx.sheet import display_tile, write_contact_sheet

ROOT = Path(__file__).resolve().parents[1]
SIZE = (1280, 720)
#: (what the crop shows, buffer, x, y, width, height) on the 1280x720 showcase
WINDOWS = (
    ("SSR: the green wall's edge in the floor", "ssr", 830, 580, 200, 112),
    ("SSR: the blue sphere over its reflection", "ssr", 300, 540, 200, 112),
    ("SSGI: the red wall's crease", "ssgi", 100, 440, 200, 112),
    ("AO: contact shadow under the near sphere", "ssao", 260, 500, 200, 112),
)


def render(tree: Path, out: Path) -> dict[str, np.ndarray]:
    """The showcase by the clfx in ``tree``: the frame and its buffers, as float arrays."""
    cmd = [sys.executable, "-c", "import sys; from clfx.cli import main; sys.exit(main())", "demo", "--ssgi",
           "--size", f"{SIZE[0]}x{SIZE[1]}", "-o", str(out), "--aov", "ssr", "--aov", "ssgi", "--aov", "ssao"]
    env = dict(os.environ, PYTHONPATH=str(tree))
    subprocess.run(cmd, cwd=tree, env=env, check=True, stdout=subprocess.DEVNULL)
    images = {"output": oiio.ImageBuf(str(out)).get_pixels(oiio.FLOAT)}
    for name in ("ssr", "ssgi", "ssao"):
        images[name] = oiio.ImageBuf(str(out.with_suffix(f".{name}.exr"))).get_pixels(oiio.FLOAT)
    return images


def _crop(a: np.ndarray, x: int, y: int, w: int, h: int) -> np.ndarray:
    """The window at full size (buffers at half resolution scaled up by pixel repetition) and 3x."""
    if a.shape[1] != SIZE[0]:
        f = SIZE[0] // a.shape[1]
        a = np.repeat(np.repeat(a, f, 0), f, 1)
    return np.repeat(np.repeat(a[y:y + h, x:x + w], 3, 0), 3, 1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True, help="an older clfx tree (its root folder)")
    ap.add_argument("-o", "--output", default="docs/quality/showcase_crops.png")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        before = render(Path(a.before).resolve(), Path(tmp) / "before.png")
        after = render(ROOT, Path(tmp) / "after.png")
    tiles = []
    for label, buf, x, y, w, h in WINDOWS:
        kind = "ao" if buf == "ssao" else "output"
        tiles += [(f"{label}: {buf}, before", display_tile(kind, _crop(before[buf], x, y, w, h))),
                  (f"{buf}, after", display_tile(kind, _crop(after[buf], x, y, w, h))),
                  ("frame, before", display_tile("output", _crop(before["output"], x, y, w, h))),
                  ("frame, after", display_tile("output", _crop(after["output"], x, y, w, h)))]
    write_contact_sheet(Path(a.output), tiles, cols=4)
    print(a.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
