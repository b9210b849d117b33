/* clfx_view.h - view-space helpers shared by the screen-space passes (SSAO, SSGI, SSR, normals, DoF).
 *
 * Conventions (docs/conventions.md, section 1): view space is right-handed, the camera looks down -Z, +X right,
 * +Y up. Depth is linear view depth (positive, view z = -depth). A pinhole camera is passed as
 * float4 cam = (fx, fy, cx, cy) in pixels of the full-resolution frame (a projection matrix is converted to
 * these on the host, clfx.camera.Camera.from_projection). A view point p projects to
 *   u = cx + fx * p.x / -p.z,   v = cy - fy * p.y / -p.z      (pixel centres at +0.5, row 0 at the top).
 * Sky: depth not finite, <= 0 or >= the background depth. Normals are unit view-space vectors in .xyz;
 * a zero or non-finite normal also marks sky.
 *
 * Low-resolution passes (half-res SSAO, SSGI) work in full-resolution pixel coordinates: their pixel
 * (x, y) of a (w, h) image sits at full-res position ((x + 0.5) * W / w, (y + 0.5) * H / h) and reads the
 * G-buffer at the full-res pixel containing that point (clfx_guide_index), so every pass and the
 * depth-aware upsample agree on which depth a low-res pixel stands for.
 */
#ifndef CLFX_VIEW_H
#define CLFX_VIEW_H

#include "clfx_image.h"

inline int clfx_is_sky(float depth, float background)
{
    return !(isfinite(depth) && depth > 0.0f && depth < background);
}

/* View-space point at continuous full-res pixel position (px, py) with linear depth. */
inline float3 clfx_view_pos(float px, float py, float depth, float4 cam)
{
    return (float3)((px - cam.z) / cam.x * depth, -(py - cam.w) / cam.y * depth, -depth);
}

/* Full-res pixel position of view point p (p.z < 0). */
inline float2 clfx_project(float3 p, float4 cam)
{
    float inv = 1.0f / -p.z;
    return (float2)(cam.z + cam.x * p.x * inv, cam.w - cam.y * p.y * inv);
}

/* Unit normal from a stored normal, or 0 when it is zero / not finite (sky). */
inline float3 clfx_decode_normal(float4 n)
{
    float3 v = n.xyz;
    float l2 = dot(v, v);
    if (!(isfinite(l2) && l2 > 1e-12f)) return (float3)(0.0f);
    return v * rsqrt(l2);
}

inline int clfx_pixel_inside(float2 p, int w, int h)
{
    return p.x >= 0.0f && p.y >= 0.0f && p.x < (float)w && p.y < (float)h;
}

/* Index of the full-res (W, H) pixel holding continuous position p (clamped to the frame). */
inline int clfx_pixel_index(float2 p, int w, int h)
{
    int x = clamp((int)floor(p.x), 0, w - 1), y = clamp((int)floor(p.y), 0, h - 1);
    return y * w + x;
}

/* Full-res position of the centre of low-res pixel (x, y) of a (w, h) image over a (W, H) frame. */
inline float2 clfx_full_pos(int x, int y, int w, int h, int fw, int fh)
{
    return (float2)(((float)x + 0.5f) * (float)fw / (float)w, ((float)y + 0.5f) * (float)fh / (float)h);
}

/* Full-res guide pixel (depth, normal) a low-res pixel stands for. */
inline int clfx_guide_index(int x, int y, int w, int h, int fw, int fh)
{
    return clfx_pixel_index(clfx_full_pos(x, y, w, h, fw, fh), fw, fh);
}

/* An orthonormal basis (t, b, n) around unit n, with t from the direction r projected onto n's plane. */
inline void clfx_basis(float3 n, float3 r, float3* t, float3* b)
{
    float3 v = r - n * dot(r, n);
    float l2 = dot(v, v);
    if (l2 < 1e-6f) {
        float3 a = fabs(n.z) < 0.999f ? (float3)(0.0f, 0.0f, 1.0f) : (float3)(1.0f, 0.0f, 0.0f);
        v = a - n * dot(a, n);
        l2 = dot(v, v);
    }
    *t = v * rsqrt(l2);
    *b = cross(n, *t);
}

/* Depth-aware (joint bilateral) upsample of a low-res image at full-res pixel (x, y): the four bilinear
 * taps are weighted by exp(-|d_tap - d| / (0.05 d)), d_tap being the full-res depth each low-res pixel
 * stands for; sky taps get no weight. Falls back to plain bilinear when every weight vanishes. */
inline float4 clfx_upsample_depth_aware(__global const uchar* buf, int sw, int sh, int x, int y, int fw, int fh,
                                        __global const float* depth, float d, float background,
                                        const int ch, const int is_half)
{
    if (sw == fw && sh == fh) return clfx_load(buf, y * fw + x, ch, is_half);
    float sx = ((float)x + 0.5f) * (float)sw / (float)fw - 0.5f;
    float sy = ((float)y + 0.5f) * (float)sh / (float)fh - 0.5f;
    float x0f = floor(sx), y0f = floor(sy);
    float fx = sx - x0f, fy = sy - y0f;
    float4 acc = (float4)(0.0f);
    float wsum = 0.0f;
    for (int j = 0; j < 2; ++j) {
        for (int i = 0; i < 2; ++i) {
            int tx = clamp((int)x0f + i, 0, sw - 1), ty = clamp((int)y0f + j, 0, sh - 1);
            float dt = depth[clfx_guide_index(tx, ty, sw, sh, fw, fh)];
            float wb = (i ? fx : 1.0f - fx) * (j ? fy : 1.0f - fy);
            float wd = clfx_is_sky(dt, background) ? 0.0f : exp(-fabs(dt - d) / (0.05f * d));
            float wgt = wb * wd;
            acc += wgt * clfx_load(buf, ty * sw + tx, ch, is_half);
            wsum += wgt;
        }
    }
    if (wsum < 1e-6f) return clfx_resample(buf, sw, sh, x, y, fw, fh, ch, is_half);
    return acc / wsum;
}

/* Equirectangular (lat-long) environment maps, world +Y up: direction d -> u = 0.5 + atan2(d.x, -d.z) / 2 pi
 * (u = 0.5 looks down -Z, u grows towards +X), v = acos(d.y) / pi (v = 0 straight up); texel (i, j) has its
 * centre at ((i + 0.5) / W, (j + 0.5) / H). Sampling is bilinear, wrapping in u and clamped in v. */
inline float2 clfx_latlong_uv(float3 d)
{
    d = normalize(d);
    return (float2)(0.5f + atan2(d.x, -d.z) * 0.15915494f, acos(clamp(d.y, -1.0f, 1.0f)) * 0.31830989f);
}

inline float3 clfx_latlong_dir(float u, float v)
{
    float phi = (u - 0.5f) * 6.2831853f, theta = v * 3.14159265f;
    return (float3)(sin(theta) * sin(phi), cos(theta), -sin(theta) * cos(phi));
}

inline float4 clfx_latlong_sample(__global const uchar* env, int w, int h, float3 d, const int ch, const int is_half)
{
    float2 uv = clfx_latlong_uv(d);
    float x = uv.x * (float)w - 0.5f, y = uv.y * (float)h - 0.5f;
    float x0f = floor(x), y0f = floor(y);
    float fx = x - x0f, fy = y - y0f;
    int x0 = ((int)x0f % w + w) % w, x1 = (x0 + 1) % w;
    int y0 = clamp((int)y0f, 0, h - 1), y1 = clamp((int)y0f + 1, 0, h - 1);
    float4 a = mix(clfx_load(env, y0 * w + x0, ch, is_half), clfx_load(env, y0 * w + x1, ch, is_half), fx);
    float4 b = mix(clfx_load(env, y1 * w + x0, ch, is_half), clfx_load(env, y1 * w + x1, ch, is_half), fx);
    return mix(a, b, fy);
}

#ifdef NORMALS_CH
/* The G-buffer surface at full-res pixel index i: depth and unit normal; 0 where it is sky. Needs the
 * including kernel's NORMALS_CH / NORMALS_HALF. */
inline int clfx_surface(__global const float* depth, __global const uchar* normals, int i, float background,
                        float* d, float3* n)
{
    *d = depth[i];
    *n = clfx_decode_normal(clfx_load(normals, i, NORMALS_CH, NORMALS_HALF));
    return !clfx_is_sky(*d, background) && dot(*n, *n) > 0.0f;
}

/* The surface that pixel (x, y) of an (ow, oh) image over the (fw, fh) G-buffer stands for: its full-res
 * position pos, depth and normal (clfx_surface of the full-res pixel under pos). */
inline int clfx_guide_surface(__global const float* depth, __global const uchar* normals, int x, int y, int ow,
                              int oh, int fw, int fh, float background, float2* pos, float* d, float3* n)
{
    *pos = clfx_full_pos(x, y, ow, oh, fw, fh);
    return clfx_surface(depth, normals, clfx_pixel_index(*pos, fw, fh), background, d, n);
}
#endif

#endif
