/* dof.cl - DepthOfFieldPass: signed circle of confusion, then a scatter-as-gather bokeh blur.
 *
 * Kernels:
 *   dof_coc     depth -> coc (1 ch float32, signed radius in px, negative = nearer than focus).
 *     mode 0 (depth):    coc = sign(z - f) * clamp((|z - f| - range/2) / range, 0, 1) * max_r
 *     mode 1 (physical): thin lens, diameter on the sensor A F |z - f| / (z (f - F)) with A = F / N, in
 *                        pixels (/ sensor_h * height); coc = sign(z - f) * min(diameter / 2, max_r).
 *                        F, sensor_h and z in the same units (the host converts mm to scene metres).
 *     mode 2 (tilt-shift): screen coords u, v in [-1, 1] (v = -1 at the top), distance to the band
 *                        d = |-sin(a) u + cos(a) v - centre|; coc = clamp((d - 0.15) / 0.5, 0, 1) * amount * max_r
 *                        (positive: everything is treated as one far layer).
 *     Sky (depth not finite, <= 0, >= background) is infinitely far: mode 0 gives +max_r, mode 1 the limit.
 *   dof_gather  scene_color, coc -> scene_color (new version); alpha is passed through.
 *     1. Disc radius R = |coc_c|, raised to |coc_t| for every probe tap t of a max_r disc that is in front
 *        of the centre (coc_t < coc_c) and whose |coc_t| reaches it: blurred foreground spreads over.
 *     2. n golden-angle taps (the host's unit disc: angle i * 2.39996323, radius sqrt((i + 0.5) / n);
 *        rotated by rot and scaled by R) at the nearest pixel,
 *        rot = 2 pi u01(hash(x, y, seed)) per pixel (the probe taps too), which turns the spiral's pattern
 *        into fine noise.
 *        A tap counts with coverage clamp(e - dist + 0.5, 0, 1), where e = |coc_t| for taps in front of
 *        the centre and min(|coc_t|, |coc_c|) for taps behind it (so a sharp foreground never takes in
 *        blurred background, and background never takes in sharp foreground: no halos either way);
 *        weight x (1 + bokeh_intensity * max(luma - bokeh_threshold, 0)). The centre counts with coverage 1.
 *     R < 0.5 px leaves the pixel exactly unchanged.
 *     visualize 1: CoC as colour (far red, near blue, in focus black); 2: tilt-shift band (blur fraction
 *     as a red tint over the image).
 */
#include "clfx_image.h"
#include "clfx_color.h"
#include "clfx_view.h"

/* depth -> coc */
__kernel void dof_coc(__global const float* restrict depth, int w, int h, __global float* restrict coc,
                      int mode, float focus, float range, float max_r, float aperture_focal, float focal,
                      float px_per_unit, float tilt_angle, float tilt_center, float tilt_amount, float background)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int i = y * w + x;
    float c;
    if (mode == 2) {
        float u = ((float)x + 0.5f) / (float)w * 2.0f - 1.0f;
        float v = ((float)y + 0.5f) / (float)h * 2.0f - 1.0f;
        float d = fabs(-sin(tilt_angle) * u + cos(tilt_angle) * v - tilt_center);
        c = clamp((d - 0.15f) / 0.5f, 0.0f, 1.0f) * tilt_amount * max_r;
    } else {
        float z = depth[i];
        int sky = clfx_is_sky(z, background);
        if (mode == 0) {
            c = sky ? max_r : sign(z - focus) * clamp((fabs(z - focus) - 0.5f * range) / range, 0.0f, 1.0f) * max_r;
        } else {
            /* diameter on the sensor, in px; the sky is the z -> infinity limit A F / (f - F) */
            float dia = sky ? aperture_focal / (focus - focal)
                            : aperture_focal * fabs(z - focus) / (z * (focus - focal));
            c = (sky ? 1.0f : sign(z - focus)) * fmin(0.5f * dia * px_per_unit, max_r);
        }
    }
    coc[i] = c;
}

inline float dof_bokeh_weight(float3 c, float threshold, float intensity)
{
    return 1.0f + intensity * fmax(clfx_luma(c) - threshold, 0.0f);
}

/* scene_color, coc -> scene_color */
__kernel void dof_gather(__global const uchar* restrict scene, __global const float* restrict coc, int w, int h,
                         __global uchar* restrict out, __constant float2* disc, int n_taps, float max_r,
                         float bokeh_threshold,
                         float bokeh_intensity, int visualize, uint seed)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int i = y * w + x;
    float4 centre = clfx_load(scene, i, SCENE_CH, SCENE_HALF);
    float cc = coc[i];
    if (visualize == 1) {
        float t = clamp(fabs(cc) / fmax(max_r, 1e-6f), 0.0f, 1.0f);
        clfx_store(out, i, (float4)(cc > 0.0f ? t : 0.0f, 0.0f, cc < 0.0f ? t : 0.0f, centre.w), OUT_CH, OUT_HALF);
        return;
    }
    if (visualize == 2) {
        float t = clamp(fabs(cc) / fmax(max_r, 1e-6f), 0.0f, 1.0f);
        float3 c = centre.xyz * (1.0f - 0.6f * t) + (float3)(0.6f * t, 0.0f, 0.0f);
        clfx_store(out, i, (float4)(c, centre.w), OUT_CH, OUT_HALF);
        return;
    }
    float radius = fabs(cc);
    float rot = 6.2831853f * clfx_u01(clfx_hash4((uint)x, (uint)y, 0u, seed));
    float cr = cos(rot), sr = sin(rot);
    for (int k = 0; k < n_taps; ++k) {
        float2 u = disc[k];  /* unit-disc tap k, |u| = sqrt((k + 0.5) / n) */
        float r = max_r * length(u);
        float2 o = max_r * (float2)(u.x * cr - u.y * sr, u.x * sr + u.y * cr);
        int qx = clamp((int)floor((float)x + 0.5f + o.x), 0, w - 1);
        int qy = clamp((int)floor((float)y + 0.5f + o.y), 0, h - 1);
        float ct = coc[qy * w + qx];
        if (ct < cc && fabs(ct) >= r) radius = fmax(radius, fabs(ct));
    }
    if (radius < 0.5f) {
        clfx_store(out, i, centre, OUT_CH, OUT_HALF);
        return;
    }
    float wc = dof_bokeh_weight(centre.xyz, bokeh_threshold, bokeh_intensity);
    float3 acc = centre.xyz * wc;
    float wsum = wc;
    for (int k = 0; k < n_taps; ++k) {
        float2 u = disc[k];
        float r = radius * length(u);
        float2 o = radius * (float2)(u.x * cr - u.y * sr, u.x * sr + u.y * cr);
        int qx = clamp((int)floor((float)x + 0.5f + o.x), 0, w - 1);
        int qy = clamp((int)floor((float)y + 0.5f + o.y), 0, h - 1);
        float ct = coc[qy * w + qx];
        float e = ct < cc ? fabs(ct) : fmin(fabs(ct), fabs(cc));
        float cover = clamp(e - r + 0.5f, 0.0f, 1.0f);
        if (cover <= 0.0f) continue;
        float3 c = clfx_load(scene, qy * w + qx, SCENE_CH, SCENE_HALF).xyz;
        float wt = cover * dof_bokeh_weight(c, bokeh_threshold, bokeh_intensity);
        acc += c * wt;
        wsum += wt;
    }
    clfx_store(out, i, (float4)(acc / wsum, centre.w), OUT_CH, OUT_HALF);
}
