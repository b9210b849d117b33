/* demo_scene.cl - the built-in analytic demo scene (fixture for `clfx demo`, tests and benchmarks).
 *
 * Kernels: demo_scene_render (one ray per pixel through the pixel centre); demo_scene_environment (the sky
 * as a lat-long map).
 * Outputs: scene_color (RGBA, HDR, premultiplied, alpha 1), depth (linear view depth, sky = 1e10),
 * normals (view-space unit normals in xyz, w = 0; sky = 0), selection_mask (1 on the selected sphere),
 * object_id (integer ids as floats, 0 = sky), reflectivity (floor: floor_reflectivity, spheres 0.15, else 0)
 * and albedo (RGB, 1 on emitters, 0 for sky).
 * Storage per output: COLOR_*, DEPTH_*, NORMALS_*, MASK_*, ID_*, REFL_*, ALBEDO_*.
 * The scene itself (geometry, materials, light) is in clfx_scene.h. Camera: pinhole with intrinsics
 * (fx, fy, cx, cy) and camera_to_world, a row-major 4x4 for column vectors; view space looks down -Z.
 */
#include "clfx_image.h"
#include "clfx_scene.h"
#include "clfx_view.h"

/* The G-buffer kernel needs its outputs' storage defines (COLOR_CH ...); DemoEnvironmentPass builds this file
 * without them, for the environment kernel alone. */
#ifdef COLOR_CH
/* nothing -> scene_color, depth, normals, selection_mask, object_id */
__kernel void demo_scene_render(__global uchar* restrict color, __global uchar* restrict depth,
                                __global uchar* restrict normals, __global uchar* restrict mask,
                                __global uchar* restrict ids, __global uchar* restrict refl,
                                __global uchar* restrict albedo, int width, int height,
                                float fx, float fy, float cx, float cy, __constant float* c2w,
                                float floor_reflectivity)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= width || y >= height) return;
    int i = y * width + x;
    float3 r0 = (float3)(c2w[0], c2w[1], c2w[2]), r1 = (float3)(c2w[4], c2w[5], c2w[6]);
    float3 r2 = (float3)(c2w[8], c2w[9], c2w[10]), eye = (float3)(c2w[3], c2w[7], c2w[11]);
    /* View-space ray with z = -1, so the hit parameter t is the linear view depth. */
    float3 dv = (float3)(((float)x + 0.5f - cx) / fx, -((float)y + 0.5f - cy) / fy, -1.0f);
    float3 dw = (float3)(dot(r0, dv), dot(r1, dv), dot(r2, dv));
    Hit h = trace(eye, dw, SKY_DEPTH);

    float3 rgb, alb = (float3)(0.0f);
    float4 nview = (float4)(0.0f);
    float reflectivity = 0.0f;
    if (h.id == 0) {
        rgb = sky_radiance(normalize(dw));
    } else if (h.id == ID_SPHERE0 + 3) {
        rgb = (float3)(24.0f, 14.0f, 6.0f);
        alb = (float3)(1.0f);
        /* Camera-to-world is a rotation, so its transpose takes world normals to view space. */
        nview = (float4)(r0.x * h.n.x + r1.x * h.n.y + r2.x * h.n.z, r0.y * h.n.x + r1.y * h.n.y + r2.y * h.n.z,
                         r0.z * h.n.x + r1.z * h.n.y + r2.z * h.n.z, 0.0f);
    } else {
        float3 p = eye + h.t * dw;
        float3 n = h.n;
        float3 a = albedo_of(h.id, p);
        alb = a;
        reflectivity = h.id == ID_FLOOR ? floor_reflectivity : (h.id >= ID_SPHERE0 && h.id < ID_BOX0 ? 0.15f : 0.0f);
        rgb = scene_shade_surface(p, n, a);
        nview = (float4)(r0.x * n.x + r1.x * n.y + r2.x * n.z, r0.y * n.x + r1.y * n.y + r2.y * n.z,
                         r0.z * n.x + r1.z * n.y + r2.z * n.z, 0.0f);
    }
    clfx_store(color, i, (float4)(rgb, 1.0f), COLOR_CH, COLOR_HALF);
    clfx_store(depth, i, (float4)(h.id == 0 ? SKY_DEPTH : h.t), DEPTH_CH, DEPTH_HALF);
    clfx_store(normals, i, nview, NORMALS_CH, NORMALS_HALF);
    clfx_store(mask, i, (float4)(h.id == SELECTED_ID ? 1.0f : 0.0f), MASK_CH, MASK_HALF);
    clfx_store(ids, i, (float4)((float)h.id), ID_CH, ID_HALF);
    clfx_store(refl, i, (float4)(reflectivity), REFL_CH, REFL_HALF);
    clfx_store(albedo, i, (float4)(alb, 1.0f), ALBEDO_CH, ALBEDO_HALF);
}
#endif

/* nothing -> environment: the demo's sky (clfx_scene.h sky_radiance) as a lat-long map (clfx_view.h's
 * convention), what SSR falls back to where its march finds nothing */
__kernel void demo_scene_environment(__global float4* restrict out, int w, int h)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float3 d = clfx_latlong_dir(((float)x + 0.5f) / (float)w, ((float)y + 0.5f) / (float)h);
    out[y * w + x] = (float4)(sky_radiance(d), 1.0f);
}
