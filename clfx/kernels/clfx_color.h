/* clfx_color.h - tonemapping curves, colour grading helpers and display encodings (float32 math).
 *
 * Every tonemapper takes scene-linear Rec.709 RGB (clamped at 0 first: negative, out-of-gamut values
 * have no meaning for these curves) and returns display-linear RGB in [0, 1].
 * Sources: Reinhard et al. 2002; Narkowicz 2015 ("ACES Filmic Tone Mapping Curve"); S. Hill's
 * BakingLab ACES fit (RRT+ODT); J. Hable 2010 (Uncharted 2); T. Sobotka's AgX, in the minimal
 * polynomial form by B. Wrensch (2023); Khronos PBR Neutral (KhronosGroup/ToneMapping).
 */
#ifndef CLFX_COLOR_H
#define CLFX_COLOR_H

#define CLFX_TM_NONE 0
#define CLFX_TM_REINHARD 1
#define CLFX_TM_REINHARD_EXTENDED 2
#define CLFX_TM_ACES 3
#define CLFX_TM_ACES_FITTED 4
#define CLFX_TM_UNCHARTED2 5
#define CLFX_TM_AGX 6
#define CLFX_TM_NEUTRAL 7

#define CLFX_AGX_LOOK_NONE 0
#define CLFX_AGX_LOOK_GOLDEN 1
#define CLFX_AGX_LOOK_PUNCHY 2

inline float clfx_luma(float3 c) { return dot(c, (float3)(0.2126f, 0.7152f, 0.0722f)); }

/* Row-major 3x3 times column vector. */
inline float3 clfx_mat3(float3 r0, float3 r1, float3 r2, float3 v)
{
    return (float3)(dot(r0, v), dot(r1, v), dot(r2, v));
}

inline float3 clfx_tm_reinhard(float3 c) { return c / (1.0f + c); }

inline float3 clfx_tm_reinhard_extended(float3 c, float white)
{
    return c * (1.0f + c / (white * white)) / (1.0f + c);
}

inline float3 clfx_tm_aces(float3 c)
{
    float3 x = 0.6f * c;
    return clamp((x * (2.51f * x + 0.03f)) / (x * (2.43f * x + 0.59f) + 0.14f), 0.0f, 1.0f);
}

inline float3 clfx_tm_aces_fitted(float3 c)
{
    float3 v = clfx_mat3((float3)(0.59719f, 0.35458f, 0.04823f),
                         (float3)(0.07600f, 0.90834f, 0.01566f),
                         (float3)(0.02840f, 0.13383f, 0.83777f), c);
    float3 a = v * (v + 0.0245786f) - 0.000090537f;
    float3 b = v * (0.983729f * v + 0.4329510f) + 0.238081f;
    v = a / b;
    v = clfx_mat3((float3)(1.60475f, -0.53108f, -0.07367f),
                  (float3)(-0.10208f, 1.10813f, -0.00605f),
                  (float3)(-0.00327f, -0.07276f, 1.07602f), v);
    return clamp(v, 0.0f, 1.0f);
}

inline float3 clfx_hable(float3 x)
{
    const float A = 0.15f, B = 0.50f, C = 0.10f, D = 0.20f, E = 0.02f, F = 0.30f;
    return ((x * (A * x + C * B) + D * E) / (x * (A * x + B) + D * F)) - E / F;
}

inline float3 clfx_tm_uncharted2(float3 c)
{
    return clfx_hable(2.0f * c) / clfx_hable((float3)(11.2f));
}

/* AgX: inset matrix, log2 encoding over [-12.47393, 4.026069] EV, 6th-order polynomial fit of the
 * default contrast sigmoid, optional look (ASC CDL in the encoded domain), outset matrix and the 2.2
 * power that AgX's reference uses to return to display-linear. Luminance is monotonic up to the top of the
 * encoding (~16.3); far above it a secondary (yellow) can sag by <= 3e-4, and a pure primary's own channel
 * can dip by ~1e-3 as the colour goes to white.
 * Not measured against Blender's AgX view (its LUT is not available here); the polynomial is a fit of the
 * default sigmoid, so expect differences of a few 8-bit steps in saturated highlights. */
inline float3 clfx_tm_agx(float3 c, int look)
{
    const float min_ev = -12.47393f, max_ev = 4.026069f;
    float3 v = clfx_mat3((float3)(0.842479062253094f, 0.0784335999999992f, 0.0792237451477643f),
                         (float3)(0.0423282422610123f, 0.878468636469772f, 0.0791661274605434f),
                         (float3)(0.0423756549057051f, 0.0784336f, 0.879142973793104f), c);
    v = clamp(log2(fmax(v, (float3)(1e-10f))), min_ev, max_ev);
    v = (v - min_ev) / (max_ev - min_ev);
    float3 x2 = v * v, x4 = x2 * x2;
    v = 15.5f * x4 * x2 - 40.14f * x4 * v + 31.96f * x4 - 6.868f * x2 * v + 0.4298f * x2 + 0.1191f * v - 0.00232f;
    if (look != CLFX_AGX_LOOK_NONE) {
        float luma = clfx_luma(v);
        float3 slope = look == CLFX_AGX_LOOK_GOLDEN ? (float3)(1.0f, 0.9f, 0.5f) : (float3)(1.0f);
        float power = look == CLFX_AGX_LOOK_GOLDEN ? 0.8f : 1.35f;
        float sat = look == CLFX_AGX_LOOK_GOLDEN ? 0.8f : 1.4f;
        v = pow(fmax(v * slope, 0.0f), (float3)(power));
        v = luma + sat * (v - luma);
    }
    v = clfx_mat3((float3)(1.19687900512017f, -0.0980208811401368f, -0.0990297440797205f),
                  (float3)(-0.0528968517574562f, 1.15190312990417f, -0.0989611768448433f),
                  (float3)(-0.0529716355144438f, -0.0980434501171241f, 1.15107367264116f), v);
    return clamp(pow(fmax(v, 0.0f), (float3)(2.2f)), 0.0f, 1.0f);
}

inline float3 clfx_tm_neutral(float3 c)
{
    const float start = 0.8f - 0.04f, desat = 0.15f;
    float x = fmin(c.x, fmin(c.y, c.z));
    float offset = x < 0.08f ? x - 6.25f * x * x : 0.04f;
    c -= offset;
    float peak = fmax(c.x, fmax(c.y, c.z));
    if (peak < start) return c;
    const float d = 1.0f - start;
    float new_peak = 1.0f - d * d / (peak + d - start);
    c *= new_peak / peak;
    float g = 1.0f - 1.0f / (desat * (peak - new_peak) + 1.0f);
    return mix(c, (float3)(new_peak), g);
}

inline float3 clfx_tonemap(float3 c, int algo, float white, int agx_look)
{
    c = fmax(c, 0.0f);
    switch (algo) {
    case CLFX_TM_REINHARD: return clfx_tm_reinhard(c);
    case CLFX_TM_REINHARD_EXTENDED: return clfx_tm_reinhard_extended(c, white);
    case CLFX_TM_ACES: return clfx_tm_aces(c);
    case CLFX_TM_ACES_FITTED: return clfx_tm_aces_fitted(c);
    case CLFX_TM_UNCHARTED2: return clfx_tm_uncharted2(c);
    case CLFX_TM_AGX: return clfx_tm_agx(c, agx_look);
    case CLFX_TM_NEUTRAL: return clfx_tm_neutral(c);
    default: return clamp(c, 0.0f, 1.0f);
    }
}

/* sRGB piecewise OETF (IEC 61966-2-1) for display-linear values in [0, 1]. */
inline float3 clfx_srgb_encode(float3 v)
{
    float3 lo = 12.92f * v;
    float3 hi = 1.055f * pow(v, (float3)(1.0f / 2.4f)) - 0.055f;
    return select(hi, lo, islessequal(v, (float3)(0.0031308f)));
}

#endif
