/* Physics of the point method: energy bookkeeping of `orders` mode.
 *
 * With albedo 1 each point stands for a volume element V = h^3 that scatters
 * the power sigma_e D V C of the light C it received (C is fluence per unit sun).
 * One pass of `orders` mode moves the order-k light to every neighbour; what a
 * neighbour intercepts is again sigma_e D V times what it gathered. Light that
 * leaves the cloud is lost, none is made: the intercepted power of order k+1
 * can never exceed the scattered power of order k. */
#include "testutil.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* The built-in cloud at a coarse spacing, solved with `passes` passes of
 * orders mode and the isotropic phase function. Returns the per-channel sum
 * over points of D * Co (scattered light, all orders up to `passes`) and of
 * D * Cd (the direct light, order 0). */
static void solve_sums(int passes, double sigma_rel, double co_sum[3], double cd_sum[3])
{
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    cls_points *pts;
    cls_points_options po = {0};
    po.spacing_rel = 1.0 / 20.0;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_solve_options so = {0};
    so.passes = passes;
    so.sigma_e_rel = sigma_rel;
    so.iteration = CLS_ITER_ORDERS;
    so.phase.kind = CLS_PHASE_ISOTROPIC;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, NULL));
    cls_points_view v;
    cls_points_get_view(pts, &v);
    for (int c = 0; c < 3; ++c)
        co_sum[c] = cd_sum[c] = 0;
    for (size_t i = 0; i < v.n; ++i)
        for (int c = 0; c < 3; ++c) {
            co_sum[c] += (double)v.d[i] * v.co[3 * i + c];
            cd_sum[c] += (double)v.d[i] * v.cd[3 * i + c];
        }
    cls_points_destroy(pts);
    cls_scene_destroy(sc);
}

static void check_orders_never_create_light(double sigma_rel)
{
    /* orders[k] = intercepted power of order k (up to the common factor sigma_e V). */
    double orders[5][3], prev[3] = {0, 0, 0}, cd[3];
    for (int p = 1; p <= 4; ++p) {
        double co[3];
        solve_sums(p, sigma_rel, co, cd);
        for (int c = 0; c < 3; ++c) {
            orders[p][c] = co[c] - prev[c];
            prev[c] = co[c];
        }
    }
    for (int c = 0; c < 3; ++c)
        orders[0][c] = cd[c];
    for (int k = 0; k < 4; ++k)
        for (int c = 0; c < 3; ++c) {
            /* Each order is positive and at most the one before it. The float
             * sums over ~1,000 points carry ~1e-6 relative rounding. */
            if (!(orders[k + 1][c] > 0) || !(orders[k + 1][c] <= orders[k][c] * (1 + 1e-5)))
                fail_msg("sigma %gr: order %d intercepts %.6g, order %d scattered %.6g "
                         "(channel %d): light was created",
                         sigma_rel, k + 1, orders[k + 1][c], k, orders[k][c], c);
        }
    print_message("sigma %gr: intercepted fraction per order: %.3f %.3f %.3f %.3f\n", sigma_rel,
                  orders[1][1] / orders[0][1], orders[2][1] / orders[1][1],
                  orders[3][1] / orders[2][1], orders[4][1] / orders[3][1]);
}

static void test_orders_never_create_light_default(void **state)
{
    (void)state;
    check_orders_never_create_light(12.0);
}

/* Optically thick: most scattered light is intercepted again, so this is where
 * a transfer weight that is too large would show. */
static void test_orders_never_create_light_thick(void **state)
{
    (void)state;
    check_orders_never_create_light(60.0);
}

/* ---- orders mode converges to the path tracer as the spacing shrinks ----
 * The same cloud at three spacings, each rendered twice on the same density
 * field (the resampled grid both renderers share): by `orders` mode and by the
 * path tracer. The phase function is isotropic, so the Mie/isotropic blend
 * plays no part and the point method is a discretised transport equation
 * whose only errors are the spacing (quadrature of the transfer integral and
 * of the march) and the cutoff; eps 0.005 keeps the cutoff's share small. */
#define CONV_W 24
#define CONV_H 18

static double conv_error(double spacing_rel, double *pt_noise)
{
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    cls_points *pts;
    cls_points_options po = {0};
    po.spacing_rel = spacing_rel;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_solve_options so = {0};
    so.passes = 24; /* intercepted fraction ~0.5 per order at 4r: 0.5^24 ~ 6e-8 left */
    so.sigma_e_rel = 4.0;
    so.eps = 0.005;
    so.iteration = CLS_ITER_ORDERS;
    so.phase.kind = CLS_PHASE_ISOTROPIC;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, NULL));

    cls_render_options ro = {0};
    ro.width = CONV_W;
    ro.height = CONV_H;
    ro.no_sky = 1;
    ro.phase.kind = CLS_PHASE_ISOTROPIC;
    cls_image *pm, *pa, *pb;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &pm, NULL));
    ro.method = CLS_METHOD_PATHTRACE;
    ro.spp = 4096;
    ro.seed = 11;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &pa, NULL));
    ro.seed = 12; /* an independent estimate: its difference measures the noise */
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &pb, NULL));
    const float *m = cls_image_pixels_const(pm), *a = cls_image_pixels_const(pa),
                *b = cls_image_pixels_const(pb);
    double num = 0, den = 0, noise = 0;
    for (int i = 0; i < CONV_W * CONV_H; ++i)
        for (int c = 0; c < 3; ++c) {
            double ref = 0.5 * (a[i * CLS_CHANNELS + c] + b[i * CLS_CHANNELS + c]);
            double d = m[i * CLS_CHANNELS + c] - ref;
            double e = a[i * CLS_CHANNELS + c] - b[i * CLS_CHANNELS + c];
            num += d * d;
            den += ref * ref;
            noise += 0.25 * e * e; /* variance of the mean of two */
        }
    /* E|m - ref|^2 = bias^2 + var(ref): report the bias with the noise removed. */
    *pt_noise = sqrt(noise / den);
    num = fmax(num - noise, 0.0);
    cls_image_destroy(pm);
    cls_image_destroy(pa);
    cls_image_destroy(pb);
    cls_points_destroy(pts);
    cls_scene_destroy(sc);
    return sqrt(num / den);
}

static void test_orders_converges_to_path_tracer(void **state)
{
    (void)state;
    const double sp[3] = {1.0 / 12, 1.0 / 18, 1.0 / 27};
    double err[3], noise[3];
    for (int k = 0; k < 3; ++k) {
        err[k] = conv_error(sp[k], &noise[k]);
        print_message("spacing 1/%.0f: relative RMS error against the path tracer %.4f "
                      "(path tracer noise %.4f)\n",
                      1.0 / sp[k], err[k], noise[k]);
    }
    print_message("rate: error ~ h^%.2f\n", log(err[0] / err[2]) / log(sp[0] / sp[2]));
    /* The noise is removed from the error above, and its own estimate (from
     * 1296 pixel-channel differences) is good to ~4 % of noise^2: that
     * uncertainty must stay under a quarter of the finest error^2, so
     * noise < 2.5 err (with the density field the finest error fell below
     * the noise: 0.0084 against 0.017 at 4096 spp). */
    for (int k = 0; k < 3; ++k)
        assert_true(0.04 * noise[k] * noise[k] < 0.25 * err[2] * err[2]);
    /* Monotone, and by a clear step each time (1.5x finer spacing). */
    assert_true(err[1] < 0.9 * err[0]);
    assert_true(err[2] < 0.9 * err[1]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_orders_never_create_light_default),
        cmocka_unit_test(test_orders_never_create_light_thick),
        cmocka_unit_test(test_orders_converges_to_path_tracer),
    };
    return cmocka_run_group_tests(tests, NULL, tu_teardown);
}
