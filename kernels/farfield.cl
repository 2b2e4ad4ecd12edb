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
 *     E exp(-sigma_e d (D_g + D_dst) / 2) / d^2 x K x T(Lg . w, cone, R_g)
 * with D_g its light-weighted density, R_g its mean resultant length, Lg its
 * mean direction, K the transfer f = exp(-k d) / d^2 (k = sigma_e (D_g +
 * D_dst) / 2) averaged over the group: f's average over its sources is, to
 * second order, f + (1/2) tr(H C), H f's Hessian and C the covariance of the
 * sources' positions, each its own cell (CLS_CELL_K's h^2 / 12 an axis) and
 * its offset from the centroid (s_g^2 / 3 an axis). Along w, H is f'' =
 * f ((k + 2/d)^2 + 2/d^2); across it f' / d = -f (k + 2/d) / d, twice. The
 * part of a group inside the cutoff (below) is a slab: its variance along w
 * is `inside`^2 of the whole group's. So
 *     K = CLS_CELL_K(h^2 / 12, 1/d, k) + (s_g^2 / 6) (inside^2 ((k + 2/d)^2
 *         + 2/d^2) - 2 (k + 2/d) / d),
 * which for a whole group is the trace's (s_g^2 / 6) (k^2 + 2k/d + 2/d^2).
 * Without the spread's term the grouping loses light (f is convex): 0.7 %
 * of the first order (isotropic) on the default cloud at theta = 1, with
 * 0.8 % RMS a point; with it 0.1 % and 0.25 % RMS. T the
 * light's closure (cls_shared.h, phase.cl: the phase convolved with the light
 * of mean resultant R_g) and cone = max(a / d, sqrt(2) s_g / d): the
 * phase lobe widened as in scatter.cl, and by the group's own angular spread
 * (s_g the RMS radius of its light about the centroid; a uniform disc of
 * angular radius c has RMS radius c / sqrt 2), which the sum over its sources
 * would smear the lobe by. Its light arrives over that cone: the direction
 * sums get mp w + mq e, as scatter.cl's pairs (the table's cap moment at the
 * group's cone; with w alone the groups' light shortens R and L leans
 * towards the lattice). Monopole about the light-weighted centroid: the
 * first-order error of the 1/d^2 and the attenuation cancels, and the
 * second order is the spread's term above, up to the spread's shape (taken
 * as isotropic) and the terms of higher order in the group's extent over its
 * distance (theta) and over the mean free path. The exact gather drops a pair beyond
 * r_pair = min(r_c, -ln(eps) / (sigma_e (D_src + D_dst) / 2)); a group
 * straddling r_pair counts the fraction of its light inside, taken as linear
 * over a radial width 2 s_g (a uniform slab of RMS half-width s_g / sqrt 3),
 * evaluated at that part's mean distance d - s_g (1 - fraction).
 *
 * What does not depend on the destination (the centroid, sigma_e D_g / 2,
 * the table block of R_g, the spread's cone, 1 / (2 s_g)) is prepared once a pass per cell
 * with its sums (far_prep). Each work-group of far_gather is a destination
 * cell (as in scatter.cl); the candidate cells of a level, only those within
 * r_c + s of the cell's box along each axis, are looked up a tile at a time
 * by the group, culled, compacted in a fixed order and staged in local memory
 * as structure of arrays; every work-item then applies the stage to its own
 * point 8 groups at a time in float8 lanes, branch-free (exp and log2 by
 * polynomials, the phase table's rows loaded per lane): deterministic and
 * free of atomics. The far kernel runs after scatter_pass and adds into its
 * Co and Lsum. */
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
#define FAR_FAULT_NO_SPREAD_K 4

static float3 far_centre(const cls_grid g, int3 c, float s)
{
    return (float3)(g.ox, g.oy, g.oz) + (convert_float3(c) + 0.5f) * s;
}

/* A cell's prepared group, 4 float4 from agg + pofs + 4 gi, written with its
 * sums every pass: what far_gather needs that does not depend on the
 * destination.
 *     p0 = (centroid, sigma_e D_g / 2)
 *     p1 = (E (rgb), the table block coordinate of R_g, or R_g for HG)
 *     p2 = (mean direction Lg, R_g)
 *     p3 = (s_g, max(a, sqrt 2 s_g), 1 / (2 s_g), r_c + 2 s_g or -1 when dark) */
static void far_prep(const cls_grid g, const cls_pass_params pp, int3 c, float s, float4 a0,
                     float4 a1, float4 a2, int fault, __global float4 *out)
{
    const float w = lum3(a0.xyz);
    const float iw = w > 0.0f ? 1.0f / w : 0.0f;
    const float3 x = a1.xyz * iw;
    const float sg = sqrt(fmax(a1.w * iw - dot(x, x), 0.0f));
    const float3 cen = far_centre(g, c, s) + (fault == FAR_FAULT_CENTRE ? 0.0f : x);
    const float3 m = a2.xyz * iw;
    const float lm = length(m), rg = fmin(lm, 1.0f);
    out[0] = (float4)(cen, 0.5f * pp.sigma_e * a0.w * iw);
    out[1] = (float4)(a0.xyz, pp.phase_eval == CLS_PHASE_EVAL_HG ? rg : phase_rlevel(rg));
    out[2] = (float4)(lm > 0.0f ? m / lm : (float3)(0.0f, 0.0f, 1.0f), rg);
    out[3] = (float4)(sg, fmax(pp.a, fault == FAR_FAULT_NO_SPREAD ? 0.0f : 1.41421356f * sg),
                      1.0f / fmax(2.0f * sg, 1e-30f),
                      w > 0.0f ? sqrt(pp.cutoff2) + 2.0f * sg : -1.0f);
}

/* The pyramid's leaves: one work-item a binning cell sums its points. */
__kernel void far_leaf(__global const float4 *pos, __global const float4 *lr,
                       __global const float4 *csrc, __global const uint *cell_start,
                       __global const uint *cell_count, __global const int4 *cell_coord,
                       const cls_grid g, const cls_pass_params pp, const int pofs,
                       const int fault, __global float4 *agg)
{
    const int c = get_global_id(0);
    if (c >= g.ncells)
        return;
    const int3 cc = cell_coord[c].xyz;
    const float3 pc = far_centre(g, cc, g.cell);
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
    far_prep(g, pp, cc, g.cell, a0, a1, a2, fault, agg + pofs + 4 * c);
}

/* Level l >= 1 from level l - 1: each cell sums its (up to 8) children, their
 * moments moved from the child's centre to its own. */
__kernel void far_up(__global const int4 *coord, __global const int *lv,
                     __global const uint4 *hash0, __global const uint4 *hash, const cls_grid g,
                     const cls_pass_params pp, const int level, const int pofs, const int fault,
                     __global float4 *agg)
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
    far_prep(g, pp, c, 2.0f * sc, a0, a1, a2, fault, agg + pofs + 4 * gi);
}

/* The gather's lanes: 8 groups at a time for one destination, in explicit
 * float8 (PoCL vectorises a work-item's inner loop only this way; a GPU
 * driver splits the lanes). */
#define FAR_W 8
#define FAR_CAP 384 /* groups staged in local memory before they are applied */

/* exp(x) for x <= 0 (the attenuation): 2^n 2^f, n = round(x log2 e), |f| <= 1/2,
 * 2^f by its Taylor series to degree 6 (relative error 2e-7); 0 below 2^-125. */
static float8 far_exp(float8 x)
{
    const float8 t = fmax(x * 1.44269504f, -125.0f);
    const float8 n = rint(t);
    const float8 f = (t - n) * 0.69314718f;
    float8 p = f * (1.0f / 720.0f) + 1.0f / 120.0f;
    p = p * f + 1.0f / 24.0f;
    p = p * f + 1.0f / 6.0f;
    p = p * f + 0.5f;
    p = p * f + 1.0f;
    p = p * f + 1.0f;
    return p * as_float8((convert_int8(n) + 127) << 23);
}

/* log2(x) for x > 0 normal: the exponent, and the mantissa m in [sqrt 1/2,
 * sqrt 2) by 2 atanh((m - 1) / (m + 1)) to degree 7 (error 2e-8). */
static float8 far_log2(float8 x)
{
    const int8 b = as_int8(x);
    int8 e = ((b >> 23) & 0xff) - 127;
    float8 m = as_float8((b & 0x007fffff) | 0x3f800000);
    const int8 big = m > 1.41421356f; /* -1 where true */
    m = select(m, 0.5f * m, big);
    e -= big;
    const float8 s = (m - 1.0f) / (m + 1.0f), s2 = s * s;
    float8 p = s2 * (1.0f / 7.0f) + 1.0f / 5.0f;
    p = p * s2 + 1.0f / 3.0f;
    p = p * s2 + 1.0f;
    return convert_float8(e) + (2.0f * 1.44269504f) * s * p;
}

/* The lanes' sum, in a fixed order. */
static float far_sum8(float8 v)
{
    const float4 a = v.lo + v.hi;
    const float2 b = a.lo + a.hi;
    return b.x + b.y;
}

/* One lane's four table rows (levels l and l + 1 of blocks b and b + 1 at
 * row i), blended. */
#define FAR_BLOCK (CLS_PHASE_LEVELS * CLS_PHASE_N)
#define FAR_ROWS(S)                                                                            \
    {                                                                                          \
        __global const float4 *r = table + ix.S, *q = r + FAR_BLOCK;                           \
        const float4 v = mix(mix(r[0], r[1], tu.S), mix(r[CLS_PHASE_N], r[CLS_PHASE_N + 1], tu.S), \
                             tl.S);                                                            \
        const float4 w = mix(mix(q[0], q[1], tu.S), mix(q[CLS_PHASE_N], q[CLS_PHASE_N + 1], tu.S), \
                             tl.S);                                                            \
        const float4 x = mix(v, w, tb.S);                                                      \
        ar.S = x.x;                                                                            \
        ag.S = x.y;                                                                            \
        ab.S = x.z;                                                                            \
        aw.S = x.w;                                                                            \
    }

/* phase_closure (phase.cl) in 8 lanes: the table at cos c, cone `cone`, block
 * coordinate rl (phase_rlevel). */
static void far_phase_table(__global const float4 *table, float8 c, float8 cone, float8 rl,
                            float8 *pr, float8 *pg, float8 *pb, float8 *pw)
{
    const int H = CLS_PHASE_N / 2;
    const float8 lf = clamp(far_log2(cone * (1.0f / CLS_PHASE_CONE0)), 0.0f,
                            (float)(CLS_PHASE_LEVELS - 1) - 1e-4f);
    const int8 l = convert_int8(lf);
    const float8 tl = lf - convert_float8(l);
    const int8 b = convert_int8(rl);
    const float8 tb = rl - convert_float8(b);
    c = clamp(c, -1.0f, 1.0f);
    const int8 back = c < 0.0f; /* -1 where true */
    const float8 u = sqrt(select(1.0f - c, 1.0f + c, back)) * (float)(H - 1);
    const int8 i = min(convert_int8(u), H - 2);
    const float8 tu = u - convert_float8(i);
    const int8 ix = b * FAR_BLOCK + l * CLS_PHASE_N + (back & H) + i;
    float8 ar, ag, ab, aw;
    FAR_ROWS(s0) FAR_ROWS(s1) FAR_ROWS(s2) FAR_ROWS(s3)
    FAR_ROWS(s4) FAR_ROWS(s5) FAR_ROWS(s6) FAR_ROWS(s7)
    *pr = ar;
    *pg = ag;
    *pb = ab;
    *pw = aw;
}

/* The far contributions to every destination, added into co and lsum (which
 * scatter_pass wrote). count gets, per destination cell, the groups its
 * points gathered.
 *
 * Each work-group is a destination cell. Its candidate cells, level by
 * level, are looked up a tile of CLS_WG_SCATTER at a time, culled by their
 * prepared record, compacted in a fixed order and staged in local memory in
 * lanes (structure of arrays); when the stage is full, and at the end, every
 * work-item applies the staged groups to its points, FAR_W groups at once,
 * and adds them into co and lsum: deterministic and free of atomics. */
__kernel __attribute__((reqd_work_group_size(CLS_WG_SCATTER, 1, 1)))
void far_gather(__global const float4 *pos, __global const uint *cell_start,
                __global const uint *cell_count, __global const int4 *cell_coord,
                __global const uint4 *hash0, __global const uint4 *hash,
                __global const int *lv, __global const float4 *agg, const int pofs,
                const cls_grid g, const cls_pass_params pp, const int levels, const int reach,
                const int fault, __global const float4 *table, __global float4 *co_out,
                __global float4 *lsum_out, __global uint *count)
{
    /* the stage, a lane per group: centroid, half the extinction of D_g, E,
     * R_g's block, Lg, R_g, s_g, the spread cone's radius, 1 / (2 s_g) */
    __local float sx[FAR_CAP], sy[FAR_CAP], sz[FAR_CAP], sk[FAR_CAP];
    __local float ser[FAR_CAP], seg[FAR_CAP], seb[FAR_CAP], sac[FAR_CAP];
    __local float slx[FAR_CAP], sly[FAR_CAP], slz[FAR_CAP], srg[FAR_CAP];
    __local float ssg[FAR_CAP], scs[FAR_CAP], sis[FAR_CAP];
    __local int slot[CLS_WG_SCATTER], nstage, nvalid;
    const int c = get_group_id(0);
    const int lid = get_local_id(0);
    const uint dstart = cell_start[c], dcount = cell_count[c];
    if (dcount == 0)
        return; /* the whole group leaves together */
    const int3 cc = cell_coord[c].xyz;
    const float3 dlo = far_centre(g, cc, g.cell) - 0.5f * g.cell; /* the destination cell */
    const float rc = sqrt(pp.cutoff2);
    const float lneps = -log(pp.eps);
    const int printed = pp.lsum_form == CLS_LSUMF_PRINTED;
    /* the spread's term of the transfer's average over the group (above) */
    const float spread_k = fault == FAR_FAULT_NO_SPREAD_K ? 0.0f : 1.0f / 6.0f;
    __global const float4 *prep = agg + pofs;
    uint groups = 0;
    if (lid == 0)
        nstage = 0;
    barrier(CLK_LOCAL_MEM_FENCE);

    for (int l = 0; l <= levels; ++l) {
        const int last = l == levels; /* a last round only applies the stage */
        const int skip = last || (fault == FAR_FAULT_DROP_LEVEL && l == 0);
        __global const int *me = lv + FAR_LV * (last ? 0 : l);
        __global const uint4 *tab = l == 0 ? hash0 : hash + me[1];
        const float s = g.cell * (float)(1 << (last ? 0 : l));
        const int3 anc = cc >> l;
        /* the candidates: the children of B_{l+1}, within the grid and within
         * r_c + s of the destination cell along each axis */
        const float3 org = (float3)(g.ox, g.oy, g.oz), rs = (float3)(rc + s);
        const int3 lo = max(max(2 * ((cc >> (l + 1)) - reach), (int3)(0)),
                            convert_int3(floor((dlo - rs - org) / s)) - 1);
        const int3 hi = min(min(2 * ((cc >> (l + 1)) + reach) + 1, (int3)(me[4], me[5], me[6]) - 1),
                            convert_int3(floor((dlo + g.cell + rs - org) / s)) + 1);
        const int3 bx = max(hi - lo + 1, (int3)(0));
        const int nxy = bx.x * bx.y, nbox = skip ? 0 : nxy * bx.z;
        const float inx = 1.0f / (float)max(bx.x, 1), inxy = 1.0f / (float)max(nxy, 1);
        for (int t0 = 0; t0 < max(nbox, 1); t0 += CLS_WG_SCATTER) {
            /* each work-item looks up one candidate of the tile (t split into
             * box coordinates in floats: exact below 2^20 candidates) */
            const int t = t0 + lid;
            const int tz = (int)(((float)t + 0.5f) * inxy), txy = t - tz * nxy;
            const int ty = (int)(((float)txy + 0.5f) * inx);
            const int3 q = lo + (int3)(txy - ty * bx.x, ty, tz);
            const int3 off = q - anc;
            int ok = t < nbox && max(max(abs(off.x), abs(off.y)), abs(off.z)) > reach;
            if (ok) {
                /* box gap to the destination cell: beyond r_c + s nothing arrives */
                const float3 qlo = (float3)(g.ox, g.oy, g.oz) + convert_float3(q) * s;
                const float3 gap = fmax(fmax(qlo - (dlo + g.cell), dlo - (qlo + s)), 0.0f);
                ok = dot(gap, gap) <= (rc + s) * (rc + s);
            }
            int gk = -1;
            if (ok) {
                const ulong key = grid_key(q);
                const int k = hash_find(tab, (uint)me[2], (uint)key, (uint)(key >> 32));
                if (k >= 0) {
                    /* nothing of a group beyond r_c + 2 s_g from the destination
                     * cell arrives (the ramp below); dark groups send nothing */
                    const float3 cen = prep[4 * (me[0] + k)].xyz;
                    const float rm = prep[4 * (me[0] + k) + 3].w;
                    const float3 gp = fmax(fmax(cen - (dlo + g.cell), dlo - cen), 0.0f);
                    gk = rm > 0.0f && dot(gp, gp) < rm * rm ? me[0] + k : -1;
                }
            }
            slot[lid] = gk;
            barrier(CLK_LOCAL_MEM_FENCE);
            if (lid == 0) { /* compaction in a fixed order: deterministic */
                int m = nstage;
                for (int u = 0; u < CLS_WG_SCATTER; ++u) {
                    const int v = slot[u];
                    slot[u] = m;
                    m += v >= 0;
                }
                nvalid = m - nstage;
            }
            barrier(CLK_LOCAL_MEM_FENCE);
            if (gk >= 0) {
                const int u = slot[lid];
                const float4 p0 = prep[4 * gk], p1 = prep[4 * gk + 1], p2 = prep[4 * gk + 2],
                             p3 = prep[4 * gk + 3];
                sx[u] = p0.x;
                sy[u] = p0.y;
                sz[u] = p0.z;
                sk[u] = p0.w;
                ser[u] = p1.x;
                seg[u] = p1.y;
                seb[u] = p1.z;
                sac[u] = p1.w;
                slx[u] = p2.x;
                sly[u] = p2.y;
                slz[u] = p2.z;
                srg[u] = p2.w;
                ssg[u] = p3.x;
                scs[u] = p3.y;
                sis[u] = p3.z;
            }
            barrier(CLK_LOCAL_MEM_FENCE);
            const int n = nstage + nvalid;
            groups += (uint)nvalid;
            if (!last && n <= FAR_CAP - CLS_WG_SCATTER) {
                barrier(CLK_LOCAL_MEM_FENCE);
                if (lid == 0)
                    nstage = n;
                barrier(CLK_LOCAL_MEM_FENCE);
                continue; /* uniform: room for another tile */
            }
            /* apply the stage: pad it to whole lanes with dark groups */
            const int n8 = (n + FAR_W - 1) / FAR_W * FAR_W;
            if (lid < n8 - n) {
                const int u = n + lid;
                sx[u] = sy[u] = sz[u] = sk[u] = 0.0f;
                ser[u] = seg[u] = seb[u] = sac[u] = 0.0f;
                slx[u] = sly[u] = srg[u] = 0.0f;
                slz[u] = 1.0f;
                ssg[u] = 0.0f;
                scs[u] = pp.a;
                sis[u] = 1e30f;
            }
            barrier(CLK_LOCAL_MEM_FENCE);
            for (uint base = 0; base < dcount; base += CLS_WG_SCATTER) {
                if (base + (uint)lid >= dcount)
                    break;
                const uint di = dstart + base + (uint)lid;
                const float4 pd = pos[di];
                const float kd = 0.5f * pp.sigma_e * pd.w;
                float8 cr = 0.0f, cg = 0.0f, cb = 0.0f, lx = 0.0f, ly = 0.0f, lz = 0.0f,
                       lw = 0.0f;
                for (int j = 0; j < n8; j += FAR_W) {
                    float8 wx = pd.x - vload8(0, sx + j), wy = pd.y - vload8(0, sy + j),
                           wz = pd.z - vload8(0, sz + j); /* group -> destination */
                    const float8 d = sqrt(fmax(wx * wx + wy * wy + wz * wz, pp.a2));
                    const float8 id = 1.0f / d;
                    const float8 kx = vload8(0, sk + j) + kd;
                    const float8 sg = vload8(0, ssg + j);
                    /* the part of the group within the exact gather's cutoff */
                    const float8 rp = fmin(lneps / fmax(kx, 1e-30f), rc);
                    const float8 inside = clamp(0.5f + (rp - d) * vload8(0, sis + j), 0.0f, 1.0f);
                    /* and that part's mean distance, nearer than the centroid */
                    const float8 de = fmax(d - sg * (1.0f - inside), pp.a);
                    /* the transfer averaged over a source's cell, at the
                     * group's distance (cls_shared.h) */
                    const float8 ie = 1.0f / de, u = kx + 2.0f * ie;
                    const float8 kc = CLS_CELL_K(pp.cell_k, ie, kx) +
                                      (sg * sg * spread_k) *
                                          (inside * inside * (u * u + 2.0f * ie * ie) - 2.0f * u * ie);
                    const float8 ad = inside * kc * far_exp(-kx * de) / (de * de);
                    wx *= id;
                    wy *= id;
                    wz *= id;
                    const float8 gx = vload8(0, slx + j), gy = vload8(0, sly + j),
                                 gz = vload8(0, slz + j), rg = vload8(0, srg + j);
                    const float8 cone = vload8(0, scs + j) * id;
                    const float8 ct = gx * wx + gy * wy + gz * wz;
                    float8 ar, ag, ab, mq = 0.0f;
                    if (pp.phase_eval == CLS_PHASE_EVAL_HG) {
                        /* phase_closure_hg (phase.cl) */
                        const float8 cn = clamp(cone, CLS_PHASE_CONE0,
                                                CLS_PHASE_CONE0 * (float)(1 << (CLS_PHASE_LEVELS - 1)));
                        const float8 gg = pp.hg_g * 0.5f * (1.0f + cos(cn)) * rg;
                        const float8 dd = fmax(1.0f + gg * gg - 2.0f * gg * clamp(ct, -1.0f, 1.0f), 1e-12f);
                        ar = ag = ab = (1.0f - gg * gg) / (dd * sqrt(dd));
                    } else {
                        far_phase_table(table, ct, cone, vload8(0, sac + j), &ar, &ag, &ab, &mq);
                    }
                    const float8 ar1 = ad * vload8(0, ser + j) * ar;
                    const float8 ag1 = ad * vload8(0, seg + j) * ag;
                    const float8 ab1 = ad * vload8(0, seb + j) * ab;
                    cr += ar1;
                    cg += ag1;
                    cb += ab1;
                    const float8 wl = CLS_LUM_R * ar1 + CLS_LUM_G * ag1 + CLS_LUM_B * ab1;
                    if (printed) {
                        lx += wl * gx;
                        ly += wl * gy;
                        lz += wl * gz;
                    } else {
                        /* the group's light arrives over its cap of half-angle
                         * `cone` about w: mean direction mp w + mq e, e across
                         * w towards Lg (as scatter.cl's pairs; mq = 0 on the
                         * HG formula's path) */
                        const float8 x2 = fmin(cone * cone, CLS_CONE_MAX * CLS_CONE_MAX);
                        const float8 mp = CLS_CAP_MEAN_COS(float8, x2);
                        const float8 is = rsqrt(fmax(1.0f - ct * ct, 1e-12f));
                        const float8 kw = wl * (mp - mq * ct * is), kl = wl * mq * is;
                        lx += kw * wx + kl * gx;
                        ly += kw * wy + kl * gy;
                        lz += kw * wz + kl * gz;
                    }
                    lw += wl;
                }
                co_out[di] += (float4)(far_sum8(cr), far_sum8(cg), far_sum8(cb), 0.0f);
                lsum_out[di] += (float4)(far_sum8(lx), far_sum8(ly), far_sum8(lz), far_sum8(lw));
            }
            barrier(CLK_LOCAL_MEM_FENCE);
            if (lid == 0)
                nstage = 0;
            barrier(CLK_LOCAL_MEM_FENCE);
        }
    }
    if (lid == 0)
        count[c] = groups;
}
