/* One scattering pass (§4, Eq 3-5) as a gather: every destination point sums
 * the light its neighbours send it. A work-group takes one grid cell; its
 * work-items are that cell's points, and the group loads each neighbour cell's
 * points into local memory a tile at a time, so each source is read from
 * global memory once per group instead of once per destination. Only occupied
 * cells exist (binning.cl): group c takes the c-th of them, and neighbour
 * cells are found through the grid's hash table (grid.cl, grid_find).
 *
 * Point data is in cell order (binning.cl): pos = (x, y, z, D), lr = (L, R),
 * csrc = the light being scattered this pass (Ci for `thesis`, the previous
 * order for `orders`). Co and Lsum are written, not accumulated, which is the
 * reset of the pass update.
 *
 * `thesis` weights light and direction as printed (Eq 4, 5) and feeds Eq 1.
 * `orders` uses the physical transfer and a light-weighted direction sum whose
 * w component is the total weight: |Lsum.xyz| / Lsum.w is the mean resultant
 * length of the arriving light (§4.2), 1 for a beam and 0 for light from all
 * sides, which does not depend on the spacing as Eq 1 does. */
#ifndef CLS_EMBEDDED
#include "cls_shared.h"
#include "grid.cl"
#include "phase.cl"
#endif

__kernel __attribute__((reqd_work_group_size(CLS_WG_SCATTER, 1, 1)))
void scatter_pass(__global const float4 *pos, __global const float4 *lr,
                  __global const float4 *csrc, __global const uint *cell_start,
                  __global const uint *cell_count, __global const int4 *cell_coord,
                  __global const uint4 *cell_hash, const cls_grid g,
                  const cls_pass_params pp, __global const float4 *table,
                  __global float4 *co_out, __global float4 *lsum_out,
                  __global uint *pairs_out)
{
    __local float4 tp[CLS_WG_SCATTER], tl[CLS_WG_SCATTER], tc[CLS_WG_SCATTER];
    const int c = get_group_id(0);
    const int lid = get_local_id(0);
    const uint dstart = cell_start[c], dcount = cell_count[c];
    if (dcount == 0)
        return; /* the whole group leaves together */
    const int4 cc = cell_coord[c];
    const int cx = cc.x, cy = cc.y, cz = cc.z;

    for (uint base = 0; base < dcount; base += CLS_WG_SCATTER) {
        const uint di = dstart + base + (uint)lid;
        const int active = base + (uint)lid < dcount;
        const float4 pd = active ? pos[di] : (float4)(0.0f);
        float3 co = (float3)(0.0f), lsum = (float3)(0.0f);
        float lw = 0.0f;
        uint pairs = 0;

        for (int dz = -pp.reach; dz <= pp.reach; ++dz)
        for (int dy = -pp.reach; dy <= pp.reach; ++dy)
        for (int dx = -pp.reach; dx <= pp.reach; ++dx) {
            int nx = cx + dx, ny = cy + dy, nz = cz + dz;
            if (nx < 0 || ny < 0 || nz < 0 || nx >= g.nx || ny >= g.ny || nz >= g.nz)
                continue;
            /* Skip cells whose nearest point is beyond the cutoff. */
            /* (abs() of an int is unsigned in OpenCL C: stay in float) */
            float gx = fmax(fabs((float)dx) - 1.0f, 0.0f), gy = fmax(fabs((float)dy) - 1.0f, 0.0f),
                  gz = fmax(fabs((float)dz) - 1.0f, 0.0f);
            if ((gx * gx + gy * gy + gz * gz) * g.cell * g.cell > pp.cutoff2)
                continue;
            const int nc = grid_find(g, cell_hash, (int3)(nx, ny, nz));
            if (nc < 0)
                continue; /* empty: uniform over the group, like the tests above */
            const uint sstart = cell_start[nc], scount = cell_count[nc];
            for (uint sb = 0; sb < scount; sb += CLS_WG_SCATTER) {
                barrier(CLK_LOCAL_MEM_FENCE);
                if (sb + (uint)lid < scount) {
                    uint si = sstart + sb + (uint)lid;
                    tp[lid] = pos[si];
                    tl[lid] = lr[si];
                    tc[lid] = csrc[si];
                }
                barrier(CLK_LOCAL_MEM_FENCE);
                if (!active)
                    continue;
                const uint m = min((uint)CLS_WG_SCATTER, scount - sb);
                for (uint j = 0; j < m; ++j) {
                    if (sstart + sb + j == di)
                        continue;
                    const float4 ps = tp[j];
                    float3 w = pd.xyz - ps.xyz; /* src -> dst: the arriving direction */
                    float d2 = dot(w, w);
                    if (d2 > pp.cutoff2)
                        continue;
                    float d = sqrt(d2);
                    float ad = exp(-d * 0.5f * (ps.w + pd.w) * pp.sigma_e); /* Eq 3 */
                    if (ad < pp.eps)
                        continue;
                    const float4 ls = tl[j];
                    float3 am;
                    if (d > 0.0f) {
                        w /= d;
                        /* The lobe is widened by the cone the volume element
                         * subtends and, in `orders`, by the spread of the source's
                         * own light: a mean resultant length R means directions
                         * spread over about acos(R). */
                        float cone = pp.a / d; /* ~ the half-angle, a/d < 0.62 */
                        if (pp.mode == CLS_MODE_ORDERS)
                            cone = fmax(cone, acos(ls.w));
                        am = phase_eval_cone(table, pp.phase_eval, pp.hg_g, dot(ls.xyz, w), cone);
                    } else {
                        am = (float3)(1.0f); /* coincident: no direction, isotropic */
                    }
                    float3 blend = am * ls.w + (1.0f - ls.w);
                    float3 dir = pp.lsum_form == CLS_LSUMF_PRINTED ? ls.xyz : w;
                    if (pp.mode == CLS_MODE_ORDERS) {
                        /* Physical transfer: the source is a volume element h^3
                         * scattering sigma_e D of its light with phase Am / 4 pi,
                         * falling off as 1/d^2 and attenuated by Ad. The direction
                         * sum is weighted by the light that arrives. */
                        float geom = pp.sigma_e * ps.w * pp.volume * CLS_INV_4PI / fmax(d2, pp.a2);
                        float3 add = (ad * geom) * blend * tc[j].xyz;
                        co += add;
                        float wl = lum3(add);
                        lsum += wl * dir;
                        lw += wl;
                    } else {
                        co += ad * blend * tc[j].xyz;                        /* Eq 4 */
                        lsum += ad * (lum3(am) * ls.w + (1.0f - ls.w)) * dir; /* Eq 5 */
                    }
                    pairs++;
                }
            }
        }
        if (active) {
            if (pp.mode == CLS_MODE_ORDERS) {
                /* Self-cell term: light scattered within the point's own volume
                 * element (a sphere of radius a) that scatters again before it
                 * leaves; it is the r < a part of the transfer integral. */
                float3 self = (1.0f - exp(-pp.sigma_e * pd.w * pp.a)) * csrc[di].xyz;
                co += self;
                lw += lum3(self); /* no direction: it lowers the resultant */
            }
            co_out[di] = (float4)(co, 0.0f);
            lsum_out[di] = (float4)(lsum, lw);
            pairs_out[di] = pairs;
        }
    }
}
