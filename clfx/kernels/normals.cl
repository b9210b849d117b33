/* normals.cl - NormalsFromDepthPass: view-space normals reconstructed from depth alone.
 *
 * Kernels: normals_from_depth (one work-item per pixel).
 * Input: depth (float32, linear view depth). Output: normals (4 ch, view space, w = 0; sky -> 0).
 * Per axis, the neighbour (left/right, up/down) whose depth is closer to the centre's gives the tangent,
 * so a pixel on the near side of a silhouette uses its own surface (Turanszki-style 3-tap selection);
 * n = normalize(cross(dP/dx, dP/dy)) turned towards the camera. Without a valid neighbour on an axis the
 * normal faces the camera. Quality: exact (to float precision) on planes; curved surfaces get the
 * one-pixel finite-difference normal; one-pixel-thin features and pixels between two depth edges get a
 * wrong normal. Real normals from the renderer are always better.
 */
#include "clfx_view.h"

inline int nfd_tangent(__global const float* depth, int x, int y, int ox, int oy, int w, int h, float d,
                       float4 cam, float background, float3 p, float3* tan)
{
    int found = 0;
    float best = INFINITY;
    for (int sgn = -1; sgn <= 1; sgn += 2) {
        int qx = x + sgn * ox, qy = y + sgn * oy;
        if (qx < 0 || qy < 0 || qx >= w || qy >= h) continue;
        float dq = depth[qy * w + qx];
        if (clfx_is_sky(dq, background)) continue;
        float diff = fabs(dq - d);
        if (diff < best) {
            best = diff;
            float3 q = clfx_view_pos((float)qx + 0.5f, (float)qy + 0.5f, dq, cam);
            *tan = sgn > 0 ? q - p : p - q;
            found = 1;
        }
    }
    return found;
}

/* depth -> normals */
__kernel void normals_from_depth(__global const float* restrict depth, int w, int h, __global uchar* restrict out,
                                 float4 cam, float background)
{
    int x = get_global_id(0), y = get_global_id(1);
    if (x >= w || y >= h) return;
    int i = y * w + x;
    float d = depth[i];
    float4 n = (float4)(0.0f);
    if (!clfx_is_sky(d, background)) {
        float3 p = clfx_view_pos((float)x + 0.5f, (float)y + 0.5f, d, cam);
        float3 tx, ty;
        float3 c = -normalize(p);
        if (nfd_tangent(depth, x, y, 1, 0, w, h, d, cam, background, p, &tx) &&
            nfd_tangent(depth, x, y, 0, 1, w, h, d, cam, background, p, &ty)) {
            float3 cr = cross(tx, ty);
            float l2 = dot(cr, cr);
            if (l2 > 0.0f) c = cr * rsqrt(l2);
            if (dot(c, p) > 0.0f) c = -c;
        }
        n = (float4)(c, 0.0f);
    }
    clfx_store(out, i, n, OUT_CH, OUT_HALF);
}
