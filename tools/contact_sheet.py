#!/usr/bin/env python3
"""Tile images into one labelled grid: python tools/contact_sheet.py sheet.png a.png b.png ... [--cols 3]

Each tile is labelled with its file name (clfx.sheet.write_contact_sheet: OpenImageIO's render_text).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from clfx.sheet import write_contact_sheet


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
    write_contact_sheet(a.output, tiles, cols=a.cols)
    return 0


if __name__ == "__main__":
    sys.exit(main())
