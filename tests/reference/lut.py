"""Baked colour transforms (clfx.color.LutBake) in NumPy (float64), written independently of clfx.color:
tetrahedral interpolation as the walk from the cell's low corner to its high corner along the axes in
order of decreasing fraction (the form of Kasson et al., "Performing color space conversions with
three-dimensional linear interpolation", 1995)."""
from __future__ import annotations

import numpy as np


def shaper(rgb, matrix, offset, log2_range=None):
    """``matrix @ rgb + offset``, then (log2 shaper) ``(log2(max(x, 0) + 2^lo) - lo) / (hi - lo)``; clamped to [0, 1]."""
    x = np.einsum("ij,...j->...i", np.asarray(matrix, np.float64), np.asarray(rgb, np.float64)) + offset
    if log2_range is not None:
        lo, hi = log2_range
        x = (np.log2(np.maximum(x, 0.0) + 2.0**lo) - lo) / (hi - lo)
    return np.clip(x, 0.0, 1.0)


def lut1d(table, s):
    """Per-channel linear interpolation of an (n, 3) table over [0, 1]."""
    n = len(table)
    out = np.empty_like(s)
    grid = np.linspace(0.0, 1.0, n)
    for c in range(3):
        out[..., c] = np.interp(s[..., c], grid, table[:, c])
    return out


def tetrahedral(lut, s):
    """(n, n, n, 3) lattice indexed [b, g, r] at coordinates ``s`` (..., 3) in [0, 1]."""
    n = lut.shape[0]
    flat = s.reshape(-1, 3)
    out = np.empty_like(flat)
    for k, p in enumerate(flat):
        u = np.clip(p, 0.0, 1.0) * (n - 1)
        base = np.minimum(np.floor(u).astype(int), n - 2)
        f = u - base
        order = np.argsort(-f, kind="stable")
        corner = base.copy()
        acc = (1.0 - f[order[0]]) * lut[corner[2], corner[1], corner[0]]
        for j, axis in enumerate(order):
            corner[axis] += 1
            w = f[axis] - (f[order[j + 1]] if j < 2 else 0.0)
            acc = acc + w * lut[corner[2], corner[1], corner[0]]
        out[k] = acc
    return out.reshape(s.shape)


def apply(bake, rgb):
    """The whole bake: shaper, optional 1D table, optional 3D lattice."""
    log2_range = (bake.lo, bake.hi) if bake.shaper == 1 else None
    s = shaper(rgb, bake.matrix, bake.offset, log2_range)
    if bake.lut1d is not None:
        s = lut1d(np.asarray(bake.lut1d, np.float64), s)
    if bake.lut3d is not None:
        s = tetrahedral(np.asarray(bake.lut3d, np.float64), s)
    return s
