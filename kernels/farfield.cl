/* The far field of a scattering pass (`orders`): sources grouped by cells of
 * a pyramid over the binning grid, so that a pass costs O(N log N) instead of
 * the O(N r_c^3 / h^3) of the exact gather.
 *
 * Level 0 is the binning grid (cells of c0); level l has cells of c0 2^l,
 * coordinates the level-0 ones shifted right by l. Every pass the pyramid is
 * summed from the light being scattered (far_leaf, then far_up level by
 * level); a cell holds, relative to its centre p_c, with E_j = sigma_e D_j h^3
 * / 4 pi times the light c_j (the source strength of scatter.cl's transfer)
 * and W_j = lum(E_j):
 *     a0 = (sum E_j (rgb), sum W_j D_j)
 *     a1 = (sum W_j (x_j - p_c), sum W_j |x_j - p_c|^2)
 *     a2 = (sum W_j R_j L_j, points)
 * that is the light, the light-weighted centroid and spread, the density the
 * attenuation uses, and the light-weighted direction moment: its length over
 * sum W_j is the group's mean resultant length, 1 when every source sends a
 * beam the same way.
 *
 * far_gather adds, for every destination, the groups outside its near block.
 * With R = ceil(1 / theta): the near block is the (2R+1)^3 level-0 cells
 * around the destination's cell, gathered exactly by scatter_pass (reach R).
 * At level l the destination's ancestor cell A_l (coordinates >> l) has the
 * block B_l of cells within R of it; level l contributes the cells whose
 * parent lies in B_{l+1} but which are not in B_l. The union of these lists
 * and B_0 is the children of B_L, which the host makes cover the cutoff, and
 * each source is counted exactly once. A level-l group is at least R cells of
 * its own size from the destination's ancestor cell, which holds the
 * destination: it subtends at most an edge over distance 1 / R = theta.
 *
 * A group sends (Eq 3 at its centroid)
 *     E exp(-sigma_e d (D_g + D_dst) / 2) / d^2 x (Am(Lg . w, cone) R_g + 1 - R_g)
 * with D_g its light-weighted density, R_g its mean resultant length, Lg its
 * mean direction, and cone = max(a / d, sqrt(2) s_g / d, acos R_g): the
 * phase lobe widened as in scatter.cl, and by the group's own angular spread
 * (s_g the RMS radius of its light about the centroid; a uniform disc of
 * angular radius c has RMS radius c / sqrt 2), which the sum over its sources
 * would smear the lobe by. Monopole about the light-weighted centroid: the
 * first-order error of the 1/d^2 and the attenuation cancels, what is left is
 * second order in the group's extent over distance (theta^2), and in its
 * extent over the mean free path. The exact gather drops a pair beyond
 * r_pair = min(r_c, -ln(eps) / (sigma_e (D_src + D_dst) / 2)); a group
 * straddling r_pair counts the fraction of its light inside, taken as linear
 * over a radial width 2 s_g (a uniform slab of RMS half-width s_g / sqrt 3),
 * evaluated at that part's mean distance d - s_g (1 - fraction).
 *
 * Each work-group is a destination cell (as in scatter.cl); the candidate
 * cells of a level are looked up a tile at a time by the group, compacted in
 * a fixed order into local memory, and every work-item adds them to its own
 * point: deterministic and free of atomics. The far kernel runs after
 * scatter_pass and adds into its Co and Lsum. */
#ifndef CLS_EMBEDDED
#include "cls_shared.h"
#include "grid.cl"
#include "phase.cl"
#endif

/* Per level, 8 ints of `lv`: offset of its cells in the concatenated arrays,
 * offset of its hash slots, hash mask, cells, nx, ny, nz (cell bounds), 0. */
#define FAR_LV 8
/* Test faults of the grouping (host/device/device.h, CLS__FAR_FAULT_*). */
#define FAR_FAULT_CENTRE 1
#define FAR_FAULT_DROP_LEVEL 2
#define FAR_FAULT_NO_SPREAD 3

static float3 far_centre(const cls_grid g, int3 c, float s)
{
    return (float3)(g.ox, g.oy, g.oz) + (convert_float3(c) + 0.5f) * s;
}

/* The pyramid's leaves: one work-item a binning cell sums its points. */
__kernel void far_leaf(__global const float4 *pos, __global const float4 *lr,
                       __global const float4 *csrc, __global const uint *cell_start,
                       __global const uint *cell_count, __global const int4 *cell_coord,
                       const cls_grid g, const cls_pass_params pp, __global float4 *agg)
{
    const int c = get_global_id(0);
    if (c >= g.ncells)
        return;
    const float3 pc = far_centre(g, cell_coord[c].xyz, g.cell);
    const float k = pp.sigma_e * pp.volume * CLS_INV_4PI;
    float4 a0 = (float4)(0.0f), a1 = (float4)(0.0f), a2 = (float4)(0.0f);
    const uint s0 = cell_start[c], m = cell_count[c];
    for (uint j = s0; j < s0 + m; ++j) {
        const float4 p = pos[j], l = lr[j];
        const float3 e = (k * p.w) * csrc[j].xyz;
        const float w = lum3(e);
        const float3 x = p.xyz - pc;
        a0 += (float4)(e, w * p.w);
        a1 += (float4)(w * x, w * dot(x, x));
        a2 += (float4)(w * l.w * l.xyz, 1.0f);
    }
    agg[3 * c] = a0;
    agg[3 * c + 1] = a1;
    agg[3 * c + 2] = a2;
}

/* Level l >= 1 from level l - 1: each cell sums its (up to 8) children, their
 * moments moved from the child's centre to its own. */
__kernel void far_up(__global const int4 *coord, __global const int *lv,
                     __global const uint4 *hash0, __global const uint4 *hash, const cls_grid g,
                     const int level, __global float4 *agg)
{
    const int i = get_global_id(0);
    __global const int *me = lv + FAR_LV * level, *ch = lv + FAR_LV * (level - 1);
    if (i >= me[3])
        return;
    const int gi = me[0] + i;
    const int3 c = coord[gi].xyz;
    const float sc = g.cell * (float)(1 << (level - 1));
    const float3 pc = far_centre(g, c, 2.0f * sc);
    __global const uint4 *tab = level == 1 ? hash0 : hash + ch[1];
    float4 a0 = (float4)(0.0f), a1 = (float4)(0.0f), a2 = (float4)(0.0f);
    for (int o = 0; o < 8; ++o) {
        const int3 q = 2 * c + (int3)(o & 1, (o >> 1) & 1, (o >> 2) & 1);
        if (q.x >= ch[4] || q.y >= ch[5] || q.z >= ch[6])
            continue;
        const ulong key = grid_key(q);
        const int k = hash_find(tab, (uint)ch[2], (uint)key, (uint)(key >> 32));
        if (k < 0)
            continue;
        const int gk = ch[0] + k;
        const float4 b0 = agg[3 * gk], b1 = agg[3 * gk + 1], b2 = agg[3 * gk + 2];
        const float3 dl = far_centre(g, q, sc) - pc;
        const float w = lum3(b0.xyz);
        a0 += b0;
        a1 += (float4)(b1.xyz + w * dl, b1.w + 2.0f * dot(dl, b1.xyz) + w * dot(dl, dl));
        a2 += b2;
    }
    agg[3 * gi] = a0;
    agg[3 * gi + 1] = a1;
    agg[3 * gi + 2] = a2;
}

/* The far contributions to every destination, added into co and lsum (which
 * scatter_pass wrote). count gets, per destination cell, the groups its
 * points gathered. */
__kernel __attribute__((reqd_work_group_size(CLS_WG_SCATTER, 1, 1)))
void far_gather(__global const float4 *pos, __global const uint *cell_start,
                __global const uint *cell_count, __global const int4 *cell_coord,
                __global const uint4 *hash0, __global const uint4 *hash,
                __global const int *lv, __global const float4 *agg, const cls_grid g,
                const cls_pass_params pp, const int levels, const int reach, const int fault,
                __global const float4 *table, __global float4 *co_out,
                __global float4 *lsum_out, __global uint *count)
{
    /* the tile: centroid and D_g; E and W; Lg and R_g; spread s_g */
    __local float4 tp[CLS_WG_SCATTER], te[CLS_WG_SCATTER], tl[CLS_WG_SCATTER];
    __local float ts[2 * CLS_WG_SCATTER];
    __local int slot[CLS_WG_SCATTER], nvalid;
    const int c = get_group_id(0);
    const int lid = get_local_id(0);
    const uint dstart = cell_start[c], dcount = cell_count[c];
    if (dcount == 0)
        return; /* the whole group leaves together */
    const int3 cc = cell_coord[c].xyz;
    const float3 dlo = far_centre(g, cc, g.cell) - 0.5f * g.cell; /* the destination cell */
    const float rc = sqrt(pp.cutoff2);
    const float lneps = -log(pp.eps);
    const int ext = 4 * reach + 2, total = ext * ext * ext;
    uint groups = 0;

    for (uint base = 0; base < dcount; base += CLS_WG_SCATTER) {
        const uint di = dstart + base + (uint)lid;
        const int active = base + (uint)lid < dcount;
        const float4 pd = active ? pos[di] : (float4)(0.0f);
        float3 co = (float3)(0.0f), lsum = (float3)(0.0f);
        float lw = 0.0f;
        const float kd = 0.5f * pp.sigma_e * pd.w;

        for (int l = 0; l < levels; ++l) {
            if (fault == FAR_FAULT_DROP_LEVEL && l == 0)
                continue; /* uniform: the whole group */
            __global const int *me = lv + FAR_LV * l;
            __global const uint4 *tab = l == 0 ? hash0 : hash + me[1];
            const float s = g.cell * (float)(1 << l);
            const int3 anc = cc >> l, lo = 2 * ((cc >> (l + 1)) - reach);
            for (int t0 = 0; t0 < total; t0 += CLS_WG_SCATTER) {
                /* each work-item looks up one candidate of the tile */
                const int t = t0 + lid;
                const int3 q = lo + (int3)(t % ext, (t / ext) % ext, t / (ext * ext));
                const int3 off = q - anc;
                int ok = t < total && all(q >= (int3)(0)) && q.x < me[4] && q.y < me[5] &&
                         q.z < me[6] &&
                         max(max(abs(off.x), abs(off.y)), abs(off.z)) > reach;
                if (ok) {
                    /* box gap to the destination cell: beyond r_c + s nothing arrives */
                    const float3 qlo = (float3)(g.ox, g.oy, g.oz) + convert_float3(q) * s;
                    const float3 gap = fmax(fmax(qlo - (dlo + g.cell), dlo - (qlo + s)), 0.0f);
                    ok = dot(gap, gap) <= (rc + s) * (rc + s);
                }
                int k = -1;
                if (ok) {
                    const ulong key = grid_key(q);
                    k = hash_find(tab, (uint)me[2], (uint)key, (uint)(key >> 32));
                }
                float4 b0 = (float4)(0.0f), b1 = (float4)(0.0f), b2 = (float4)(0.0f);
                if (k >= 0) {
                    const int gk = me[0] + k;
                    b0 = agg[3 * gk];
                    b1 = agg[3 * gk + 1];
                    b2 = agg[3 * gk + 2];
                }
                const float w = lum3(b0.xyz);
                const float iw = 1.0f / w;
                const float3 x = b1.xyz * iw;
                const float sg = sqrt(fmax(b1.w * iw - dot(x, x), 0.0f));
                const float3 cen = far_centre(g, q, s) + (fault == FAR_FAULT_CENTRE ? 0.0f : x);
                /* nothing of a group beyond r_c + 2 s_g from the destination cell
                 * arrives (the ramp below); dark groups send nothing */
                const float3 gp = fmax(fmax(cen - (dlo + g.cell), dlo - cen), 0.0f);
                const float rm = rc + 2.0f * sg;
                k = w > 0.0f && dot(gp, gp) < rm * rm ? k : -1;
                barrier(CLK_LOCAL_MEM_FENCE);
                slot[lid] = k;
                barrier(CLK_LOCAL_MEM_FENCE);
                if (lid == 0) { /* compaction in a fixed order: deterministic */
                    int m = 0;
                    for (int u = 0; u < CLS_WG_SCATTER; ++u) {
                        const int v = slot[u];
                        slot[u] = m;
                        m += v >= 0;
                    }
                    nvalid = m;
                }
                barrier(CLK_LOCAL_MEM_FENCE);
                if (k >= 0) {
                    const float3 m = b2.xyz * iw;
                    const float lm = length(m), rg = fmin(lm, 1.0f);
                    const int u = slot[lid];
                    /* per group once: centroid, half the extinction of D_g, the
                     * direction, R_g, acos R_g, the spread, the spread cone's radius */
                    tp[u] = (float4)(cen, 0.5f * pp.sigma_e * b0.w * iw);
                    te[u] = (float4)(b0.xyz, acos(rg));
                    tl[u] = (float4)(lm > 0.0f ? m / lm : (float3)(0.0f, 0.0f, 1.0f), rg);
                    ts[2 * u] = sg;
                    ts[2 * u + 1] = fmax(pp.a, fault == FAR_FAULT_NO_SPREAD ? 0.0f : 1.41421356f * sg);
                }
                barrier(CLK_LOCAL_MEM_FENCE);
                const int m = nvalid;
                groups += (uint)m;
                if (!active)
                    continue;
                for (int j = 0; j < m; ++j) {
                    const float4 pg = tp[j], lg = tl[j];
                    const float sg = ts[2 * j];
                    float3 w = pd.xyz - pg.xyz; /* group -> destination */
                    const float d2 = fmax(dot(w, w), pp.a2);
                    const float d = sqrt(d2);
                    const float kx = pg.w + kd;
                    /* the part of the group within the exact gather's cutoff */
                    const float rp = fmin(rc, lneps / fmax(kx, 1e-30f));
                    const float inside = clamp(0.5f + (rp - d) / fmax(2.0f * sg, 1e-30f), 0.0f, 1.0f);
                    if (inside <= 0.0f)
                        continue;
                    /* and that part's mean distance, nearer than the centroid */
                    const float de = fmax(d - sg * (1.0f - inside), pp.a);
                    const float ad = exp(-kx * de) / (de * de);
                    w /= d;
                    const float cone = fmax(ts[2 * j + 1] / d, te[j].w);
                    const float3 am = phase_eval_cone(table, pp.phase_eval, pp.hg_g, dot(lg.xyz, w), cone);
                    const float3 blend = am * lg.w + (1.0f - lg.w);
                    const float3 add = (ad * inside) * blend * te[j].xyz;
                    co += add;
                    const float wl = lum3(add);
                    lsum += wl * (pp.lsum_form == CLS_LSUMF_PRINTED ? lg.xyz : w);
                    lw += wl;
                }
            }
        }
        if (active) {
            co_out[di] += (float4)(co, 0.0f);
            lsum_out[di] += (float4)(lsum, lw);
        }
    }
    if (lid == 0)
        count[c] = groups / ((dcount + CLS_WG_SCATTER - 1) / CLS_WG_SCATTER);
}
