#!/usr/bin/env python3
"""Tile images into one labelled grid: python tools/contact_sheet.py sheet.png a.png b.png ... [--cols 3]

Each tile is labelled with its file name (OpenImageIO's render_text and its bundled font).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("output")
    ap.add_argument("images", nargs="+")
    ap.add_argument("--cols", type=int, default=3)
    a = ap.parse_args(argv)
    tiles = []
    for p in a.images:
        buf = oiio.ImageBuf(p)
        px = buf.get_pixels(oiio.FLOAT)
        if buf.has_error or px is None or px.size == 0:
            raise SystemExit(f"contact_sheet: cannot read {p}: {buf.geterror()}")
        if px.ndim == 2:
            px = px[..., None]
        rgba = np.ones(px.shape[:2] + (4,), np.float32)
        rgba[..., :3] = px[..., :3] if px.shape[2] >= 3 else px[..., :1]
        tiles.append((Path(p).stem, rgba))
    h = max(t.shape[0] for _, t in tiles)
    w = max(t.shape[1] for _, t in tiles)
    rows = -(-len(tiles) // a.cols)
    sheet = np.zeros((rows * h, a.cols * w, 4), np.float32)
    sheet[..., 3] = 1
    for k, (_, t) in enumerate(tiles):
        r, c = divmod(k, a.cols)
        sheet[r * h:r * h + t.shape[0], c * w:c * w + t.shape[1]] = t
    out = oiio.ImageBuf(oiio.ImageSpec(sheet.shape[1], sheet.shape[0], 4, oiio.FLOAT))
    out.set_pixels(oiio.ROI(), sheet)
    size = max(12, h // 16)
    for k, (name, _) in enumerate(tiles):
        r, c = divmod(k, a.cols)
        oiio.ImageBufAlgo.render_text(out, c * w + size // 2 + 1, r * h + size + 1, name, size, "", (0, 0, 0, 1))
        oiio.ImageBufAlgo.render_text(out, c * w + size // 2, r * h + size, name, size, "", (1, 1, 1, 1))
    if not out.write(a.output, oiio.UINT8):
        raise SystemExit(f"contact_sheet: cannot write {a.output}: {out.geterror()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
