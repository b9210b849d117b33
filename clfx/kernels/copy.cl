/* copy.cl - the benchmark baseline: a float4 buffer copy (the memory-bandwidth reference of docs/benchmarks.md).
 *
 * Kernels: copy_float4 (n float4 elements, src -> dst).
 */
__kernel void copy_float4(__global const float4* restrict src, __global float4* restrict dst, int n)
{
    int i = get_global_id(0);
    if (i < n) dst[i] = src[i];
}
