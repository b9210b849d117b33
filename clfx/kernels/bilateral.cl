/* bilateral.cl - the depth- and normal-guided blur of SsaoBlurPass, SsgiBlurPass and SsrBlurPass.
 *
 * Kernels: bilateral_pack_guide (depth + normals -> one float4 guide per pixel of src), then bilateral_blur
 * (one work-item per pixel of src/dst, which share a size: full or low res) over a (2r + 1)^2 square, or,
 * separable, twice: over the row (r, 0) into a temporary, then over the column (0, r): 2 (2r + 1) taps instead
 * of (2r + 1)^2, the same weights restricted to a row and a column (an approximation of the square: a tap off
 * both axes is weighed through the pixel between them).
 * Inputs: src (SRC_CH/SRC_HALF), depth (full res, float32), normals (full res, NORMALS_CH/NORMALS_HALF).
 * A low-res pixel's guide is the full-res pixel it stands for (clfx_guide_index in clfx_view.h).
 * Weight of tap q around centre c, over a (2r+1)^2 square:
 *   spatial exp(-|q - c|^2 / (2 sigma^2))
 *   x depth: exp(-|z_q - z_c| / (depth_k z_c))            (depth_hard = 0; SSAO, SSGI)
 *            1 if |z_q - z_c| <= depth_k z_c, else 0      (depth_hard = 1; SSR)
 *   x normal: max(dot(n_q, n_c), 0)^NORMAL_POW
 * Taps outside the frame or on sky get no weight. BLUR_MODE selects what is averaged:
 *   0 - scalar (SSAO visibility); sky centres keep their value (1)
 *   1 - RGB (SSGI light), alpha copied; sky centres -> 0
 *   2 - SSR (rgb, confidence): rgb is averaged with weight x confidence (unhit taps do not darken the
 *       colour), confidence with the plain weight; sky centres -> 0
 */
#include "clfx_view.h"

#ifndef BLUR_MODE
#define BLUR_MODE 0
#endif
#ifndef SAME_SIZE      /* 1 when src is full resolution: guide index = pixel index */
#define SAME_SIZE 0
#endif
#ifndef NORMAL_POW     /* a power of two (8, 16): evaluated by repeated squaring */
#define NORMAL_POW 8
#endif

inline float bilateral_normal_weight(float c)
{
    float v = fmax(c, 0.0f);
    for (int p = 1; p < NORMAL_POW; p *= 2) v *= v;
    return v;
}

#if SAME_SIZE
#define GUIDE(qx, qy) ((qy) * w + (qx))
#else
#define GUIDE(qx, qy) clfx_guide_index(qx, qy, w, h, fw, fh)
#endif

/* depth, normals -> guide: per pixel of the blur's image, the guide it stands for as (unit normal, depth),
 * or w = -1 for sky, so the blur reads one float4 per tap instead of a depth and a normal to decode. */
__kernel void bilateral_pack_guide(__global const float* restrict depth, __global const uchar* restrict normals,
                                   int fw, int fh, __global float4* restrict guide, int w, int h, float background)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float z;
    float3 n;
    int surface = clfx_surface(depth, normals, GUIDE(x, y), background, &z, &n);
    guide[y * w + x] = surface ? (float4)(n, z) : (float4)(0.0f, 0.0f, 0.0f, -1.0f);
}

/* What a sky centre becomes (BLUR_MODE: 0 keeps its value, 1 keeps only alpha, 2 is 0). */
inline float4 bilateral_sky(float4 centre)
{
#if BLUR_MODE == 0
    return centre;
#else
    return (float4)(0.0f, 0.0f, 0.0f, BLUR_MODE == 1 ? centre.w : 0.0f);
#endif
}

/* Adds tap v of weight wgt to the sums (BLUR_MODE 2: colour weighted by confidence too). */
inline void bilateral_add(float4 v, float wgt, float4* acc, float* wsum, float* csum)
{
#if BLUR_MODE == 2
    (*acc).xyz += wgt * v.w * v.xyz;
    *csum += wgt * v.w;
    (*acc).w += wgt * v.w;
#else
    *acc += wgt * v;
#endif
    *wsum += wgt;
}

/* The blurred value from the sums (the centre where nothing counted). */
inline float4 bilateral_result(float4 acc, float wsum, float csum, float4 centre)
{
#if BLUR_MODE == 0
    return wsum > 0.0f ? acc / wsum : centre;
#elif BLUR_MODE == 1
    return wsum > 0.0f ? (float4)(acc.xyz / wsum, centre.w) : centre;
#else
    return wsum > 0.0f ? (float4)(csum > 0.0f ? acc.xyz / csum : (float3)(0.0f), acc.w / wsum) : centre;
#endif
}

/* src + guide -> dst, over the (2 radius_x + 1) x (2 radius_y + 1) rectangle around each pixel: the square
 * (r, r), or a row (r, 0) then a column (0, r) for the separable blur */
__kernel void bilateral_blur(__global const uchar* restrict src, int w, int h, __global const float4* restrict guide,
                             __global uchar* restrict dst, int radius_x, int radius_y, float inv_two_sigma2,
                             float depth_k, int depth_hard)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int ci = y * w + x;
    float4 gc = guide[ci];
    float zc = gc.w;
    float3 nc = gc.xyz;
    float4 centre = clfx_load(src, ci, SRC_CH, SRC_HALF);
    if (zc < 0.0f) {
        clfx_store(dst, ci, bilateral_sky(centre), SRC_CH, SRC_HALF);
        return;
    }
    float4 acc = (float4)(0.0f);
    float wsum = 0.0f, csum = 0.0f;
    float dk = depth_k * zc, inv_dk = 1.0f / dk;
    for (int dy = -radius_y; dy <= radius_y; ++dy) {
        int qy = y + dy;
        if (qy < 0 || qy >= h) continue;
        for (int dx = -radius_x; dx <= radius_x; ++dx) {
            int qx = x + dx;
            if (qx < 0 || qx >= w) continue;
            float4 gq = guide[qy * w + qx];
            if (gq.w < 0.0f) continue;
            float dz = fabs(gq.w - zc);
            if (depth_hard && dz > dk) continue;
            float wn = bilateral_normal_weight(dot(gq.xyz, nc));
            if (wn <= 0.0f) continue;
            float wgt = exp(-(float)(dx * dx + dy * dy) * inv_two_sigma2 - (depth_hard ? 0.0f : dz * inv_dk)) * wn;
            bilateral_add(clfx_load(src, qy * w + qx, SRC_CH, SRC_HALF), wgt, &acc, &wsum, &csum);
        }
    }
    clfx_store(dst, ci, bilateral_result(acc, wsum, csum, centre), SRC_CH, SRC_HALF);
}
