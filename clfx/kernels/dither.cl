/* dither.cl - DitherPass: the 8-bit output dither, as the last pass when display-image passes (effects,
 * outline) run after PostProcess (which then does not dither), so the noise is added after everything else.
 *
 * Kernels: dither_apply (one work-item per pixel): rgb = clfx_dither(rgb) (clfx_image.h), alpha kept.
 */
#include "clfx_image.h"

/* img -> out */
__kernel void dither_apply(__global const uchar* restrict img, __global uchar* restrict out, int w, int h,
                           float levels, uint frame, uint seed)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int i = y * w + x;
    float4 c = clfx_load(img, i, IMG_CH, IMG_HALF);
    clfx_store(out, i, (float4)(clfx_dither(c.xyz, x, y, frame, seed, levels), c.w), OUT_CH, OUT_HALF);
}
