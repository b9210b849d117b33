/* postprocess.cl - PostProcessPass: final compositing, tonemapping, grading and display encoding.
 *
 * Kernels: postprocess_composite (one fused kernel, one work-item per output pixel).
 * Inputs: scene_color (full res, 4 ch) and the optional ssgi (+albedo), ssr (+reflectivity), ssao and bloom
 * buffers, each at its own resolution. With a depth input, low-res ssgi, ssr and ssao are upsampled depth-aware
 * (clfx_upsample_depth_aware) and sky pixels get no ssgi, ssr or ssao; otherwise every buffer is sampled
 * bilinearly at the output pixel's centre. Presence and storage of
 * each input are compile-time defines (HAS_X, X_CH, X_HALF); absent inputs are bound to a dummy buffer
 * and never read. Output: display-encoded RGBA in [0, 1], alpha passed through from scene_color; the colour
 * is unassociated (divided by alpha before the tonemap), the linear_output colour associated.
 * Order of operations (docs/conventions.md, section 4):
 *   1 c = scene.rgb  2 += ssgi*I  3 mix to ssr by a*I*refl  4 *= ssao  5 += bloom*I  6 *= 2^exposure
 *   7 tonemap  8 saturation, contrast, brightness, clamp  9 sRGB OETF or 1/gamma  10 triangular dither.
 * With TONEMAP = CLFX_TM_LUT (an OpenColorIO display/view or a LUT file, baked by clfx.color), step 7 is the
 * baked transform (clfx_lut_apply) and gives display code values: step 8 grades those and step 9 is skipped.
 * With PP_OUTPUT=1 (linear output), steps 7-10 are skipped: the output is scene-linear (steps 1-6 only);
 * PP_OUTPUT=2 writes the AO visibility as grey.
 */
#include "clfx_image.h"
#include "clfx_color.h"
#include "clfx_view.h"

#ifndef HAS_SSGI
#define HAS_SSGI 0
#define SSGI_CH 4
#define SSGI_HALF 0
#endif
#ifndef HAS_SSR
#define HAS_SSR 0
#define SSR_CH 4
#define SSR_HALF 0
#endif
#ifndef HAS_REFLECTIVITY
#define HAS_REFLECTIVITY 0
#define REFLECTIVITY_CH 1
#define REFLECTIVITY_HALF 0
#endif
#ifndef HAS_SSAO
#define HAS_SSAO 0
#define SSAO_CH 1
#define SSAO_HALF 0
#endif
#ifndef HAS_ALBEDO
#define HAS_ALBEDO 0
#define ALBEDO_CH 4
#define ALBEDO_HALF 0
#endif
#ifndef HAS_DEPTH
#define HAS_DEPTH 0
#endif
/* What the kernel writes (PP_OUTPUT), the tonemap curve (TONEMAP, a CLFX_TM_* id) and the AgX look (AGX_LOOK)
 * are compile-time choices: the compiler keeps only the one curve, and PoCL vectorises straight-line code. */
#define PP_OUTPUT_DISPLAY 0
#define PP_OUTPUT_LINEAR 1
#define PP_OUTPUT_SSAO 2
#ifndef PP_OUTPUT
#define PP_OUTPUT PP_OUTPUT_DISPLAY
#endif
#ifndef TONEMAP
#define TONEMAP CLFX_TM_ACES
#endif
#ifndef AGX_LOOK
#define AGX_LOOK 0
#endif
#ifndef LUT_SHAPER
#define LUT_SHAPER 0
#endif
#ifndef AGX_BAKED  /* AgX through the lattice of clfx/agx.py (1) or per pixel from its formula (0) */
#define AGX_BAKED 0
#endif
#ifndef HAS_BLOOM
#define HAS_BLOOM 0
#define BLOOM_CH 4
#define BLOOM_HALF 0
#endif

/* scene_color + optional inputs -> output */
__kernel CLFX_VECTORIZE void postprocess_composite(
    __global const uchar* restrict scene, int width, int height,
    __global const uchar* restrict ssgi, int ssgi_w, int ssgi_h,
    __global const uchar* restrict ssr, int ssr_w, int ssr_h,
    __global const uchar* restrict refl, int refl_w, int refl_h,
    __global const uchar* restrict ssao, int ssao_w, int ssao_h,
    __global const uchar* restrict bloom, int bloom_w, int bloom_h,
    __global const uchar* restrict albedo, int albedo_w, int albedo_h,
    __global const float* restrict depth, int depth_w, int depth_h, float background,
    __global uchar* restrict out,
    float ssgi_intensity, float ssr_intensity, float bloom_intensity, float exposure_scale,
    __global const float* restrict exposure_table, int exposure_first, int exposure_n,
    float white_point, __global const float* restrict agx_lut, int agx_lut_n,
    __global const float* restrict lut_params, __global const float* restrict lut1d, int lut1d_n,
    __global const float* restrict lut3d, int lut3d_n,
    float saturation, float contrast, float brightness,
    float inv_gamma, float dither_levels, uint frame, uint seed)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= width || y >= height) return;
    int i = y * width + x;
    float4 src = clfx_load(scene, i, SCENE_CH, SCENE_HALF);
    float3 c = src.xyz;
    float visibility = 1.0f;
    int lit = 1;  /* screen-space lighting applies (not sky) */
#if HAS_DEPTH
    float d = depth[i];
    lit = !clfx_is_sky(d, background);
#define CLFX_LOWRES(buf, w, h, CH, HALF) \
    clfx_upsample_depth_aware(buf, w, h, x, y, width, height, depth, d, background, CH, HALF)
#else
#define CLFX_LOWRES(buf, w, h, CH, HALF) clfx_resample(buf, w, h, x, y, width, height, CH, HALF)
#endif

#if HAS_SSGI
    if (lit) {
        float3 gi = CLFX_LOWRES(ssgi, ssgi_w, ssgi_h, SSGI_CH, SSGI_HALF).xyz * ssgi_intensity;
#if HAS_ALBEDO
        gi *= clfx_resample(albedo, albedo_w, albedo_h, x, y, width, height, ALBEDO_CH, ALBEDO_HALF).xyz;
#endif
        c += gi;
    }
#endif
#if HAS_SSR
    if (lit) {
    float4 r = CLFX_LOWRES(ssr, ssr_w, ssr_h, SSR_CH, SSR_HALF);
    float reflectivity = 1.0f;
#if HAS_REFLECTIVITY
    reflectivity = clfx_resample(refl, refl_w, refl_h, x, y, width, height, REFLECTIVITY_CH, REFLECTIVITY_HALF).x;
#endif
    c = mix(c, r.xyz, clamp(r.w * ssr_intensity * reflectivity, 0.0f, 1.0f));
    }
#endif
#if HAS_SSAO
    if (lit) visibility = CLFX_LOWRES(ssao, ssao_w, ssao_h, SSAO_CH, SSAO_HALF).x;
    c *= visibility;
#endif
#if HAS_BLOOM
    c += clfx_resample(bloom, bloom_w, bloom_h, x, y, width, height, BLOOM_CH, BLOOM_HALF).xyz * bloom_intensity;
#endif

    float3 t;
    /* auto-exposure: 2^EV of this frame from the shot analysis (the host checks the frame is in it); 1 without */
    float frame_scale = exposure_n > 0 ? exposure_table[clamp((int)frame - exposure_first, 0, exposure_n - 1)] : 1.0f;
#if PP_OUTPUT == PP_OUTPUT_SSAO
    /* Debug view: the AO visibility itself as grey, no tonemap, grading or encoding. */
    t = (float3)(clamp(visibility, 0.0f, 1.0f));
    src.w = 1.0f;
#elif PP_OUTPUT == PP_OUTPUT_LINEAR
    /* Scene-linear output (EXR for compositing): lighting and exposure, no tonemap, grading or encoding. */
    t = c * exposure_scale;
    t *= frame_scale;
#else
    {
        /* Steps 1-6 work on associated (premultiplied) colour, which is what light adds up as. The tonemap,
         * grading and encoding are not linear: they act on the colour itself, so unassociate first (a pixel
         * with alpha 0 keeps its colour, e.g. bloom over a transparent background). The display output is
         * unassociated; the writer associates it again for formats that store associated alpha (EXR). */
        if (src.w > 0.0f) c /= src.w;
        c *= exposure_scale;
        c *= frame_scale;
#if TONEMAP == CLFX_TM_LUT
        /* an OpenColorIO display/view or a LUT file: display code values (tonemap and encoding in one) */
        t = clfx_lut_apply(c, lut_params, LUT_SHAPER, lut1d, lut1d_n, lut3d, lut3d_n);
#elif TONEMAP == CLFX_TM_AGX && AGX_BAKED
        /* AgX from its baked lattice (clfx/agx.py): the formed colour, then the guard rail and clamp exactly */
        t = clfx_lut_apply(fmax(c, 0.0f), lut_params, LUT_SHAPER, lut1d, lut1d_n, lut3d, lut3d_n);
        t = clamp(clfx_agx_guard_low(t, (float3)(0.2126f, 0.7152f, 0.0722f)), 0.0f, 1.0f);
#else
        t = clfx_tonemap(c, TONEMAP, white_point, AGX_LOOK, agx_lut, agx_lut_n);
#endif
        float l = clfx_luma(t);
        t = mix((float3)(l), t, saturation);
        t = (t - 0.5f) * contrast + 0.5f;
        t = clamp(t + brightness, 0.0f, 1.0f);
#if TONEMAP != CLFX_TM_LUT
        t = inv_gamma > 0.0f ? clfx_powp3(t, (float3)(inv_gamma)) : clfx_srgb_encode(t);
#endif
    }
#endif
    if (dither_levels > 0.0f) t = clfx_dither(t, x, y, frame, seed, dither_levels);
    clfx_store(out, i, (float4)(t, src.w), OUT_CH, OUT_HALF);
}
