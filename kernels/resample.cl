/* Resampling the points onto a node grid (§5, the thesis's brickmap): every
 * node gathers the points within one grid spacing with a trilinear tent weight.
 * On a lattice of the same spacing the tents sum to one, so plain weighted
 * sums reproduce the points and fall off to 0 outside the cloud.
 *
 * Every field is stored premultiplied by the density: A = (D, D Cd, D R, h),
 * B = (D Co, 0), C = (D L, 0), with Co the scattered light Ci - Cd, per unit
 * white sun (A.w, h the spacing, is where the density field's surface
 * distance goes, field.cl). What the march needs is sigma_e D times the light, and
 * interpolating the products keeps it continuous: a weighted mean would give
 * an edge node, reached by one point with a tent weight of 1e-7, that point's
 * full light, and the density interpolated separately next to it would
 * multiply it in. Points are found through a binning grid with cells of the
 * node spacing (binning.cl), so a node visits 27 cells.
 *
 * reach 2 is the march's layout with the density field (kernels/march.cl):
 * the density and the scattered light through tents of one spacing, and the
 * light's direction and ratio R through tents of two (weights / 8, so that
 * they still sum to one on a lattice), which average a node's neighbours:
 * A = (D, D2, D2 R2, h), B = (D Co, 0), C = (D2 L2, 0), the 2 marking the
 * wide tents. The forward peak of the phase function turns lattice-scale
 * noise in R and L into a pattern (tests/test_field.c); the scattered light
 * itself keeps its spacing's accuracy. A node visits 125 cells.
 *
 * Two lobes (lobes 2, cls_solve_options.lobes): co_b and lr_b are the later
 * orders' light and (L, R), the first lobe's light the rest of Ci - Cd, and
 * D = (D Co_b, D2 R_b), E = (D2 L_b, 0) beside A, B, C for the first lobe's.
 *
 * Only occupied bricks of CLS_BRICK^3 nodes are stored (cls_shared.h): the
 * bricks that hold a node within one spacing of a point. Work-item id is node
 * id % CLS_BRICK_NODES of brick id / CLS_BRICK_NODES; brick_coord lists the
 * bricks' coordinates. */
#ifndef CLS_EMBEDDED
#include "cls_shared.h"
#include "grid.cl"
#endif

__kernel void resample_grid(__global const float4 *pos, __global const float4 *ci,
                            __global const float *cd, __global const float4 *lr,
                            __global const float4 *co_b, __global const float4 *lr_b,
                            const int lobes, __global const uint *order,
                            __global const uint *cell_start, __global const uint *cell_count,
                            __global const uint4 *cell_hash, const cls_grid bins,
                            const cls_grid nodes, const int reach,
                            __global const int4 *brick_coord, __global float4 *ga,
                            __global float4 *gb, __global float4 *gc, __global float4 *gd,
                            __global float4 *ge)
{
    int id = get_global_id(0);
    if (id >= nodes.ncells * CLS_BRICK_NODES)
        return;
    int4 bc = brick_coord[id / CLS_BRICK_NODES];
    int l = id % CLS_BRICK_NODES;
    int ix = bc.x * CLS_BRICK + l % CLS_BRICK, iy = bc.y * CLS_BRICK + (l / CLS_BRICK) % CLS_BRICK,
        iz = bc.z * CLS_BRICK + l / (CLS_BRICK * CLS_BRICK);
    float3 x = (float3)(nodes.ox, nodes.oy, nodes.oz) + (float3)(ix, iy, iz) * nodes.cell;
    int3 c0 = convert_int3_rtn((x - (float3)(bins.ox, bins.oy, bins.oz)) * bins.inv_cell);
    float dsum = 0.0f, cdsum = 0.0f, rsum = 0.0f, dsum2 = 0.0f, rsum_b = 0.0f;
    float3 cosum = (float3)(0.0f), lsum = (float3)(0.0f), cosum_b = (float3)(0.0f),
           lsum_b = (float3)(0.0f);
    const int two = lobes == 2;
    const int wide = reach > 1;
    for (int dz = -reach; dz <= reach; ++dz)
    for (int dy = -reach; dy <= reach; ++dy)
    for (int dx = -reach; dx <= reach; ++dx) {
        int cell = grid_find(bins, cell_hash, c0 + (int3)(dx, dy, dz));
        if (cell < 0)
            continue;
        uint s = cell_start[cell], k = cell_count[cell];
        for (uint j = s; j < s + k; ++j) {
            uint p = order[j];
            float4 pp = pos[p];
            float3 u = fabs(pp.xyz - x) * nodes.inv_cell;
            float3 t = 1.0f - u, t2 = 1.0f - 0.5f * u;
            float4 l = lr[p];
            float4 lb = two ? lr_b[p] : (float4)(0.0f);
            float dcd = cd[p];
            if (all(t > (float3)(0.0f))) {
                float wd = t.x * t.y * t.z * pp.w; /* tent weight times density */
                float3 co = fmax(ci[p].xyz - dcd, (float3)(0.0f));
                dsum += wd;
                cdsum += wd * dcd;
                if (two) {
                    float3 cb = co_b[p].xyz;
                    cosum_b += wd * cb;
                    co = fmax(co - cb, (float3)(0.0f));
                }
                cosum += wd * co;
                if (!wide) {
                    lsum += wd * l.xyz;
                    rsum += wd * l.w;
                    lsum_b += wd * lb.xyz;
                    rsum_b += wd * lb.w;
                }
            }
            if (wide && all(t2 > (float3)(0.0f))) {
                float wd2 = t2.x * t2.y * t2.z * 0.125f * pp.w;
                dsum2 += wd2;
                lsum += wd2 * l.xyz;
                rsum += wd2 * l.w;
                lsum_b += wd2 * lb.xyz;
                rsum_b += wd2 * lb.w;
            }
        }
    }
    /* Irregular point sets can overlap their tents: D stays a density. */
    float scale = dsum > 1.0f ? 1.0f / dsum : 1.0f;
    float scale2 = wide ? (dsum2 > 1.0f ? 1.0f / dsum2 : 1.0f) : scale;
    /* w: the surface's signed distance, one spacing outside until the
     * density field writes it (field.cl, field_write) */
    ga[id] = (float4)(dsum * scale, wide ? dsum2 * scale2 : cdsum * scale, rsum * scale2,
                      nodes.cell);
    gb[id] = (float4)(cosum * scale, 0.0f);
    gc[id] = (float4)(lsum * scale2, 0.0f);
    if (two) {
        gd[id] = (float4)(cosum_b * scale, rsum_b * scale2);
        ge[id] = (float4)(lsum_b * scale2, 0.0f);
    }
}
