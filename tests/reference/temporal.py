"""NumPy reference of temporal accumulation (temporal.cl; written from its header and clfx/temporal.py), float64.

A frame's raw result is averaged with the raw results of its history - each earlier frame's (raw, depth,
normals, world_to_view, cam) - reprojected into the frame and rejected where the earlier frame saw another
surface. The rings hold half floats: the earlier frames' depth, normals and raw values are rounded to float16
here as the device stores them.
"""
from __future__ import annotations

import numpy as np

from tests.reference.screen_space import guide_pixels, is_sky, project, unit_normals, view_pos


def _half(a):
    with np.errstate(over="ignore"):  # the sky's depth: infinite in half, as on the device
        return np.asarray(a, np.float64).astype(np.float16).astype(np.float64)


def temporal_accumulate(raw, depth, normals, cam, w2v, history, depth_tol, cos_tol, background=1e9, weights=False):
    """``raw`` (oh, ow) or (oh, ow, C) of the frame with G-buffer ``depth``/``normals`` (H, W), pinhole ``cam``
    (fx, fy, cx, cy) and ``w2v`` (4x4 world to view, None = identity); ``history`` newest first: (raw, depth,
    normals, w2v, cam) of each earlier frame. Returns the accumulated raw (float64), and with ``weights`` the
    number of frames each pixel averaged too."""
    raw = np.asarray(raw, np.float64)
    flat = raw.ndim == 2
    r = raw[..., None] if flat else raw
    oh, ow = r.shape[:2]
    h, w = depth.shape
    _, _, px, py, gx, gy = guide_pixels(ow, oh, w, h)
    d = np.asarray(depth, np.float64)[gy, gx]
    n = unit_normals(normals)[gy, gx]
    surf = ~is_sky(d, background) & (np.sum(n * n, axis=-1) > 0)
    p = view_pos(px, py, np.where(surf, d, 1.0), cam)
    v2w = np.linalg.inv(w2v) if w2v is not None else np.eye(4)
    acc = r.copy()
    wsum = np.ones((oh, ow))
    for raw_s, depth_s, normals_s, w2v_s, cam_s in history:
        m4 = (np.asarray(w2v_s, np.float64) if w2v_s is not None else np.eye(4)) @ v2w
        rot, t = m4[:3, :3], m4[:3, 3]
        q = p @ rot.T + t
        m = n @ rot.T
        with np.errstate(divide="ignore", invalid="ignore"):
            u, v = project(q, cam_s)
        front = q[..., 2] < -1e-6
        tx = np.floor(np.where(front, u, -1) * ow / w).astype(np.int64)
        ty = np.floor(np.where(front, v, -1) * oh / h).astype(np.int64)
        inside = front & (tx >= 0) & (ty >= 0) & (tx < ow) & (ty < oh)
        txc, tyc = np.clip(tx, 0, ow - 1), np.clip(ty, 0, oh - 1)
        tpx, tpy = (txc + 0.5) * w / ow, (tyc + 0.5) * h / oh
        gxs = np.clip(np.floor(tpx).astype(int), 0, w - 1)
        gys = np.clip(np.floor(tpy).astype(int), 0, h - 1)
        ds = np.asarray(depth_s, np.float64)
        ds = _half(np.where(np.isfinite(ds), ds, 0.0))[gys, gxs]
        ns = _half(unit_normals(normals_s))[gys, gxs]
        pt = view_pos(tpx, tpy, ds, cam_s)
        with np.errstate(invalid="ignore"):  # (sky: infinite depth, rejected below)
            plane = np.abs(np.sum((pt - q) * m, axis=-1))
        ok = inside & surf & ~is_sky(ds, background) & (plane <= depth_tol * -q[..., 2]) & \
            (np.sum(ns * m, axis=-1) >= cos_tol)
        rs = _half(raw_s)
        rs = rs[..., None] if rs.ndim == 2 else rs
        acc += np.where(ok[..., None], rs[tyc, txc], 0.0)
        wsum += ok
    out = acc / wsum[..., None]
    out = out[..., 0] if flat else out
    return (out, wsum) if weights else out
