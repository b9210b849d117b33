/* ssgi.cl - SsgiPass: one bounce of screen-space indirect light at low (half) resolution.
 *
 * Kernels: ssgi_compute (one work-item per ssgi_raw pixel).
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
 */
#include "clfx_view.h"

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
