/* colorspace.cl - ColorSpacePass: an input image from its colour space into the working space.
 *
 * Kernels: color_matrix. out.rgb = M in.rgb (M row-major, 9 floats, from OpenColorIO), alpha kept. Associated
 * (premultiplied) colour converts as it is: a matrix commutes with the alpha scale.
 * Storage SRC_CH/SRC_HALF -> DST_CH/DST_HALF, same size.
 */
#include "clfx_image.h"

/* input -> output */
__kernel void color_matrix(__global const uchar* restrict src, __global uchar* restrict dst, int width, int height,
                           __constant float* m)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= width || y >= height) return;
    int i = y * width + x;
    float4 c = clfx_load(src, i, SRC_CH, SRC_HALF);
    float3 o = (float3)(m[0] * c.x + m[1] * c.y + m[2] * c.z,
                        m[3] * c.x + m[4] * c.y + m[5] * c.z,
                        m[6] * c.x + m[7] * c.y + m[8] * c.z);
    clfx_store(dst, i, (float4)(o, c.w), DST_CH, DST_HALF);
}
