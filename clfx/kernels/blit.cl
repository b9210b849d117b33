/* blit.cl - BlitPass: copy, bilinear resample and format change of one image.
 *
 * Kernels: blit_copy (same size; exact for equal formats), blit_resample (bilinear, pixel-centre mapping
 * src = (dst + 0.5) * s / d, edge-clamped). Source/destination storage: SRC_CH/SRC_HALF, DST_CH/DST_HALF.
 * Channel conversion follows clfx_image.h: 1 -> (v, v, v, 1), 2 -> (x, y, 0, 1); fewer channels keep the
 * first ones.
 */
#include "clfx_image.h"

/* input -> output (same size) */
__kernel void blit_copy(__global const uchar* restrict src, __global uchar* restrict dst, int width, int height)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= width || y >= height) return;
    int i = y * width + x;
    clfx_store(dst, i, clfx_load(src, i, SRC_CH, SRC_HALF), DST_CH, DST_HALF);
}

/* input (sw x sh) -> output (dw x dh), bilinear */
__kernel void blit_resample(__global const uchar* restrict src, int sw, int sh,
                            __global uchar* restrict dst, int dw, int dh)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= dw || y >= dh) return;
    clfx_store(dst, y * dw + x, clfx_resample(src, sw, sh, x, y, dw, dh, SRC_CH, SRC_HALF), DST_CH, DST_HALF);
}
