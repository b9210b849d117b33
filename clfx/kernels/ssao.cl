/* ssao.cl - SsaoPass: ambient occlusion from depth and normals, two methods (ssao_method).
 *
 * Kernels (one work-item per ssao_raw pixel; full or half resolution):
 *   ssao_gtao     ground-truth AO (Jimenez, Wu, Pesce, Jarabo: "Practical Real-Time Strategies for Accurate
 *                 Indirect Occlusion", SIGGRAPH 2016 course; the structure follows Intel's XeGTAO), the default.
 *   ssao_compute  the original design's normal-oriented hemisphere (docs/conventions.md, section 3).
 *   ssao_bitmask  GTAO's slices with a visibility bitmask (Therrien, Levesque, Gilet: "Screen Space Indirect
 *                 Lighting with Visibility Bitmask", 2023) in place of the horizon: occluders as thick as
 *                 `thickness`, not as walls.
 *
 * ssao_gtao. For `slices` screen directions phi_s = pi (s + r) / slices (r hashed per 4x4 tile) the slice plane
 * through the view vector V is searched on both sides for its horizon: `steps` depth samples at screen
 * distances ((j + u) / steps)^2 * R_px + 1 px (R_px = radius * fx / depth, u hashed per tile), each giving
 * the cosine of its elevation cos h = dot(normalize(S - P), V). Samples sit at pixel centres, slightly off
 * the slice plane, which on a surface seen at a grazing angle lifts the horizon a little (a few per cent of
 * visibility; XeGTAO rounds the same way). A sample counts with weight
 * w = clamp((radius - dist) / (falloff * radius), 0, 1) (falloff 0: a hard cut at radius, the AO distance
 * of a path tracer's AO pass), dist measured with the view-z part of S - P stretched by
 * (1 + radius / thickness) so that occluders far in front of P (a silhouette over distant background: the
 * depth buffer does not know how thick they are) fade out sooner - XeGTAO's thin-occluder heuristic with a
 * thickness in world units. The horizon is max over samples of mix(cos of the tangent plane, cos h, w).
 * With the normal projected into the slice (length |n_p|, angle n to V) and the horizons h0 <= 0 <= h1
 * clamped to n -+ pi/2, the slice's cosine-weighted visibility is the analytic integral
 *   a = |n_p| * sum_i (cos n + 2 h_i sin n - cos(2 h_i - n)) / 4,
 * and its value with no occluder (h_i = n -+ pi/2) is u = |n_p| (cos n + n sin n). Over the slices the
 * estimate is sum(a) / sum(u): the continuous average of u over all slice angles is exactly 1, but a few
 * slices (screen-uniform, not uniform about V) miss it by up to ~6 % at grazing angles, and the ratio makes
 * an open surface exactly 1. visibility = clamp(1 - intensity * (1 - sum(a) / sum(u)), 0, 1). Samples
 * outside the frame or on sky leave the horizon where it is. Sky pixels write 1.
 *
 * ssao_bitmask. The slices, sample positions, hashing and the normal's angle n in the slice are GTAO's. Each
 * slice's hemisphere (angles h from the view vector, n - pi/2 <= h <= n + pi/2) is cut into 32 sectors of
 * equal cosine-weighted measure: the measure from n - pi/2 to h is M(h) = A(n - pi/2) - A(h) for h <= 0 and
 * A(n - pi/2) + A(h) for h >= 0, with GTAO's one-side integral A(h) = (cos n + 2 h sin n - cos(2 h - n)) / 4,
 * and the whole is u = cos n + n sin n. A sample at view point S (its pixel centre and stored depth) within
 * the AO distance (|S - P| <= radius: a hard cut, as a path tracer's AO pass; falloff is GTAO's only) stands
 * for an occluder from its front S to its back B = S - thickness V (the pixel's view ray standing for the
 * sample's; B shortened to where it leaves the radius around P). The angles of S - P and B - P in the slice
 * plane (atan2 of their components along the slice's direction and along V; + on the slice's + side, - on the
 * other) bound the sectors it occludes: those whose centre lies in [M(lo), M(hi)] * 32 / u. The slice's visibility is u * (free sectors) / 32, and over the slices the estimate
 * is sum(np_len u free / 32) / sum(np_len u) - GTAO's ratio. With an infinite thickness the back lies on
 * the AO distance and a sample occludes everything above it: the horizon. visibility =
 * clamp(1 - intensity * (1 - ratio), 0, 1); samples outside the frame or on sky occlude nothing.
 *
 * ssao_compute.
 * Inputs: depth (full res, 1 ch float32, linear view depth), normals (full res, 4 ch, view space),
 * kernel (n float4 hemisphere vectors, z >= 0, lengths in (0, 1], generated on the host from a fixed seed).
 * Output: ssao_raw (1 ch) = visibility = clamp(1 - intensity * occlusion, 0, 1); sky pixels write 1.
 * For each sample k: S = P + TBN * k * radius, projected to the pixel holding it; the sample is occluded
 * when the stored surface there is in front of S by more than bias (scene depth < -S.z - bias), weighted
 * by the range check smoothstep(0, 1, radius / |P.z - scene.z|). Samples projecting outside the frame or
 * onto sky count as unoccluded. occlusion = weighted count / n.
 * The TBN basis is rotated per pixel by an angle hashed from (x mod 4, y mod 4, seed): a 4x4 tile the blur
 * pass removes.
 *
 * Both: every hashed number u in [0, 1) (GTAO's r and u, the hemisphere's turn) is taken as fract(u + o) with
 * the frame's offset o = frame_offset (.x for r and the turn, .y for u). Without temporal accumulation o = 0,
 * so the noise does not depend on the frame and a still camera gives still AO; with it, o is the frame's point
 * of the R2 sequence (clfx.temporal.frame_offset), so consecutive frames turn the pattern evenly.
 */
#include "clfx_view.h"
#include "clfx_slices.h"

/* SSAO_GTAO (set by SsaoPass) builds only the method in use: 1 ssao_gtao, 2 ssao_bitmask, 0 ssao_compute;
 * unset, all three. */
#ifndef SSAO_GTAO
#define SSAO_GTAO -1
#endif

#if SSAO_GTAO != 0
#if SSAO_GTAO != 2
/* The cosine of the highest horizon on one side of a slice: `steps` depth samples along the screen direction
 * (ox, oy) from full-res position (px, py) of view point p (v: the unit vector to the eye). The sample loop is
 * written out in scalars (no float3 inside it), so that it stays plain arithmetic. */
inline float gtao_horizon(__global const float* restrict depth, int fw, int fh, float px, float py, float ox,
                          float oy, float3 p, float3 v, float4 cam, float r_px, float jitter, int steps,
                          float radius, float fade, float z_stretch, float low, float background)
{
    float best = low;
    float ifx = 1.0f / cam.x, ify = 1.0f / cam.y;
    for (int j = 0; j < steps; ++j) {
        float t = ((float)j + jitter) / (float)steps;
        float off = t * t * r_px + 1.0f;
        float sx = px + ox * off, sy = py + oy * off;
        if (!(sx >= 0.0f && sy >= 0.0f && sx < (float)fw && sy < (float)fh)) break;
        float fx = floor(sx), fy = floor(sy);
        int ix = clamp((int)fx, 0, fw - 1), iy = clamp((int)fy, 0, fh - 1);
        float sd = depth[iy * fw + ix];
        if (clfx_is_sky(sd, background)) continue;
        float dx = (fx + 0.5f - cam.z) * ifx * sd - p.x;
        float dy = -(fy + 0.5f - cam.w) * ify * sd - p.y;
        float dz = -sd - p.z;
        float dist2 = dx * dx + dy * dy + dz * dz;
        if (dist2 < 1e-12f) continue;
        float dzw = dz * z_stretch;
        float dist_w = sqrt(dx * dx + dy * dy + dzw * dzw);
        float w = fade > 0.0f ? clamp((radius - dist_w) / fade, 0.0f, 1.0f) : (dist_w <= radius ? 1.0f : 0.0f);
        float c = (dx * v.x + dy * v.y + dz * v.z) / sqrt(dist2);
        best = fmax(best, mix(low, c, w));
    }
    return best;
}

/* depth, normals -> ssao_raw (GTAO) */
__kernel CLFX_VECTORIZE void ssao_gtao(__global const float* restrict depth, __global const uchar* restrict normals,
                        int fw, int fh, __global uchar* restrict out, int ow, int oh, float4 cam, float radius,
                        float falloff, float thickness, int slices, int steps, float intensity, float background,
                        uint seed, float2 frame_offset)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= ow || y >= oh) return;
    float2 pos;
    float d;
    float3 n;
    int surface = clfx_guide_surface(depth, normals, x, y, ow, oh, fw, fh, background, &pos, &d, &n);
    float visibility = 1.0f;
    float r_px = radius * cam.x / d;
    if (surface && r_px >= 1.0f) {
        float3 p = clfx_view_pos(pos.x, pos.y, d, cam);
        float3 v = normalize(-p);
        float2 noise = clfx_slice_noise(x, y, 1u, seed, frame_offset);
        float jitter = noise.y;
        float z_stretch = 1.0f + radius / thickness;
        float fade = falloff * radius;
        float sum = 0.0f, open = 0.0f;
        ClfxSliceDirs dirs = clfx_slice_dirs(noise.x, slices);
        for (int s = 0; s < slices; ++s) {
            float3 dir = clfx_next_dir(&dirs);
            float3 ortho = dir - v * dot(dir, v);
            float3 axis = normalize(cross(dir, v));  /* = cross(ortho, v): dir's part along v drops out */
            float3 np = n - axis * dot(n, axis);
            float np_len = length(np);
            if (np_len < 1e-6f) continue;
            float cos_n = clamp(dot(np, v) / np_len, -1.0f, 1.0f);
            float ang_n = (dot(ortho, np) < 0.0f ? -1.0f : 1.0f) * gtao_acos(cos_n);
            float sin_n = sin(ang_n);
            /* cos(ang_n -+ pi/2) = +-sin(ang_n): the tangent plane's horizon on either side */
            float hc0 = gtao_horizon(depth, fw, fh, pos.x, pos.y, dir.x, -dir.y, p, v, cam, r_px, jitter, steps,
                                     radius, fade, z_stretch, -sin_n, background);
            float hc1 = gtao_horizon(depth, fw, fh, pos.x, pos.y, -dir.x, dir.y, p, v, cam, r_px, jitter, steps,
                                     radius, fade, z_stretch, sin_n, background);
            float h0 = -gtao_acos(clamp(hc1, -1.0f, 1.0f)), h1 = gtao_acos(clamp(hc0, -1.0f, 1.0f));
            h0 = ang_n + fmax(h0 - ang_n, -GTAO_HALF_PI);
            h1 = ang_n + fmin(h1 - ang_n, GTAO_HALF_PI);
            float arc0 = (cos_n + 2.0f * h0 * sin_n - cos(2.0f * h0 - ang_n)) * 0.25f;
            float arc1 = (cos_n + 2.0f * h1 * sin_n - cos(2.0f * h1 - ang_n)) * 0.25f;
            sum += np_len * (arc0 + arc1);
            open += np_len * (cos_n + ang_n * sin_n);  /* the same integral with no occluder */
        }
        if (open > 0.0f) visibility = clamp(1.0f - intensity * (1.0f - sum / open), 0.0f, 1.0f);
    }
    clfx_store(out, y * ow + x, (float4)(visibility), OUT_CH, OUT_HALF);
}

#endif

#if SSAO_GTAO != 1
/* The sectors that one side of a slice's samples occlude (sgn: +1 on the slice's + side, -1 on the other),
 * or-ed into `bits`. Each sample is measured in the slice plane (its components along V and along o, the
 * slice's + direction orthogonal to V), and its back lies along -V: the pixel's view ray stands for the
 * sample's, so the back point has the front's o component and V component less the thickness. */
inline uint bitmask_side(__global const float* restrict depth, int fw, int fh, float px, float py, float ox,
                         float oy, float3 p, float3 v, float3 o, float4 cam, float r_px, float jitter, int steps,
                         float radius, float thickness, float sgn, float cos_n, float sin_n, float a_low,
                         float sectors_per_u, float background, uint bits)
{
    float r2 = radius * radius;
    for (int j = 0; j < steps; ++j) {
        float3 s;
        int qi;
        int got = clfx_slice_sample(depth, fw, fh, px, py, ox, oy, r_px, jitter, j, steps, cam, background, &s, &qi);
        if (got < 0) break;
        if (got == 0) continue;
        float3 d = s - p;
        float dist2 = dot(d, d);
        if (dist2 < 1e-12f || dist2 > r2) continue;
        bits |= clfx_sample_sectors(d, dist2, v, o, r2, thickness, sgn, cos_n, sin_n, a_low, sectors_per_u);
    }
    return bits;
}

/* depth, normals -> ssao_raw (visibility bitmask) */
__kernel CLFX_VECTORIZE void ssao_bitmask(__global const float* restrict depth,
                                          __global const uchar* restrict normals, int fw, int fh,
                                          __global uchar* restrict out, int ow, int oh, float4 cam, float radius,
                                          float thickness, int slices, int steps, float intensity, float background,
                                          uint seed, float2 frame_offset)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= ow || y >= oh) return;
    float2 pos;
    float d;
    float3 n;
    int surface = clfx_guide_surface(depth, normals, x, y, ow, oh, fw, fh, background, &pos, &d, &n);
    float visibility = 1.0f;
    float r_px = radius * cam.x / d;
    if (surface && r_px >= 1.0f) {
        float3 p = clfx_view_pos(pos.x, pos.y, d, cam);
        float3 v = normalize(-p);
        float2 noise = clfx_slice_noise(x, y, 1u, seed, frame_offset);
        float jitter = noise.y;
        float sum = 0.0f, open = 0.0f;
        ClfxSliceDirs dirs = clfx_slice_dirs(noise.x, slices);
        for (int s = 0; s < slices; ++s) {
            float3 dir = clfx_next_dir(&dirs);
            ClfxSlice sl;
            if (!clfx_slice(n, v, dir, &sl)) continue;
            float per_u = (float)GTAO_SECTORS / sl.u;
            uint bits = bitmask_side(depth, fw, fh, pos.x, pos.y, dir.x, -dir.y, p, v, sl.o, cam, r_px, jitter, steps,
                                     radius, thickness, 1.0f, sl.cos_n, sl.sin_n, sl.a_low, per_u, background, 0U);
            bits = bitmask_side(depth, fw, fh, pos.x, pos.y, -dir.x, dir.y, p, v, sl.o, cam, r_px, jitter, steps,
                                radius, thickness, -1.0f, sl.cos_n, sl.sin_n, sl.a_low, per_u, background, bits);
            sum += sl.np_len * sl.u * (float)(GTAO_SECTORS - (int)popcount(bits)) / (float)GTAO_SECTORS;
            open += sl.np_len * sl.u;
        }
        if (open > 0.0f) visibility = clamp(1.0f - intensity * (1.0f - sum / open), 0.0f, 1.0f);
    }
    clfx_store(out, y * ow + x, (float4)(visibility), OUT_CH, OUT_HALF);
}
#endif  /* SSAO_GTAO != 1 */
#endif  /* SSAO_GTAO != 0 */

#if SSAO_GTAO != 1 && SSAO_GTAO != 2
/* depth, normals, kernel -> ssao_raw */
__kernel void ssao_compute(__global const float* restrict depth, __global const uchar* restrict normals,
                           int fw, int fh, __global const float4* restrict kernel_vectors, int n_samples,
                           __global uchar* restrict out, int ow, int oh, float4 cam, float radius,
                           float bias, float intensity, float background, uint seed, float2 frame_offset)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= ow || y >= oh) return;
    float2 pos;
    float d;
    float3 n;
    int surface = clfx_guide_surface(depth, normals, x, y, ow, oh, fw, fh, background, &pos, &d, &n);
    float visibility = 1.0f;
    if (surface) {
        float3 p = clfx_view_pos(pos.x, pos.y, d, cam);
        float turn = clfx_u01(clfx_hash4((uint)(x & 3), (uint)(y & 3), 0u, seed)) + frame_offset.x;
        float angle = 6.2831853f * (turn - floor(turn));
        float3 t, b;
        clfx_basis(n, (float3)(cos(angle), sin(angle), 0.0f), &t, &b);
        float occlusion = 0.0f;
        for (int k = 0; k < n_samples; ++k) {
            float3 kv = kernel_vectors[k].xyz;
            float3 s = p + (t * kv.x + b * kv.y + n * kv.z) * radius;
            if (s.z >= -1e-6f) continue;
            float2 sp = clfx_project(s, cam);
            if (!clfx_pixel_inside(sp, fw, fh)) continue;
            float sd = depth[clfx_pixel_index(sp, fw, fh)];
            if (clfx_is_sky(sd, background)) continue;
            if (sd < -s.z - bias) {
                float dz = fabs(d - sd);
                occlusion += dz > 0.0f ? smoothstep(0.0f, 1.0f, radius / dz) : 1.0f;
            }
        }
        visibility = clamp(1.0f - intensity * occlusion / (float)n_samples, 0.0f, 1.0f);
    }
    clfx_store(out, y * ow + x, (float4)(visibility), OUT_CH, OUT_HALF);
}
#endif
