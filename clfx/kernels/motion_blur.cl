/* motion_blur.cl - MotionBlurPass: motion blur from the renderer's motion vectors by the reconstruction filter of
 * McGuire, Hennessy, Bukowski and Osman, "A Reconstruction Filter for Plausible Motion Blur" (I3D 2012).
 *
 * Inputs: src (scene colour, SRC_CH/SRC_HALF), depth (float32; sky any value >= background), motion (2 ch float32:
 * now minus before in pixels, x right, y down: clfx's axes). A pixel's half-streak is
 *   v = m / vector_frames * shutter / 2, with |2 v| (the streak) set to 0 below min_speed and scaled to max_speed
 *   above it (direction kept);
 * the blur spreads each pixel over [X - v, X + v] (a shutter centred on the frame).
 * Kernels:
 *   mb_tile_max (one work-item per K x K tile, K = tile px): the v of largest length in the tile;
 *   mb_neighbor_max (per tile): the largest of the 3x3 tiles around it (vN);
 *   mb_gather (per pixel X): where |vN| < 0.5 px, X's colour. Else a sum of weights w and colours: X itself
 *   with w = 1 / max(|v_X|, 0.5), and `samples` taps Y = nearest pixel to X + vN t, t = -1 + 2 (i + 1/2 + j) /
 *   samples (i = 0 .. samples - 1; j in [-1/2, 1/2) hashed per pixel from seed), dist = |vN t|, with
 *     f = front(Y, X), b = front(X, Y), front(a, b) = clamp(1 - (d_a - d_b) / (0.02 min(d_a, d_b)), 0, 1)
 *     (a is not farther than b by more than 2 % of depth),
 *     cone(r, s) = clamp(1 - r / s, 0, 1), cylinder(r, s) = 1 - smoothstep(0.95 s, 1.05 s, r),
 *     w_Y = f cone(dist, |v_Y|) + b cone(dist, |v_X|) + 2 cylinder(dist, |v_Y|) cylinder(dist, |v_X|)
 *   (a blurry Y in front of X; X blurry over a background Y; both blurry); the result is sum(w C) / sum(w).
 *   Sky depth counts as 1e9.
 *   trailing = 1 (a shutter that closes at the frame, [t - shutter, t]): each pixel's streak lies behind it, 2 |v|
 *   long, so X gathers from ahead of it: t + 1 in place of t (taps over [X, X + 2 vN]), and every |v| above
 *   (|v_X|, |v_Y|) is its reach 2 |v|.
 */
#include "clfx_image.h"

inline float2 mb_velocity(__global const float* motion, int i, float scale, float min_speed, float max_speed)
{
    float2 v = (float2)(motion[2 * i], motion[2 * i + 1]) * scale;  /* the half-streak */
    float streak = 2.0f * length(v);
    if (!(streak >= min_speed) || streak == 0.0f) return (float2)(0.0f);
    return streak > max_speed ? v * (max_speed / streak) : v;
}

inline float mb_depth(__global const float* depth, int i, float background)
{
    float d = depth[i];
    return (d >= background || !(d > 0.0f)) ? 1e9f : d;
}

/* best = v where v is longer than every vector before it (the first of equals stays) */
inline void mb_keep_longest(float2 v, float2* best, float* best2)
{
    float l2 = dot(v, v);
    if (l2 > *best2) {
        *best2 = l2;
        *best = v;
    }
}

/* motion -> tiles: the longest half-streak of each K x K tile */
__kernel void mb_tile_max(__global const float* restrict motion, int w, int h, __global float* restrict tiles,
                          int tw, int th, int k, float scale, float min_speed, float max_speed)
{
    int tx = get_global_id(0), ty = get_global_id(1);
    if (tx >= tw || ty >= th) return;
    float2 best = (float2)(0.0f);
    float best2 = 0.0f;
    for (int y = ty * k; y < min(ty * k + k, h); ++y)
        for (int x = tx * k; x < min(tx * k + k, w); ++x)
            mb_keep_longest(mb_velocity(motion, y * w + x, scale, min_speed, max_speed), &best, &best2);
    tiles[2 * (ty * tw + tx)] = best.x;
    tiles[2 * (ty * tw + tx) + 1] = best.y;
}

/* tiles -> neighbours: the longest half-streak of the 3x3 tiles around each tile */
__kernel void mb_neighbor_max(__global const float* restrict tiles, __global float* restrict neighbours, int tw,
                              int th)
{
    int tx = get_global_id(0), ty = get_global_id(1);
    if (tx >= tw || ty >= th) return;
    float2 best = (float2)(0.0f);
    float best2 = 0.0f;
    for (int j = max(ty - 1, 0); j <= min(ty + 1, th - 1); ++j)
        for (int i = max(tx - 1, 0); i <= min(tx + 1, tw - 1); ++i)
            mb_keep_longest((float2)(tiles[2 * (j * tw + i)], tiles[2 * (j * tw + i) + 1]), &best, &best2);
    neighbours[2 * (ty * tw + tx)] = best.x;
    neighbours[2 * (ty * tw + tx) + 1] = best.y;
}

inline float mb_front(float da, float db)
{
    return clamp(1.0f - (da - db) / (0.02f * fmin(da, db)), 0.0f, 1.0f);
}

inline float mb_cone(float r, float s)
{
    return s > 0.0f ? clamp(1.0f - r / s, 0.0f, 1.0f) : 0.0f;
}

inline float mb_cylinder(float r, float s)  /* 1 - smoothstep(0.95 s, 1.05 s, r), written out for s = 0 */
{
    if (s <= 0.0f) return r <= 0.0f ? 1.0f : 0.0f;
    float t = clamp((r - 0.95f * s) / (0.1f * s), 0.0f, 1.0f);
    return 1.0f - t * t * (3.0f - 2.0f * t);
}

/* src, depth, motion, neighbours -> dst */
__kernel void mb_gather(__global const uchar* restrict src, __global const float* restrict depth,
                        __global const float* restrict motion, __global const float* restrict neighbours,
                        __global uchar* restrict dst, int w, int h, int tw, int k, float scale, float min_speed,
                        float max_speed, int samples, float background, uint seed, int trailing)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int i = y * w + x;
    float4 cx = clfx_load(src, i, SRC_CH, SRC_HALF);
    int ti = (y / k) * tw + x / k;
    float2 vn = (float2)(neighbours[2 * ti], neighbours[2 * ti + 1]);
    if (length(vn) < 0.5f) {
        clfx_store(dst, i, cx, DST_CH, DST_HALF);
        return;
    }
    float2 vx = mb_velocity(motion, i, scale, min_speed, max_speed);
    float reach = trailing ? 2.0f : 1.0f;  /* a streak's reach from its pixel, in half-streaks */
    float lx = reach * length(vx), dx = mb_depth(depth, i, background);
    float wsum = 1.0f / fmax(lx, 0.5f);
    float4 sum = cx * wsum;
    float j = clfx_u01(clfx_hash4((uint)x, (uint)y, 0x6d62u, seed)) - 0.5f;
    for (int s = 0; s < samples; ++s) {
        float t = -1.0f + 2.0f * ((float)s + 0.5f + j) / (float)samples + (trailing ? 1.0f : 0.0f);
        float2 off = vn * t;
        int sx = clamp((int)floor((float)x + 0.5f + off.x), 0, w - 1);
        int sy = clamp((int)floor((float)y + 0.5f + off.y), 0, h - 1);
        int si = sy * w + sx;
        float dist = length(off);
        float dy = mb_depth(depth, si, background);
        float ly = reach * length(mb_velocity(motion, si, scale, min_speed, max_speed));
        float wy = mb_front(dy, dx) * mb_cone(dist, ly) + mb_front(dx, dy) * mb_cone(dist, lx) +
                   2.0f * mb_cylinder(dist, ly) * mb_cylinder(dist, lx);
        sum += wy * clfx_load(src, si, SRC_CH, SRC_HALF);
        wsum += wy;
    }
    clfx_store(dst, i, sum / wsum, DST_CH, DST_HALF);
}
