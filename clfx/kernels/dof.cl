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
 *   Depth of field at a fixed cost per pixel (after Jimenez's and Unreal's real-time designs): a tile pass, a
 *   half-resolution pyramid, a gather with a fixed tap count at half resolution, and a full-resolution composite.
 *   dof_tile_min, dof_tile_near  coc -> per 16x16 tile the smallest CoC within reach of the largest blur: how far
 *               a blurred foreground may spread over that tile (the neighbourhood dilation).
 *   dof_prefilter  scene_color (or dof_base), coc -> levels: a pyramid of DOF_LEVELS levels from half resolution
 *               down to 1/32, each texel (colour, CoC) of its 2x2's nearest layer (see the kernel).
 *   dof_gather  levels, tilenear -> dof_half (half resolution): per texel, with R = max(|coc|, the tile's nearest
 *               spread), n taps of one pyramid level (the one whose texels are as wide as the taps' spacing),
 *               weighted as below.
 *   dof_composite  scene_color, coc, dof_half -> scene_color (full resolution): the half-resolution gather where
 *               the disc is 4 px or more, the pixel's own small full-resolution gather below (1 px blend), the
 *               pixel itself where the disc is within half a pixel (see the kernel). Alpha passes through.
 *   dof_visualize  the debug views instead of all of it.
 *   The gathers (dof_acc_*):
 *     1. n golden-angle taps (the host's unit disc: angle i * 2.39996323, radius sqrt((i + 0.5) / n); rotated by
 *        rot = 2 pi u01(hash(x, y, salt, seed)) per pixel and scaled by R), which turns the spiral's pattern
 *        into fine noise.
 *     2. A tap counts with coverage clamp(e - dist + 0.5, 0, 1), where e = |coc_t| for taps in front of
 *        the centre and min(|coc_t|, |coc_c|) for taps behind it (so a sharp foreground never takes in
 *        blurred background, and background never takes in sharp foreground: no halos either way; a blurred
 *        object spreads over a farther, also blurred layer by its own CoC, so its silhouette is soft).
 *        The near layer is kept apart: the taps in front of the centre (for a blurred near-field centre,
 *        coc < -0.5: the centre and every near-field tap, while taps in focus or far count whole, as what shows
 *        through) cover the share alpha = min(their coverage / (n + 1), 1) of the disc; the result is
 *        alpha * near + (1 - alpha) * rest, each averaged over its own taps with its own emphasis normalisation
 *        (where every tap counts fully this is the plain average). A blurred foreground's edge over a sharp
 *        background so falls from 1 inside to 1/2 at the edge and 0 at R outside, as a lens blurs it.
 *     3. Bokeh emphasis shapes a highlight's disc without changing its energy: a tap of luma above
 *        bokeh_threshold is weighted 1 + a (2 rho^2 - m), rho = |u| its unit-disc radius and m the
 *        coverage-weighted mean of 2 rho^2 over the taps that count at this pixel (1 when all do),
 *        a = min(bokeh_intensity, 1) * clamp(luma - bokeh_threshold, 0, 1) / 2, a profile that integrates to 1
 *        over the covered disc (a brighter rim, a dimmer centre): out = sum cover * (1 + a_t (2 rho_t^2 - m)) *
 *        colour_t / sum cover, the centre a tap at rho = 0 with coverage 1. A constant image stays constant.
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
 *   The pyramid then reads dof_base, and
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

/* The bokeh emphasis a of a colour: min(intensity, 1) * clamp(luma - threshold, 0, 1) / 2 (at most a rim three
 * times as bright as the centre: a = 1 would leave a ring with a black centre). */
inline float dof_emphasis(float3 c, float threshold, float intensity)
{
    return 0.5f * fmin(intensity, 1.0f) * clamp(clfx_luma(c) - threshold, 0.0f, 1.0f);
}

/* The pyramid the gather reads: level 0 is half resolution, level l is 1 / 2^(l + 1); its sides are repeated ceil
 * halvings of the frame's. Packed in one float4 buffer, level 0 first: (colour, CoC). */
inline int dof_level_size(int n, int l)
{
    for (int k = 0; k <= l; ++k) n = (n + 1) / 2;
    return n;
}

inline int dof_level_offset(int w, int h, int l)
{
    int off = 0;
    for (int k = 0; k < l; ++k) off += dof_level_size(w, k) * dof_level_size(h, k);
    return off;
}

/* src, coc (level 0) or the level below -> level `level`: a texel's CoC is the nearest (smallest) of its 2x2, and
 * its colour the mean of those of the 2x2 that belong to that nearest layer (CoC within 1 px + a quarter of it):
 * a texel across a depth edge takes one side, colour and CoC alike, never a mix that belongs to neither. */
__kernel void dof_prefilter(__global const uchar* restrict src, __global const float* restrict coc,
                            __global float4* restrict levels, int w, int h, int level)
{
    int x = get_global_id(0), y = get_global_id(1);
    int lw = dof_level_size(w, level), lh = dof_level_size(h, level);
    if (x >= lw || y >= lh) return;
    int sw = level == 0 ? w : dof_level_size(w, level - 1), sh = level == 0 ? h : dof_level_size(h, level - 1);
    int so = level == 0 ? 0 : dof_level_offset(w, h, level - 1);
    float4 v[4];
    for (int k = 0; k < 4; ++k) {
        int sx = min(2 * x + (k & 1), sw - 1), sy = min(2 * y + (k >> 1), sh - 1);
        if (level == 0) {
            v[k] = clfx_load(src, sy * w + sx, SRC_CH, SRC_HALF);
            v[k].w = coc[sy * w + sx];
        } else {
            v[k] = levels[so + sy * sw + sx];
        }
    }
    float m = fmin(fmin(v[0].w, v[1].w), fmin(v[2].w, v[3].w));
    float tol = 1.0f + 0.25f * fabs(m);
    float3 sum = (float3)(0.0f);
    float n = 0.0f;
    for (int k = 0; k < 4; ++k) {
        float in = v[k].w - m <= tol ? 1.0f : 0.0f;
        sum += in * v[k].xyz;
        n += in;
    }
    levels[dof_level_offset(w, h, level) + y * lw + x] = (float4)(sum / n, m);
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

/* The sums of a gather (steps 2 and 4 at the top of the file): s0 = sum cover c, s1 = sum cover c a 2 rho^2,
 * s2 = sum cover c a, c0 = sum cover, c1 = sum cover 2 rho^2; f* the same over the taps in front (the near
 * layer); seen the largest |coc| of a covering tap in front. */
typedef struct { float3 s0, s1, s2, f0, f1, f2; float c0, c1, fc0, fc1, seen; } dof_acc;

/* The centre is one more tap (rho = 0, coverage 1), in the near layer when it is itself a blurred near-field
 * pixel (coc < -0.5). */
inline dof_acc dof_acc_start(float3 c, float a, int near_field)
{
    dof_acc A;
    A.s0 = c;
    A.s1 = (float3)(0.0f);
    A.s2 = c * a;
    A.c0 = 1.0f;
    A.c1 = 0.0f;
    A.f0 = near_field ? A.s0 : (float3)(0.0f);
    A.f1 = (float3)(0.0f);
    A.f2 = near_field ? A.s2 : (float3)(0.0f);
    A.fc0 = near_field ? 1.0f : 0.0f;
    A.fc1 = 0.0f;
    A.seen = 0.0f;
    return A;
}

/* A tap of CoC ct and colour c at distance r = radius rho (r2 = 2 rho^2) from a centre of CoC cc: coverage clamp(e - r + 0.5, 0,
 * 1) with e = |ct| in front (ct < cc), min(|ct|, |cc|) behind; for a blurred near-field centre the taps in focus
 * or far count whole, as the layer that shows through. */
inline void dof_acc_tap(dof_acc* A, float3 c, float ct, float cc, float r2, float r, int near_field, float threshold,
                        float intensity)
{
    float e = ct < cc ? fabs(ct) : fmin(fabs(ct), fabs(cc));
    float cover = (near_field && ct >= 0.0f) ? 1.0f : clamp(e - r + 0.5f, 0.0f, 1.0f);
    float a = dof_emphasis(c, threshold, intensity);
    float fw = (near_field ? ct < 0.0f : ct < cc) ? cover : 0.0f;  /* branch-free: SIMD-friendly */
    A->s0 += c * cover;
    A->s1 += c * (cover * a * r2);
    A->s2 += c * (cover * a);
    A->c0 += cover;
    A->c1 += cover * r2;
    A->f0 += c * fw;
    A->f1 += c * (fw * a * r2);
    A->f2 += c * (fw * a);
    A->fc0 += fw;
    A->fc1 += fw * r2;
    A->seen = fmax(A->seen, fw > 0.0f ? fabs(ct) : 0.0f);
}

/* The gathered colour: the profile 1 + a (2 rho^2 - m) with m = c1 / c0 averages 1 over the taps that count;
 * where taps in front covered, they are the share alpha = their coverage / (n + 1) of the disc - what a lens
 * spreads over it - and the rest of the disc shows the layer behind, each averaged over its own taps with its
 * own normalisation (normalising all together let a few front taps outweigh a sharp centre whose own disc is
 * one tap: a hard, stippled edge). Where every tap counts, this is the plain average. */
inline float3 dof_acc_result(dof_acc* A, int n_taps)
{
    float3 res = (A->s0 + A->s1 - (A->c1 / A->c0) * A->s2) / A->c0;
    if (A->fc0 > 0.0f) {
        float bc0 = A->c0 - A->fc0;
        float3 near = (A->f0 + A->f1 - (A->fc1 / A->fc0) * A->f2) / A->fc0;
        float alpha = bc0 > 0.0f ? fmin(A->fc0 / (float)(n_taps + 1), 1.0f) : 1.0f;
        float3 far = bc0 > 0.0f ? (A->s0 - A->f0 + (A->s1 - A->f1) - ((A->c1 - A->fc1) / bc0) * (A->s2 - A->f2)) / bc0
                                : near;
        res = alpha * near + (1.0f - alpha) * far;
    }
    return res;
}

/* The disc radius of the gather at pixel i: its own |coc|, raised to the nearest CoC within reach of its tile
 * where that is nearer and wider (a blurred foreground that may spread over it: dof_tile_min, dof_tile_near).
 * A fixed cost per pixel: no per-pixel probe. Taps beyond what actually spreads get no coverage. */
inline float dof_radius(__global const float* tilenear, int i, int w, float cc)
{
    int tw = (w + DOF_TILE - 1) / DOF_TILE;
    float near = tilenear[(i / w) / DOF_TILE * tw + (i % w) / DOF_TILE];
    return fmax(fabs(cc), -near);
}

#define DOF_LEVELS 5

/* levels -> dof_half: texel (x, y) of level 0 gathers n_taps golden-angle taps of a disc of radius R
 * (dof_radius) around its centre's full-res position, each one texel read at the pyramid level whose texels are
 * as wide as the taps' spacing s = R sqrt(pi / n) (level round(log2(s / 2)), 0 .. DOF_LEVELS - 1): a fixed cost
 * per texel whatever the blur. .w: its own |coc|, or minus the spread of a nearer layer over it (the largest
 * |coc| of a covering tap in front) where that is wider. */
__kernel CLFX_VEC4 void dof_gather(__global const float4* restrict levels, __global const float* restrict tilenear,
                         __global float4* restrict out, int w, int h, __constant float4* disc, int n_taps,
                         float bokeh_threshold, float bokeh_intensity, uint seed)
{
    int x = get_global_id(0), y = get_global_id(1);
    int hw = dof_level_size(w, 0), hh = dof_level_size(h, 0);
    if (x >= hw || y >= hh) return;
    int oi = y * hw + x;
    float4 centre = levels[oi];
    float cc = centre.w;
    float2 pos = clfx_full_pos(x, y, hw, hh, w, h);
    float radius = dof_radius(tilenear, clfx_pixel_index(pos, w, h), w, cc);
    if (radius < 0.5f) {
        out[oi] = (float4)(centre.xyz, fabs(cc));
        return;
    }
    int l = clamp((int)ceil(log2(fmax(radius * sqrt(3.14159265f / (float)n_taps), 1.0f) * 0.5f)), 0, DOF_LEVELS - 1);
    int lw = dof_level_size(w, l), lh = dof_level_size(h, l), off = dof_level_offset(w, h, l);
    float inv_texel = 1.0f / (float)(2 << l);
    float rot = 6.2831853f * clfx_u01(clfx_hash4((uint)x, (uint)y, 0u, seed));
    float cr = cos(rot), sr = sin(rot);
    int near_field = cc < -0.5f;
    dof_acc A = dof_acc_start(centre.xyz, dof_emphasis(centre.xyz, bokeh_threshold, bokeh_intensity), near_field);
    for (int k = 0; k < n_taps; ++k) {
        float4 u = disc[k];  /* x, y, rho = |(x, y)|, 2 rho^2 */
        float2 q = pos + radius * (float2)(u.x * cr - u.y * sr, u.x * sr + u.y * cr);
        int qx = clamp((int)floor(q.x * inv_texel), 0, lw - 1), qy = clamp((int)floor(q.y * inv_texel), 0, lh - 1);
        float4 t = levels[off + qy * lw + qx];
        dof_acc_tap(&A, t.xyz, t.w, cc, u.w, radius * u.z, near_field, bokeh_threshold, bokeh_intensity);
    }
    float3 res = dof_acc_result(&A, n_taps);
    out[oi] = (float4)(res, A.seen > fabs(cc) ? -A.seen : fabs(cc));
}

/* scene_color, coc -> scene_color: the debug views (visualize 1: CoC as colour, far red, near blue, in focus
 * black; 2: the tilt-shift band as a red tint) */
__kernel void dof_visualize(__global const uchar* restrict scene, __global const float* restrict coc, int w, int h,
                            __global uchar* restrict out, float max_r, int visualize)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int i = y * w + x;
    float4 centre = clfx_load(scene, i, SCENE_CH, SCENE_HALF);
    float cc = coc[i];
    float t = clamp(fabs(cc) / fmax(max_r, 1e-6f), 0.0f, 1.0f);
    float4 v = visualize == 1 ? (float4)(cc > 0.0f ? t : 0.0f, 0.0f, cc < 0.0f ? t : 0.0f, centre.w)
                              : (float4)(centre.xyz * (1.0f - 0.6f * t) + (float3)(0.6f * t, 0.0f, 0.0f), centre.w);
    clfx_store(out, i, v, OUT_CH, OUT_HALF);
}

/* scene_color, coc, dof_half -> scene_color: the half-resolution gather where the picture is blurred, a small
 * full-resolution gather where it is nearly in focus, the pixel itself where it is in focus. Per full-res pixel:
 * the four bilinear taps of dof_half, each weighted also by how close its R (|.w|) is to this pixel's
 * (max(1 - |R_k - R| / max(R, 1), 0): a sharp neighbour's texel does not bleed into a blurred pixel; where no
 * weight is left, the texel of the closest R), and R = max(|coc|, the smallest R of the four, the widest spread
 * of a nearer layer over any of them). With half_only (depth_of_field.half_resolution): t = clamp(R - 1, 0, 1),
 * out = mix(pixel, gather, t). Otherwise t = clamp(R - small_r + 1, 0, 1) and, where t < 1, the pixel's own
 * gather of radius min(R, small_r) with the n_small taps of small_disc (full-res pixels, their own CoC) takes the
 * pixel's place (R < 0.5: the pixel). Alpha is the pixel's. */
__kernel CLFX_VEC4 void dof_composite(__global const uchar* restrict scene, __global const float* restrict coc, int w, int h,
                            __global const float4* restrict half_img, __global uchar* restrict out,
                            __constant float4* small_disc, int n_small, float small_r, int half_only,
                            float bokeh_threshold, float bokeh_intensity, uint seed)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int hw = dof_level_size(w, 0), hh = dof_level_size(h, 0);
    int i = y * w + x;
    float4 centre = clfx_load(scene, i, SRC_CH, SRC_HALF);
    float cc = coc[i];
    float sx = ((float)x + 0.5f) * (float)hw / (float)w - 0.5f, sy = ((float)y + 0.5f) * (float)hh / (float)h - 0.5f;
    float x0f = floor(sx), y0f = floor(sy);
    float fx = sx - x0f, fy = sy - y0f;
    int x0 = clamp((int)x0f, 0, hw - 1), y0 = clamp((int)y0f, 0, hh - 1);
    int x1 = clamp((int)x0f + 1, 0, hw - 1), y1 = clamp((int)y0f + 1, 0, hh - 1);
    float4 a = half_img[y0 * hw + x0], b = half_img[y0 * hw + x1], c = half_img[y1 * hw + x0], d = half_img[y1 * hw + x1];
    float4 s4 = (float4)(a.w, b.w, c.w, d.w);
    float4 r4 = fabs(s4), sp4 = fmax(-s4, 0.0f);
    float r = fmax(fmax(fabs(cc), fmin(fmin(r4.x, r4.y), fmin(r4.z, r4.w))), fmax(fmax(sp4.x, sp4.y), fmax(sp4.z, sp4.w)));
    float t = half_only ? clamp(r - 1.0f, 0.0f, 1.0f) : clamp(r - small_r + 1.0f, 0.0f, 1.0f);
    float3 up = centre.xyz, own = centre.xyz;
    if (t > 0.0f) {
        float inv = 1.0f / fmax(r, 1.0f);
        float4 dr = fabs(r4 - r);
        float4 wt = (float4)((1.0f - fx) * (1.0f - fy), fx * (1.0f - fy), (1.0f - fx) * fy, fx * fy)
                    * fmax(1.0f - dr * inv, 0.0f);
        float ws = wt.x + wt.y + wt.z + wt.w;
        if (ws > 0.0f) {
            up = (wt.x * a.xyz + wt.y * b.xyz + wt.z * c.xyz + wt.w * d.xyz) / ws;
        } else {  /* no texel of a disc like this pixel's: the closest one */
            float m = fmin(fmin(dr.x, dr.y), fmin(dr.z, dr.w));
            up = m == dr.x ? a.xyz : (m == dr.y ? b.xyz : (m == dr.z ? c.xyz : d.xyz));
        }
    }
    if (!half_only && t < 1.0f && r >= 0.5f) {
        float radius = fmin(r, small_r);
        float rot = 6.2831853f * clfx_u01(clfx_hash4((uint)x, (uint)y, 1u, seed));
        float cr = cos(rot), sr = sin(rot);
        float2 pos = (float2)((float)x + 0.5f, (float)y + 0.5f);
        int near_field = cc < -0.5f;
        dof_acc A = dof_acc_start(centre.xyz, dof_emphasis(centre.xyz, bokeh_threshold, bokeh_intensity), near_field);
        for (int k = 0; k < n_small; ++k) {
            float4 u = small_disc[k];
            float2 q = pos + radius * (float2)(u.x * cr - u.y * sr, u.x * sr + u.y * cr);
            int qi = clamp((int)floor(q.y), 0, h - 1) * w + clamp((int)floor(q.x), 0, w - 1);
            dof_acc_tap(&A, clfx_load(scene, qi, SRC_CH, SRC_HALF).xyz, coc[qi], cc, u.w, radius * u.z, near_field,
                        bokeh_threshold, bokeh_intensity);
        }
        own = dof_acc_result(&A, n_small);
    }
    clfx_store(out, i, (float4)(mix(own, up, t), centre.w), OUT_CH, OUT_HALF);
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
