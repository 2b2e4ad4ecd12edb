/* The far field (kernels/farfield.cl) against the exact gather on the same
 * points: Co per point of near + far against far_field = CLS_FAR_FIELD_OFF.
 *
 * The measure: relative RMS, sqrt(sum_i |Co_i - Co_i^exact|^2 / sum_i
 * |Co_i^exact|^2) over the points (rgb), which weighs every point by its
 * light, and the same restricted to the brighter half of the points.
 *
 * The bounds at theta = 1/2, with theta^2 scaling below it:
 *  - isotropic phase, first order: FAR_BOUND_ISO = 0.1 %. A group replaced by
 *    its light-weighted centroid has no first-order error; a group of extent
 *    s at distance d errs by about (s / d)^2 / 12 times the relative second
 *    derivative of exp(-k d) / d^2, (2 + k d)^2 + 2 with k d <= -ln(eps) = 3:
 *    at most 2.25 theta^2 = 56 % for the nearest groups, a few % on average
 *    over the groups (most are further than one cell in R). The far groups
 *    carry what the near block leaves, 0.7 % of Co at spacing 1/32 (measured
 *    by dropping them), so the expected error is a few % of 0.7 %, and the
 *    bound allows 14 %. Measured 0.08 % (0.045 % before the transfer was
 *    averaged over the group's spread, which at theta = 1, the default,
 *    takes 0.56 % to 0.25 % against a bound of 0.4 %); the cell centre for
 *    the centroid (first order in the offset) 0.19 %, one level dropped
 *    0.88 %: all three fail.
 *  - the default (Mie) phase: FAR_BOUND = 1.5 %. The forward lobe is narrower
 *    than a group seen from its destination (a / d against s / d): the exact
 *    sum samples the peak at each source, the group averages it over its
 *    angular spread (the cone widened by sqrt 2 s_g / d), which is right on
 *    average and not per point. Measured 0.61-0.67 % (first order and eight
 *    passes, 1/32) and 0.83 % (four passes, 1/48); at theta = 1 3.2 % and
 *    1.7 % (bound 6 %), and the light-weighted mean R within 0.0005 of the
 *    exact gather's.
 */
#include "testutil.h"

#include "core/cl.h"
#include "device/device.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define FAR_BOUND 0.015
#define FAR_BOUND_ISO 0.001

typedef struct solved {
    size_t n;
    float *co, *cd;
    float *d, *r;
    cls_solve_stats st;
} solved;

static cls_points *cloud_points(double spacing_rel)
{
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    cls_points *pts;
    cls_points_options po = {0};
    po.spacing_rel = spacing_rel;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_scene_destroy(sc);
    return pts;
}

/* Solves pts with `passes` passes (far field on or off, at theta) and keeps
 * Co, Cd and D in the points' order. */
static void solve(cls_points *pts, int passes, int far, double theta, int fault, int isotropic,
                  solved *out)
{
    cls_solve_options so = {0};
    so.passes = passes;
    so.far_field = far ? 0 : CLS_FAR_FIELD_OFF;
    so.far_theta = theta;
    if (isotropic)
        so.phase.kind = CLS_PHASE_ISOTROPIC;
    tu_context()->far_fault = fault;
    cls_status s = cls_solve(tu_context(), pts, &so, &out->st);
    tu_context()->far_fault = 0;
    tu_assert_ok(s);
    cls_points_view v;
    cls_points_get_view(pts, &v);
    out->n = v.n;
    out->co = malloc(v.n * 12);
    out->cd = malloc(v.n * 12);
    out->d = malloc(v.n * 4);
    out->r = malloc(v.n * 4);
    assert_non_null(out->r);
    memcpy(out->r, v.r, v.n * 4);
    assert_non_null(out->co);
    assert_non_null(out->cd);
    assert_non_null(out->d);
    memcpy(out->co, v.co, v.n * 12);
    memcpy(out->cd, v.cd, v.n * 12);
    memcpy(out->d, v.d, v.n * 4);
}

static void solved_free(solved *s)
{
    free(s->co);
    free(s->cd);
    free(s->d);
    free(s->r);
}

static int cmp_f(const void *a, const void *b)
{
    float x = *(const float *)a, y = *(const float *)b;
    return (x > y) - (x < y);
}

/* Relative RMS of a against the exact e, over all points and over those
 * brighter than the median exact Co. */
static double rel_rms(const solved *a, const solved *e, double *bright)
{
    size_t n = e->n;
    float *lum = malloc(n * 4);
    assert_non_null(lum);
    for (size_t i = 0; i < n; ++i)
        lum[i] = e->co[3 * i] + e->co[3 * i + 1] + e->co[3 * i + 2];
    qsort(lum, n, 4, cmp_f);
    float med = lum[n / 2];
    free(lum);
    double num = 0, den = 0, nb = 0, db = 0;
    for (size_t i = 0; i < n; ++i) {
        double ni = 0, di = 0, li = 0;
        for (int c = 0; c < 3; ++c) {
            double x = a->co[3 * i + c], y = e->co[3 * i + c];
            ni += (x - y) * (x - y);
            di += y * y;
            li += y;
        }
        num += ni;
        den += di;
        if (li >= med) {
            nb += ni;
            db += di;
        }
    }
    if (bright)
        *bright = db > 0 ? sqrt(nb / db) : 0;
    return den > 0 ? sqrt(num / den) : 0;
}

static void compare(double spacing_rel, int passes, double theta, int isotropic, double bound)
{
    cls_points *pts = cloud_points(spacing_rel);
    solved ex, fa;
    solve(pts, passes, 0, 0, 0, isotropic, &ex);
    solve(pts, passes, 1, theta, 0, isotropic, &fa);
    assert_int_equal(ex.st.far_field_used, 0);
    if (!fa.st.far_field_used)
        fail_msg("1/%g: the far field was not used (%d levels)", 1 / spacing_rel,
                 fa.st.far_levels);
    double bright, r = rel_rms(&fa, &ex, &bright);
    /* the light's mean resultant length, light-weighted over the points */
    double dr = 0, rex = 0, wsum = 0;
    for (size_t i = 0; i < ex.n; ++i) {
        double w = ex.co[3 * i] + ex.co[3 * i + 1] + ex.co[3 * i + 2];
        dr += w * ((double)fa.r[i] - ex.r[i]);
        rex += w * ex.r[i];
        wsum += w;
    }
    dr /= wsum;
    rex /= wsum;
    print_message("1/%g, %zu points, %d passes, theta %.3g%s: rel RMS of Co %.4f (bright half "
                  "%.4f), R %.4f (exact %.4f); pairs/point exact %.0f, near %.0f + far %.0f "
                  "groups, %d levels, pyramid %.1f B/point; s/pass exact %.3f, far %.3f\n",
                  1 / spacing_rel, ex.n, passes, fa.st.far_theta, isotropic ? " (isotropic)" : "",
                  r, bright, rex + dr, rex, ex.st.interactions_per_pass / ex.n,
                  fa.st.interactions_per_pass / ex.n, fa.st.far_interactions_per_pass / ex.n,
                  fa.st.far_levels, (double)fa.st.far_device_bytes / ex.n,
                  ex.st.seconds_per_pass, fa.st.seconds_per_pass);
    if (!(r <= bound))
        fail_msg("relative RMS of Co %.4f exceeds the bound %.4f", r, bound);
    /* the groups' light arrives over their cones (farfield.cl): R within the
     * Co bound of the exact gather's */
    if (!isotropic && !(fabs(dr) <= bound * rex))
        fail_msg("mean R %.4f against the exact %.4f: off by more than %.3g of it", rex + dr,
                 rex, bound);
    solved_free(&ex);
    solved_free(&fa);
    cls_points_destroy(pts);
}

/* The first order (the direct light scattered once) and a converged solve. */
static void test_far_matches_exact_cloud(void **state)
{
    (void)state;
    compare(1.0 / 32, 1, 0.5, 1, FAR_BOUND_ISO);
    compare(1.0 / 32, 1, 0.5, 0, FAR_BOUND);
    compare(1.0 / 32, 8, 0.5, 0, FAR_BOUND);
}

/* theta = 1/3 on the denser cloud (at 1/32 its near block reaches r_c): the
 * bound shrinks as theta^2. */
static void test_far_matches_exact_theta_third(void **state)
{
    (void)state;
    compare(1.0 / 48, 1, 1.0 / 3, 1, FAR_BOUND_ISO * 4.0 / 9.0);
}

/* theta = 1, the default: the near block is the 27 cells around the
 * destination's, the bounds those of theta = 1/2 scaled as theta^2. */
static void test_far_matches_exact_theta_one(void **state)
{
    (void)state;
    compare(1.0 / 32, 1, 1.0, 1, FAR_BOUND_ISO * 4);
    compare(1.0 / 32, 1, 1.0, 0, FAR_BOUND * 4);
    compare(1.0 / 32, 8, 1.0, 0, FAR_BOUND * 4);
}

/* The default (far_theta = 0): theta 1/2 for the first CLS_FAR_EARLY_PASSES
 * orders, 1 after them, within theta 1/2's bound: the per-point error of
 * theta 1 comes from the sharp lobe of the first orders (3.2 % at first
 * order against 0.61 %), and the later orders' light is smooth. Measured
 * 0.63 % (1/2 throughout 0.67 %, 1 throughout 1.7 %). */
static void test_far_matches_exact_default(void **state)
{
    (void)state;
    compare(1.0 / 32, 8, 0.0, 0, FAR_BOUND);
}

/* A denser cloud: more levels of groups. */
static void test_far_matches_exact_dense(void **state)
{
    (void)state;
    compare(1.0 / 48, 4, 0.5, 0, FAR_BOUND);
}

/* A wrong grouping must exceed the bound (isotropic, first order: the
 * grouping's own error, no phase lobe). */
static void check_fault(int fault, const char *what, double theta, double bound)
{
    cls_points *pts = cloud_points(1.0 / 32);
    solved ex, fa, bad;
    solve(pts, 1, 0, 0, 0, 1, &ex);
    solve(pts, 1, 1, theta, 0, 1, &fa);
    solve(pts, 1, 1, theta, fault, 1, &bad);
    double r = rel_rms(&fa, &ex, NULL), rb = rel_rms(&bad, &ex, NULL);
    print_message("%s (theta %g): rel RMS of Co %.5f (right grouping %.5f, bound %.5f)\n", what,
                  theta, rb, r, bound);
    if (!(r <= bound) || !(rb > bound))
        fail_msg("%s: rel RMS %.5f (right %.5f) does not exceed the bound %.5f", what, rb, r,
                 bound);
    solved_free(&ex);
    solved_free(&fa);
    solved_free(&bad);
    cls_points_destroy(pts);
}

static void test_far_fault_centre_detected(void **state)
{
    (void)state;
    check_fault(CLS__FAR_FAULT_CENTRE, "cell centre for the centroid", 0.5, FAR_BOUND_ISO);
}

static void test_far_fault_level_detected(void **state)
{
    (void)state;
    check_fault(CLS__FAR_FAULT_DROP_LEVEL, "finest far level dropped", 0.5, FAR_BOUND_ISO);
}

/* The transfer averaged over the group's spread (farfield.cl): without it a
 * group at theta = 1 sends too little. */
static void test_far_fault_no_spread_term_detected(void **state)
{
    (void)state;
    check_fault(CLS__FAR_FAULT_NO_SPREAD_K, "no spread term in the transfer", 1.0,
                FAR_BOUND_ISO * 4);
}

/* Energy with the far field: no order intercepts more than the order before
 * it scattered (albedo 1, isotropic), on the dense cloud. */
static void test_far_orders_never_create_light(void **state)
{
    (void)state;
    cls_points *pts = cloud_points(1.0 / 40);
    double orders[6][3], prev[3] = {0, 0, 0};
    for (int p = 0; p <= 5; ++p) {
        solved s;
        solve(pts, p == 0 ? CLS_PASSES_NONE : p, 1, 0.5, 0, 1, &s);
        if (p > 0 && !s.st.far_field_used)
            fail_msg("the far field was not used");
        double co[3] = {0, 0, 0}, cd[3] = {0, 0, 0};
        for (size_t i = 0; i < s.n; ++i)
            for (int c = 0; c < 3; ++c) {
                co[c] += (double)s.d[i] * s.co[3 * i + c];
                cd[c] += (double)s.d[i] * s.cd[3 * i + c];
            }
        for (int c = 0; c < 3; ++c) {
            orders[p][c] = p == 0 ? cd[c] : co[c] - prev[c];
            prev[c] = p == 0 ? 0 : co[c];
        }
        solved_free(&s);
    }
    for (int k = 0; k < 5; ++k)
        for (int c = 0; c < 3; ++c)
            if (!(orders[k + 1][c] > 0) || !(orders[k + 1][c] <= orders[k][c] * (1 + 1e-5)))
                fail_msg("order %d intercepts %.6g, order %d scattered %.6g (channel %d)", k + 1,
                         orders[k + 1][c], k, orders[k][c], c);
    print_message("intercepted fraction per order: %.3f %.3f %.3f %.3f %.3f\n",
                  orders[1][1] / orders[0][1], orders[2][1] / orders[1][1],
                  orders[3][1] / orders[2][1], orders[4][1] / orders[3][1],
                  orders[5][1] / orders[4][1]);
    cls_points_destroy(pts);
}

/* Bit-identical twice; bad options named. */
static void test_far_deterministic_and_checked(void **state)
{
    (void)state;
    cls_points *pts = cloud_points(1.0 / 32);
    solved a, b;
    solve(pts, 3, 1, 0.5, 0, 0, &a);
    solve(pts, 3, 1, 0.5, 0, 0, &b);
    assert_memory_equal(a.co, b.co, a.n * 12);
    solved_free(&a);
    solved_free(&b);
    cls_solve_options so = {0};
    so.far_theta = 2;
    tu_expect_status(cls_solve(tu_context(), pts, &so, NULL), CLS_ERROR_INVALID_ARGUMENT,
                     "far_theta: 2 must lie in [0.25, 1]");
    so.far_theta = 0;
    so.far_field = 7;
    tu_expect_status(cls_solve(tu_context(), pts, &so, NULL), CLS_ERROR_INVALID_ARGUMENT,
                     "far_field: 7");
    cls_points_destroy(pts);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_far_matches_exact_cloud),
        cmocka_unit_test(test_far_matches_exact_theta_third),
        cmocka_unit_test(test_far_matches_exact_theta_one),
        cmocka_unit_test(test_far_matches_exact_default),
        cmocka_unit_test(test_far_matches_exact_dense),
        cmocka_unit_test(test_far_fault_centre_detected),
        cmocka_unit_test(test_far_fault_level_detected),
        cmocka_unit_test(test_far_fault_no_spread_term_detected),
        cmocka_unit_test(test_far_orders_never_create_light),
        cmocka_unit_test(test_far_deterministic_and_checked),
    };
    return cmocka_run_group_tests(tests, NULL, tu_teardown);
}
