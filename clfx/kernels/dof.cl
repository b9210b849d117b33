/* dof.cl - DepthOfFieldPass: signed circle of confusion, then a scatter-as-gather bokeh blur.
 *
 * Kernels:
 *   dof_coc     depth -> coc (1 ch float32, signed radius in px, negative = nearer than focus).
 *     mode 0 (depth):    coc = sign(z - f) * clamp((|z - f| - range/2) / range, 0, 1) * max_r
 *     mode 1 (physical): thin lens, diameter on the sensor A F |z - f| / (z (f - F)) with A = F / N, in
 *                        pixels (/ sensor_h * height); coc = sign(z - f) * min(diameter / 2, max_r).
 *                        F, sensor_h and z in the same units (the host converts mm to scene metres).
 *     mode 2 (tilt-shift): screen coords u, v in [-1, 1] (v = -1 at the top), distance to the band
 *                        d = |-sin(a) u + cos(a) v - centre|; coc = clamp((d - 0.15) / 0.5, 0, 1) * amount * max_r
 *                        (positive: everything is treated as one far layer).
 *     Sky (depth not finite, <= 0, >= background) is infinitely far: mode 0 gives +max_r, mode 1 the limit.
 *   dof_downsample  scene_color, coc -> a chain of DOF_MIPS levels (half, quarter ... 1/32; packed in one
 *                   buffer, level 1 first): 2x2 mean colour, mean luma * emphasis (in .w) and the CoC
 *                   min/max of each texel.
 *   dof_quad    mipcoc -> mipquad: for each texel (x, y) of a level the CoC min/max over the four texels a
 *               bilinear tap with (x, y) as its top-left texel reads ((x, y) .. (x + 1, y + 1), clamped to the
 *               level), so that the gather checks a tap's footprint with one read instead of four.
 *   dof_gather  scene_color, coc, mips -> scene_color (new version); alpha is passed through. With
 *               depth_of_field.half_resolution it runs over a half-size image instead (each pixel gathering
 *               around its centre's full-res position; taps, CoC and mips as below) into dof_half, whose .w
 *               is the disc radius R, and
 *   dof_composite  scene_color, coc, dof_half -> scene_color puts it together (see the kernel).
 *     1. Disc radius R = |coc_c|, raised to |coc_t| for every probe tap t of a max_r disc that is in front
 *        of the centre (coc_t < coc_c) and whose |coc_t| reaches it: blurred foreground spreads over.
 *        (dof_tile_min and dof_tile_near give each 16x16 tile the smallest CoC any of its probe taps can read;
 *        where that is not below -R, no tap can raise R and the probe is skipped: the same result.)
 *     2. n golden-angle taps (the host's unit disc: angle i * 2.39996323, radius sqrt((i + 0.5) / n);
 *        rotated by rot and scaled by R) at the nearest pixel,
 *        rot = 2 pi u01(hash(x, y, seed)) per pixel (the probe taps too), which turns the spiral's pattern
 *        into fine noise.
 *        A tap counts with coverage clamp(e - dist + 0.5, 0, 1), where e = |coc_t| for taps in front of
 *        the centre and min(|coc_t|, |coc_c|) for taps behind it (so a sharp foreground never takes in
 *        blurred background, and background never takes in sharp foreground: no halos either way).
 *        The near layer is kept apart: the taps in front of the centre (for a blurred near-field centre,
 *        coc < -0.5: the centre and every near-field tap, while taps in focus or far count whole, as what shows
 *        through) cover the share alpha = min(their coverage / (n + 1), 1) of the disc; the result is
 *        alpha * near + (1 - alpha) * rest, each averaged over its own taps with its own emphasis normalisation
 *        (where every tap counts fully this is the plain average). A blurred foreground's edge over a sharp
 *        background so falls from 1 inside to 1/2 at the edge and 0 at R outside, as a lens blurs it.
 *     3. Taps are about s = R sqrt(pi / n) px apart, so a tap stands for that much area: it reads its colour
 *        between the mip levels floor(log2 s) and the next (bilinear in each, linear between them by the
 *        fraction of log2 s; level 0 is the full-res pixel), which integrates small highlights into smooth,
 *        filled discs instead of scattered dots - where the four texels hold one CoC (max - min <=
 *        max(1, R / 4)); a level that does not gives way to the full-res pixel (depth edges: no mixing).
 *        The centre tap is read at the levels of its own |coc|'s spacing (a sharp pixel under a blurred
 *        foreground's spread stays sharp).
 *     4. Bokeh emphasis shapes a highlight's disc without changing its energy: a tap of luma above
 *        bokeh_threshold is weighted 1 + a (2 rho^2 - m), rho = |u| its unit-disc radius and m the
 *        coverage-weighted mean of 2 rho^2 over the taps that count at this pixel (1 when all do),
 *        a = min(bokeh_intensity, 1) * clamp(luma - bokeh_threshold, 0, 1) / 2 (for a mip tap: its mean of
 *        luma * a over its mean luma, the emphasis of the light it holds), a profile that integrates to 1
 *        over the covered disc (a brighter rim, a dimmer centre), so a highlight's summed energy stays what it
 *        was: out = sum cover * (1 + a_t (2 rho_t^2 - m)) * colour_t / sum cover, the centre a tap at
 *        rho = 0 with coverage 1. A constant image stays constant.
 *     R < 0.5 px leaves the pixel exactly unchanged.
 *
 *   The highlight layer (depth_of_field.highlight_scatter): a gather of n taps under-samples a highlight much
 *   smaller than the taps' spacing, and its disc comes out speckled. Such highlights are taken out of the
 *   picture the gather reads and spread exactly, as discs, afterwards:
 *   dof_highlight_split  scene_color, coc -> dof_base: a pixel of luma L with |coc| >= DOF_HL_MIN_R whose L
 *               exceeds T = max(bokeh_threshold, DOF_HL_RATIO * the mean luma of the 16 pixels of the ring
 *               two pixels away (the 5x5 square less the 3x3 one)) is scaled to luma T; every other pixel is
 *               copied. The excess scene - base is the highlight.
 *   dof_highlight_list  per 16x16 tile, in raster order: the first DOF_HL_CAP highlights go on the tile's
 *               list (centre, signed CoC, emphasis a; excess / its disc's weight sum); any further one is put
 *               back into dof_base whole (the gather blurs it as before). hlcount holds minus the count, so
 *               that dof_tile_near gives minus the most any tile within reach holds.
 *   The gather (and the mips) then read dof_base, and
 *   dof_scatter  adds to each output pixel p, for every listed highlight q within reach,
 *               excess_q * cover * (1 + a (2 rho^2 - 1)) / N(R, a): cover = clamp(e - |p - q| + 0.5, 0, 1) with
 *               R = |coc_q| and e the gather's rule (R where q is in front of p, else min(R, |coc_p|)),
 *               rho = |p - q| / R, and N the sum of the same weights over the whole disc (the host's table of
 *               A0(R) = sum cover, A2(R) = sum cover 2 rho^2 at 1/8 px steps: N = A0 + a (A2 - A0)), so an
 *               unoccluded highlight keeps its energy exactly and its disc is as smooth as the pixel grid.
 *     visualize 1: CoC as colour (far red, near blue, in focus black); 2: tilt-shift band (blur fraction
 *     as a red tint over the image).
 */
#include "clfx_image.h"
#include "clfx_color.h"
#include "clfx_view.h"

#ifndef SRC_CH  /* what the gather reads: scene_color itself, or dof_base (float4) with the highlight layer */
#define SRC_CH SCENE_CH
#define SRC_HALF SCENE_HALF
#endif

/* depth -> coc */
__kernel void dof_coc(__global const float* restrict depth, int w, int h, __global float* restrict coc,
                      int mode, float focus, float range, float max_r, float aperture_focal, float focal,
                      float px_per_unit, float tilt_angle, float tilt_center, float tilt_amount, float background)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int i = y * w + x;
    float c;
    if (mode == 2) {
        float u = ((float)x + 0.5f) / (float)w * 2.0f - 1.0f;
        float v = ((float)y + 0.5f) / (float)h * 2.0f - 1.0f;
        float d = fabs(-sin(tilt_angle) * u + cos(tilt_angle) * v - tilt_center);
        c = clamp((d - 0.15f) / 0.5f, 0.0f, 1.0f) * tilt_amount * max_r;
    } else {
        float z = depth[i];
        int sky = clfx_is_sky(z, background);
        if (mode == 0) {
            c = sky ? max_r : sign(z - focus) * clamp((fabs(z - focus) - 0.5f * range) / range, 0.0f, 1.0f) * max_r;
        } else {
            /* diameter on the sensor, in px; the sky is the z -> infinity limit A F / (f - F) */
            float dia = sky ? aperture_focal / (focus - focal)
                            : aperture_focal * fabs(z - focus) / (z * (focus - focal));
            c = (sky ? 1.0f : sign(z - focus)) * fmin(0.5f * dia * px_per_unit, max_r);
        }
    }
    coc[i] = c;
}

#define DOF_MIPS 5

/* The bokeh emphasis a of a colour: min(intensity, 1) * clamp(luma - threshold, 0, 1) / 2 (at most a rim three
 * times as bright as the centre: a = 1 would leave a ring with a black centre). */
inline float dof_emphasis(float3 c, float threshold, float intensity)
{
    return 0.5f * fmin(intensity, 1.0f) * clamp(clfx_luma(c) - threshold, 0.0f, 1.0f);
}

/* Width of level l (1..DOF_MIPS) of the mip chain of a w-wide frame: repeated ceil halving. */
inline int dof_level_size(int n, int l)
{
    for (int k = 0; k < l; ++k) n = (n + 1) / 2;
    return n;
}

/* Offset of level l in the packed mip buffers (level 1 first). */
inline int dof_level_offset(int w, int h, int l)
{
    int off = 0;
    for (int k = 1; k < l; ++k) off += dof_level_size(w, k) * dof_level_size(h, k);
    return off;
}

/* scene_color, coc (or the level above) -> level `level` of the mip chain: 2x2 mean colour, coc min/max */
__kernel void dof_downsample(__global const uchar* restrict scene, __global const float* restrict coc,
                             __global float4* restrict mips, __global float2* restrict mipcoc, int w, int h,
                             int level, float bokeh_threshold, float bokeh_intensity)
{
    int x = get_global_id(0), y = get_global_id(1);
    int lw = dof_level_size(w, level), lh = dof_level_size(h, level);
    if (x >= lw || y >= lh) return;
    int sw = dof_level_size(w, level - 1), sh = dof_level_size(h, level - 1);
    int src = level == 1 ? 0 : dof_level_offset(w, h, level - 1);
    float4 sum = (float4)(0.0f);
    float cmin = INFINITY, cmax = -INFINITY;
    for (int j = 0; j < 2; ++j) {
        for (int i = 0; i < 2; ++i) {
            int sx = min(2 * x + i, sw - 1), sy = min(2 * y + j, sh - 1);
            float4 c;
            float2 m;
            if (level == 1) {
                c = clfx_load(scene, sy * w + sx, SRC_CH, SRC_HALF);
                c.w = clfx_luma(c.xyz) * dof_emphasis(c.xyz, bokeh_threshold, bokeh_intensity);
                m = (float2)(coc[sy * w + sx]);
            } else {
                c = mips[src + sy * sw + sx];
                m = mipcoc[src + sy * sw + sx];
            }
            sum += c;
            cmin = fmin(cmin, m.x);
            cmax = fmax(cmax, m.y);
        }
    }
    int o = dof_level_offset(w, h, level) + y * lw + x;
    mips[o] = 0.25f * sum;
    mipcoc[o] = (float2)(cmin, cmax);
}

#define DOF_TILE 16

/* coc -> tilemin: the smallest (nearest, most negative) CoC of each DOF_TILE x DOF_TILE tile */
__kernel void dof_tile_min(__global const float* restrict coc, int w, int h, __global float* restrict tilemin,
                           int tw, int th)
{
    int tx = get_global_id(0), ty = get_global_id(1);
    if (tx >= tw || ty >= th) return;
    float m = INFINITY;
    for (int y = ty * DOF_TILE; y < min((ty + 1) * DOF_TILE, h); ++y)
        for (int x = tx * DOF_TILE; x < min((tx + 1) * DOF_TILE, w); ++x) m = fmin(m, coc[y * w + x]);
    tilemin[ty * tw + tx] = m;
}

/* tilemin -> tilenear: the smallest CoC within `reach` tiles (every pixel a probe tap of the tile can read) */
__kernel void dof_tile_near(__global const float* restrict tilemin, int tw, int th, int reach,
                            __global float* restrict tilenear)
{
    int tx = get_global_id(0), ty = get_global_id(1);
    if (tx >= tw || ty >= th) return;
    float m = INFINITY;
    for (int y = max(ty - reach, 0); y <= min(ty + reach, th - 1); ++y)
        for (int x = max(tx - reach, 0); x <= min(tx + reach, tw - 1); ++x) m = fmin(m, tilemin[y * tw + x]);
    tilenear[ty * tw + tx] = m;
}

/* mipcoc -> mipquad of level `level`: the CoC range of the 2x2 texels from (x, y) (dof_mip_sample's footprint) */
__kernel void dof_quad(__global const float2* restrict mipcoc, __global float2* restrict mipquad, int w, int h,
                       int level)
{
    int x = get_global_id(0), y = get_global_id(1);
    int lw = dof_level_size(w, level), lh = dof_level_size(h, level);
    if (x >= lw || y >= lh) return;
    int off = dof_level_offset(w, h, level);
    int x1 = min(x + 1, lw - 1), y1 = min(y + 1, lh - 1);
    float2 m00 = mipcoc[off + y * lw + x], m10 = mipcoc[off + y * lw + x1];
    float2 m01 = mipcoc[off + y1 * lw + x], m11 = mipcoc[off + y1 * lw + x1];
    mipquad[off + y * lw + x] = (float2)(fmin(fmin(m00.x, m10.x), fmin(m01.x, m11.x)),
                                         fmax(fmax(m00.y, m10.y), fmax(m01.y, m11.y)));
}

/* The colour around full-res position q at level l, bilinear, if the four texels hold one CoC (within tol);
 * else 0 (the caller takes the full-res pixel). .w is the mean of luma * emphasis, so that emphasis / luma
 * is the emphasis of what the texels hold, weighted by their light (exact for one highlight in a texel). */
typedef struct { int w, h, off; float scale; } dof_level;

inline dof_level dof_level_of(int w, int h, int l)
{
    dof_level v;
    v.w = dof_level_size(w, l);
    v.h = dof_level_size(h, l);
    v.off = dof_level_offset(w, h, l);
    v.scale = 1.0f / (float)(1 << l);
    return v;
}

/* How the taps of a disc of radius r are read (step 3): n taps lie about r sqrt(pi / n) apart, so between the
 * two mip levels whose texels bracket that spacing (l0 and l0 + 1, t between them; level 0 is the full-res
 * pixel), where the texels' CoC range is within tol = max(1, r / 4). */
typedef struct { dof_level L0, L1; int l0; float t, tol; } dof_reading;

inline dof_reading dof_reading_of(int w, int h, float r, int n)
{
    dof_reading v;
    float lf = clamp(log2(fmax(r * sqrt(3.14159265f / (float)n), 1.0f)), 0.0f, (float)DOF_MIPS);
    v.l0 = (int)floor(lf);
    v.t = lf - (float)v.l0;
    v.L0 = dof_level_of(w, h, max(v.l0, 1));
    v.L1 = dof_level_of(w, h, min(v.l0 + 1, DOF_MIPS));
    v.tol = fmax(1.0f, 0.25f * r);
    return v;
}

inline int dof_mip_sample(__global const float4* mips, __global const float2* mipquad, dof_level L, float2 q,
                          float tol, float4* c)
{
    int lw = L.w, lh = L.h, off = L.off;
    float scale = L.scale;
    float2 u = q * scale - 0.5f;
    float2 f = u - floor(u);
    int x0 = clamp((int)floor(u.x), 0, lw - 1), y0 = clamp((int)floor(u.y), 0, lh - 1);
    int x1 = min(x0 + 1, lw - 1), y1 = min(y0 + 1, lh - 1);
    float2 range = mipquad[off + y0 * lw + x0];  /* min/max over the four texels below */
    if (range.y - range.x > tol) return 0;
    float4 a = mix(mips[off + y0 * lw + x0], mips[off + y0 * lw + x1], f.x);
    float4 b = mix(mips[off + y1 * lw + x0], mips[off + y1 * lw + x1], f.x);
    *c = mix(a, b, f.y);
    return 1;
}

/* Colour and emphasis of a tap at full-res position q (nearest pixel qi): between mip levels l0 (L0) and
 * l0 + 1 (L1) by the fraction t (level 0 is the full-res pixel); a level whose texels do not hold one CoC
 * gives way to the full-res pixel. */
inline float3 dof_tap(__global const uchar* scene, __global const float4* mips, __global const float2* mipquad,
                      dof_level L0, dof_level L1, int l0, float t, float2 q, int qi, float tol, float threshold,
                      float intensity, float* a)
{
    float4 px = (float4)(0.0f), lo, hi;
    int have_px = 0;  /* the full-res pixel is read only when a level needs it */
    if (l0 == 0 || !dof_mip_sample(mips, mipquad, L0, q, tol, &lo)) {
        px = clfx_load(scene, qi, SRC_CH, SRC_HALF);
        px.w = clfx_luma(px.xyz) * dof_emphasis(px.xyz, threshold, intensity);
        have_px = 1;
        lo = px;
    }
    hi = lo;
    if (t > 0.0f && l0 + 1 <= DOF_MIPS && !dof_mip_sample(mips, mipquad, L1, q, tol, &hi)) {
        if (!have_px) {
            px = clfx_load(scene, qi, SRC_CH, SRC_HALF);
            px.w = clfx_luma(px.xyz) * dof_emphasis(px.xyz, threshold, intensity);
        }
        hi = px;
    }
    float4 c = t > 0.0f ? mix(lo, hi, t) : lo;
    *a = c.w / fmax(clfx_luma(c.xyz), 1e-20f);
    return c.xyz;
}

#ifndef HALF_CH  /* the storage of dof_half (the half-resolution gather) */
#define HALF_CH 4
#define HALF_HALF 1
#endif

/* The gather's result at output pixel oi: to scene_color (OUT_*), or to dof_half (HALF_*) */
inline void dof_store(__global uchar* out, int oi, float4 v, int half_out)
{
    if (half_out) clfx_store(out, oi, v, HALF_CH, HALF_HALF);
    else clfx_store(out, oi, v, OUT_CH, OUT_HALF);
}

/* scene_color, coc, mips -> scene_color (full resolution, ow = w), or -> dof_half (half_out: pixel (x, y) of
 * the (ow, oh) image gathers around its centre's full-res position, clfx_full_pos, and stores R in .w) */
__kernel CLFX_SCALAR void dof_gather(__global const uchar* restrict scene, __global const float* restrict coc, int w, int h,
                         __global const float4* restrict mips, __global const float2* restrict mipquad,
                         __global const float* restrict tilenear, __global uchar* restrict out, int ow, int oh,
                         int half_out, __constant float2* disc,
                         int n_taps, float max_r, float bokeh_threshold, float bokeh_intensity, int visualize,
                         uint seed)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= ow || y >= oh) return;
    int oi = y * ow + x;
    float2 pos = clfx_full_pos(x, y, ow, oh, w, h);  /* (x + 0.5, y + 0.5) at full resolution */
    int i = clfx_pixel_index(pos, w, h);
    float4 centre = clfx_load(scene, i, SRC_CH, SRC_HALF);
    float cc = coc[i];
    if (visualize == 1) {
        float t = clamp(fabs(cc) / fmax(max_r, 1e-6f), 0.0f, 1.0f);
        dof_store(out, oi, (float4)(cc > 0.0f ? t : 0.0f, 0.0f, cc < 0.0f ? t : 0.0f, centre.w), half_out);
        return;
    }
    if (visualize == 2) {
        float t = clamp(fabs(cc) / fmax(max_r, 1e-6f), 0.0f, 1.0f);
        float3 c = centre.xyz * (1.0f - 0.6f * t) + (float3)(0.6f * t, 0.0f, 0.0f);
        dof_store(out, oi, (float4)(c, centre.w), half_out);
        return;
    }
    float radius = fabs(cc);
    float rot = 6.2831853f * clfx_u01(clfx_hash4((uint)x, (uint)y, 0u, seed));
    float cr = cos(rot), sr = sin(rot);
    /* A probe tap raises R only with a CoC below -R (in front, and wider): where the nearest CoC within reach
     * of this pixel's tile is not, the probe would change nothing and is skipped (exact). */
    int tw = (w + DOF_TILE - 1) / DOF_TILE;
    float near = tilenear[(i / w) / DOF_TILE * tw + (i % w) / DOF_TILE];
    int probe = near < -radius ? n_taps : 0;
    for (int k = 0; k < probe; ++k) {
        float2 u = disc[k];  /* unit-disc tap k, |u| = sqrt((k + 0.5) / n) */
        float r = max_r * length(u);
        float2 o = max_r * (float2)(u.x * cr - u.y * sr, u.x * sr + u.y * cr);
        int qx = clamp((int)floor(pos.x + o.x), 0, w - 1);
        int qy = clamp((int)floor(pos.y + o.y), 0, h - 1);
        float ct = coc[qy * w + qx];
        if (ct < cc && fabs(ct) >= r) radius = fmax(radius, fabs(ct));
    }
    if (radius < 0.5f) {
        /* a disc within the pixel: the pixel is its own average (a sub-pixel edge mix of the expected share
         * r * 2 / (3 pi) of each neighbour was tried: +0.3 dB against the thin lens at 640x360 f/1.8, but -1.5 dB
         * at 160x90, where most pixels are edges) */
        dof_store(out, oi, half_out ? (float4)(centre.xyz, radius) : centre, half_out);
        return;
    }
    /* The taps are read at the levels of the disc's spacing; the centre is one more tap (rho = 0, coverage 1),
     * read at the levels of its own CoC's (the same where the disc is its own; a sharp pixel under a blurred
     * foreground's spread stays sharp), so that an isolated highlight keeps no bright dot of itself in the
     * middle of its disc. Sums: s0 = sum cover c, s1 = sum cover c a 2 rho^2, s2 = sum cover c a, c0 = sum
     * cover, c1 = sum cover 2 rho^2. */
    dof_reading rd = dof_reading_of(w, h, radius, n_taps), rc = dof_reading_of(w, h, fabs(cc), n_taps);
    float a0;
    float3 s0 = dof_tap(scene, mips, mipquad, rc.L0, rc.L1, rc.l0, rc.t, pos, i, rc.tol, bokeh_threshold,
                        bokeh_intensity, &a0);
    float3 s2 = s0 * a0, s1 = (float3)(0.0f);
    float c0 = 1.0f, c1 = 0.0f;
    /* the same sums over the taps in front of the centre alone (the near layer spreading over it) */
    float3 f0 = (float3)(0.0f), f1 = (float3)(0.0f), f2 = (float3)(0.0f);
    float fc0 = 0.0f, fc1 = 0.0f;
    int near_field = cc < -0.5f;  /* the centre is blurred and nearer than the focus: it is in the near layer */
    if (near_field) {
        f0 = s0;
        f2 = s2;
        fc0 = 1.0f;
    }
    for (int k = 0; k < n_taps; ++k) {
        float2 u = disc[k];
        float rho = length(u);
        float r = radius * rho;
        float2 o = radius * (float2)(u.x * cr - u.y * sr, u.x * sr + u.y * cr);
        float2 q = pos + o;
        int qx = clamp((int)floor(q.x), 0, w - 1);
        int qy = clamp((int)floor(q.y), 0, h - 1);
        float ct = coc[qy * w + qx];
        float e = ct < cc ? fabs(ct) : fmin(fabs(ct), fabs(cc));
        /* a blurred near-field centre: what lies behind the near field (in focus or far) shows through where the
         * near field does not cover the disc - those taps count whole, as the layer behind */
        int behind_near = near_field && ct >= 0.0f;
        float cover = behind_near ? 1.0f : clamp(e - r + 0.5f, 0.0f, 1.0f);
        if (cover <= 0.0f) continue;
        float a;
        float3 c = dof_tap(scene, mips, mipquad, rd.L0, rd.L1, rd.l0, rd.t, q, qy * w + qx, rd.tol, bokeh_threshold,
                           bokeh_intensity, &a);
        float r2 = 2.0f * rho * rho;
        s0 += c * cover;
        s1 += c * (cover * a * r2);
        s2 += c * (cover * a);
        c0 += cover;
        c1 += cover * r2;
        float fw = (near_field ? ct < 0.0f : ct < cc) ? cover : 0.0f;  /* branch-free: SIMD-friendly */
        f0 += c * fw;
        f1 += c * (fw * a * r2);
        f2 += c * (fw * a);
        fc0 += fw;
        fc1 += fw * r2;
    }
    /* profile 1 + a (2 rho^2 - m) with m = c1 / c0: it averages 1 over exactly the taps that count here */
    float3 res = (s0 + s1 - (c1 / c0) * s2) / c0;
    if (fc0 > 0.0f) {
        /* Taps in front of the centre cover the share alpha = (their coverage) / (n + 1) of its disc - what a
         * lens spreads over it - and the rest of the disc shows the layer behind (the centre's own and what lies
         * behind it), each averaged over its own taps with its own profile normalisation. (Normalising all taps
         * together let a few front taps outweigh a sharp centre whose own disc is one tap: a hard, stippled
         * edge where a blurred foreground spreads over a sharp background.) Where every tap counts, this is
         * the same as averaging them all. */
        float bc0 = c0 - fc0;
        float3 near = (f0 + f1 - (fc1 / fc0) * f2) / fc0;
        float alpha = bc0 > 0.0f ? fmin(fc0 / (float)(n_taps + 1), 1.0f) : 1.0f;
        float3 far = bc0 > 0.0f ? (s0 - f0 + (s1 - f1) - ((c1 - fc1) / bc0) * (s2 - f2)) / bc0 : near;
        res = alpha * near + (1.0f - alpha) * far;
    }
    dof_store(out, oi, (float4)(res, half_out ? radius : centre.w), half_out);
}

/* scene_color, coc, dof_half -> scene_color: the half-resolution gather where the picture is blurred, the
 * full-resolution pixel where it is in focus. Per full-res pixel: the bilinear taps of dof_half (colour), and
 * R = max(|coc|, the smallest disc radius among the four taps); t = clamp(R - 1, 0, 1) (a pixel whose disc
 * is within 1 px stays sharp, one of 2 px or more takes the gather), out = mix(pixel, gather, t), alpha the
 * pixel's. A sharp object against a blurred background keeps its edge (one of its taps has a small R), and a
 * blurred foreground over it still covers it (all four taps have a large R). */
__kernel void dof_composite(__global const uchar* restrict scene, __global const float* restrict coc, int w, int h,
                            __global const uchar* restrict half_img, int hw, int hh, __global uchar* restrict out)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int i = y * w + x;
    float4 centre = clfx_load(scene, i, SRC_CH, SRC_HALF);
    float sx = ((float)x + 0.5f) * (float)hw / (float)w - 0.5f, sy = ((float)y + 0.5f) * (float)hh / (float)h - 0.5f;
    float x0f = floor(sx), y0f = floor(sy);
    float fx = sx - x0f, fy = sy - y0f;
    int x0 = clamp((int)x0f, 0, hw - 1), y0 = clamp((int)y0f, 0, hh - 1);
    int x1 = clamp((int)x0f + 1, 0, hw - 1), y1 = clamp((int)y0f + 1, 0, hh - 1);
    float4 a = clfx_load(half_img, y0 * hw + x0, HALF_CH, HALF_HALF), b = clfx_load(half_img, y0 * hw + x1, HALF_CH, HALF_HALF);
    float4 c = clfx_load(half_img, y1 * hw + x0, HALF_CH, HALF_HALF), d = clfx_load(half_img, y1 * hw + x1, HALF_CH, HALF_HALF);
    float4 up = mix(mix(a, b, fx), mix(c, d, fx), fy);
    float r = fmax(fabs(coc[i]), fmin(fmin(a.w, b.w), fmin(c.w, d.w)));
    float t = clamp(r - 1.0f, 0.0f, 1.0f);
    clfx_store(out, i, (float4)(mix(centre.xyz, up.xyz, t), centre.w), OUT_CH, OUT_HALF);
}

#define DOF_HL_CAP 32
#define DOF_HL_RATIO 2.0f
#define DOF_HL_MIN_R 1.5f
#define DOF_HL_TABLE_STEP 8.0f  /* entries per px of the disc-weight table */

/* scene_color, coc -> dof_base: isolated highlights scaled down to the level T of their surroundings */
__kernel void dof_highlight_split(__global const uchar* restrict scene, __global const float* restrict coc,
                                  int w, int h, __global uchar* restrict base, float threshold)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int i = y * w + x;
    float4 c = clfx_load(scene, i, SCENE_CH, SCENE_HALF);
    float l = clfx_luma(c.xyz);
    if (fabs(coc[i]) >= DOF_HL_MIN_R && l > threshold) {
        float ring = 0.0f;
        for (int dy = -2; dy <= 2; ++dy) {
            int qy = clamp(y + dy, 0, h - 1);
            for (int dx = -2; dx <= 2; dx += (dy == -2 || dy == 2) ? 1 : 4) {
                int qx = clamp(x + dx, 0, w - 1);
                ring += clfx_luma(clfx_load(scene, qy * w + qx, SCENE_CH, SCENE_HALF).xyz);
            }
        }
        float t = fmax(threshold, DOF_HL_RATIO * ring / 16.0f);
        if (l > t) c.xyz *= t / l;
    }
    clfx_store(base, i, c, SRC_CH, SRC_HALF);
}

/* A0 + a (A2 - A0) for a disc of radius r: the sum of the scatter's weights over it (table by the host) */
inline float dof_disc_weight(__constant float2* table, int n, float r, float a)
{
    float u = clamp(r * DOF_HL_TABLE_STEP, 0.0f, (float)(n - 1));
    int k = min((int)u, n - 2);
    float2 v = mix(table[k], table[k + 1], u - (float)k);
    return v.x + a * (v.y - v.x);
}

/* per tile: the list of its highlights (two float4 each: centre x, y, signed CoC, emphasis; excess / weight) */
__kernel void dof_highlight_list(__global const uchar* restrict scene, __global const float* restrict coc,
                                 int w, int h, __global uchar* restrict base, __global float4* restrict hl,
                                 __global float* restrict hlcount, int tw, int th, __constant float2* table,
                                 int table_n, float bokeh_threshold, float bokeh_intensity)
{
    int tx = get_global_id(0), ty = get_global_id(1);
    if (tx >= tw || ty >= th) return;
    int t = ty * tw + tx, n = 0;
    for (int y = ty * DOF_TILE; y < min((ty + 1) * DOF_TILE, h); ++y) {
        for (int x = tx * DOF_TILE; x < min((tx + 1) * DOF_TILE, w); ++x) {
            int i = y * w + x;
            float4 b = clfx_load(base, i, SRC_CH, SRC_HALF);
            float4 c = clfx_load(scene, i, SCENE_CH, SCENE_HALF);
            if (all(c.xyz == b.xyz)) continue;
            if (n == DOF_HL_CAP) {  /* the list is full: this one stays in the picture the gather reads */
                clfx_store(base, i, c, SRC_CH, SRC_HALF);
                continue;
            }
            float ct = coc[i];
            float a = dof_emphasis(c.xyz, bokeh_threshold, bokeh_intensity);
            float norm = dof_disc_weight(table, table_n, fabs(ct), a);
            int k = 2 * (t * DOF_HL_CAP + n);
            hl[k] = (float4)((float)x + 0.5f, (float)y + 0.5f, ct, a);
            hl[k + 1] = (float4)((c.xyz - b.xyz) / norm, 0.0f);
            ++n;
        }
    }
    hlcount[t] = -(float)n;
}

/* out (in place) += the listed highlights' discs (see the top of the file) */
__kernel void dof_scatter(__global uchar* restrict out, __global const float* restrict coc, int w, int h,
                          __global const float4* restrict hl, __global const float* restrict hlcount,
                          __global const float* restrict hlnear, int tw, int reach_px)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    if (hlnear[(y / DOF_TILE) * tw + x / DOF_TILE] > -0.5f) return;  /* no highlight within reach */
    int i = y * w + x;
    float2 p = (float2)((float)x + 0.5f, (float)y + 0.5f);
    float cc = coc[i];
    float3 sum = (float3)(0.0f);
    int tx0 = max(x - reach_px, 0) / DOF_TILE, tx1 = min(x + reach_px, w - 1) / DOF_TILE;
    int ty0 = max(y - reach_px, 0) / DOF_TILE, ty1 = min(y + reach_px, h - 1) / DOF_TILE;
    for (int ty = ty0; ty <= ty1; ++ty) {
        for (int tx = tx0; tx <= tx1; ++tx) {
            int t = ty * tw + tx, n = (int)(-hlcount[t]);
            for (int k = 0; k < n; ++k) {
                float4 q = hl[2 * (t * DOF_HL_CAP + k)];
                float r = fabs(q.z);
                float d = distance(p, q.xy);
                float e = q.z < cc ? r : fmin(r, fabs(cc));
                float cover = clamp(e - d + 0.5f, 0.0f, 1.0f);
                if (cover <= 0.0f) continue;
                float rho2 = d * d / (r * r);
                sum += (cover * (1.0f + q.w * (2.0f * rho2 - 1.0f))) * hl[2 * (t * DOF_HL_CAP + k) + 1].xyz;
            }
        }
    }
    float4 v = clfx_load(out, i, OUT_CH, OUT_HALF);
    v.xyz += sum;
    clfx_store(out, i, v, OUT_CH, OUT_HALF);
}
