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
#define CLFX_TM_LUT 8 /* a baked OpenColorIO transform: clfx_lut_apply */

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

/* AgX as Blender 5.0's "AgX" view (display sRGB) forms it, evaluated analytically instead of through its
 * 3D LUT. The formation follows E. Chow's AgX_LUT_Gen (AgXBaseRec2020.py, AgXBasesRGB.py), which generates
 * Blender's AgX_Base_sRGB.cube, built on T. Sobotka's SB2383 AgX and J. Smith's tunable sigmoid:
 *  1. Linear Rec.709 -> Linear Rec.2020 (ITU-R BT.2087 matrix); the lower "guard rail" (luminance-preserving
 *     offset of negatives) is the identity here, as the input is clamped at 0.
 *  2. Inset matrix (SB2383 rotate [3, -1, -2], inset [0.4, 0.22, 0.13]; Blender's config.ocio, "AgX Log").
 *  3. Optional look in Blender's "AgX Log" space (log2 over [-12.47393, 12.5260688] EV around 0.18): Punchy
 *     is the per-channel curve of Blender's "AgX - Punchy" look (GradingTone shadows + CDL power 1.0912),
 *     tabulated from Blender's own config by tools/agx_blender.py (the table is the kernel's look_lut).
 *  4. Log2 encoding over [-10, +6.5] EV around 0.18, the sigmoid: fulcrum (10 / 16.5, 0.18^(1/2.4)),
 *     slope 2.4, toe and shoulder powers 1.5, limits (0, 0) and (1, 1); scales -0.5656756066543746 (toe)
 *     and 0.7151982862790444 (shoulder) from the generator's `scale` equation for these parameters.
 *  5. Power 2.4 back to linear; the hue of the result moved 60 % of the way back to the pre-formation hue
 *     (HSV hue, "40 % per-channel shifts"). The Golden look (not in Blender 5.0; from B. Wrensch's minimal
 *     AgX) acts here, on the 2.4-encoded values: slope (1, 0.9, 0.5), power 0.8, saturation 0.8. Then the
 *     outset = inverse of SB2383's [0.4, 0.22, 0.04] inset matrix.
 *  6. Linear Rec.2020 -> Linear Rec.709, the sRGB lower guard rail (Rec.709 luminance), clamp to [0, 1].
 * Blender's view then encodes with the sRGB OETF, as PostProcess does after grading. Against Blender 5.0.1's
 * config through OpenColorIO the result is within 0.004 (its LUT's interpolation) on tools/agx_blender.py's
 * colours, saturated and very bright ones included. */
/* x^y for x >= 0 and y > 0, as exp2(y log2 x). pow() also handles negative bases and other special
 * cases, and on CPU devices that costs about 5x: on PoCL, 0.9 M float3 took 64 ms with pow and 12 ms this way.
 * No caller needs those cases. 0^y = 0. The result is within a few ulps of pow for x > 0. */
inline float clfx_powp(float x, float y) { return exp2(y * log2(x)); }
inline float3 clfx_powp3(float3 x, float3 y) { return exp2(y * log2(x)); }

#define CLFX_AGX_XP 0.6060606060606061f
#define CLFX_AGX_YP 0.4894370895738783f

inline float clfx_agx_sigmoid(float x)
{
    const float slope = 2.4f;
    if (x < CLFX_AGX_XP) {
        const float s = -0.5656756066543746f;
        float u = slope * (x - CLFX_AGX_XP) / s;
        return s * u / clfx_powp(1.0f + clfx_powp(u, 1.5f), 1.0f / 1.5f) + CLFX_AGX_YP;
    }
    const float s = 0.7151982862790444f;
    float u = slope * (x - CLFX_AGX_XP) / s;
    return s * u / clfx_powp(1.0f + clfx_powp(u, 1.5f), 1.0f / 1.5f) + CLFX_AGX_YP;
}

inline float clfx_hsv_hue(float3 c)
{
    float mx = fmax(c.x, fmax(c.y, c.z)), mn = fmin(c.x, fmin(c.y, c.z)), d = mx - mn;
    if (!(d > 0.0f)) return 0.0f;
    float h;
    if (mx == c.x) h = (c.y - c.z) / d;
    else if (mx == c.y) h = (c.z - c.x) / d + 2.0f;
    else h = (c.x - c.y) / d + 4.0f;
    h /= 6.0f;
    return h - floor(h);
}

/* c with its HSV hue replaced by h (value and saturation kept) */
inline float3 clfx_hsv_with_hue(float3 c, float h)
{
    float v = fmax(c.x, fmax(c.y, c.z)), mn = fmin(c.x, fmin(c.y, c.z));
    float s = v > 0.0f ? (v - mn) / v : 0.0f;
    float h6 = (h - floor(h)) * 6.0f;
    float k = floor(h6), f = h6 - k;
    float p = v * (1.0f - s), q = v * (1.0f - s * f), t = v * (1.0f - s * (1.0f - f));
    switch ((int)k % 6) {
    case 0: return (float3)(v, t, p);
    case 1: return (float3)(q, v, p);
    case 2: return (float3)(p, v, t);
    case 3: return (float3)(p, q, v);
    case 4: return (float3)(t, p, v);
    default: return (float3)(v, p, q);
    }
}

/* the lower guard rail: negatives offset away with the luminance (coefficients lum) kept */
inline float3 clfx_agx_guard_low(float3 c, float3 lum)
{
    float mn = fmin(c.x, fmin(c.y, c.z));
    if (mn >= 0.0f) return c;
    float mx = fmax(c.x, fmax(c.y, c.z));
    float3 inv = mx - c;
    float y_comp = fmax(inv.x, fmax(inv.y, inv.z)) - dot(inv, lum) + dot(c, lum);
    float3 o = c - mn;
    float mo = fmax(o.x, fmax(o.y, o.z));
    float3 inv2 = mo - o;
    float y_new = fmax(inv2.x, fmax(inv2.y, inv2.z)) - dot(inv2, lum) + dot(o, lum);
    return y_new > y_comp ? o * (y_comp / y_new) : o;
}

inline float clfx_lut1d(__global const float* lut, int n, float x)
{
    float u = clamp(x, 0.0f, 1.0f) * (float)(n - 1);
    int i = min((int)u, n - 2);
    return mix(lut[i], lut[i + 1], u - (float)i);
}

inline float3 clfx_tm_agx(float3 c, int look, __global const float* look_lut, int look_n)
{
    float3 v = clfx_mat3((float3)(0.6274038959f, 0.3292830384f, 0.0433130657f),
                         (float3)(0.0690972894f, 0.9195403951f, 0.0113623156f),
                         (float3)(0.0163914389f, 0.0880133079f, 0.8955952532f), c);
    v = clfx_mat3((float3)(0.856627153315983f, 0.0951212405381588f, 0.0482516061458583f),
                  (float3)(0.137318972929847f, 0.761241990602591f, 0.101439036467562f),
                  (float3)(0.11189821299995f, 0.0767994186031903f, 0.811302368396859f), v);
    if (look == CLFX_AGX_LOOK_PUNCHY && look_n >= 2) {
        const float lo = -12.47393f, range = 12.5260688117f + 12.47393f;
        float3 e = (log2(fmax(v, (float3)(1e-30f))) - lo) / range;
        e = (float3)(clfx_lut1d(look_lut, look_n, e.x), clfx_lut1d(look_lut, look_n, e.y),
                     clfx_lut1d(look_lut, look_n, e.z));
        v = exp2(e * range + lo);
    }
    float pre_hue = clfx_hsv_hue(v);
    float3 x = (log2(fmax(v, (float3)(1e-30f)) / 0.18f) + 10.0f) / 16.5f;
    float3 y = (float3)(clfx_agx_sigmoid(x.x), clfx_agx_sigmoid(x.y), clfx_agx_sigmoid(x.z));
    float3 lin = clfx_powp3(fmax(y, 0.0f), (float3)(2.4f));
    float post_hue = clfx_hsv_hue(lin);
    lin = clfx_hsv_with_hue(lin, pre_hue + 0.4f * (post_hue - pre_hue));
    if (look == CLFX_AGX_LOOK_GOLDEN) {
        /* on the formed image in its 2.4-encoded domain (after the hue step: a near-grey input has no
         * meaningful hue of its own to return to) */
        y = clfx_powp3(fmax(lin, 0.0f), (float3)(1.0f / 2.4f));
        float luma = clfx_luma(y);
        y = clfx_powp3(fmax(y * (float3)(1.0f, 0.9f, 0.5f), 0.0f), (float3)(0.8f));
        y = luma + 0.8f * (y - luma);
        lin = clfx_powp3(fmax(y, 0.0f), (float3)(2.4f));
    }
    lin = clfx_mat3((float3)(1.1271005818144366f, -0.11060664309660322f, -0.01649393871783457f),
                    (float3)(-0.14132976349843826f, 1.1578237022162718f, -0.016493938717834253f),
                    (float3)(-0.14132976349843823f, -0.1106066430966029f, 1.2519364065950402f), lin);
    lin = clfx_mat3((float3)(1.6604910022505237f, -0.5876411388608229f, -0.07284986333093674f),
                    (float3)(-0.12455047460322743f, 1.132899897131744f, -0.008349422641806652f),
                    (float3)(-0.01815076339335407f, -0.10057889802510506f, 1.118729661428517f), lin);
    lin = clfx_agx_guard_low(lin, (float3)(0.2126f, 0.7152f, 0.0722f));
    return clamp(lin, 0.0f, 1.0f);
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

inline float3 clfx_tonemap(float3 c, int algo, float white, int agx_look, __global const float* look_lut, int look_n)
{
    c = fmax(c, 0.0f);
    switch (algo) {
    case CLFX_TM_REINHARD: return clfx_tm_reinhard(c);
    case CLFX_TM_REINHARD_EXTENDED: return clfx_tm_reinhard_extended(c, white);
    case CLFX_TM_ACES: return clfx_tm_aces(c);
    case CLFX_TM_ACES_FITTED: return clfx_tm_aces_fitted(c);
    case CLFX_TM_UNCHARTED2: return clfx_tm_uncharted2(c);
    case CLFX_TM_AGX: return clfx_tm_agx(c, agx_look, look_lut, look_n);
    case CLFX_TM_NEUTRAL: return clfx_tm_neutral(c);
    default: return clamp(c, 0.0f, 1.0f);
    }
}

/* A colour transform baked by clfx.color (LutBake): out = lut3d(lut1d(shaper(M c + offset))), from OpenColorIO.
 * p: matrix (9 floats, row-major), offset (3), lo, hi, 2^lo, 1 / (hi - lo). shaper 0: clamp to [0, 1]; shaper 1 (log2):
 * (log2(max(x, 0) + 2^lo) - lo) / (hi - lo), clamped. lut1d: n x 3 floats, one table per channel over [0, 1],
 * linear interpolation (n = 0: none). lut3d: n^3 x 3 floats indexed [b][g][r] (red fastest, as in .cube),
 * tetrahedral interpolation (n = 0: none). */
inline float3 clfx_lut_shape(float3 c, __global const float* p, int shaper)
{
    float3 x = (float3)(p[0] * c.x + p[1] * c.y + p[2] * c.z + p[9],
                        p[3] * c.x + p[4] * c.y + p[5] * c.z + p[10],
                        p[6] * c.x + p[7] * c.y + p[8] * c.z + p[11]);
    if (shaper == 1) x = (log2(fmax(x, 0.0f) + p[14]) - p[12]) * p[15];  /* p[14] = 2^lo, p[15] = 1 / (hi - lo) */
    return clamp(x, 0.0f, 1.0f);
}

inline float clfx_lut1d_channel(__global const float* t, int n, float s, int ch)
{
    float u = s * (float)(n - 1);
    int i = clamp((int)floor(u), 0, n - 2);
    return mix(t[3 * i + ch], t[3 * (i + 1) + ch], u - (float)i);
}

inline float3 clfx_lut3d_at(__global const float* t, int n, int r, int g, int b)
{
    return vload3((b * n + g) * n + r, t);
}

/* Tetrahedral interpolation: of the six tetrahedra of the cell, the one holding s is the order of its fractions;
 * with a the largest axis and b the middle one, out = (1 - f_a) c000 + (f_a - f_b) c(a) + (f_b - f_c) c(a + b) +
 * f_c c111. Branch-free (the axes are chosen with selects), so SIMD lanes do not run all six cases; ties
 * go as in the usual nested comparisons (x > y, then y > z or x > z; else z >= y, then x > z). */
inline float3 clfx_tetrahedral(__global const float* t, int n, float3 s)
{
    float3 u = s * (float)(n - 1);
    int r = clamp((int)floor(u.x), 0, n - 2), g = clamp((int)floor(u.y), 0, n - 2), b = clamp((int)floor(u.z), 0, n - 2);
    float x = u.x - (float)r, y = u.y - (float)g, z = u.z - (float)b;
    int c1 = x > y, c2 = y > z, c3 = x > z, c4 = z >= y;
    int ia = c1 ? ((c2 || c3) ? 0 : 2) : (c4 ? 2 : 1);
    int ib = c1 ? (c2 ? 1 : (c3 ? 2 : 0)) : (c4 ? 1 : (c3 ? 0 : 2));
    int ic = 3 - ia - ib;
    float fa = ia == 0 ? x : (ia == 1 ? y : z);
    float fb = ib == 0 ? x : (ib == 1 ? y : z);
    float fc = ic == 0 ? x : (ic == 1 ? y : z);
    int r1 = r + (ia == 0), g1 = g + (ia == 1), b1 = b + (ia == 2);
    int r2 = r1 + (ib == 0), g2 = g1 + (ib == 1), b2 = b1 + (ib == 2);
    return (1.0f - fa) * clfx_lut3d_at(t, n, r, g, b) + (fa - fb) * clfx_lut3d_at(t, n, r1, g1, b1) +
           (fb - fc) * clfx_lut3d_at(t, n, r2, g2, b2) + fc * clfx_lut3d_at(t, n, r + 1, g + 1, b + 1);
}

inline float3 clfx_lut_apply(float3 c, __global const float* p, int shaper, __global const float* lut1d, int n1,
                             __global const float* lut3d, int n3)
{
    float3 s = clfx_lut_shape(c, p, shaper);
    if (n1 > 1)
        s = (float3)(clfx_lut1d_channel(lut1d, n1, s.x, 0), clfx_lut1d_channel(lut1d, n1, s.y, 1),
                     clfx_lut1d_channel(lut1d, n1, s.z, 2));
    if (n3 > 1) s = clfx_tetrahedral(lut3d, n3, clamp(s, 0.0f, 1.0f));
    return s;
}

/* sRGB piecewise OETF (IEC 61966-2-1) for display-linear values in [0, 1]. */
inline float3 clfx_srgb_encode(float3 v)
{
    float3 lo = 12.92f * v;
    float3 hi = 1.055f * clfx_powp3(fmax(v, 0.0f), (float3)(1.0f / 2.4f)) - 0.055f;
    return select(hi, lo, islessequal(v, (float3)(0.0031308f)));
}

#endif
