/* The series of orders and its tail (issue 11, "fewer passes"), and the cost
 * the solve estimates before its passes.
 *
 * `orders` mode sums a Neumann series: order k is order k - 1 scattered once.
 * From a few passes on, each order keeps a steady fraction q of the light of
 * the one before, so the orders left after pass k sum to about
 * C_k q / (1 - q): the solve adds that and stops (cls_solve_options.tail).
 * Checked here against the plain series run to a tolerance 200 times tighter,
 * point by point, for the three kinds of phase function. */
#include "testutil.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The built-in cloud as the clscatter tool makes it (fBm noise, soft edge),
 * coarse enough for a test: about 1,700 points. */
static cls_points *cloud(void)
{
    return tu_tool_cloud(1.0 / 20.0);
}

static cls_phase phase_of(int kind)
{
    cls_phase ph = {0};
    if (kind == 1) {
        ph.kind = CLS_PHASE_HG;
        ph.g = 0.85;
    } else if (kind == 2) {
        ph.kind = CLS_PHASE_ISOTROPIC;
    }
    return ph;
}
static const char *const k_phase_name[3] = {"mie", "hg:0.85", "isotropic"};

/* Solves pts with the phase, tail and tolerance (passes > 0: exactly that
 * many) and returns the luminance of Ci per point (free it). */
static double *solve_lum(cls_points *pts, int phase, int tail, double tol, int passes,
                         cls_solve_stats *st)
{
    cls_solve_options so = {0};
    so.phase = phase_of(phase);
    so.tail = tail;
    so.tolerance = tol;
    so.passes = passes;
    so.max_passes = 400;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, st));
    cls_points_view v;
    cls_points_get_view(pts, &v);
    double *lum = malloc(v.n * sizeof *lum);
    assert_non_null(lum);
    for (size_t i = 0; i < v.n; ++i)
        lum[i] = 0.2126 * v.ci[3 * i] + 0.7152 * v.ci[3 * i + 1] + 0.0722 * v.ci[3 * i + 2];
    return lum;
}

typedef struct errs {
    double rms, max, sum; /* per point relative: RMS, largest; of the summed light */
} errs;

static errs compare(const double *a, const double *ref, size_t n)
{
    errs e = {0, 0, 0};
    double sa = 0, sr = 0;
    for (size_t i = 0; i < n; ++i) {
        double d = (a[i] - ref[i]) / ref[i];
        e.rms += d * d;
        e.max = fmax(e.max, fabs(d));
        sa += a[i];
        sr += ref[i];
    }
    e.rms = sqrt(e.rms / (double)n);
    e.sum = (sa - sr) / sr;
    return e;
}

/* The tail's rule stops when its estimate of each point's relative error
 * (RMS over the points) is below the tolerance. Measured against the series
 * to 1e-5 (the commit that added the tail: the built-in cloud at its default
 * spacing and the bunny, three phases; this coarse cloud: printed below), the
 * true RMS came out 0.4 to 1.0 times the estimate and the true largest error
 * 0.2 to 0.9 times the estimated largest. With the light's closure of
 * cls_shared.h the points' own ratios settle later for HG 0.85 on this
 * coarse cloud: 1.67 times the estimate (1.70e-3, under the tolerance 2e-3
 * all the same), 0.6 to 1.0 for Mie and isotropic; the bounds allow 2. */
#define TAIL_EST_MARGIN 2.0

static void check_tail(int phase, int tail)
{
    cls_points *pts = cloud();
    size_t n = cls_points_count(pts);
    cls_solve_stats sr, sp, st, sf;
    double *ref = solve_lum(pts, phase, CLS_TAIL_OFF, 1e-5, 0, &sr);
    double *plain = solve_lum(pts, phase, CLS_TAIL_OFF, 0, 0, &sp);
    double *acc = solve_lum(pts, phase, tail, 0, 0, &st);
    /* the same orders without their tail */
    double *cut = solve_lum(pts, phase, CLS_TAIL_OFF, 0, st.passes_run, &sf);
    for (size_t i = 0; i < n; ++i)
        if (!(ref[i] > 0))
            fail_msg("point %zu has no light (%g)", i, ref[i]);
    errs ep = compare(plain, ref, n), et = compare(acc, ref, n), ec = compare(cut, ref, n);
    print_message("%s, %s tail, %zu points: reference %d passes; plain %d passes: rms %.2e "
                  "max %.2e sum %+.2e; tail after %d passes (q %.3f, %.3f of the light, "
                  "estimated error rms %.2e max %.2e): rms %.2e max %.2e sum %+.2e; its orders "
                  "alone: rms %.2e\n",
                  k_phase_name[phase], tail == CLS_TAIL_PER_POINT ? "per-point" : "global", n,
                  sr.passes_run, sp.passes_run, ep.rms, ep.max, ep.sum, st.passes_run,
                  st.tail_ratio, st.tail_fraction, st.tail_error, st.tail_error_max, et.rms,
                  et.max, et.sum, ec.rms);
    assert_true(sr.passes_run < 400 && !sr.tail_used);
    if (!st.tail_used || !strstr(st.stop_reason, "tail summed"))
        fail_msg("the tail was not summed: %s", st.stop_reason);
    /* never more passes than the plain series: its rule stops the passes too */
    assert_true(st.passes_run <= sp.passes_run);
    if (st.passes_run < sp.passes_run && !(st.tail_error < CLS_DEFAULT_TOLERANCE))
        fail_msg("stopped at %d before the plain rule (%d) with the estimate %.3g above the "
                 "tolerance: %s", st.passes_run, sp.passes_run, st.tail_error, st.stop_reason);
    /* the true errors within the estimate's margin, and the RMS below the
     * plain series' at the same tolerance, in fewer passes (global tail on this
     * cloud: 0.26 of it for Mie, 0.06 isotropic, 0.68 for HG 0.85 read through
     * the table, whose points' ratios settle later; 0.34 when the passes read
     * the HG formula) */
    if (!(et.rms < TAIL_EST_MARGIN * st.tail_error && et.max < TAIL_EST_MARGIN * st.tail_error_max))
        fail_msg("tail: per point rms %.3g, max %.3g; estimated %.3g, %.3g", et.rms, et.max,
                 st.tail_error, st.tail_error_max);
    assert_true(et.rms < 0.75 * ep.rms);
    /* the tail is what closes the gap: the same orders without it miss
     * several times more (a tail left out, or q^2 for q, would show here) */
    assert_true(et.rms < 0.25 * ec.rms);
    /* the stats tell the share the tail added: Ci with it against without */
    double s_acc = 0, s_cut = 0;
    for (size_t i = 0; i < n; ++i) {
        s_acc += acc[i];
        s_cut += cut[i];
    }
    tu_assert_near(st.tail_fraction, (s_acc - s_cut) / s_acc, 0, 1e-3, "tail fraction", 0);
    /* the summed light is within the estimate too */
    if (!(fabs(et.sum) <= st.tail_error))
        fail_msg("summed light off by %.3g, estimated %.3g", et.sum, st.tail_error);
    free(ref);
    free(plain);
    free(acc);
    free(cut);
    cls_points_destroy(pts);
}

static void test_tail_mie(void **state)
{
    (void)state;
    check_tail(0, CLS_TAIL_GLOBAL);
}
static void test_tail_hg(void **state)
{
    (void)state;
    check_tail(1, CLS_TAIL_GLOBAL);
}
static void test_tail_isotropic(void **state)
{
    (void)state;
    check_tail(2, CLS_TAIL_GLOBAL);
}
static void test_tail_per_point_mie(void **state)
{
    (void)state;
    check_tail(0, CLS_TAIL_PER_POINT);
}

/* tail off is the plain series exactly: the same orders as a pass count. */
static void test_tail_off_is_the_plain_series(void **state)
{
    (void)state;
    cls_points *pts = cloud();
    size_t n = cls_points_count(pts);
    cls_solve_stats a, b;
    double *off = solve_lum(pts, 0, CLS_TAIL_OFF, 0, 0, &a);
    double *forced = solve_lum(pts, 0, CLS_TAIL_GLOBAL, 0, a.passes_run, &b);
    assert_false(a.tail_used);
    assert_false(b.tail_used); /* a count given: no tail */
    assert_true(strstr(a.stop_reason, "tolerance") == a.stop_reason);
    for (size_t i = 0; i < n; ++i)
        if (off[i] != forced[i])
            fail_msg("point %zu: %.9g against %.9g", i, off[i], forced[i]);
    free(off);
    free(forced);
    cls_solve_options so = {0};
    so.tail = 3;
    tu_expect_status(cls_solve(tu_context(), pts, &so, NULL), CLS_ERROR_INVALID_ARGUMENT, "tail: 3");
    cls_points_destroy(pts);
}

/* ---- the two lobes of the light (cls_solve_options.lobes) */

/* The first lobe is what a solve of CLS_LOBE_ORDERS passes leaves, bit for
 * bit (light, direction, ratio); the later orders' light is the rest, so the
 * two add up to the light of the whole series, which keeping one lobe does
 * not change. A snapshot a pass early or late, or direction sums not
 * restarted for the later orders, fails here. */
/* A copy of the points' light, direction and ratio (co, l, r: 7 floats a
 * point in three blocks), which must be kept in one lobe. */
static float *one_lobe_light(const cls_points *pts)
{
    cls_points_view v;
    cls_points_get_view(pts, &v);
    assert_null(v.co1);
    float *c = malloc(v.n * 7 * sizeof(float));
    assert_non_null(c);
    memcpy(c, v.co, 3 * v.n * sizeof(float));
    memcpy(c + 3 * v.n, v.l, 3 * v.n * sizeof(float));
    memcpy(c + 6 * v.n, v.r, v.n * sizeof(float));
    return c;
}

static void test_two_lobes_are_the_first_orders_and_the_rest(void **state)
{
    (void)state;
    cls_points *pts = cloud();
    const size_t n = cls_points_count(pts);
    cls_solve_options so = {0};
    cls_solve_stats st;
    so.passes = CLS_LOBE_ORDERS; /* the first orders alone: one lobe */
    tu_assert_ok(cls_solve(tu_context(), pts, &so, &st));
    assert_int_equal(st.lobes, 1);
    cls_points_view v;
    float *first = one_lobe_light(pts);

    so.passes = 0; /* the automatic series, with its tail; one lobe (the default) */
    tu_assert_ok(cls_solve(tu_context(), pts, &so, &st));
    assert_int_equal(st.lobes, 1);
    assert_true(st.passes_run > CLS_LOBE_ORDERS);
    float *one = one_lobe_light(pts);

    so.lobes = 2;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, &st));
    assert_int_equal(st.lobes, 2);
    cls_points_get_view(pts, &v);
    assert_non_null(v.co1);
    assert_non_null(v.r2);
    double later = 0, all = 0, worst_sum = 0, worst_dir = 0;
    for (size_t i = 0; i < n; ++i) {
        for (int c = 0; c < 3; ++c) {
            if (v.co1[3 * i + c] != first[3 * i + c] || v.l1[3 * i + c] != first[3 * n + 3 * i + c])
                fail_msg("point %zu channel %d: first lobe (%.9g, l %.9g) is not the %d-pass "
                         "solve's (%.9g, l %.9g)",
                         i, c, v.co1[3 * i + c], v.l1[3 * i + c], CLS_LOBE_ORDERS, first[3 * i + c],
                         first[3 * n + 3 * i + c]);
            if (v.co[3 * i + c] != one[3 * i + c])
                fail_msg("point %zu: the light with two lobes %.9g, with one %.9g", i,
                         v.co[3 * i + c], one[3 * i + c]);
            double sum = (double)v.co1[3 * i + c] + v.co2[3 * i + c];
            worst_sum = fmax(worst_sum, fabs(sum - v.co[3 * i + c]) / fmax(v.co[3 * i + c], 1e-30));
            worst_dir = fmax(worst_dir, fabs((double)v.l[3 * i + c] - one[3 * n + 3 * i + c]));
        }
        if (v.r1[i] != first[6 * n + i])
            fail_msg("point %zu: first lobe R %.9g, the %d-pass solve's %.9g", i, v.r1[i],
                     CLS_LOBE_ORDERS, first[6 * n + i]);
        worst_dir = fmax(worst_dir, fabs((double)v.r[i] - one[6 * n + i]));
        assert_true(v.r2[i] >= 0 && v.r2[i] <= 1);
        double l2 = sqrt((double)v.l2[3 * i] * v.l2[3 * i] + (double)v.l2[3 * i + 1] * v.l2[3 * i + 1] +
                         (double)v.l2[3 * i + 2] * v.l2[3 * i + 2]);
        if (v.r2[i] > 0 && fabs(l2 - 1) > 1e-5)
            fail_msg("point %zu: later orders' direction of length %.9g", i, l2);
        later += v.co2[3 * i + 1];
        all += v.co[3 * i + 1];
    }
    print_message("%zu points, %d passes: the later orders carry %.3f of the scattered light; "
                  "lobes against their sum: largest relative difference %.2e; the total's "
                  "direction and R against one lobe's: %.2e\n",
                  n, st.passes_run, later / all, worst_sum, worst_dir);
    /* the sum in float: a few units in the last place */
    assert_true(worst_sum < 1e-5);
    /* the total's direction from the two lobes' sums (double) against the
     * device's running sum (float) */
    assert_true(worst_dir < 1e-4);
    /* the later orders are a real share of this cloud's light, not a rounding */
    assert_true(later > 0.2 * all && later < 0.8 * all);
    /* a series that stops by itself at the first lobe's last pass, without a
     * tail, keeps one lobe: a tolerance between the added fractions of the
     * passes before and at CLS_LOBE_ORDERS */
    so.tail = CLS_TAIL_OFF;
    so.tolerance = 0.5 * (st.added_fraction[CLS_LOBE_ORDERS - 2] +
                          st.added_fraction[CLS_LOBE_ORDERS - 1]);
    tu_assert_ok(cls_solve(tu_context(), pts, &so, &st));
    assert_int_equal(st.passes_run, CLS_LOBE_ORDERS);
    assert_int_equal(st.lobes, 1);
    cls_points_get_view(pts, &v);
    assert_null(v.co1);
    so.lobes = 3;
    tu_expect_status(cls_solve(tu_context(), pts, &so, NULL), CLS_ERROR_INVALID_ARGUMENT,
                     "lobes: 3");
    free(first);
    free(one);
    cls_points_destroy(pts);
}

/* ---- the cost before the passes */

typedef struct told {
    int calls, before; /* calls, and those before any pass had run */
    int passes_first;
    double pairs, first_seconds;
    int passes_last;
} told;

static void on_estimate(void *user, const cls_solve_stats *st)
{
    told *t = user;
    if (t->calls == 0) {
        t->pairs = st->estimated_pairs_per_pass;
        t->passes_first = st->estimated_passes;
    }
    t->calls++;
    t->before += st->seconds_first_pass == 0;
    t->first_seconds = st->seconds_first_pass;
    t->passes_last = st->estimated_passes;
    /* what was told first stays the pair count */
    assert_true(st->estimated_pairs_per_pass == t->pairs);
    assert_true(st->estimated_passes >= 1);
}

/* The pairs the estimate counts from the binning are the pairs the pass
 * visits: every pair of distinct points whose cells lie within `reach` cells
 * of each other along every axis and whose cells' nearest corners lie within
 * the cutoff, counted here pair by pair from the positions. */
static void test_estimate_counts_the_pairs_a_pass_visits(void **state)
{
    (void)state;
    cls_points *pts = cloud();
    told t = {0};
    cls_solve_options so = {0};
    so.estimate = on_estimate;
    so.progress_user = &t;
    cls_solve_stats st;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, &st));
    assert_int_equal(t.before, 1); /* one call before the first pass, one after each */
    assert_int_equal(t.calls, st.passes_run + 1);
    assert_true(t.first_seconds > 0);
    assert_int_equal(t.passes_last, st.passes_run);
    assert_true(st.estimated_seconds > 0);

    cls_points_view v;
    cls_points_get_view(pts, &v);
    double lo[3] = {INFINITY, INFINITY, INFINITY};
    for (size_t i = 0; i < v.n; ++i)
        for (int c = 0; c < 3; ++c)
            lo[c] = fmin(lo[c], v.p[3 * i + c]);
    const double cell = st.cell_size, rc2 = st.cutoff_radius * st.cutoff_radius;
    /* the cells the pass visits: the far field's near block when it has far
     * levels, else every cell that can hold a point within the cutoff */
    const int reach = st.far_levels > 0 ? (int)lround(1.0 / st.far_theta)
                                        : (int)ceil(st.cutoff_radius / cell - 1e-6);
    int *ix = malloc(v.n * 3 * sizeof *ix);
    assert_non_null(ix);
    for (size_t i = 0; i < v.n; ++i)
        for (int c = 0; c < 3; ++c) /* as the kernels: float, from the grid's origin */
            ix[3 * i + c] = (int)floorf((v.p[3 * i + c] - (float)lo[c]) * (float)(1.0 / cell));
    double pairs = 0;
    for (size_t i = 0; i < v.n; ++i)
        for (size_t j = 0; j < v.n; ++j) {
            if (i == j)
                continue;
            double gap2 = 0;
            int far = 0;
            for (int c = 0; c < 3; ++c) {
                int d = abs(ix[3 * i + c] - ix[3 * j + c]);
                far |= d > reach;
                double g = fmax(d - 1.0, 0.0);
                gap2 += g * g;
            }
            pairs += !far && gap2 * cell * cell <= rc2;
        }
    print_message("%zu points: estimated %.0f pairs a pass, counted %.0f; the pass found %.0f "
                  "within the cutoff; estimated %d passes before the first, ran %d\n",
                  v.n, st.estimated_pairs_per_pass, pairs, st.interactions_per_pass,
                  t.passes_first, st.passes_run);
    /* points on a cell boundary may round to either side: 1e-3 */
    tu_assert_near(st.estimated_pairs_per_pass, pairs, 0, 1e-3, "pairs a pass", 0);
    assert_true(st.interactions_per_pass <= pairs);
    free(ix);
    cls_points_destroy(pts);
}

/* An argument runs only the tests whose names match it (a cmocka pattern). */
int main(int argc, char **argv)
{
    if (argc > 1)
        cmocka_set_test_filter(argv[1]);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_tail_mie),
        cmocka_unit_test(test_tail_hg),
        cmocka_unit_test(test_tail_isotropic),
        cmocka_unit_test(test_tail_per_point_mie),
        cmocka_unit_test(test_tail_off_is_the_plain_series),
        cmocka_unit_test(test_two_lobes_are_the_first_orders_and_the_rest),
        cmocka_unit_test(test_estimate_counts_the_pairs_a_pass_visits),
    };
    return cmocka_run_group_tests(tests, NULL, tu_teardown);
}
