/* temporal.cl - temporal accumulation of SSAO and SSGI (SsaoTemporalPass, SsgiTemporalPass; clfx/temporal.py).
 *
 * Kernels: temporal_store_guide (one work-item per full-res pixel), temporal_accumulate (one per pixel of the
 * raw buffer, ow x oh).
 * Rings (device buffers that outlive the frame, `slots` slots each, half floats, a slot's channels stored as
 * planes: channel c of value i at c * n + i):
 *   guide ring: per full-res pixel (depth, n.x, n.y, n.z) of the frame that wrote the slot (its view space;
 *   a depth that is not finite is stored as 0, sky);
 *   value ring: per raw pixel the frame's raw result (SRC_CH channels: 1 for SSAO, 4 for SSGI).
 * The history table holds n entries, newest first (ENTRY_FLOATS = 20 floats each): rows 0-2 of the 4x4
 * transform M from this frame's view space to the earlier frame's, that frame's (fx, fy, cx, cy), its slot and
 * its weight w_e (the frame's own raw result weighs 1; temporal.weights, clfx/temporal.py).
 *
 * temporal_accumulate, for raw pixel (x, y) standing for full-res position pos with depth d and normal n:
 *   p = view position of (pos, d); for each entry: q = M p, m = M n (rotation only), uv = the full-res pixel
 *   position of q in the earlier camera, and its four raw pixels t of the (ow, oh) grid around uv (bilinear
 *   weights, raw pixel centres at +0.5). Each t counts when the earlier frame's guide at the full-res pixel t
 *   stands for (depth g, normal gn) lies on this surface:
 *     q in front of the camera, t inside the frame, g not sky, |dot(P_t - q, m)| <= depth_tol * |q.z| (P_t =
 *     t's view point at depth g in the earlier camera: the distance to the surface's plane, which holds on a
 *     surface seen at a grazing angle too) and dot(gn, m) >= cos_tol.
 *   v_e = the bilinear average of the taps that count (their weights renormalised); the entry counts when those
 *   taps carry more than a quarter of the bilinear weight. v_e is clamped to [mean - clip sd, mean + clip sd] of
 *   this frame's raw values over its 5x5 neighbourhood (variance clipping; clip 0: none).
 *   out = (raw + sum w_e v_e) / (1 + sum w_e) over the entries that count.
 *   A sky pixel keeps its raw value. Entries are summed newest first, so the same window gives the same bits
 *   whatever slots it sits in.
 * With MOTION (a renderer's motion vectors, the graph input `motion`: per full-res pixel the offset from where
 * the surface was in the previous frame to where it is now, in pixels, clfx's axes: x right, y down; see
 * docs/processing.md for the renderers' conventions) the cameras are not used: the pixel is followed back
 * frame by frame, pos_k+1 = pos_k - motion_k(pos_k) (motion_0 this frame's, the others from the motion ring,
 * nearest pixel), the earlier raw pixel t holding pos_k+1; each step counts when the earlier guide
 * there is not sky, its depth is within depth_tol (temporal.motion_depth_tolerance) of the step before's
 * (|g - d_k| <= depth_tol * d_k: a surface's depth changes from frame to frame as it or the camera moves) and its
 * normal within the angle of the step before's, and the first step that does not count ends the trail. A step's
 * value is the bilinear average of the four raw pixels around pos_k+1 whose guides pass the same tests (t's own
 * when they carry no more than a quarter of the weight), clamped as above.
 * Both kernels write this frame's slot `slot` (guide, motion and raw value), which no entry reads.
 */
#include "clfx_view.h"

#define ENTRY_FLOATS 20

/* Half floats by integer operations: bit for bit what vload_half and vstore_half_rte give (round to nearest
 * even, overflow to infinity, NaN kept, subnormals), written out because Intel's CPU compiler vectorises no
 * kernel with two of OpenCL's own half conversions in it - and this one has a dozen. */
inline float temporal_h2f(uint h)
{
    uint sign = (h & 0x8000u) << 16, e = (h >> 10) & 0x1fu, m = h & 0x3ffu;
    uint normal = ((e + 112u) << 23) | (m << 13);
    uint special = 0x7f800000u | (m << 13);
    float sub = (float)m * 5.9604645e-8f; /* m * 2^-24, exact */
    uint bits = e == 0u ? as_uint(sub) : (e == 31u ? special : normal);
    return as_float(sign | bits);
}

inline ushort temporal_f2h(float x)
{
    uint f = as_uint(x), sign = f & 0x80000000u;
    f ^= sign;
    uint big = f > 0x7f800000u ? 0x7e00u : 0x7c00u;              /* NaN, or infinity for what overflows */
    uint small = as_uint(as_float(f) + 0.5f) - 0x3f000000u;      /* below 2^-14: the FPU rounds into place */
    uint normal = (f + 0xc8000fffu + ((f >> 13) & 1u)) >> 13;    /* rebias by -112 << 23, round half to even */
    uint o = f >= 0x47800000u ? big : (f < 0x38800000u ? small : normal);
    return (ushort)(o | (sign >> 16));
}

/* Four-channel slots are stored as four planes of n values each (channel c of value i at c * n + i). */
inline float4 temporal_load4(__global const ushort* p, int i, int n)
{
    return (float4)(temporal_h2f(p[i]), temporal_h2f(p[n + i]), temporal_h2f(p[2 * n + i]), temporal_h2f(p[3 * n + i]));
}

inline void temporal_store4(__global ushort* p, int i, int n, float4 v)
{
    p[i] = temporal_f2h(v.x);
    p[n + i] = temporal_f2h(v.y);
    p[2 * n + i] = temporal_f2h(v.z);
    p[3 * n + i] = temporal_f2h(v.w);
}

/* the frame's own result (SRC_CH, SRC_HALF) and the accumulated one (OUT_*), through the same conversions */
inline float4 temporal_load_src(__global const uchar* src, int i)
{
#if SRC_HALF
    __global const ushort* p = (__global const ushort*)src;
#if SRC_CH == 1
    return (float4)(temporal_h2f(p[i]), 0.0f, 0.0f, 1.0f);
#else
    return (float4)(temporal_h2f(p[4 * i]), temporal_h2f(p[4 * i + 1]), temporal_h2f(p[4 * i + 2]), temporal_h2f(p[4 * i + 3]));
#endif
#else
    return clfx_load(src, i, SRC_CH, 0);
#endif
}

inline void temporal_store_out(__global uchar* out, int i, float4 v)
{
#if OUT_HALF
    __global ushort* p = (__global ushort*)out;
#if OUT_CH == 1
    p[i] = temporal_f2h(v.x);
#else
    p[4 * i] = temporal_f2h(v.x);
    p[4 * i + 1] = temporal_f2h(v.y);
    p[4 * i + 2] = temporal_f2h(v.z);
    p[4 * i + 3] = temporal_f2h(v.w);
#endif
#else
    clfx_store(out, i, v, OUT_CH, 0);
#endif
}

/* a dot product written out: Intel's CPU compiler vectorises no kernel whose loop calls dot() on a float3 */
inline float temporal_dot(float3 a, float3 b)
{
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

/* depth, normals -> guide ring slot `slot` */
__kernel void temporal_store_guide(__global const float* restrict depth, __global const uchar* restrict normals,
                                   int fw, int fh, __global ushort* restrict guide_ring, int slot
#if MOTION
                                   , __global const uchar* restrict motion, __global ushort* restrict motion_ring
#endif
                                   )
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= fw || y >= fh) return;
    int i = y * fw + x;
    float3 n = clfx_decode_normal(clfx_load(normals, i, NORMALS_CH, NORMALS_HALF));
    float d = depth[i];
    if (!isfinite(d)) d = 0.0f;  /* sky however it was written: 0 is sky for every reader */
    int plane = fw * fh;
    temporal_store4(guide_ring + 4 * slot * plane, i, plane, (float4)(d, n));
#if MOTION
    float4 mv = clfx_load(motion, i, MOTION_CH, MOTION_HALF);
    motion_ring[2 * slot * plane + i] = temporal_f2h(isfinite(mv.x) ? mv.x : 0.0f);
    motion_ring[2 * slot * plane + plane + i] = temporal_f2h(isfinite(mv.y) ? mv.y : 0.0f);
#endif
}

/* value i of a ring slot (SRC_CH planes of n values from base) */
inline float4 temporal_ring_load(__global const ushort* base, int i, int n)
{
#if SRC_CH == 1
    return (float4)(temporal_h2f(base[i]), 0.0f, 0.0f, 0.0f);
#else
    return temporal_load4(base, i, n);
#endif
}

inline void temporal_ring_store(__global ushort* base, int i, int n, float4 v)
{
#if SRC_CH == 1
    base[i] = temporal_f2h(v.x);
#else
    temporal_store4(base, i, n, v);
#endif
}

/* raw (this frame), depth, normals, rings, table -> out; this frame's raw -> value ring slot `slot` */
__kernel void temporal_accumulate(__global const uchar* restrict src, __global const float* restrict depth,
                                  __global const uchar* restrict normals, int fw, int fh,
                                  __global uchar* restrict out, int ow, int oh, float4 cam,
                                  __global ushort* restrict ring, __global const ushort* restrict guide_ring,
                                  __global const float* restrict table, int n_entries, int slot,
                                  float depth_tol, float cos_tol, float clip, float background
#if MOTION
                                  , __global const uchar* restrict motion, __global const ushort* restrict motion_ring
#endif
                                  )
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= ow || y >= oh) return;
    int i = y * ow + x;
    float4 raw = temporal_load_src(src, i);
    int plane = ow * oh, gplane = fw * fh;
    temporal_ring_store(ring + SRC_CH * slot * plane, i, plane, raw);
    float2 pos;
    float d;
    float3 n;
    float4 acc = raw;
    float wsum = 1.0f;
    /* variance clipping: an earlier value is clamped to this frame's 5x5 neighbourhood mean +- clip standard
     * deviations (clip 0: no clamp), which rejects what the depth and normal tests let through - a shading
     * change, a disocclusion the guides do not see */
    float4 lo = (float4)(-INFINITY), hi = (float4)(INFINITY);
    if (clip > 0.0f) {
        float4 m1 = (float4)(0.0f), m2 = (float4)(0.0f);
        for (int dy = -2; dy <= 2; ++dy) {
            for (int dx = -2; dx <= 2; ++dx) {
                float4 c = temporal_load_src(src, clamp(y + dy, 0, oh - 1) * ow + clamp(x + dx, 0, ow - 1));
                m1 += c;
                m2 += c * c;
            }
        }
        m1 *= 1.0f / 25.0f;
        float4 sd = sqrt(fmax(m2 * (1.0f / 25.0f) - m1 * m1, (float4)(0.0f)));
        lo = m1 - clip * sd;
        hi = m1 + clip * sd;
    }
    if (clfx_guide_surface(depth, normals, x, y, ow, oh, fw, fh, background, &pos, &d, &n)) {
        float sx_scale = (float)ow / (float)fw, sy_scale = (float)oh / (float)fh;
#if MOTION
        /* motion vectors: follow the pixel back frame by frame, pos_(k+1) = pos_k - motion_k(pos_k), each step
         * tested against the step before it (depth within depth_tol, normal within the angle); the first step
         * that fails ends the trail (what lies behind an occlusion is another surface) */
        float2 cpos = pos;
        float cd = d;
        float3 cn = n;
        float2 mv = clfx_load(motion, clfx_pixel_index(pos, fw, fh), MOTION_CH, MOTION_HALF).xy;
        for (int e = 0; e < n_entries; ++e) {
            __global const float* t = table + e * ENTRY_FLOATS;
            int es = (int)t[16];
            float2 uv = cpos - (isfinite(mv.x) && isfinite(mv.y) ? mv : (float2)(0.0f));
            int tx = (int)floor(uv.x * sx_scale), ty = (int)floor(uv.y * sy_scale);
            if (tx < 0 || ty < 0 || tx >= ow || ty >= oh) break;
            int gi = clfx_pixel_index(clfx_full_pos(tx, ty, ow, oh, fw, fh), fw, fh);
            float4 g = temporal_load4(guide_ring + 4 * es * gplane, gi, gplane);
            if (clfx_is_sky(g.x, background) || fabs(g.x - cd) > depth_tol * cd || temporal_dot(g.yzw, cn) < cos_tol) break;
            float wgt = t[17];
            /* the value bilinear over the four raw pixels around uv whose guides pass the same tests (the
             * nearest one's when they carry too little of the weight) */
            float ux = uv.x * sx_scale - 0.5f, uy = uv.y * sy_scale - 0.5f;
            float bx = floor(ux), by = floor(uy), fx = ux - bx, fy = uy - by;
            float4 vsum = (float4)(0.0f);
            float bsum = 0.0f;
            for (int k = 0; k < 4; ++k) {
                int kx = clamp((int)bx + (k & 1), 0, ow - 1), ky = clamp((int)by + (k >> 1), 0, oh - 1);
                float bw = ((k & 1) ? fx : 1.0f - fx) * ((k >> 1) ? fy : 1.0f - fy);
                float4 gk = temporal_load4(guide_ring + 4 * es * gplane,
                                           clfx_pixel_index(clfx_full_pos(kx, ky, ow, oh, fw, fh), fw, fh), gplane);
                int okk = !clfx_is_sky(gk.x, background) && fabs(gk.x - cd) <= depth_tol * cd &&
                          temporal_dot(gk.yzw, cn) >= cos_tol;
                float4 vk = temporal_ring_load(ring + SRC_CH * es * plane, ky * ow + kx, plane);
                vsum += okk ? bw * vk : (float4)(0.0f);
                bsum += okk ? bw : 0.0f;
            }
            float4 vn = temporal_ring_load(ring + SRC_CH * es * plane, ty * ow + tx, plane);
            acc += wgt * clamp(bsum > 0.25f ? vsum / bsum : vn, lo, hi);
            wsum += wgt;
            int mi = clfx_pixel_index(uv, fw, fh);
            mv = (float2)(temporal_h2f(motion_ring[2 * es * gplane + mi]),
                          temporal_h2f(motion_ring[2 * es * gplane + gplane + mi]));
            cpos = uv;
            cd = g.x;
            cn = g.yzw;
        }
#else
        float3 p = clfx_view_pos(pos.x, pos.y, d, cam);
        for (int e = 0; e < n_entries; ++e) {
            __global const float* t = table + e * ENTRY_FLOATS;
            float3 r0 = (float3)(t[0], t[1], t[2]), r1 = (float3)(t[4], t[5], t[6]), r2 = (float3)(t[8], t[9], t[10]);
            float3 q = (float3)(temporal_dot(r0, p) + t[3], temporal_dot(r1, p) + t[7], temporal_dot(r2, p) + t[11]);
            float3 m = (float3)(temporal_dot(r0, n), temporal_dot(r1, n), temporal_dot(r2, n));
            float4 cs = (float4)(t[12], t[13], t[14], t[15]);
            int es = (int)t[16];
            int front = q.z < -1e-6f;
            float2 uv = clfx_project((float3)(q.xy, front ? q.z : -1.0f), cs);
            /* bilinear over the four raw pixels around uv (centres at +0.5), each tested on its own; the taps
             * that count are renormalised, so an edge takes only this surface's side */
            float ux = uv.x * sx_scale - 0.5f, uy = uv.y * sy_scale - 0.5f;
            float bx = floor(ux), by = floor(uy), fx = ux - bx, fy = uy - by;
            float4 vsum = (float4)(0.0f);
            float bsum = 0.0f;
            for (int k = 0; k < 4; ++k) {
                int tx = (int)bx + (k & 1), ty = (int)by + (k >> 1);
                float bw = ((k & 1) ? fx : 1.0f - fx) * ((k >> 1) ? fy : 1.0f - fy);
                int inside = front && tx >= 0 && ty >= 0 && tx < ow && ty < oh;
                tx = clamp(tx, 0, ow - 1);  /* (every lane reads something: the tests below decide) */
                ty = clamp(ty, 0, oh - 1);
                float2 tp = clfx_full_pos(tx, ty, ow, oh, fw, fh);
                float4 g = temporal_load4(guide_ring + 4 * es * gplane, clfx_pixel_index(tp, fw, fh), gplane);
                float3 pt = clfx_view_pos(tp.x, tp.y, g.x, cs);
                int ok = inside && !clfx_is_sky(g.x, background) &&
                         fabs(temporal_dot(pt - q, m)) <= depth_tol * -q.z && temporal_dot(g.yzw, m) >= cos_tol;
                float4 v = temporal_ring_load(ring + SRC_CH * es * plane, ty * ow + tx, plane);
                vsum += ok ? bw * v : (float4)(0.0f);
                bsum += ok ? bw : 0.0f;
            }
            /* the entry counts where the taps that passed carry a fair share of the bilinear weight */
            int ok = bsum > 0.25f;
            float4 v = clamp(vsum / fmax(bsum, 1e-6f), lo, hi);
            float wgt = ok ? t[17] : 0.0f;
            acc += ok ? wgt * v : (float4)(0.0f);
            wsum += wgt;
        }
#endif
    }
    temporal_store_out(out, i, acc / wsum);
}
