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


DOF_LEVELS = 5
SMALL_R = 4.0


def emphasis(c, threshold, intensity):
    return 0.5 * min(intensity, 1.0) * np.clip(c[..., :3] @ LUMA - threshold, 0, 1)


def dof_levels(src, coc, levels=DOF_LEVELS):
    """The gather's pyramid: level 0 half resolution, each level the 2x2 of the one below (ceil halving, edge
    texels repeat): the texel's CoC the smallest of the four, its colour the mean of those within
    1 + |min| / 4 of it."""
    col = np.asarray(src, np.float64)[..., :3]
    c = np.asarray(coc, np.float64)
    out = []
    for _ in range(levels):
        h, w = c.shape
        ys = np.minimum(np.arange(2 * ((h + 1) // 2)), h - 1).reshape(-1, 2)
        xs = np.minimum(np.arange(2 * ((w + 1) // 2)), w - 1).reshape(-1, 2)
        quad = lambda a: [a[ys[:, j]][:, xs[:, i]] for j in (0, 1) for i in (0, 1)]  # noqa: E731
        cs, cols = quad(c), quad(col)
        m = np.minimum.reduce(cs)
        inn = [(ci - m <= 1.0 + 0.25 * np.abs(m)).astype(np.float64) for ci in cs]
        col = sum(k[..., None] * v for k, v in zip(inn, cols)) / sum(inn)[..., None]
        c = m
        out.append((col, c))
    return out


def tile_near(coc, max_r, tile=16):
    """dof_tile_min + dof_tile_near: per 16x16 tile, the smallest CoC within ceil((max_r + 1) / 16) tiles."""
    coc = np.asarray(coc, np.float64)
    h, w = coc.shape
    th, tw = -(-h // tile), -(-w // tile)
    pad = np.full((th * tile, tw * tile), np.inf)
    pad[:h, :w] = coc
    tmin = pad.reshape(th, tile, tw, tile).min(axis=(1, 3))
    reach = int(np.ceil((max_r + 1.0) / tile))
    near = np.full_like(tmin, np.inf)
    for ty in range(th):
        for tx in range(tw):
            near[ty, tx] = tmin[max(ty - reach, 0):ty + reach + 1, max(tx - reach, 0):tx + reach + 1].min()
    return near


class _Acc:
    """The gathers' sums (dof.cl dof_acc): all taps, and those in front (the near layer)."""

    def __init__(self, centre, a0, near_field):
        nf = near_field[..., None]
        self.s0, self.s1, self.s2 = centre.copy(), np.zeros_like(centre), centre * a0[..., None]
        self.f0, self.f1, self.f2 = np.where(nf, self.s0, 0.0), np.zeros_like(centre), np.where(nf, self.s2, 0.0)
        self.c0, self.c1 = np.ones(a0.shape), np.zeros(a0.shape)
        self.fc0, self.fc1 = near_field.astype(np.float64), np.zeros(a0.shape)
        self.seen = np.zeros(a0.shape)
        self.near_field = near_field

    def tap(self, c, ct, cc, r2, r, a):
        e = np.where(ct < cc, np.abs(ct), np.minimum(np.abs(ct), np.abs(cc)))
        cover = np.where(self.near_field & (ct >= 0), 1.0, np.clip(e - r + 0.5, 0, 1))
        fw = np.where(np.where(self.near_field, ct < 0, ct < cc), cover, 0.0)
        self.s0 += c * cover[..., None]
        self.s1 += c * (cover * a * r2)[..., None]
        self.s2 += c * (cover * a)[..., None]
        self.c0 += cover
        self.c1 += cover * r2
        self.f0 += c * fw[..., None]
        self.f1 += c * (fw * a * r2)[..., None]
        self.f2 += c * (fw * a)[..., None]
        self.fc0 += fw
        self.fc1 += fw * r2
        self.seen = np.maximum(self.seen, np.where(fw > 0, np.abs(ct), 0.0))

    def result(self, n_taps):
        res = (self.s0 + self.s1 - (self.c1 / self.c0)[..., None] * self.s2) / self.c0[..., None]
        with np.errstate(invalid="ignore", divide="ignore"):
            bc0 = self.c0 - self.fc0
            near = (self.f0 + self.f1 - (self.fc1 / self.fc0)[..., None] * self.f2) / self.fc0[..., None]
            far = (self.s0 - self.f0 + (self.s1 - self.f1) - ((self.c1 - self.fc1) / bc0)[..., None]
                   * (self.s2 - self.f2)) / bc0[..., None]
            alpha = np.where(bc0 > 0, np.minimum(self.fc0 / (n_taps + 1), 1.0), 1.0)[..., None]
            layered = alpha * near + (1 - alpha) * np.where((bc0 > 0)[..., None], far, near)
        return np.where((self.fc0 > 0)[..., None], layered, res)


def dof_gather(src, coc, n_taps, max_r, threshold, intensity, seed=0):
    """dof.cl dof_gather: per half-resolution texel (level 0 of the pyramid) a disc of radius R = max(|coc|,
    -tile_near) (R < 0.5: the texel itself), n golden-angle taps rotated per texel, each one texel of the level
    round(log2(R sqrt(pi / n) / 2)) (0..4); .w its |coc| or minus the spread of a nearer layer where wider."""
    coc_full = np.asarray(coc, np.float64)
    fh, fw = coc_full.shape
    levels = dof_levels(src, coc_full)
    col0, c0 = levels[0]
    hh, hw = c0.shape
    y, x = np.mgrid[0:hh, 0:hw]
    cx, cy = (x + 0.5) * fw / hw, (y + 0.5) * fh / hh
    gx, gy = np.clip(np.floor(cx).astype(int), 0, fw - 1), np.clip(np.floor(cy).astype(int), 0, fh - 1)
    cc = c0
    radius = np.maximum(np.abs(cc), -tile_near(coc_full, max_r)[gy // 16, gx // 16])
    lvl = np.clip(np.ceil(np.log2(np.maximum(radius * np.sqrt(np.pi / n_taps), 1.0) * 0.5)), 0, DOF_LEVELS - 1)
    lvl = lvl.astype(int)
    rot = 2 * np.pi * u01(hash4(x, y, 0, seed))
    cr, sr = np.cos(rot), np.sin(rot)
    near_field = cc < -0.5
    acc = _Acc(col0.copy(), emphasis(col0, threshold, intensity), near_field)
    for ux, uy in golden_disc(n_taps):
        rho = np.hypot(ux, uy)
        qx, qy = cx + radius * (ux * cr - uy * sr), cy + radius * (ux * sr + uy * cr)
        c, ct = np.zeros(cc.shape + (3,)), np.zeros(cc.shape)
        for l, (lc, lcoc) in enumerate(levels):
            use = lvl == l
            if not use.any():
                continue
            lh, lw = lcoc.shape
            tx = np.clip(np.floor(qx[use] / 2 ** (l + 1)).astype(int), 0, lw - 1)
            ty = np.clip(np.floor(qy[use] / 2 ** (l + 1)).astype(int), 0, lh - 1)
            c[use], ct[use] = lc[ty, tx], lcoc[ty, tx]
        acc.tap(c, ct, cc, 2 * rho * rho, radius * rho, emphasis(c, threshold, intensity))
    res = acc.result(n_taps)
    blur = radius >= 0.5
    out = np.zeros((hh, hw, 4))
    out[..., :3] = np.where(blur[..., None], res, col0)
    out[..., 3] = np.where(blur & (acc.seen > np.abs(cc)), -acc.seen, np.abs(cc))
    return out


def dof_composite(scene, coc, half, n_small=None, threshold=1.0, intensity=1.0, seed=0, half_only=True):
    """dof.cl dof_composite: the half-resolution gather, its four bilinear taps weighted also by how close their
    R is to the pixel's (max(1 - |R_k - R| / max(R, 1), 0); none left: the closest texel), where R = max(|coc|,
    the smallest R of the four, the widest spread of a nearer layer over any of them: a negative .w) is large;
    below SMALL_R - 1 px (unless ``half_only``) the pixel's own full-resolution gather of ``n_small`` taps (full-res
    pixels and CoC) of radius min(R, SMALL_R) (R < 0.5: the pixel), blended over 1 px; with ``half_only`` the
    pixel below 1 px, the gather from 2 px. Alpha is the pixel's."""
    scene = np.asarray(scene, np.float64)
    half = np.asarray(half, np.float64)
    coc = np.asarray(coc, np.float64)
    h, w = scene.shape[:2]
    hh, hw = half.shape[:2]
    y, x = np.mgrid[0:h, 0:w]
    sx, sy = (x + 0.5) * hw / w - 0.5, (y + 0.5) * hh / h - 0.5
    x0f, y0f = np.floor(sx), np.floor(sy)
    fx, fy = sx - x0f, sy - y0f
    x0, y0 = np.clip(x0f.astype(int), 0, hw - 1), np.clip(y0f.astype(int), 0, hh - 1)
    x1, y1 = np.clip(x0f.astype(int) + 1, 0, hw - 1), np.clip(y0f.astype(int) + 1, 0, hh - 1)
    taps = [(half[y0, x0], (1 - fx) * (1 - fy)), (half[y0, x1], fx * (1 - fy)), (half[y1, x0], (1 - fx) * fy),
            (half[y1, x1], fx * fy)]
    spread = np.maximum.reduce([np.maximum(-v[..., 3], 0) for v, _ in taps])
    taps = [(np.concatenate([v[..., :3], np.abs(v[..., 3:])], -1), b) for v, b in taps]
    r = np.maximum.reduce([np.abs(coc), np.minimum.reduce([v[..., 3] for v, _ in taps]), spread])
    inv = 1.0 / np.maximum(r, 1.0)
    dist = [np.abs(v[..., 3] - r) for v, _ in taps]
    wts = [b * np.maximum(1.0 - dk * inv, 0.0) for (_, b), dk in zip(taps, dist)]
    ws = sum(wts)
    closest = np.argmin(np.stack(dist), axis=0)  # where no weight is left: the texel of the closest R
    fallback = np.choose(closest[..., None], [v[..., :3] for v, _ in taps])
    with np.errstate(invalid="ignore", divide="ignore"):
        up = np.where((ws > 0)[..., None], sum(wt[..., None] * v[..., :3] for (v, _), wt in zip(taps, wts))
                      / ws[..., None], fallback)
    t = np.clip(r - 1.0 if half_only else r - SMALL_R + 1.0, 0.0, 1.0)[..., None]
    own = scene[..., :3].copy()
    need = (t[..., 0] < 1) & (r >= 0.5) & (not half_only)
    if need.any():
        ys, xs = np.nonzero(need)
        cc, radius = coc[need], np.minimum(r[need], SMALL_R)
        rot = 2 * np.pi * u01(hash4(xs, ys, 1, seed))
        cr, sr = np.cos(rot), np.sin(rot)
        centre = scene[ys, xs, :3]
        acc = _Acc(centre.copy(), emphasis(centre, threshold, intensity), cc < -0.5)
        for ux, uy in golden_disc(n_small):
            rho = np.hypot(ux, uy)
            qx = np.clip(np.floor(xs + 0.5 + radius * (ux * cr - uy * sr)).astype(int), 0, w - 1)
            qy = np.clip(np.floor(ys + 0.5 + radius * (ux * sr + uy * cr)).astype(int), 0, h - 1)
            c = scene[qy, qx, :3]
            acc.tap(c, coc[qy, qx], cc, 2 * rho * rho, radius * rho, emphasis(c, threshold, intensity))
        own[need] = acc.result(n_small)
    out = scene.copy()
    out[..., :3] = own + (up - own) * t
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


def dof(scene, coc, n_taps, max_r, threshold, intensity, seed=0, half=False, highlights=True, n_small=None):
    """The whole DoF: the highlight layer split off (``highlights``), the half-resolution gather, the composite
    (with the small full-resolution gather of ``n_small`` taps unless ``half``: the
    depth_of_field.half_resolution option), then the highlights' discs."""
    base, listed = dof_highlights(scene, coc, threshold, intensity, max_r) if highlights else (scene, [])
    g = dof_gather(base, coc, n_taps, max_r, threshold, intensity, seed=seed)
    out = dof_composite(base, coc, g, n_small, threshold, intensity, seed, half_only=half)
    return dof_scatter(out, coc, listed)
