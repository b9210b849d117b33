/* ssgi.cl - SsgiPass: one bounce of screen-space indirect light at low (half) resolution.
 *
 * Kernels (one work-item per ssgi_raw pixel; ssgi_method): ssgi_compute (rays), ssgi_bitmask (slices with a
 * visibility bitmask, the default).
 * Inputs: scene_color (full res, SCENE_CH/SCENE_HALF), depth (full res float32), normals (full res).
 * Output: ssgi_raw (4 ch) = (average incoming light over the rays, 1); sky pixels write 0.
 * Per pixel, ray_count cosine-weighted directions in the normal hemisphere:
 *   u1 = (k + h1) / ray_count (stratified), u2 = fract(h2 + k * 0.618034), with h1, h2 hashed from
 *   (x, y, seed) and turned by the frame's offset o (h = fract(h + o); o = 0 without temporal accumulation,
 *   see ssao.cl); local direction (sqrt(u1) cos 2pi u2, sqrt(u1) sin 2pi u2, sqrt(1 - u1)) in the basis
 *   (t, b, n) built from n and the view +X axis (clfx_basis).
 * Each ray is marched max_steps equal steps up to radius (view units) and projected; a hit is a step
 * that lands behind the stored depth (by more than 0.1 % of it, against self-hits) by less than
 * thickness. A front-facing hit (dot(n_hit, dir) < 0) adds the hit pixel's scene_color; a back-facing
 * hit, leaving the frame or reaching the radius adds nothing. The cosine pdf cancels the cosine term,
 * so the plain average is the estimate.
 *
 * ssgi_bitmask (Therrien, Levesque, Gilet 2023): ssao_bitmask's slices, samples and sectors (ssao.cl's header;
 * `radius` the distance within which samples light the pixel, `thickness` an occluder's depth behind its
 * visible surface). Along each side of a slice the samples come nearest first; each occludes its sectors, and
 * those that no nearer sample had occluded yet see it: they add (their count / 32) x the sample's scene_color
 * when the sample's surface faces the pixel (dot(n_s, P - S) > 0), nothing otherwise. Sectors left free see
 * nothing on screen (no light: as the rays' misses). A slice's light is weighted by np_len u as its
 * visibility is in ssao_bitmask, so the estimate is the cosine-weighted average of the radiance over the
 * hemisphere, the rays' quantity. The noise is turned per 4x4 tile (the slice angle and the sample jitter, as
 * SSAO's) and by the frame's offset.
 */
#include "clfx_view.h"
#include "clfx_slices.h"

/* scene_color, depth, normals -> ssgi_raw */
__kernel void ssgi_compute(__global const uchar* restrict scene, __global const float* restrict depth,
                           __global const uchar* restrict normals, int fw, int fh,
                           __global uchar* restrict out, int ow, int oh, float4 cam, float radius,
                           float thickness, int ray_count, int max_steps, float background, uint seed,
                           float2 frame_offset)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= ow || y >= oh) return;
    float2 pos;
    float d;
    float3 n;
    int surface = clfx_guide_surface(depth, normals, x, y, ow, oh, fw, fh, background, &pos, &d, &n);
    float3 light = (float3)(0.0f);
    float alpha = 0.0f;
    if (surface) {
        alpha = 1.0f;
        float3 p = clfx_view_pos(pos.x, pos.y, d, cam);
        float3 t, b;
        clfx_basis(n, (float3)(1.0f, 0.0f, 0.0f), &t, &b);
        uint h = clfx_hash4((uint)x, (uint)y, 0u, seed);
        float h1 = clfx_u01(h) + frame_offset.x, h2 = clfx_u01(clfx_hash_u32(h ^ 0x68e31da4U)) + frame_offset.y;
        h1 -= floor(h1);
        h2 -= floor(h2);
        float step = radius / (float)max_steps;
        for (int k = 0; k < ray_count; ++k) {
            float u1 = ((float)k + h1) / (float)ray_count;
            float u2 = h2 + (float)k * 0.618034f;
            u2 -= floor(u2);
            float r = sqrt(u1), phi = 6.2831853f * u2;
            float3 dir = t * (r * cos(phi)) + b * (r * sin(phi)) + n * sqrt(fmax(1.0f - u1, 0.0f));
            for (int s = 1; s <= max_steps; ++s) {
                float3 q = p + dir * (step * (float)s);
                if (q.z >= -1e-6f) break;
                float2 qp = clfx_project(q, cam);
                if (!clfx_pixel_inside(qp, fw, fh)) break;
                int qi = clfx_pixel_index(qp, fw, fh);
                float sd = depth[qi];
                if (clfx_is_sky(sd, background)) continue;
                float rd = -q.z;
                if (rd > sd * 1.001f && rd - sd < thickness) {
                    float3 nh = clfx_decode_normal(clfx_load(normals, qi, NORMALS_CH, NORMALS_HALF));
                    if (dot(nh, dir) < 0.0f) light += clfx_load(scene, qi, SCENE_CH, SCENE_HALF).xyz;
                    break;
                }
            }
        }
        light /= (float)ray_count;
    }
    clfx_store(out, y * ow + x, (float4)(light, alpha), OUT_CH, OUT_HALF);
}

/* scene_color, depth, normals -> ssgi_raw (visibility bitmask) */
__kernel CLFX_VECTORIZE void ssgi_bitmask(__global const uchar* restrict scene, __global const float* restrict depth,
                                          __global const uchar* restrict normals, int fw, int fh,
                                          __global uchar* restrict out, int ow, int oh, float4 cam, float radius,
                                          float thickness, int slices, int steps, float background, uint seed,
                                          float2 frame_offset)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= ow || y >= oh) return;
    float2 pos;
    float d;
    float3 n;
    int surface = clfx_guide_surface(depth, normals, x, y, ow, oh, fw, fh, background, &pos, &d, &n);
    float3 light = (float3)(0.0f);
    float alpha = 0.0f;
    float r_px = radius * cam.x / d;
    if (surface) {
        alpha = 1.0f;
        float3 p = clfx_view_pos(pos.x, pos.y, d, cam);
        float3 v = normalize(-p);
        float2 noise = clfx_slice_noise(x, y, 2u, seed, frame_offset);
        float jitter = noise.y, r2 = radius * radius;
        float open = 0.0f;
        ClfxSliceDirs dirs = clfx_slice_dirs(noise.x, slices);
        for (int s = 0; s < slices; ++s) {
            float3 dir = clfx_next_dir(&dirs);
            ClfxSlice sl;
            if (!clfx_slice(n, v, dir, &sl)) continue;
            float per_u = (float)GTAO_SECTORS / sl.u;
            float3 slice_light = (float3)(0.0f);
            uint bits = 0U;
            for (int side = 0; side < 2; ++side) {
                float sgn = side == 0 ? 1.0f : -1.0f, ox = sgn * dir.x, oy = -sgn * dir.y;
                for (int j = 0; j < steps; ++j) {
                    float3 q;
                    int qi;
                    int got = clfx_slice_sample(depth, fw, fh, pos.x, pos.y, ox, oy, r_px, jitter, j, steps, cam,
                                                background, &q, &qi);
                    if (got < 0) break;
                    if (got == 0) continue;
                    float3 dq = q - p;
                    float dist2 = dot(dq, dq);
                    if (dist2 < 1e-12f || dist2 > r2) continue;
                    uint range = clfx_sample_sectors(dq, dist2, v, sl.o, r2, thickness, sgn, sl.cos_n, sl.sin_n,
                                                     sl.a_low, per_u);
                    uint seen = range & ~bits;
                    bits |= range;
                    if (seen != 0U) {
                        float3 nh = clfx_decode_normal(clfx_load(normals, qi, NORMALS_CH, NORMALS_HALF));
                        if (dot(nh, dq) < 0.0f)  /* the sample's surface faces the pixel */
                            slice_light += clfx_load(scene, qi, SCENE_CH, SCENE_HALF).xyz * (float)popcount(seen);
                    }
                }
            }
            light += slice_light * (sl.np_len * sl.u / (float)GTAO_SECTORS);
            open += sl.np_len * sl.u;
        }
        if (open > 0.0f) light /= open;
    }
    clfx_store(out, y * ow + x, (float4)(light, alpha), OUT_CH, OUT_HALF);
}
