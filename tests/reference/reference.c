/* The plain-C references of the kernels (reference.h). */
#include "reference.h"

#include <float.h>
#include <math.h>
#include <string.h>

/* ---------------------------------------------------------------- vectors */

double ref_dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

void ref_normalize3(double v[3])
{
    double l = sqrt(ref_dot3(v, v));
    v[0] /= l;
    v[1] /= l;
    v[2] /= l;
}

void ref_cross3(const double a[3], const double b[3], double o[3])
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

double ref_lum(const double v[3])
{
    return (double)CLS_LUM_R * v[0] + (double)CLS_LUM_G * v[1] + (double)CLS_LUM_B * v[2];
}

/* ---------------------------------------------------------------- phase tables */

double ref_table_theta(int i)
{
    const int H = CLS_PHASE_N / 2;
    int k = i < H ? i : i - H;
    double x = (double)k / (H - 1);
    return acos(i < H ? 1.0 - x * x : -1.0 + x * x);
}

/* Channels ch0 .. ch0 + nch - 1 of a level (3 is the table's cap moment). */
static void level_channels(const float *table, int level, double c, double *out, int ch0,
                           int nch)
{
    const int H = CLS_PHASE_N / 2;
    c = c > 1.0 ? 1.0 : c < -1.0 ? -1.0 : c;
    int back = c < 0.0;
    double u = sqrt(back ? 1.0 + c : 1.0 - c) * (H - 1);
    int i = (int)u;
    if (i > H - 2)
        i = H - 2;
    double t = u - i;
    const float *row = table + (size_t)4 * (CLS_PHASE_N * (size_t)level + (size_t)(back * H));
    for (int k = 0; k < nch; ++k) {
        double a = row[4 * i + ch0 + k], b = row[4 * (i + 1) + ch0 + k];
        out[k] = a + (b - a) * t;
    }
}

void ref_phase_level(const float *table, int level, double c, double out[3])
{
    level_channels(table, level, c, out, 0, 3);
}

static void cone_channels(const float *table, double c, double cone, double *out, int ch0,
                          int nch)
{
    double lf = log2(cone / (double)CLS_PHASE_CONE0);
    double top = (double)(CLS_PHASE_LEVELS - 1) - 1e-4;
    lf = lf < 0.0 ? 0.0 : lf > top ? top : lf;
    int l = (int)lf;
    double t = lf - l;
    level_channels(table, l, c, out, ch0, nch);
    if (l + 1 >= CLS_PHASE_LEVELS || t == 0.0)
        return;
    double b[3];
    level_channels(table, l + 1, c, b, ch0, nch);
    for (int k = 0; k < nch; ++k)
        out[k] += (b[k] - out[k]) * t;
}

void ref_phase_cone(const float *table, double c, double cone, double out[3])
{
    cone_channels(table, c, cone, out, 0, 3);
}

void ref_phase_cone_hg(double g, double c, double cone, double out[3])
{
    double lo = (double)CLS_PHASE_CONE0, hi = lo * (1 << (CLS_PHASE_LEVELS - 1));
    cone = cone < lo ? lo : cone > hi ? hi : cone;
    c = c > 1.0 ? 1.0 : c < -1.0 ? -1.0 : c;
    double gc = g * 0.5 * (1.0 + cos(cone)), d = 1.0 + gc * gc - 2.0 * gc * c;
    out[0] = out[1] = out[2] = (1.0 - gc * gc) / (d * sqrt(d));
}

void ref_phase_eval(const float *table, int eval, double g, double c, double cone,
                    double out[3])
{
    if (eval == CLS_PHASE_EVAL_HG)
        ref_phase_cone_hg(g, c, cone, out);
    else
        ref_phase_cone(table, c, cone, out);
}

double ref_phase_rlevel(double r)
{
    const double e = 1.0 - (r < 0.0 ? 0.0 : r > 1.0 ? 1.0 : r);
    const double e1 = (double)CLS_PHASE_EPS1, x = (double)CLS_PHASE_EPSX;
    const double top = CLS_PHASE_RLEVELS - 2, emax = e1 * pow(x, CLS_PHASE_RLEVELS - 3);
    double lv = e <= e1 ? e / e1 : e <= emax ? 1.0 + log(e / e1) / log(x) : top + (e - emax) / (1.0 - emax);
    double hi = (double)(CLS_PHASE_RLEVELS - 1) - 1e-4;
    return lv < 0.0 ? 0.0 : lv > hi ? hi : lv;
}

void ref_phase_closure(const float *table, int eval, double g, double c, double cone, double r,
                       double out[3])
{
    if (eval == CLS_PHASE_EVAL_HG) {
        ref_phase_cone_hg(g * (r < 0.0 ? 0.0 : r > 1.0 ? 1.0 : r), c, cone, out);
        return;
    }
    const double rl = ref_phase_rlevel(r);
    const int b = (int)rl;
    const double t = rl - b;
    const size_t blk = (size_t)4 * CLS_PHASE_LEVELS * CLS_PHASE_N;
    ref_phase_cone(table + b * blk, c, cone, out);
    if (t == 0.0)
        return;
    double o2[3];
    ref_phase_cone(table + (b + 1) * blk, c, cone, o2);
    for (int ch = 0; ch < 3; ++ch)
        out[ch] += (o2[ch] - out[ch]) * t;
}

double ref_phase_cap_moment(const float *table, double c, double cone, double r)
{
    const double rl = ref_phase_rlevel(r);
    const int b = (int)rl;
    const double t = rl - b;
    const size_t blk = (size_t)4 * CLS_PHASE_LEVELS * CLS_PHASE_N;
    double m, m2;
    cone_channels(table + b * blk, c, cone, &m, 3, 1);
    if (t == 0.0)
        return m;
    cone_channels(table + (b + 1) * blk, c, cone, &m2, 3, 1);
    return m + (m2 - m) * t;
}

/* Each half has c = +-(1 - x^2) with the value linear in x = u / (H - 1) on
 * every entry interval, so each half is the integral of f(x) x dx over [0, 1],
 * which Simpson's rule integrates exactly interval by interval (f x is
 * quadratic there). */
double ref_table_integral(const float *row, int ch)
{
    const int H = CLS_PHASE_N / 2;
    double sum = 0;
    for (int half = 0; half < 2; ++half) {
        const float *r = row + 4 * (size_t)(half * H);
        for (int i = 0; i < H - 1; ++i) {
            double x0 = (double)i / (H - 1), x1 = (double)(i + 1) / (H - 1), xm = 0.5 * (x0 + x1);
            double f0 = r[4 * i + ch], f1 = r[4 * (i + 1) + ch], fm = 0.5 * (f0 + f1);
            sum += (x1 - x0) / 6.0 * (f0 * x0 + 4.0 * fm * xm + f1 * x1);
        }
    }
    return sum;
}

/* ---------------------------------------------------------------- grids */

cls_grid ref_node_grid(double ox, double oy, double oz, double cell, int nx, int ny, int nz)
{
    cls_grid g;
    g.ox = (float)ox;
    g.oy = (float)oy;
    g.oz = (float)oz;
    g.cell = (float)cell;
    g.inv_cell = (float)(1.0 / cell);
    g.nx = nx;
    g.ny = ny;
    g.nz = nz;
    g.ncells = nx * ny * nz;
    g.hash_mask = 0;
    return g;
}

void ref_trilinear4(const cls_grid *g, const float *grid4, const double p[3], double out[4])
{
    double u[3], t[3];
    int i[3];
    const double o[3] = {g->ox, g->oy, g->oz};
    for (int c = 0; c < 3; ++c) {
        u[c] = (p[c] - o[c]) * (double)g->inv_cell;
        double f = floor(u[c]);
        i[c] = (int)f;
        t[c] = u[c] - f;
    }
    out[0] = out[1] = out[2] = out[3] = 0.0;
    for (int k = 0; k < 8; ++k) {
        int j[3] = {i[0] + (k & 1), i[1] + ((k >> 1) & 1), i[2] + ((k >> 2) & 1)};
        if (j[0] < 0 || j[1] < 0 || j[2] < 0 || j[0] >= g->nx || j[1] >= g->ny || j[2] >= g->nz)
            continue;
        double w = ((k & 1) ? t[0] : 1.0 - t[0]) * ((k & 2) ? t[1] : 1.0 - t[1]) *
                   ((k & 4) ? t[2] : 1.0 - t[2]);
        const float *v = grid4 + 4 * (size_t)((j[2] * g->ny + j[1]) * g->nx + j[0]);
        for (int c = 0; c < 4; ++c)
            out[c] += w * v[c];
    }
}

/* ---------------------------------------------------------------- binning */

int ref_bin_cell(const cls_grid *g, const float *p, double face_tol, int want[3], int lo[3],
                 int hi[3])
{
    const double o[3] = {g->ox, g->oy, g->oz};
    const int dims[3] = {g->nx, g->ny, g->nz};
    int border = 0;
    for (int a = 0; a < 3; ++a) {
        double u = ((double)p[a] - o[a]) * (double)g->inv_cell;
        int l = (int)floor(u - face_tol), h = (int)floor(u + face_tol);
        int f = (int)floor(u);
        lo[a] = l < 0 ? 0 : l >= dims[a] ? dims[a] - 1 : l;
        hi[a] = h < 0 ? 0 : h >= dims[a] ? dims[a] - 1 : h;
        want[a] = f < 0 ? 0 : f >= dims[a] ? dims[a] - 1 : f;
        border |= lo[a] != hi[a];
    }
    return border;
}

/* ---------------------------------------------------------------- scattering pass */

/* A few ulps of 1: the error of the kernel's float dot(L, w) near |c| = 1. */
#define COS_ULPS (4.0 * FLT_EPSILON)

/* `orders`: the mean direction of the light a source cell sends through the
 * cap of half-angle cone around wd (kernels/scatter.cl): (1 + cos x) / 2
 * along wd plus the table's cap moment towards L. */
static void cap_direction(const float *table, const double L[3], const double wd[3], double cth,
                          double cone, double R, double out[3])
{
    cth = cth > 1.0 ? 1.0 : cth < -1.0 ? -1.0 : cth;
    const double x = fmin(cone, (double)CLS_CONE_MAX);
    const double mq = ref_phase_cap_moment(table, cth, cone, R);
    const double is = 1.0 / sqrt(fmax(1.0 - cth * cth, 1e-12));
    const double kw = 0.5 * (1.0 + cos(x)) - mq * cth * is, kl = mq * is;
    for (int c = 0; c < 3; ++c)
        out[c] = kw * wd[c] + kl * L[c];
}

uint32_t ref_scatter_point(const ref_pass *p, int i, double co_out[3], double ls_out[4],
                           ref_scatter_bounds *b)
{
    const cls_pass_params *pp = p->pp;
    const double sigma = pp->sigma_e, eps = pp->eps, cut2 = pp->cutoff2;
    const double vol = pp->volume, a = pp->a, a2 = pp->a2;
    const int orders = pp->mode == CLS_MODE_ORDERS, printed = pp->lsum_form == CLS_LSUMF_PRINTED;
    const float *pd = p->pos4 + 4 * (size_t)i;
    double co[3] = {0, 0, 0}, ls[4] = {0, 0, 0, 0};
    uint32_t pairs = 0;
    if (b)
        memset(b, 0, sizeof *b);
    for (int j = 0; j < p->n; ++j) {
        if (j == i)
            continue;
        const float *ps = p->pos4 + 4 * (size_t)j, *lsrc = p->lr4 + 4 * (size_t)j;
        const float *cs = p->c4 + 4 * (size_t)j;
        double w[3] = {(double)pd[0] - ps[0], (double)pd[1] - ps[1], (double)pd[2] - ps[2]};
        double d2 = ref_dot3(w, w);
        /* A pair whose distance is within 1e-5 (relative) of the cutoff, or
         * whose Ad is within 1e-5 of eps, may go either way in float. */
        int border = b && fabs(d2 - cut2) <= 2e-5 * cut2;
        if (d2 > cut2 && !border)
            continue;
        double d = sqrt(d2);
        double ad = exp(-d * 0.5 * ((double)ps[3] + pd[3]) * sigma);
        border |= b && fabs(ad - eps) <= 1e-5 * eps;
        int in = d2 <= cut2 && ad >= eps;
        if (!in && !border)
            continue;
        double am[3] = {1, 1, 1}, dam[3] = {0, 0, 0}, wd[3] = {w[0], w[1], w[2]};
        const double R = lsrc[3];
        const double L[3] = {lsrc[0], lsrc[1], lsrc[2]};
        if (d > 0.0) {
            for (int c = 0; c < 3; ++c)
                wd[c] /= d;
            double cone = a / d; /* as kernels/scatter.cl: ~ the half-angle */
            double cth = ref_dot3(L, wd), lo3[3], hi3[3];
            /* `orders`: the source's light an HG lobe of mean cosine R (cls_shared.h) */
#define REF_PHASE(cc, out) \
    (orders ? ref_phase_closure(p->table, pp->phase_eval, pp->hg_g, (cc), cone, R, (out)) \
            : ref_phase_eval(p->table, pp->phase_eval, pp->hg_g, (cc), cone, (out)))
            REF_PHASE(cth, am);
            if (b) {
                /* The kernel's float cos(theta) is good to a few ulps of 1 only:
                 * near the forward direction acos() then moves theta by
                 * dc / sin(theta), and where the table is steep (up to 2% an
                 * entry) that moves the phase value. dam bounds that change. */
                REF_PHASE(cth - COS_ULPS, lo3);
                REF_PHASE(cth + COS_ULPS, hi3);
#undef REF_PHASE
                for (int c = 0; c < 3; ++c)
                    dam[c] = fmax(fabs(lo3[c] - am[c]), fabs(hi3[c] - am[c]));
            }
        }
        double blend[3], dir[3], tco[3], tdir;
        for (int c = 0; c < 3; ++c) {
            blend[c] = orders ? am[c] : am[c] * R + (1.0 - R);
            dir[c] = printed ? L[c] : wd[c];
        }
        double dtilt[3] = {0, 0, 0}; /* the change of dir that the float cos allows */
        if (orders && !printed && pp->phase_eval != CLS_PHASE_EVAL_HG && d > 0.0) {
            const double cth = ref_dot3(L, wd);
            cap_direction(p->table, L, wd, cth, a / d, R, dir);
            for (int k = -1; b && k <= 1; k += 2) {
                double o[3];
                cap_direction(p->table, L, wd, cth + k * COS_ULPS, a / d, R, o);
                for (int c = 0; c < 3; ++c)
                    dtilt[c] = fmax(dtilt[c], fabs(o[c] - dir[c]));
            }
        }
        double dco[3], ddir; /* the change that dam allows */
        if (orders) {
            /* the kernel averaged over the source's cell (cls_shared.h) */
            double geom = sigma * ps[3] * vol / (4.0 * REF_PI) / fmax(d2, a2) *
                          CLS_CELL_K((double)pp->cell_k, d > 0.0 ? fmin(1.0 / d, 1.0 / a) : 0.0,
                                     0.5 * ((double)ps[3] + pd[3]) * sigma);
            for (int c = 0; c < 3; ++c) {
                tco[c] = ad * geom * blend[c] * cs[c];
                dco[c] = ad * geom * dam[c] * cs[c];
            }
            tdir = ref_lum(tco);
            ddir = ref_lum(dco);
        } else {
            for (int c = 0; c < 3; ++c) {
                tco[c] = ad * blend[c] * cs[c];
                dco[c] = ad * R * dam[c] * cs[c];
            }
            tdir = ad * (ref_lum(am) * R + (1.0 - R));
            ddir = ad * R * ref_lum(dam);
        }
        if (b && border) {
            b->borderline++;
            for (int c = 0; c < 3; ++c) {
                b->slack_co[c] += fabs(tco[c]);
                b->slack_ls[c] += fabs(tdir * dir[c]);
            }
            b->slack_ls[3] += orders ? fabs(tdir) : 0.0;
            b->pairs_hi++;
        } else if (b) {
            b->pairs_lo++;
            b->pairs_hi++;
        }
        if (!in)
            continue;
        pairs++;
        if (b) {
            for (int c = 0; c < 3; ++c) {
                b->cond_co[c] += dco[c];
                b->cond_ls[c] += ddir * fabs(dir[c]) + fabs(tdir) * dtilt[c];
                b->co_mag[c] += fabs(tco[c]);
            }
            b->cond_ls[3] += orders ? ddir : 0.0;
            b->ls_mag += fabs(tdir);
        }
        for (int c = 0; c < 3; ++c) {
            co[c] += tco[c];
            ls[c] += tdir * dir[c];
        }
        if (orders)
            ls[3] += tdir;
    }
    if (orders) {
        /* The self-cell term (cls_shared.h) of the point's own light. */
        double f = CLS_SELF_TERM(sigma * pd[3] * (double)pp->h), self[3];
        for (int c = 0; c < 3; ++c) {
            self[c] = f * p->c4[4 * (size_t)i + c];
            co[c] += self[c];
            if (b)
                b->co_mag[c] += self[c];
        }
        ls[3] += ref_lum(self);
        /* its direction: the point's own L, mean cosine R chi_1 (scatter.cl) */
        const float *ld = p->lr4 + 4 * (size_t)i;
        const double g1[3] = {pp->g1_r, pp->g1_g, pp->g1_b};
        const double sg[3] = {self[0] * g1[0], self[1] * g1[1], self[2] * g1[2]};
        for (int c = 0; c < 3; ++c)
            ls[c] += ref_lum(sg) * ld[3] * ld[c];
    }
    memcpy(co_out, co, sizeof co);
    memcpy(ls_out, ls, sizeof ls);
    return pairs;
}

/* ---------------------------------------------------------------- pass update */

void ref_update_point(int mode, const float ci[4], const float co[4], const float ls[4],
                      const float lr[4], const float lacc[4], double ci_out[3],
                      double lr_out[4], double lacc_out[4])
{
    const float *s = ls, *v = lr;
    double len = sqrt((double)s[0] * s[0] + (double)s[1] * s[1] + (double)s[2] * s[2]);
    double R = v[3];
    if (mode == CLS_MODE_ORDERS)
        lr_out[3] = s[3] > 0 ? fmin(len / s[3], 1.0) : R;
    else
        lr_out[3] = R - R * exp(-len); /* Eq 1 */
    for (int a = 0; a < 3; ++a) {
        lr_out[a] = len > 0 ? s[a] / len : v[a];
        ci_out[a] = fmin((double)ci[a] + co[a], (double)CLS_LIGHT_MAX);
    }
    for (int a = 0; a < 4; ++a)
        lacc_out[a] = mode == CLS_MODE_ORDERS ? (double)lacc[a] + s[a] : (double)lacc[a];
}

/* ---------------------------------------------------------------- direct light */

double ref_direct(const cls_grid *g, const float *ga, const float *p4, const double dir[3],
                  double sigma, double step, int steps_force, double *ratio)
{
    const double p[3] = {p4[0], p4[1], p4[2]};
    const float lo[3] = {g->ox, g->oy, g->oz};
    const int nn[3] = {g->nx, g->ny, g->nz};
    double len = INFINITY;
    for (int a = 0; a < 3; ++a) {
        if (dir[a] == 0.0)
            continue;
        double hi = (float)(lo[a] + (float)(nn[a] - 1) * g->cell); /* as the kernel, in float */
        double t = ((dir[a] > 0 ? hi : lo[a]) - p[a]) / dir[a];
        len = fmin(len, t);
    }
    len = fmax(0.0, len);
    *ratio = len / step;
    /* full steps and a last, shorter one; steps_force overrides the count of
     * full steps (where len / step is at an integer and float can tip it) */
    int full = steps_force ? steps_force : (int)(len / step);
    double rest = len - step * full, tau = 0, v[4], q[3];
    ref_trilinear4(g, ga, p, v);
    double prev = v[0];
    for (int k = 1; k <= full; ++k) {
        for (int a = 0; a < 3; ++a)
            q[a] = p[a] + dir[a] * step * k;
        ref_trilinear4(g, ga, q, v);
        tau += 0.5 * (prev + v[0]) * step;
        prev = v[0];
    }
    if (rest > 0) {
        for (int a = 0; a < 3; ++a)
            q[a] = p[a] + dir[a] * len;
        ref_trilinear4(g, ga, q, v);
        tau += 0.5 * (prev + v[0]) * rest;
    }
    return exp(-sigma * tau);
}

/* ---------------------------------------------------------------- resampling */

double ref_resample_node(const cls_grid *g, int ix, int iy, int iz, int n, const float *pos,
                         const float *ci, const float *cd, const float *lr, double wa[4],
                         double wb[4], double wc[4], double *weight_err)
{
    /* the node position in float, as the kernel computes it */
    const float xf[3] = {g->ox + (float)ix * g->cell, g->oy + (float)iy * g->cell,
                         g->oz + (float)iz * g->cell};
    const double h = g->cell;
    double ws = 0, ds = 0, cds = 0, rs = 0, cos_[3] = {0, 0, 0}, ls[3] = {0, 0, 0};
    double dws = 0; /* bound on the float error of the weights, summed */
    for (int i = 0; i < n; ++i) {
        double t[3];
        for (int a = 0; a < 3; ++a)
            t[a] = 1.0 - fabs((double)pos[4 * i + a] - xf[a]) * (double)g->inv_cell;
        if (!(t[0] > 0 && t[1] > 0 && t[2] > 0))
            continue;
        double w = t[0] * t[1] * t[2], wd = w * pos[4 * i + 3];
        /* The kernel's node position and |p - x| carry an ulp or two of the
         * coordinate (FMA contraction or not), which is ulp * inv_cell
         * absolute on each tent factor: large relative to a tent near its
         * edge. */
        double dt = 4.0 * FLT_EPSILON * (fabs(xf[0]) + fabs(xf[1]) + fabs(xf[2]) + h) *
                    (double)g->inv_cell;
        dws += dt * (t[1] * t[2] + t[0] * t[2] + t[0] * t[1]);
        ws += w;
        /* every field premultiplied by the density (resample.cl) */
        ds += wd;
        cds += wd * cd[i];
        rs += wd * lr[4 * i + 3];
        for (int a = 0; a < 3; ++a) {
            cos_[a] += wd * fmax((double)ci[4 * i + a] - cd[i], 0.0);
            ls[a] += wd * lr[4 * i + a];
        }
    }
    double sc = ds > 1.0 ? 1.0 / ds : 1.0;
    /* w: the density field's "no distance" (one spacing outside, field.cl) */
    const double a4[4] = {ds * sc, cds * sc, rs * sc, (double)g->cell};
    const double b4[4] = {cos_[0] * sc, cos_[1] * sc, cos_[2] * sc, 0};
    const double c4[4] = {ls[0] * sc, ls[1] * sc, ls[2] * sc, 0};
    memcpy(wa, a4, sizeof a4);
    memcpy(wb, b4, sizeof b4);
    memcpy(wc, c4, sizeof c4);
    *weight_err = dws;
    return ws;
}

/* ---------------------------------------------------------------- the ray march */

void ref_march_camera(cls_march_params *mp, const double eye[3], const double target[3],
                      double yfov_deg, int w, int h)
{
    double fwd[3] = {target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]};
    double upv[3] = {0, 1, 0}, right[3], up[3];
    ref_normalize3(fwd);
    ref_cross3(fwd, upv, right);
    ref_normalize3(right);
    ref_cross3(right, fwd, up);
    double th = tan(0.5 * yfov_deg * REF_PI / 180.0), aspect = (double)w / h;
    mp->ex = (float)eye[0]; mp->ey = (float)eye[1]; mp->ez = (float)eye[2];
    mp->rx = (float)(right[0] * th * aspect); mp->ry = (float)(right[1] * th * aspect);
    mp->rz = (float)(right[2] * th * aspect);
    mp->ux = (float)(up[0] * th); mp->uy = (float)(up[1] * th); mp->uz = (float)(up[2] * th);
    mp->fx = (float)fwd[0]; mp->fy = (float)fwd[1]; mp->fz = (float)fwd[2];
    mp->width = w;
    mp->height = h;
}

typedef struct msample {
    double sigma, direct[3], mie[3], iso[3];
} msample;

/* march_sample: extinction and the three emitted terms at p. */
static msample ref_march_sample(const ref_march_case *m, const double p[3],
                                const double to_eye[3], const double am_sun[3])
{
    const cls_march_params *mp = &m->mp;
    double a[4], b[4], c[4];
    ref_trilinear4(&m->g, m->ga, p, a);
    ref_trilinear4(&m->g, m->gb, p, b);
    ref_trilinear4(&m->g, m->gc, p, c);
    /* premultiplied fields: A = (D, D Cd, D R), B = D Co, C = D L */
    msample s;
    s.sigma = mp->sigma_e * a[0];
    double k = mp->sigma_e / (4.0 * REF_PI);
    double ll = sqrt(ref_dot3(c, c));
    double r = a[0] > 0 && ll > 0 ? fmin(fmax(a[2] / a[0], 0.0), 1.0) : 0.0;
    double am[3] = {1, 1, 1};
    if (ll > 0) {
        double l[3] = {c[0] / ll, c[1] / ll, c[2] / ll};
        if (mp->resultant_cone) /* `orders`: the closure of cls_shared.h */
            ref_phase_closure(m->table, mp->phase_eval, mp->hg_g, ref_dot3(l, to_eye),
                              (double)CLS_PHASE_CONE0, r, am);
        else
            ref_phase_eval(m->table, mp->phase_eval, mp->hg_g, ref_dot3(l, to_eye),
                           mp->scatter_cone, am);
    }
    const double sun[3] = {mp->sun_r, mp->sun_g, mp->sun_b};
    for (int ch = 0; ch < 3; ++ch) {
        s.direct[ch] = k * mp->mie_scale * am_sun[ch] * a[1] * sun[ch];
        s.mie[ch] = k * mp->mie_scale * am[ch] * r * b[ch] * sun[ch];
        s.iso[ch] = k * mp->iso_scale * (mp->resultant_cone ? am[ch] : 1.0) * (1.0 - r) * b[ch] *
                    sun[ch];
    }
    return s;
}

int ref_march_pixel(const ref_march_case *m, int px, int py, int steps_delta, double tau_stop,
                    double out[16], double *ratio, double *max_tau)
{
    const cls_march_params *mp = &m->mp;
    const cls_grid *g = &m->g;
    /* camera_ray (ray.cl) */
    double sx = 2.0 * (px + 0.5) / mp->width - 1.0, sy = 1.0 - 2.0 * (py + 0.5) / mp->height;
    double rd[3] = {mp->fx + sx * mp->rx + sy * mp->ux, mp->fy + sx * mp->ry + sy * mp->uy,
                    mp->fz + sx * mp->rz + sy * mp->uz};
    ref_normalize3(rd);
    const double eye[3] = {mp->ex, mp->ey, mp->ez};
    const double to_eye[3] = {-rd[0], -rd[1], -rd[2]};
    const double sund[3] = {mp->sx, mp->sy, mp->sz};
    double am_sun[3];
    ref_phase_eval(m->table, mp->phase_eval, mp->hg_g, ref_dot3(sund, to_eye),
                   (double)CLS_PHASE_CONE0, am_sun);
    /* grid_clip (ray.cl): the slab test */
    const float lo[3] = {g->ox, g->oy, g->oz};
    const int nn[3] = {g->nx, g->ny, g->nz};
    double tmin = 0.0, tmax = INFINITY;
    for (int a = 0; a < 3; ++a) {
        double hi = (float)(lo[a] + (float)(nn[a] - 1) * g->cell); /* as the kernel, in float */
        double inv = 1.0 / rd[a];
        double t0 = (lo[a] - eye[a]) * inv, t1 = (hi - eye[a]) * inv;
        double tn = fmin(t0, t1), tf = fmax(t0, t1);
        if (isnan(tn)) tn = -INFINITY;
        if (isnan(tf)) tf = INFINITY;
        tmin = fmax(tmin, tn);
        tmax = fmin(tmax, tf);
    }
    double direct[3] = {0, 0, 0}, mie[3] = {0, 0, 0}, iso[3] = {0, 0, 0}, trans = 1.0;
    int taken = 0;
    *ratio = 0;
    *max_tau = 0;
    if (tmax > tmin) {
        *ratio = (tmax - tmin) / mp->step;
        /* full steps and a last, shorter one; steps_delta shifts the count of
         * full steps where the span is at an integer number of them */
        int full = (int)((tmax - tmin) / mp->step) + steps_delta;
        if (full < 0)
            full = 0;
        double rest = (tmax - tmin) - mp->step * full;
        int steps = full + (rest > 0);
        double tau = 0.0, p[3];
        for (int a = 0; a < 3; ++a)
            p[a] = eye[a] + rd[a] * tmin;
        msample prev = ref_march_sample(m, p, to_eye, am_sun);
        for (int k = 1; k <= steps; ++k) {
            double dt = k <= full ? mp->step : rest;
            for (int a = 0; a < 3; ++a)
                p[a] = eye[a] + rd[a] * (k <= full ? tmin + mp->step * k : tmax);
            msample cur = ref_march_sample(m, p, to_eye, am_sun);
            double tau1 = tau + 0.5 * (prev.sigma + cur.sigma) * dt;
            double T0 = exp(-tau), T1 = exp(-tau1);
            for (int ch = 0; ch < 3; ++ch) {
                direct[ch] += 0.5 * dt * (prev.direct[ch] * T0 + cur.direct[ch] * T1);
                mie[ch] += 0.5 * dt * (prev.mie[ch] * T0 + cur.mie[ch] * T1);
                iso[ch] += 0.5 * dt * (prev.iso[ch] * T0 + cur.iso[ch] * T1);
            }
            tau = tau1;
            prev = cur;
            taken = k;
            if (tau > tau_stop)
                break;
        }
        trans = exp(-tau);
        *max_tau = tau;
    }
    double alpha = 1.0 - trans;
    const double sky[3] = {mp->sky_r, mp->sky_g, mp->sky_b};
    for (int ch = 0; ch < 3; ++ch) {
        double amb = sky[ch] * alpha;
        out[ch] = direct[ch] + mie[ch] + iso[ch] + amb;
        out[4 + ch] = direct[ch];
        out[7 + ch] = mie[ch];
        out[10 + ch] = iso[ch];
        out[13 + ch] = amb;
    }
    out[3] = alpha;
    return taken;
}
