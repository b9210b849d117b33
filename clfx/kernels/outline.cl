/* outline.cl - OutlinePass: an outline around the selection, alpha-blended over an image.
 *
 * Kernels: outline_draw (one work-item per pixel).
 * Inputs: img (IMG_CH/IMG_HALF), the selection: a mask (MASK_CH/MASK_HALF, selected where > 0.5), or with
 * FROM_IDS an object-id image (float ids) and a list of n_ids selected ids.
 * A pixel is on the outline when it is not selected and a selected pixel lies within `width` px
 * (Euclidean, a disc dilation). There: rgb = mix(rgb, colour.rgb, colour.a), alpha = max(alpha, colour.a).
 */
#include "clfx_image.h"

#ifndef FROM_IDS
#define FROM_IDS 0
#endif

inline int outline_selected(__global const uchar* sel, int i, __global const float* ids, int n_ids)
{
#if FROM_IDS
    float v = clfx_load(sel, i, MASK_CH, MASK_HALF).x;
    for (int k = 0; k < n_ids; ++k)
        if (v == ids[k]) return 1;
    return 0;
#else
    return clfx_load(sel, i, MASK_CH, MASK_HALF).x > 0.5f;
#endif
}

/* img, selection -> out */
__kernel void outline_draw(__global const uchar* restrict img, __global const uchar* restrict sel,
                           __global const float* restrict ids, int n_ids, int w, int h, __global uchar* restrict out,
                           int width, float4 colour)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int i = y * w + x;
    float4 c = clfx_load(img, i, IMG_CH, IMG_HALF);
    if (width > 0 && !outline_selected(sel, i, ids, n_ids)) {
        int hit = 0;
        float r2 = (float)(width * width) + 1e-3f;
        for (int dy = -width; dy <= width && !hit; ++dy) {
            int qy = y + dy;
            if (qy < 0 || qy >= h) continue;
            for (int dx = -width; dx <= width; ++dx) {
                int qx = x + dx;
                if (qx < 0 || qx >= w || (float)(dx * dx + dy * dy) > r2) continue;
                if (outline_selected(sel, qy * w + qx, ids, n_ids)) { hit = 1; break; }
            }
        }
        if (hit) c = (float4)(mix(c.xyz, colour.xyz, colour.w), fmax(c.w, colour.w));
    }
    clfx_store(out, i, c, OUT_CH, OUT_HALF);
}
