/* reference.cl - the ray-traced reference renderer of the demo scene (clfx_scene.h), the ground truth that
 * the screen-space passes are scored against (tools/quality.py, `clfx reference`).
 *
 * Kernels (one launch each, a pixel per work item, primary ray through the pixel centre as in
 * demo_scene_render, so reference and G-buffer see the same surface in every pixel):
 *   reference_ao           -> (ao, ao, ao, surface): Cycles' AO pass semantics - the fraction of
 *                             cosine-weighted hemisphere rays about the surface normal that hit nothing
 *                             within distance ao_distance (1 = open); sky 1 with alpha 0.
 *   reference_dof          -> HDR scene colour through a thin lens: spp points on the aperture disc of
 *                             radius lens_radius (view units) in the lens plane, each ray aimed at the
 *                             pinhole ray's point at view depth focus; radiance as demo_scene_render shades.
 *   reference_dof_ao       -> (ao, ao, ao, 1): Cycles' AO pass through the same thin lens - each sample is one
 *                             lens ray and one cosine-weighted AO ray of length ao_distance at its hit; a
 *                             lens ray that reaches the sky counts 0, as the sky does in Cycles' AO pass. It
 *                             needs no lighting model, so it is what a production path tracer can render
 *                             for the same scene (tools/cycles_reference.py --dof): a check of the lens.
 *   reference_reflections  -> (mirror radiance, visible): the radiance along the mirror reflection of the
 *                             view ray about the normal (geometry or sky), and 1 where the reflected hit is
 *                             a surface that projects into the frame and is what the camera sees there (what
 *                             a screen-space march can find), else 0; sky pixels 0.
 *   reference_gi           -> (E, surface): one-bounce diffuse indirect light, the cosine-weighted mean of
 *                             the radiance that the demo renders at each secondary hit (surfaces and the
 *                             emitter; rays that leave the scene add 0: the sky's light is the ambient
 *                             term already in scene_color). The indirect light is albedo * E, which is
 *                             what SSGI (x albedo in PostProcess) approximates.
 * Sampling: sample k of n uses u1 = (k + h1) / n and u2 = fract(h2 + k * 0.618034) (stratified in one
 * dimension, a golden-ratio sequence in the other, rotated per pixel by h1, h2 hashed from pixel and seed),
 * so a fixed seed gives the same image on every device and the error falls close to 1/n.
 * After Pharr, Jakob & Humphreys, Physically Based Rendering (4th ed.), ch. 13 (cosine sampling) and 5.2
 * (thin lens).
 */
#include "clfx_image.h"
#include "clfx_scene.h"

inline float2 ref_sample(int k, int n, float h1, float h2)
{
    return (float2)(((float)k + h1) / (float)n, (float)(k) * 0.618034f + h2 - floor((float)(k) * 0.618034f + h2));
}

/* Cosine-weighted direction about unit n from (u1, u2) in [0, 1)^2. */
inline float3 ref_cosine_dir(float3 n, float2 u)
{
    float3 a = fabs(n.y) < 0.99f ? (float3)(0.0f, 1.0f, 0.0f) : (float3)(1.0f, 0.0f, 0.0f);
    float3 t = normalize(cross(a, n)), b = cross(n, t);
    float r = sqrt(u.x), phi = 6.2831853f * u.y;
    return normalize(t * (r * cos(phi)) + b * (r * sin(phi)) + n * sqrt(fmax(1.0f - u.x, 0.0f)));
}

/* The primary ray of pixel (x, y): world origin and direction (view z = -1, so hit t is view depth). */
inline void ref_primary(int x, int y, float4 cam, __constant float* c2w, float3* o, float3* d, float3* dv)
{
    float3 r0, r1, r2, eye;
    scene_camera(c2w, &r0, &r1, &r2, &eye);
    *dv = (float3)(((float)x + 0.5f - cam.z) / cam.x, -((float)y + 0.5f - cam.w) / cam.y, -1.0f);
    *o = eye;
    *d = scene_to_world(r0, r1, r2, *dv);
}

/* The primary hit of pixel (x, y): origin, direction, the hit, and its normal on the camera's side. */
inline Hit ref_hit(int x, int y, float4 cam, __constant float* c2w, float3* o, float3* d, float3* n)
{
    float3 dv;
    ref_primary(x, y, cam, c2w, o, d, &dv);
    Hit hit = trace(*o, *d, SKY_DEPTH);
    *n = dot(hit.n, *d) > 0.0f ? -hit.n : hit.n;
    return hit;
}

inline void ref_hashes(int x, int y, uint seed, float* h1, float* h2)
{
    uint h = clfx_hash4((uint)x, (uint)y, 0x7e5u, seed);
    *h1 = clfx_u01(h);
    *h2 = clfx_u01(clfx_hash_u32(h ^ 0x68e31da4U));
}

/* nothing -> reference (ao) */
__kernel void reference_ao(__global float4* restrict out, int w, int h, float4 cam, __constant float* c2w,
                           int spp, float ao_distance, uint seed)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float3 o, d, n;
    Hit hit = ref_hit(x, y, cam, c2w, &o, &d, &n);
    if (hit.id == 0) { out[y * w + x] = (float4)(1.0f, 1.0f, 1.0f, 0.0f); return; }
    float3 p = o + hit.t * d + n * 1e-4f;
    float h1, h2;
    ref_hashes(x, y, seed, &h1, &h2);
    int open = 0;
    for (int k = 0; k < spp; ++k) {
        Hit s = trace(p, ref_cosine_dir(n, ref_sample(k, spp, h1, h2)), ao_distance);
        open += s.id == 0;
    }
    float ao = (float)open / (float)spp;
    out[y * w + x] = (float4)(ao, ao, ao, 1.0f);
}

/* The world ray through lens sample u of pixel (x, y): origin on the aperture disc, aimed at the pinhole
 * ray's point at view depth focus. */
inline void ref_lens_ray(int x, int y, float4 cam, __constant float* c2w, float2 u, float lens_radius,
                         float focus, float3* o, float3* d)
{
    float3 r0, r1, r2, eye;
    scene_camera(c2w, &r0, &r1, &r2, &eye);
    float3 dv = (float3)(((float)x + 0.5f - cam.z) / cam.x, -((float)y + 0.5f - cam.w) / cam.y, -1.0f);
    float r = lens_radius * sqrt(u.x), phi = 6.2831853f * u.y;
    float3 lens = (float3)(r * cos(phi), r * sin(phi), 0.0f);
    *o = eye + scene_to_world(r0, r1, r2, lens);
    *d = scene_to_world(r0, r1, r2, dv * focus - lens);
}

/* nothing -> reference (thin-lens AO, sky 0) */
__kernel void reference_dof_ao(__global float4* restrict out, int w, int h, float4 cam, __constant float* c2w,
                               int spp, float lens_radius, float focus, float ao_distance, uint seed)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float h1, h2;
    ref_hashes(x, y, seed, &h1, &h2);
    int open = 0;
    for (int k = 0; k < spp; ++k) {
        float3 o, d;
        ref_lens_ray(x, y, cam, c2w, ref_sample(k, spp, h1, h2), lens_radius, focus, &o, &d);
        Hit hit = trace(o, d, SKY_DEPTH * 10.0f);
        if (hit.id == 0) continue;
        float3 n = dot(hit.n, d) > 0.0f ? -hit.n : hit.n;
        /* the AO direction: a second, independent pair hashed per sample */
        uint hk = clfx_hash4((uint)x, (uint)y, (uint)k, seed ^ 0x3c6ef372U);
        float2 v = (float2)(clfx_u01(hk), clfx_u01(clfx_hash_u32(hk ^ 0x9e3779b9U)));
        float3 p = o + hit.t * d + n * 1e-4f;
        open += trace(p, ref_cosine_dir(n, v), ao_distance).id == 0;
    }
    float ao = (float)open / (float)spp;
    out[y * w + x] = (float4)(ao, ao, ao, 1.0f);
}

/* nothing -> scene_color (thin-lens depth of field) */
__kernel void reference_dof(__global float4* restrict out, int w, int h, float4 cam, __constant float* c2w,
                            int spp, float lens_radius, float focus, uint seed)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float h1, h2;
    ref_hashes(x, y, seed, &h1, &h2);
    float3 sum = (float3)(0.0f);
    for (int k = 0; k < spp; ++k) {
        float3 o, d;
        ref_lens_ray(x, y, cam, c2w, ref_sample(k, spp, h1, h2), lens_radius, focus, &o, &d);
        sum += scene_radiance(o, d, trace(o, d, SKY_DEPTH * 10.0f));
    }
    out[y * w + x] = (float4)(sum / (float)spp, 1.0f);
}

/* nothing -> reference (mirror reflections, visibility mask) */
__kernel void reference_reflections(__global float4* restrict out, int w, int h, float4 cam,
                                    __constant float* c2w)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float3 o, d, n;
    Hit hit = ref_hit(x, y, cam, c2w, &o, &d, &n);
    if (hit.id == 0 || hit.id == ID_EMITTER) { out[y * w + x] = (float4)(0.0f); return; }
    float3 p = o + hit.t * d;
    float3 r = d - 2.0f * dot(d, n) * n;
    float3 ro = p + n * 1e-3f;
    Hit s = trace(ro, r, SKY_DEPTH);
    float3 rgb = scene_radiance(ro, r, s);
    float visible = 0.0f;
    if (s.id != 0) {
        float3 q = ro + s.t * r;
        float3 r0, r1, r2, eye;
        scene_camera(c2w, &r0, &r1, &r2, &eye);
        float3 qv = (float3)(dot((float3)(r0.x, r1.x, r2.x), q - eye), dot((float3)(r0.y, r1.y, r2.y), q - eye),
                             dot((float3)(r0.z, r1.z, r2.z), q - eye));  /* world -> view: the transpose */
        if (qv.z < -1e-3f) {
            float u = cam.z + cam.x * qv.x / -qv.z, v = cam.w - cam.y * qv.y / -qv.z;
            if (u >= 0.0f && v >= 0.0f && u < (float)w && v < (float)h) {
                Hit c = trace(eye, q - eye, 2.0f);  /* t in units of |q - eye|: 1 at q */
                visible = (c.id == s.id && fabs(c.t - 1.0f) < 1e-3f) ? 1.0f : 0.0f;
            }
        }
    }
    out[y * w + x] = (float4)(rgb, visible);
}

/* nothing -> reference (one-bounce indirect light E) */
__kernel void reference_gi(__global float4* restrict out, int w, int h, float4 cam, __constant float* c2w,
                           int spp, uint seed)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float3 o, d, n;
    Hit hit = ref_hit(x, y, cam, c2w, &o, &d, &n);
    if (hit.id == 0 || hit.id == ID_EMITTER) { out[y * w + x] = (float4)(0.0f); return; }
    float3 p = o + hit.t * d + n * 1e-3f;
    float h1, h2;
    ref_hashes(x, y, seed, &h1, &h2);
    float3 sum = (float3)(0.0f);
    for (int k = 0; k < spp; ++k) {
        float3 dir = ref_cosine_dir(n, ref_sample(k, spp, h1, h2));
        Hit s = trace(p, dir, SKY_DEPTH);
        if (s.id != 0) sum += scene_radiance(p, dir, s);
    }
    out[y * w + x] = (float4)(sum / (float)spp, 1.0f);
}
