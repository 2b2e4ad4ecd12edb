/* Grid binning (§4): every point's cell key (grid.cl, grid_key). The
 * host sorts the points by (key, index), which is deterministic, and lists the
 * occupied cells with their start and count and a hash of their keys
 * (host/device/bins.c): memory follows the points, not the bounding box. */
#ifndef CLS_EMBEDDED
#include "cls_shared.h"
#include "grid.cl"
#endif

__kernel void bin_cell_keys(__global const float4 *pos, const int n, const cls_grid g,
                            __global uint2 *key)
{
    int i = get_global_id(0);
    if (i >= n)
        return;
    ulong k = grid_key(grid_cell3(g, pos[i].xyz));
    key[i] = (uint2)((uint)k, (uint)(k >> 32));
}

/* Reorders float4 point data into cell order: dst[k] = src[order[k]]. */
__kernel void permute4(__global const float4 *src, __global const uint *order, const int n,
                       __global float4 *dst)
{
    int k = get_global_id(0);
    if (k < n)
        dst[k] = src[order[k]];
}
