/* histogram.cl - LuminanceHistogramPass: the luminance histogram of a frame, for shot analysis (clfx/shot.py).
 *
 * histogram_clear: counts[bins] = 0 (the counts live in a float32 resource and are uint bits).
 * luma_histogram: colour (SRC_CH/SRC_HALF; alpha ignored) -> counts[bins] (uint, added to). A pixel's bin is
 * floor((log2 L - lo) / (hi - lo) * bins), clamped to [0, bins - 1], with L its Rec.709 luma; a luma that is
 * not finite or not above 0 counts in bin 0. Each work-group counts into local memory (atomic_inc) and adds
 * its counts to the global ones (atomic_add): integers, so the result does not depend on the order the
 * work-items run in.
 */
#include "clfx_image.h"
#include "clfx_color.h"

#define HIST_MAX_BINS 256

__kernel void histogram_clear(__global uint* restrict counts, int bins)
{
    int b = get_global_id(0);
    if (b < bins) counts[b] = 0u;
}

__kernel void luma_histogram(__global const uchar* restrict colour, int w, int h, __global uint* restrict counts,
                             int bins, float lo, float hi)
{
    __local uint local_counts[HIST_MAX_BINS];
    int lid = get_local_id(1) * get_local_size(0) + get_local_id(0);
    int lsz = get_local_size(0) * get_local_size(1);
    for (int b = lid; b < bins; b += lsz) local_counts[b] = 0u;
    barrier(CLK_LOCAL_MEM_FENCE);
    int x = get_global_id(0), y = get_global_id(1);
    if (x < w && y < h) {
        float l = clfx_luma(clfx_load(colour, y * w + x, SRC_CH, SRC_HALF).xyz);
        int b = 0;
        if (isfinite(l) && l > 0.0f) b = clamp((int)floor((log2(l) - lo) * ((float)bins / (hi - lo))), 0, bins - 1);
        atomic_inc(&local_counts[b]);
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    for (int b = lid; b < bins; b += lsz)
        if (local_counts[b]) atomic_add(&counts[b], local_counts[b]);
}
