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
 *       colour), confidence with the plain weight where the centre's own is above 0 (a miss stays a miss: the
 *       blur does not spread a reflection past its edge, which made false hits); sky centres -> 0
 *
 * The edge blur (bilateral_edges, the default): bilateral_edge_weights computes, once per pixel p, the weight
 * of the edge to its right neighbour and to the one below (the same depth and normal terms for the pair, the
 * depth scaled by the nearer of the two: min(z_p, z_q)), stored as float16 in two planes (rows, columns);
 * 0 where either side is sky or outside; a sky pixel's edges are -1 (its centre marker). bilateral_edge_rows,
 * then bilateral_edge_cols, run along a row, then a column: tap c + i weighs spatial(i) x the product of the edges crossed between c and c + i, so per tap it
 * reads one value and one edge and multiplies (no exp, no guide). On a surface whose depth changes
 * monotonically the product of the depth terms is about the centre's own term exp(-|z_q - z_c| / (k z)); an
 * edge that stops the walk (a silhouette, a crease) stops every tap beyond it. spatial(i) =
 * exp(-i^2 / (2 sigma^2)) comes from a table (`gauss`, radius + 1 entries).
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

/* The blurred value from the sums (the centre where nothing counted). BLUR_MODE 2: a centre of confidence 0
 * keeps it (a pixel whose own ray found nothing is not given its neighbours' reflections: the blur smooths the
 * hits, it does not spread them past a reflection's edge). */
inline float4 bilateral_result(float4 acc, float wsum, float csum, float4 centre)
{
#if BLUR_MODE == 0
    return wsum > 0.0f ? acc / wsum : centre;
#elif BLUR_MODE == 1
    return wsum > 0.0f ? (float4)(acc.xyz / wsum, centre.w) : centre;
#else
    return wsum > 0.0f ? (float4)(csum > 0.0f ? acc.xyz / csum : (float3)(0.0f), centre.w > 0.0f ? acc.w / wsum : 0.0f)
                       : centre;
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

/* The weight of the edge between neighbours p and q (see the header): 0 unless both are surface. */
inline float bilateral_pair(int surf_p, float zp, float3 np_, int surf_q, float zq, float3 nq, float depth_k,
                            int depth_hard)
{
    if (!surf_p || !surf_q) return 0.0f;
    float dz = fabs(zq - zp), dk = depth_k * fmin(zp, zq);
    float wd = depth_hard ? (dz <= dk ? 1.0f : 0.0f) : exp(-dz / dk);
    return wd * bilateral_normal_weight(dot(np_, nq));
}

/* depth, normals -> edges: two float16 planes of the blur's image size, the edges to (x + 1, y), then those
 * to (x, y + 1). */
__kernel CLFX_VECTORIZE void bilateral_edge_weights(__global const float* restrict depth,
                                                    __global const uchar* restrict normals, int fw, int fh,
                                                    __global half* restrict edges, int w, int h, float background,
                                                    float depth_k, int depth_hard)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float zc = 0.0f, zr = 0.0f, zd = 0.0f;
    float3 nc = (float3)(0.0f), nr = (float3)(0.0f), nd = (float3)(0.0f);
    int sc = clfx_surface(depth, normals, GUIDE(x, y), background, &zc, &nc);
    int sr = x + 1 < w && clfx_surface(depth, normals, GUIDE(x + 1, y), background, &zr, &nr);
    int sd = y + 1 < h && clfx_surface(depth, normals, GUIDE(x, y + 1), background, &zd, &nd);
    float2 e = sc ? (float2)(bilateral_pair(sc, zc, nc, sr, zr, nr, depth_k, depth_hard),
                             bilateral_pair(sc, zc, nc, sd, zd, nd, depth_k, depth_hard))
                  : (float2)(-1.0f);
    vstore_half(e.x, y * w + x, edges);  /* two planes: the rows' edges, then the columns' */
    vstore_half(e.y, w * h + y * w + x, edges);
}

/* The tap pair at distance i along the axis: the edge forwards is stored at element offset FWD_E from the
 * centre (c + i - 1 along the axis), the one backwards at the backward tap itself, BACK_Q (c - i); FWD_Q and
 * BACK_Q are the taps' offsets, clamped to the frame by the caller where needed; the edges lie in the plane of
 * the axis (`plane`). */
#define BILATERAL_EDGE_TAPS(FWD_E, FWD_Q, BACK_Q, BACK_OK)                                                 \
    up *= fmax(vload_half(plane + ci + (FWD_E), edges), 0.0f);                                             \
    down *= (BACK_OK) ? fmax(vload_half(plane + ci + (BACK_Q), edges), 0.0f) : 0.0f;                       \
    bilateral_add(clfx_load(src, ci + (FWD_Q), SRC_CH, SRC_HALF), gauss[i] * up, &acc, &wsum, &csum);      \
    bilateral_add(clfx_load(src, ci + (BACK_Q), SRC_CH, SRC_HALF), gauss[i] * down, &acc, &wsum, &csum);

/* src + edges -> dst along one axis (0: the row, 1: the column; each kernel below passes a constant, so once
 * inlined the taps' addresses are affine in the work-item and load as vectors) over `radius` taps each side.
 * Away from the frame's ends (all but `radius` pixels at each end) no index needs clamping. */
inline void bilateral_edge_blur(__global const uchar* restrict src, int w, int h, __global const half* restrict edges,
                                __global uchar* restrict dst, int radius, __global const float* restrict gauss,
                                const int axis)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int ci = y * w + x;
    float4 centre = clfx_load(src, ci, SRC_CH, SRC_HALF);
    if (vload_half(ci, edges) < 0.0f) {  /* a sky centre */
        clfx_store(dst, ci, bilateral_sky(centre), SRC_CH, SRC_HALF);
        return;
    }
    int pos = axis ? y : x, len = axis ? h : w, stride = axis ? w : 1, plane = axis * w * h;
    float4 acc = (float4)(0.0f);
    float wsum = 0.0f, csum = 0.0f;
    bilateral_add(centre, gauss[0], &acc, &wsum, &csum);
    float up = 1.0f, down = 1.0f;  /* the products of the edges crossed so far, forwards and backwards */
    if (pos >= radius && pos + radius < len) {
        for (int i = 1; i <= radius; ++i) {
            BILATERAL_EDGE_TAPS((i - 1) * stride, i * stride, -i * stride, 1)
        }
    } else {
        /* the frame's last pixel has edge 0 forwards, so the clamped taps beyond it carry no weight */
        for (int i = 1; i <= radius; ++i) {
            int ef = min(pos + i - 1, len - 1) - pos, qf = min(pos + i, len - 1) - pos, qb = max(pos - i, 0) - pos;
            BILATERAL_EDGE_TAPS(ef * stride, qf * stride, qb * stride, pos - i >= 0)
        }
    }
    clfx_store(dst, ci, bilateral_result(acc, wsum, csum, centre), SRC_CH, SRC_HALF);
}

__kernel CLFX_VECTORIZE void bilateral_edge_rows(__global const uchar* restrict src, int w, int h,
                                                 __global const half* restrict edges, __global uchar* restrict dst,
                                                 int radius, __global const float* restrict gauss)
{
    bilateral_edge_blur(src, w, h, edges, dst, radius, gauss, 0);
}

__kernel CLFX_VECTORIZE void bilateral_edge_cols(__global const uchar* restrict src, int w, int h,
                                                 __global const half* restrict edges, __global uchar* restrict dst,
                                                 int radius, __global const float* restrict gauss)
{
    bilateral_edge_blur(src, w, h, edges, dst, radius, gauss, 1);
}
