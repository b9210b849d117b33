/* clfx_effect.h - what a custom effect function sees (EffectsPass custom effects, clfx.passes.effects).
 *
 * A custom effect is an OpenCL C function
 *     float4 NAME(const clfx_fx* fx, float4 color, <its parameters, in declaration order>)
 * returning the new RGBA of pixel (fx->x, fx->y); color is that pixel's current value. Helpers:
 *     clfx_fx_pixel(fx, x, y)      the input at integer pixel (x, y), clamped to the frame
 *     clfx_fx_sample(fx, pos)      bilinear at a continuous position (pixel centres at +0.5), edge clamp
 *     clfx_fx_uv(fx)               the pixel centre in [0, 1]^2 (0, 0 = top-left)
 *     clfx_fx_random(fx, salt)     a deterministic uniform [0, 1) from (pixel, frame, seed, salt)
 * and the fields fx->width, fx->height, fx->x, fx->y, fx->time (seconds: frame / fps), fx->frame, fx->seed.
 * clfx_image.h and clfx_color.h (clfx_luma, clfx_srgb_encode, the tonemappers) are included.
 */
#ifndef CLFX_EFFECT_H
#define CLFX_EFFECT_H

#include "clfx_image.h"
#include "clfx_color.h"

typedef struct {
    __global const uchar* src;
    int width, height, x, y;
    float time;
    uint frame, seed;
} clfx_fx;

inline float4 clfx_fx_pixel(const clfx_fx* fx, int x, int y)
{
    x = clamp(x, 0, fx->width - 1);
    y = clamp(y, 0, fx->height - 1);
    return clfx_load(fx->src, y * fx->width + x, SRC_CH, SRC_HALF);
}

inline float4 clfx_fx_sample(const clfx_fx* fx, float2 pos)
{
    return clfx_bilinear(fx->src, fx->width, fx->height, pos, SRC_CH, SRC_HALF);
}

inline float2 clfx_fx_uv(const clfx_fx* fx)
{
    return (float2)(((float)fx->x + 0.5f) / (float)fx->width, ((float)fx->y + 0.5f) / (float)fx->height);
}

inline float clfx_fx_random(const clfx_fx* fx, uint salt)
{
    return clfx_u01(clfx_hash4((uint)fx->x, (uint)fx->y ^ (salt * 0x9e3779b9U), fx->frame, fx->seed));
}

#endif
