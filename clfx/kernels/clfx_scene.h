/* clfx_scene.h - the built-in analytic demo scene: geometry, materials, light and ray casting.
 *
 * Shared by demo_scene.cl (the G-buffer of `clfx demo`) and reference.cl (the ray-traced reference that
 * screen-space passes are scored against), so both see exactly one scene.
 * Scene (world space, +Y up, metres): a checker floor y = 0, a red left wall x = -4, a green right wall
 * x = 4, a white back wall z = -12 (all 3.5 m high, so there are concave corners and sky above), spheres
 * and boxes at near / mid / far depths and an emissive sphere of radiance (24, 14, 6).
 * Light: a sun with 4-ray soft shadows plus a sky-dome ambient term (no ambient occlusion baked in, so
 * SSAO has something to add). Camera: camera_to_world is a row-major 4x4 for column vectors; view space
 * looks down -Z.
 */
#ifndef CLFX_SCENE_H
#define CLFX_SCENE_H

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
#define ID_EMITTER (ID_SPHERE0 + 3)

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

/* Radiance leaving a diffuse surface point p (normal n, albedo a): the sun with four shadow rays plus a
 * sky-dome ambient term. The same light for the demo's G-buffer and for the reference renderer. */
inline float3 scene_shade_surface(float3 p, float3 n, float3 a)
{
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
    return a * (sun_rgb * ndl * shadow + ambient);
}

/* Radiance along a ray that hit h (origin o, direction d): emitter, lit surface, or sky (h.id == 0). */
inline float3 scene_radiance(float3 o, float3 d, Hit h)
{
    if (h.id == 0) return sky_radiance(normalize(d));
    if (h.id == ID_EMITTER) return (float3)(24.0f, 14.0f, 6.0f);
    float3 p = o + h.t * d;
    return scene_shade_surface(p, h.n, albedo_of(h.id, p));
}

/* Camera-to-world rows and eye from a row-major 4x4 (column vectors). */
inline void scene_camera(__constant float* c2w, float3* r0, float3* r1, float3* r2, float3* eye)
{
    *r0 = (float3)(c2w[0], c2w[1], c2w[2]); *r1 = (float3)(c2w[4], c2w[5], c2w[6]);
    *r2 = (float3)(c2w[8], c2w[9], c2w[10]); *eye = (float3)(c2w[3], c2w[7], c2w[11]);
}

/* View-space direction to world space (the rows of camera-to-world). */
inline float3 scene_to_world(float3 r0, float3 r1, float3 r2, float3 v)
{
    return (float3)(dot(r0, v), dot(r1, v), dot(r2, v));
}

#endif
