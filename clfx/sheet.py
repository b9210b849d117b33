"""Contact sheets: a labelled grid of images (the inputs, intermediates and output of a frame)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from clfx.errors import InputError
from clfx.io import check_output_path, resize_bilinear, write_image


def _srgb(c: np.ndarray) -> np.ndarray:
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def display_tile(name: str, a: np.ndarray) -> np.ndarray:
    """A viewable RGBA version of a G-buffer or intermediate: HDR colour Reinhard + sRGB, depth as grey
    (near bright, log-scaled), normals as 0.5 n + 0.5, CoC far red / near blue, scalars as grey."""
    a = np.asarray(a, np.float32)
    if a.ndim == 2:
        a = a[..., None]
    h, w = a.shape[:2]
    out = np.ones((h, w, 4), np.float32)
    if name == "depth":
        d = a[..., 0]
        ok = np.isfinite(d) & (d > 0) & (d < 1e9)
        if ok.any():
            ld = np.log(np.where(ok, d, 1.0))
            lo, hi = ld[ok].min(), ld[ok].max()
            g = np.where(ok, 1.0 - (ld - lo) / max(hi - lo, 1e-6), 0.0)
        else:
            g = np.zeros((h, w))
        out[..., :3] = g[..., None]
    elif name == "normals":
        out[..., :3] = np.where(np.any(a[..., :3] != 0, axis=-1, keepdims=True), 0.5 * a[..., :3] + 0.5, 0.0)
    elif name == "coc":
        m = max(float(np.abs(a[..., 0]).max()), 1e-6)
        out[..., 0] = np.clip(a[..., 0] / m, 0, 1)
        out[..., 1] = 0
        out[..., 2] = np.clip(-a[..., 0] / m, 0, 1)
    elif name == "output":
        out[..., :3] = a[..., :3] if a.shape[2] >= 3 else a[..., :1]
    elif a.shape[2] == 1:
        v = a[..., 0]
        out[..., :3] = np.clip(v if v.max() <= 1.0 else v / max(v.max(), 1e-6), 0, 1)[..., None]
    else:
        c = np.maximum(a[..., :3], 0)
        out[..., :3] = _srgb(c / (1 + c))
    return out


def contact_sheet_tiles(inputs: dict[str, np.ndarray], intermediates: dict[str, np.ndarray],
                        output: np.ndarray) -> list[tuple[str, np.ndarray]]:
    tiles = [(k, display_tile(k, v)) for k, v in inputs.items()]
    tiles += [(k, display_tile(k, v)) for k, v in intermediates.items()]
    tiles.append(("output", display_tile("output", output)))
    return tiles


def write_contact_sheet(path: str | Path, tiles: list[tuple[str, np.ndarray]], cols: int = 4) -> Path:
    """Tile (label, RGBA) images (smaller ones resampled to the largest) into ``path`` with labels."""
    if not tiles:
        raise InputError("a contact sheet needs at least one image")
    bits = check_output_path(path, create_folder=True)  # its folder is created when it is written
    h = max(t.shape[0] for _, t in tiles)
    w = max(t.shape[1] for _, t in tiles)
    cols = min(cols, len(tiles))
    rows = -(-len(tiles) // cols)
    sheet = np.zeros((rows * h, cols * w, 4), np.float32)
    sheet[..., 3] = 1
    for k, (_, t) in enumerate(tiles):
        if t.shape[:2] != (h, w):
            t = resize_bilinear(t, w, h)
        r, c = divmod(k, cols)
        sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = t
    buf = oiio.ImageBuf(oiio.ImageSpec(sheet.shape[1], sheet.shape[0], 4, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(), sheet)
    size = max(10, h // 14)
    for k, (label, _) in enumerate(tiles):
        r, c = divmod(k, cols)
        oiio.ImageBufAlgo.render_text(buf, c * w + size // 2 + 1, r * h + size + 1, label, size, "", (0, 0, 0, 1))
        oiio.ImageBufAlgo.render_text(buf, c * w + size // 2, r * h + size, label, size, "", (1, 1, 1, 1))
    px = np.asarray(buf.get_pixels(oiio.FLOAT), np.float32).reshape(sheet.shape)
    return write_image(path, px, bits)
