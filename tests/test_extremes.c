/* Numerical stability at the extremes: every solved and rendered value stays
 * finite, non-negative and within physical bounds, and results change
 * smoothly near the edges. Each case names its tolerance and why. */
#include "testutil_kernels.h"
#include "stages/stages.h"
#include "physics/phase.h"

#include <float.h>
#include <stdio.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ---- helpers */

/* Points on a lattice inside a ball of `radius` lattice steps, centred at
 * `centre`, spacing h, density d (or a radial falloff when d < 0). */
static cls_points *ball(double radius, double h, const double centre[3], float d)
{
    int r = (int)ceil(radius);
    size_t cap = (size_t)(2 * r + 1) * (2 * r + 1) * (2 * r + 1), n = 0;
    double *xyz = malloc(cap * 3 * sizeof *xyz);
    float *den = malloc(cap * sizeof *den);
    for (int k = -r; k <= r; ++k)
        for (int j = -r; j <= r; ++j)
            for (int i = -r; i <= r; ++i) {
                double q = sqrt((double)i * i + (double)j * j + (double)k * k);
                if (q > radius)
                    continue;
                xyz[3 * n] = centre[0] + i * h;
                xyz[3 * n + 1] = centre[1] + j * h;
                xyz[3 * n + 2] = centre[2] + k * h;
                den[n++] = d >= 0 ? d : (float)(1.0 - 0.8 * q / radius);
            }
    cls_points *pts;
    tu_assert_ok(cls_points_from_arrays(n, xyz, den, h, &pts));
    free(xyz);
    free(den);
    return pts;
}

static const double origin0[3] = {0, 0, 0};

static void solve_opts(cls_points *pts, cls_iteration it, int passes, double sigma_rel,
                       const double sun[3])
{
    cls_solve_options so = {0};
    so.iteration = it;
    so.passes = passes;
    so.sigma_e_rel = sigma_rel;
    if (sun)
        memcpy(so.sun_dir, sun, sizeof so.sun_dir);
    tu_assert_ok(cls_solve(tu_context(), pts, &so, NULL));
}

/* Every point value finite; light non-negative and saturated at most at
 * CLS_LIGHT_MAX; direct light a transmittance in [0, 1]; R in [0, 1]; L a
 * unit vector (to 1e-4: float normalisation). */
static void check_points(const cls_points *pts, const char *what)
{
    cls_points_view v;
    cls_points_get_view(pts, &v);
    for (size_t i = 0; i < v.n; ++i) {
        double l2 = 0;
        for (int c = 0; c < 3; ++c) {
            float ci = v.ci[3 * i + c], co = v.co[3 * i + c], cd = v.cd[3 * i + c];
            if (!(isfinite(ci) && isfinite(co) && ci >= 0 && co >= 0 && ci <= CLS_LIGHT_MAX))
                fail_msg("%s: point %zu channel %d: Ci %g, Co %g", what, i, c, ci, co);
            if (!(cd >= 0 && cd <= 1))
                fail_msg("%s: point %zu: direct light %g outside [0, 1]", what, i, cd);
            l2 += (double)v.l[3 * i + c] * v.l[3 * i + c];
        }
        if (!(v.r[i] >= 0 && v.r[i] <= 1))
            fail_msg("%s: point %zu: R = %g outside [0, 1]", what, i, v.r[i]);
        if (!(fabs(l2 - 1) < 1e-4))
            fail_msg("%s: point %zu: |L| = %g", what, i, sqrt(l2));
    }
}

static cls_image *render(const cls_points *pts, int w, int h, const cls_camera *cam)
{
    cls_render_options ro = {0};
    ro.width = w;
    ro.height = h;
    if (cam) {
        ro.camera = *cam;
        ro.camera_set = 1;
    }
    cls_image *img;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &img, NULL));
    return img;
}

/* Every channel finite and non-negative, alpha in [0, 1]. Returns mean alpha. */
static double check_image(const cls_image *img, const char *what)
{
    const float *px = cls_image_pixels_const(img);
    size_t n = (size_t)cls_image_width(img) * cls_image_height(img);
    double asum = 0;
    for (size_t i = 0; i < n; ++i) {
        for (int c = 0; c < CLS_CHANNELS; ++c)
            if (!(isfinite(px[i * CLS_CHANNELS + c]) && px[i * CLS_CHANNELS + c] >= 0))
                fail_msg("%s: pixel %zu channel %d = %g", what, i, c, px[i * CLS_CHANNELS + c]);
        float a = px[i * CLS_CHANNELS + CLS_CH_A];
        if (a > 1)
            fail_msg("%s: pixel %zu alpha %g > 1", what, i, a);
        asum += a;
    }
    return asum / n;
}

/* Largest difference of two images relative to the brighter's peak value. */
static double image_rel_diff(const cls_image *a, const cls_image *b)
{
    const float *pa = cls_image_pixels_const(a), *pb = cls_image_pixels_const(b);
    size_t n = (size_t)cls_image_width(a) * cls_image_height(a) * CLS_CHANNELS;
    double peak = 1e-30, diff = 0;
    for (size_t i = 0; i < n; ++i) {
        peak = fmax(peak, fmax(fabs(pa[i]), fabs(pb[i])));
        diff = fmax(diff, fabs((double)pa[i] - pb[i]));
    }
    return diff / peak;
}

/* ---- extinction from nearly transparent to opaque */

/* sigma_e from 1e-4 to 1e4 per unit length on a ball of radius 1: exp()
 * underflows and denormals appear at the top end, the cutoff reaches across
 * the cloud at the bottom. Everything stays finite and opacity rises
 * monotonically with sigma_e. */
static void test_sigma_e_from_1e_minus4_to_1e4(void **state)
{
    (void)state;
    double prev = -1;
    for (int e = -4; e <= 4; e += 2) {
        cls_points *pts = ball(8, 1.0 / 8, origin0, 1.0f); /* radius 1 */
        /* sigma_e_rel is per largest extent (2 units): sigma_e = rel / 2 */
        solve_opts(pts, CLS_ITER_ORDERS, 3, 2.0 * pow(10, e), NULL);
        char what[64];
        snprintf(what, sizeof what, "sigma_e 1e%d", e);
        check_points(pts, what);
        cls_image *img = render(pts, 24, 24, NULL);
        double a = check_image(img, what);
        if (!(a > prev))
            fail_msg("%s: mean alpha %.6g, not above %.6g at the smaller sigma_e", what, a, prev);
        prev = a;
        cls_image_destroy(img);
        cls_points_destroy(pts);
    }
    /* at 1e4 the ball is opaque wherever a ray meets it: the default view
     * frames the bounding box's diagonal, so the ball covers ~20% of it */
    assert_true(prev > 0.15);
}

/* Densities exactly 1 and exactly 0: an all-zero cloud scatters nothing and
 * renders transparent (alpha exactly 0, no light) instead of failing. */
static void test_density_exactly_zero_and_one(void **state)
{
    (void)state;
    cls_points *one = ball(6, 0.1, origin0, 1.0f), *zero = ball(6, 0.1, origin0, 0.0f);
    solve_opts(one, CLS_ITER_ORDERS, 2, 0, NULL);
    solve_opts(zero, CLS_ITER_ORDERS, 2, 0, NULL);
    check_points(one, "density 1");
    check_points(zero, "density 0");
    cls_image *a = render(one, 24, 24, NULL), *b = render(zero, 24, 24, NULL);
    assert_true(check_image(a, "density 1") > 0.1);
    const float *px = cls_image_pixels_const(b);
    for (size_t i = 0; i < (size_t)24 * 24 * CLS_CHANNELS; ++i)
        if (px[i] != 0.0f)
            fail_msg("all-zero density: value %zu is %g, expected exactly 0", i, px[i]);
    /* thesis mode scatters with Ad = 1 between zero-density points (Eq 3),
     * which must stay finite too */
    solve_opts(zero, CLS_ITER_THESIS, 3, 0, NULL);
    check_points(zero, "density 0, thesis");
    cls_image_destroy(a);
    cls_image_destroy(b);
    cls_points_destroy(one);
    cls_points_destroy(zero);
}

/* ---- degenerate point sets */

static void test_one_point_and_coincident_points(void **state)
{
    (void)state;
    const double p1[3] = {3, 4, 5};
    const double p2[6] = {1, 1, 1, 1, 1, 1};
    double *many = malloc(500 * 3 * sizeof *many);
    for (int i = 0; i < 1500; ++i)
        many[i] = -2.5;
    struct { size_t n; const double *xyz; const char *what; } cases[] = {
        {1, p1, "one point"}, {2, p2, "two coincident points"}, {500, many, "500 coincident points"}};
    for (int k = 0; k < 3; ++k)
        for (int it = 0; it < 2; ++it) {
            cls_points *pts;
            tu_assert_ok(cls_points_from_arrays(cases[k].n, cases[k].xyz, NULL, 0.1, &pts));
            solve_opts(pts, it ? CLS_ITER_THESIS : CLS_ITER_ORDERS, 3, 0, NULL);
            check_points(pts, cases[k].what);
            cls_image *img = render(pts, 16, 16, NULL);
            check_image(img, cases[k].what);
            cls_image_destroy(img);
            cls_points_destroy(pts);
        }
    free(many);
}

/* 10^6 points: binning, passes and the render at a size where int32 index
 * arithmetic and buffer sizes matter. A short cutoff keeps it quick. */
static void test_a_million_points(void **state)
{
    (void)state;
    const int m = 100;
    size_t n = (size_t)m * m * m;
    double *xyz = malloc(n * 3 * sizeof *xyz);
    for (size_t i = 0; i < n; ++i) {
        xyz[3 * i] = (double)(i % m);
        xyz[3 * i + 1] = (double)(i / m % m);
        xyz[3 * i + 2] = (double)(i / ((size_t)m * m));
    }
    cls_points *pts;
    tu_assert_ok(cls_points_from_arrays(n, xyz, NULL, 1.0, &pts));
    free(xyz);
    assert_int_equal(cls_points_count(pts), n);
    cls_solve_options so = {0};
    so.passes = 2;
    so.sigma_e = 1.5; /* r_c = -ln(0.05) / 1.5 = 2 spacings */
    cls_solve_stats st;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, &st));
    assert_true(st.interactions_per_pass > 1e7);
    check_points(pts, "a million points");
    cls_image *img = render(pts, 32, 32, NULL);
    check_image(img, "a million points");
    cls_image_destroy(img);
    cls_points_destroy(pts);
}

/* ---- far away and at other scales */

/* The same cloud offset by 10^6 units, and scaled by 1e-4 and 1e4 (with
 * sigma_e scaled to keep the optical thickness): positions are kept relative
 * to the cloud's centre in double, so the images agree to float rounding
 * (1e-4 of the peak: the march accumulates a few hundred float steps). */
static void test_offset_and_scaled_clouds_render_the_same(void **state)
{
    (void)state;
    const double far[3] = {1e6, -1e6, 1e6};
    const double scales[4] = {1, 1, 1e-4, 1e4};
    const double *centres[4] = {origin0, far, origin0, far};
    cls_image *ref = NULL;
    for (int k = 0; k < 4; ++k) {
        cls_points *pts = ball(7, 0.1 * scales[k], centres[k], -1.0f);
        solve_opts(pts, CLS_ITER_ORDERS, 3, 10, NULL);
        check_points(pts, "offset/scaled");
        cls_image *img = render(pts, 32, 24, NULL);
        check_image(img, "offset/scaled");
        if (!ref) {
            ref = img;
        } else {
            double d = image_rel_diff(ref, img);
            if (d > 1e-4)
                fail_msg("cloud at (%g, %g, %g) scaled %g: image differs by %.3g of the peak", centres[k][0],
                         centres[k][1], centres[k][2], scales[k], d);
            cls_image_destroy(img);
        }
        cls_points_destroy(pts);
    }
    cls_image_destroy(ref);
}

/* ---- sun and camera at the edges */

/* The sun exactly along an axis (zero direction components in the slab tests)
 * and 1e-5 radians off it: the images agree to 1e-3 of the peak (the change of
 * the geometry itself is 1e-5); a grazing sun and a camera inside the cloud,
 * looking along the sun (the glory direction) and against it, stay finite. */
static void test_sun_and_camera_at_the_edges(void **state)
{
    (void)state;
    const double axis[3] = {0, -1, 0}, near_axis[3] = {1e-5, -1, 0};
    cls_image *img[2];
    for (int k = 0; k < 2; ++k) {
        cls_points *pts = ball(7, 0.1, origin0, -1.0f);
        solve_opts(pts, CLS_ITER_ORDERS, 3, 10, k ? near_axis : axis);
        check_points(pts, "sun along an axis");
        img[k] = render(pts, 32, 24, NULL);
        check_image(img[k], "sun along an axis");
        cls_points_destroy(pts);
    }
    double d = image_rel_diff(img[0], img[1]);
    if (d > 1e-3)
        fail_msg("sun along -y and 1e-5 off it: images differ by %.3g of the peak", d);
    cls_image_destroy(img[0]);
    cls_image_destroy(img[1]);

    /* grazing: the sun along +x skims the ball's top row of points */
    const double graze[3] = {1, -1e-7, 0};
    cls_points *pts = ball(7, 0.1, origin0, -1.0f);
    solve_opts(pts, CLS_ITER_THESIS, 4, 10, graze);
    check_points(pts, "grazing sun");
    const cls_camera cams[3] = {
        {{0.05, 0.02, 0.01}, {1, 0.3, 0.2}, {0, 1, 0}, 60},      /* inside the cloud */
        {{-3, 0, 0}, {0, 0, 0}, {0, 1, 0}, 30},                  /* along the sun: glory */
        {{3, 0, 0}, {0, 0, 0}, {0, 1, 0}, 30},                   /* against the sun */
    };
    for (int k = 0; k < 3; ++k) {
        cls_image *im = render(pts, 24, 24, &cams[k]);
        double a = check_image(im, "camera at the edges");
        assert_true(a > 0.01);
        cls_image_destroy(im);
    }
    /* looking straight up along an axis with up = the view direction */
    cls_camera up = {{0, -3, 0}, {0, 0, 0}, {0, 1, 0}, 30};
    cls_image *im = render(pts, 16, 16, &up);
    check_image(im, "camera along up");
    cls_image_destroy(im);
    cls_points_destroy(pts);
}

/* ---- many passes and the iteration models' energy */

/* thesis re-scatters all light every pass: 40 passes grow it by many orders
 * of magnitude; it must saturate at CLS_LIGHT_MAX, never reach Inf or NaN,
 * and R stays in [0, 1] as Eq 1 drives it. */
static void test_many_thesis_passes_saturate(void **state)
{
    (void)state;
    cls_points *pts = ball(6, 0.1, origin0, 1.0f);
    solve_opts(pts, CLS_ITER_THESIS, 40, 20, NULL);
    check_points(pts, "40 thesis passes");
    cls_points_view v;
    cls_points_get_view(pts, &v);
    float mx = 0;
    for (size_t i = 0; i < 3 * v.n; ++i)
        mx = fmaxf(mx, v.ci[i]);
    assert_true(mx >= CLS_LIGHT_MAX * 0.999f); /* it did saturate */
    cls_image *img = render(pts, 16, 16, NULL);
    check_image(img, "40 thesis passes");
    cls_image_destroy(img);
    cls_points_destroy(pts);
}

/* orders never creates light: the power scattered by each order
 * (sum of sigma_e D h^3 C_k) is at most the previous order's, starting from
 * the direct light, for an isotropic and a strongly forward phase function.
 * Tolerance 1e-5 relative: float sums over ~10^3 points. */
static void test_orders_never_creates_light(void **state)
{
    (void)state;
    const char *phases[2] = {"isotropic", "draine:20"};
    for (int ph = 0; ph < 2; ++ph) {
        double prev_total = 0, prev_order = -1;
        for (int k = 0; k <= 5; ++k) {
            cls_points *pts = ball(7, 0.1, origin0, -1.0f);
            cls_solve_options so = {0};
            so.passes = k ? k : CLS_PASSES_NONE;
            so.sigma_e_rel = 20;
            tu_assert_ok(cls_phase_parse(phases[ph], &so.phase));
            tu_assert_ok(cls_solve(tu_context(), pts, &so, NULL));
            cls_points_view v;
            cls_points_get_view(pts, &v);
            double total = 0; /* scattered power of all orders so far (or direct, k = 0) */
            for (size_t i = 0; i < v.n; ++i)
                total += v.d[i] * (k ? v.co[3 * i + 1] : v.cd[3 * i + 1]);
            if (k == 0) {
                prev_order = total;
            } else {
                double order = total - prev_total;
                if (!(order >= -1e-5 * total && order <= prev_order * (1 + 1e-5)))
                    fail_msg("%s: order %d carries %.6g, the one before %.6g: light was created",
                             phases[ph], k, order, prev_order);
                prev_order = order;
            }
            prev_total = k ? total : 0;
            cls_points_destroy(pts);
        }
    }
}

/* ---- float32 accumulation */

/* One pass on 10^5 points in float against a double-precision sum for 300
 * destinations, and against itself with the points in another order (which
 * changes the summation order). Isotropic phase: the sums, not the table, are
 * under test. Tolerances: 1e-4 relative against double (a few hundred float
 * terms: ~sqrt(n) * 6e-8 at worst, 100x margin); 1e-5 between orders. */
static void test_float_pass_on_1e5_points_matches_double(void **state)
{
    (void)state;
    const int m = 47; /* 47^3 = 103823 points */
    const int n = m * m * m;
    const double h = 0.1;
    float *pos = malloc((size_t)n * 16), *lr = malloc((size_t)n * 16), *c4 = malloc((size_t)n * 16);
    uint64_t s = 12345;
    for (int i = 0; i < n; ++i) {
        s = s * 6364136223846793005ULL + 1442695040888963407ULL;
        double u = (double)(s >> 11) / 9007199254740992.0;
        pos[4 * i] = (float)((i % m) * h);
        pos[4 * i + 1] = (float)((i / m % m) * h);
        pos[4 * i + 2] = (float)((i / (m * m)) * h);
        pos[4 * i + 3] = (float)(0.3 + 0.7 * u);
        lr[4 * i] = 1; lr[4 * i + 1] = 0; lr[4 * i + 2] = 0; lr[4 * i + 3] = (float)u;
        for (int c = 0; c < 3; ++c)
            c4[4 * i + c] = (float)(0.5 + u * (c + 1));
        c4[4 * i + 3] = 0;
    }
    float *table = malloc(CLS_PHASE_TABLE_BYTES);
    cls_phase iso = {CLS_PHASE_ISOTROPIC, 0, 0, NULL};
    tu_assert_ok(cls__phase_table(&iso, table));
    cls_pass_params pp;
    double rc = -log(0.05) / 10.0;
    tu_orders_params(&pp, h, 10.0, 0.05, rc, n);
    float *co = malloc((size_t)n * 16), *ls = malloc((size_t)n * 16);
    tu_assert_ok(cls__scatter_pass_host(tu_context(), n, pos, lr, c4, &pp, rc, table, co, ls, NULL, NULL));
    for (int t = 0; t < 300; ++t) {
        int di = (int)((uint64_t)t * 2654435761u % (uint64_t)n);
        double acc[3] = {0, 0, 0};
        const float *pd = pos + 4 * di;
        for (int j = 0; j < n; ++j) {
            if (j == di)
                continue;
            const float *ps = pos + 4 * j;
            double dx = pd[0] - ps[0], dy = pd[1] - ps[1], dz = pd[2] - ps[2];
            double d2 = dx * dx + dy * dy + dz * dz;
            if (d2 > pp.cutoff2)
                continue;
            double d = sqrt(d2), ad = exp(-d * 0.5 * (ps[3] + pd[3]) * pp.sigma_e);
            if (ad < pp.eps)
                continue;
            double geom = pp.sigma_e * ps[3] * pp.volume / (4 * M_PI) / fmax(d2, pp.a2) *
                          CLS_CELL_K((double)pp.cell_k, fmin(1 / d, 1 / (double)pp.a),
                                     0.5 * (ps[3] + pd[3]) * pp.sigma_e);
            for (int c = 0; c < 3; ++c)
                acc[c] += ad * geom * c4[4 * j + c]; /* isotropic: blend = 1 */
        }
        for (int c = 0; c < 3; ++c)
            acc[c] += CLS_SELF_TERM((double)pp.sigma_e * pd[3] * pp.h) * c4[4 * di + c];
        for (int c = 0; c < 3; ++c)
            tu_assert_near(co[4 * di + c], acc[c], 1e-9, 1e-4, "Co against double", (size_t)di);
    }
    /* the same points reversed: each cell's points are summed in another order */
    float *pos2 = malloc((size_t)n * 16), *lr2 = malloc((size_t)n * 16), *c42 = malloc((size_t)n * 16),
          *co2 = malloc((size_t)n * 16);
    for (int i = 0; i < n; ++i) {
        memcpy(pos2 + 4 * i, pos + 4 * (n - 1 - i), 16);
        memcpy(lr2 + 4 * i, lr + 4 * (n - 1 - i), 16);
        memcpy(c42 + 4 * i, c4 + 4 * (n - 1 - i), 16);
    }
    tu_assert_ok(cls__scatter_pass_host(tu_context(), n, pos2, lr2, c42, &pp, rc, table, co2, ls, NULL, NULL));
    for (int i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c)
            tu_assert_near(co2[4 * (n - 1 - i) + c], co[4 * i + c], 1e-9, 1e-5, "Co, reversed order",
                           (size_t)i);
    free(pos); free(lr); free(c4); free(co); free(ls); free(table);
    free(pos2); free(lr2); free(c42); free(co2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sigma_e_from_1e_minus4_to_1e4),
        cmocka_unit_test(test_density_exactly_zero_and_one),
        cmocka_unit_test(test_one_point_and_coincident_points),
        cmocka_unit_test(test_a_million_points),
        cmocka_unit_test(test_offset_and_scaled_clouds_render_the_same),
        cmocka_unit_test(test_sun_and_camera_at_the_edges),
        cmocka_unit_test(test_many_thesis_passes_saturate),
        cmocka_unit_test(test_orders_never_creates_light),
        cmocka_unit_test(test_float_pass_on_1e5_points_matches_double),
    };
    return cmocka_run_group_tests(tests, NULL, tu_teardown);
}
