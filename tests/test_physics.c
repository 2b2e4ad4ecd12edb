/* Physics of the point method: energy bookkeeping of `orders` mode.
 *
 * With albedo 1 each point stands for a volume element V = h^3 that scatters
 * the power sigma_e D V C of the light C it received (C is fluence per unit sun).
 * One pass of `orders` mode moves the order-k light to every neighbour; what a
 * neighbour intercepts is again sigma_e D V times what it gathered. Light that
 * leaves the cloud is lost, none is made: the intercepted power of order k+1
 * can never exceed the scattered power of order k. */
#include "testutil_kernels.h"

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

/* The render's two lobes (cls_solve_options.lobes): the first orders' light,
 * still close to the sun's beam, and the later, nearly diffuse orders each
 * shaded with their own direction and R, against one closure for their sum.
 * The built-in cloud (coarse: spacing 1/20 of its size) with HG 0.85, whose
 * closure is exact for light of the HG family, so what differs is only how
 * the orders are grouped: the multiply-scattered light per pixel over the
 * cloud's pixels, against the path tracer's with its noise removed (two
 * seeds). At 160x120 on the default spacing: 0.126 relative RMS with one
 * lobe, 0.093 with two (of the whole image, mie + iso + direct + sky); the far side's light from 0.81 to 0.85 of the truth,
 * the lit side's from 1.15 to 1.11. */
#define LOBE_W 40
#define LOBE_H 30

static double lobe_error(cls_points *pts, int lobes, const float *pa, const float *pb,
                         double *noise_out)
{
    cls_solve_options so = {0};
    so.phase.kind = CLS_PHASE_HG;
    so.phase.g = 0.85;
    so.lobes = lobes;
    cls_solve_stats st;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, &st));
    assert_int_equal(st.lobes, lobes);
    cls_render_options ro = {0};
    ro.width = LOBE_W;
    ro.height = LOBE_H;
    ro.phase = so.phase;
    cls_image *im;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &im, NULL));
    const float *m = cls_image_pixels_const(im);
    double num = 0, den = 0, noise = 0;
    for (int i = 0; i < LOBE_W * LOBE_H; ++i) {
        const float *x = m + i * CLS_CHANNELS, *a = pa + i * CLS_CHANNELS, *b = pb + i * CLS_CHANNELS;
        if (!(0.5 * (a[CLS_CH_A] + b[CLS_CH_A]) > 0.05))
            continue;
        for (int c = 0; c < 3; ++c) {
            /* the points' mie + iso layers, the path tracer's mie (every
             * scattering after the first) */
            double v = (double)x[CLS_CH_MIE_R + c] + x[CLS_CH_ISO_R + c];
            double ref = 0.5 * ((double)a[CLS_CH_MIE_R + c] + b[CLS_CH_MIE_R + c]);
            double e = (double)a[CLS_CH_MIE_R + c] - b[CLS_CH_MIE_R + c];
            num += (v - ref) * (v - ref);
            den += ref * ref;
            noise += 0.25 * e * e;
        }
    }
    cls_image_destroy(im);
    *noise_out = sqrt(noise / den);
    return sqrt(fmax(num - noise, 0.0) / den);
}

static void test_two_lobes_closer_to_path_tracer(void **state)
{
    (void)state;
    cls_points *pts = tu_tool_cloud(1.0 / 20.0);
    cls_render_options ro = {0};
    ro.width = LOBE_W;
    ro.height = LOBE_H;
    ro.phase.kind = CLS_PHASE_HG;
    ro.phase.g = 0.85;
    ro.method = CLS_METHOD_PATHTRACE;
    ro.spp = 2048;
    cls_image *pa, *pb;
    ro.seed = 21;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &pa, NULL));
    ro.seed = 22;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &pb, NULL));
    const float *a = cls_image_pixels_const(pa), *b = cls_image_pixels_const(pb);
    double n1, n2;
    double e1 = lobe_error(pts, 1, a, b, &n1), e2 = lobe_error(pts, 2, a, b, &n2);
    print_message("multiply-scattered light per cloud pixel against the path tracer: relative "
                  "RMS %.4f with one lobe, %.4f with two (path tracer noise %.4f)\n",
                  e1, e2, n1);
    /* The noise's own estimate (some 1,800 pixel-channel differences) is good
     * to ~3 % of noise^2, which must stay under a tenth of e2^2 (as in
     * test_orders_converges_to_path_tracer); measured 0.220 and 0.160 with
     * noise 0.104. */
    assert_true(0.03 * n1 * n1 < 0.1 * e2 * e2);
    assert_true(e2 < 0.85 * e1);
    cls_image_destroy(pa);
    cls_image_destroy(pb);
    cls_points_destroy(pts);
}

/* The nodes of a lattice of spacing h, shifted by off (in spacings), inside
 * the unit ball, density 1: pos4 (malloc'd) and their count. */
static float *ball_points(double h, const double off[3], int *count)
{
    const int m = (int)ceil(1.0 / h) + 1;
    float *pos = malloc((size_t)(2 * m + 1) * (2 * m + 1) * (2 * m + 1) * 16);
    assert_non_null(pos);
    int n = 0;
    for (int i = -m; i <= m; ++i)
        for (int j = -m; j <= m; ++j)
            for (int k = -m; k <= m; ++k) {
                double x = (i + off[0]) * h, y = (j + off[1]) * h, z = (k + off[2]) * h;
                if (x * x + y * y + z * z >= 1.0)
                    continue;
                float *p = pos + 4 * (size_t)n++;
                p[0] = (float)x, p[1] = (float)y, p[2] = (float)z, p[3] = 1.0f;
            }
    *count = n;
    return pos;
}

/* ---- the transfer as a quadrature over the lattice's cells ----
 * A ball of optical radius 3 (sigma_e = 3, radius 1, density 1) on a lattice
 * of spacing h = 0.3 mean free paths, every point with light 1 and the
 * isotropic phase: one pass gathers at each point the light scattered once
 * by the whole ball that reaches it,
 *     G(x) = int sigma exp(-sigma |x - y|) / (4 pi |x - y|^2) dy
 *          = 1/4pi int (1 - exp(-sigma s(x, w))) dw,
 * s the distance to the ball's surface along w (a 64 x 128 direction rule
 * here). At the points more than 2 h inside, cls_shared.h's cell average
 * and the self-cell cube must give G within 0.6 %; with the kernel's
 * centre values alone (cell_k = 0) the mean comes out 0.968, which this
 * bound rejects. */
static void test_transfer_is_the_cell_integral(void **state)
{
    (void)state;
    const double sigma = 3.0, h = 0.1, off[3] = {0.01734, 0.02468, 0.03102};
    int n;
    float *pos = ball_points(h, off, &n);
    float *lr = calloc((size_t)n, 16), *c4 = calloc((size_t)n, 16), *co = malloc((size_t)n * 16);
    for (int i = 0; i < n; ++i) {
        lr[4 * i + 2] = 1.0f;
        lr[4 * i + 3] = 1.0f;
        c4[4 * i] = c4[4 * i + 1] = c4[4 * i + 2] = 1.0f;
    }
    const float *table = tu_phase_table(TU_TAB_ISO);
    cls_pass_params pp; /* no cutoff inside the ball: all of it within reach */
    tu_orders_params(&pp, h, sigma, 1e-6, 2.12, n);
    tu_assert_ok(cls__scatter_pass_host(tu_context(), n, pos, lr, c4, &pp, 2.2, table, co, NULL,
                                        NULL, NULL));
    enum { NU = 64, NP = 128 };
    double sum_ratio = 0, worst = 0;
    int count = 0;
    for (int i = 0; i < n; ++i) {
        const float *p = pos + 4 * (size_t)i;
        double r2 = (double)p[0] * p[0] + (double)p[1] * p[1] + (double)p[2] * p[2];
        if (sqrt(r2) > 1.0 - 2.0 * h || i % 7)
            continue;
        double g = 0;
        for (int a = 0; a < NU; ++a) {
            double mu = -1.0 + 2.0 * (a + 0.5) / NU, st = sqrt(1.0 - mu * mu);
            for (int b = 0; b < NP; ++b) {
                double ph = 2.0 * M_PI * (b + 0.5) / NP, w[3] = {st * cos(ph), st * sin(ph), mu};
                double pw = p[0] * w[0] + p[1] * w[1] + p[2] * w[2];
                double s = -pw + sqrt(pw * pw - (r2 - 1.0));
                g += (1.0 - exp(-sigma * s)) / (NU * NP);
            }
        }
        double ratio = co[4 * i + 1] / g;
        sum_ratio += ratio;
        worst = fmax(worst, fabs(ratio - 1.0));
        count++;
    }
    print_message("transfer against the exact integral over the ball, %d points more than 2 h "
                  "inside: mean ratio %.4f, worst %.4f\n",
                  count, sum_ratio / count, worst);
    assert_true(count > 50);
    assert_true(fabs(sum_ratio / count - 1.0) < 0.006);
    assert_true(worst < 0.012);
    free(pos);
    free(lr);
    free(c4);
    free(co);
}

/* One pass over a ball of points that all hold the same light (direction L,
 * mean resultant R, HG 0.85 through the table): at the ball's centre every
 * direction reaches equally far, so the arriving light has the angular shape
 * of the scattered light itself, mean cosine g R about L, whatever L is. The
 * lattice must neither shorten R nor turn L towards its axes: each pair's
 * direction is the mean over the source cell's cap, not the cap's centre
 * (kernels/scatter.cl, the table's w). */
static void test_lattice_keeps_the_light_direction(void **state)
{
    (void)state;
    const double sigma = 3.0, h = 0.1, g = 0.85, off[3] = {0, 0, 0};
    int n;
    float *pos = ball_points(h, off, &n);
    float *lr = malloc((size_t)n * 16), *c4 = malloc((size_t)n * 16), *co = malloc((size_t)n * 16),
          *ls = malloc((size_t)n * 16);
    const float *table = tu_phase_table(TU_TAB_HG085);
    cls_pass_params pp;
    tu_orders_params(&pp, h, sigma, 1e-6, 2.12, n);
    pp.g1_r = pp.g1_g = pp.g1_b = (float)g;
    const double dirs[2][3] = {{1.0, 0.0, 0.0}, {0.8, 0.5, 0.33}}, rin[2] = {1.0, 0.6};
    for (int d = 0; d < 2; ++d)
        for (int r = 0; r < 2; ++r) {
            const double len = sqrt(dirs[d][0] * dirs[d][0] + dirs[d][1] * dirs[d][1] +
                                    dirs[d][2] * dirs[d][2]);
            for (int i = 0; i < n; ++i) {
                for (int c = 0; c < 3; ++c) {
                    lr[4 * i + c] = (float)(dirs[d][c] / len);
                    c4[4 * i + c] = 1.0f;
                }
                lr[4 * i + 3] = (float)rin[r];
                c4[4 * i + 3] = 0.0f;
            }
            tu_assert_ok(cls__scatter_pass_host(tu_context(), n, pos, lr, c4, &pp, 2.2, table, co,
                                                ls, NULL, NULL));
            double rsum = 0, worst = 0;
            int count = 0;
            for (int i = 0; i < n; ++i) {
                const float *p = pos + 4 * (size_t)i, *s = ls + 4 * (size_t)i;
                if (p[0] * p[0] + p[1] * p[1] + p[2] * p[2] > 0.011f)
                    continue;
                double sl = sqrt((double)s[0] * s[0] + (double)s[1] * s[1] + (double)s[2] * s[2]);
                double cosl = (s[0] * dirs[d][0] + s[1] * dirs[d][1] + s[2] * dirs[d][2]) / (sl * len);
                rsum += sl / s[3] / (g * rin[r]);
                worst = fmax(worst, acos(fmin(cosl, 1.0)) * 180.0 / M_PI);
                count++;
            }
            print_message("L (%.2f, %.2f, %.2f), R %.1f: %d central points, R out / (g R) %.4f, "
                          "L turned by at most %.2f degrees\n",
                          dirs[d][0] / len, dirs[d][1] / len, dirs[d][2] / len, rin[r], count,
                          rsum / count, worst);
            assert_true(count >= 7);
            assert_true(fabs(rsum / count - 1.0) < 0.02);
            assert_true(worst < 1.0);
        }
    free(pos);
    free(lr);
    free(c4);
    free(co);
    free(ls);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_orders_never_create_light_default),
        cmocka_unit_test(test_orders_never_create_light_thick),
        cmocka_unit_test(test_orders_converges_to_path_tracer),
        cmocka_unit_test(test_two_lobes_closer_to_path_tracer),
        cmocka_unit_test(test_transfer_is_the_cell_integral),
        cmocka_unit_test(test_lattice_keeps_the_light_direction),
    };
    return cmocka_run_group_tests(tests, NULL, tu_kernel_teardown);
}
