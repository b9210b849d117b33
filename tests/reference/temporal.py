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


def _frame(raw, depth, normals, background):
    """The frame's raw result as (oh, ow, C), whether it was 2-D, the full-res size, each raw pixel's full-res
    position, depth and unit normal, and whether it is a surface."""
    raw = np.asarray(raw, np.float64)
    flat = raw.ndim == 2
    r = raw[..., None] if flat else raw
    oh, ow = r.shape[:2]
    h, w = depth.shape
    _, _, px, py, gx, gy = guide_pixels(ow, oh, w, h)
    d = np.asarray(depth, np.float64)[gy, gx]
    n = unit_normals(normals)[gy, gx]
    surf = ~is_sky(d, background) & (np.sum(n * n, axis=-1) > 0)
    return r, flat, (w, h), px, py, d, n, surf


def temporal_accumulate(raw, depth, normals, cam, w2v, history, depth_tol, cos_tol, background=1e9, weights=False,
                        taper=None):
    """``raw`` (oh, ow) or (oh, ow, C) of the frame with G-buffer ``depth``/``normals`` (H, W), pinhole ``cam``
    (fx, fy, cx, cy) and ``w2v`` (4x4 world to view, None = identity); ``history`` newest first: (raw, depth,
    normals, w2v, cam) of each earlier frame; ``taper``: each earlier frame's weight (default 1). Returns the
    accumulated raw (float64), and with ``weights`` the number of earlier frames each pixel took too."""
    r, flat, (w, h), px, py, d, n, surf = _frame(raw, depth, normals, background)
    oh, ow = r.shape[:2]
    p = view_pos(px, py, np.where(surf, d, 1.0), cam)
    v2w = np.linalg.inv(w2v) if w2v is not None else np.eye(4)
    acc = r.copy()
    wsum = np.ones((oh, ow))
    count = np.ones((oh, ow))
    for k, (raw_s, depth_s, normals_s, w2v_s, cam_s) in enumerate(history):
        wk = 1.0 if taper is None else taper[k]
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
        acc += np.where(ok[..., None], wk * rs[tyc, txc], 0.0)
        wsum += wk * ok
        count += ok
    out = acc / wsum[..., None]
    out = out[..., 0] if flat else out
    return (out, count) if weights else out


def temporal_accumulate_motion(raw, depth, normals, motion, history, depth_tol, cos_tol, background=1e9, taper=None):
    """The motion-vector mode: ``motion`` (H, W, 2) of this frame (pixels from the previous frame's position, y
    down); ``history`` newest first: (raw, depth, normals, motion) of each earlier frame. The pixel is followed
    back along the motion vectors, each step tested against the step before; the first failed step ends it.
    ``taper``: each earlier frame's weight (default 1)."""
    r, flat, (w, h), px, py, d, n, alive = _frame(raw, depth, normals, background)
    oh, ow = r.shape[:2]
    acc, wsum = r.copy(), np.ones((oh, ow))
    cx, cy, cd, cn = px, py, d, n
    gx = np.clip(np.floor(px).astype(int), 0, w - 1)
    gy = np.clip(np.floor(py).astype(int), 0, h - 1)
    mv = np.asarray(motion, np.float64)[gy, gx]
    for k, (raw_s, depth_s, normals_s, motion_s) in enumerate(history):
        wk = 1.0 if taper is None else taper[k]
        ux, uy = cx - mv[..., 0], cy - mv[..., 1]
        tx, ty = np.floor(ux * ow / w).astype(np.int64), np.floor(uy * oh / h).astype(np.int64)
        alive &= (tx >= 0) & (ty >= 0) & (tx < ow) & (ty < oh)
        txc, tyc = np.clip(tx, 0, ow - 1), np.clip(ty, 0, oh - 1)
        gxs = np.clip(np.floor((txc + 0.5) * w / ow).astype(int), 0, w - 1)
        gys = np.clip(np.floor((tyc + 0.5) * h / oh).astype(int), 0, h - 1)
        ds = np.asarray(depth_s, np.float64)
        ds = _half(np.where(np.isfinite(ds), ds, 0.0))[gys, gxs]
        ns = _half(unit_normals(normals_s))[gys, gxs]
        with np.errstate(invalid="ignore"):
            alive &= ~is_sky(ds, background) & (np.abs(ds - cd) <= depth_tol * cd) & (np.sum(ns * cn, -1) >= cos_tol)
        rs = _half(raw_s)
        rs = rs[..., None] if rs.ndim == 2 else rs
        acc += np.where(alive[..., None], wk * rs[tyc, txc], 0.0)
        wsum += wk * alive
        mx = np.clip(np.floor(ux).astype(np.int64), 0, w - 1)
        my = np.clip(np.floor(uy).astype(np.int64), 0, h - 1)
        mv = _half(motion_s)[my, mx]
        cx, cy, cd, cn = ux, uy, ds, ns
    out = acc / wsum[..., None]
    return out[..., 0] if flat else out
