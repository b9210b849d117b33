/* effects.cl - EffectsPass: the built-in effects in one fused kernel, in this fixed order.
 *
 * Kernels: effects_apply (one work-item per pixel). src and dst have the same size (storage from the SRC_ and DST_ defines).
 * Coordinates: p = pixel centre (x + 0.5, y + 0.5); centre c = (W/2, H/2); half-diagonal R = |c|;
 * t = time in seconds (frame / fps); every hash is clfx_hash4(.., frame, seed), so a re-render of a frame
 * matches and a sequence animates. Each effect is off at 0 and then exactly skipped.
 *
 * 1. Where to read (coordinate remaps, applied to p in this order):
 *    screen_shake  p += S * (2 u(frame, 0) - 1, 2 u(frame, 1) - 1)             (same offset for the frame)
 *    mirror_mode   Horizontal: p.x = W - p.x where p.x > W/2; Vertical: same for y; Both: both
 *    kaleidoscope  n segments: polar angle about c folded into [0, pi/n] (mirrored per segment)
 *    pixelate      block b: p = (floor(p / b) + 0.5) * b   (the block centre; clamped to the frame)
 *    wave          p.x += A sin(2 pi (p.y / 64 + t))
 *    heat          p += A (sin(p.y * 0.15 + 4 t), cos(p.x * 0.12 + 3 t))
 *    vhs           p.x += V (2 sin(p.y * 0.1 + 10 t) + 6 (u(row, frame) - 0.5))
 *    glitch        in bands of 8 rows with u(band, frame) < G: p.x += (u'(band, frame) - 0.5) * 0.2 W G
 * 2. Sampling (bilinear, edge clamp) at p:
 *    chromatic_aberration  R at p + d C, B at p - d C, with d = (p - c) / R (so C px at the corner); G at p
 *    vhs colour bleed      R at +2V px, B at -2V px along x
 *    radial_blur           average of 8 samples at c + (p - c) (1 - B k / 8), k = 0..7
 *    sharpen               colour + s (4 colour - the 4 neighbours one pixel away)
 * 3. Colour (on rgb; alpha is the sample's alpha):
 *    hue_rotation (Rodrigues rotation about (1,1,1)/sqrt 3), saturation (mix(luma, c, 1 + s)),
 *    color_grade_mode (mix by strength; see grade_look), invert (mix towards 1 - c; clamped at 0 on HDR),
 *    color_posterize (L levels: round(c (L - 1)) / (L - 1) on [0, 1]), crt_scanlines (odd rows * (1 - s)),
 *    vignette (1 - I smoothstep(r0 - soft, r0, |p0 - c| / R), p0 the unshifted pixel),
 *    film_grain (+ g (u(x, y, frame) - 0.5)), letterbox (rows within L H / 2 of the top or bottom -> black).
 * 4. DISPLAY (placement display): rgb clamped to [0, 1]. On HDR nothing is clamped except invert's floor.
 */
#include "clfx_image.h"
#include "clfx_color.h"

#ifndef DISPLAY
#define DISPLAY 1
#endif

typedef struct {
    float shake, wave, heat, vhs, glitch, chroma, radial, sharpen, hue, saturation, grade_strength, invert,
        scanlines, vignette, vignette_radius, vignette_soft, grain, letterbox;
    int mirror, kaleido, pixelate, grade, posterize;
} clfx_effects;

inline float fx_u(uint a, uint b, uint frame, uint seed)
{
    return clfx_u01(clfx_hash4(a, b, frame, seed));
}

inline float4 fx_sample(__global const uchar* src, int w, int h, float2 p)
{
    return clfx_bilinear(src, w, h, p, SRC_CH, SRC_HALF);
}

/* colour looks of color_grade_mode (ids as ColorGradeMode) */
inline float3 grade_look(float3 c, int mode)
{
    float l = clfx_luma(c);
    switch (mode) {
    case 1: /* Cyberpunk: magenta highlights, teal shadows */
        return (float3)(1.15f * c.x + 0.10f * c.z, 0.80f * c.y + 0.05f * c.z, 0.20f * c.x + 1.25f * c.z);
    case 2: /* Sunset: warm, lifted reds, cooled blues */
        return (float3)(1.20f * c.x + 0.10f * c.y, 0.05f * c.x + 0.90f * c.y, 0.70f * c.z);
    case 3: /* Grayscale: Rec.709 luma */
        return (float3)(l);
    case 4: /* Sepia (the common 3x3 sepia matrix) */
        return (float3)(dot(c, (float3)(0.393f, 0.769f, 0.189f)), dot(c, (float3)(0.349f, 0.686f, 0.168f)),
                        dot(c, (float3)(0.272f, 0.534f, 0.131f)));
    case 5: /* Matrix: green phosphor */
        return (float3)(0.3f * l, 1.1f * l, 0.3f * l);
    case 6: /* HotMetal: black -> red -> yellow -> white over luma */
        return (float3)(clamp(3.0f * l, 0.0f, 1.0f), clamp(3.0f * l - 1.0f, 0.0f, 1.0f),
                        clamp(3.0f * l - 2.0f, 0.0f, 1.0f));
    default:
        return c;
    }
}

inline float3 hue_rotate(float3 c, float a)
{
    const float k = 0.57735027f; /* 1/sqrt(3) */
    float3 axis = (float3)(k);
    float ca = cos(a), sa = sin(a);
    return c * ca + cross(axis, c) * sa + axis * dot(axis, c) * (1.0f - ca);
}

/* src -> dst */
__kernel void effects_apply(__global const uchar* restrict src, __global uchar* restrict dst, int w, int h,
                            clfx_effects e, float fps, uint frame, uint seed)
{
    float t = (float)frame / fps;
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float2 size = (float2)((float)w, (float)h);
    float2 c = 0.5f * size;
    float R = length(c);
    float2 p0 = (float2)((float)x + 0.5f, (float)y + 0.5f);
    float2 p = p0;

    /* 1. coordinate remaps */
    if (e.shake > 0.0f)
        p += e.shake * (float2)(2.0f * fx_u(0u, 0u, frame, seed) - 1.0f, 2.0f * fx_u(0u, 1u, frame, seed) - 1.0f);
    if (e.mirror == 1 || e.mirror == 3) p.x = p.x > c.x ? size.x - p.x : p.x;
    if (e.mirror == 2 || e.mirror == 3) p.y = p.y > c.y ? size.y - p.y : p.y;
    if (e.kaleido > 0) {
        float2 d = p - c;
        float seg = 3.14159265f / (float)e.kaleido;
        float a = atan2(d.y, d.x);
        a = fabs(a - 2.0f * seg * floor(a / (2.0f * seg) + 0.5f));  /* fold into [0, seg] */
        p = c + length(d) * (float2)(cos(a), sin(a));
    }
    if (e.pixelate > 1) {
        float b = (float)e.pixelate;
        p = clamp((floor(p / b) + 0.5f) * b, (float2)(0.5f), size - 0.5f);
    }
    if (e.wave > 0.0f) p.x += e.wave * sin(6.2831853f * (p.y / 64.0f + t));
    if (e.heat > 0.0f) p += e.heat * (float2)(sin(p.y * 0.15f + 4.0f * t), cos(p.x * 0.12f + 3.0f * t));
    if (e.vhs > 0.0f)
        p.x += e.vhs * (2.0f * sin(p0.y * 0.1f + 10.0f * t) + 6.0f * (fx_u((uint)y, 2u, frame, seed) - 0.5f));
    if (e.glitch > 0.0f) {
        uint band = (uint)(y / 8);
        if (fx_u(band, 3u, frame, seed) < e.glitch)
            p.x += (fx_u(band, 4u, frame, seed) - 0.5f) * 0.2f * size.x * e.glitch;
    }

    /* 2. sampling */
    float4 v;
    if (e.radial > 0.0f) {
        v = (float4)(0.0f);
        for (int k = 0; k < 8; ++k) v += fx_sample(src, w, h, c + (p - c) * (1.0f - e.radial * (float)k / 8.0f));
        v *= 0.125f;
    } else {
        v = fx_sample(src, w, h, p);
    }
    if (e.chroma > 0.0f) {
        float2 d = (p - c) / R * e.chroma;
        v.x = fx_sample(src, w, h, p + d).x;
        v.z = fx_sample(src, w, h, p - d).z;
    }
    if (e.vhs > 0.0f) {
        v.x = fx_sample(src, w, h, p + (float2)(2.0f * e.vhs, 0.0f)).x;
        v.z = fx_sample(src, w, h, p - (float2)(2.0f * e.vhs, 0.0f)).z;
    }
    if (e.sharpen > 0.0f) {
        float4 n = fx_sample(src, w, h, p + (float2)(1.0f, 0.0f)) + fx_sample(src, w, h, p - (float2)(1.0f, 0.0f))
                 + fx_sample(src, w, h, p + (float2)(0.0f, 1.0f)) + fx_sample(src, w, h, p - (float2)(0.0f, 1.0f));
        v.xyz += e.sharpen * (4.0f * v.xyz - n.xyz);
    }

    /* 3. colour */
    float3 col = v.xyz;
    if (e.hue != 0.0f) col = hue_rotate(col, e.hue);
    if (e.saturation != 0.0f) col = mix((float3)(clfx_luma(col)), col, 1.0f + e.saturation);
    if (e.grade > 0) col = mix(col, grade_look(col, e.grade), e.grade_strength);
    if (e.invert > 0.0f) col = mix(col, fmax(1.0f - col, 0.0f), e.invert);
    if (e.posterize > 1) {
        float l = (float)(e.posterize - 1);
        col = round(clamp(col, 0.0f, 1.0f) * l) / l;
    }
    if (e.scanlines > 0.0f && (y & 1)) col *= 1.0f - e.scanlines;
    if (e.vignette > 0.0f) {
        float r = length(p0 - c) / R;
        col *= 1.0f - e.vignette * smoothstep(e.vignette_radius - e.vignette_soft, e.vignette_radius, r);
    }
    if (e.grain > 0.0f) col += e.grain * (fx_u((uint)x, (uint)y, frame, seed ^ 0x5bd1e995U) - 0.5f);
    if (e.letterbox > 0.0f) {
        float bar = 0.5f * e.letterbox * size.y;
        if (p0.y < bar || p0.y > size.y - bar) col = (float3)(0.0f);
    }
#if DISPLAY
    col = clamp(col, 0.0f, 1.0f);
#endif
    clfx_store(dst, y * w + x, (float4)(col, v.w), DST_CH, DST_HALF);
}
