/* demo_scene.cl - the built-in analytic demo scene (fixture for `clfx demo`, tests and benchmarks).
 *
 * Kernels: demo_scene_render (one ray per pixel through the pixel centre).
 * Outputs: scene_color (RGBA, HDR, premultiplied, alpha 1), depth (linear view depth, sky = 1e10),
 * normals (view-space unit normals in xyz, w = 0; sky = 0), selection_mask (1 on the selected sphere),
 * object_id (integer ids as floats, 0 = sky), reflectivity (floor: floor_reflectivity, spheres 0.15, else 0)
 * and albedo (RGB, 1 on emitters, 0 for sky).
 * Storage per output: COLOR_*, DEPTH_*, NORMALS_*, MASK_*, ID_*, REFL_*, ALBEDO_*.
 * Scene (world space, +Y up, metres): a checker floor y = 0, a red left wall x = -4, a green right wall
 * x = 4, a white back wall z = -12 (all 3.5 m high, so there are concave corners and sky above), spheres
 * and boxes at near / mid / far depths and an emissive sphere of radiance (24, 14, 6).
 * Light: a sun with 4-ray soft shadows plus a sky-dome ambient term (no ambient occlusion baked in, so
 * SSAO has something to add). Camera: pinhole with intrinsics (fx, fy, cx, cy) and camera_to_world,
 * a row-major 4x4 for column vectors; view space looks down -Z.
 */
#include "clfx_image.h"

#define SKY_DEPTH 1e10f
#define N_SPHERES 4
#define N_BOXES 2
#define ID_FLOOR 1
#define ID_LEFT 2
#define ID_RIGHT 3
#define ID_BACK 4
#define ID_SPHERE0 10
#define ID_BOX0 20
#define SELECTED_ID 10

typedef struct { float t; float3 n; int id; } Hit;

__constant float4 spheres[N_SPHERES] = {      /* centre xyz, radius */
    (float4)(-1.3f, 0.55f, 1.2f, 0.55f),         /* near, selected */
    (float4)(1.3f, 0.8f, -3.0f, 0.8f),           /* mid */
    (float4)(-2.2f, 0.6f, -8.5f, 0.6f),          /* far */
    (float4)(2.3f, 1.7f, -7.5f, 0.45f),          /* emissive */
};
/* float4, not float3: NVIDIA's OpenCL read __constant float3 arrays with another stride than PoCL (the far
 * sphere and the boxes came out in the wrong colours), so every constant table here is float4 (w unused). */
__constant float4 sphere_albedo[N_SPHERES] = {
    (float4)(0.15f, 0.3f, 0.85f, 0.0f), (float4)(0.8f, 0.78f, 0.72f, 0.0f), (float4)(0.85f, 0.7f, 0.2f, 0.0f),
    (float4)(0.0f, 0.0f, 0.0f, 0.0f),
};
__constant float4 box_min[N_BOXES] = { (float4)(-0.4f, 0.0f, -7.1f, 0.0f), (float4)(3.0f, 0.0f, -1.5f, 0.0f) };
__constant float4 box_max[N_BOXES] = { (float4)(0.8f, 1.2f, -5.9f, 0.0f), (float4)(4.0f, 1.0f, -0.5f, 0.0f) };
__constant float4 box_albedo[N_BOXES] = { (float4)(0.85f, 0.45f, 0.15f, 0.0f), (float4)(0.5f, 0.5f, 0.55f, 0.0f) };

inline void hit_plane(float3 o, float3 d, int axis, float pos, float3 lo, float3 hi, float3 n, int id, Hit* h)
{
    float oa = axis == 0 ? o.x : (axis == 1 ? o.y : o.z);
    float da = axis == 0 ? d.x : (axis == 1 ? d.y : d.z);
    if (fabs(da) < 1e-12f) return;
    float t = (pos - oa) / da;
    if (t <= 1e-4f || t >= h->t) return;
    float3 p = o + t * d;
    if (any(isless(p, lo - 1e-5f)) || any(isgreater(p, hi + 1e-5f))) return;
    h->t = t; h->n = n; h->id = id;
}

inline void hit_sphere(float3 o, float3 d, float4 s, int id, Hit* h)
{
    float3 oc = o - s.xyz;
    float a = dot(d, d), b = dot(oc, d), c = dot(oc, oc) - s.w * s.w;
    float disc = b * b - a * c;
    if (disc < 0.0f) return;
    float sq = sqrt(disc);
    float t = (-b - sq) / a;
    if (t <= 1e-4f) t = (-b + sq) / a;
    if (t <= 1e-4f || t >= h->t) return;
    h->t = t; h->n = normalize(o + t * d - s.xyz); h->id = id;
}

inline void hit_box(float3 o, float3 d, float3 lo, float3 hi, int id, Hit* h)
{
    float3 inv = 1.0f / d;
    float3 t0 = (lo - o) * inv, t1 = (hi - o) * inv;
    float3 tmin = fmin(t0, t1), tmax = fmax(t0, t1);
    float tn = fmax(tmin.x, fmax(tmin.y, tmin.z));
    float tf = fmin(tmax.x, fmin(tmax.y, tmax.z));
    if (tn > tf || tn <= 1e-4f || tn >= h->t) return;
    float3 n = (float3)(0.0f);
    if (tn == tmin.x) n.x = d.x > 0.0f ? -1.0f : 1.0f;
    else if (tn == tmin.y) n.y = d.y > 0.0f ? -1.0f : 1.0f;
    else n.z = d.z > 0.0f ? -1.0f : 1.0f;
    h->t = tn; h->n = n; h->id = id;
}

inline Hit trace(float3 o, float3 d, float tmax)
{
    Hit h; h.t = tmax; h.n = (float3)(0.0f); h.id = 0;
    hit_plane(o, d, 1, 0.0f, (float3)(-4.0f, 0.0f, -12.0f), (float3)(4.0f, 0.0f, 6.0f), (float3)(0, 1, 0), ID_FLOOR, &h);
    hit_plane(o, d, 0, -4.0f, (float3)(-4.0f, 0.0f, -12.0f), (float3)(-4.0f, 3.5f, 6.0f), (float3)(1, 0, 0), ID_LEFT, &h);
    hit_plane(o, d, 0, 4.0f, (float3)(4.0f, 0.0f, -12.0f), (float3)(4.0f, 3.5f, 6.0f), (float3)(-1, 0, 0), ID_RIGHT, &h);
    hit_plane(o, d, 2, -12.0f, (float3)(-4.0f, 0.0f, -12.0f), (float3)(4.0f, 3.5f, -12.0f), (float3)(0, 0, 1), ID_BACK, &h);
    for (int k = 0; k < N_SPHERES; ++k) hit_sphere(o, d, spheres[k], ID_SPHERE0 + k, &h);
    for (int k = 0; k < N_BOXES; ++k) hit_box(o, d, box_min[k].xyz, box_max[k].xyz, ID_BOX0 + k, &h);
    return h;
}

inline float3 sky_radiance(float3 d)
{
    float up = clamp(d.y, -1.0f, 1.0f);
    return mix((float3)(0.9f, 0.95f, 1.0f), (float3)(0.25f, 0.45f, 0.9f), sqrt(fmax(up, 0.0f))) * 1.2f;
}

inline float3 albedo_of(int id, float3 p)
{
    if (id == ID_FLOOR) {
        int cx = (int)floor(p.x), cz = (int)floor(p.z);
        return ((cx + cz) & 1) ? (float3)(0.55f, 0.55f, 0.57f) : (float3)(0.3f, 0.3f, 0.32f);
    }
    if (id == ID_LEFT) return (float3)(0.75f, 0.12f, 0.08f);
    if (id == ID_RIGHT) return (float3)(0.12f, 0.6f, 0.18f);
    if (id == ID_BACK) return (float3)(0.75f, 0.73f, 0.7f);
    if (id >= ID_BOX0) return box_albedo[id - ID_BOX0].xyz;
    return sphere_albedo[id - ID_SPHERE0].xyz;
}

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
        const float3 sun_dir = normalize((float3)(0.45f, 0.8f, 0.4f));
        const float3 sun_rgb = (float3)(3.2f, 3.0f, 2.7f);
        float ndl = fmax(dot(n, sun_dir), 0.0f);
        float shadow = 0.0f;
        if (ndl > 0.0f) {
            /* Four shadow rays spread over a ~2 degree cone: a fixed pattern, deterministic. */
            float3 t1 = normalize(cross(sun_dir, (float3)(0.0f, 0.0f, 1.0f)));
            float3 t2 = cross(sun_dir, t1);
            for (int k = 0; k < 4; ++k) {
                float ang = 1.5707963f * (float)k + 0.4f;
                float3 sd = normalize(sun_dir + 0.018f * (cos(ang) * t1 + sin(ang) * t2));
                Hit s = trace(p + n * 1e-3f, sd, 1e4f);
                shadow += s.id == 0 ? 0.25f : 0.0f;
            }
        }
        float3 ambient = mix((float3)(0.22f, 0.2f, 0.18f), (float3)(0.35f, 0.45f, 0.65f), 0.5f + 0.5f * n.y);
        rgb = a * (sun_rgb * ndl * shadow + ambient);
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
