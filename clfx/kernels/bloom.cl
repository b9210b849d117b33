/* bloom.cl - BloomPass: soft-threshold prefilter, 13-tap downsample chain, 3x3 tent upsample chain.
 *
 * After Jimenez, "Next Generation Post Processing in Call of Duty: Advanced Warfare" (SIGGRAPH 2014).
 * Kernels:
 *   bloom_downsample  src (sw, sh) -> dst (dw, dh). The 13 bilinear taps at source offsets (in source
 *                     texels, around the destination pixel's centre) (0,0), (+-1,+-1), (+-2,0), (0,+-2),
 *                     (+-2,+-2) form five 2x2 boxes: the inner box (+-1,+-1) weighs 0.5, the four corner
 *                     boxes 0.125 each. With `first` (the first level) each tap is first soft-thresholded:
 *                       b = max(r,g,b); s = clamp(b - T + K, 0, 2K); c = s^2 / (4K + 1e-5);
 *                       colour *= max(b - T, c) / max(b, 1e-5)       (negative colour is clamped to 0)
 *                     and each box is the Karis average of its 4 taps instead of their
 *                     mean: weights 1 / (1 + luma / 4) (Rec.709 luma of the tap), divided by their sum, so one
 *                     very bright texel cannot dominate its box (fireflies).
 *   bloom_upsample    dst (dw, dh) = (high + tent(low)) * scale, where tent is a 3x3 tent (1 2 1 / 2 4 2 /
 *                     1 2 1, / 16) of bilinear taps of low at the destination pixel centre +- radius
 *                     destination texels; without `has_low`, dst = high * scale.
 * Which level a launch is (`first`, `has_low`) is an argument, not a define: one program serves the whole
 * chain (a build each fewer on a cold start).
 * Storage of every image: 4 channels, SRC_HALF / DST_HALF (float16 or float32); float16 results are clamped
 * to 65504 (no Inf). Alpha is carried like colour.
 */
#include "clfx_image.h"
#include "clfx_color.h"


inline float4 bloom_prefilter(float4 c, float threshold, float knee)
{
    c = fmax(c, (float4)(0.0f));
    float b = fmax(c.x, fmax(c.y, c.z));
    float s = clamp(b - threshold + knee, 0.0f, 2.0f * knee);
    s = s * s / (4.0f * knee + 1e-5f);
    return c * (fmax(b - threshold, s) / fmax(b, 1e-5f));
}

inline float4 bloom_tap(__global const uchar* src, int sw, int sh, float2 c, float ox, float oy,
                        float threshold, float knee, int first)
{
    float4 v = clfx_bilinear(src, sw, sh, c + (float2)(ox, oy), 4, SRC_HALF);
    return first ? bloom_prefilter(v, threshold, knee) : v;
}

/* The average of a 2x2 box of taps: plain, or (first) weighted by 1 / (1 + luma / 4) (Karis). */
inline float4 bloom_box(float4 p, float4 q, float4 r, float4 s, int first)
{
    if (!first) return (p + q + r + s) * 0.25f;
    float wp = 1.0f / (1.0f + 0.25f * clfx_luma(p.xyz)), wq = 1.0f / (1.0f + 0.25f * clfx_luma(q.xyz));
    float wr = 1.0f / (1.0f + 0.25f * clfx_luma(r.xyz)), ws = 1.0f / (1.0f + 0.25f * clfx_luma(s.xyz));
    return (p * wp + q * wq + r * wr + s * ws) / (wp + wq + wr + ws);
}

inline void bloom_store(__global uchar* dst, int i, float4 v)
{
#if DST_HALF
    v = fmin(v, (float4)(65504.0f));
#endif
    clfx_store(dst, i, v, 4, DST_HALF);
}

/* src -> dst (13-tap downsample) */
__kernel void bloom_downsample(__global const uchar* restrict src, int sw, int sh, __global uchar* restrict dst,
                               int dw, int dh, float threshold, float knee, int first)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= dw || y >= dh) return;
    float2 c = (float2)(((float)x + 0.5f) * (float)sw / (float)dw, ((float)y + 0.5f) * (float)sh / (float)dh);
    float4 a = bloom_tap(src, sw, sh, c, -2.0f, -2.0f, threshold, knee, first);
    float4 b = bloom_tap(src, sw, sh, c, 0.0f, -2.0f, threshold, knee, first);
    float4 cc = bloom_tap(src, sw, sh, c, 2.0f, -2.0f, threshold, knee, first);
    float4 d = bloom_tap(src, sw, sh, c, -1.0f, -1.0f, threshold, knee, first);
    float4 e = bloom_tap(src, sw, sh, c, 1.0f, -1.0f, threshold, knee, first);
    float4 f = bloom_tap(src, sw, sh, c, -2.0f, 0.0f, threshold, knee, first);
    float4 g = bloom_tap(src, sw, sh, c, 0.0f, 0.0f, threshold, knee, first);
    float4 h = bloom_tap(src, sw, sh, c, 2.0f, 0.0f, threshold, knee, first);
    float4 i = bloom_tap(src, sw, sh, c, -1.0f, 1.0f, threshold, knee, first);
    float4 j = bloom_tap(src, sw, sh, c, 1.0f, 1.0f, threshold, knee, first);
    float4 k = bloom_tap(src, sw, sh, c, -2.0f, 2.0f, threshold, knee, first);
    float4 l = bloom_tap(src, sw, sh, c, 0.0f, 2.0f, threshold, knee, first);
    float4 m = bloom_tap(src, sw, sh, c, 2.0f, 2.0f, threshold, knee, first);
    float4 v = 0.5f * bloom_box(d, e, i, j, first)
             + 0.125f * (bloom_box(a, b, f, g, first) + bloom_box(b, cc, g, h, first) + bloom_box(f, g, k, l, first)
                         + bloom_box(g, h, l, m, first));
    bloom_store(dst, y * dw + x, v);
}

/* low, high -> dst (tent upsample and add) */
__kernel void bloom_upsample(__global const uchar* restrict low, int lw, int lh, __global const uchar* restrict high,
                             __global uchar* restrict dst, int dw, int dh, float radius, float scale, int has_low)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= dw || y >= dh) return;
    float4 v = clfx_load(high, y * dw + x, 4, DST_HALF);
    if (has_low) {
        float sx = (float)lw / (float)dw, sy = (float)lh / (float)dh;
        float4 t = (float4)(0.0f);
        for (int j = -1; j <= 1; ++j) {
            for (int i = -1; i <= 1; ++i) {
                float wt = (float)((2 - abs(i)) * (2 - abs(j)));
                float2 p = (float2)(((float)x + 0.5f + (float)i * radius) * sx, ((float)y + 0.5f + (float)j * radius) * sy);
                t += wt * clfx_bilinear(low, lw, lh, p, 4, SRC_HALF);
            }
        }
        v += t * (1.0f / 16.0f);
    }
    bloom_store(dst, y * dw + x, v * scale);
}
