/* grayscale.cl - ComputeGrayscalePass: Rec.709 luminance into R, G and B; alpha kept.
 *
 * Kernels: grayscale_luma. Storage SRC_CH/SRC_HALF -> DST_CH/DST_HALF, same size.
 */
#include "clfx_image.h"
#include "clfx_color.h"

/* input -> output */
__kernel void grayscale_luma(__global const uchar* restrict src, __global uchar* restrict dst, int width, int height)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= width || y >= height) return;
    int i = y * width + x;
    float4 c = clfx_load(src, i, SRC_CH, SRC_HALF);
    float l = clfx_luma(c.xyz);
    clfx_store(dst, i, (float4)(l, l, l, c.w), DST_CH, DST_HALF);
}
