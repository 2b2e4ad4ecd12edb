/* Stage 2 (§4): direct light, binning, and the scattering passes. */
#include "device.h"
#include "phase.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct solve_bufs {
    cls__buf pos, posq, lr, lrq, ci, ciq, cd, c[2], lsum, lacc, pairs, table, zero4, sums;
    cls__volume vol;
    cls__bins bins;
} solve_bufs;

static void release_all(cls_context *ctx, solve_bufs *b)
{
    cls__buf *list[] = {&b->pos, &b->posq, &b->lr, &b->lrq, &b->ci, &b->ciq, &b->cd,
                        &b->c[0], &b->c[1], &b->lsum, &b->lacc, &b->pairs, &b->table, &b->zero4, &b->sums};
    for (size_t i = 0; i < sizeof list / sizeof list[0]; ++i)
        cls__buf_release(ctx, list[i]);
    cls__volume_release(ctx, &b->vol);
    cls__bins_release(ctx, &b->bins);
}

static int cmp_f(const void *a, const void *b)
{
    float x = *(const float *)a, y = *(const float *)b;
    return (x > y) - (x < y);
}

double cls__median_f(float *v, size_t n)
{
    if (n == 0)
        return 0;
    qsort(v, n, sizeof *v, cmp_f);
    return v[n / 2];
}

static int finite3(const double v[3])
{
    return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]);
}

cls_status cls__sun_direction(const double given[3], double out[3])
{
    double v[3] = {given[0], given[1], given[2]};
    double len = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (!finite3(v) || !(len > 1e-12))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "--sun-dir: (%g, %g, %g) is not a direction (zero length or not finite)",
                         v[0], v[1], v[2]);
    for (int c = 0; c < 3; ++c)
        out[c] = v[c] / len;
    return CLS_OK;
}

cls_status cls__solve_settings_why(const cls_points *pts, const cls_solve_options *o,
                                   cls_pass_params *pp, double *cutoff, double *d_min,
                                   char *why, size_t why_cap);

/* Derived solve settings; shared with the benchmark's reference loop. The _why
 * form also gives the density that sized the cutoff and the rule in words. */
cls_status cls__solve_settings(const cls_points *pts, const cls_solve_options *o,
                               cls_pass_params *pp, double *cutoff)
{
    return cls__solve_settings_why(pts, o, pp, cutoff, NULL, NULL, 0);
}

cls_status cls__solve_settings_why(const cls_points *pts, const cls_solve_options *o,
                                   cls_pass_params *pp, double *cutoff, double *d_min,
                                   char *why, size_t why_cap)
{
    double lo[3], hi[3], size = 0;
    cls__points_bounds(pts, lo, hi);
    for (int c = 0; c < 3; ++c)
        size = fmax(size, hi[c] - lo[c]);
    size = fmax(size, pts->spacing);
    double sigma = 12.0 / size;
    if (o->sigma_e_rel != 0.0) {
        if (!(o->sigma_e_rel > 0) || !isfinite(o->sigma_e_rel))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "--sigma-e: relative value %g must be > 0",
                             o->sigma_e_rel);
        sigma = o->sigma_e_rel / size;
    } else if (o->sigma_e != 0.0) {
        if (!(o->sigma_e > 0) || !isfinite(o->sigma_e))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "--sigma-e: %g must be a positive, finite extinction", o->sigma_e);
        sigma = o->sigma_e;
    }
    double eps = o->eps == 0.0 ? 0.05 : o->eps;
    if (!(eps > 0.0 && eps < 1.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "--eps: %g must lie in (0, 1)", eps);
    double dmin = o->d_min;
    const char *dwhy = "given (--d-min)";
    if (dmin == 0.0) {
        dwhy = "the median density";
        /* The median density: soft edges and noise make the smallest density
         * tiny, and a cutoff sized for it would reach across the cloud while
         * the thin points it serves carry little light (sigma_s = sigma_e D). */
        float *tmp = malloc(pts->n * sizeof *tmp);
        if (!tmp)
            return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "solve: out of host memory");
        memcpy(tmp, pts->d, pts->n * sizeof *tmp);
        dmin = cls__median_f(tmp, pts->n);
        free(tmp);
        /* Mostly empty: size the cutoff for the densest points instead; an
         * all-zero cloud scatters nothing and any cutoff will do. */
        if (!(dmin > 0)) {
            dmin = 0;
            for (size_t i = 0; i < pts->n; ++i)
                dmin = fmax(dmin, pts->d[i]);
            if (!(dmin > 0))
                dmin = 1;
            dwhy = "the largest density (the median is 0)";
        }
    }
    if (!(dmin > 0.0 && dmin <= 1.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "--d-min: %g must lie in (0, 1]", dmin);
    double rc = -log(eps) / (sigma * dmin);
    /* The cutoff never needs to reach beyond the cloud's diagonal. */
    double diag = size * 1.7321 + pts->spacing;
    if (why)
        snprintf(why, why_cap, "r_c = -ln(eps %g) / (sigma_e %.4g x D_min %.3g, %s)%s", eps,
                 sigma, dmin, dwhy, rc > diag ? ", capped at the cloud's diagonal" : "");
    rc = fmin(rc, diag);
    if (d_min)
        *d_min = dmin;
    double h = pts->spacing;
    double a = cbrt(3.0 / (4.0 * M_PI)) * h;
    memset(pp, 0, sizeof *pp);
    pp->sigma_e = (float)sigma;
    pp->eps = (float)eps;
    pp->cutoff2 = (float)(rc * rc);
    pp->volume = (float)(h * h * h);
    pp->a = (float)a;
    pp->a2 = (float)(a * a);
    pp->mode = o->iteration == CLS_ITER_THESIS ? CLS_MODE_THESIS : CLS_MODE_ORDERS;
    pp->lsum_form = o->lsum == CLS_LSUM_PRINTED ? CLS_LSUMF_PRINTED : CLS_LSUMF_ARRIVING;
    pp->n = (cls_int)pts->n;
    *cutoff = rc;
    return CLS_OK;
}

static cls_status permute(cls_context *ctx, const cls__buf *src, const cls__buf *order, int n,
                          cls__buf *dst, const char *what)
{
    cls_status s = cls__buf_create(ctx, dst, (size_t)n * 16, NULL, what);
    if (s == CLS_OK)
        s = cls__set_args(ctx, CLS_K_PERMUTE4, sizeof(cl_mem), &src->mem, sizeof(cl_mem),
                          &order->mem, sizeof(int), &n, sizeof(cl_mem), &dst->mem, (size_t)0);
    if (s == CLS_OK)
        s = cls__run1d(ctx, CLS_K_PERMUTE4, (size_t)n, 0);
    return s;
}

cls_status cls_solve(cls_context *ctx, cls_points *pts, const cls_solve_options *opt,
                     cls_solve_stats *stats)
{
    cls__clear_error();
    if (!ctx || !pts)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_solve: NULL argument");
    if (!ctx->k[CLS_K_MARCH])
        return cls__fail(CLS_ERROR_BUILD_PROGRAM, "cls_solve: the context's kernels did not build");
    cls_solve_options zero = {0};
    const cls_solve_options *o = opt ? opt : &zero;
    if (o->cells_per_cutoff < 0 || o->cells_per_cutoff > 8)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cells_per_cutoff: %d must lie in 0..8",
                         o->cells_per_cutoff);
    if (o->passes < CLS_PASSES_NONE)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "--passes: %d must be >= 0", o->passes);
    if (pts->n == 0)
        return cls__fail(CLS_ERROR_EMPTY_SCENE, "cls_solve: the point set is empty");
    if (pts->n > (size_t)INT32_MAX / 4)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_solve: %zu points are too many", pts->n);
    if (o->max_passes < 0 || o->max_passes > 100000)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "max_passes: %d must lie in 0..100000",
                         o->max_passes);
    double tol = o->tolerance == 0.0 ? CLS_DEFAULT_TOLERANCE : o->tolerance;
    if (!(tol > 0.0 && tol < 1.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "--tolerance: %g must lie in (0, 1)",
                         o->tolerance);
    /* `orders` with no count given stops by itself (at most `passes` then) */
    int automatic = o->passes == 0 && o->iteration != CLS_ITER_THESIS;
    int passes = o->passes == 0 ? (automatic ? (o->max_passes ? o->max_passes : 64) : 8)
                 : o->passes == CLS_PASSES_NONE ? 0 : o->passes;
    cls_pass_params pp;
    double rc, dmin;
    char cutoff_why[200];
    cls_status s = cls__solve_settings_why(pts, o, &pp, &rc, &dmin, cutoff_why, sizeof cutoff_why);
    if (s != CLS_OK)
        return s;
    double sun[3] = {0.8, -0.35, 0.35};
    if (o->sun_dir[0] != 0 || o->sun_dir[1] != 0 || o->sun_dir[2] != 0 || !finite3(o->sun_dir))
        memcpy(sun, o->sun_dir, sizeof sun);
    s = cls__sun_direction(sun, sun);
    if (s != CLS_OK)
        return s;
    const float *table;
    int eval;
    float hg_g;
    s = cls__context_phase_setup(ctx, &o->phase, &table, &eval, &hg_g);
    if (s != CLS_OK)
        return s;
    pp.phase_eval = eval;
    pp.hg_g = hg_g;

    const int n = (int)pts->n;
    const double h = pts->spacing;
    double lo[3], hi[3];
    cls__points_bounds(pts, lo, hi);
    solve_bufs b;
    memset(&b, 0, sizeof b);
    cls_solve_stats st;
    memset(&st, 0, sizeof st);
    ctx->bytes_peak = ctx->bytes_live;
    double t0 = cls__now();
    float *host4 = malloc((size_t)n * 16);
    if (!host4)
        s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "solve: out of host memory");
    if (s == CLS_OK)
        s = cls__upload_pos(ctx, pts, &b.pos);
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b.table, CLS__PHASE_BUF_BYTES(table), table, "phase table");
    if (s == CLS_OK) {
        for (int i = 0; i < n; ++i) {
            host4[4 * i] = (float)sun[0];
            host4[4 * i + 1] = (float)sun[1];
            host4[4 * i + 2] = (float)sun[2];
            host4[4 * i + 3] = 1.0f; /* R starts at pure Mie */
        }
        s = cls__buf_create(ctx, &b.lr, (size_t)n * 16, host4, "light directions");
    }
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b.zero4, (size_t)n * 16, NULL, "zero light");
    if (s == CLS_OK)
        s = cls__buf_zero(ctx, &b.zero4);
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b.cd, (size_t)n * 4, NULL, "direct light");
    if (s == CLS_OK)
        s = cls__buf_zero(ctx, &b.cd);
    if (s == CLS_OK)
        s = cls__finish(ctx);
    st.seconds_upload = cls__now() - t0;

    /* Direct light: the density is resampled to the grid the render uses, and
     * each point marches towards the sun through it. */
    t0 = cls__now();
    if (s == CLS_OK)
        s = cls__resample(ctx, &b.pos, &b.zero4, &b.cd, &b.lr, n, h, lo, hi, &b.vol);
    cls_direct_params dp = {(float)sun[0], (float)sun[1], (float)sun[2], pp.sigma_e,
                            (float)(0.5 * h), n};
    if (s == CLS_OK)
        s = cls__set_args(ctx, CLS_K_DIRECT_LIGHT, sizeof(cl_mem), &b.pos.mem, sizeof dp, &dp,
                          sizeof(cls_grid), &b.vol.nodes, sizeof(cl_mem), &b.vol.bricks.mem,
                          sizeof(cl_mem), &b.vol.a.mem, sizeof(cl_mem), &b.cd.mem, (size_t)0);
    if (s == CLS_OK)
        s = cls__run1d(ctx, CLS_K_DIRECT_LIGHT, (size_t)n, 0);
    if (s == CLS_OK)
        s = cls__finish(ctx);
    cls__volume_release(ctx, &b.vol);
    st.seconds_direct = cls__now() - t0;

    /* Binning for the passes: cells of r_c / k (never finer than the spacing),
     * so a point's neighbours lie within k cells. k = 1 visits 27 cells (27 r_c^3
     * of candidates for a 4.2 r_c^3 sphere); k = 2 visits the cells of a 5^3
     * block that come within r_c (about 15 r_c^3) and gives 8 times more
     * work-groups, which a GPU needs. */
    t0 = cls__now();
    int k_cells = o->cells_per_cutoff > 0 ? o->cells_per_cutoff : 2;
    /* and at least 2.5 spacings (about 16 points a full cell): a work-group a
     * cell with one point in it would leave most of its work-items idle */
    double cell = fmax(rc / k_cells, 2.5 * h);
    cls_grid g;
    if (s == CLS_OK)
        s = cls__grid_make(lo, hi, cell, &g);
    pp.reach = (cls_int)ceil(rc / cell - 1e-6);
    if (pp.reach < 1)
        pp.reach = 1;
    if (s == CLS_OK)
        s = cls__bin(ctx, &b.pos, n, &g, &b.bins);
    /* The direct light becomes the first Ci (rgb) in cell order. */
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &b.cd, pts->cd, (size_t)n * 4);
    if (s == CLS_OK) {
        for (int i = 0; i < n; ++i) {
            host4[4 * i] = host4[4 * i + 1] = host4[4 * i + 2] = pts->cd[i];
            host4[4 * i + 3] = 0.0f;
        }
        s = cls__buf_create(ctx, &b.ci, (size_t)n * 16, host4, "light Ci");
    }
    if (s == CLS_OK)
        s = permute(ctx, &b.pos, &b.bins.order, n, &b.posq, "positions (cell order)");
    if (s == CLS_OK)
        s = permute(ctx, &b.lr, &b.bins.order, n, &b.lrq, "directions (cell order)");
    if (s == CLS_OK)
        s = permute(ctx, &b.ci, &b.bins.order, n, &b.ciq, "light Ci (cell order)");
    /* `orders` starts its ping-pong from the direct light; `thesis` needs no copy */
    if (s == CLS_OK && pp.mode == CLS_MODE_ORDERS)
        s = permute(ctx, &b.ci, &b.bins.order, n, &b.c[0], "light order A");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b.c[1], (size_t)n * 16, NULL, "light order B");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b.lsum, (size_t)n * 16, NULL, "Lsum");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b.lacc, (size_t)n * 16, NULL, "Lsum over all orders");
    if (s == CLS_OK)
        s = cls__buf_zero(ctx, &b.lacc);
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b.pairs, (size_t)n * 4, NULL, "pair counts");
    if (s == CLS_OK)
        s = cls__finish(ctx);
    st.seconds_binning = cls__now() - t0;

    /* The passes. `orders` ping-pongs the scattered light by pass parity: pass
     * k scatters c[k & 1] (the previous order) into c[(k + 1) & 1]. `thesis`
     * scatters all of Ci every pass into c[1]. */
    t0 = cls__now();
    double added = 0;
    int stopped = 0;
    for (int k = 0; k < passes && s == CLS_OK && !stopped; ++k) {
        int orders = pp.mode == CLS_MODE_ORDERS;
        cls__buf *src = orders ? &b.c[k & 1] : &b.ciq;
        cls__buf *dst = orders ? &b.c[(k + 1) & 1] : &b.c[1];
        s = cls__enqueue_scatter(ctx, &b.posq, &b.lrq, src, &b.bins, &pp, &b.table, dst, &b.lsum,
                                 &b.pairs);
        if (s == CLS_OK)
            s = cls__enqueue_update(ctx, &b.ciq, dst, &b.lsum, &b.lrq, &b.lacc, n, pp.mode,
                                    &b.sums);
        double sum_add = 0, sum_all = 0;
        if (s == CLS_OK)
            s = cls__update_sums(ctx, n, &b.sums, &sum_add, &sum_all); /* also waits */
        added = sum_all > 0 ? sum_add / sum_all : 0;
        if (k < CLS_PASS_STATS)
            st.added_fraction[k] = added;
        st.passes_run = k + 1;
        if (automatic && s == CLS_OK && added < tol)
            stopped = 1;
        if (s == CLS_OK && o->progress)
            o->progress(o->progress_user, "scattering pass", k + 1, stopped ? k + 1 : passes);
    }
    if (!automatic)
        snprintf(st.stop_reason, sizeof st.stop_reason,
                 o->passes == CLS_PASSES_NONE ? "direct light only (no passes)"
                 : o->passes > 0               ? "forced by --passes"
                                               : "fixed count of 8 (thesis)");
    else if (stopped)
        snprintf(st.stop_reason, sizeof st.stop_reason, "tolerance %g reached: added %.3g", tol,
                 added);
    else
        snprintf(st.stop_reason, sizeof st.stop_reason,
                 "cap of %d passes (added %.3g > tolerance %g)", passes, added, tol);
    st.tolerance = automatic ? tol : 0;
    st.seconds_passes = cls__now() - t0;

    /* Download in cell order and put back in the caller's order. */
    t0 = cls__now();
    uint32_t *order = NULL, *pairs = NULL;
    float *lr4 = NULL;
    if (s == CLS_OK) {
        order = malloc((size_t)n * 4);
        pairs = malloc((size_t)n * 4);
        lr4 = malloc((size_t)n * 16);
        if (!order || !pairs || !lr4)
            s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "solve: out of host memory");
    }
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &b.bins.order, order, (size_t)n * 4);
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &b.ciq, host4, (size_t)n * 16);
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &b.lrq, lr4, (size_t)n * 16);
    if (s == CLS_OK && pp.mode == CLS_MODE_ORDERS && passes > 0) {
        /* The render shades the sum of all orders: its direction and ratio
         * come from the direction sums over all passes. */
        float *acc = malloc((size_t)n * 16);
        if (!acc)
            s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "solve: out of host memory");
        if (s == CLS_OK)
            s = cls__buf_read(ctx, &b.lacc, acc, (size_t)n * 16);
        for (int k = 0; s == CLS_OK && k < n; ++k) {
            const float *a = acc + 4 * k;
            /* double: the sums of faint light can be ~1e-30 */
            double len = sqrt((double)a[0] * a[0] + (double)a[1] * a[1] + (double)a[2] * a[2]);
            if (len > 0 && a[3] > 0) {
                for (int c = 0; c < 3; ++c)
                    lr4[4 * k + c] = (float)(a[c] / len);
                lr4[4 * k + 3] = (float)fmin(len / a[3], 1.0);
            }
        }
        free(acc);
    }
    if (s == CLS_OK && passes > 0)
        s = cls__buf_read(ctx, &b.pairs, pairs, (size_t)n * 4);
    if (s == CLS_OK) {
        double total_pairs = 0;
        for (int k = 0; k < n; ++k) {
            uint32_t i = order[k];
            float cdv = pts->cd[i];
            for (int c = 0; c < 3; ++c) {
                pts->ci[3 * i + c] = host4[4 * k + c];
                pts->co[3 * i + c] = fmaxf(host4[4 * k + c] - cdv, 0.0f);
                pts->l[3 * i + c] = lr4[4 * k + c];
            }
            pts->r[i] = lr4[4 * k + 3];
            if (passes > 0)
                total_pairs += pairs[k];
        }
        /* cd was read as one value a point: spread to rgb (right to left so
         * the scalar at i is read before rgb slot 3i overwrites it). */
        for (int i = n - 1; i >= 0; --i) {
            float v = pts->cd[i];
            pts->cd[3 * i] = pts->cd[3 * i + 1] = pts->cd[3 * i + 2] = v;
        }
        pts->solved = 1;
        pts->sigma_e = pp.sigma_e;
        pts->iteration = pp.mode == CLS_MODE_THESIS ? CLS_ITER_THESIS : CLS_ITER_ORDERS;
        memcpy(pts->sun_dir, sun, sizeof sun);
        cls__points_set_phase(pts, &o->phase);
        st.interactions_per_pass = total_pairs;
    }
    st.seconds_download = cls__now() - t0;
    if (s == CLS_OK && stats) {
        st.cells_occupied = (size_t)b.bins.grid.ncells;
        st.points = pts->n;
        st.cells = (size_t)g.nx * (size_t)g.ny * (size_t)g.nz;
        st.cutoff_radius = rc;
        st.cell_size = cell;
        st.d_min = dmin;
        snprintf(st.cutoff_rule, sizeof st.cutoff_rule, "%s; cell = max(r_c / %d, 2.5 h)",
                 cutoff_why, k_cells);
        st.sigma_e = pp.sigma_e;
        st.seconds_per_pass = st.passes_run ? st.seconds_passes / st.passes_run : 0;
        st.device_bytes = ctx->bytes_peak;
        *stats = st;
    }
    free(order);
    free(pairs);
    free(lr4);
    free(host4);
    release_all(ctx, &b);
    return s;
}
