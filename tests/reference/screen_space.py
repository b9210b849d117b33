"""NumPy references of the screen-space passes, written from docs/conventions.md, section 3 (float64).

Vectorised over pixels (loops over samples, rays and march steps only), so the benchmark (tools/bench.py) can also time
them as the CPU peer of the same algorithm. Arrays: depth (H, W) linear view depth, normals (H, W, 3|4)
view space, colour (H, W, 4); cam = (fx, fy, cx, cy) in full-resolution pixels.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from tests.reference.image import hash4, lowbias32, u01


def is_sky(d, background):
    d = np.asarray(d, np.float64)
    with np.errstate(invalid="ignore"):
        return ~(np.isfinite(d) & (d > 0) & (d < background))


def view_pos(px, py, d, cam):
    fx, fy, cx, cy = cam
    return np.stack([(px - cx) / fx * d, -(py - cy) / fy * d, -d], axis=-1)


def project(p, cam):
    fx, fy, cx, cy = cam
    inv = 1.0 / -p[..., 2]
    return cx + fx * p[..., 0] * inv, cy - fy * p[..., 1] * inv


def unit_normals(n):
    n = np.asarray(n, np.float64)[..., :3]
    l2 = np.sum(n * n, axis=-1, keepdims=True)
    ok = np.isfinite(l2) & (l2 > 1e-12)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(ok, n / np.sqrt(np.where(ok, l2, 1.0)), 0.0)


def smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def guide_pixels(ow, oh, w, h):
    """Centres of an (ow, oh) image in full-res pixels and the full-res pixel each stands for."""
    y, x = np.mgrid[0:oh, 0:ow]
    px, py = (x + 0.5) * w / ow, (y + 0.5) * h / oh
    gx = np.clip(np.floor(px).astype(int), 0, w - 1)
    gy = np.clip(np.floor(py).astype(int), 0, h - 1)
    return x, y, px, py, gx, gy


def basis(n, r):
    """Orthonormal (t, b) around n with t from r projected onto n's plane (fallback axis if degenerate)."""
    v = r - n * np.sum(r * n, axis=-1, keepdims=True)
    bad = np.sum(v * v, axis=-1) < 1e-6
    if np.any(bad):
        a = np.where((np.abs(n[..., 2]) < 0.999)[..., None], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
        va = a - n * np.sum(a * n, axis=-1, keepdims=True)
        v = np.where(bad[..., None], va, v)
    l = np.linalg.norm(v, axis=-1, keepdims=True)
    t = v / np.where(l > 0, l, 1.0)
    return t, np.cross(n, t)


def _lookup(img, px, py):
    """img at the pixel holding (px, py), clamped."""
    h, w = img.shape[:2]
    gx = np.clip(np.floor(px).astype(int), 0, w - 1)
    gy = np.clip(np.floor(py).astype(int), 0, h - 1)
    return img[gy, gx]


def _inside(px, py, w, h):
    return (px >= 0) & (py >= 0) & (px < w) & (py < h)


def _guide_surface(depth, normals, out_size, background):
    """For each pixel of an ``out_size`` image over the frame: its indices and full-res centre, the guide
    depth and unit normal it stands for, and whether that is a surface (not sky, a normal)."""
    h, w = depth.shape
    ow, oh = out_size or (w, h)
    x, y, px, py, gx, gy = guide_pixels(ow, oh, w, h)
    d = depth[gy, gx]
    n = unit_normals(normals)[gy, gx]
    return x, y, px, py, d, n, ~is_sky(d, background) & (np.sum(n * n, axis=-1) > 0)


def ssao(depth, normals, cam, kernel, radius, bias, intensity, background=1e9, seed=0, out_size=None):
    """Visibility per docs/conventions.md: hemisphere samples S = P + TBN k radius, occluded when the stored depth
    at S's pixel is in front of S by more than bias, weighted by smoothstep(0, 1, radius / |dz|)."""
    depth = np.asarray(depth, np.float64)
    h, w = depth.shape
    x, y, px, py, d, n, valid = _guide_surface(depth, normals, out_size, background)
    d = np.where(valid, d, 1.0)
    p = view_pos(px, py, d, cam)
    ang = 2 * np.pi * u01(hash4(x & 3, y & 3, 0, seed))
    t, b = basis(n, np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=-1))
    occ = np.zeros_like(d)
    kernel = np.asarray(kernel, np.float64)
    for kv in kernel[:, :3]:
        s = p + (t * kv[0] + b * kv[1] + n * kv[2]) * radius
        ok = s[..., 2] < -1e-6
        sx, sy = project(np.where(ok[..., None], s, [0.0, 0.0, -1.0]), cam)
        ok &= _inside(sx, sy, w, h)
        sd = _lookup(depth, sx, sy)
        ok &= ~is_sky(sd, background)
        with np.errstate(invalid="ignore"):
            ok &= sd < -s[..., 2] - bias
        dz = np.abs(d - np.where(ok, sd, 0.0))
        with np.errstate(divide="ignore"):
            wgt = np.where(dz > 0, smoothstep(0.0, 1.0, radius / np.where(dz > 0, dz, 1.0)), 1.0)
        occ += np.where(ok, wgt, 0.0)
    vis = np.clip(1.0 - intensity * occ / len(kernel), 0.0, 1.0)
    return np.where(valid, vis, 1.0)


def _slice(v, n, phi):
    """A slice's frame (ssao.cl's clfx_slice): the screen direction omega of angle phi, o (the slice plane's unit
    direction orthogonal to v), the normal projected into the slice (length, angle from v, cos, sin) and the
    slice's cosine-weighted measure u with no occluder."""
    dot = lambda a, b: np.sum(a * b, axis=-1)  # noqa: E731
    dirv = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=-1)
    ortho = dirv - v * dot(dirv, v)[..., None]
    axis = np.cross(ortho, v)
    axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-30)
    npr = n - axis * dot(n, axis)[..., None]
    np_len = np.linalg.norm(npr, axis=-1)
    cos_n = np.clip(dot(npr, v) / np.maximum(np_len, 1e-30), -1.0, 1.0)
    ang_n = np.where(dot(ortho, npr) < 0, -1.0, 1.0) * np.arccos(cos_n)
    sin_n = np.sin(ang_n)
    return SimpleNamespace(omega=np.stack([np.cos(phi), -np.sin(phi)], axis=-1),
                           o=ortho / np.linalg.norm(ortho, axis=-1, keepdims=True), np_len=np_len, cos_n=cos_n,
                           ang_n=ang_n, sin_n=sin_n, u=cos_n + ang_n * sin_n)


def _sector_measure(sl, hh, sectors):
    """The slice's cosine-weighted measure from n - pi/2 to the angle hh (clamped to the hemisphere), in sectors."""
    def one_side(a):  # A(h): GTAO's integral from 0 to h
        return (sl.cos_n + 2 * a * sl.sin_n - np.cos(2 * a - sl.ang_n)) / 4

    a_low = one_side(sl.ang_n - np.pi / 2)
    hh = np.clip(hh, sl.ang_n - np.pi / 2, sl.ang_n + np.pi / 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(hh < 0, a_low - one_side(hh), a_low + one_side(hh)) * sectors / sl.u


def _slice_noise(x, y, salt, seed):
    """(rotation, jitter) of each pixel: hashed per 4x4 tile (clfx_slice_noise, no frame offset)."""
    hsh = hash4(x & 3, y & 3, salt, seed)
    return u01(hsh), u01(lowbias32(hsh ^ np.uint32(0x68E31DA4)))


def _sample_sectors(delta, dist2, v, sl, sgn, thickness, radius, sectors):
    """The sectors (bool, last axis) that a sample at delta = S - P occludes: between the slice-plane angles of its
    front and of its back thickness behind along -V (cut at the radius)."""
    dot = lambda a, b: np.sum(a * b, axis=-1)  # noqa: E731
    xf, yf = dot(delta, v), np.abs(dot(delta, sl.o))
    t_out = xf + np.sqrt(np.maximum(xf * xf - dist2 + radius * radius, 0.0))
    xb = xf - np.minimum(thickness, t_out)
    mf = _sector_measure(sl, sgn * np.arctan2(yf, xf), sectors)
    mb = _sector_measure(sl, sgn * np.arctan2(yf, xb), sectors)
    centres = np.arange(sectors) + 0.5
    return (centres >= np.minimum(mf, mb)[..., None]) & (centres <= np.maximum(mf, mb)[..., None])


def gtao(depth, normals, cam, radius, falloff, thickness, slices, steps, intensity, background=1e9, seed=0,
         out_size=None):
    """GTAO visibility (Jimenez et al. 2016, structured as XeGTAO; the rule in ssao.cl's header): per slice
    direction the two horizons from depth samples (weight by the falloff of the view-z-stretched distance),
    clamped to the normal's hemisphere, and the analytic cosine-weighted integral of the projected normal,
    divided by the same integral with no occluder."""
    depth = np.asarray(depth, np.float64)
    h, w = depth.shape
    x, y, px, py, d, n, valid = _guide_surface(depth, normals, out_size, background)
    r_px = radius * cam[0] / np.where(is_sky(d, background), 1.0, d)
    valid &= r_px >= 1.0
    d = np.where(valid, d, 1.0)
    p = view_pos(px, py, d, cam)
    v = -p / np.linalg.norm(p, axis=-1, keepdims=True)
    rot, jitter = _slice_noise(x, y, 1, seed)
    stretch = 1.0 + radius / thickness
    fade = falloff * radius
    dot = lambda a, b: np.sum(a * b, axis=-1)  # noqa: E731
    total, unoccluded = np.zeros_like(d), np.zeros_like(d)
    for s in range(slices):
        sl = _slice(v, n, np.pi * (s + rot) / slices)
        omega, np_len, cos_n, ang_n = sl.omega, sl.np_len, sl.cos_n, sl.ang_n
        hcos = []
        for side in (0, 1):
            low = np.cos(ang_n + (np.pi / 2 if side == 0 else -np.pi / 2))
            best = low.copy()
            o = omega if side == 0 else -omega
            alive = np.ones_like(d, bool)
            for j in range(steps):
                tt = (j + jitter) / steps
                off = tt * tt * r_px + 1.0
                sx, sy = px + o[..., 0] * off, py + o[..., 1] * off
                alive &= _inside(sx, sy, w, h)  # the march stops at the frame's edge
                cx, cy = np.floor(sx) + 0.5, np.floor(sy) + 0.5
                sd = _lookup(depth, cx, cy)
                ok = alive & ~is_sky(sd, background)
                delta = view_pos(cx, cy, np.where(ok, sd, 1.0), cam) - p
                dist = np.linalg.norm(delta, axis=-1)
                ok &= dist >= 1e-6
                dist_w = np.linalg.norm(delta * [1.0, 1.0, stretch], axis=-1)
                if fade > 0:
                    wgt = np.clip((radius - dist_w) / fade, 0.0, 1.0)
                else:
                    wgt = (dist_w <= radius).astype(np.float64)
                shc = low + (dot(delta, v) / np.maximum(dist, 1e-30) - low) * wgt
                best = np.where(ok, np.maximum(best, shc), best)
            hcos.append(best)
        h0 = -np.arccos(np.clip(hcos[1], -1, 1))
        h1 = np.arccos(np.clip(hcos[0], -1, 1))
        h0 = ang_n + np.maximum(h0 - ang_n, -np.pi / 2)
        h1 = ang_n + np.minimum(h1 - ang_n, np.pi / 2)
        sin_n = np.sin(ang_n)
        arc = (2 * cos_n + 2 * (h0 + h1) * sin_n - np.cos(2 * h0 - ang_n) - np.cos(2 * h1 - ang_n)) / 4
        keep = np_len >= 1e-6
        total += np.where(keep, np_len * arc, 0.0)
        unoccluded += np.where(keep, np_len * (cos_n + ang_n * sin_n), 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        vis = np.clip(1.0 - intensity * (1.0 - total / unoccluded), 0.0, 1.0)
    return np.where(valid & (unoccluded > 0), vis, 1.0)


def _slice_march(depth, px, py, o, r_px, jitter, steps, cam, background):
    """The depth samples of one side of a slice (clfx_slice_sample), nearest first: (ok, S - P's view point S, the
    sample's pixel centre) per step; a pixel's march ends at the frame's edge."""
    h, w = depth.shape
    alive = np.ones(px.shape, bool)
    for j in range(steps):
        tt = (j + jitter) / steps
        off = tt * tt * r_px + 1.0
        sx, sy = px + o[..., 0] * off, py + o[..., 1] * off
        alive &= _inside(sx, sy, w, h)
        cx, cy = np.floor(sx) + 0.5, np.floor(sy) + 0.5
        sd = _lookup(depth, cx, cy)
        ok = alive & ~is_sky(sd, background)
        yield ok, view_pos(cx, cy, np.where(ok, sd, 1.0), cam), cx, cy


def _bitmask_slices(depth, normals, cam, radius, thickness, slices, steps, background, seed, out_size, salt, sectors,
                    on_sample=None):
    """What the two bitmask references share: per slice (its frame, sl) the sectors each side's samples occlude,
    nearest first; ``on_sample(sl, hit, newly, delta, cx, cy, ok)`` sees each sample (newly: the sectors it is the
    first to occlude). Yields (valid, r_px, sl, occluded) per slice, after its samples."""
    depth = np.asarray(depth, np.float64)
    x, y, px, py, d, n, valid = _guide_surface(depth, normals, out_size, background)
    r_px = radius * cam[0] / np.where(is_sky(d, background), 1.0, d)
    d = np.where(valid, d, 1.0)
    p = view_pos(px, py, d, cam)
    v = -p / np.linalg.norm(p, axis=-1, keepdims=True)
    rot, jitter = _slice_noise(x, y, salt, seed)
    for s in range(slices):
        sl = _slice(v, n, np.pi * (s + rot) / slices)
        occluded = np.zeros(d.shape + (sectors,), bool)
        for sgn in (1.0, -1.0):
            for ok, sp, cx, cy in _slice_march(depth, px, py, sgn * sl.omega, r_px, jitter, steps, cam, background):
                delta = sp - p
                dist2 = np.sum(delta * delta, axis=-1)
                ok &= (dist2 >= 1e-12) & (dist2 <= radius * radius)
                hit = ok[..., None] & _sample_sectors(delta, dist2, v, sl, sgn, thickness, radius, sectors)
                if on_sample is not None:
                    on_sample(sl, hit, hit & ~occluded, delta, cx, cy, ok)
                occluded |= hit
        yield valid, r_px, sl, occluded


def gtao_bitmask(depth, normals, cam, radius, thickness, slices, steps, intensity, background=1e9, seed=0,
                 out_size=None, sectors=32):
    """Visibility-bitmask AO (Therrien et al. 2023; the rule in ssao.cl's header), written from the rule: GTAO's
    slices and samples; each slice's hemisphere in ``sectors`` sectors of equal cosine-weighted measure; a sample
    within the AO distance occludes the sectors between the angles, in the slice plane, of its front S and its back
    B = S - thickness V (cut at the AO distance); the slice's visibility is its free share of the measure."""
    total = unoccluded = 0.0
    for valid, r_px, sl, occluded in _bitmask_slices(depth, normals, cam, radius, thickness, slices, steps, background,
                                                     seed, out_size, 1, sectors):
        valid = valid & (r_px >= 1.0)  # (below a pixel the AO distance is not sampled: visibility 1)
        keep = (sl.np_len >= 1e-6) & (sl.u > 1e-6)
        free = sectors - occluded.sum(axis=-1)
        total = total + np.where(keep, sl.np_len * sl.u * free / sectors, 0.0)
        unoccluded = unoccluded + np.where(keep, sl.np_len * sl.u, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        vis = np.clip(1.0 - intensity * (1.0 - total / unoccluded), 0.0, 1.0)
    return np.where(valid & (unoccluded > 0), vis, 1.0)


def ssgi_bitmask(color, depth, normals, cam, radius, thickness, slices, steps, background=1e9, seed=0,
                 out_size=None, sectors=32):
    """Bitmask SSGI (ssgi.cl's rule): gtao_bitmask's slices, samples and sectors; along each side, nearest
    first, the sectors a sample is the first to occlude see its colour when its surface faces the pixel; a
    slice's light weighs np_len u, as its visibility does in gtao_bitmask. Output (H, W, 4): (light, 1), sky 0."""
    color, nrm = np.asarray(color, np.float64), unit_normals(normals)
    slice_light = []

    def gather(sl, hit, newly, delta, cx, cy, ok):
        faces = np.sum(_lookup(nrm, cx, cy) * delta, axis=-1) < 0
        slice_light[-1] += np.where((faces & ok)[..., None], _lookup(color, cx, cy)[..., :3] *
                                    newly.sum(axis=-1)[..., None], 0.0)

    light = unoccluded = 0.0
    slice_light.append(0.0)
    for valid, _r, sl, _occ in _bitmask_slices(depth, normals, cam, radius, thickness, slices, steps, background, seed,
                                               out_size, 2, sectors, on_sample=gather):
        keep = valid & (sl.np_len >= 1e-6) & (sl.u > 1e-6)
        light = light + np.where(keep[..., None], slice_light[-1] * (sl.np_len * sl.u / sectors)[..., None], 0.0)
        unoccluded = unoccluded + np.where(keep, sl.np_len * sl.u, 0.0)
        slice_light.append(0.0)
    surface = _guide_surface(np.asarray(depth, np.float64), normals, out_size, background)[-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        light = np.where((unoccluded > 0)[..., None], light / np.maximum(unoccluded, 1e-300)[..., None], 0.0)
    out = np.zeros(surface.shape + (4,))
    out[..., :3] = np.where(surface[..., None], light, 0.0)
    out[..., 3] = surface
    return out


def _blur_guides(oh, ow, depth, normals, background):
    """Per pixel of an (oh, ow) blur image: the depth and unit normal of the full-res pixel it stands for, and
    whether that is sky (or has no normal)."""
    depth = np.asarray(depth, np.float64)
    h, w = depth.shape
    _, _, _, _, gx, gy = guide_pixels(ow, oh, w, h)
    z = depth[gy, gx]
    n = unit_normals(normals)[gy, gx]
    return z, n, is_sky(z, background) | (np.sum(n * n, axis=-1) == 0)


def bilateral_separable(src, depth, normals, radius, depth_k=0.05, depth_hard=False, normal_pow=8, mode=0,
                        background=1e9):
    """The separable blur: :func:`bilateral` restricted to the row through each pixel, then to the column
    through each pixel of that result (bilateral.cl, bilateral_blur_1d)."""
    kw = dict(depth_k=depth_k, depth_hard=depth_hard, normal_pow=normal_pow, mode=mode, background=background)
    rows = bilateral(src, depth, normals, radius, axis="x", **kw)
    return bilateral(rows, depth, normals, radius, axis="y", **kw)


def bilateral(src, depth, normals, radius, depth_k=0.05, depth_hard=False, normal_pow=8, mode=0,
              background=1e9, axis=None):
    """The guided blur: spatial Gaussian (sigma = max(radius/2, 0.5)) x depth term x max(dot, 0)^pow.

    mode 0: scalar, sky keeps its value; 1: RGB, alpha kept, sky -> 0; 2: (rgb, conf), rgb weighted by conf.
    src (h, w[, 4]) may be lower resolution than the guides (each pixel stands for the full-res pixel under
    its centre).
    """
    src = np.asarray(src, np.float64)
    scalar = src.ndim == 2
    if scalar:
        src = src[..., None]
    oh, ow = src.shape[:2]
    z, n, sky = _blur_guides(oh, ow, depth, normals, background)
    sigma = max(0.5 * radius, 0.5)
    acc = np.zeros_like(src)
    wsum = np.zeros((oh, ow))
    csum = np.zeros((oh, ow))
    zc = np.where(sky, 1.0, z)
    span = range(-radius, radius + 1)
    offsets = [(dy, dx) for dy in span for dx in span]
    if axis is not None:  # one row (axis "x") or one column ("y") of the square
        offsets = [(dy, dx) for dy, dx in offsets if (dy == 0 if axis == "x" else dx == 0)]
    for dy, dx in offsets:
        if True:
            qy, qx = np.mgrid[0:oh, 0:ow]
            qy, qx = qy + dy, qx + dx
            inside = (qx >= 0) & (qy >= 0) & (qx < ow) & (qy < oh)
            qyc, qxc = np.clip(qy, 0, oh - 1), np.clip(qx, 0, ow - 1)
            zq = z[qyc, qxc]
            ok = inside & ~is_sky(zq, background)
            dz = np.abs(np.where(ok, zq, 0.0) - zc)
            if depth_hard:
                wd = (dz <= depth_k * zc).astype(np.float64)
            else:
                wd = np.exp(-dz / (depth_k * zc))
            wn = np.maximum(np.sum(n[qyc, qxc] * n, axis=-1), 0.0) ** normal_pow
            wgt = np.where(ok, np.exp(-(dx * dx + dy * dy) / (2 * sigma * sigma)) * wd * wn, 0.0)
            v = src[qyc, qxc]
            if mode == 2:
                acc[..., :3] += (wgt * v[..., 3])[..., None] * v[..., :3]
                csum += wgt * v[..., 3]
                acc[..., 3] += wgt * v[..., 3]
            else:
                acc += wgt[..., None] * v
            wsum += wgt
    out = np.where(sky[..., None], _sky_value(src, mode), _blur_result(acc, wsum, csum, src, mode))
    return out[..., 0] if scalar else out


def _blur_result(acc, wsum, csum, src, mode):
    """The blurred value from the weighted sums (bilateral.cl, bilateral_result): mode 0 the mean, 1 the mean
    with src's alpha, 2 colour over the confidence-weighted sum and confidence over the plain one (0 where src's
    own confidence is 0)."""
    ws = np.where(wsum > 0, wsum, 1.0)[..., None]
    if mode == 0:
        return acc / ws
    if mode == 1:
        out = acc / ws
        out[..., 3] = src[..., 3]
        return out
    out = np.empty_like(src)
    cs = np.where(csum > 0, csum, 1.0)
    out[..., :3] = np.where((csum > 0)[..., None], acc[..., :3] / cs[..., None], 0.0)
    out[..., 3] = np.where(src[..., 3] > 0, acc[..., 3] / ws[..., 0], 0.0)  # a miss stays a miss
    return out


def _sky_value(src, mode):
    """What a sky centre becomes: its value (mode 0), only its alpha (1), 0 (2)."""
    if mode == 0:
        return src
    keep = np.zeros_like(src)
    if mode == 1:
        keep[..., 3] = src[..., 3]
    return keep


def bilateral_edge_weights(oh, ow, depth, normals, depth_k=0.05, depth_hard=False, normal_pow=8, background=1e9):
    """The edges of the edge blur (bilateral.cl, bilateral_edge_weights) on an (oh, ow) image over the guides:
    (ex, ey, sky), ex[y, x] the weight between (x, y) and (x + 1, y), ey to (x, y + 1), both rounded to float16
    as they are stored; 0 where either pixel is sky or outside."""
    z, n, sky = _blur_guides(oh, ow, depth, normals, background)

    def pair(za, na, sa, zb, nb, sb):
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            zm = np.minimum(za, zb)
            dz = np.abs(za - zb)
            wd = (dz <= depth_k * zm).astype(np.float64) if depth_hard else np.exp(-dz / (depth_k * zm))
            wn = np.maximum(np.sum(na * nb, axis=-1), 0.0) ** normal_pow
            return np.where(sa | sb, 0.0, wd * wn)

    ex = np.zeros((oh, ow))
    ey = np.zeros((oh, ow))
    ex[:, :-1] = pair(z[:, :-1], n[:, :-1], sky[:, :-1], z[:, 1:], n[:, 1:], sky[:, 1:])
    ey[:-1] = pair(z[:-1], n[:-1], sky[:-1], z[1:], n[1:], sky[1:])
    f16 = lambda a: a.astype(np.float16).astype(np.float64)  # noqa: E731
    return f16(ex), f16(ey), sky


def bilateral_edges(src, depth, normals, radius, depth_k=0.05, depth_hard=False, normal_pow=8, mode=0,
                    background=1e9):
    """The edge blur (bilateral_edges): along each row, then each column of that result, tap c + i weighs
    exp(-i^2 / (2 sigma^2)) (sigma = max(radius / 2, 0.5)) times the product of the edges between c and c + i
    (:func:`bilateral_edge_weights`). Modes and sky as in :func:`bilateral`."""
    src = np.asarray(src, np.float64)
    scalar = src.ndim == 2
    if scalar:
        src = src[..., None]
    oh, ow = src.shape[:2]
    ex, ey, sky = bilateral_edge_weights(oh, ow, depth, normals, depth_k, depth_hard, normal_pow, background)
    sigma = max(0.5 * radius, 0.5)

    def along(img, e, axis):
        img = np.moveaxis(img, axis, 1)  # the blur's axis as axis 1
        e = np.moveaxis(e, axis, 1)
        n = img.shape[1]
        acc = img.copy() if mode != 2 else np.concatenate([img[..., :3] * img[..., 3:], img[..., 3:]], -1)
        wsum = np.ones(img.shape[:2])
        csum = img[..., 3].copy() if mode == 2 else None
        for sign in (1, -1):
            path = np.ones(img.shape[:2])
            for i in range(1, radius + 1):
                # the edge crossed going from c + sign (i - 1) to c + sign i, zero beyond the frame
                idx = np.arange(n) + (sign * (i - 1) if sign > 0 else -i)
                ok = (idx >= 0) & (idx < n) & (np.arange(n) + sign * i >= 0) & (np.arange(n) + sign * i < n)
                ec = np.where(ok[None, :], e[:, np.clip(idx, 0, n - 1)], 0.0)
                path = path * ec
                q = np.clip(np.arange(n) + sign * i, 0, n - 1)
                wgt = np.exp(-i * i / (2 * sigma * sigma)) * path
                v = img[:, q]
                if mode == 2:
                    acc[..., :3] += (wgt * v[..., 3])[..., None] * v[..., :3]
                    acc[..., 3] += wgt * v[..., 3]
                    csum += wgt * v[..., 3]
                else:
                    acc += wgt[..., None] * v
                wsum += wgt
        return np.moveaxis(_blur_result(acc, wsum, csum, img, mode), 1, axis)

    rows = np.where(sky[..., None], _sky_value(src, mode), along(src, ex, 1))
    out = np.where(sky[..., None], _sky_value(rows, mode), along(rows, ey, 0))
    return out[..., 0] if scalar else out


def ssgi(color, depth, normals, cam, radius, thickness, ray_count, max_steps, background=1e9, seed=0,
         out_size=None):
    """Average incoming light over cosine-weighted rays (stratified as in ssgi.cl), front-facing hits only."""
    color = np.asarray(color, np.float64)
    depth = np.asarray(depth, np.float64)
    h, w = depth.shape
    ow, oh = out_size or ((w + 1) // 2, (h + 1) // 2)
    x, y, px, py, gx, gy = guide_pixels(ow, oh, w, h)
    nfull = unit_normals(normals)
    d = depth[gy, gx]
    n = nfull[gy, gx]
    valid = ~is_sky(d, background) & (np.sum(n * n, axis=-1) > 0)
    p = view_pos(px, py, np.where(valid, d, 1.0), cam)
    t, b = basis(n, np.broadcast_to([1.0, 0.0, 0.0], n.shape))
    hh = hash4(x, y, 0, seed)
    h1, h2 = u01(hh), u01(lowbias32(hh ^ np.uint64(0x68E31DA4)))
    step = radius / max_steps
    light = np.zeros((oh, ow, 3))
    for k in range(ray_count):
        u1 = (k + h1) / ray_count
        u2 = h2 + k * 0.618034
        u2 -= np.floor(u2)
        r, phi = np.sqrt(u1), 2 * np.pi * u2
        dr = (t * (r * np.cos(phi))[..., None] + b * (r * np.sin(phi))[..., None]
              + n * np.sqrt(np.maximum(1 - u1, 0))[..., None])
        active = valid.copy()
        for s in range(1, max_steps + 1):
            q = p + dr * (step * s)
            active &= q[..., 2] < -1e-6
            qx, qy = project(np.where(active[..., None], q, [0.0, 0.0, -1.0]), cam)
            active &= _inside(qx, qy, w, h)
            sd = _lookup(depth, qx, qy)
            rd = -q[..., 2]
            with np.errstate(invalid="ignore"):
                hit = active & ~is_sky(sd, background) & (rd > sd * 1.001) & (rd - sd < thickness)
            nh = _lookup(nfull, qx, qy)
            front = hit & (np.sum(nh * dr, axis=-1) < 0)
            light += np.where(front[..., None], _lookup(color, qx, qy)[..., :3], 0.0)
            active &= ~hit
    out = np.zeros((oh, ow, 4))
    out[..., :3] = np.where(valid[..., None], light / ray_count, 0.0)
    out[..., 3] = valid
    return out


def latlong_sample(env, d):
    """Bilinear sample of a lat-long map (world +Y up, u = 0.5 + atan2(x, -z) / 2 pi, v = acos(y) / pi;
    wrap in u, clamp in v) along directions d (..., 3)."""
    env = np.asarray(env, np.float64)
    h, w = env.shape[:2]
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    u = 0.5 + np.arctan2(d[..., 0], -d[..., 2]) / (2 * np.pi)
    v = np.arccos(np.clip(d[..., 1], -1, 1)) / np.pi
    x, y = u * w - 0.5, v * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    x0 = x0.astype(int) % w
    x1 = (x0 + 1) % w
    ya, yb = np.clip(y0.astype(int), 0, h - 1), np.clip(y0.astype(int) + 1, 0, h - 1)
    top = env[ya, x0] + (env[ya, x1] - env[ya, x0]) * fx
    bot = env[yb, x0] + (env[yb, x1] - env[yb, x0]) * fx
    return top + (bot - top) * fy


def ssr(color, depth, normals, cam, max_steps, stride, max_distance, thickness, fade_start, fade_end,
        background=1e9, env=None, c2w=None, out_size=None):
    """(hit colour, confidence) per ssr.cl's rules: screen-space march of the reflected ray, bisection,
    back faces rejected, edge and length fades; with an environment map ``env`` (lat-long, in the world of
    the row-major 4x4 ``c2w``), (conf * hit + (1 - conf) * env(c2w r), 1) on every camera-facing surface.
    ``out_size`` (half resolution): each pixel marches from its centre's full-res position, with the
    G-buffer pixel under it."""
    color = np.asarray(color, np.float64)
    depth = np.asarray(depth, np.float64)
    h, w = depth.shape
    ow, oh = out_size or (w, h)
    _, _, px, py, x, y = guide_pixels(ow, oh, w, h)  # x, y: the full-res pixel each ray starts in
    n_full = unit_normals(normals)
    n = n_full[y, x]
    d = depth[y, x]
    h, w = oh, ow  # the output's shape from here on; the frame's size is fw, fh
    fw, fh = depth.shape[1], depth.shape[0]
    p = view_pos(px, py, np.where(is_sky(d, background), 1.0, d), cam)
    v = p / np.linalg.norm(p, axis=-1, keepdims=True)
    ndv = np.sum(n * v, axis=-1)
    valid = ~is_sky(d, background) & (np.sum(n * n, axis=-1) > 0) & (ndv < 0)
    r = v - 2 * ndv[..., None] * n
    length = np.full((h, w), float(max_distance))
    with np.errstate(divide="ignore", invalid="ignore"):
        length = np.where(r[..., 2] > 0, np.minimum(length, 0.99 * -p[..., 2] / r[..., 2]), length)
    e = p + r * length[..., None]
    ex, ey = project(e, cam)
    dpx, dpy = ex - px, ey - py
    tmax = np.ones((h, w))
    with np.errstate(divide="ignore", invalid="ignore"):
        tmax = np.where(dpx > 0, np.minimum(tmax, (fw - 1e-3 - px) / dpx), tmax)
        tmax = np.where(dpx < 0, np.minimum(tmax, -px / dpx), tmax)
        tmax = np.where(dpy > 0, np.minimum(tmax, (fh - 1e-3 - py) / dpy), tmax)
        tmax = np.where(dpy < 0, np.minimum(tmax, -py / dpy), tmax)
    plen = np.hypot(dpx, dpy)
    valid &= plen * tmax >= stride * 0.5
    plen = np.where(valid, plen, 1.0)
    dt = np.maximum(stride / plen, tmax / max_steps)  # the whole clipped segment within max_steps
    inv0 = 1.0 / np.where(valid, d, 1.0)
    inv1 = 1.0 / np.where(valid, -e[..., 2], 1.0)
    steps = np.minimum(max_steps, np.ceil(tmax / dt)).astype(int)

    def behind(tt):
        sx, sy = px + dpx * tt, py + dpy * tt
        sd = _lookup(depth, sx, sy)
        rd = 1.0 / (inv0 + (inv1 - inv0) * tt)
        own = (np.clip(np.floor(sx), 0, fw - 1) == x) & (np.clip(np.floor(sy), 0, fh - 1) == y)
        with np.errstate(invalid="ignore"):
            return ~own & ~is_sky(sd, background) & (rd > sd * 1.001), rd, sd, sx, sy

    def last_on(a, b, sd_a):
        # the last point of (a, b) on the surface of stored depth sd_a: not sky, within thickness behind it
        for _ in range(6):
            mid = 0.5 * (a + b)
            sm = _lookup(depth, px + dpx * mid, py + dpy * mid)
            with np.errstate(invalid="ignore"):
                on = ~is_sky(sm, background) & (sm - sd_a <= thickness)
            a, b = np.where(on, mid, a), np.where(on, b, mid)
        return a

    active = valid.copy()
    found = np.zeros((h, w), bool)
    front = np.ones((h, w), bool)  # the previous step was in front of the depth buffer
    sd_prev = np.where(valid, d, 1.0)  # the previous step's stored depth
    t_hit = np.zeros((h, w))
    for s in range(1, int(steps.max(initial=0)) + 1):
        active &= s <= steps
        if not active.any():
            break
        t = np.minimum(s * dt, tmax)
        bh, rd, sd, _, _ = behind(t)
        from_front = front.copy()
        front = np.where(active, ~bh, front)
        # from behind the thickness is tested at the step (the hit); from in front, at the bisected crossing
        cand = active & bh & (from_front | (rd - sd < thickness))
        # in front at both steps but off the surface the last one was on: a crossing where the ray is last on it
        with np.errstate(invalid="ignore"):
            exits = (active & ~bh & from_front & ~is_sky(sd_prev, background)
                     & (is_sky(sd, background) | (sd - sd_prev > thickness)))
        a = last_on(t - dt, t, sd_prev)
        exit_hit = exits & behind(a)[0]
        cand |= exit_hit
        sd_prev = np.where(active, sd, sd_prev)
        lo, hi = np.maximum(t - dt, 0.0), np.where(exit_hit, a, t)
        for _ in range(6):
            mid = 0.5 * (lo + hi)
            bm = behind(mid)[0]
            hi = np.where(bm, mid, hi)
            lo = np.where(bm, lo, mid)
        hi = np.where(from_front, hi, t)  # from behind: the step itself
        sl = behind(lo)[2]
        _, rdh, sdh, _, _ = behind(hi)
        with np.errstate(invalid="ignore"):
            cand &= ~from_front | (rdh - sdh < thickness)  # else it passed behind: marching on
            # in at a silhouette (the depth before the crossing farther by more than thickness, or sky): it hits
            # the object's hidden side - the march stops with no hit
            silhouette = from_front & (is_sky(sl, background) | (sl - sdh > thickness))
        hit = cand & ~silhouette
        t_hit = np.where(hit, hi, t_hit)
        found |= hit
        active &= ~cand
    _, rd, sd, sx, sy = behind(t_hit)
    nh = _lookup(n_full, sx, sy)
    found &= np.sum(nh * r, axis=-1) < 0
    edge_x = np.maximum(np.abs(2 * sx / fw - 1), np.abs(2 * sy / fh - 1))
    if fade_end > fade_start:
        edge = 1 - smoothstep(fade_start, fade_end, edge_x)
    else:
        edge = (edge_x < fade_start).astype(np.float64)
    dist = np.linalg.norm(view_pos(sx, sy, rd, cam) - p, axis=-1)
    fade = 1 - smoothstep(0.5 * max_distance, max_distance, dist)
    out = np.zeros((h, w, 4))
    # the hit's colour: bilinear over the four pixels around it on its surface (depth within thickness of sd)
    bx, by = np.floor(sx - 0.5), np.floor(sy - 0.5)
    fx, fy = sx - 0.5 - bx, sy - 0.5 - by
    csum, wsum = np.zeros((h, w, 3)), np.zeros((h, w))
    for kx, ky in ((0, 0), (1, 0), (0, 1), (1, 1)):
        tx = np.clip((bx + kx).astype(np.int64), 0, fw - 1)
        ty = np.clip((by + ky).astype(np.int64), 0, fh - 1)
        wk = (fx if kx else 1 - fx) * (fy if ky else 1 - fy)
        td = depth[ty, tx]
        with np.errstate(invalid="ignore"):
            same = ~is_sky(td, background) & (np.abs(td - sd) <= thickness)
        csum += np.where(same[..., None], wk[..., None] * color[ty, tx, :3], 0.0)
        wsum += np.where(same, wk, 0.0)
    hit_colour = np.where((wsum > 1e-3)[..., None], csum / np.maximum(wsum, 1e-300)[..., None],
                          _lookup(color, sx, sy)[..., :3])
    out[..., :3] = np.where(found[..., None], hit_colour, 0.0)
    cover = np.clip(2 * wsum - 1.0, 0.0, 1.0)  # the silhouette fade: 0 on the edge, 1 at the edge pixel's centre
    out[..., 3] = np.where(found, edge * fade * cover, 0.0)
    if env is not None:
        rot = np.asarray(c2w, np.float64).reshape(4, 4)[:3, :3]
        sky = latlong_sample(env, r @ rot.T)[..., :3]
        facing = ~is_sky(d, background) & (np.sum(n * n, axis=-1) > 0) & (ndv < 0)
        conf = out[..., 3:4]
        out[..., :3] = np.where(facing[..., None], conf * out[..., :3] + (1 - conf) * sky, out[..., :3])
        out[..., 3] = np.where(facing, 1.0, out[..., 3])
    return out


def depth_aware_upsample(src, depth, background=1e9):
    """Joint bilateral upsample to depth's size: the 4 bilinear taps x exp(-|d_tap - d| / (0.05 d)), d_tap the
    full-res depth the low-res pixel stands for, sky taps 0; plain bilinear where all weights vanish."""
    from tests.reference.image import bilinear_resample

    src = np.asarray(src, np.float64)
    if src.ndim == 2:
        src = src[..., None]
    depth = np.asarray(depth, np.float64)
    h, w = depth.shape
    sh, sw = src.shape[:2]
    if (sh, sw) == (h, w):
        return src
    _, _, _, _, gx, gy = guide_pixels(sw, sh, w, h)
    dlow = depth[gy, gx]
    y, x = np.mgrid[0:h, 0:w]
    sx = (x + 0.5) * sw / w - 0.5
    sy = (y + 0.5) * sh / h - 0.5
    x0, y0 = np.floor(sx).astype(int), np.floor(sy).astype(int)
    fx, fy = sx - x0, sy - y0
    acc = np.zeros((h, w, src.shape[2]))
    wsum = np.zeros((h, w))
    for j in (0, 1):
        for i in (0, 1):
            tx, ty = np.clip(x0 + i, 0, sw - 1), np.clip(y0 + j, 0, sh - 1)
            dt = dlow[ty, tx]
            wb = (fx if i else 1 - fx) * (fy if j else 1 - fy)
            with np.errstate(invalid="ignore", over="ignore"):
                wd = np.where(is_sky(dt, background), 0.0, np.exp(-np.abs(np.where(is_sky(dt, background), 0, dt) - depth)
                                                                   / (0.05 * depth)))
            wgt = np.nan_to_num(wb * wd)
            acc += wgt[..., None] * src[ty, tx]
            wsum += wgt
    plain = bilinear_resample(src, w, h)
    return np.where((wsum < 1e-6)[..., None], plain, acc / np.where(wsum < 1e-6, 1.0, wsum)[..., None])


def normals_from_depth(depth, cam, background=1e9):
    """Per axis, the neighbour with the closer depth gives the tangent; n = cross(dx, dy) facing the camera."""
    depth = np.asarray(depth, np.float64)
    h, w = depth.shape
    y, x = np.mgrid[0:h, 0:w]
    sky = is_sky(depth, background)
    dc = np.where(sky, 1.0, depth)
    p = view_pos(x + 0.5, y + 0.5, dc, cam)

    def tangent(ox, oy):
        best = np.full((h, w), np.inf)
        tan = np.zeros((h, w, 3))
        found = np.zeros((h, w), bool)
        for sgn in (-1, 1):
            qx, qy = x + sgn * ox, y + sgn * oy
            inside = (qx >= 0) & (qy >= 0) & (qx < w) & (qy < h)
            qxc, qyc = np.clip(qx, 0, w - 1), np.clip(qy, 0, h - 1)
            dq = depth[qyc, qxc]
            ok = inside & ~is_sky(dq, background)
            with np.errstate(invalid="ignore"):
                diff = np.where(ok, np.abs(dq - dc), np.inf)
            better = ok & (diff < best)
            q = view_pos(qxc + 0.5, qyc + 0.5, np.where(ok, dq, 1.0), cam)
            tan = np.where(better[..., None], (q - p) if sgn > 0 else (p - q), tan)
            best = np.where(better, diff, best)
            found |= ok
        return found, tan

    fx_, tx = tangent(1, 0)
    fy_, ty = tangent(0, 1)
    c = -p / np.linalg.norm(p, axis=-1, keepdims=True)
    cr = np.cross(tx, ty)
    l2 = np.sum(cr * cr, axis=-1, keepdims=True)
    both = (fx_ & fy_)[..., None]
    nn = np.where(both & (l2 > 0), cr / np.sqrt(np.where(l2 > 0, l2, 1.0)), c)
    flip = np.sum(nn * p, axis=-1) > 0
    nn = np.where((both[..., 0] & flip)[..., None], -nn, nn)
    out = np.zeros((h, w, 4))
    out[..., :3] = np.where(sky[..., None], 0.0, nn)
    return out
