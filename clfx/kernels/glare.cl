/* glare.cl - GlarePass: glare from the frame's highlights, in the modes of Blender's Glare node.
 *
 * Buffers are float4 (RGBA, alpha carried as 0 in the glare), one work-item per destination pixel; pixel
 * centres at +0.5; bilinear taps outside their image give 0 (clfx_tap0).
 *   glare_highlights: h = c * max(s, l - t) / l where l = Rec.709 luma of c, t = threshold and s the soft knee
 *     (l - t + k)^2 / (4 k) on |l - t| < k, k = smoothness * t (s = 0 below the knee, l - t above it); with
 *     maximum > 0 each channel of h is clamped to it. The colour of a highlight keeps its hue. The glare works at
 *     1/f of the frame's size (glare.quality: f = 1, 2, 4): each of its pixels holds the mean highlight of the
 *     f x f frame pixels under it, and the streaks' strides are in those pixels.
 *   glare_streak: one iteration of a streak: dst(p) = sum_k w^k src(p + k stride) / sum_k w^k, k = 0..3, stride =
 *     the streak's unit direction x 4^n px and w = fade^(4^n) at iteration n (each iteration reaches 4x as far,
 *     as Blender's streaks do); the weights sum to 1, so a streak keeps the highlights' energy.
 *   glare_accumulate: acc += weight src, in place (acc taken as 0 when first).
 *   glare_downsample: the mean of the source pixels under each destination pixel (factor f, clamped).
 *   glare_upsample_add: dst = low (bilinear, this size) + weight x high; the pyramid of fog glow.
 *   glare_ghosts: sum over 6 ghosts g of tint_g x H(c + (p - c) scale_g), H the soft (quarter-size) highlights,
 *     c the frame's centre: images of the highlights mirrored through the centre (negative scales) and beside
 *     it, each dimmer and tinted (the scales and tints are GHOST_* below, documented in docs/effects.md).
 *   glare_composite: dst = scene + strength x glare (the glare bilinear from its size, edge-clamped; alpha is the
 *     scene's).
 */
#include "clfx_image.h"

#define GLARE_GHOSTS 6
__constant float GHOST_SCALE[GLARE_GHOSTS] = {-0.5f, -1.25f, 0.6f, -2.0f, 0.3f, -0.25f};
__constant float4 GHOST_TINT[GLARE_GHOSTS] = {(float4)(0.12f, 0.09f, 0.05f, 0.0f), (float4)(0.04f, 0.07f, 0.12f, 0.0f),
                                              (float4)(0.05f, 0.10f, 0.05f, 0.0f), (float4)(0.02f, 0.02f, 0.04f, 0.0f),
                                              (float4)(0.09f, 0.04f, 0.09f, 0.0f), (float4)(0.07f, 0.07f, 0.07f, 0.0f)};

/* bilinear tap of a float4 image; 0 beyond its edge (the taps outside weigh 0: their row or column weight is
 * zeroed and their index clamped, so there is no branch per tap) */
inline float4 clfx_tap0(__global const float4* img, int w, int h, float2 pos)
{
    float x = pos.x - 0.5f, y = pos.y - 0.5f;
    float bx = floor(x), by = floor(y), fx = x - bx, fy = y - by;
    int x0 = (int)bx, y0 = (int)by, x1 = x0 + 1, y1 = y0 + 1;
    float wx0 = (x0 >= 0 && x0 < w) ? 1.0f - fx : 0.0f, wx1 = (x1 >= 0 && x1 < w) ? fx : 0.0f;
    float wy0 = (y0 >= 0 && y0 < h) ? 1.0f - fy : 0.0f, wy1 = (y1 >= 0 && y1 < h) ? fy : 0.0f;
    int cx0 = clamp(x0, 0, w - 1), cx1 = clamp(x1, 0, w - 1), r0 = clamp(y0, 0, h - 1) * w, r1 = clamp(y1, 0, h - 1) * w;
    return wy0 * (wx0 * img[r0 + cx0] + wx1 * img[r0 + cx1]) + wy1 * (wx0 * img[r1 + cx0] + wx1 * img[r1 + cx1]);
}

inline float3 glare_highlight(float4 c, float threshold, float smoothness, float maximum)
{
    float3 rgb = fmax(c.xyz, (float3)(0.0f));
    float l = dot(rgb, (float3)(0.2126f, 0.7152f, 0.0722f));
    float k = smoothness * threshold;
    float over = l - threshold;
    float soft = k > 0.0f && fabs(over) < k ? (over + k) * (over + k) / (4.0f * k) : fmax(over, 0.0f);
    float3 hl = l > 1e-6f ? rgb * (soft / l) : (float3)(0.0f);
    return maximum > 0.0f ? fmin(hl, (float3)(maximum)) : hl;
}

/* the frame (sw x sh) -> its highlights at 1/f size (w x h): the mean of the f x f pixels' highlights */
__kernel void glare_highlights(__global const uchar* restrict src, int sw, int sh, __global float4* restrict dst,
                               int w, int h, int f, float threshold, float smoothness, float maximum)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float3 acc = (float3)(0.0f);
    int n = 0;
    for (int j = y * f; j < min(y * f + f, sh); ++j)
        for (int i = x * f; i < min(x * f + f, sw); ++i) {
            acc += glare_highlight(clfx_load(src, j * sw + i, SRC_CH, SRC_HALF), threshold, smoothness, maximum);
            ++n;
        }
    dst[y * w + x] = (float4)(acc / (float)max(n, 1), 0.0f);
}

__kernel void glare_streak(__global const float4* restrict src, __global float4* restrict dst, int w, int h,
                           float2 stride, float wgt)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float2 p = (float2)((float)x + 0.5f, (float)y + 0.5f);
    float4 acc = src[y * w + x];  /* k = 0: the pixel itself */
    float wk = wgt, wsum = 1.0f;
    for (int k = 1; k < 4; ++k) {
        acc += wk * clfx_tap0(src, w, h, p + stride * (float)k);
        wsum += wk;
        wk *= wgt;
    }
    dst[y * w + x] = acc / wsum;
}

__kernel void glare_accumulate(__global float4* restrict acc, __global const float4* restrict src, int w, int h,
                               float weight, int first)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int i = y * w + x;
    acc[i] = (first ? (float4)(0.0f) : acc[i]) + weight * src[i];
}

__kernel void glare_downsample(__global const float4* restrict src, int sw, int sh, __global float4* restrict dst,
                               int dw, int dh, int f)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= dw || y >= dh) return;
    float4 acc = (float4)(0.0f);
    int n = 0;
    for (int j = y * f; j < min(y * f + f, sh); ++j)
        for (int i = x * f; i < min(x * f + f, sw); ++i) {
            acc += src[j * sw + i];
            ++n;
        }
    dst[y * dw + x] = n > 0 ? acc / (float)n : (float4)(0.0f);
}

__kernel void glare_upsample_add(__global const float4* restrict low, int lw, int lh,
                                 __global const float4* restrict high, __global float4* restrict dst, int w, int h,
                                 float weight)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float2 pos = (float2)(((float)x + 0.5f) * (float)lw / (float)w, ((float)y + 0.5f) * (float)lh / (float)h);
    pos = clamp(pos, (float2)(0.5f), (float2)((float)lw - 0.5f, (float)lh - 0.5f));  /* edge-clamped: the mean stays */
    dst[y * w + x] = clfx_tap0(low, lw, lh, pos) + weight * high[y * w + x];
}

__kernel void glare_ghosts(__global const float4* restrict hq, int qw, int qh, __global float4* restrict dst, int w,
                           int h)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float2 c = (float2)(0.5f * (float)w, 0.5f * (float)h);
    float2 p = (float2)((float)x + 0.5f, (float)y + 0.5f);
    float2 to_q = (float2)((float)qw / (float)w, (float)qh / (float)h);
    float4 acc = (float4)(0.0f);
    for (int g = 0; g < GLARE_GHOSTS; ++g)
        acc += GHOST_TINT[g] * clfx_tap0(hq, qw, qh, (c + (p - c) * GHOST_SCALE[g]) * to_q);
    dst[y * w + x] = acc;
}

__kernel void glare_composite(__global const uchar* restrict scene, __global const float4* restrict glare, int gw,
                              int gh, __global uchar* restrict dst, int w, int h, float strength)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int i = y * w + x;
    float4 c = clfx_load(scene, i, SRC_CH, SRC_HALF);
    float2 pos = (float2)(((float)x + 0.5f) * (float)gw / (float)w, ((float)y + 0.5f) * (float)gh / (float)h);
    pos = clamp(pos, (float2)(0.5f), (float2)((float)gw - 0.5f, (float)gh - 0.5f));  /* edge-clamped */
    float4 g = gw == w && gh == h ? glare[i] : clfx_tap0(glare, gw, gh, pos);
    clfx_store(dst, i, (float4)(c.xyz + strength * g.xyz, c.w), DST_CH, DST_HALF);
}
