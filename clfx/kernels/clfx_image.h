/* clfx_image.h - loading and storing pixels of clfx images, bilinear taps, pixel hash noise.
 *
 * Images are row-major buffers of CH channels (1, 2 or 4) stored as float32 or float16. Kernels take
 * them as `__global const uchar*` and read them through clfx_load(buf, index, CH, HALF), where CH and
 * HALF are compile-time constants (the graph passes -DNAME_CH=.. -DNAME_HALF=..), so every branch below
 * folds away. Half storage uses vload_half/vstore_half_rte (core OpenCL, no cl_khr_fp16).
 *
 * Expansion to float4 on load: 1 channel -> (v, v, v, 1); 2 channels -> (x, y, 0, 1); 4 -> as stored.
 * Store writes .x, .xy or .xyzw.
 * Pixel (0,0) is top-left; a pixel centre is at +0.5. Bilinear taps clamp to the edge.
 */
#ifndef CLFX_IMAGE_H
#define CLFX_IMAGE_H

/* Contraction of a*b+c into fma stays allowed (the OpenCL default): `#pragma OPENCL FP_CONTRACT OFF` made
 * SsrPass 2.5x slower on PoCL and did not change how closely NVIDIA and PoCL agree. */

/* CLFX_VECTORIZE before a kernel's name asks Intel's CPU runtime to run 8 work-items per SIMD instruction
 * where its cost heuristic would run them one by one (cl_intel_vec_len_hint; measured on the 720p High chain:
 * ssao_gtao 2x faster that way). Other drivers see nothing. */
#ifdef cl_intel_vec_len_hint
#define CLFX_VECTORIZE __attribute__((intel_vec_len_hint(8)))
#else
#define CLFX_VECTORIZE
#endif
/* CLFX_VEC4: four work-items a vector (the DoF gathers, with a dozen float3 accumulators each: 1.6x faster than
 * Intel's own choice of 16, and than 8 or 1, measured in one run at 720p) */
#ifdef cl_intel_vec_len_hint
#define CLFX_VEC4 __attribute__((intel_vec_len_hint(4)))
#else
#define CLFX_VEC4
#endif

inline float4 clfx_load(__global const uchar* buf, int i, const int ch, const int is_half)
{
    if (is_half) {
        __global const half* p = (__global const half*)buf;
        if (ch == 4) return vload_half4(i, p);
        if (ch == 2) { float2 v = vload_half2(i, p); return (float4)(v.x, v.y, 0.0f, 1.0f); }
        float v = vload_half(i, p);
        return (float4)(v, v, v, 1.0f);
    }
    __global const float* p = (__global const float*)buf;
    if (ch == 4) return vload4(i, p);
    if (ch == 2) { float2 v = vload2(i, p); return (float4)(v.x, v.y, 0.0f, 1.0f); }
    float v = p[i];
    return (float4)(v, v, v, 1.0f);
}

inline void clfx_store(__global uchar* buf, int i, float4 v, const int ch, const int is_half)
{
    if (is_half) {
        __global half* p = (__global half*)buf;
        if (ch == 4) vstore_half4_rte(v, i, p);
        else if (ch == 2) vstore_half2_rte(v.xy, i, p);
        else vstore_half_rte(v.x, i, p);
        return;
    }
    __global float* p = (__global float*)buf;
    if (ch == 4) vstore4(v, i, p);
    else if (ch == 2) vstore2(v.xy, i, p);
    else p[i] = v.x;
}

/* Bilinear tap at continuous pixel position pos (pixel centres at +0.5), clamped to the edge. */
inline float4 clfx_bilinear(__global const uchar* buf, int w, int h, float2 pos, const int ch, const int is_half)
{
    float x = pos.x - 0.5f, y = pos.y - 0.5f;
    float x0f = floor(x), y0f = floor(y);
    float fx = x - x0f, fy = y - y0f;
    int x0 = clamp((int)x0f, 0, w - 1), x1 = clamp((int)x0f + 1, 0, w - 1);
    int y0 = clamp((int)y0f, 0, h - 1), y1 = clamp((int)y0f + 1, 0, h - 1);
    float4 a = clfx_load(buf, y0 * w + x0, ch, is_half);
    float4 b = clfx_load(buf, y0 * w + x1, ch, is_half);
    float4 c = clfx_load(buf, y1 * w + x0, ch, is_half);
    float4 d = clfx_load(buf, y1 * w + x1, ch, is_half);
    return mix(mix(a, b, fx), mix(c, d, fx), fy);
}

/* Sample an image of size (sw, sh) at the centre of destination pixel (x, y) of a (dw, dh) frame:
 * the usual resample mapping src = (dst + 0.5) * s / d. */
inline float4 clfx_resample(__global const uchar* buf, int sw, int sh, int x, int y, int dw, int dh,
                            const int ch, const int is_half)
{
    float2 pos = (float2)(((float)x + 0.5f) * (float)sw / (float)dw, ((float)y + 0.5f) * (float)sh / (float)dh);
    return clfx_bilinear(buf, sw, sh, pos, ch, is_half);
}

/* Deterministic noise: lowbias32 integer hash (C. Wellons), chained over (x, y, frame, seed). */
inline uint clfx_hash_u32(uint x)
{
    x ^= x >> 16; x *= 0x7feb352dU;
    x ^= x >> 15; x *= 0x846ca68bU;
    x ^= x >> 16;
    return x;
}

inline uint clfx_hash4(uint a, uint b, uint c, uint d)
{
    return clfx_hash_u32(a ^ clfx_hash_u32(b ^ clfx_hash_u32(c ^ clfx_hash_u32(d))));
}

/* Uniform in [0, 1) with 24 bits, exactly representable in float. */
inline float clfx_u01(uint h)
{
    return (float)(h >> 8) * (1.0f / 16777216.0f);
}

/* Triangular noise in [-0.5, 0.5] LSB of a quantisation to `levels` steps (two uniform hashes of pixel, frame
 * and seed), added to t and clamped to [0, 1]. */
inline float3 clfx_dither(float3 t, int x, int y, uint frame, uint seed, float levels)
{
    uint h = clfx_hash4((uint)x, (uint)y, frame, seed);
    float n = 0.5f * (clfx_u01(h) + clfx_u01(clfx_hash_u32(h ^ 0x9e3779b9U)) - 1.0f);
    return clamp(t + n / levels, 0.0f, 1.0f);
}

#endif
