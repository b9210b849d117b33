/* lens.cl - LensDistortionPass: a lens model applied to (distort) or taken out of (undistort) the frame.
 *
 * Kernels: lens_distortion, lens_stmap_apply, lens_stmap_write (one work-item per output pixel). Input src
 * (SRC_CH/SRC_HALF), output dst (DST_CH/DST_HALF), both w x h. Pixel centres at +0.5, y down. A position p in
 * pixels is normalised to q = (p - c) / R on the display window win = (ox, oy, dw, dh) (the whole frame, or an
 * overscan's display window inside its data window): c = (ox + dw / 2, oy + dh / 2) its centre and
 * R = sqrt(dw^2 + dh^2) / 2 its half-diagonal (3DE's convention: 1 at the corners). The model D maps an
 * undistorted q to the distorted one (Brown-Conrady; the "classic" model is its radial part, k1 = distortion, k2 = quartic, k3 = p1 = p2 = 0):
 *   r^2 = x^2 + y^2, s = 1 + k1 r^2 + k2 r^4 + k3 r^6,
 *   D(x, y) = (x s + 2 p1 x y + p2 (r^2 + 2 x^2), y s + p1 (r^2 + 2 y^2) + 2 p2 x y).
 * UNDISTORT = 1 (a plate made straight): out(q) = src(D(q)). UNDISTORT = 0 (distort: CG given the plate's lens):
 * out(q) = src(D^-1(q)), D^-1 by 8 Newton steps from u = q with D's exact 2x2 Jacobian (a step that would
 * leave |u| < 4 is halved until it does not, so a model that folds over stays finite).
 * Dispersion: channel k (R, G, B = 0, 1, 2) samples at c + (D-mapped p - c) (1 + dispersion (1 - k)), so R
 * spreads outward and B inward by dispersion of the radius; alpha follows G. A source position outside the
 * frame gives 0 (the model needs that much overscan: docs/effects.md).
 * FILTER = 0: bilinear; FILTER = 1: bicubic (Catmull-Rom, a = -1/2, on 4x4 taps clamped to the edge).
 *
 * ST maps, Nuke's convention: a map pixel holds (R, G) = (x / w, 1 - y / h) of the source position (x, y) that
 * output pixel reads (G measured from the bottom; the identity map holds the output pixel's own centre).
 * lens_stmap_apply reads the frame through a map (float2 per pixel, the map's size the frame's), dispersion as
 * above about the frame's centre; lens_stmap_write writes the model's map for the direction UNDISTORT says, so
 * that applying it equals lens_distortion without dispersion.
 */
#include "clfx_image.h"

inline float2 lens_model(float2 q, float k1, float k2, float k3, float p1, float p2)
{
    float r2 = q.x * q.x + q.y * q.y;
    float s = 1.0f + r2 * (k1 + r2 * (k2 + r2 * k3));
    return (float2)(q.x * s + 2.0f * p1 * q.x * q.y + p2 * (r2 + 2.0f * q.x * q.x),
                    q.y * s + p1 * (r2 + 2.0f * q.y * q.y) + 2.0f * p2 * q.x * q.y);
}

/* D^-1(q): Newton on D(u) - q with the Jacobian of lens_model */
inline float2 lens_inverse(float2 q, float k1, float k2, float k3, float p1, float p2)
{
    float2 u = q;
    for (int it = 0; it < 8; ++it) {
        float x = u.x, y = u.y, r2 = x * x + y * y;
        float s = 1.0f + r2 * (k1 + r2 * (k2 + r2 * k3));
        float ds = k1 + r2 * (2.0f * k2 + 3.0f * k3 * r2);  /* d s / d r2 */
        float2 f = lens_model(u, k1, k2, k3, p1, p2) - q;
        float jxx = s + 2.0f * x * x * ds + 2.0f * p1 * y + 6.0f * p2 * x;
        float jxy = 2.0f * x * y * ds + 2.0f * p1 * x + 2.0f * p2 * y;
        float jyx = 2.0f * x * y * ds + 2.0f * p1 * x + 2.0f * p2 * y;
        float jyy = s + 2.0f * y * y * ds + 6.0f * p1 * y + 2.0f * p2 * x;
        float det = jxx * jyy - jxy * jyx;
        if (fabs(det) < 1e-12f) break;
        float2 step = (float2)((jyy * f.x - jxy * f.y) / det, (jxx * f.y - jyx * f.x) / det);
        for (int h = 0; h < 8 && length(u - step) >= 4.0f; ++h) step *= 0.5f;
        u -= step;
    }
    return u;
}

inline float lens_cubic_weight(float t)
{
    t = fabs(t);
    if (t < 1.0f) return (1.5f * t - 2.5f) * t * t + 1.0f;
    if (t < 2.0f) return ((-0.5f * t + 2.5f) * t - 4.0f) * t + 2.0f;
    return 0.0f;
}

/* one channel-set tap at continuous position pos: 0 outside the frame */
inline float4 lens_tap(__global const uchar* src, int w, int h, float2 pos)
{
    if (!(pos.x >= 0.0f && pos.y >= 0.0f && pos.x <= (float)w && pos.y <= (float)h)) return (float4)(0.0f);
#if FILTER == 1
    float x = pos.x - 0.5f, y = pos.y - 0.5f;
    float bx = floor(x), by = floor(y), fx = x - bx, fy = y - by;
    float4 acc = (float4)(0.0f);
    for (int j = -1; j <= 2; ++j) {
        float wy = lens_cubic_weight((float)j - fy);
        int ty = clamp((int)by + j, 0, h - 1);
        for (int i = -1; i <= 2; ++i) {
            int tx = clamp((int)bx + i, 0, w - 1);
            acc += wy * lens_cubic_weight((float)i - fx) * clfx_load(src, ty * w + tx, SRC_CH, SRC_HALF);
        }
    }
    return acc;
#else
    return clfx_bilinear(src, w, h, pos, SRC_CH, SRC_HALF);
#endif
}

/* src at the model's source position mp (pixels) with dispersion about the centre c */
inline float4 lens_resample(__global const uchar* src, int w, int h, float2 c, float2 mp, float dispersion)
{
    float4 g = lens_tap(src, w, h, mp);
    if (dispersion == 0.0f) return g;
    float2 off = mp - c;
    return (float4)(lens_tap(src, w, h, c + off * (1.0f + dispersion)).x, g.y,
                    lens_tap(src, w, h, c + off * (1.0f - dispersion)).z, g.w);
}

/* the display window's centre in the frame: (ox + dw / 2, oy + dh / 2) */
inline float2 lens_centre(int4 win)
{
    return (float2)((float)win.x + 0.5f * (float)win.z, (float)win.y + 0.5f * (float)win.w);
}

/* the model's source position (pixels of the frame) for output pixel (x, y), normalised on the display window
 * win = (ox, oy, dw, dh) */
inline float2 lens_source(int x, int y, int4 win, float k1, float k2, float k3, float p1, float p2)
{
    float2 c = lens_centre(win);
    float radius = 0.5f * sqrt((float)win.z * (float)win.z + (float)win.w * (float)win.w);
    float2 q = ((float2)((float)x + 0.5f, (float)y + 0.5f) - c) / radius;
#if UNDISTORT
    float2 m = lens_model(q, k1, k2, k3, p1, p2);
#else
    float2 m = lens_inverse(q, k1, k2, k3, p1, p2);
#endif
    return c + m * radius;
}

/* src -> dst (the frame, w x h) through the lens model on the display window win */
__kernel void lens_distortion(__global const uchar* restrict src, __global uchar* restrict dst, int w, int h,
                              int4 win, float k1, float k2, float k3, float p1, float p2, float dispersion)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float4 out = lens_resample(src, w, h, lens_centre(win), lens_source(x, y, win, k1, k2, k3, p1, p2), dispersion);
    clfx_store(dst, y * w + x, out, DST_CH, DST_HALF);
}

/* src -> dst through an ST map of the display window win (st: dw x dh float2, Nuke's convention, positions in
 * the display window); the frame's pixels outside win (an overscan's margins) keep their colour */
__kernel void lens_stmap_apply(__global const uchar* restrict src, __global const float* restrict st,
                               __global uchar* restrict dst, int w, int h, int4 win, float dispersion)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int i = y * w + x, mx = x - win.x, my = y - win.y;
    if (mx < 0 || my < 0 || mx >= win.z || my >= win.w) {
        clfx_store(dst, i, clfx_load(src, i, SRC_CH, SRC_HALF), DST_CH, DST_HALF);
        return;
    }
    int m = my * win.z + mx;
    float2 mp = (float2)((float)win.x + st[2 * m] * (float)win.z, (float)win.y + (1.0f - st[2 * m + 1]) * (float)win.w);
    clfx_store(dst, i, lens_resample(src, w, h, lens_centre(win), mp, dispersion), DST_CH, DST_HALF);
}

/* the model's ST map of a w x h frame: (x / w, 1 - y / h, 0, 1) of each output pixel's source position */
__kernel void lens_stmap_write(__global uchar* restrict dst, int w, int h, float k1, float k2, float k3, float p1,
                               float p2)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    float2 mp = lens_source(x, y, (int4)(0, 0, w, h), k1, k2, k3, p1, p2);
    clfx_store(dst, y * w + x, (float4)(mp.x / (float)w, 1.0f - mp.y / (float)h, 0.0f, 1.0f), DST_CH, DST_HALF);
}
