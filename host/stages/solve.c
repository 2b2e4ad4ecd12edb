/* Stage 2 (§4): direct light, binning, and the scattering passes. cls_solve
 * reads as its steps: plan (options, medium, phase), upload, direct light,
 * binning into cell order, the passes, and the download back into the
 * caller's order. */
#include "stages/stages.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Device buffers of one solve. Point data lives in cell order once binned
 * (the q suffix); c[2] ping-pongs the orders of scattering by pass parity. */
typedef struct solve_bufs {
    cls__buf pos, posq, lr, lrq, ci, ciq, cd, c[2], lsum, lacc, pairs, table, zero4, sums, aux,
        auxq;
    /* the first lobe (cls_solve_options.lobes): Ci and the direction sums after
     * pass CLS_LOBE_ORDERS; lacc then sums the later orders only */
    cls__buf ci1, lacc1;
    cls__volume vol;
    cls__bins bins;
    cls__far far;
} solve_bufs;

/* One solve in progress: what was planned, the buffers, and the stats. */
typedef struct solve_run {
    cls_context *ctx;
    cls_points *pts;
    const cls_solve_options *o;
    int n, passes, automatic, k_cells;
    int far_on;               /* the far field is used (orders, not switched off) */
    double far_theta;         /* the opening angle of the passes after the first ones */
    double far_theta_early;   /* and of the first CLS_FAR_EARLY_PASSES (the default: wider) */
    int reach_late, reach_early; /* the near block of each (cells each way) */
    int levels_early;         /* levels of groups the first passes gather (0: their block
                               * covers r_c), fewer than the later passes' */
    int levels_late;          /* the pyramid's levels, those of the later passes */
    double t_passes;          /* when the passes began */
    double tol, rc, dmin, cell, sun[3];
    char cutoff_why[200];
    cls_pass_params pp;
    cls_grid g;
    const float *table;
    float *host4;             /* n float4 of host scratch */
    solve_bufs b;
    cls_solve_stats st;
    /* The series so far (series_after_pass): the summed luminance of the last
     * two orders (a[0] the latest), the tail's error estimate after the pass
     * before. */
    double a[2], err_before;
    int tail;                 /* the options' tail, for an automatic `orders` solve */
    int lobes;                /* 2: the first lobe was taken (after pass CLS_LOBE_ORDERS) */
} solve_run;

static void release_all(cls_context *ctx, solve_bufs *b)
{
    cls__buf *list[] = {&b->aux, &b->auxq, &b->pos, &b->posq, &b->lr, &b->lrq, &b->ci, &b->ciq, &b->cd,
                        &b->c[0], &b->c[1], &b->lsum, &b->lacc, &b->pairs, &b->table, &b->zero4, &b->sums,
                        &b->ci1, &b->lacc1};
    for (size_t i = 0; i < sizeof list / sizeof list[0]; ++i)
        cls__buf_release(ctx, list[i]);
    cls__volume_release(ctx, &b->vol);
    cls__bins_release(ctx, &b->bins);
    cls__far_release(ctx, &b->far);
}

/* A device buffer of `bytes` bytes, zeroed. */
static cls_status zeroed(cls_context *ctx, cls__buf *b, size_t bytes, const char *what)
{
    cls_status s = cls__buf_create(ctx, b, bytes, NULL, what);
    return s == CLS_OK ? cls__buf_zero(ctx, b) : s;
}

/* The options that need no medium, and the pass count they imply. */
static cls_status plan_passes(solve_run *r)
{
    const cls_solve_options *o = r->o;
    if (o->cells_per_cutoff < 0 || o->cells_per_cutoff > 8)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cells_per_cutoff: %d must lie in 0..8",
                         o->cells_per_cutoff);
    if (o->passes < CLS_PASSES_NONE || o->passes > CLS_MAX_PASSES)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "passes: %d must lie in 0..%d", o->passes,
                         CLS_MAX_PASSES);
    if (r->pts->n == 0)
        return cls__fail(CLS_ERROR_EMPTY_SCENE, "cls_solve: the point set is empty");
    if (r->pts->n > (size_t)INT32_MAX / 4)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_solve: %zu points are too many",
                         r->pts->n);
    if (o->max_passes < 0 || o->max_passes > CLS_MAX_PASSES)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "max_passes: %d must lie in 0..%d",
                         o->max_passes, CLS_MAX_PASSES);
    r->tol = o->tolerance == 0.0 ? CLS_DEFAULT_TOLERANCE : o->tolerance;
    if (!(r->tol > 0.0 && r->tol < 1.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "tolerance: %g must lie in (0, 1)",
                         o->tolerance);
    if (o->tail < CLS_TAIL_GLOBAL || o->tail > CLS_TAIL_PER_POINT)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "tail: %d must be CLS_TAIL_GLOBAL (0), CLS_TAIL_OFF (1) or "
                         "CLS_TAIL_PER_POINT (2)", o->tail);
    /* `orders` with no count given stops by itself (at most `passes` then) */
    r->automatic = o->passes == 0 && o->iteration != CLS_ITER_THESIS;
    r->passes = o->passes == 0 ? (r->automatic ? (o->max_passes ? o->max_passes : 64) : 8)
                : o->passes == CLS_PASSES_NONE ? 0 : o->passes;
    r->n = (int)r->pts->n;
    if (o->far_field != 0 && o->far_field != CLS_FAR_FIELD_OFF)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "far_field: %d must be 0 (on) or CLS_FAR_FIELD_OFF (%d)", o->far_field,
                         CLS_FAR_FIELD_OFF);
    r->far_theta = o->far_theta == 0.0 ? CLS_DEFAULT_FAR_THETA : o->far_theta;
    r->far_theta_early = o->far_theta == 0.0 ? CLS_DEFAULT_FAR_THETA_EARLY : o->far_theta;
    if (!(r->far_theta >= 0.25 && r->far_theta <= 1.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "far_theta: %g must lie in [0.25, 1]",
                         o->far_theta);
    r->far_on = o->far_field == 0 && o->iteration != CLS_ITER_THESIS;
    r->tail = r->automatic ? o->tail : CLS_TAIL_OFF; /* automatic: `orders` */
    if (o->lobes < 0 || o->lobes > 2)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "lobes: %d must be 0 (one), 1 or 2",
                         o->lobes);
    return CLS_OK;
}

/* The medium (pass parameters, cutoff, sun) and how the kernels read the phase. */
static cls_status plan_medium(solve_run *r)
{
    cls_status s = cls__solve_settings_why(r->pts, r->o, &r->pp, &r->rc, &r->dmin, r->cutoff_why,
                                           sizeof r->cutoff_why);
    if (s == CLS_OK)
        s = cls__solve_sun(r->o, r->sun);
    int eval;
    float hg_g;
    /* `orders` reads HG through the table too: its entries are the exact
     * averages over each cone, with the cone's first moment that the light's
     * direction sums need (kernels/scatter.cl); the formula's HG of the cone
     * has neither. The march and the path tracer keep the formula. */
    cls_phase ph = r->o->phase;
    if (r->pp.mode == CLS_MODE_ORDERS && ph.kind == CLS_PHASE_HG)
        ph.tabulate = 1;
    if (s == CLS_OK)
        s = cls__context_phase_setup(r->ctx, &ph, &r->table, &eval, &hg_g);
    if (s == CLS_OK) {
        r->pp.phase_eval = eval;
        r->pp.hg_g = hg_g;
        float g1[3];
        cls__phase_first_moment(r->table, eval, hg_g, g1);
        r->pp.g1_r = g1[0];
        r->pp.g1_g = g1[1];
        r->pp.g1_b = g1[2];
    }
    return s;
}

/* Positions, the phase table, L = the sun with R = 1, and zeroed light. */
static cls_status upload(solve_run *r)
{
    cls_context *ctx = r->ctx;
    solve_bufs *b = &r->b;
    const int n = r->n;
    double t0 = cls__now();
    r->host4 = malloc((size_t)n * 16);
    cls_status s = r->host4 ? CLS_OK : cls__fail(CLS_ERROR_OUT_OF_MEMORY, "solve: out of host memory");
    if (s == CLS_OK)
        s = cls__upload_pos(ctx, r->pts, &b->pos);
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b->table, CLS__PHASE_BUF_BYTES(r->table), r->table, "phase table");
    if (s == CLS_OK) {
        for (int i = 0; i < n; ++i) {
            r->host4[4 * i] = (float)r->sun[0];
            r->host4[4 * i + 1] = (float)r->sun[1];
            r->host4[4 * i + 2] = (float)r->sun[2];
            r->host4[4 * i + 3] = 1.0f; /* R starts at pure Mie */
        }
        s = cls__buf_create(ctx, &b->lr, (size_t)n * 16, r->host4, "light directions");
    }
    if (s == CLS_OK)
        s = zeroed(ctx, &b->zero4, (size_t)n * 16, "zero light");
    if (s == CLS_OK)
        s = zeroed(ctx, &b->cd, (size_t)n * 4, "direct light");
    if (s == CLS_OK)
        s = cls__finish(ctx);
    r->st.seconds_upload = cls__now() - t0;
    return s;
}

/* Direct light: the density is resampled to the grid the render uses (and
 * the field put on it), and each point marches towards the sun through it. */
static cls_status direct_light(solve_run *r)
{
    cls_context *ctx = r->ctx;
    solve_bufs *b = &r->b;
    const double h = r->pts->spacing;
    double lo[3], hi[3];
    cls__points_bounds(r->pts, lo, hi);
    double t0 = cls__now();
    cls_status s = cls__resample(ctx, &b->pos, &b->zero4, &b->cd, &b->lr, NULL, NULL, r->n, h, lo, hi, 1,
                                 &b->vol);
    /* through the cloud's own density field where the points carry one (the
     * density the render draws), with the points' own octaves */
    if (s == CLS_OK)
        s = cls__field_build(ctx, r->pts, r->pp.sigma_e, r->sun, CLS_FIELD_BASE_OCTAVES,
                             1.0f, 0, &b->vol);
    cls_direct_params dp = {(float)r->sun[0], (float)r->sun[1], (float)r->sun[2], r->pp.sigma_e,
                            (float)(0.5 * h), r->n};
    if (s == CLS_OK)
        s = cls__enqueue_direct(ctx, &b->pos, &dp, &b->vol, &b->cd);
    if (s == CLS_OK)
        s = cls__finish(ctx);
    cls__volume_release(ctx, &b->vol);
    r->st.seconds_direct = cls__now() - t0;
    return s;
}

/* Binning for the passes: cells of r_c / k (never finer than the spacing),
 * so a point's neighbours lie within k cells. k = 1 visits 27 cells (27 r_c^3
 * of candidates for a 4.2 r_c^3 sphere); k = 2 visits the cells of a 5^3
 * block that come within r_c (about 15 r_c^3) and gives 8 times more
 * work-groups, which a GPU needs. The point data then moves into cell order,
 * with the direct light as the first Ci. */
static cls_status bin_points(solve_run *r)
{
    cls_context *ctx = r->ctx;
    solve_bufs *b = &r->b;
    const int n = r->n;
    double lo[3], hi[3];
    cls__points_bounds(r->pts, lo, hi);
    double t0 = cls__now();
    r->k_cells = r->o->cells_per_cutoff > 0 ? r->o->cells_per_cutoff : 2;
    /* and at least 2.5 spacings (about 16 points a full cell): a work-group a
     * cell with one point in it would leave most of its work-items idle */
    r->cell = fmax(r->rc / r->k_cells, 2.5 * r->pts->spacing);
    /* The far field: cells of 2.5 h (unless cells_per_cutoff is given), exact
     * pairs in the near block of ceil(1 / theta) cells, groups beyond. */
    int far_reach = cls__far_reach(r->far_theta), far_levels = 0;
    if (r->far_on && r->o->cells_per_cutoff == 0)
        r->cell = 2.5 * r->pts->spacing;
    cls_status s = cls__grid_make(lo, hi, r->cell, &r->g);
    r->pp.reach = (cls_int)ceil(r->rc / r->cell - 1e-6);
    if (r->pp.reach < 1)
        r->pp.reach = 1;
    r->reach_late = r->reach_early = r->pp.reach;
    if (r->far_on) {
        /* the pyramid has the levels the later passes' smaller block needs,
         * which the first passes' lists (farfield.cl) cover too */
        far_levels = cls__far_levels(r->rc, r->cell, far_reach);
        if (far_levels > 0) {
            int early = cls__far_reach(r->far_theta_early);
            r->reach_late = r->pp.reach = far_reach;
            r->levels_early = cls__far_levels(r->rc, r->cell, early);
            if (r->levels_early)
                r->reach_early = early;
            r->levels_late = far_levels;
        }
    }
    if (s == CLS_OK)
        s = cls__bin(ctx, &b->pos, n, &r->g, &b->bins);
    if (s == CLS_OK)
        s = cls__far_build(ctx, &b->bins, far_levels, far_reach, &b->far);
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &b->cd, r->pts->cd, (size_t)n * 4);
    if (s == CLS_OK) {
        for (int i = 0; i < n; ++i) {
            r->host4[4 * i] = r->host4[4 * i + 1] = r->host4[4 * i + 2] = r->pts->cd[i];
            r->host4[4 * i + 3] = 0.0f;
        }
        s = cls__buf_create(ctx, &b->ci, (size_t)n * 16, r->host4, "light Ci");
    }
    /* each point's self-cell fraction, its cell cut at the surface where the
     * points know their distance to it (physics/medium.c) */
    if (s == CLS_OK) {
        const cls_points *pts = r->pts;
        for (int i = 0; i < n; ++i) {
            double depth = pts->sdf ? -(double)pts->sdf[i] / pts->spacing : INFINITY;
            r->host4[4 * i] =
                (float)cls__self_fraction((double)r->pp.sigma_e * pts->d[i] * pts->spacing, depth);
            r->host4[4 * i + 1] = r->host4[4 * i + 2] = r->host4[4 * i + 3] = 0.0f;
        }
        s = cls__buf_create(ctx, &b->aux, (size_t)n * 16, r->host4, "self-cell fractions");
    }
    const cls__buf *order = &b->bins.order;
    if (s == CLS_OK)
        s = cls__enqueue_permute(ctx, &b->pos, order, n, &b->posq, "positions (cell order)");
    if (s == CLS_OK)
        s = cls__enqueue_permute(ctx, &b->lr, order, n, &b->lrq, "directions (cell order)");
    if (s == CLS_OK)
        s = cls__enqueue_permute(ctx, &b->ci, order, n, &b->ciq, "light Ci (cell order)");
    if (s == CLS_OK)
        s = cls__enqueue_permute(ctx, &b->aux, order, n, &b->auxq, "self-cell fractions (cell order)");
    /* the passes read the cell order only (OpenCL frees it once the permute is done) */
    cls__buf_release(ctx, &b->aux);
    /* `orders` starts its ping-pong from the direct light; `thesis` needs no copy */
    if (s == CLS_OK && r->pp.mode == CLS_MODE_ORDERS)
        s = cls__enqueue_permute(ctx, &b->ci, order, n, &b->c[0], "light order A");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b->c[1], (size_t)n * 16, NULL, "light order B");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b->lsum, (size_t)n * 16, NULL, "Lsum");
    if (s == CLS_OK)
        s = zeroed(ctx, &b->lacc, (size_t)n * 16, "Lsum over all orders");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b->pairs, (size_t)n * 4, NULL, "pair counts");
    if (s == CLS_OK)
        s = cls__finish(ctx);
    r->st.seconds_binning = cls__now() - t0;
    return s;
}

/* The passes an automatic solve will run, seen after `done` of them: each
 * order keeps a steady fraction of the light, so the added fraction falls
 * geometrically, at the ratio of the last two, to the tolerance. The cap when
 * nothing can be told yet. */
static int expected_passes(const solve_run *r, int done, double before, double added)
{
    if (!r->automatic || done < 2 || !(added > 0) || !(before > added))
        return r->passes;
    double more = ceil(log(r->tol / added) / log(added / before));
    return more < 1 ? done + 1 : (int)fmin(done + more, r->passes);
}

/* ---- the cost before the passes, and the series' tail (issue 11) */

/* The ratio between successive orders assumed before any pass has run: the
 * added fraction of pass k is then q^k (1 - q) / (1 - q^(k+1)), which at 0.7
 * gives the 0.41 of pass 1 and the 15 passes to 2e-3 measured on the built-in
 * cloud (the bunny: 0.41 and 15 passes too). Refined by every pass. */
#define TYPICAL_RATIO 0.7
/* The tail is summed only below this ratio: q / (1 - q) grows without bound
 * as q nears 1, and so would any error of q. */
#define TAIL_MAX_RATIO 0.95

/* Candidate pairs a pass tests: for each occupied cell, its points times the
 * points of the neighbour cells scatter_pass visits (within `reach` cells
 * along each axis, the nearest corner within the cutoff), less each point
 * with itself. Cells are in ascending key order: neighbours by bisection. */
static cls_status count_pairs(solve_run *r, int reach, double *pairs)
{
    const cls__bins *bn = &r->b.bins;
    const int nc = bn->grid.ncells;
    uint32_t *count = malloc((size_t)(nc ? nc : 1) * 4);
    uint64_t *key = malloc((size_t)(nc ? nc : 1) * 8);
    cls_status s = count && key ? CLS_OK
                                : cls__fail(CLS_ERROR_OUT_OF_MEMORY, "solve: out of host memory");
    if (s == CLS_OK)
        s = cls__buf_read(r->ctx, &bn->count, count, (size_t)nc * 4);
    const int32_t *cc = bn->coord_host;
    for (int c = 0; s == CLS_OK && c < nc; ++c)
        key[c] = cls__key3(cc[4 * c], cc[4 * c + 1], cc[4 * c + 2]);
    double sum = 0;
    const double cell2 = r->cell * r->cell, cut2 = r->pp.cutoff2;
    for (int c = 0; s == CLS_OK && c < nc; ++c) {
        double around = 0;
        for (int dz = -reach; dz <= reach; ++dz)
            for (int dy = -reach; dy <= reach; ++dy)
                for (int dx = -reach; dx <= reach; ++dx) {
                    int x = cc[4 * c] + dx, y = cc[4 * c + 1] + dy, z = cc[4 * c + 2] + dz;
                    if (x < 0 || y < 0 || z < 0 || x >= r->g.nx || y >= r->g.ny || z >= r->g.nz)
                        continue;
                    double gx = fmax(abs(dx) - 1.0, 0), gy = fmax(abs(dy) - 1.0, 0),
                           gz = fmax(abs(dz) - 1.0, 0);
                    if ((gx * gx + gy * gy + gz * gz) * cell2 > cut2)
                        continue;
                    uint64_t k = cls__key3(x, y, z);
                    int lo = 0, hi = nc; /* the first key >= k */
                    while (lo < hi) {
                        int mid = lo + (hi - lo) / 2;
                        if (key[mid] < k)
                            lo = mid + 1;
                        else
                            hi = mid;
                    }
                    if (lo < nc && key[lo] == k)
                        around += count[lo];
                }
        sum += (double)count[c] * (around - 1);
    }
    free(count);
    free(key);
    *pairs = sum;
    return s;
}

/* Passes until the plain series' added fraction falls below the tolerance,
 * if every order keeps the fraction q of the one before (see TYPICAL_RATIO). */
static int passes_at_ratio(double q, double tol)
{
    double qk = q, sum = 1 + q;
    int k = 1;
    while (qk / sum >= tol && k < CLS_MAX_PASSES) {
        qk *= q;
        sum += qk;
        ++k;
    }
    return k;
}

/* After the binning: the candidate pairs a pass and the passes expected,
 * told before the first pass. */
static cls_status estimate_cost(solve_run *r)
{
    cls_solve_stats *st = &r->st;
    if (r->passes == 0)
        return CLS_OK;
    cls_status s = count_pairs(r, r->reach_late, &st->estimated_pairs_per_pass);
    if (s == CLS_OK && r->reach_early != r->reach_late)
        s = count_pairs(r, r->reach_early, &st->estimated_pairs_first_passes);
    else
        st->estimated_pairs_first_passes = st->estimated_pairs_per_pass;
    st->estimated_passes = !r->automatic ? r->passes
                           : (int)fmin(passes_at_ratio(TYPICAL_RATIO, r->tol), r->passes);
    if (s == CLS_OK && r->o->estimate)
        r->o->estimate(r->o->progress_user, st);
    return s;
}

/* The tail: Ci and the direction sums get q / (1 - q) times the last order
 * (global q or each point's), and the stats its share. */
static cls_status sum_tail(solve_run *r, cls__buf *prev, cls__buf *last, double q, double err)
{
    solve_bufs *b = &r->b;
    cls_status s = cls__enqueue_tail(r->ctx, &b->ciq, last, prev, &b->lsum, &b->lacc, r->n,
                                     (float)q, r->tail == CLS_TAIL_PER_POINT,
                                     (float)TAIL_MAX_RATIO, &b->sums);
    double added = 0, total = 0;
    if (s == CLS_OK)
        s = cls__update_sums(r->ctx, r->n, &b->sums, &added, &total);
    r->st.tail_used = 1;
    r->st.tail_ratio = q;
    r->st.tail_fraction = total > 0 ? added / total : 0;
    r->st.tail_error = err;
    return s;
}

/* After pass k (1-based) of `orders`: the order's summed luminance a_k, its
 * ratio q to the one before, and the tail's rule (cls_solve_options.tail):
 * each point's error if the tail were summed now is estimated from how far
 * its own ratio lies from q (kernels/update.cl, tail_check); when their RMS
 * is below the tolerance, *stopped becomes 2 and the tail is summed. A series
 * that stops by the plain rule or the cap gets the tail too. Then the passes
 * now expected: the estimate falls by a steady factor a pass. prev and last:
 * the orders k - 1 and k. */
static cls_status series_after_pass(solve_run *r, int k, double a_k, double total, double seconds,
                                    cls__buf *prev, cls__buf *last, int *stopped)
{
    cls_solve_stats *st = &r->st;
    r->a[1] = r->a[0];
    r->a[0] = a_k;
    double q = k >= 2 && r->a[1] > 0 ? r->a[0] / r->a[1] : 0;
    if (k == 1)
        st->seconds_first_pass = seconds;
    cls_status s = CLS_OK;
    int can = r->tail != CLS_TAIL_OFF && k >= 2 && q > 0 && q < TAIL_MAX_RATIO;
    double err = INFINITY, err_max = INFINITY;
    if (can)
        s = cls__tail_check(r->ctx, &r->b.ciq, last, prev, r->n, (float)q, &r->b.sums, &err,
                            &err_max);
    if (s == CLS_OK && can && err < r->tol && !*stopped)
        *stopped = 2;
    if (s == CLS_OK && can && (*stopped || k == r->passes)) {
        s = sum_tail(r, prev, last, q, err);
        st->tail_error_max = err_max;
    }
    if (!*stopped && k < r->passes && r->automatic) {
        /* plain: the added fraction a_k / total falls as q^m to the tolerance */
        double m = q > 0 && q < 1 ? ceil(log(r->tol * total / a_k) / log(q)) : 0;
        int e = q > 0 && q < 1 ? k + (int)fmax(m, 1) : passes_at_ratio(TYPICAL_RATIO, r->tol);
        double fall = err / r->err_before;
        if (can && isfinite(err) && fall < 1) /* the tail's estimate, falling as it did */
            e = (int)fmin(e, k + fmax(ceil(log(r->tol / err) / log(fall)), 1));
        st->estimated_passes = (int)fmin(e, r->passes);
    } else {
        st->estimated_passes = *stopped ? k : r->passes;
    }
    r->err_before = err;
    /* what has run, and the rest at this pass's rate of pairs (the first
     * passes, with the wider near block, test more) */
    double here = k <= CLS_FAR_EARLY_PASSES ? st->estimated_pairs_first_passes
                                            : st->estimated_pairs_per_pass;
    double rest = 0;
    for (int j = k + 1; j <= st->estimated_passes; ++j)
        rest += (j <= CLS_FAR_EARLY_PASSES ? st->estimated_pairs_first_passes
                                           : st->estimated_pairs_per_pass) / here;
    st->estimated_seconds = (cls__now() - r->t_passes) + seconds * (here > 0 ? rest : 0);
    if (s == CLS_OK && r->o->estimate)
        r->o->estimate(r->o->progress_user, st);
    return s;
}

/* The first lobe, after pass CLS_LOBE_ORDERS: Ci and the direction sums so
 * far are kept, and the sums start again for the later orders (their tail
 * included). A series that stops here keeps one lobe (download). */
static cls_status take_first_lobe(solve_run *r)
{
    solve_bufs *b = &r->b;
    const size_t bytes = (size_t)r->n * 16;
    cls_status s = cls__buf_create(r->ctx, &b->ci1, bytes, NULL, "light Ci of the first lobe");
    if (s == CLS_OK)
        s = cls__buf_create(r->ctx, &b->lacc1, bytes, NULL, "direction sums of the first lobe");
    if (s == CLS_OK)
        s = cls__buf_copy(r->ctx, &b->ciq, &b->ci1, bytes);
    if (s == CLS_OK)
        s = cls__buf_copy(r->ctx, &b->lacc, &b->lacc1, bytes);
    if (s == CLS_OK)
        s = cls__buf_zero(r->ctx, &b->lacc);
    r->lobes = s == CLS_OK ? 2 : 0;
    return s;
}

/* The passes. `orders` ping-pongs the scattered light by pass parity: pass
 * k scatters c[k & 1] (the previous order) into c[(k + 1) & 1]. `thesis`
 * scatters all of Ci every pass into c[1]. Automatic `orders` stops when a
 * pass adds less than the tolerance of the light. */
static cls_status run_passes(solve_run *r)
{
    cls_context *ctx = r->ctx;
    solve_bufs *b = &r->b;
    const cls_solve_options *o = r->o;
    cls_solve_stats *st = &r->st;
    double t0 = cls__now();
    double added = 0;
    int stopped = 0;
    r->t_passes = t0;
    cls_status s = CLS_OK;
    if (o->progress && r->passes > 0)
        o->progress(o->progress_user, "scattering pass", 0, r->passes);
    for (int k = 0; k < r->passes && s == CLS_OK && !stopped; ++k) {
        double t_pass = cls__now();
        int orders = r->pp.mode == CLS_MODE_ORDERS;
        cls__buf *src = orders ? &b->c[k & 1] : &b->ciq;
        cls__buf *dst = orders ? &b->c[(k + 1) & 1] : &b->c[1];
        /* the first orders with the wider near block (CLS_FAR_EARLY_PASSES) */
        int early = k < CLS_FAR_EARLY_PASSES;
        r->pp.reach = early ? r->reach_early : r->reach_late;
        b->far.reach = r->pp.reach;
        if (r->levels_late > 0) /* the first passes sum and gather their own levels only
                                 * (none: cls__enqueue_far does nothing) */
            b->far.levels = early ? r->levels_early : r->levels_late;
        s = cls__enqueue_scatter(ctx, &b->posq, &b->lrq, src, &b->auxq, &b->bins, &r->pp, &b->table, dst,
                                 &b->lsum, &b->pairs);
        if (s == CLS_OK) /* the groups beyond the near block */
            s = cls__enqueue_far(ctx, &b->posq, &b->lrq, src, &b->bins, &r->pp, &b->table,
                                 &b->far, dst, &b->lsum);
        if (s == CLS_OK)
            s = cls__enqueue_update(ctx, &b->ciq, dst, &b->lsum, &b->lrq, &b->lacc, r->n,
                                    r->pp.mode, &b->sums);
        double sum_add = 0, sum_all = 0;
        if (s == CLS_OK)
            s = cls__update_sums(ctx, r->n, &b->sums, &sum_add, &sum_all); /* also waits */
        if (s == CLS_OK && orders && r->o->lobes == 2 && k + 1 == CLS_LOBE_ORDERS &&
            k + 1 < r->passes)
            s = take_first_lobe(r);
        double before = added;
        added = sum_all > 0 ? sum_add / sum_all : 0;
        if (k < CLS_PASS_STATS)
            st->added_fraction[k] = added;
        st->passes_run = k + 1;
        if (r->automatic && s == CLS_OK && added < r->tol)
            stopped = 1;
        if (s == CLS_OK && orders)
            s = series_after_pass(r, k + 1, sum_add, sum_all, cls__now() - t_pass, src, dst,
                                  &stopped);
        if (s == CLS_OK && o->progress)
            o->progress(o->progress_user, "scattering pass", k + 1,
                        stopped     ? k + 1
                        : orders    ? st->estimated_passes
                                    : expected_passes(r, k + 1, before, added));
    }
    if (!r->automatic)
        snprintf(st->stop_reason, sizeof st->stop_reason,
                 o->passes == CLS_PASSES_NONE ? "direct light only (no passes)"
                 : o->passes > 0               ? "forced (a pass count was given)"
                                               : "fixed count of 8 (thesis)");
    else if (stopped == 2)
        snprintf(st->stop_reason, sizeof st->stop_reason,
                 "tail summed after pass %d: ratio %.3f, tail %.3g of the light, estimated "
                 "error per point %.2g RMS (max %.2g) < tolerance %g", st->passes_run,
                 st->tail_ratio, st->tail_fraction, st->tail_error, st->tail_error_max, r->tol);
    else if (stopped)
        snprintf(st->stop_reason, sizeof st->stop_reason, "tolerance %g reached: added %.3g",
                 r->tol, added);
    else
        snprintf(st->stop_reason, sizeof st->stop_reason,
                 "cap of %d passes (added %.3g > tolerance %g)", r->passes, added, r->tol);
    if (st->tail_used && stopped != 2) { /* the plain rule or the cap, and the tail */
        size_t len = strlen(st->stop_reason);
        snprintf(st->stop_reason + len, sizeof st->stop_reason - len,
                 "; tail summed: ratio %.3f, %.3g of the light, estimated error %.2g RMS",
                 st->tail_ratio, st->tail_fraction, st->tail_error);
    }
    st->tolerance = r->automatic ? r->tol : 0;
    st->seconds_passes = cls__now() - t0;
    return s;
}

/* A point's direction and ratio from its direction sums a (xyz the summed
 * vector, w the summed light): unchanged in lr where there is none. */
static void direction_of_sums(const double a[4], float lr[4])
{
    /* double: the sums of faint light can be ~1e-30 */
    double len = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    if (len > 0 && a[3] > 0) {
        for (int c = 0; c < 3; ++c)
            lr[c] = (float)(a[c] / len);
        lr[3] = (float)fmin(len / a[3], 1.0);
    }
}

/* `orders`: the render shades the sum of all orders, so its direction and
 * ratio come from the direction sums over all passes (lr4 in cell order);
 * with two lobes (acc1 non-NULL) those of the first lobe and of the later
 * orders, in lr1 and lr2, and of their sum in lr4. */
static cls_status direction_of_all_orders(solve_run *r, float *lr4, float *acc1, float *lr1,
                                          float *lr2)
{
    const int n = r->n;
    float *acc = malloc((size_t)n * 16);
    cls_status s = acc ? CLS_OK : cls__fail(CLS_ERROR_OUT_OF_MEMORY, "solve: out of host memory");
    if (s == CLS_OK)
        s = cls__buf_read(r->ctx, &r->b.lacc, acc, (size_t)n * 16);
    if (s == CLS_OK && acc1)
        s = cls__buf_read(r->ctx, &r->b.lacc1, acc1, (size_t)n * 16);
    for (int k = 0; s == CLS_OK && k < n; ++k) {
        double a[4], a1[4] = {0, 0, 0, 0};
        for (int c = 0; c < 4; ++c) {
            a[c] = acc[4 * k + c];
            if (acc1)
                a1[c] = acc1[4 * k + c];
        }
        if (acc1) {
            memcpy(lr1 + 4 * k, lr4 + 4 * k, 16); /* no light: as the order before */
            memcpy(lr2 + 4 * k, lr4 + 4 * k, 16);
            direction_of_sums(a1, lr1 + 4 * k);
            direction_of_sums(a, lr2 + 4 * k);
            for (int c = 0; c < 4; ++c)
                a[c] += a1[c];
        }
        direction_of_sums(a, lr4 + 4 * k);
    }
    free(acc);
    return s;
}

/* Download in cell order and put back in the caller's order. */
static cls_status download(solve_run *r)
{
    cls_context *ctx = r->ctx;
    cls_points *pts = r->pts;
    const int n = r->n;
    double t0 = cls__now();
    uint32_t *order = malloc((size_t)n * 4), *pairs = malloc((size_t)n * 4);
    float *lr4 = malloc((size_t)n * 16), *host4 = r->host4;
    /* the two lobes: Ci after the first, and the lobes' directions; a series
     * that stopped at the first lobe's last pass, with no tail after it,
     * keeps one (its second would hold no light) */
    const int two = r->lobes == 2 && (r->st.passes_run > CLS_LOBE_ORDERS || r->st.tail_used);
    r->lobes = two ? 2 : 0;
    float *ci1 = two ? malloc((size_t)n * 16) : NULL, *lr1 = two ? malloc((size_t)n * 16) : NULL,
          *lr2 = two ? malloc((size_t)n * 16) : NULL;
    cls_status s = order && pairs && lr4 && (!two || (ci1 && lr1 && lr2))
                       ? CLS_OK
                       : cls__fail(CLS_ERROR_OUT_OF_MEMORY, "solve: out of host memory");
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &r->b.bins.order, order, (size_t)n * 4);
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &r->b.ciq, host4, (size_t)n * 16);
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &r->b.lrq, lr4, (size_t)n * 16);
    if (s == CLS_OK && r->pp.mode == CLS_MODE_ORDERS && r->passes > 0)
        s = direction_of_all_orders(r, lr4, ci1, lr1, lr2); /* ci1: scratch for the sums */
    if (s == CLS_OK && two)
        s = cls__buf_read(ctx, &r->b.ci1, ci1, (size_t)n * 16);
    if (s == CLS_OK)
        s = cls__points_set_lobes(pts, two);
    if (s == CLS_OK && r->passes > 0)
        s = cls__buf_read(ctx, &r->b.pairs, pairs, (size_t)n * 4);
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
            for (int c = 0; two && c < 3; ++c) {
                /* the first lobe: Ci after its orders less Cd; the later
                 * orders: the rest */
                float c1 = ci1[4 * k + c];
                pts->co1[3 * i + c] = fmaxf(c1 - cdv, 0.0f);
                pts->co2[3 * i + c] = fmaxf(host4[4 * k + c] - c1, 0.0f);
                pts->l1[3 * i + c] = lr1[4 * k + c];
                pts->l2[3 * i + c] = lr2[4 * k + c];
            }
            if (two) {
                pts->r1[i] = lr1[4 * k + 3];
                pts->r2[i] = lr2[4 * k + 3];
            }
            if (r->passes > 0)
                total_pairs += pairs[k];
        }
        /* cd was read as one value a point: spread to rgb (right to left so
         * the scalar at i is read before rgb slot 3i overwrites it). */
        for (int i = n - 1; i >= 0; --i) {
            float v = pts->cd[i];
            pts->cd[3 * i] = pts->cd[3 * i + 1] = pts->cd[3 * i + 2] = v;
        }
        pts->solved = 1;
        pts->sigma_e = r->pp.sigma_e;
        pts->iteration = r->pp.mode == CLS_MODE_THESIS ? CLS_ITER_THESIS : CLS_ITER_ORDERS;
        memcpy(pts->sun_dir, r->sun, sizeof r->sun);
        cls__points_set_phase(pts, &r->o->phase);
        r->st.interactions_per_pass = total_pairs;
    }
    if (s == CLS_OK && r->passes > 0)
        s = cls__far_interactions(ctx, &r->b.bins, &r->b.far, &r->st.far_interactions_per_pass);
    r->st.seconds_download = cls__now() - t0;
    free(order);
    free(pairs);
    free(lr4);
    free(ci1);
    free(lr1);
    free(lr2);
    return s;
}

static void finish_stats(const solve_run *r, cls_solve_stats *out)
{
    cls_solve_stats st = r->st;
    st.cells_occupied = (size_t)r->b.bins.grid.ncells;
    st.points = r->pts->n;
    st.cells = (size_t)r->g.nx * (size_t)r->g.ny * (size_t)r->g.nz;
    st.cutoff_radius = r->rc;
    st.cell_size = r->cell;
    st.d_min = r->dmin;
    snprintf(st.cutoff_rule, sizeof st.cutoff_rule, "%s; cell = max(r_c / %d, 2.5 h)",
             r->cutoff_why, r->k_cells);
    st.sigma_e = r->pp.sigma_e;
    st.seconds_per_pass = st.passes_run ? st.seconds_passes / st.passes_run : 0;
    st.device_bytes = r->ctx->bytes_peak;
    st.far_field_used = r->b.far.levels > 0;
    st.far_levels = r->b.far.levels;
    st.far_theta = r->far_on ? 1.0 / r->reach_late : 0;
    st.far_device_bytes = r->b.far.bytes;
    st.lobes = r->lobes == 2 ? 2 : 1;
    if (st.far_field_used)
        snprintf(st.cutoff_rule + strlen(st.cutoff_rule),
                 sizeof st.cutoff_rule - strlen(st.cutoff_rule),
                 "; far field: cell %s, exact within %d cells (%d in the first %d passes), %d "
                 "levels of groups beyond",
                 r->o->cells_per_cutoff ? "as above" : "2.5 h", r->reach_late, r->reach_early,
                 CLS_FAR_EARLY_PASSES, r->b.far.levels);
    *out = st;
}

cls_status cls_solve(cls_context *ctx, cls_points *pts, const cls_solve_options *opt,
                     cls_solve_stats *stats)
{
    cls__clear_error();
    if (!ctx || !pts)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_solve: NULL argument");
    if (!ctx->k[CLS_K_MARCH])
        return cls__fail(CLS_ERROR_BUILD_PROGRAM, "cls_solve: the context's kernels did not build");
    static const cls_solve_options defaults;
    solve_run r;
    memset(&r, 0, sizeof r);
    r.ctx = ctx;
    r.pts = pts;
    r.o = opt ? opt : &defaults;
    cls_status s = plan_passes(&r);
    if (s == CLS_OK)
        s = plan_medium(&r);
    if (s != CLS_OK)
        return s;
    ctx->bytes_peak = ctx->bytes_live;
    s = upload(&r);
    if (s == CLS_OK)
        s = direct_light(&r);
    if (s == CLS_OK)
        s = bin_points(&r);
    if (s == CLS_OK)
        s = estimate_cost(&r);
    if (s == CLS_OK)
        s = run_passes(&r);
    if (s == CLS_OK)
        s = download(&r);
    if (s == CLS_OK && stats)
        finish_stats(&r, stats);
    free(r.host4);
    release_all(ctx, &r.b);
    return s;
}
