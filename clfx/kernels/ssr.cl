/* ssr.cl - SsrPass: screen-space reflections by marching the reflected ray through the depth buffer.
 *
 * Kernels: ssr_compute (one work-item per pixel of ssr_raw: full resolution, or half with ssr_half_resolution,
 * where a pixel marches from its centre's full-res position and the G-buffer pixel under it, clfx_view.h).
 * Inputs: scene_color (SCENE_CH/SCENE_HALF), depth (float32), normals (NORMALS_CH/NORMALS_HALF).
 * Output: ssr_raw (4 ch) = (hit colour, confidence); no hit or sky -> 0.
 * The view ray to the pixel centre is reflected about the normal. The 3D segment of length
 * min(max_distance, what stays in front of the camera) is projected and clipped to the frame, then marched
 * in screen space every max(stride, clipped length / max_steps) px - at least `stride`, and longer where the
 * segment needs it so that max_steps always reach its end - with the ray depth interpolated
 * perspective-correctly (1/z linear in screen space). "Behind" means the ray depth exceeds the stored depth
 * by more than 0.1 %. A step behind after one in front: the ray crossed the depth buffer in between, and 6
 * bisection steps find where; there, behind by thickness or more, it passed behind an object (march on);
 * else, if the stored depth just before the crossing is sky or farther by more than thickness, it went in
 * at a silhouette and hits the object's hidden side (no hit: the march ends); else it is the hit. A step
 * behind after one behind: a hit there if behind by less than thickness, else march on. A step in front after
 * one in front, but off the surface the last step was on (sky, or farther by more than thickness): 6 bisection
 * steps find where the ray leaves that surface, and if it is behind it there, the ray crossed it within the
 * step and that is the crossing (a step that lands beyond a silhouette would otherwise miss the hit just
 * before it: the whole-step stairs along reflected edges). (The thickness
 * test at the crossing instead of the step keeps long steps from skipping surfaces they hit - dotted streaks
 * on the demo's floor - and the silhouette rule keeps rays that go under an object from picking up what
 * lies beyond it.) The ray's own pixel never counts as behind (its stored depth is that of the pixel centre,
 * not of the ray). Hits on surfaces facing away from the ray (dot(n_hit, r) >= 0) are rejected. Only pixels
 * inside the frame are read (the segment is clipped before marching).
 * The hit's colour is bilinear over the four pixels around the refined hit that lie on its surface (stored
 * depth within thickness of the hit pixel's; ssr_hit_colour).
 * Confidence = edge fade x length fade x silhouette fade: edge e = max(|2u/W - 1|, |2v/H - 1|) at the hit,
 * 1 - smoothstep(fade_start, fade_end, e); length 1 - smoothstep(max_distance / 2, max_distance, dist);
 * silhouette clamp(2 w - 1, 0, 1), w the bilinear weight of the hit's surface (ssr_hit_colour).
 * With an environment map (HAS_ENV: a lat-long RGBA image, clfx_view.h's convention, in the world space of
 * the camera-to-world matrix c2w) every surface pixel facing the camera reflects it where the march finds
 * less: ssr_raw = (conf * hit + (1 - conf) * env(c2w * r), 1) - the original design's fallback, so
 * reflections of what is off screen (the sky) are no longer missing.
 */
#include "clfx_view.h"


inline float ssr_ray_depth(float inv0, float inv1, float t)
{
    return 1.0f / mix(inv0, inv1, t);
}

/* 1 when the ray at screen parameter t is behind a (non-sky) stored surface other than its own pixel */
inline int ssr_behind(__global const float* depth, float2 p0, float2 dp, float inv0, float inv1, float t,
                      int fw, int fh, float background, int origin, float* rd, float* sd, int* idx)
{
    float2 p = p0 + dp * t;
    *idx = clfx_pixel_index(p, fw, fh);
    *sd = depth[*idx];
    *rd = ssr_ray_depth(inv0, inv1, t);
    return *idx != origin && !clfx_is_sky(*sd, background) && *rd > *sd * 1.001f;
}

/* The last point of the march's step (a, b) on the surface of stored depth sd_a at a: 6 bisection steps on
 * "the stored depth is not sky and within thickness behind sd_a" */
inline float ssr_last_on(__global const float* depth, float2 p0, float2 dp, float a, float b, float sd_a, int fw,
                         int fh, float thickness, float background)
{
    for (int k = 0; k < 6; ++k) {
        float mid = 0.5f * (a + b);
        float sm = depth[clfx_pixel_index(p0 + dp * mid, fw, fh)];
        if (!clfx_is_sky(sm, background) && sm - sd_a <= thickness) a = mid;
        else b = mid;
    }
    return a;
}

/* The colour at the refined hit hp (full-res position; idx the pixel holding it, sd its stored depth): bilinear
 * over the four pixels around hp whose stored depth is within thickness of sd (the hit's surface; the others,
 * across a silhouette, left out and the weights renormalised), so that a reflection slides smoothly instead of
 * in whole-pixel steps; the pixel's own colour where no other tap qualifies. *cover = clamp(2 wsum - 1, 0, 1), wsum
 * the taps' weight on the surface: 1 from the edge pixel's centre inwards, falling to 0 at a silhouette's edge,
 * where the misses beyond it begin - the silhouette fade (a ramp instead of a whole-pixel stair). */
inline float3 ssr_hit_colour(__global const uchar* scene, __global const float* depth, int fw, int fh, float2 hp,
                             int idx, float sd, float thickness, float background, float* cover)
{
    float ux = hp.x - 0.5f, uy = hp.y - 0.5f;
    float bx = floor(ux), by = floor(uy), fx = ux - bx, fy = uy - by;
    float3 sum = (float3)(0.0f);
    float wsum = 0.0f;
    for (int k = 0; k < 4; ++k) {
        int tx = clamp((int)bx + (k & 1), 0, fw - 1), ty = clamp((int)by + (k >> 1), 0, fh - 1);
        float w = ((k & 1) ? fx : 1.0f - fx) * ((k >> 1) ? fy : 1.0f - fy);
        float td = depth[ty * fw + tx];
        int same = !clfx_is_sky(td, background) && fabs(td - sd) <= thickness;
        sum += same ? w * clfx_load(scene, ty * fw + tx, SCENE_CH, SCENE_HALF).xyz : (float3)(0.0f);
        wsum += same ? w : 0.0f;
    }
    *cover = clamp(2.0f * wsum - 1.0f, 0.0f, 1.0f);
    return wsum > 1e-3f ? sum / wsum : clfx_load(scene, idx, SCENE_CH, SCENE_HALF).xyz;
}

/* The march of reflected ray r from view point p at full-res position p0 (in pixel i): (hit colour,
 * confidence), or 0 */
inline float4 ssr_march(__global const uchar* scene, __global const float* depth, __global const uchar* normals,
                        int fw, int fh, int i, float2 p0, float3 p, float3 r, float d, float4 cam, int max_steps,
                        float stride, float max_distance, float thickness, float fade_start, float fade_end,
                        float background)
{
    float4 result = (float4)(0.0f);
    float len = max_distance;
    if (r.z > 0.0f) len = fmin(len, 0.99f * -p.z / r.z);  /* stay in front of the camera */
    float3 e = p + r * len;
    float2 dp = clfx_project(e, cam) - p0;
    /* clip t in [0, 1] so p0 + dp t stays inside [0, W) x [0, H) */
    float tmax = 1.0f;
    const float hiw = (float)fw - 1e-3f, hih = (float)fh - 1e-3f;
    if (dp.x > 0.0f) tmax = fmin(tmax, (hiw - p0.x) / dp.x);
    if (dp.x < 0.0f) tmax = fmin(tmax, (0.0f - p0.x) / dp.x);
    if (dp.y > 0.0f) tmax = fmin(tmax, (hih - p0.y) / dp.y);
    if (dp.y < 0.0f) tmax = fmin(tmax, (0.0f - p0.y) / dp.y);
    float plen = length(dp);
    if (plen * tmax < stride * 0.5f) {
        return result;
    }
    float dt = fmax(stride / plen, tmax / (float)max_steps);
    float inv0 = 1.0f / d, inv1 = 1.0f / -e.z;
    int steps = min(max_steps, (int)ceil(tmax / dt));
    float rd, sd;
    int idx;
    int front = 1;  /* the previous step was in front of the depth buffer */
    float sd_prev = d;  /* the previous step's stored depth */
    int s = 1;
    /* The march stops at a candidate step and resumes after it where the candidate is refused: the
     * bisections then run for all work-items at once (SIMD-friendly) rather than inside the step loop. */
    while (s <= steps) {
        int found = 0, from_front = 0;
        float t = 0.0f, t_lo = 0.0f;
        for (; s <= steps; ++s) {
            t = fmin((float)s * dt, tmax);
            t_lo = t - dt;
            from_front = front;
            front = !ssr_behind(depth, p0, dp, inv0, inv1, t, fw, fh, background, i, &rd, &sd, &idx);
            /* behind: from in front, the ray crossed the depth buffer between the two steps (tested below,
             * where it crossed: a long step can land deep behind a surface it really hit); from behind,
             * within thickness here or still behind a thick object */
            if (!front && (from_front || rd - sd < thickness)) {
                found = 1;
                break;
            }
            /* in front at both steps, but this one is off the surface the last one was on (sky, or farther by
             * more than thickness): the ray may have crossed that surface within the step, before its
             * silhouette - where it is last on it (ssr_last_on) the ray is behind it, and that is the crossing
             * (without this, a reflection's edge steps by whole steps: the stairs along silhouettes) */
            if (front && from_front && !clfx_is_sky(sd_prev, background) &&
                (clfx_is_sky(sd, background) || sd - sd_prev > thickness)) {
                float a = ssr_last_on(depth, p0, dp, t_lo, t, sd_prev, fw, fh, thickness, background);
                float ra, sa;
                int ia;
                if (ssr_behind(depth, p0, dp, inv0, inv1, a, fw, fh, background, i, &ra, &sa, &ia)) {
                    t = a;
                    found = 1;
                    break;
                }
            }
            sd_prev = sd;
        }
        if (!found) break;
        sd_prev = sd;  /* the candidate step's (the tests below overwrite sd) */
        ++s;
        float hi = t;
        if (from_front) {
            float lo = fmax(t_lo, 0.0f);
            for (int k = 0; k < 6; ++k) {
                float mid = 0.5f * (lo + hi);
                float rm, sm;
                int im;
                if (ssr_behind(depth, p0, dp, inv0, inv1, mid, fw, fh, background, i, &rm, &sm, &im)) hi = mid;
                else lo = mid;
            }
            float rl, sl;  /* the depth buffer just before the crossing */
            int il;
            ssr_behind(depth, p0, dp, inv0, inv1, lo, fw, fh, background, i, &rl, &sl, &il);
            ssr_behind(depth, p0, dp, inv0, inv1, hi, fw, fh, background, i, &rd, &sd, &idx);
            if (rd - sd >= thickness) continue;  /* it passed behind an object: march on */
            /* it went in at a silhouette (the surface just before the crossing is farther by more than
             * thickness, or sky) and is now inside the object, within thickness of its front: it hits the
             * object's hidden side, whose colour is not on screen - no hit (marching on would find whatever
             * lies beyond the object) */
            if (clfx_is_sky(sl, background) || sl - sd > thickness) break;
        }
        float3 nh = clfx_decode_normal(clfx_load(normals, idx, NORMALS_CH, NORMALS_HALF));
        if (dot(nh, r) >= 0.0f) break;  /* back face or sky normal: no reflection */
        float2 hp = p0 + dp * hi;
        float ex = fmax(fabs(2.0f * hp.x / (float)fw - 1.0f), fabs(2.0f * hp.y / (float)fh - 1.0f));
        float edge = fade_end > fade_start ? 1.0f - smoothstep(fade_start, fade_end, ex) : (ex < fade_start ? 1.0f : 0.0f);
        float dist = length(clfx_view_pos(hp.x, hp.y, rd, cam) - p);
        float fade = 1.0f - smoothstep(0.5f * max_distance, max_distance, dist);
        float cover;
        float3 colour = ssr_hit_colour(scene, depth, fw, fh, hp, idx, sd, thickness, background, &cover);
        result = (float4)(colour, edge * fade * cover);
        break;
    }
    return result;
}

/* scene_color, depth, normals -> ssr_raw */
__kernel void ssr_compute(__global const uchar* restrict scene, __global const float* restrict depth,
                          __global const uchar* restrict normals, int fw, int fh, __global uchar* restrict out,
                          int ow, int oh, float4 cam, int max_steps, float stride, float max_distance,
                          float thickness, float fade_start, float fade_end, float background,
                          __global const uchar* restrict env, int env_w, int env_h, __constant float* c2w)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= ow || y >= oh) return;
    int oi = y * ow + x;
    float2 pos;
    float d;
    float3 n;
    int surface = clfx_guide_surface(depth, normals, x, y, ow, oh, fw, fh, background, &pos, &d, &n);
    int i = clfx_pixel_index(pos, fw, fh);
    float4 result = (float4)(0.0f);
    float3 p = clfx_view_pos(pos.x, pos.y, d, cam);
    float3 v = normalize(p);
    if (!surface || dot(n, v) >= 0.0f) {
        clfx_store(out, oi, result, OUT_CH, OUT_HALF);
        return;
    }
    float3 r = v - 2.0f * dot(v, n) * n;
    result = ssr_march(scene, depth, normals, fw, fh, i, pos, p, r, d, cam, max_steps, stride, max_distance,
                       thickness, fade_start, fade_end, background);
#if HAS_ENV
    float3 rw = (float3)(dot((float3)(c2w[0], c2w[1], c2w[2]), r), dot((float3)(c2w[4], c2w[5], c2w[6]), r),
                         dot((float3)(c2w[8], c2w[9], c2w[10]), r));
    float3 sky = clfx_latlong_sample(env, env_w, env_h, rw, ENV_CH, ENV_HALF).xyz;
    result = (float4)(result.w * result.xyz + (1.0f - result.w) * sky, 1.0f);
#endif
    clfx_store(out, oi, result, OUT_CH, OUT_HALF);
}
