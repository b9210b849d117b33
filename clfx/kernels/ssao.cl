/* ssao.cl - SsaoPass: normal-oriented hemisphere ambient occlusion (guide/passes.md section 4).
 *
 * Kernels: ssao_compute (one work-item per ssao_raw pixel; full or half resolution).
 * Inputs: depth (full res, 1 ch float32, linear view depth), normals (full res, 4 ch, view space),
 * kernel (n float4 hemisphere vectors, z >= 0, lengths in (0, 1], generated on the host from a fixed seed).
 * Output: ssao_raw (1 ch) = visibility = clamp(1 - intensity * occlusion, 0, 1); sky pixels write 1.
 * For each sample k: S = P + TBN * k * radius, projected to the pixel holding it; the sample is occluded
 * when the stored surface there is in front of S by more than bias (scene depth < -S.z - bias), weighted
 * by the range check smoothstep(0, 1, radius / |P.z - scene.z|). Samples projecting outside the frame or
 * onto sky count as unoccluded. occlusion = weighted count / n.
 * The TBN basis is rotated per pixel by an angle hashed from (x mod 4, y mod 4, seed): a 4x4 tile the blur
 * pass removes. The rotation does not depend on the frame number, so a still camera gives still AO.
 */
#include "clfx_view.h"

/* depth, normals, kernel -> ssao_raw */
__kernel void ssao_compute(__global const float* restrict depth, __global const uchar* restrict normals,
                           int fw, int fh, __global const float4* restrict kernel_vectors, int n_samples,
                           __global uchar* restrict out, int ow, int oh, float4 cam, float radius,
                           float bias, float intensity, float background, uint seed)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= ow || y >= oh) return;
    float2 pos = clfx_full_pos(x, y, ow, oh, fw, fh);
    float d;
    float3 n;
    int surface = clfx_surface(depth, normals, clfx_pixel_index(pos, fw, fh), background, &d, &n);
    float visibility = 1.0f;
    if (surface) {
        float3 p = clfx_view_pos(pos.x, pos.y, d, cam);
        float angle = 6.2831853f * clfx_u01(clfx_hash4((uint)(x & 3), (uint)(y & 3), 0u, seed));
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
