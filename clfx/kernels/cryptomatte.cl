/* cryptomatte.cl - CryptomattePass: the matte of selected Cryptomatte ids (specification 1.2.0).
 *
 * Kernels: cryptomatte_matte. Input: the layer's rank channels stacked as planes of (id, coverage, id,
 * coverage) float4 (plane r at rows r*height .. r*height + height - 1), float32 storage: an id is a float whose
 * bits are a name's hash, so ids are compared as bits (as_uint), never as numbers. ids: the selected ids' bits
 * (n_ids >= 1). Output: DST_CH/DST_HALF, matte = clamp(sum of the coverage of every pair whose id is selected,
 * 0, 1) in every channel written.
 */
#include "clfx_image.h"

/* ranks + selected ids -> matte */
__kernel void cryptomatte_matte(__global const float4* restrict ranks, __global const uint* restrict ids, int n_ids,
                                int n_ranks, __global uchar* restrict dst, int width, int height)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= width || y >= height) return;
    float sum = 0.0f;
    for (int r = 0; r < n_ranks; ++r) {
        float4 v = ranks[((size_t)r * height + y) * width + x];
        uint a = as_uint(v.x), b = as_uint(v.z);
        for (int k = 0; k < n_ids; ++k) {
            uint id = ids[k];
            if (a == id) sum += v.y;
            if (b == id) sum += v.w;
        }
    }
    float m = clamp(sum, 0.0f, 1.0f);
    clfx_store(dst, y * width + x, (float4)(m, m, m, m), DST_CH, DST_HALF);
}
