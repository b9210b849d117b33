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
 *   position of q in the earlier camera, and t = the raw pixel of the (ow, oh) grid holding uv (nearest: no
 *   blur of the history). The earlier frame's guide at the full-res pixel t stands for (depth g, normal gn)
 *   counts when it lies on this surface:
 *     q in front of the camera, t inside the frame, g not sky, |dot(P_t - q, m)| <= depth_tol * |q.z| (P_t =
 *     t's view point at depth g in the earlier camera: the distance to the surface's plane, which holds on a
 *     surface seen at a grazing angle too) and dot(gn, m) >= cos_tol.
 *   out = (raw + sum w_e v_e) / (1 + sum w_e) over the entries that count (v_e: the earlier raw value at t).
 *   A sky pixel keeps its raw value. Entries are summed newest first, so the same window gives the same bits
 *   whatever slots it sits in.
 * With MOTION (a renderer's motion vectors, the graph input `motion`: per full-res pixel the offset from where
 * the surface was in the previous frame to where it is now, in pixels, clfx's axes: x right, y down; see
 * docs/processing.md for the renderers' conventions) the cameras are not used: the pixel is followed back
 * frame by frame, pos_k+1 = pos_k - motion_k(pos_k) (motion_0 this frame's, the others from the motion ring,
 * nearest pixel), the earlier raw pixel t holding pos_k+1 as above; each step counts when the earlier guide
 * there is not sky, its depth is within depth_tol (temporal.motion_depth_tolerance) of the step before's
 * (|g - d_k| <= depth_tol * d_k: a surface's depth changes from frame to frame as it or the camera moves) and its
 * normal within the angle of the step before's, and the first step that does not count ends the trail.
 * Both kernels write this frame's slot `slot` (guide, motion and raw value), which no entry reads.
 */
#include "clfx_view.h"

#define ENTRY_FLOATS 20

/* Four-channel slots are stored as four planes of n values each (channel c of value i at c * n + i): Intel's
 * CPU compiler does not vectorise a kernel with vload_half4/vstore_half4, nor one whose four adjacent
 * vstore_half it merges into one. */
inline float4 temporal_load4(__global const half* p, int i, int n)
{
    return (float4)(vload_half(i, p), vload_half(n + i, p), vload_half(2 * n + i, p), vload_half(3 * n + i, p));
}

inline void temporal_store4(__global half* p, int i, int n, float4 v)
{
    vstore_half(v.x, i, p);
    vstore_half(v.y, n + i, p);
    vstore_half(v.z, 2 * n + i, p);
    vstore_half(v.w, 3 * n + i, p);
}

/* depth, normals -> guide ring slot `slot` */
__kernel void temporal_store_guide(__global const float* restrict depth, __global const uchar* restrict normals,
                                   int fw, int fh, __global half* restrict guide_ring, int slot
#if MOTION
                                   , __global const uchar* restrict motion, __global half* restrict motion_ring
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
    vstore_half(isfinite(mv.x) ? mv.x : 0.0f, 2 * slot * plane + i, motion_ring);
    vstore_half(isfinite(mv.y) ? mv.y : 0.0f, 2 * slot * plane + plane + i, motion_ring);
#endif
}

/* value i of a ring slot (SRC_CH planes of n values from base) */
inline float4 temporal_ring_load(__global const half* base, int i, int n)
{
#if SRC_CH == 1
    return (float4)(vload_half(i, base), 0.0f, 0.0f, 0.0f);
#else
    return temporal_load4(base, i, n);
#endif
}

inline void temporal_ring_store(__global half* base, int i, int n, float4 v)
{
#if SRC_CH == 1
    vstore_half(v.x, i, base);
#else
    temporal_store4(base, i, n, v);
#endif
}

/* raw (this frame), depth, normals, rings, table -> out; this frame's raw -> value ring slot `slot` */
__kernel void temporal_accumulate(__global const uchar* restrict src, __global const float* restrict depth,
                                  __global const uchar* restrict normals, int fw, int fh,
                                  __global uchar* restrict out, int ow, int oh, float4 cam,
                                  __global half* restrict ring, __global const half* restrict guide_ring,
                                  __global const float* restrict table, int n_entries, int slot,
                                  float depth_tol, float cos_tol, float background
#if MOTION
                                  , __global const uchar* restrict motion, __global const half* restrict motion_ring
#endif
                                  )
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= ow || y >= oh) return;
    int i = y * ow + x;
    float4 raw = clfx_load(src, i, SRC_CH, SRC_HALF);
    int plane = ow * oh, gplane = fw * fh;
    temporal_ring_store(ring + SRC_CH * slot * plane, i, plane, raw);
    float2 pos;
    float d;
    float3 n;
    float4 acc = raw;
    float wsum = 1.0f;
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
            if (clfx_is_sky(g.x, background) || fabs(g.x - cd) > depth_tol * cd || dot(g.yzw, cn) < cos_tol) break;
            float wgt = t[17];
            acc += wgt * temporal_ring_load(ring + SRC_CH * es * plane, ty * ow + tx, plane);
            wsum += wgt;
            int mi = clfx_pixel_index(uv, fw, fh);
            mv = (float2)(vload_half(2 * es * gplane + mi, motion_ring), vload_half(2 * es * gplane + gplane + mi, motion_ring));
            cpos = uv;
            cd = g.x;
            cn = g.yzw;
        }
#else
        float3 p = clfx_view_pos(pos.x, pos.y, d, cam);
        for (int e = 0; e < n_entries; ++e) {
            __global const float* t = table + e * ENTRY_FLOATS;
            float3 r0 = (float3)(t[0], t[1], t[2]), r1 = (float3)(t[4], t[5], t[6]), r2 = (float3)(t[8], t[9], t[10]);
            float3 q = (float3)(dot(r0, p) + t[3], dot(r1, p) + t[7], dot(r2, p) + t[11]);
            if (q.z >= -1e-6f) continue;
            float3 m = (float3)(dot(r0, n), dot(r1, n), dot(r2, n));
            float4 cs = (float4)(t[12], t[13], t[14], t[15]);
            int es = (int)t[16];
            float2 uv = clfx_project(q, cs);
            int tx = (int)floor(uv.x * sx_scale), ty = (int)floor(uv.y * sy_scale);
            if (tx < 0 || ty < 0 || tx >= ow || ty >= oh) continue;
            float2 tp = clfx_full_pos(tx, ty, ow, oh, fw, fh);
            float4 g = temporal_load4(guide_ring + 4 * es * gplane, clfx_pixel_index(tp, fw, fh), gplane);
            float3 pt = clfx_view_pos(tp.x, tp.y, g.x, cs);
            if (clfx_is_sky(g.x, background) || fabs(dot(pt - q, m)) > depth_tol * -q.z || dot(g.yzw, m) < cos_tol)
                continue;
            float wgt = t[17];
            float4 num = wgt * temporal_ring_load(ring + SRC_CH * es * plane, ty * ow + tx, plane);
            acc += num;
            wsum += wgt;
        }
#endif
    }
    clfx_store(out, i, acc / wsum, SRC_CH, OUT_HALF);
}
