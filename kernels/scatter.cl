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
 * sides, which does not depend on the spacing as Eq 1 does.
 *
 * scatter_pass runs `thesis`; `orders` runs scatter_orders (below), the same
 * maths in explicit SIMD, several destinations a work-item. */
#ifndef CLS_EMBEDDED
#include "cls_shared.h"
#include "grid.cl"
#include "phase.cl"
#endif

/* The direction sum of the self-cell term: light scattered in the point's
 * own cell from its light (mean resultant R along L) travels on with the
 * mean cosine R chi_1, chi_1 the phase function's first moment per channel
 * (the closure of cls_shared.h); counting it as isotropic would lower R. */
static float3 self_direction(const cls_pass_params pp, float3 self, float4 lr)
{
    return (lum3(self * (float3)(pp.g1_r, pp.g1_g, pp.g1_b)) * lr.w) * lr.xyz;
}

__kernel __attribute__((reqd_work_group_size(CLS_WG_SCATTER, 1, 1)))
void scatter_pass(__global const float4 *pos, __global const float4 *lr,
                  __global const float4 *csrc, __global const float4 *aux,
                  __global const uint *cell_start,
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
                         * subtends and, in `orders`, convolved with the
                         * source's own light, of mean resultant length R
                         * (the closure of cls_shared.h). */
                        float cone = pp.a / d; /* ~ the half-angle, a/d < 0.62 */
                        am = pp.mode == CLS_MODE_ORDERS
                                 ? phase_eval_closure(table, pp.phase_eval, pp.hg_g, dot(ls.xyz, w), cone, ls.w)
                                 : phase_eval_cone(table, pp.phase_eval, pp.hg_g, dot(ls.xyz, w), cone);
                    } else {
                        am = (float3)(1.0f); /* coincident: no direction, isotropic */
                    }
                    /* `orders`: the source's light an HG lobe of mean cosine R
                     * (cls_shared.h); `thesis`: R x Mie + (1 - R) x isotropic */
                    float3 blend = pp.mode == CLS_MODE_ORDERS ? am : am * ls.w + (1.0f - ls.w);
                    float3 dir = pp.lsum_form == CLS_LSUMF_PRINTED ? ls.xyz : w;
                    if (pp.mode == CLS_MODE_ORDERS) {
                        /* Physical transfer: the source is a volume element h^3
                         * scattering sigma_e D of its light with phase Am / 4 pi,
                         * falling off as 1/d^2 and attenuated by Ad. The direction
                         * sum is weighted by the light that arrives. */
                        float geom = pp.sigma_e * ps.w * pp.volume * CLS_INV_4PI / fmax(d2, pp.a2) *
                                     CLS_CELL_K(pp.cell_k, fmin(1.0f / d, 1.0f / pp.a),
                                                0.5f * (ps.w + pd.w) * pp.sigma_e);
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
                /* Self-cell term: light scattered within the point's own cell
                 * (a cube of side h, cut at the cloud's surface) that
                 * scatters again there, seen from the point: the own cell's
                 * part of the transfer integral (aux.x, cls__self_fraction). */
                float3 self = aux[di].x * csrc[di].xyz;
                co += self;
                lw += lum3(self);
                lsum += self_direction(pp, self, lr[di]);
            }
            co_out[di] = (float4)(co, 0.0f);
            lsum_out[di] = (float4)(lsum, lw);
            pairs_out[di] = pairs;
        }
    }
}

/* ---- `orders`: the same pass in explicit SIMD.
 *
 * scatter_pass above keeps each destination's loop over a tile's sources
 * inside the work-item, and a CPU OpenCL (PoCL 3.1) runs that one pair at a
 * time: it vectorises across work-items only in barrier-free regions without
 * an inner loop, and its loop vectoriser takes no vector-typed (float3)
 * values. scatter_orders therefore does the vectorising itself: each of the
 * group's first CLS_WG_SCATTER / SCATTER_LANES work-items takes SCATTER_LANES
 * destinations at once in floatN vectors (8 for AVX, 4 for SSE, 1 for
 * other devices, e.g. GPUs, where the work-items are the lanes), so the
 * group still covers CLS_WG_SCATTER destinations a round, and every
 * work-item loads the tiles. The pair body is branch-free: a pair beyond the
 * cutoff, below eps, the destination itself or a padding slot adds with
 * weight 0 (select, so that no NaN or inf of a masked pair leaks in).
 *
 * What depends on the source alone is computed once a tile at load, into
 * structure-of-arrays local memory: sigma_e D / 2 of Eq 3, the light
 * premultiplied by the transfer's sigma_e D h^3 / 4 pi, and the table block
 * coordinate of R (phase_rlevel), the same for every lane of a source. A pair
 * takes the cone level of a/d, which is log2(a / CONE0) - log2(d^2) / 2: no
 * acos, no division by d but one, and exp2 and log2 as polynomials (a few
 * ulps); it reads two cone levels of two blocks. The maths is scatter_pass's
 * up to float rounding. The HG formula's cone enters as cos(a/d) clamped to
 * the level range, by its Taylor series in (a/d)^2, and R as HG(g R). Each
 * pair's kernel is its cell average (CLS_CELL_K), the self-cell term the
 * host's per point (aux.x). */

#ifndef SCATTER_LANES
#if defined(__AVX__)
#define SCATTER_LANES 8
#elif defined(__SSE2__)
#define SCATTER_LANES 4
#else
#define SCATTER_LANES 1
#endif
#endif

#if SCATTER_LANES == 8
typedef float8 sv;
typedef int8 si;
#define SV_AS_INT as_int8
#define SV_AS_FLOAT as_float8
#define SV_INT convert_int8_rtz
#define SV_FLOAT convert_float8
#define SV_GATHER(p, i) \
    (sv)((p)[(i).s0], (p)[(i).s1], (p)[(i).s2], (p)[(i).s3], (p)[(i).s4], (p)[(i).s5], \
         (p)[(i).s6], (p)[(i).s7])
#elif SCATTER_LANES == 4
typedef float4 sv;
typedef int4 si;
#define SV_AS_INT as_int4
#define SV_AS_FLOAT as_float4
#define SV_INT convert_int4_rtz
#define SV_FLOAT convert_float4
#define SV_GATHER(p, i) (sv)((p)[(i).s0], (p)[(i).s1], (p)[(i).s2], (p)[(i).s3])
#elif SCATTER_LANES == 1
typedef float sv;
typedef int si;
#define SV_AS_INT as_int
#define SV_AS_FLOAT as_float
#define SV_INT convert_int_rtz
#define SV_FLOAT convert_float
#define SV_GATHER(p, i) ((p)[(i)])
#else
#error "SCATTER_LANES must be 1, 4 or 8"
#endif
#define SCATTER_WI (CLS_WG_SCATTER / SCATTER_LANES) /* work-items that compute */
/* scatter_orders_direct reads the sources straight from global memory (a
 * CPU caches them), with no tile and no barrier: PoCL keeps every
 * work-item's live values in memory across a barrier, and where a cell holds
 * about 15 points (the far field's cells of 2.5 h) only 2 of a group's 64
 * work-items compute, so the tiles' two barriers a neighbour cell cost more
 * than the pairs. Where cells hold many points (the exact gather's cells of
 * r_c / 2), the tiles share each source's load and its table block among
 * the group and win. The host picks by the points a cell
 * (cls__enqueue_scatter). */

/* Lane k of a vector (a constant k after unrolling), and a vector from
 * component c of SCATTER_LANES float4s. */
#if SCATTER_LANES == 1
#define SV_LANE(v, k) (v)
#define SV_FROM_LANES(a, c) ((a)[0].c)
#elif SCATTER_LANES == 4
#define SV_LANE(v, k) ((v)[k])
#define SV_FROM_LANES(a, c) ((sv)((a)[0].c, (a)[1].c, (a)[2].c, (a)[3].c))
#else
#define SV_LANE(v, k) ((v)[k])
#define SV_FROM_LANES(a, c) \
    ((sv)((a)[0].c, (a)[1].c, (a)[2].c, (a)[3].c, (a)[4].c, (a)[5].c, (a)[6].c, (a)[7].c))
#endif

/* 2^x for x <= 0 (clamped at -125: below that 0 in all but name): a degree-7
 * Taylor polynomial of 2^f on |f| <= 1/2, relative error below 1e-8 plus
 * float rounding. */
static inline sv scatter_exp2(sv x)
{
    x = fmax(x, (sv)(-125.0f));
    sv n = rint(x), f = (x - n) * 0.69314718056f;
    sv p = (sv)(1.0f / 5040.0f);
    p = fma(p, f, (sv)(1.0f / 720.0f));
    p = fma(p, f, (sv)(1.0f / 120.0f));
    p = fma(p, f, (sv)(1.0f / 24.0f));
    p = fma(p, f, (sv)(1.0f / 6.0f));
    p = fma(p, f, (sv)(0.5f));
    p = fma(p, f, (sv)(1.0f));
    p = fma(p, f, (sv)(1.0f));
    return SV_AS_FLOAT(SV_AS_INT(p) + (SV_INT(n) << 23));
}

/* log2(x) for normal x > 0: the exponent plus log2 of the mantissa m in
 * [sqrt(1/2), sqrt(2)) by the series of 2 atanh(s), s = (m - 1) / (m + 1),
 * |s| < 0.172, to s^11: absolute error below 1e-9 plus float rounding.
 * (x = 0 gives a finite, meaningless value; the caller masks it.) */
static inline sv scatter_log2(sv x)
{
    si ix = SV_AS_INT(x);
    si e = ((ix >> 23) & 0xff) - 127;
    sv m = SV_AS_FLOAT((ix & 0x007fffff) | 0x3f800000);
    si big = m > 1.41421356f;
    m = select(m, 0.5f * m, big);
    e = select(e, e + 1, big);
    sv s = (m - 1.0f) / (m + 1.0f), s2 = s * s;
    sv p = (sv)(1.0f / 11.0f);
    p = fma(p, s2, (sv)(1.0f / 9.0f));
    p = fma(p, s2, (sv)(1.0f / 7.0f));
    p = fma(p, s2, (sv)(1.0f / 5.0f));
    p = fma(p, s2, (sv)(1.0f / 3.0f));
    p = fma(p, s2, (sv)(1.0f));
    return SV_FLOAT(e) + (2.0f * 1.44269504089f) * s * p;
}

/* The source tile, structure of arrays. */
typedef struct scatter_tile {
    float x[CLS_WG_SCATTER], y[CLS_WG_SCATTER], z[CLS_WG_SCATTER];
    float k[CLS_WG_SCATTER];            /* sigma_e D / 2 (Eq 3)                   */
    float lx[CLS_WG_SCATTER], ly[CLS_WG_SCATTER], lz[CLS_WG_SCATTER];
    float b[CLS_WG_SCATTER];            /* block coordinate of R (table); R (HG)  */
    float cr[CLS_WG_SCATTER], cg[CLS_WG_SCATTER], cb[CLS_WG_SCATTER];
} scatter_tile;

/* A work-item's destinations and sums, a lane each. */
typedef struct scatter_acc {
    sv px, py, pz, hd;        /* position, sigma_e D / 2                        */
    si di;                    /* point index (-1: no destination in this lane)  */
    sv cr, cg, cb;            /* Co                                             */
    sv lx, ly, lz, lw;        /* Lsum                                           */
    si pairs;
} scatter_acc;

/* One source's values, as a tile slot holds them. */
typedef struct scatter_src {
    float x, y, z, k, lx, ly, lz, b, cr, cg, cb;
} scatter_src;

/* The values of point sj (cell order) as a source: scatter_tile's. */
static inline scatter_src scatter_source(__global const float4 *pos, __global const float4 *lr,
                                         __global const float4 *csrc, const uint sj,
                                         const cls_pass_params pp, const float gsrc, const int hg)
{
    const float4 ps = pos[sj], ls = lr[sj], cs = csrc[sj];
    const float gs = gsrc * ps.w;
    scatter_src r = {ps.x, ps.y, ps.z, 0.5f * pp.sigma_e * ps.w, ls.x, ls.y, ls.z,
                     hg ? clamp(ls.w, 0.0f, 1.0f) : phase_rlevel(ls.w), gs * cs.x, gs * cs.y,
                     gs * cs.z};
    return r;
}

/* One source (point index sj) into a work-item's lanes. */
static inline void scatter_pair(const scatter_src *sr, int sj, const cls_pass_params pp,
                                __global const float *tf, const int hg, float lvl_a,
                                scatter_acc *a)
{
    sv wx = a->px - sr->x, wy = a->py - sr->y, wz = a->pz - sr->z;
    sv d2 = wx * wx + wy * wy + wz * wz;
    sv d = sqrt(d2);
    sv ad = scatter_exp2(-d * (sr->k + a->hd) * 1.44269504089f); /* Eq 3 */
    si use = (d2 <= pp.cutoff2) & (ad >= pp.eps) & (a->di != sj);
    si far = d2 > 0.0f;
    sv inv = select((sv)(0.0f), 1.0f / d, far);
    wx *= inv;
    wy *= inv;
    wz *= inv;
    const float lx = sr->lx, ly = sr->ly, lz = sr->lz;
    sv c = clamp(lx * wx + ly * wy + lz * wz, -1.0f, 1.0f);
    sv ar, ag, ab, mq = (sv)(0.0f);
    if (hg) {
        /* cos of the cone clamp(a/d, CONE0, its widest level) */
        const float cmax = CLS_CONE_MAX;
        sv x2 = fmin(pp.a2 / d2, (sv)(cmax * cmax));
        sv cs = fma(x2, (sv)(-1.0f / 3628800.0f), (sv)(1.0f / 40320.0f));
        cs = fma(cs, x2, (sv)(-1.0f / 720.0f));
        cs = fma(cs, x2, (sv)(1.0f / 24.0f));
        cs = fma(cs, x2, (sv)(-0.5f));
        cs = fma(cs, x2, (sv)(1.0f));
        cs = clamp(cs, (sv)(cos(cmax)), (sv)(cos(CLS_PHASE_CONE0)));
        sv gg = pp.hg_g * 0.5f * (1.0f + cs) * sr->b; /* phase_closure_hg */
        sv dd = fmax(1.0f + gg * gg - 2.0f * gg * c, (sv)(1e-12f)); /* hg_rel */
        ar = ag = ab = (1.0f - gg * gg) / (dd * sqrt(dd));
    } else {
        /* phase_cone and phase_level (phase.cl): both cone levels at one angle */
        sv lf = clamp(lvl_a - 0.5f * scatter_log2(d2), 0.0f, (float)(CLS_PHASE_LEVELS - 1) - 1e-4f);
        /* the source's block (phase_closure), the same in every lane */
        const float rl = sr->b;
        const int blk = (int)rl;
        const float tb = rl - (float)blk;
        const int H = CLS_PHASE_N / 2;
        si back = c < 0.0f;
        sv u = sqrt(select(1.0f - c, 1.0f + c, back)) * (float)(H - 1);
        si i = min(SV_INT(u), H - 2);
        sv t = u - SV_FLOAT(i);
        si l = SV_INT(lf);
        sv tl = lf - SV_FLOAT(l);
        /* a lane at a time: entries i and i + 1 of a level are 8 adjacent
         * floats (r, g, b, 0 twice), one load a level; blend the levels, then
         * the samples, and gather the lanes' rgb into vectors */
        si o = 4 * (l * CLS_PHASE_N + select((si)(0), (si)(H), back) + i);
        __global const float *tb0 = tf + 4 * blk * CLS_PHASE_LEVELS * CLS_PHASE_N;
        __global const float *tb1 = tb0 + 4 * CLS_PHASE_LEVELS * CLS_PHASE_N;
        float4 res[SCATTER_LANES];
        for (int k = 0; k < SCATTER_LANES; ++k) {
            __global const float *e0 = tb0 + SV_LANE(o, k), *e1 = tb1 + SV_LANE(o, k);
            float8 m = mix(mix(vload8(0, e0), vload8(0, e0 + 4 * CLS_PHASE_N), SV_LANE(tl, k)),
                           mix(vload8(0, e1), vload8(0, e1 + 4 * CLS_PHASE_N), SV_LANE(tl, k)), tb);
            res[k] = mix(m.lo, m.hi, SV_LANE(t, k));
        }
        ar = SV_FROM_LANES(res, x);
        ag = SV_FROM_LANES(res, y);
        ab = SV_FROM_LANES(res, z);
        mq = SV_FROM_LANES(res, w);
    }
    /* coincident: no direction, isotropic */
    mq = select((sv)(0.0f), mq, far);
    ar = select((sv)(1.0f), ar, far);
    ag = select((sv)(1.0f), ag, far);
    ab = select((sv)(1.0f), ab, far);
    /* the kernel averaged over the source's cell (cls_shared.h) */
    const sv kc = CLS_CELL_K(pp.cell_k, fmin(inv, (sv)(1.0f / pp.a)), sr->k + a->hd);
    sv g = select((sv)(0.0f), ad * kc / fmax(d2, (sv)(pp.a2)), use);
    sv addr = g * ar * sr->cr;
    sv addg = g * ag * sr->cg;
    sv addb = g * ab * sr->cb;
    a->cr += addr;
    a->cg += addg;
    a->cb += addb;
    sv wl = CLS_LUM_R * addr + CLS_LUM_G * addg + CLS_LUM_B * addb;
    if (pp.lsum_form == CLS_LSUMF_PRINTED || hg) {
        /* the printed form: along L; the HG formula: the cap's centre w */
        const int printed = pp.lsum_form == CLS_LSUMF_PRINTED;
        a->lx += wl * (printed ? (sv)(lx) : wx);
        a->ly += wl * (printed ? (sv)(ly) : wy);
        a->lz += wl * (printed ? (sv)(lz) : wz);
    } else {
        /* The light arriving from the source's cell comes from the whole cap
         * of half-angle x around w: its mean direction is mp w + mq e, e the
         * unit vector across w towards L (the table's w: the cap's first
         * moment, cone_average in phase.c) and mp the mean cosine over the
         * cap, (1 + cos x) / 2. With w alone the cells' centres steer the
         * light towards the lattice's axes and shorten R at every order. */
        sv x2 = fmin(pp.a2 / fmax(d2, (sv)(1e-30f)), (sv)(CLS_CONE_MAX * CLS_CONE_MAX));
        sv mp = CLS_CAP_MEAN_COS(sv, x2);
        sv is = rsqrt(fmax(1.0f - c * c, (sv)(1e-12f)));
        sv kw = wl * (mp - mq * c * is), kl = wl * mq * is;
        a->lx += kw * wx + kl * lx;
        a->ly += kw * wy + kl * ly;
        a->lz += kw * wz + kl * lz;
    }
    a->lw += wl;
    a->pairs += select((si)(0), (si)(1), use);
}


static void scatter_orders_body(__global const float4 *pos, __global const float4 *lr,
                                __global const float4 *csrc, __global const float4 *aux,
                                __global const uint *cell_start,
                                __global const uint *cell_count,
                                __global const int4 *cell_coord,
                                __global const uint4 *cell_hash, const cls_grid g,
                                const cls_pass_params pp, __global const float4 *table,
                                __global float4 *co_out, __global float4 *lsum_out,
                                __global uint *pairs_out, __local scatter_tile *ts, const int hg,
                                const int direct)
{
    const int c = get_group_id(0);
    const int lid = get_local_id(0);
    const uint dstart = cell_start[c], dcount = cell_count[c];
    if (dcount == 0)
        return; /* the whole group leaves together */
    const int4 cc = cell_coord[c];
    const float lvl_a = log2(pp.a * (1.0f / CLS_PHASE_CONE0)); /* the level of a/d at d = 1 */
    const float gsrc = pp.sigma_e * pp.volume * CLS_INV_4PI;
    __global const float *tf = (__global const float *)table;
    /* The destination cell's box, widened by a margin for points that float
     * rounding binned across a face. */
    const float3 box_lo = (float3)(g.ox, g.oy, g.oz) + convert_float3(cc.xyz) * g.cell -
                          1e-3f * g.cell;
    const float3 box_hi = box_lo + 1.002f * g.cell;

    for (uint base = 0; base < dcount; base += CLS_WG_SCATTER) {
        /* the work-items with a destination in some lane (the rest only load) */
        const int computes = lid < SCATTER_WI && base + (uint)(lid * SCATTER_LANES) < dcount;
        if (direct && !computes)
            continue; /* nothing to load for the others */
        scatter_acc acc;
        {
            float px[SCATTER_LANES], py[SCATTER_LANES], pz[SCATTER_LANES], hd[SCATTER_LANES];
            int di[SCATTER_LANES];
            for (int k = 0; k < SCATTER_LANES; ++k) {
                uint e = base + (uint)(lid * SCATTER_LANES + k);
                int on = computes && e < dcount;
                float4 p = on ? pos[dstart + e] : (float4)(0.0f);
                px[k] = p.x;
                py[k] = p.y;
                pz[k] = p.z;
                hd[k] = 0.5f * pp.sigma_e * p.w;
                di[k] = on ? (int)(dstart + e) : -1;
            }
#if SCATTER_LANES == 1
            acc.px = px[0], acc.py = py[0], acc.pz = pz[0], acc.hd = hd[0], acc.di = di[0];
#elif SCATTER_LANES == 4
            acc.px = vload4(0, px), acc.py = vload4(0, py), acc.pz = vload4(0, pz);
            acc.hd = vload4(0, hd), acc.di = vload4(0, di);
#else
            acc.px = vload8(0, px), acc.py = vload8(0, py), acc.pz = vload8(0, pz);
            acc.hd = vload8(0, hd), acc.di = vload8(0, di);
#endif
        }
        acc.cr = acc.cg = acc.cb = (sv)(0.0f);
        acc.lx = acc.ly = acc.lz = acc.lw = (sv)(0.0f);
        acc.pairs = (si)(0);

        for (int dz = -pp.reach; dz <= pp.reach; ++dz)
        for (int dy = -pp.reach; dy <= pp.reach; ++dy)
        for (int dx = -pp.reach; dx <= pp.reach; ++dx) {
            int nx = cc.x + dx, ny = cc.y + dy, nz = cc.z + dz;
            if (nx < 0 || ny < 0 || nz < 0 || nx >= g.nx || ny >= g.ny || nz >= g.nz)
                continue;
            float gx = fmax(fabs((float)dx) - 1.0f, 0.0f), gy = fmax(fabs((float)dy) - 1.0f, 0.0f),
                  gz = fmax(fabs((float)dz) - 1.0f, 0.0f);
            if ((gx * gx + gy * gy + gz * gz) * g.cell * g.cell > pp.cutoff2)
                continue;
            const int nc = grid_find(g, cell_hash, (int3)(nx, ny, nz));
            if (nc < 0)
                continue; /* uniform over the group, like the tests above */
            const uint sstart = cell_start[nc], scount = cell_count[nc];
            /* direct: the sources straight from global memory, no tile, no
             * barrier (a kernel of its own, so that the branch is uniform) */
            for (uint j = 0; direct && j < scount; ++j) {
                const float4 ps = pos[sstart + j];
                /* A source beyond the cutoff from the whole destination cell
                 * meets none of its points: skip it (uniform). */
                float bx = fmax(fmax(box_lo.x - ps.x, ps.x - box_hi.x), 0.0f);
                float by = fmax(fmax(box_lo.y - ps.y, ps.y - box_hi.y), 0.0f);
                float bz = fmax(fmax(box_lo.z - ps.z, ps.z - box_hi.z), 0.0f);
                if (bx * bx + by * by + bz * bz > pp.cutoff2)
                    continue;
                const scatter_src sr = scatter_source(pos, lr, csrc, sstart + j, pp, gsrc, hg);
                scatter_pair(&sr, (int)(sstart + j), pp, tf, hg, lvl_a, &acc);
            }
            for (uint sb = 0; !direct && sb < scount; sb += CLS_WG_SCATTER) {
                barrier(CLK_LOCAL_MEM_FENCE);
                if (sb + (uint)lid < scount) {
                    const scatter_src sr = scatter_source(pos, lr, csrc, sstart + sb + (uint)lid,
                                                          pp, gsrc, hg);
                    ts->x[lid] = sr.x;
                    ts->y[lid] = sr.y;
                    ts->z[lid] = sr.z;
                    ts->k[lid] = sr.k;
                    ts->lx[lid] = sr.lx;
                    ts->ly[lid] = sr.ly;
                    ts->lz[lid] = sr.lz;
                    ts->b[lid] = sr.b;
                    ts->cr[lid] = sr.cr;
                    ts->cg[lid] = sr.cg;
                    ts->cb[lid] = sr.cb;
                }
                barrier(CLK_LOCAL_MEM_FENCE);
                if (computes) {
                    const uint m = min((uint)CLS_WG_SCATTER, scount - sb);
                    for (uint j = 0; j < m; ++j) {
                        /* A source beyond the cutoff from the whole destination
                         * cell meets none of its points: skip it (uniform). */
                        float bx = fmax(fmax(box_lo.x - ts->x[j], ts->x[j] - box_hi.x), 0.0f);
                        float by = fmax(fmax(box_lo.y - ts->y[j], ts->y[j] - box_hi.y), 0.0f);
                        float bz = fmax(fmax(box_lo.z - ts->z[j], ts->z[j] - box_hi.z), 0.0f);
                        if (bx * bx + by * by + bz * bz > pp.cutoff2)
                            continue;
                        const scatter_src sr = {ts->x[j],  ts->y[j],  ts->z[j],  ts->k[j],
                                                ts->lx[j], ts->ly[j], ts->lz[j], ts->b[j],
                                                ts->cr[j], ts->cg[j], ts->cb[j]};
                        scatter_pair(&sr, (int)(sstart + sb + j), pp, tf, hg, lvl_a, &acc);
                    }
                }
            }
        }
        if (computes) {
            for (int k = 0; k < SCATTER_LANES; ++k) {
                const int di = SV_LANE(acc.di, k);
                if (di < 0)
                    continue;
                /* Self-cell term, as in scatter_pass. */
                float3 self = aux[di].x * csrc[di].xyz;
                float3 co = (float3)(SV_LANE(acc.cr, k), SV_LANE(acc.cg, k), SV_LANE(acc.cb, k));
                co_out[di] = (float4)(co + self, 0.0f);
                const float3 sd = self_direction(pp, self, lr[di]);
                lsum_out[di] = (float4)(SV_LANE(acc.lx, k) + sd.x, SV_LANE(acc.ly, k) + sd.y,
                                        SV_LANE(acc.lz, k) + sd.z, SV_LANE(acc.lw, k) + lum3(self));
                pairs_out[di] = (uint)SV_LANE(acc.pairs, k);
            }
        }
    }
}

/* The four `orders` kernels: the phase table (CLS_PHASE_EVAL_TABLE, _ISO) or
 * the HG formula (CLS_PHASE_EVAL_HG), each with source tiles and without
 * them (direct, for cells of few points: scatter_orders_body). */
#define SCATTER_ORDERS_KERNEL(NAME, HG, DIRECT)                                                  \
    __kernel __attribute__((reqd_work_group_size(CLS_WG_SCATTER, 1, 1))) void NAME(             \
        __global const float4 *pos, __global const float4 *lr, __global const float4 *csrc,    \
        __global const float4 *aux, __global const uint *cell_start,                           \
        __global const uint *cell_count, __global const int4 *cell_coord,                      \
        __global const uint4 *cell_hash, const cls_grid g, const cls_pass_params pp,           \
        __global const float4 *table, __global float4 *co_out, __global float4 *lsum_out,      \
        __global uint *pairs_out)                                                              \
    {                                                                                          \
        __local scatter_tile ts;                                                               \
        scatter_orders_body(pos, lr, csrc, aux, cell_start, cell_count, cell_coord, cell_hash, \
                            g, pp, table, co_out, lsum_out, pairs_out, DIRECT ? NULL : &ts,    \
                            HG, DIRECT);                                                       \
    }
SCATTER_ORDERS_KERNEL(scatter_orders, 0, 0)
SCATTER_ORDERS_KERNEL(scatter_orders_direct, 0, 1)
SCATTER_ORDERS_KERNEL(scatter_orders_hg, 1, 0)
SCATTER_ORDERS_KERNEL(scatter_orders_hg_direct, 1, 1)
