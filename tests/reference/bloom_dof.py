"""NumPy references of BloomPass and DepthOfFieldPass, written from docs/conventions.md, section 3 (float64)."""
from __future__ import annotations

import numpy as np

from tests.reference.image import hash4, u01
from tests.reference.screen_space import is_sky

LUMA = np.array([0.2126, 0.7152, 0.0722])


def bilinear_at(img, px, py):
    """img (H, W, C) at continuous positions (pixel centres at +0.5), edge clamp."""
    h, w = img.shape[:2]
    x, y = px - 0.5, py - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    x0, y0 = x0.astype(int), y0.astype(int)
    xa, xb = np.clip(x0, 0, w - 1), np.clip(x0 + 1, 0, w - 1)
    ya, yb = np.clip(y0, 0, h - 1), np.clip(y0 + 1, 0, h - 1)
    top = img[ya, xa] * (1 - fx) + img[ya, xb] * fx
    bot = img[yb, xa] * (1 - fx) + img[yb, xb] * fx
    return top * (1 - fy) + bot * fy


def prefilter(c, threshold, knee):
    c = np.maximum(c, 0.0)
    b = c[..., :3].max(axis=-1, keepdims=True)
    s = np.clip(b - threshold + knee, 0.0, 2 * knee)
    s = s * s / (4 * knee + 1e-5)
    return c * (np.maximum(b - threshold, s) / np.maximum(b, 1e-5))


def downsample13(src, dw, dh, threshold=None, knee=None, karis=False):
    """Jimenez's 13 taps as five 2x2 boxes (inner 0.5, corners 0.125), optional prefilter; with ``karis`` each
    box is the average of its taps weighted by 1 / (1 + luma / 4)."""
    src = np.asarray(src, np.float64)
    sh, sw = src.shape[:2]
    y, x = np.mgrid[0:dh, 0:dw]
    cx, cy = (x + 0.5) * sw / dw, (y + 0.5) * sh / dh

    def tap(ox, oy):
        v = bilinear_at(src, cx + ox, cy + oy)
        return prefilter(v, threshold, knee) if threshold is not None else v

    t = {(ox, oy): tap(ox, oy) for ox, oy in [(-2, -2), (0, -2), (2, -2), (-1, -1), (1, -1), (-2, 0), (0, 0),
                                               (2, 0), (-1, 1), (1, 1), (-2, 2), (0, 2), (2, 2)]}
    boxes = [((-1, -1), (1, -1), (-1, 1), (1, 1)), ((-2, -2), (0, -2), (-2, 0), (0, 0)),
             ((0, -2), (2, -2), (0, 0), (2, 0)), ((-2, 0), (0, 0), (-2, 2), (0, 2)), ((0, 0), (2, 0), (0, 2), (2, 2))]
    acc = 0.0
    for q, box in enumerate(boxes):
        if karis:
            wts = [1 / (1 + (t[o][..., :3] @ LUMA)[..., None] / 4) for o in box]
            avg = sum(t[o] * wt for o, wt in zip(box, wts)) / sum(wts)
        else:
            avg = sum(t[o] for o in box) / 4
        acc = acc + avg * (0.5 if q == 0 else 0.125)
    return acc


def upsample_tent(low, high, radius, scale=1.0):
    """(high + 3x3 tent of bilinear taps of low at +-radius destination texels) * scale."""
    dh, dw = high.shape[:2]
    out = np.asarray(high, np.float64).copy()
    if low is not None:
        lh, lw = low.shape[:2]
        y, x = np.mgrid[0:dh, 0:dw]
        t = 0.0
        for j in (-1, 0, 1):
            for i in (-1, 0, 1):
                wt = (2 - abs(i)) * (2 - abs(j))
                t = t + wt * bilinear_at(np.asarray(low, np.float64), (x + 0.5 + i * radius) * lw / dw,
                                         (y + 0.5 + j * radius) * lh / dh)
        out = out + t / 16
    return out * scale


def bloom(scene, levels, threshold, knee, radius):
    """dict with bloom_mip{k}, bloom_up{k} and bloom for the level sizes ``levels``."""
    out = {}
    mips = [downsample13(scene, *levels[0], threshold, knee, karis=True)]
    for k in range(1, len(levels)):
        mips.append(downsample13(mips[-1], *levels[k]))
    n = len(levels)
    for k, m in enumerate(mips):
        out[f"bloom_mip{k}"] = m
    up = mips[-1]
    for k in range(n - 2, 0, -1):
        up = upsample_tent(up, mips[k], radius)
        out[f"bloom_up{k}"] = up
    out["bloom"] = upsample_tent(up if n > 1 else None, mips[0], radius, 1.0 / n)
    return out


def coc_depth(depth, focus, rng, max_r, background=1e9):
    z = np.asarray(depth, np.float64)
    sky = is_sky(z, background)
    zz = np.where(sky, focus, z)
    c = np.sign(zz - focus) * np.clip((np.abs(zz - focus) - rng / 2) / rng, 0, 1) * max_r
    return np.where(sky, max_r, c)


def coc_physical(depth, focus, f_stop, focal_mm, sensor_mm, height, max_r, background=1e9):
    """Thin lens: diameter A F |z - f| / (z (f - F)) on the sensor, A = F / N; radius = diameter / 2 in px."""
    F = focal_mm / 1000.0
    A = F / f_stop
    z = np.asarray(depth, np.float64)
    sky = is_sky(z, background)
    zz = np.where(sky, 1.0, z)
    dia = np.where(sky, A * F / (focus - F), A * F * np.abs(zz - focus) / (zz * (focus - F)))
    px = dia / (sensor_mm / 1000.0) * height
    return np.where(sky, 1.0, np.sign(zz - focus)) * np.minimum(px / 2, max_r)


def coc_tilt_shift(w, h, angle, center, amount, max_r):
    y, x = np.mgrid[0:h, 0:w]
    u, v = (x + 0.5) / w * 2 - 1, (y + 0.5) / h * 2 - 1
    d = np.abs(-np.sin(angle) * u + np.cos(angle) * v - center)
    return np.clip((d - 0.15) / 0.5, 0, 1) * amount * max_r


def golden_disc(n):
    i = np.arange(n)
    r = np.sqrt((i + 0.5) / n)
    return np.stack([r * np.cos(i * 2.39996323), r * np.sin(i * 2.39996323)], -1)


DOF_MIPS = 5


def emphasis(c, threshold, intensity):
    return 0.5 * min(intensity, 1.0) * np.clip(c[..., :3] @ LUMA - threshold, 0, 1)


def dof_mips(scene, coc, threshold, intensity, levels=DOF_MIPS):
    """The gather's mip chain: per level (ceil halving, edge texels repeat) the 2x2 mean of (colour,
    luma * emphasis) and the CoC min and max of each texel."""
    s = np.asarray(scene, np.float64)[..., :3]
    col = np.concatenate([s, ((s @ LUMA) * emphasis(s, threshold, intensity))[..., None]], -1)
    lo = hi = np.asarray(coc, np.float64)
    out = []
    for _ in range(levels):
        h, w = lo.shape
        ys = np.minimum(np.arange(2 * ((h + 1) // 2)), h - 1).reshape(-1, 2)
        xs = np.minimum(np.arange(2 * ((w + 1) // 2)), w - 1).reshape(-1, 2)
        quad = lambda a: [a[ys[:, j]][:, xs[:, i]] for j in (0, 1) for i in (0, 1)]  # noqa: E731
        col = sum(quad(col)) / 4
        lo = np.minimum.reduce(quad(lo))
        hi = np.maximum.reduce(quad(hi))
        out.append((col, lo, hi))
    return out


def _mip_sample(level_data, l, qx, qy, tol):
    """Bilinear colour of level l at full-res positions (qx, qy), and whether its four texels are uniform."""
    col, lo, hi = level_data
    lh, lw = lo.shape
    ux, uy = qx / 2**l - 0.5, qy / 2**l - 0.5
    fx, fy = ux - np.floor(ux), uy - np.floor(uy)
    x0 = np.clip(np.floor(ux).astype(int), 0, lw - 1)
    y0 = np.clip(np.floor(uy).astype(int), 0, lh - 1)
    x1, y1 = np.minimum(x0 + 1, lw - 1), np.minimum(y0 + 1, lh - 1)
    mn = np.minimum.reduce([lo[y0, x0], lo[y0, x1], lo[y1, x0], lo[y1, x1]])
    mx = np.maximum.reduce([hi[y0, x0], hi[y0, x1], hi[y1, x0], hi[y1, x1]])
    a = col[y0, x0] + (col[y0, x1] - col[y0, x0]) * fx[..., None]
    b = col[y1, x0] + (col[y1, x1] - col[y1, x0]) * fx[..., None]
    return a + (b - a) * fy[..., None], (mx - mn) <= tol


def dof_gather(scene, coc, n_taps, max_r, bokeh_threshold, bokeh_intensity, seed=0, out_size=None):
    """Scatter-as-gather: probe for foreground spreaders, then coverage-weighted golden-angle taps read from
    the mip level whose texels are as wide as the taps' spacing where the CoC is uniform, with the
    energy-conserving bokeh profile 1 + a (2 rho^2 - m) (dof.cl). ``out_size`` (the half-resolution gather):
    each pixel of that image gathers around its centre's full-res position, and .w is its disc radius."""
    scene = np.asarray(scene, np.float64)
    coc_full = np.asarray(coc, np.float64)
    fh, fw = coc_full.shape
    ow, oh = out_size or (fw, fh)
    y, x = np.mgrid[0:oh, 0:ow]
    cx, cy = (x + 0.5) * fw / ow, (y + 0.5) * fh / oh  # the centre's full-res position
    gx = np.clip(np.floor(cx).astype(int), 0, fw - 1)
    gy = np.clip(np.floor(cy).astype(int), 0, fh - 1)
    coc = coc_full[gy, gx]
    centre = scene[gy, gx]
    h, w = fh, fw
    rot = 2 * np.pi * u01(hash4(x, y, 0, seed))
    cr, sr = np.cos(rot), np.sin(rot)
    disc = golden_disc(n_taps)
    mips = dof_mips(scene, coc_full, bokeh_threshold, bokeh_intensity)

    radius = np.abs(coc)
    for ux, uy in disc:
        r = max_r * np.hypot(ux, uy)
        qx = np.clip(np.floor(cx + max_r * (ux * cr - uy * sr)).astype(int), 0, w - 1)
        qy = np.clip(np.floor(cy + max_r * (ux * sr + uy * cr)).astype(int), 0, h - 1)
        ct = coc_full[qy, qx]
        radius = np.where((ct < coc) & (np.abs(ct) >= r), np.maximum(radius, np.abs(ct)), radius)

    spacing = radius * np.sqrt(np.pi / n_taps)
    lf = np.clip(np.log2(np.maximum(spacing, 1.0)), 0, DOF_MIPS)
    l0 = np.floor(lf).astype(int)
    frac = lf - l0
    tol = np.maximum(1.0, 0.25 * radius)

    def read(qx, qy, point, l0=l0, frac=frac, tol=tol):
        """Per pixel: colour and emphasis between mip levels l0 and l0 + 1 (level 0: the full-res pixel);
        a level whose texels do not hold one CoC gives way to the full-res pixel."""
        px = np.concatenate([point[..., :3], ((point[..., :3] @ LUMA)
                                              * emphasis(point, bokeh_threshold, bokeh_intensity))[..., None]], -1)
        lo, hi = px.copy(), px.copy()
        for l in range(1, DOF_MIPS + 1):
            mc, ok = _mip_sample(mips[l - 1], l, qx, qy, tol)
            use = (l0 == l) & ok
            lo[use] = mc[use]
            use = (l0 + 1 == l) & (frac > 0) & ok
            hi[use] = mc[use]
        c = lo + (hi - lo) * frac[..., None]
        return c[..., :3], c[..., 3] / np.maximum(c[..., :3] @ LUMA, 1e-20)

    # the centre is read at the level of its own CoC's spacing
    lfc = np.clip(np.log2(np.maximum(np.abs(coc) * np.sqrt(np.pi / n_taps), 1.0)), 0, DOF_MIPS)
    l0c = np.floor(lfc).astype(int)
    s0, a0 = read(cx, cy, centre, l0c, lfc - l0c, np.maximum(1.0, 0.25 * np.abs(coc)))
    s2, s1 = s0 * a0[..., None], np.zeros_like(s0)
    c0, c1 = np.ones((oh, ow)), np.zeros((oh, ow))
    # the near layer: taps in front of the centre, or, for a blurred near-field centre (coc < -0.5), the centre
    # and every near-field tap (the taps in focus or far then count whole, as what shows through)
    near_field = coc < -0.5
    f0, f1, f2 = np.where(near_field[..., None], s0, 0.0), np.zeros_like(s0), np.where(near_field[..., None], s2, 0.0)
    fc0, fc1 = near_field.astype(np.float64), np.zeros((oh, ow))
    for ux, uy in disc:
        rho = np.hypot(ux, uy)
        r = radius * rho
        qxf, qyf = cx + radius * (ux * cr - uy * sr), cy + radius * (ux * sr + uy * cr)
        qx = np.clip(np.floor(qxf).astype(int), 0, w - 1)
        qy = np.clip(np.floor(qyf).astype(int), 0, h - 1)
        ct = coc_full[qy, qx]
        e = np.where(ct < coc, np.abs(ct), np.minimum(np.abs(ct), np.abs(coc)))
        cover = np.where(near_field & (ct >= 0), 1.0, np.clip(e - r + 0.5, 0, 1))
        c, a = read(qxf, qyf, scene[qy, qx])
        s0 += c * cover[..., None]
        s1 += c * (cover * a * 2 * rho * rho)[..., None]
        s2 += c * (cover * a)[..., None]
        c0 += cover
        c1 += cover * 2 * rho * rho
        front = np.where(near_field, ct < 0, ct < coc) & (cover > 0)
        fw = np.where(front, cover, 0.0)
        f0 += c * fw[..., None]
        f1 += c * (fw * a * 2 * rho * rho)[..., None]
        f2 += c * (fw * a)[..., None]
        fc0 += fw
        fc1 += fw * 2 * rho * rho
    res = (s0 + s1 - (c1 / c0)[..., None] * s2) / c0[..., None]
    with np.errstate(invalid="ignore", divide="ignore"):
        bc0 = c0 - fc0
        near = (f0 + f1 - (fc1 / fc0)[..., None] * f2) / fc0[..., None]
        far = (s0 - f0 + (s1 - f1) - ((c1 - fc1) / bc0)[..., None] * (s2 - f2)) / bc0[..., None]
        alpha = np.where(bc0 > 0, np.minimum(fc0 / (n_taps + 1), 1.0), 1.0)[..., None]
        layered = alpha * near + (1 - alpha) * np.where((bc0 > 0)[..., None], far, near)
    res = np.where((fc0 > 0)[..., None], layered, res)
    out = centre.copy()
    blur = radius >= 0.5
    out[..., :3] = np.where(blur[..., None], res, centre[..., :3])
    if out_size is not None:
        out[..., 3] = radius
    return out


def dof_composite(scene, coc, half):
    """dof.cl dof_composite: the half-resolution gather (bilinear) where R = max(|coc|, the smallest disc radius
    of its four taps) exceeds 1 px, fully from 2 px; the full-res pixel below; alpha the pixel's."""
    scene = np.asarray(scene, np.float64)
    half = np.asarray(half, np.float64)
    h, w = scene.shape[:2]
    hh, hw = half.shape[:2]
    y, x = np.mgrid[0:h, 0:w]
    sx, sy = (x + 0.5) * hw / w - 0.5, (y + 0.5) * hh / h - 0.5
    x0f, y0f = np.floor(sx), np.floor(sy)
    fx, fy = (sx - x0f)[..., None], (sy - y0f)[..., None]
    x0, y0 = np.clip(x0f.astype(int), 0, hw - 1), np.clip(y0f.astype(int), 0, hh - 1)
    x1, y1 = np.clip(x0f.astype(int) + 1, 0, hw - 1), np.clip(y0f.astype(int) + 1, 0, hh - 1)
    a, b, c, d = half[y0, x0], half[y0, x1], half[y1, x0], half[y1, x1]
    up = (a + (b - a) * fx) + ((c + (d - c) * fx) - (a + (b - a) * fx)) * fy
    r = np.maximum(np.abs(coc), np.minimum.reduce([a[..., 3], b[..., 3], c[..., 3], d[..., 3]]))
    t = np.clip(r - 1.0, 0.0, 1.0)[..., None]
    out = scene.copy()
    out[..., :3] = scene[..., :3] + (up[..., :3] - scene[..., :3]) * t
    return out


HL_CAP, HL_RATIO, HL_MIN_R, HL_TILE, HL_TABLE_STEP = 32, 2.0, 1.5, 16, 8


def disc_weight_table(max_r):
    """A0(R) = sum of clamp(R - d + 0.5, 0, 1) and A2(R) = the same weights times 2 (d / R)^2 over the pixel
    grid around a pixel centre, for R = k / 8 px up to ceil(max_r) + 1."""
    n = HL_TABLE_STEP * (int(np.ceil(max_r)) + 1) + 1
    out = np.zeros((n, 2))
    m = int(np.ceil((n - 1) / HL_TABLE_STEP)) + 1
    yy, xx = np.mgrid[-m:m + 1, -m:m + 1]
    d = np.hypot(xx, yy)
    for k in range(n):
        r = k / HL_TABLE_STEP
        cover = np.clip(r - d + 0.5, 0, 1)
        out[k] = cover.sum(), (cover * 2 * d * d / r / r).sum() if r > 0 else 0.0
    return out


def dof_highlights(scene, coc, threshold, intensity, max_r):
    """The highlight layer: (dof_base, the listed highlights as (x + 0.5, y + 0.5, coc, a, excess / N))."""
    scene = np.asarray(scene, np.float64)
    coc = np.asarray(coc, np.float64)
    h, w = coc.shape
    luma = scene[..., :3] @ LUMA
    pad = np.pad(luma, 2, mode="edge")
    square = lambda k: sum(pad[2 + dy:2 + dy + h, 2 + dx:2 + dx + w]  # noqa: E731
                           for dy in range(-k, k + 1) for dx in range(-k, k + 1))
    ring = square(2) - square(1)
    t = np.maximum(threshold, HL_RATIO * ring / 16)
    is_hl = (np.abs(coc) >= HL_MIN_R) & (luma > threshold) & (luma > t)
    base = scene.copy()
    base[is_hl, :3] *= (t[is_hl] / luma[is_hl])[:, None]
    table = disc_weight_table(max_r)
    listed = []
    for ty in range(0, h, HL_TILE):
        for tx in range(0, w, HL_TILE):
            ys, xs = np.nonzero(is_hl[ty:ty + HL_TILE, tx:tx + HL_TILE])  # raster order
            for k, (y, x) in enumerate(zip(ys + ty, xs + tx)):
                if k >= HL_CAP:
                    base[y, x] = scene[y, x]
                    continue
                a = emphasis(scene[y, x], threshold, intensity)
                u = min(abs(coc[y, x]) * HL_TABLE_STEP, len(table) - 1)
                j = min(int(u), len(table) - 2)
                a0, a2 = table[j] + (table[j + 1] - table[j]) * (u - j)
                listed.append((x + 0.5, y + 0.5, coc[y, x], a, (scene[y, x, :3] - base[y, x, :3]) / (a0 + a * (a2 - a0))))
    return base, listed


def dof_scatter(image, coc, listed):
    """Adds each listed highlight's disc: cover (the gather's occlusion rule) times 1 + a (2 rho^2 - 1)."""
    out = np.array(image, np.float64)
    coc = np.asarray(coc, np.float64)
    h, w = coc.shape
    y, x = np.mgrid[0:h, 0:w]
    for hx, hy, ct, a, excess in listed:
        r = abs(ct)
        d = np.hypot(x + 0.5 - hx, y + 0.5 - hy)
        e = np.where(ct < coc, r, np.minimum(r, np.abs(coc)))
        weight = np.clip(e - d + 0.5, 0, 1) * (1 + a * (2 * d * d / r / r - 1))
        out[..., :3] += weight[..., None] * excess
    return out


def dof(scene, coc, n_taps, max_r, threshold, intensity, seed=0, half=False, highlights=True):
    """The whole DoF gather: the highlight layer split off (``highlights``), the gather (or the half-resolution
    gather and composite, with float16 storage of the half image), then the highlights' discs."""
    base, listed = dof_highlights(scene, coc, threshold, intensity, max_r) if highlights else (scene, [])
    if half:
        hh, hw = (coc.shape[0] + 1) // 2, (coc.shape[1] + 1) // 2
        g = dof_gather(base, coc, n_taps, max_r, threshold, intensity, seed=seed, out_size=(hw, hh))
        out = dof_composite(base, coc, g.astype(np.float16).astype(np.float64))
    else:
        out = dof_gather(base, coc, n_taps, max_r, threshold, intensity, seed=seed)
    return dof_scatter(out, coc, listed)
