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


def _clip_bounds(r, clip):
    """(lo, hi): the 5x5 neighbourhood mean -+ clip standard deviations of the frame's raw values (edges clamped),
    or (-inf, inf) without clipping."""
    if not clip:
        return -np.inf, np.inf
    oh, ow = r.shape[:2]
    ys, xs = np.arange(oh), np.arange(ow)
    m1, m2 = np.zeros_like(r), np.zeros_like(r)
    for dy in range(-2, 3):
        for dx in range(-2, 3):
            c = r[np.clip(ys + dy, 0, oh - 1)][:, np.clip(xs + dx, 0, ow - 1)]
            m1 += c
            m2 += c * c
    m1 /= 25.0
    sd = np.sqrt(np.maximum(m2 / 25.0 - m1 * m1, 0.0))
    return m1 - clip * sd, m1 + clip * sd


def temporal_accumulate(raw, depth, normals, cam, w2v, history, depth_tol, cos_tol, background=1e9, weights=False,
                        taper=None, clip=0.0):
    """``raw`` (oh, ow) or (oh, ow, C) of the frame with G-buffer ``depth``/``normals`` (H, W), pinhole ``cam``
    (fx, fy, cx, cy) and ``w2v`` (4x4 world to view, None = identity); ``history`` newest first: (raw, depth,
    normals, w2v, cam) of each earlier frame; ``taper``: each earlier frame's weight (default 1); ``clip``:
    temporal.clip. Each earlier frame is read bilinearly over its four raw pixels around the reprojected point,
    each tap tested on its own and the passing taps renormalised (an entry counts when they carry more than a
    quarter of the weight), then clamped to the frame's 5x5 mean -+ clip sd. Returns the accumulated raw
    (float64), and with ``weights`` the number of earlier frames each pixel took too."""
    r, flat, (w, h), px, py, d, n, surf = _frame(raw, depth, normals, background)
    oh, ow = r.shape[:2]
    lo, hi = _clip_bounds(r, clip)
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
        ux, uy = np.where(front, u, -1e6) * ow / w - 0.5, np.where(front, v, -1e6) * oh / h - 0.5
        bx, by = np.floor(ux), np.floor(uy)
        fx, fy = ux - bx, uy - by
        ds_all = np.asarray(depth_s, np.float64)
        ds_all = _half(np.where(np.isfinite(ds_all), ds_all, 0.0))
        ns_all = _half(unit_normals(normals_s))
        rs = _half(raw_s)
        rs = rs[..., None] if rs.ndim == 2 else rs
        vsum, bsum = np.zeros_like(r), np.zeros((oh, ow))
        for kx, ky in ((0, 0), (1, 0), (0, 1), (1, 1)):
            tx, ty = (bx + kx).astype(np.int64), (by + ky).astype(np.int64)
            bw = (fx if kx else 1 - fx) * (fy if ky else 1 - fy)
            inside = front & (tx >= 0) & (ty >= 0) & (tx < ow) & (ty < oh)
            txc, tyc = np.clip(tx, 0, ow - 1), np.clip(ty, 0, oh - 1)
            tpx, tpy = (txc + 0.5) * w / ow, (tyc + 0.5) * h / oh
            gxs = np.clip(np.floor(tpx).astype(int), 0, w - 1)
            gys = np.clip(np.floor(tpy).astype(int), 0, h - 1)
            ds, ns = ds_all[gys, gxs], ns_all[gys, gxs]
            pt = view_pos(tpx, tpy, ds, cam_s)
            with np.errstate(invalid="ignore"):  # (sky: infinite depth, rejected below)
                plane = np.abs(np.sum((pt - q) * m, axis=-1))
            ok = inside & surf & ~is_sky(ds, background) & (plane <= depth_tol * -q[..., 2]) & \
                (np.sum(ns * m, axis=-1) >= cos_tol)
            vsum += np.where(ok[..., None], bw[..., None] * rs[tyc, txc], 0.0)
            bsum += np.where(ok, bw, 0.0)
        ok = bsum > 0.25
        val = np.clip(vsum / np.maximum(bsum, 1e-6)[..., None], lo, hi)
        acc += np.where(ok[..., None], wk * val, 0.0)
        wsum += wk * ok
        count += ok
    out = acc / wsum[..., None]
    out = out[..., 0] if flat else out
    return (out, count) if weights else out


def temporal_accumulate_motion(raw, depth, normals, motion, history, depth_tol, cos_tol, background=1e9, taper=None,
                               clip=0.0):
    """The motion-vector mode: ``motion`` (H, W, 2) of this frame (pixels from the previous frame's position, y
    down); ``history`` newest first: (raw, depth, normals, motion) of each earlier frame. The pixel is followed
    back along the motion vectors, each step tested against the step before; the first failed step ends it. A
    step's value: the bilinear average of the four raw pixels around it that pass the same tests.
    ``taper``: each earlier frame's weight (default 1); ``clip``: temporal.clip (values clamped as in
    :func:`temporal_accumulate`)."""
    r, flat, (w, h), px, py, d, n, alive = _frame(raw, depth, normals, background)
    oh, ow = r.shape[:2]
    lo, hi = _clip_bounds(r, clip)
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
        ds_all = np.asarray(depth_s, np.float64)
        ds_all = _half(np.where(np.isfinite(ds_all), ds_all, 0.0))
        ns_all = _half(unit_normals(normals_s))
        bxf, byf = ux * ow / w - 0.5, uy * oh / h - 0.5
        bx, by = np.floor(bxf), np.floor(byf)
        fx, fy = bxf - bx, byf - by
        vsum, bsum = np.zeros_like(r), np.zeros((oh, ow))
        for kx, ky in ((0, 0), (1, 0), (0, 1), (1, 1)):
            qx = np.clip((bx + kx).astype(np.int64), 0, ow - 1)
            qy = np.clip((by + ky).astype(np.int64), 0, oh - 1)
            bw = (fx if kx else 1 - fx) * (fy if ky else 1 - fy)
            gxk = np.clip(np.floor((qx + 0.5) * w / ow).astype(int), 0, w - 1)
            gyk = np.clip(np.floor((qy + 0.5) * h / oh).astype(int), 0, h - 1)
            dk, nk = ds_all[gyk, gxk], ns_all[gyk, gxk]
            with np.errstate(invalid="ignore"):
                okk = ~is_sky(dk, background) & (np.abs(dk - cd) <= depth_tol * cd) & (np.sum(nk * cn, -1) >= cos_tol)
            vsum += np.where(okk[..., None], bw[..., None] * rs[qy, qx], 0.0)
            bsum += np.where(okk, bw, 0.0)
        val = np.where((bsum > 0.25)[..., None], vsum / np.maximum(bsum, 1e-6)[..., None], rs[tyc, txc])
        acc += np.where(alive[..., None], wk * np.clip(val, lo, hi), 0.0)
        wsum += wk * alive
        mx = np.clip(np.floor(ux).astype(np.int64), 0, w - 1)
        my = np.clip(np.floor(uy).astype(np.int64), 0, h - 1)
        mv = _half(motion_s)[my, mx]
        cx, cy, cd, cn = ux, uy, ds, ns
    out = acc / wsum[..., None]
    return out[..., 0] if flat else out
