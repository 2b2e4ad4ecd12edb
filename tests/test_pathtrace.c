/* The reference path tracer checked by physics, not by golden images: a
 * white furnace, a thin slab against the analytic single-scattering answer,
 * the Monte Carlo convergence rate, determinism and progressiveness; and the
 * density export read back against the points it came from. */
#include "testutil.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define W 32
#define H 24
#define NPIX (W * H)

/* A box of lattice points nx x ny x nz of spacing h centred on the origin,
 * density from dens(i, j, k) (NULL = 1). */
static cls_points *box_points(int nx, int ny, int nz, double h,
                              float (*dens)(int, int, int))
{
    size_t n = (size_t)nx * ny * nz;
    double *xyz = malloc(3 * n * sizeof *xyz);
    float *d = malloc(n * sizeof *d);
    assert_non_null(xyz);
    assert_non_null(d);
    size_t m = 0;
    for (int k = 0; k < nz; ++k)
        for (int j = 0; j < ny; ++j)
            for (int i = 0; i < nx; ++i, ++m) {
                xyz[3 * m] = (i - 0.5 * (nx - 1)) * h;
                xyz[3 * m + 1] = (j - 0.5 * (ny - 1)) * h;
                xyz[3 * m + 2] = (k - 0.5 * (nz - 1)) * h;
                d[m] = dens ? dens(i, j, k) : 1.0f;
            }
    cls_points *pts;
    tu_assert_ok(cls_points_from_arrays(n, xyz, d, h, &pts));
    free(xyz);
    free(d);
    return pts;
}

/* A lumpy density: a ball with a smooth bump pattern, 0 outside. */
static float lumpy(int i, int j, int k)
{
    double x = (i - 7.5) / 8, y = (j - 7.5) / 8, z = (k - 7.5) / 8;
    double r2 = x * x + y * y + z * z;
    if (r2 > 1)
        return 0.0f;
    return (float)(0.25 + 0.75 * (0.5 + 0.5 * sin(5 * x) * cos(4 * y + 1) * cos(3 * z)) *
                              (1 - r2));
}

static void front_camera(cls_render_options *ro, double dist, double fov)
{
    ro->camera_set = 1;
    ro->camera.eye[0] = 0.3 * dist;
    ro->camera.eye[1] = 0.2 * dist;
    ro->camera.eye[2] = dist;
    ro->camera.up[1] = 1;
    ro->camera.yfov_deg = fov;
}

static cls_image *render(cls_points *pts, const cls_render_options *ro)
{
    cls_image *img = NULL;
    cls_render_stats rs;
    tu_assert_ok(cls_render(tu_context(), pts, ro, &img, &rs));
    assert_int_equal(cls_image_width(img), ro->width);
    return img;
}

/* Albedo 1, no sun, a uniform sky: light is only redistributed, so every
 * pixel's RGB plus the sky seen through the cloud, sky * (1 - A), is the sky.
 * The image is rendered as 16 independent batches (spp_offset), whose spread
 * gives each pixel's standard error; every pixel must lie within 6 standard
 * errors (with 16 batches a t-statistic beyond 6 has probability 3e-5, so
 * about 0.07 false alarms over 2304 pixel channels) plus 2e-6 relative for
 * float sums, and the mean over the image within 4 of its standard errors.
 * With an isotropic or HG phase every path carries weight 1 and the check is
 * exact; the Mie table is the one that exercises the CDF sampling weights. */
static void furnace(const cls_phase *ph, const char *what)
{
    cls_points *pts = box_points(12, 10, 8, 0.1, NULL);
    cls_solve_options med = {0};
    med.sigma_e = 30; /* optical thickness 24 to 36 across: many scatterings */
    cls_render_options ro = {0};
    ro.width = W;
    ro.height = H;
    front_camera(&ro, 3.0, 35);
    ro.method = CLS_METHOD_PATHTRACE;
    ro.medium = &med;
    ro.phase = *ph;
    ro.sun_set = 1; /* colour 0: no sun */
    ro.sky[0] = 0.2; ro.sky[1] = 0.3; ro.sky[2] = 0.5;
    ro.seed = 7;
    enum { BATCHES = 16, SPP = 4 };
    double *sum = calloc(NPIX * 3, sizeof *sum), *sum2 = calloc(NPIX * 3, sizeof *sum2);
    double alpha_sum = 0;
    for (int b = 0; b < BATCHES; ++b) {
        ro.spp = SPP;
        ro.spp_offset = b * SPP;
        cls_image *img = render(pts, &ro);
        const float *px = cls_image_pixels_const(img);
        for (int i = 0; i < NPIX; ++i) {
            const float *p = px + (size_t)i * CLS_CHANNELS;
            alpha_sum += p[CLS_CH_A];
            for (int c = 0; c < 3; ++c) {
                double v = p[CLS_CH_R + c] + ro.sky[c] * (1.0 - p[CLS_CH_A]);
                sum[3 * i + c] += v;
                sum2[3 * i + c] += v * v;
            }
            assert_true(p[CLS_CH_ISO_R] == 0.0f && p[CLS_CH_DIRECT_G] == 0.0f);
        }
        cls_image_destroy(img);
    }
    /* the cloud covers a good part of the picture */
    assert_true(alpha_sum / (BATCHES * NPIX) > 0.2);
    double img_dev[3] = {0, 0, 0}, img_var[3] = {0, 0, 0};
    for (int i = 0; i < NPIX; ++i)
        for (int c = 0; c < 3; ++c) {
            double m = sum[3 * i + c] / BATCHES;
            double var = fmax(sum2[3 * i + c] / BATCHES - m * m, 0) * BATCHES / (BATCHES - 1);
            double se = sqrt(var / BATCHES);
            double tol = 6 * se + 2e-6 * ro.sky[c];
            if (!(fabs(m - ro.sky[c]) <= tol))
                fail_msg("%s furnace: pixel %d channel %d: %.7g, sky %.7g, tolerance %.3g", what, i,
                         c, m, ro.sky[c], tol);
            img_dev[c] += m - ro.sky[c];
            img_var[c] += var / BATCHES;
        }
    for (int c = 0; c < 3; ++c) {
        double mean = img_dev[c] / NPIX, se = sqrt(img_var[c]) / NPIX;
        if (!(fabs(mean) <= 4 * se + 2e-6 * ro.sky[c]))
            fail_msg("%s furnace: image mean deviation %.3g in channel %d, standard error %.3g",
                     what, mean, c, se);
    }
    free(sum);
    free(sum2);
    cls_points_destroy(pts);
}

static void test_white_furnace(void **state)
{
    (void)state;
    cls_phase mie = {0}, hg = {CLS_PHASE_HG, 0.7, 0, NULL}, iso = {CLS_PHASE_ISOTROPIC, 0, 0, NULL};
    furnace(&mie, "mie");
    furnace(&hg, "hg:0.7");
    furnace(&iso, "isotropic");
}

/* A laterally wide homogeneous slab seen along its normal, lit by the sun at
 * angle a from the normal (mu = cos a) on the camera's side. For a density
 * that depends only on depth, with tau(u) the optical depth from the top
 * down to depth u, the sun's optical depth to that point is tau(u) / mu and
 * the single-scattered radiance is
 *   L1 = int sigma(u) p(theta) E exp(-tau(u) (1 + 1/mu)) du
 *      = p(theta) E mu / (1 + mu) * (1 - exp(-tau_total (1 + 1/mu))),
 * whatever the profile: the resample grid's linear ramps at the faces (one
 * spacing each, half a spacing of optical depth each) only enter through
 * tau_total = sigma_e (thickness between the outer point planes + h).
 * cos(theta) = dot(sun travel direction, towards the eye) = -mu. The DIRECT
 * channel is exactly the single-scattered sun, so the check is free of
 * multiple scattering; tau_total = 0.05 keeps the sum (RGB) close to it too
 * (see the bound below).
 * Tolerance: 4 standard errors of the image mean (pixels are independent,
 * 768 of them x 512 spp) plus 0.3% for the view rays' tilt (the 4 degree field
 * of view lengthens the paths by at most 1/cos(2.5 deg) - 1 = 0.1%) and the
 * disc-averaged level-0 table (HG smoothed over 0.27 degrees). */
static void slab(const cls_phase *ph, double a_deg, const char *what)
{
    const double h = 0.1;
    const int nz = 5; /* 4 spacings between the outer planes */
    cls_points *pts = box_points(61, 61, nz, h, NULL);
    const double tau = 0.05, thick = (nz - 1) * h + h;
    double mu = cos(a_deg * M_PI / 180.0);
    cls_solve_options med = {0};
    med.sigma_e = tau / thick;
    med.sun_dir[0] = sin(a_deg * M_PI / 180.0);
    med.sun_dir[2] = -mu;
    cls_render_options ro = {0};
    ro.width = W;
    ro.height = H;
    ro.camera_set = 1;
    ro.camera.eye[2] = 4.0;
    ro.camera.up[1] = 1;
    ro.camera.yfov_deg = 4;
    ro.method = CLS_METHOD_PATHTRACE;
    ro.medium = &med;
    ro.phase = *ph;
    ro.no_sky = 1;
    ro.spp = 512;
    ro.seed = 3;
    cls_image *img = render(pts, &ro);
    double f[3];
    tu_assert_ok(cls_phase_eval(ph, acos(-mu), f));
    double expect = f[1] / (4 * M_PI) * mu / (1 + mu) * (1 - exp(-tau * (1 + 1 / mu)));
    const float *px = cls_image_pixels_const(img);
    double s = 0, s2 = 0, rgb = 0;
    for (int i = 0; i < NPIX; ++i) {
        double v = px[(size_t)i * CLS_CHANNELS + CLS_CH_DIRECT_G];
        s += v;
        s2 += v * v;
        rgb += px[(size_t)i * CLS_CHANNELS + CLS_CH_G];
    }
    double mean = s / NPIX, var = fmax(s2 / NPIX - mean * mean, 0) * NPIX / (NPIX - 1);
    double se = sqrt(var / NPIX), tol = 4 * se + 3e-3 * expect;
    if (!(fabs(mean - expect) <= tol))
        fail_msg("%s slab: single scattering %.7g, analytic %.7g (tolerance %.3g)", what, mean,
                 expect, tol);
    rgb /= NPIX;
    print_message("%s slab: single %.6g +- %.2g (analytic %.6g), all orders %.6g\n", what, mean,
                  se, expect, rgb);
    /* The higher orders add light. With the isotropic phase function the
     * second order of a thin slab is of order tau (1 + ln(1/tau)) = 0.2 of
     * the first (grazing paths are long), which bounds it here; an
     * anisotropic one seen in its weak backward lobe gets relatively more. */
    double bound = ph->kind == CLS_PHASE_ISOTROPIC ? (1 + tau * (1 + log(1 / tau))) * expect + tol
                                                   : INFINITY;
    if (!(rgb >= mean - 4 * se && rgb <= bound))
        fail_msg("%s slab: all orders %.7g against single %.7g", what, rgb, expect);
    cls_image_destroy(img);
    cls_points_destroy(pts);
}

static void test_thin_slab_single_scattering(void **state)
{
    (void)state;
    cls_phase iso = {CLS_PHASE_ISOTROPIC, 0, 0, NULL}, hg = {CLS_PHASE_HG, 0.5, 0, NULL};
    slab(&iso, 45, "isotropic");
    /* HG at 135 degrees: 0.27 of isotropic, where the opposite sign
     * convention would give 1.87 */
    slab(&hg, 45, "hg:0.5");
    slab(&hg, 20, "hg:0.5 steep sun");
}

/* The RMS error against an independent high-spp image (samples from 2^20
 * on) falls like 1/sqrt(spp): with per-sample variance v, its square is
 * v (1/N + 1/1024), so the ratios for N = 4, 16, 64 are 1.988 and 1.955.
 * Each RMS is over 2304 pixel channels, so a ratio fluctuates by a few per
 * cent; the tolerance of 15% still rejects a biased estimator (ratio towards
 * 1) or correlated samples. */
static void test_convergence_rate(void **state)
{
    (void)state;
    cls_points *pts = box_points(16, 16, 16, 0.08, lumpy);
    cls_solve_options med = {0};
    med.sigma_e = 12;
    med.phase.kind = CLS_PHASE_HG;
    med.phase.g = 0.6;
    cls_render_options ro = {0};
    ro.width = W;
    ro.height = H;
    front_camera(&ro, 3.5, 30);
    ro.method = CLS_METHOD_PATHTRACE;
    ro.medium = &med;
    ro.seed = 11;
    ro.spp = 1024;
    ro.spp_offset = 1 << 20;
    cls_image *ref = render(pts, &ro);
    const float *pr = cls_image_pixels_const(ref);
    double rms[3];
    const int spp[3] = {4, 16, 64};
    for (int t = 0; t < 3; ++t) {
        ro.spp = spp[t];
        ro.spp_offset = 0;
        cls_image *img = render(pts, &ro);
        const float *p = cls_image_pixels_const(img);
        double e = 0;
        for (int i = 0; i < NPIX; ++i)
            for (int c = 0; c < 3; ++c) {
                double d = p[(size_t)i * CLS_CHANNELS + c] - pr[(size_t)i * CLS_CHANNELS + c];
                e += d * d;
            }
        rms[t] = sqrt(e / (NPIX * 3));
        cls_image_destroy(img);
    }
    assert_true(rms[2] > 0);
    double want1 = sqrt((1.0 / 4 + 1.0 / 1024) / (1.0 / 16 + 1.0 / 1024));
    double want2 = sqrt((1.0 / 16 + 1.0 / 1024) / (1.0 / 64 + 1.0 / 1024));
    double r1 = rms[0] / rms[1], r2 = rms[1] / rms[2];
    if (!(fabs(r1 / want1 - 1) < 0.15 && fabs(r2 / want2 - 1) < 0.15))
        fail_msg("RMS %.4g %.4g %.4g: ratios %.3f %.3f, expected %.3f %.3f", rms[0], rms[1],
                 rms[2], r1, r2, want1, want2);
    cls_image_destroy(ref);
    cls_points_destroy(pts);
}

/* Image mean and standard error (over pixels) of channel ch. */
static void channel_mean(const cls_image *img, int ch, double *mean, double *se)
{
    const float *p = cls_image_pixels_const(img);
    int n = cls_image_width(img) * cls_image_height(img);
    double s = 0, s2 = 0;
    for (int i = 0; i < n; ++i) {
        double v = p[(size_t)i * CLS_CHANNELS + ch];
        s += v;
        s2 += v * v;
    }
    *mean = s / n;
    *se = sqrt(fmax(s2 / n - *mean * *mean, 0) / (n - 1));
}

/* The two direction samplers agree: HG g = 0.7 sampled analytically and the
 * same function given as a table (sampled by the inverse CDF) give the same
 * multiply scattered light (MIE layer, which depends on every sampled
 * direction) within 4 combined standard errors plus 2% (the table is
 * linear between 0.1 degree rows). Both are inverse CDFs fed the same random
 * numbers (one seed), so in practice they agree far closer than that. The
 * check has the power to see a wrong sampler: g = -0.7 sampled analytically
 * must fall outside the tolerance. */
static void test_phase_samplers_agree(void **state)
{
    (void)state;
    char csv[4096];
    snprintf(csv, sizeof csv, "%s", tu_tmp("hg07.csv"));
    FILE *f = fopen(csv, "w");
    assert_non_null(f);
    fprintf(f, "theta_deg,r,g,b\n");
    for (int i = 0; i <= 1800; ++i) {
        double c = cos(i * 0.1 * M_PI / 180), g = 0.7, d = 1 + g * g - 2 * g * c;
        double v = (1 - g * g) / (d * sqrt(d));
        fprintf(f, "%.1f,%.9g,%.9g,%.9g\n", i * 0.1, v, v, v);
    }
    assert_int_equal(fclose(f), 0);
    cls_points *pts = box_points(16, 16, 16, 0.08, lumpy);
    cls_solve_options med = {0};
    med.sigma_e = 12;
    cls_render_options ro = {0};
    ro.width = W;
    ro.height = H;
    front_camera(&ro, 3.5, 30);
    ro.method = CLS_METHOD_PATHTRACE;
    ro.medium = &med;
    ro.no_sky = 1;
    ro.spp = 256;
    ro.seed = 21;
    double m[3], se[3];
    const char *spec[3] = {"hg:0.7", NULL, "hg:-0.7"};
    char table[4200];
    snprintf(table, sizeof table, "table:%s", csv);
    spec[1] = table;
    for (int k = 0; k < 3; ++k) {
        tu_assert_ok(cls_phase_parse(spec[k], &ro.phase));
        cls_image *img = render(pts, &ro);
        channel_mean(img, CLS_CH_MIE_G, &m[k], &se[k]);
        cls_image_destroy(img);
    }
    double tol = 4 * sqrt(se[0] * se[0] + se[1] * se[1]) + 0.02 * m[0];
    print_message("MIE layer mean: hg:0.7 %.6g +- %.2g, table %.6g +- %.2g, hg:-0.7 %.6g\n", m[0],
                  se[0], m[1], se[1], m[2]);
    if (!(fabs(m[0] - m[1]) <= tol))
        fail_msg("HG sampled analytically %.6g, from its table %.6g (tolerance %.3g)", m[0], m[1],
                 tol);
    if (!(fabs(m[2] - m[1]) > tol))
        fail_msg("g = -0.7 (%.6g) is not told apart from 0.7 (%.6g)", m[2], m[1]);
    cls_points_destroy(pts);
}

/* Both methods see one medium, camera and sun: on the default cloud (points
 * of the library's own generator, not solved for the path tracer) the path
 * tracer's alpha and single-scattered sun match the point renderer's, whose
 * direct light is exact up to discretisation (Cd marched towards the sun at
 * the points, resampled, trapezoidal rule along the view). The path tracer
 * runs as 8 independent batches, whose spread gives the standard error of
 * its image mean. Tolerance: 4 of those plus 3% (alpha) or 8% (direct: the
 * discretisation at 32 points across; it is 30% at 16). A swapped sun
 * direction, camera or density would move them far more. */
static void test_same_medium_as_points(void **state)
{
    (void)state;
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    cls_points_options po = {0};
    po.spacing_rel = 1.0 / 32;
    po.noise = 0.35;
    po.edge_rel = 0.03;
    po.seed = 1;
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_scene_destroy(sc);
    cls_solve_options so = {0};
    so.phase.kind = CLS_PHASE_ISOTROPIC;
    so.passes = CLS_PASSES_NONE; /* direct light only: all that is compared */
    cls_render_options ro = {0};
    ro.width = W;
    ro.height = H;
    ro.phase = so.phase;
    ro.method = CLS_METHOD_PATHTRACE;
    ro.medium = &so;
    ro.seed = 2;
    const int ch[2] = {CLS_CH_A, CLS_CH_DIRECT_G};
    enum { BATCHES = 8, SPP = 32 };
    double *s1 = calloc(2 * NPIX, sizeof *s1), *s2 = calloc(2 * NPIX, sizeof *s2);
    for (int b = 0; b < BATCHES; ++b) {
        ro.spp = SPP;
        ro.spp_offset = b * SPP;
        cls_image *pt = render(pts, &ro);
        const float *p = cls_image_pixels_const(pt);
        for (int i = 0; i < NPIX; ++i)
            for (int k = 0; k < 2; ++k) {
                double v = p[(size_t)i * CLS_CHANNELS + ch[k]];
                s1[2 * i + k] += v;
                s2[2 * i + k] += v * v;
            }
        cls_image_destroy(pt);
    }
    tu_assert_ok(cls_solve(tu_context(), pts, &so, NULL));
    ro.method = CLS_METHOD_POINTS;
    cls_image *pm = render(pts, &ro);
    const double rel[2] = {0.03, 0.08};
    for (int k = 0; k < 2; ++k) {
        double m1 = 0, var = 0, m2, se2;
        for (int i = 0; i < NPIX; ++i) {
            double m = s1[2 * i + k] / BATCHES;
            m1 += m;
            var += fmax(s2[2 * i + k] / BATCHES - m * m, 0) / (BATCHES - 1);
        }
        m1 /= NPIX;
        double se1 = sqrt(var) / NPIX;
        channel_mean(pm, ch[k], &m2, &se2);
        print_message("channel %d: path tracer %.6g +- %.2g, points %.6g\n", ch[k], m1, se1, m2);
        assert_true(m2 > 0);
        if (!(fabs(m1 - m2) <= 4 * se1 + rel[k] * m2))
            fail_msg("channel %d: path tracer %.6g, points %.6g", ch[k], m1, m2);
    }
    free(s1);
    free(s2);
    cls_image_destroy(pm);
    cls_points_destroy(pts);
}

/* Same seed: the same bits. Another seed: another image. 2N samples: the
 * mean of samples 0..N-1 and N..2N-1 (to float rounding of the sums, 1e-5
 * relative). */
static void test_deterministic_and_progressive(void **state)
{
    (void)state;
    cls_points *pts = box_points(16, 16, 16, 0.08, lumpy);
    cls_solve_options med = {0};
    med.sigma_e = 12;
    cls_render_options ro = {0};
    ro.width = W;
    ro.height = H;
    front_camera(&ro, 3.5, 30);
    ro.method = CLS_METHOD_PATHTRACE;
    ro.medium = &med; /* the default Mie table */
    ro.seed = 5;
    ro.spp = 6;
    size_t bytes = (size_t)NPIX * CLS_CHANNELS * sizeof(float);
    cls_image *a = render(pts, &ro), *b = render(pts, &ro);
    assert_memory_equal(cls_image_pixels_const(a), cls_image_pixels_const(b), bytes);
    ro.seed = 6;
    cls_image *c = render(pts, &ro);
    assert_memory_not_equal(cls_image_pixels_const(a), cls_image_pixels_const(c), bytes);
    ro.seed = 5;
    ro.spp_offset = 6;
    cls_image *d = render(pts, &ro);
    ro.spp_offset = 0;
    ro.spp = 12;
    cls_image *e = render(pts, &ro);
    const float *pa = cls_image_pixels_const(a), *pd = cls_image_pixels_const(d),
                *pe = cls_image_pixels_const(e);
    double peak = 0;
    for (size_t i = 0; i < (size_t)NPIX * CLS_CHANNELS; ++i)
        peak = fmax(peak, fabs(pe[i]));
    assert_true(peak > 0);
    for (size_t i = 0; i < (size_t)NPIX * CLS_CHANNELS; ++i)
        tu_assert_near(0.5 * ((double)pa[i] + pd[i]), pe[i], 1e-6 * peak, 1e-5, "progressive", i);
    cls_image_destroy(a);
    cls_image_destroy(b);
    cls_image_destroy(c);
    cls_image_destroy(d);
    cls_image_destroy(e);
    cls_points_destroy(pts);
}

static int json_vec(const char *js, const char *key, double *v, int n)
{
    char pat[64];
    snprintf(pat, sizeof pat, "\"%s\":", key);
    const char *p = strstr(js, pat);
    if (!p)
        return 0;
    p += strlen(pat);
    for (int i = 0; i < n; ++i) {
        while (*p == ' ' || *p == '[' || *p == ',')
            ++p;
        char *end;
        v[i] = strtod(p, &end);
        if (end == p)
            return 0;
        p = end;
    }
    return 1;
}

/* The exported grid read back: on a lattice of the grid's spacing every
 * node on a point holds that point's density exactly (its tent weight is 1,
 * the neighbours' 0), the margin nodes hold 0, and the JSON places node
 * (i, j, k) at the point's world position. */
static void test_export_round_trip(void **state)
{
    (void)state;
    const int nx = 5, ny = 4, nz = 3;
    const double h = 0.25, shift[3] = {100.0, -3.0, 7.5};
    size_t n = (size_t)nx * ny * nz;
    double *xyz = malloc(3 * n * sizeof *xyz);
    float *d = malloc(n * sizeof *d);
    size_t m = 0;
    for (int k = 0; k < nz; ++k)
        for (int j = 0; j < ny; ++j)
            for (int i = 0; i < nx; ++i, ++m) {
                xyz[3 * m] = shift[0] + i * h;
                xyz[3 * m + 1] = shift[1] + j * h;
                xyz[3 * m + 2] = shift[2] + k * h;
                d[m] = (float)(0.05 + 0.9 * ((i * 7 + j * 3 + k * 5) % 11) / 10.0);
            }
    cls_points *pts;
    tu_assert_ok(cls_points_from_arrays(n, xyz, d, h, &pts));
    cls_solve_options med = {0};
    med.sigma_e = 3.5;
    med.sun_dir[0] = 0; med.sun_dir[1] = -1; med.sun_dir[2] = 0;
    cls_render_options ro = {0};
    ro.width = 40;
    ro.height = 30;
    ro.medium = &med;
    char raw[4096], json[4200];
    snprintf(raw, sizeof raw, "%s", tu_tmp("density.raw"));
    snprintf(json, sizeof json, "%s.json", raw);
    remove(raw);
    remove(json);
    tu_assert_ok(cls_export_density(tu_context(), pts, &ro, raw));
    char *js = tu_slurp(json, NULL);
    assert_non_null(js);
    double dims[3], origin[3], spacing, sigma, sun[3], res[2];
    assert_true(json_vec(js, "dims", dims, 3));
    assert_true(json_vec(js, "origin", origin, 3));
    assert_true(json_vec(js, "spacing", &spacing, 1));
    assert_true(json_vec(js, "sigma_e", &sigma, 1));
    assert_true(json_vec(js, "sun_direction", sun, 3));
    assert_true(json_vec(js, "resolution", res, 2));
    assert_true(strstr(js, "\"camera\"") && strstr(js, "\"sky\"") && strstr(js, "\"value\""));
    tu_assert_near(sigma, 3.5, 0, 1e-6, "sigma_e", 0);
    tu_assert_near(sun[1], -1, 1e-12, 0, "sun", 1);
    assert_true(res[0] == 40 && res[1] == 30);
    tu_assert_near(spacing, h, 0, 1e-6, "spacing", 0);
    int gx = (int)dims[0], gy = (int)dims[1], gz = (int)dims[2];
    /* one margin node on every side */
    assert_int_equal(gx, nx + 2);
    assert_int_equal(gy, ny + 2);
    assert_int_equal(gz, nz + 2);
    size_t len;
    unsigned char *bytes = (unsigned char *)tu_slurp(raw, &len);
    assert_non_null(bytes);
    assert_int_equal(len, (size_t)gx * gy * gz * 4);
    int seen = 0;
    for (int k = 0; k < gz; ++k)
        for (int j = 0; j < gy; ++j)
            for (int i = 0; i < gx; ++i) {
                size_t idx = ((size_t)k * gy + j) * gx + i;
                uint32_t u = 0;
                for (int b = 0; b < 4; ++b)
                    u |= (uint32_t)bytes[4 * idx + b] << (8 * b);
                float v;
                memcpy(&v, &u, 4);
                int pi = i - 1, pj = j - 1, pk = k - 1;
                int inside = pi >= 0 && pi < nx && pj >= 0 && pj < ny && pk >= 0 && pk < nz;
                double want = inside ? d[((size_t)pk * ny + pj) * nx + pi] : 0.0;
                tu_assert_near(v, want, 1e-6, 1e-5, "exported density", idx);
                if (inside) {
                    /* the node's world position is the point's */
                    double w[3] = {origin[0] + i * spacing, origin[1] + j * spacing,
                                   origin[2] + k * spacing};
                    size_t p = ((size_t)pk * ny + pj) * nx + pi;
                    for (int c = 0; c < 3; ++c)
                        tu_assert_near(w[c], xyz[3 * p + c], 1e-4, 0, "node position", p);
                    ++seen;
                }
            }
    assert_int_equal(seen, (int)n);
    free(bytes);
    free(js);
    free(xyz);
    free(d);
    cls_points_destroy(pts);
}

static void test_bad_pathtrace_options_name_the_option(void **state)
{
    (void)state;
    cls_points *pts = box_points(4, 4, 4, 0.1, NULL);
    cls_render_options ro = {0};
    ro.width = 8;
    ro.height = 8;
    ro.method = CLS_METHOD_PATHTRACE;
    cls_image *img = NULL;
    ro.spp = -1;
    tu_expect_status(cls_render(tu_context(), pts, &ro, &img, NULL), CLS_ERROR_INVALID_ARGUMENT, "spp:");
    ro.spp = 4;
    ro.albedo = 2;
    tu_expect_status(cls_render(tu_context(), pts, &ro, &img, NULL), CLS_ERROR_INVALID_ARGUMENT,
                  "albedo:");
    ro.albedo = -0.5;
    tu_expect_status(cls_render(tu_context(), pts, &ro, &img, NULL), CLS_ERROR_INVALID_ARGUMENT,
                  "albedo:");
    ro.albedo = NAN;
    tu_expect_status(cls_render(tu_context(), pts, &ro, &img, NULL), CLS_ERROR_INVALID_ARGUMENT,
                  "albedo:");
    ro.albedo = 0;
    ro.max_depth = -1;
    tu_expect_status(cls_render(tu_context(), pts, &ro, &img, NULL), CLS_ERROR_INVALID_ARGUMENT,
                  "max_depth:");
    ro.max_depth = CLS_PT_MAX_DEPTH + 1;
    tu_expect_status(cls_render(tu_context(), pts, &ro, &img, NULL), CLS_ERROR_INVALID_ARGUMENT,
                  "max_depth:");
    ro.max_depth = 0;
    ro.method = 7;
    tu_expect_status(cls_render(tu_context(), pts, &ro, &img, NULL), CLS_ERROR_INVALID_ARGUMENT,
                  "method:");
    /* the point method still needs a solve */
    ro.method = CLS_METHOD_POINTS;
    tu_expect_status(cls_render(tu_context(), pts, &ro, &img, NULL), CLS_ERROR_INVALID_ARGUMENT,
                  "solved");
    assert_null(img);
    ro.method = CLS_METHOD_PATHTRACE;
    tu_expect_status(cls_export_density(tu_context(), pts, &ro, ""), CLS_ERROR_INVALID_ARGUMENT,
                  "export_density:");
    tu_expect_status(cls_export_density(tu_context(), pts, &ro, tu_tmp("no/such/dir/d.raw")),
                  CLS_ERROR_IO, "no/such/dir/d.raw");
    cls_points_destroy(pts);
}

/* max_depth cuts paths after that many scatterings. The random numbers a
 * path draws up to its cut are the unlimited path's, so DIRECT (one
 * scattering) and A are the same bits at every depth; at depth 1 MIE is 0;
 * at depth 2 every pixel's MIE and AMBIENT lie between depth 1's and the
 * unlimited ones (light scattered a third time and more is left out, and
 * a sum of non-negative terms only grows in float too) and strictly below
 * the unlimited image's in sum (at optical thickness 12 most of the light
 * is scattered more than twice). */
static void test_max_depth(void **state)
{
    (void)state;
    cls_points *pts = box_points(16, 16, 16, 0.08, lumpy);
    cls_solve_options med = {0};
    med.sigma_e = 12;
    med.phase.kind = CLS_PHASE_HG;
    med.phase.g = 0.6;
    cls_render_options ro = {0};
    ro.width = W;
    ro.height = H;
    front_camera(&ro, 3.5, 30);
    ro.method = CLS_METHOD_PATHTRACE;
    ro.medium = &med;
    ro.seed = 5;
    ro.spp = 8;
    ro.sky[0] = 0.2; ro.sky[1] = 0.3; ro.sky[2] = 0.5;
    cls_image *img[3];
    const int depth[3] = {0, 1, 2};
    for (int k = 0; k < 3; ++k) {
        ro.max_depth = depth[k];
        img[k] = render(pts, &ro);
    }
    const float *pu = cls_image_pixels_const(img[0]), *p1 = cls_image_pixels_const(img[1]),
                *p2 = cls_image_pixels_const(img[2]);
    double mie[3] = {0, 0, 0}, amb[3] = {0, 0, 0};
    for (int i = 0; i < NPIX; ++i) {
        const size_t o = (size_t)i * CLS_CHANNELS;
        assert_true(p1[o + CLS_CH_A] == pu[o + CLS_CH_A] && p2[o + CLS_CH_A] == pu[o + CLS_CH_A]);
        for (int c = 0; c < 3; ++c) {
            float du = pu[o + CLS_CH_DIRECT_R + c];
            if (!(p1[o + CLS_CH_DIRECT_R + c] == du && p2[o + CLS_CH_DIRECT_R + c] == du))
                fail_msg("pixel %d: direct %g (depth 1), %g (depth 2), %g (unlimited)", i,
                         p1[o + CLS_CH_DIRECT_R + c], p2[o + CLS_CH_DIRECT_R + c], du);
            assert_true(p1[o + CLS_CH_MIE_R + c] == 0.0f);
            const int lay[2] = {CLS_CH_MIE_R + c, CLS_CH_AMBIENT_R + c};
            for (int l = 0; l < 2; ++l)
                if (!(p1[o + lay[l]] <= p2[o + lay[l]] && p2[o + lay[l]] <= pu[o + lay[l]]))
                    fail_msg("pixel %d channel %d: %g (depth 1), %g (depth 2), %g (unlimited)",
                             i, lay[l], p1[o + lay[l]], p2[o + lay[l]], pu[o + lay[l]]);
            const float *pk[3] = {pu, p1, p2};
            for (int k = 0; k < 3; ++k) {
                mie[k] += pk[k][o + CLS_CH_MIE_R + c];
                amb[k] += pk[k][o + CLS_CH_AMBIENT_R + c];
            }
        }
    }
    print_message("max_depth: MIE sums %.4g (2), %.4g (unlimited); sky %.4g (1), %.4g (2), %.4g "
                  "(unlimited)\n", mie[2], mie[0], amb[1], amb[2], amb[0]);
    assert_true(amb[1] > 0 && mie[2] > 0);
    assert_true(mie[2] < 0.9 * mie[0] && amb[2] < amb[0]);
    for (int k = 0; k < 3; ++k)
        cls_image_destroy(img[k]);
    cls_points_destroy(pts);
}

/* One extinction for the cloud: --sigma-e 12r (and the default, 12 across)
 * is relative to the scene's extent, which the user sees, in the spacing
 * plan, the solve and the path tracer alike, and after a PLY round trip;
 * the lattice's own extent (2.6 % smaller on the default cloud, and
 * changing with the spacing) must not stand in for it. */
static void test_one_extinction(void **state)
{
    (void)state;
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    double lo[3], hi[3], extent = 0;
    cls_scene_bounds(sc, lo, hi);
    for (int c = 0; c < 3; ++c)
        extent = fmax(extent, hi[c] - lo[c]);
    const double rel[2] = {12, 0}; /* 0: the default optical thickness, 12 */
    for (int k = 0; k < 2; ++k) {
        cls_points_options po = {0};
        po.spacing_rel = 1.0 / 16;
        po.sigma_e_rel = rel[k];
        cls_points *pts;
        tu_assert_ok(cls_points_create(sc, &po, &pts));
        const double want = 12.0 / extent;
        /* the lattice spans less than the scene: the test tells them apart */
        cls_points_view v;
        cls_points_get_view(pts, &v);
        double plo[3] = {INFINITY, INFINITY, INFINITY}, phi[3] = {-INFINITY, -INFINITY, -INFINITY};
        double span = 0;
        for (size_t i = 0; i < v.n; ++i)
            for (int c = 0; c < 3; ++c) {
                plo[c] = fmin(plo[c], v.p[3 * i + c]);
                phi[c] = fmax(phi[c], v.p[3 * i + c]);
            }
        for (int c = 0; c < 3; ++c)
            span = fmax(span, phi[c] - plo[c]);
        assert_true(span < 0.99 * extent);
        cls_points_stats ps;
        tu_assert_ok(cls_points_get_stats(pts, &ps));
        cls_solve_options so = {0};
        so.sigma_e_rel = rel[k];
        so.passes = CLS_PASSES_NONE;
        cls_render_options ro = {0};
        ro.width = 8;
        ro.height = 6;
        ro.method = CLS_METHOD_PATHTRACE;
        ro.medium = &so;
        ro.spp = 1;
        cls_image *img;
        cls_render_stats rs;
        tu_assert_ok(cls_render(tu_context(), pts, &ro, &img, &rs)); /* unsolved */
        cls_image_destroy(img);
        cls_solve_stats ss, sb;
        tu_assert_ok(cls_solve(tu_context(), pts, &so, &ss));
        cls_render_stats rsolved;
        tu_assert_ok(cls_render(tu_context(), pts, &ro, &img, &rsolved));
        cls_image_destroy(img);
        /* a saved copy solved again keeps the scene's extent */
        const char *ply = tu_tmp("extent.ply");
        tu_assert_ok(cls_points_write_ply(pts, ply));
        cls_points *back;
        tu_assert_ok(cls_points_read_ply(ply, &back));
        tu_assert_ok(cls_solve(tu_context(), back, &so, &sb));
        print_message("sigma_e_rel %g: want %.7g; plan %.7g, solve %.7g (from PLY %.7g), path "
                      "tracer %.7g (solved %.7g); lattice span %.4g, scene %.4g\n",
                      rel[k], want, ps.sigma_e, ss.sigma_e, sb.sigma_e, rs.sigma_e,
                      rsolved.sigma_e, span, extent);
        const double got[5] = {ps.sigma_e, ss.sigma_e, sb.sigma_e, rs.sigma_e, rsolved.sigma_e};
        for (int j = 0; j < 5; ++j)
            if (!tu_near(got[j], want, 0, 1e-6)) /* the solve keeps a float */
                fail_msg("sigma_e_rel %g: value %d is %.9g, not 12 / extent %.9g", rel[k], j,
                         got[j], want);
        cls_points_destroy(back);
        cls_points_destroy(pts);
    }
    cls_scene_destroy(sc);
}

static int run_cli(const char *args, const char *log)
{
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "'%s' %s", CLS_CLI_PATH, args);
    return tu_run(cmd, log);
}

static void expect_cli_error(const char *opts, const char *needle)
{
    char args[4096];
    char out[4096], log[4096];
    snprintf(out, sizeof out, "%s", tu_tmp("bad.exr"));
    snprintf(log, sizeof log, "%s", tu_tmp("bad.log"));
    remove(out);
    snprintf(args, sizeof args, "render -o '%s' --res 16x12 --spacing 0.1r %s", out, opts);
    int rc = run_cli(args, log);
    char *text = tu_slurp(log, NULL);
    if (rc == 0 || !text || !strstr(text, needle))
        fail_msg("clscatter %s: exit %d, \"%s\" (expected an error naming %s)", opts, rc,
                 text ? text : "", needle);
    assert_false(tu_file_exists(out));
    free(text);
}

static void test_cli_pathtrace(void **state)
{
    (void)state;
    expect_cli_error("--method pathtrace --spp 0", "--spp");
    expect_cli_error("--method pathtrace --spp -4", "--spp");
    expect_cli_error("--method pathtrace --spp many", "--spp");
    expect_cli_error("--method foo", "--method");
    expect_cli_error("--method pathtrace --albedo 2", "--albedo");
    expect_cli_error("--method pathtrace --albedo 0", "--albedo");
    expect_cli_error("--method pathtrace --pt-seed -1", "--pt-seed");
    expect_cli_error("--method pathtrace --max-depth -1", "--max-depth");
    expect_cli_error("--method pathtrace --max-depth 1.5", "--max-depth");
    expect_cli_error("--max-depth 1", "--max-depth");
    expect_cli_error("--export-density", "--export-density");

    /* a render that skips the solve, and the export beside it */
    char args[4096];
    char out[4096], raw[4096], json[4200], stats[4096], log[4096];
    snprintf(out, sizeof out, "%s", tu_tmp("pt.exr"));
    snprintf(log, sizeof log, "%s", tu_tmp("pt.log"));
    snprintf(raw, sizeof raw, "%s", tu_tmp("pt-density.raw"));
    snprintf(json, sizeof json, "%s.json", raw);
    snprintf(stats, sizeof stats, "%s", tu_tmp("pt-stats.json"));
    remove(out);
    remove(raw);
    remove(json);
    snprintf(args, sizeof args,
             "render -o '%s' --res 24x18 --spacing 0.1r --method pathtrace --spp 2 --pt-seed 9 "
             "--albedo 0.9 --max-depth 3 --export-density '%s' --stats '%s' --quiet",
             out, raw, stats);
    assert_int_equal(run_cli(args, log), 0);
    assert_true(tu_file_exists(out));
    assert_true(tu_file_exists(raw));
    assert_true(tu_file_exists(json));
    char *st = tu_slurp(stats, NULL);
    assert_non_null(st);
    /* no solve ran, and paths were traced */
    assert_null(strstr(st, "\"solve\""));
    assert_non_null(strstr(st, "\"paths\": 864"));
    free(st);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_white_furnace),
        cmocka_unit_test(test_thin_slab_single_scattering),
        cmocka_unit_test(test_convergence_rate),
        cmocka_unit_test(test_phase_samplers_agree),
        cmocka_unit_test(test_same_medium_as_points),
        cmocka_unit_test(test_deterministic_and_progressive),
        cmocka_unit_test(test_export_round_trip),
        cmocka_unit_test(test_max_depth),
        cmocka_unit_test(test_one_extinction),
        cmocka_unit_test(test_bad_pathtrace_options_name_the_option),
        cmocka_unit_test(test_cli_pathtrace),
    };
    return cmocka_run_group_tests(tests, NULL, tu_teardown);
}
