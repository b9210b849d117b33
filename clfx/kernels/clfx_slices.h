/* clfx_slices.h - what the slice-based screen-space passes share (ssao.cl's GTAO and bitmask, ssgi.cl's
 * bitmask): an arccos polynomial, and the visibility bitmask's sectors of equal cosine-weighted measure
 * (Therrien, Levesque, Gilet: "Screen Space Indirect Lighting with Visibility Bitmask", 2023; the rule in
 * ssao.cl's header, ssao_bitmask). */
#ifndef CLFX_SLICES_H
#define CLFX_SLICES_H

#include "clfx_view.h"

#define GTAO_PI 3.14159265f
#define GTAO_HALF_PI 1.57079633f

#define GTAO_SECTORS 32
/* arccos on [-1, 1] without a library call: Abramowitz & Stegun 4.4.46 (|error| <= 2e-8 rad in exact
 * arithmetic), a polynomial and one sqrt, which every CPU implementation widens, where a call to acos keeps
 * the loop scalar. Measured against double acos at 2^20 + 1 points of [-1, 1] on PoCL and Intel's CPU
 * runtime: <= 4.1e-7 rad (float rounding near pi; tests/test_ssao.py). */
inline float gtao_acos(float x)
{
    float a = fmin(fabs(x), 1.0f);
    float p = -0.0012624911f;
    p = p * a + 0.0066700901f;
    p = p * a - 0.0170881256f;
    p = p * a + 0.0308918810f;
    p = p * a - 0.0501743046f;
    p = p * a + 0.0889789874f;
    p = p * a - 0.2145988016f;
    p = p * a + 1.5707963050f;
    float r = sqrt(1.0f - a) * p;
    return x < 0.0f ? GTAO_PI - r : r;
}

/* The cosine-weighted measure of a slice from its lower limit n - pi/2 to the direction (x, y) of the slice plane
 * (x along V, y along the slice's direction away from V, |y| on the side sgn), clamped to the slice's hemisphere,
 * in sectors: M(h) * GTAO_SECTORS / u (ssao_bitmask's header), h = sgn atan2(|y|, x). Written with one
 * reciprocal square root and the acos polynomial: cos(2 h - n) = cos 2h cos n + sin 2h sin n with cos 2h = 2 c^2 - 1, sin 2h = 2 c sin h. */
inline float bitmask_sector(float x, float y, float sgn, float cos_n, float sin_n, float a_low, float sectors_per_u)
{
    float inv = rsqrt(fmax(x * x + y * y, 1e-24f));
    float c = clamp(x * inv, -1.0f, 1.0f), s = fabs(y) * inv;
    /* h within n -+ pi/2: cos h >= cos(n +- pi/2) = -+sin n on the slice's + / - side, where sin h = cos n */
    float low = -sgn * sin_n;
    s = c < low ? cos_n : s;
    c = fmax(c, low);
    float h = sgn * gtao_acos(c);
    float cos_2h_n = (2.0f * c * c - 1.0f) * cos_n + 2.0f * c * (sgn * s) * sin_n;
    float a = (cos_n + 2.0f * h * sin_n - cos_2h_n) * 0.25f;  /* A(h), GTAO's one-side integral */
    return (a_low + sgn * a) * sectors_per_u;  /* A(n - pi/2) - A(h) on the - side, + A(h) on the + side */
}

/* The sectors that one depth sample occludes: its front d = S - P (dist2 = |d|^2, within the AO distance) and
 * its back thickness behind along -V (cut where it leaves the radius around P), measured in the slice plane
 * (along V and along o, the slice's + direction orthogonal to V) on the side sgn: the sectors whose centre
 * lies between the two measures. */
inline uint clfx_sample_sectors(float3 d, float dist2, float3 v, float3 o, float r2, float thickness, float sgn,
                                float cos_n, float sin_n, float a_low, float sectors_per_u)
{
    float xf = dot(d, v), yf = dot(d, o);
    float t_out = xf + sqrt(fmax(xf * xf - dist2 + r2, 0.0f));
    float xb = xf - fmin(thickness, t_out);
    float mf = bitmask_sector(xf, yf, sgn, cos_n, sin_n, a_low, sectors_per_u);
    float mb = bitmask_sector(xb, yf, sgn, cos_n, sin_n, a_low, sectors_per_u);
    float m0 = fmin(mf, mb), m1 = fmax(mf, mb);
    int b0 = clamp((int)(m0 + 0.5f), 0, GTAO_SECTORS), b1 = clamp((int)(m1 + 0.5f), 0, GTAO_SECTORS);
    return b1 > b0 ? (b1 - b0 >= 32 ? 0xffffffffU : ((1U << (uint)(b1 - b0)) - 1U)) << (uint)b0 : 0U;
}

/* A slice's frame for the unit normal n seen along v (both view space) and the slice's view-space direction
 * dir (dir.z = 0): o, the unit direction in the slice plane orthogonal to v; the normal projected into the slice
 * (its length np_len, its angle ang_n from v, cos and sin); u, the slice's cosine-weighted measure; a_low,
 * A(n - pi/2). 0 where the projected normal vanishes. */
typedef struct {
    float3 o;
    float np_len, cos_n, ang_n, sin_n, u, a_low;
} ClfxSlice;

inline int clfx_slice(float3 n, float3 v, float3 dir, ClfxSlice* sl)
{
    float3 ortho = dir - v * dot(dir, v);
    float3 axis = normalize(cross(dir, v));  /* = cross(ortho, v): dir's part along v drops out */
    float3 np = n - axis * dot(n, axis);
    sl->np_len = length(np);
    if (sl->np_len < 1e-6f) return 0;
    sl->cos_n = clamp(dot(np, v) / sl->np_len, -1.0f, 1.0f);
    sl->ang_n = (dot(ortho, np) < 0.0f ? -1.0f : 1.0f) * gtao_acos(sl->cos_n);
    sl->sin_n = sin(sl->ang_n);
    sl->u = sl->cos_n + sl->ang_n * sl->sin_n;
    sl->a_low = (2.0f * sl->cos_n + (2.0f * sl->ang_n - GTAO_PI) * sl->sin_n) * 0.25f;
    sl->o = normalize(ortho);
    return sl->u > 1e-6f;
}

/* Pixel (x, y)'s slice rotation and sample jitter in [0, 1): hashed per 4x4 tile (salt: which pass) and turned
 * by the frame's offset (.x the rotation, .y the jitter; 0 without temporal accumulation). */
inline float2 clfx_slice_noise(int x, int y, uint salt, uint seed, float2 frame_offset)
{
    uint hsh = clfx_hash4((uint)(x & 3), (uint)(y & 3), salt, seed);
    float rot = clfx_u01(hsh) + frame_offset.x, jitter = clfx_u01(clfx_hash_u32(hsh ^ 0x68e31da4U)) + frame_offset.y;
    return (float2)(rot - floor(rot), jitter - floor(jitter));
}

/* The slice directions phi_s = pi (s + rot) / slices (view space, z = 0; on screen (cos, -sin)), turned by
 * pi / slices from one to the next: clfx_slice_dirs gives the first, clfx_next_dir returns one and turns. */
typedef struct {
    float c, s, step_c, step_s;
} ClfxSliceDirs;

inline ClfxSliceDirs clfx_slice_dirs(float rot, int slices)
{
    ClfxSliceDirs it;
    float phi0 = GTAO_PI * rot / (float)slices;
    it.c = cos(phi0);
    it.s = sin(phi0);
    it.step_c = cos(GTAO_PI / (float)slices);
    it.step_s = sin(GTAO_PI / (float)slices);
    return it;
}

inline float3 clfx_next_dir(ClfxSliceDirs* it)
{
    float3 dir = (float3)(it->c, it->s, 0.0f);
    float nc = it->c * it->step_c - it->s * it->step_s;
    it->s = it->s * it->step_c + it->c * it->step_s;
    it->c = nc;
    return dir;
}

/* Depth sample j of `steps` along the screen direction (ox, oy) from full-res position (px, py), at the screen
 * distance ((j + jitter) / steps)^2 r_px + 1 px: -1 outside the frame (the march ends), 0 on sky, 1 on a
 * surface, whose view point (its pixel centre at its stored depth) is *q and pixel index *qi. */
inline int clfx_slice_sample(__global const float* depth, int fw, int fh, float px, float py, float ox, float oy,
                             float r_px, float jitter, int j, int steps, float4 cam, float background, float3* q,
                             int* qi)
{
    float t = ((float)j + jitter) / (float)steps;
    float off = t * t * r_px + 1.0f;
    float sx = px + ox * off, sy = py + oy * off;
    if (!(sx >= 0.0f && sy >= 0.0f && sx < (float)fw && sy < (float)fh)) return -1;
    float fx = floor(sx), fy = floor(sy);
    int ix = clamp((int)fx, 0, fw - 1), iy = clamp((int)fy, 0, fh - 1);
    *qi = iy * fw + ix;
    float sd = depth[*qi];
    if (clfx_is_sky(sd, background)) return 0;
    *q = (float3)((fx + 0.5f - cam.z) * (1.0f / cam.x) * sd, -(fy + 0.5f - cam.w) * (1.0f / cam.y) * sd, -sd);
    return 1;
}

#endif
