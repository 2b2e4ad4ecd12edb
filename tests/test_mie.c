/* Lorenz-Mie solver and droplet phase tables (host/physics/mie.c). No OpenCL. */
#include "testutil.h"
#include "io/io.h"
#include "physics/mie.h"
#include "physics/phase.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PI 3.14159265358979323846

/* ------------------------------------------------------------------ Wiscombe
 * Wiscombe's MIEV0 test cases and the answers his test driver checks
 * (MVTstNew.f, BLOCK DATA CHEKMI; NCAR/TN-140+STR, 1979, revised 1996: "the
 * answer obtained on a Cray computer using 14-digit precision", 7 digits).
 * His amplitudes are for m = n - ik and time factor exp(+i omega t): the
 * complex conjugates of ours. S1 and S2 at 0, 30, ..., 180 degrees. */
typedef struct wcase {
    int id;
    double x, n, k, qext, qsca, gqsca;
    double s1[7][2], s2[7][2];
    int limited_180; /* his x = 10000 answer at 180 degrees holds to a few 1e-6 */
} wcase;

static const wcase wiscombe[] = {
    {7, 10, 0.75, 0, 2.232265, 2.232265, 2.001164,
     {{5.580662e1, -9.758097}, {-7.672879, 1.087317e1}, {3.587894, -1.756177},
      {-1.785905, -5.232828e-2}, {1.537971, -8.329374e-2}, {-4.140427e-1, 1.876851e-1},
      {-1.078568, -3.608807e-2}},
     {{5.580662e1, -9.758097}, {-1.092923e1, 9.629667}, {3.427411, 8.082691e-2},
      {-5.148748e-1, -7.027288e-1}, {-6.908338e-1, 2.152693e-1}, {5.247557e-1, -1.923391e-1},
      {1.078568, 3.608807e-2}},
     0},
    {8, 1000, 0.75, 0, 1.997908, 1.997908, 1.688121,
     {{4.99477e5, -1.336502e4}, {-3.999296e2, -3.316361e2}, {-5.209852e2, -5.776614e2},
      {-1.600887e2, 1.348013e2}, {8.43172e1, -1.209493e2}, {-7.556092e1, -8.13481e1},
      {1.705778e1, 4.84251e2}},
     {{4.99477e5, -1.336502e4}, {-3.946018e2, -1.147791e2}, {-1.970767e2, -6.93747e2},
      {-4.152365e1, 1.143e2}, {-4.261732e1, 5.535055e1}, {4.218303e1, 9.100831e1},
      {-1.705778e1, -4.84251e2}},
     0},
    {9, 1, 1.33, 1e-5, 9.395198e-2, 9.39233e-2, 1.733048e-2,
     {{2.3488e-2, 2.281705e-1}, {2.341722e-2, 2.217102e-1}, {2.322408e-2, 2.046815e-1},
      {2.296081e-2, 1.828349e-1}, {2.26982e-2, 1.625401e-1}, {2.250635e-2, 1.48617e-1},
      {2.243622e-2, 1.437106e-1}},
     {{2.3488e-2, 2.281705e-1}, {2.03483e-2, 1.938171e-1}, {1.181704e-2, 1.075976e-1},
      {2.729533e-4, 6.702879e-3}, {-1.114466e-2, -7.646326e-2}, {-1.9423e-2, -1.271557e-1},
      {-2.243622e-2, -1.437106e-1}},
     0},
    {10, 100, 1.33, 1e-5, 2.101321, 2.096594, 1.821854,
     {{5.253302e3, -1.243188e2}, {-5.534573e1, -2.971881e1}, {1.710488e1, -1.520096e1},
      {-3.655758, 8.76986}, {2.414318, 5.380874e-1}, {-1.222996, 3.283917e1},
      {-5.659205e1, 4.650974e1}},
     {{5.253302e3, -1.243188e2}, {-8.467204e1, -1.99947e1}, {3.310764e1, -2.709787},
      {-6.550512, -4.67537}, {6.039011, -1.169971e1}, {-9.653812, 1.474455e1},
      {5.659205e1, -4.650974e1}},
     0},
    {11, 10000, 1.33, 1e-5, 2.004089, 1.723857, 1.564987,
     {{5.010222e7, -1.535815e5}, {3.786814e3, -7.654293e3}, {-2.731172e3, 1.326633e3},
      {-1.061003e3, -1.930155e2}, {-1.05814e3, 2.298414e1}, {-2.748855e3, 2.298181e3},
      {-1.821193e2, -9.519122e2}},
     {{5.010222e7, -1.535815e5}, {5.074755e3, -7.515986e3}, {-3.076558e3, -1.775975e2},
      {2.43092e2, 8.409836e1}, {5.906487e1, -5.370283e2}, {-8.036201e1, -4.939186},
      {1.821194e2, 9.519123e2}},
     1},
    {13, 0.056, 1.5, 1, 1.033467e-1, 1.216311e-5, 6.193255e-9,
     {{8.102381e-5, 8.807251e-5}, {8.101364e-5, 8.80683e-5}, {8.098587e-5, 8.805682e-5},
      {8.094795e-5, 8.804113e-5}, {8.091003e-5, 8.802545e-5}, {8.088228e-5, 8.801396e-5},
      {8.087213e-5, 8.800976e-5}},
     {{8.102381e-5, 8.807251e-5}, {7.016844e-5, 7.626381e-5}, {4.051865e-5, 4.401169e-5},
      {3.427277e-8, -2.229631e-8}, {-4.042932e-5, -4.402945e-5}, {-7.003755e-5, -7.62279e-5},
      {-8.087213e-5, -8.800976e-5}},
     0},
    {14, 1, 1.5, 1, 2.336321, 6.634538e-1, 1.274736e-1,
     {{5.840802e-1, 1.905153e-1}, {5.65702e-1, 1.871997e-1}, {5.175251e-1, 1.784426e-1},
      {4.563396e-1, 1.671665e-1}, {4.002117e-1, 1.566427e-1}, {3.621572e-1, 1.49391e-1},
      {3.488438e-1, 1.468286e-1}},
     {{5.840802e-1, 1.905153e-1}, {5.00161e-1, 1.456112e-1}, {2.879639e-1, 4.105398e-2},
      {3.622847e-2, -6.182646e-2}, {-1.74875e-1, -1.229586e-1}, {-3.056823e-1, -1.43846e-1},
      {-3.488438e-1, -1.468286e-1}},
     0},
    {15, 100, 1.5, 1, 2.097502, 1.283697, 1.091466,
     {{5.243754e3, -2.934167e2}, {4.049055e1, -1.898456e1}, {-2.646835e1, -1.929564e1},
      {1.26889e1, 2.397474e1}, {5.149886, 2.290736e1}, {-1.605395e1, 1.418642e1},
      {-2.02936e1, 4.384435}},
     {{5.243754e3, -2.934167e2}, {2.019198e1, 3.110731}, {9.152743, -7.470202},
      {-1.232914e1, -7.823167}, {-7.173357, -1.655464e1}, {1.448052e1, -1.393594e1},
      {2.02936e1, -4.384435}},
     0},
    {16, 10000, 1.5, 1, 2.004368, 1.236574, 1.046525,
     {{5.010919e7, -1.753404e5}, {-3.690394e3, -1.573897e3}, {2.391551e2, 3.247786e3},
      {-2.607463e3, 7.414859e2}, {-6.183154e2, 2.26497e3}, {-3.368019e2, 2.11575e3},
      {-2.184719e2, -2.06461e3}},
     {{5.010919e7, -1.753404e5}, {-9.333175e2, -1.839736e3}, {-1.202951e3, -1.899647e2},
      {1.013073e3, -1.064666e3}, {1.334826e2, -1.800859e3}, {2.293862e2, -1.996754e3},
      {2.184719e2, 2.06461e3}},
     0},
    {17, 1, 10, 10, 2.532993, 2.049405, -2.267961e-1,
     {{6.332483e-1, 4.179305e-1}, {6.162264e-1, 4.597163e-1}, {5.736317e-1, 5.602514e-1},
      {5.238628e-1, 6.675352e-1}, {4.825816e-1, 7.434033e-1}, {4.570214e-1, 7.809867e-1},
      {4.485464e-1, 7.912365e-1}},
     {{6.332483e-1, 4.179305e-1}, {5.573186e-1, 2.954338e-1}, {3.525107e-1, -5.921611e-3},
      {7.881172e-2, -3.435544e-1}, {-1.881212e-1, -6.028739e-1}, {-3.793898e-1, -7.473279e-1},
      {-4.485464e-1, -7.912365e-1}},
     0},
    {18, 100, 10, 10, 2.071124, 1.836785, 1.021648,
     {{5.177811e3, -2.633811e1}, {5.227436e1, -1.270012e1}, {-2.705712e1, -3.951751e1},
      {1.00886, 4.663027e1}, {-1.50564e1, 4.333057e1}, {-4.51077e1, 5.199554},
      {-4.145383e1, -1.821808e1}},
     {{5.177811e3, -2.633811e1}, {-2.380252e1, -3.872567e-1}, {2.585821e1, 3.323624e1},
      {-3.479935, -4.364245e1}, {1.360634e1, -4.238302e1}, {4.474564e1, -5.452513},
      {4.145383e1, 1.821808e1}},
     0},
    {19, 10000, 10, 10, 2.005914, 1.795393, 9.842238e-1,
     {{5.014786e7, -1.206004e5}, {-4.08009e3, -2.664399e3}, {-1.22404e3, 4.596569e3},
      {-4.57949e3, -8.590486e2}, {-3.356286e3, 3.125121e3}, {-3.149584e3, 3.270358e3},
      {2.25248e3, -3.924468e3}},
     {{5.014786e7, -1.206004e5}, {3.351286e3, 7.291906e2}, {4.497446e2, -4.072999e3},
      {4.313394e3, 4.969719e2}, {3.17191e3, -3.129068e3}, {3.105243e3, -3.269355e3},
      {-2.25248e3, 3.924468e3}},
     0},
};

static double crel(const double *got, const double *want_conj)
{
    /* |got - conj(want)| / |want| */
    double dr = got[0] - want_conj[0], di = got[1] + want_conj[1];
    return sqrt(dr * dr + di * di) / hypot(want_conj[0], want_conj[1]);
}

static void test_wiscombe(void **state)
{
    (void)state;
    double mu[7];
    for (int j = 0; j < 7; ++j)
        mu[j] = cos(30.0 * j * PI / 180.0);
    mu[3] = 0.0;
    mu[6] = -1.0;
    double worst = 0.0;
    for (size_t c = 0; c < sizeof wiscombe / sizeof wiscombe[0]; ++c) {
        const wcase *w = &wiscombe[c];
        double qe, qs, g, qb, s1[14], s2[14];
        tu_assert_ok(cls__mie_amplitudes(w->x, w->n, w->k, 7, mu, &qe, &qs, &g, &qb, s1, s2));
        /* 1e-6 relative; absolute 1e-6 on g (a small sphere's g is a remainder) */
        tu_assert_near(qe, w->qext, 0, 1e-6, "Q_ext (Wiscombe case)", w->id);
        tu_assert_near(qs, w->qsca, 0, 1e-6, "Q_sca (Wiscombe case)", w->id);
        tu_assert_near(g, w->gqsca / w->qsca, 1e-6, 1e-6, "g (Wiscombe case)", w->id);
        for (int j = 0; j < 7; ++j) {
            double tol = (w->limited_180 && j == 6) ? 5e-6 : 1e-6;
            /* S2 at 90 degrees of case 13 is a 1e-4 remainder of S(0): his 7 digits
             * of it are good to a few 1e-6 of itself */
            double tol2 = (w->id == 13 && j == 3) ? 5e-5 : tol;
            double r1 = crel(s1 + 2 * j, w->s1[j]), r2 = crel(s2 + 2 * j, w->s2[j]);
            if (r1 > tol || r2 > tol2)
                fail_msg("Wiscombe case %d at %d deg: S1 rel %.2e, S2 rel %.2e", w->id, 30 * j,
                         r1, r2);
            worst = fmax(worst, fmax(r1, r2));
        }
    }
    print_message("Wiscombe MIEV0 cases 7-19: worst amplitude relative error %.1e\n", worst);
}

/* ------------------------------------------------------------------ miepython */

static void test_reference_vectors(void **state)
{
    (void)state;
    const char *path = CLS_SOURCE_DIR "/tests/data/mie_reference.csv";
    FILE *f = fopen(path, "r");
    if (!f)
        fail_msg("cannot open %s", path);
    const double deg[6] = {0, 30, 90, 140, 170, 180};
    double mu[6];
    for (int j = 0; j < 6; ++j)
        mu[j] = cos(deg[j] * PI / 180.0);
    mu[2] = 0.0;
    mu[5] = -1.0;
    char line[1024];
    int rows = 0;
    double worst = 0.0;
    while (fgets(line, sizeof line, f)) {
        if (line[0] == '#' || line[0] == 'x' || line[0] == '\n')
            continue;
        double v[12];
        char *p = line, *end;
        for (int k = 0; k < 12; ++k) {
            v[k] = strtod(p, &end);
            assert_true(end != p);
            p = end + (*end == ',');
        }
        double qe, qs, g, s11[6];
        tu_assert_ok(cls__mie_sphere(v[0], v[1], v[2], 6, mu, &qe, &qs, &g, s11));
        tu_assert_near(qe, v[3], 0, 1e-6, "Q_ext vs miepython, row", rows);
        tu_assert_near(qs, v[4], 0, 1e-6, "Q_sca vs miepython, row", rows);
        tu_assert_near(g, v[5], 0, 1e-6, "g vs miepython, row", rows);
        worst = fmax(worst, fmax(fabs(qe / v[3] - 1), fmax(fabs(qs / v[4] - 1), fabs(g / v[5] - 1))));
        for (int j = 0; j < 6; ++j) {
            double pj = s11[j] / (PI * v[0] * v[0] * qs);
            tu_assert_near(pj, v[6 + j], 0, 1e-6, "p(theta) vs miepython, row*10+angle",
                           (size_t)rows * 10 + j);
            worst = fmax(worst, fabs(pj / v[6 + j] - 1));
        }
        ++rows;
    }
    fclose(f);
    assert_int_equal(rows, 9);
    print_message("miepython reference (x = 1..5000): worst relative difference %.1e\n", worst);
}

/* The phase function integrates to 1 (checked by quadrature in theta), and the
 * optical theorem holds: Re S(0) = x^2 Q_ext / 4. */
static void test_single_normalisation(void **state)
{
    (void)state;
    const double xs[] = {0.5, 10.0, 120.0};
    for (int c = 0; c < 3; ++c) {
        double x = xs[c];
        enum { N = 40000 };
        double *mu = malloc(N * sizeof *mu), *s11 = malloc(N * sizeof *s11);
        assert_non_null(mu);
        assert_non_null(s11);
        double h = PI / (N - 1);
        for (int i = 0; i < N; ++i)
            mu[i] = cos(i * h);
        double qe, qs, g;
        tu_assert_ok(cls__mie_sphere(x, 1.333, 1e-8, N, mu, &qe, &qs, &g, s11));
        /* Simpson in theta of 2 pi p sin(theta) */
        double sum = 0.0;
        for (int i = 0; i < N; ++i) {
            double w = (i == 0 || i == N - 1) ? 1 : (i & 1) ? 4 : 2;
            sum += w * s11[i] / (PI * x * x * qs) * sin(i * h);
        }
        double total = 2 * PI * sum * h / 3.0;
        tu_assert_near(total, 1.0, 0, 1e-6, "integral of p over the sphere, x index", c);
        double s1[2], m1 = 1.0;
        tu_assert_ok(cls__mie_amplitudes(x, 1.333, 1e-8, 1, &m1, NULL, NULL, NULL, NULL, s1, NULL));
        tu_assert_near(s1[0], x * x * qe / 4, 0, 1e-10, "optical theorem, x index", c);
        free(mu);
        free(s11);
    }
}

static void test_large_x(void **state)
{
    (void)state;
    /* x = 20000 (the top of Wiscombe's range): finite and near the
     * extinction paradox's 2 */
    double mu[2] = {1.0, -1.0}, qe, qs, g, s11[2];
    tu_assert_ok(cls__mie_sphere(20000.0, 1.333, 1e-8, 2, mu, &qe, &qs, &g, s11));
    assert_true(isfinite(s11[0]) && isfinite(s11[1]));
    tu_assert_near(qe, 2.0, 0.01, 0, "Q_ext at x = 20000", 0);
    assert_true(g > 0.8 && g < 0.95);
    assert_int_equal(cls__mie_sphere(20001.0, 1.333, 0, 0, NULL, &qe, NULL, NULL, NULL),
                     CLS_ERROR_INVALID_ARGUMENT);
    assert_int_equal(cls__mie_sphere(0.0, 1.333, 0, 0, NULL, &qe, NULL, NULL, NULL),
                     CLS_ERROR_INVALID_ARGUMENT);
    assert_int_equal(cls__mie_sphere(10.0, 1.333, -1e-3, 0, NULL, &qe, NULL, NULL, NULL),
                     CLS_ERROR_INVALID_ARGUMENT);
    double bad = 1.5;
    assert_int_equal(cls__mie_sphere(10.0, 1.333, 0, 1, &bad, &qe, NULL, NULL, s11),
                     CLS_ERROR_INVALID_ARGUMENT);
}

/* ------------------------------------------------------------------ water */

static void test_water_index(void **state)
{
    (void)state;
    double n, k;
    tu_assert_ok(cls__water_index(550.0, &n, &k));
    tu_assert_near(n, 1.333, 1e-12, 0, "n(550)", 0);
    tu_assert_near(k, 1.96e-9, 0, 1e-12, "k(550)", 0);
    tu_assert_ok(cls__water_index(400.0, &n, &k));
    tu_assert_near(n, 1.339, 1e-12, 0, "n(400)", 0);
    tu_assert_ok(cls__water_index(700.0, &n, &k));
    tu_assert_near(k, 3.35e-8, 0, 1e-12, "k(700)", 0);
    tu_assert_ok(cls__water_index(440.0, &n, &k)); /* 0.4 of the way 425 -> 450 */
    tu_assert_near(n, 1.338 - 0.6e-3, 1e-12, 0, "n(440)", 0);
    tu_assert_near(k, 1.30e-9 * pow(1.02 / 1.30, 0.6), 0, 1e-12, "k(440)", 0);
    assert_int_equal(cls__water_index(399.0, &n, &k), CLS_ERROR_INVALID_ARGUMENT);
    assert_int_equal(cls__water_index(701.0, &n, &k), CLS_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(cls_last_error(), "Hale"));
}

/* ------------------------------------------------------------------ distributions */

static void dist_at(double wl, double step, double radius, int threads, size_t n,
                    const double *mu, double *ph, double *pm, cls__mie_dist_out *o)
{
    cls__mie_dist d;
    memset(&d, 0, sizeof d);
    d.wavelength_nm = wl;
    tu_assert_ok(cls__water_index(wl, &d.m_re, &d.m_im));
    d.step_x = step;
    d.radius_um = radius;
    d.threads = threads;
    tu_assert_ok(cls__mie_dist_phase(&d, n, mu, ph, pm, o));
}

/* The default distribution at the default radius step and at half of it: the
 * cross-section averages agree to 1e-4; the phase function, where narrow
 * resonances of single droplets are sampled rather than resolved, to the
 * bounds measured (see host/physics/mie.c). */
static void test_dist_convergence(void **state)
{
    (void)state;
    enum { NA = 37 + 11 };
    double th[NA], mu[NA];
    int n = 0;
    for (int i = 0; i <= 36; ++i)
        th[n++] = 5.0 * i;
    for (int i = 0; i < 11; ++i)
        th[n++] = 175.0 + 0.5 * i - (i == 10 ? 0.25 : 0); /* 175 .. 179.75 */
    for (int i = 0; i < n; ++i)
        mu[i] = cos(th[i] * PI / 180.0);
    const double wl[3] = {680, 550, 440};
    for (int c = 0; c < 3; ++c) {
        double a[NA], b[NA];
        cls__mie_dist_out oa, ob;
        dist_at(wl[c], 0, 0, 0, n, mu, a, NULL, &oa);
        dist_at(wl[c], CLS_MIE_DEFAULT_STEP_X / 2, 0, 0, n, mu, b, NULL, &ob);
        assert_true(ob.radii >= 2 * oa.radii - 2);
        tu_assert_near(oa.g, ob.g, 0, 1e-4, "g, step halved, channel", c);
        tu_assert_near(oa.q_ext, ob.q_ext, 0, 1e-4, "Q_ext, step halved, channel", c);
        tu_assert_near(oa.q_sca, ob.q_sca, 0, 1e-4, "Q_sca, step halved, channel", c);
        /* the co-albedo (~1e-6) comes largely from resonance-enhanced absorption
         * in narrow resonances, which are sampled: it moves by tens of percent */
        tu_assert_near(oa.albedo, ob.albedo, 0, 1e-6, "albedo, step halved, channel", c);
        double fwd = 0, mid = 0, glory = 0;
        for (int i = 0; i < n; ++i) {
            double r = fabs(a[i] / b[i] - 1);
            if (th[i] <= 10)
                fwd = fmax(fwd, r);
            else if (th[i] < 175)
                mid = fmax(mid, r);
            else
                glory = fmax(glory, r);
        }
        print_message("%.0f nm: step %.4g -> %.4g: g %.1e, Q_ext %.1e; 4 pi p: 0-10 deg %.1e, "
                      "10-175 %.1e, 175-180 %.1e\n",
                      wl[c], CLS_MIE_DEFAULT_STEP_X, CLS_MIE_DEFAULT_STEP_X / 2,
                      fabs(oa.g / ob.g - 1), fabs(oa.q_ext / ob.q_ext - 1), fwd, mid, glory);
        if (fwd > 1e-3 || mid > 1e-2 || glory > 1e-2)
            fail_msg("%.0f nm: halving the radius step moved 4 pi p by %.1e (0-10 deg), "
                     "%.1e (10-175), %.1e (175-180)",
                     wl[c], fwd, mid, glory);
    }
}

/* The default distribution (gamma, r_eff 10 um, v_eff 0.1) against miepython
 * with an independent, much finer radius integral (tools/mie_reference.py
 * --distribution: equal steps of 1/4096 in x, see the file's header), at 11
 * angles, g and Q_ext per channel. Each row also holds the reference summed at
 * twice its step; |p - p_2h| / p estimates the reference's own sampling error
 * u (< 5e-5). Measured: at the default step (1/64) the C solver agrees within
 * 1e-4 at 0 and 5 degrees and in g and Q_ext (2e-5), but only to 1e-4..3.3e-3
 * from 30 to 180 degrees (the narrow single-droplet resonances are sampled,
 * host/physics/mie.c); at step 1/1024 within 1e-4 except at 180 degrees (2.3e-4 at
 * 680 nm, 2.0e-4 at 440 nm); at step 1/2048 within 6e-5 at every angle and
 * channel. Bounds: 1e-4 (0-5 deg, g, Q_ext) and 5e-3 (30-180) at the default
 * step, 1e-4 + u at 1/2048 (440 nm only, the most radii: 3-6 s). */
#define DIST_NA 11
static void test_dist_reference(void **state)
{
    (void)state;
    const char *path = CLS_SOURCE_DIR "/tests/data/mie_distribution_reference.csv";
    FILE *f = fopen(path, "r");
    if (!f)
        fail_msg("cannot open %s", path);
    const double deg[DIST_NA] = {0, 5, 30, 60, 90, 120, 140, 160, 175, 179, 180};
    double mu[DIST_NA];
    for (int j = 0; j < DIST_NA; ++j)
        mu[j] = cos(deg[j] * PI / 180.0);
    mu[4] = 0.0;
    mu[DIST_NA - 1] = -1.0;
    enum { NV = 5 + 2 * (DIST_NA + 2) };
    char line[4096];
    int rows = 0;
    while (fgets(line, sizeof line, f)) {
        if (line[0] == '#' || line[0] == 'w' || line[0] == '\n')
            continue;
        double v[NV];
        char *p = line, *end;
        for (int k = 0; k < NV; ++k) {
            v[k] = strtod(p, &end);
            assert_true(end != p);
            p = end + (*end == ',');
        }
        const double wl = v[0], *ref = v + 5, *ref2 = v + 5 + DIST_NA + 2;
        /* the same water index as the reference was given */
        double n_re, k_im;
        tu_assert_ok(cls__water_index(wl, &n_re, &k_im));
        tu_assert_near(n_re, v[1], 0, 1e-12, "m_re vs the reference's, row", rows);
        tu_assert_near(k_im, v[2], 0, 1e-12, "m_im vs the reference's, row", rows);
        const double steps[2] = {CLS_MIE_DEFAULT_STEP_X, 1.0 / 2048};
        for (int si = 0; si < (wl == 440 ? 2 : 1); ++si) {
            cls__mie_dist d;
            memset(&d, 0, sizeof d);
            d.wavelength_nm = wl;
            d.m_re = v[1];
            d.m_im = v[2];
            d.step_x = steps[si];
            double ph[DIST_NA];
            cls__mie_dist_out o;
            tu_assert_ok(cls__mie_dist_phase(&d, DIST_NA, mu, ph, NULL, &o));
            double e_g = fabs(o.g / ref[DIST_NA] - 1), e_q = fabs(o.q_ext / ref[DIST_NA + 1] - 1);
            double fwd = 0, side = 0, worst_ratio = 0;
            char buf[512];
            int len = 0;
            for (int j = 0; j < DIST_NA; ++j) {
                double e = fabs(ph[j] / ref[j] - 1), u = fabs(ref2[j] / ref[j] - 1);
                len += snprintf(buf + len, sizeof buf - (size_t)len, " %g:%.1e", deg[j], e);
                if (deg[j] <= 5)
                    fwd = fmax(fwd, e);
                else
                    side = fmax(side, e);
                worst_ratio = fmax(worst_ratio, e / (1e-4 + u));
                if (si == 1 && e > 1e-4 + u)
                    fail_msg("%.0f nm, step 1/2048: 4 pi p(%g deg) %.9g vs miepython %.9g: "
                             "%.2e > 1e-4 + the reference's own %.1e",
                             wl, deg[j], ph[j], ref[j], e, u);
            }
            print_message("%.0f nm, step 1/%.0f (%zu radii, %.2f s): g %.1e, Q_ext %.1e; "
                          "4 pi p:%s (max %.1e at 0-5 deg, %.1e at 30-180; error / (1e-4 + u) "
                          "%.2f)\n",
                          wl, 1.0 / steps[si], o.radii, o.seconds, e_g, e_q, buf, fwd, side,
                          worst_ratio);
            tu_assert_near(o.g, ref[DIST_NA], 0, si ? 1e-5 : 1e-4, "g vs miepython, row", rows);
            tu_assert_near(o.q_ext, ref[DIST_NA + 1], 0, si ? 1e-5 : 1e-4,
                           "Q_ext vs miepython, row", rows);
            if (si == 0 && (fwd > 1e-4 || side > 5e-3))
                fail_msg("%.0f nm, default step: 4 pi p off miepython by %.2e at 0-5 deg "
                         "(bound 1e-4), %.2e at 30-180 (bound 5e-3)",
                         wl, fwd, side);
        }
        ++rows;
    }
    fclose(f);
    assert_int_equal(rows, 3);
}

/* The result does not depend on the number of threads, bit for bit. */
static void test_dist_threads(void **state)
{
    (void)state;
    double mu[5] = {1.0, 0.5, 0.0, -0.77, -1.0}, a[5], b[5], am[5], bm[5];
    cls__mie_dist_out oa, ob;
    dist_at(550, 0.25, 0, 1, 5, mu, a, am, &oa);
    dist_at(550, 0.25, 0, 3, 5, mu, b, bm, &ob);
    assert_memory_equal(a, b, sizeof a);
    assert_memory_equal(am, bm, sizeof am);
    assert_memory_equal(&oa.g, &ob.g, sizeof oa.g);
    /* the minus outputs are the phase function at -mu */
    tu_assert_near(am[0], b[4], 0, 1e-12, "phase at -mu vs at mu = -1", 0);
    tu_assert_near(am[4], b[0], 0, 1e-12, "phase at -mu vs at mu = 1", 0);
}

/* First local maximum below 180 degrees (the 180-degree peak itself excluded)
 * of 4 pi p on 170..180 step 0.01 for monodisperse droplets. */
static double first_ring(double radius_um, double wl)
{
    enum { N = 1001 };
    double mu[N], ph[N];
    for (int i = 0; i < N; ++i)
        mu[i] = cos((170.0 + 0.01 * i) * PI / 180.0);
    mu[N - 1] = -1.0;
    cls__mie_dist_out o;
    dist_at(wl, 0, radius_um, 1, N, mu, ph, NULL, &o);
    assert_int_equal(o.radii, 1);
    int i = N - 2;
    while (i > 0 && ph[i] <= ph[i + 1]) /* down the central peak */
        --i;
    while (i > 0 && ph[i - 1] >= ph[i]) /* up to the first ring */
        --i;
    return 170.0 + 0.01 * i;
}

static void test_glory_mono(void **state)
{
    (void)state;
    double r5 = first_ring(5.0, 650.0), r10 = first_ring(10.0, 650.0);
    print_message("glory, monodisperse at 650 nm: first ring below 180 at %.2f deg (r = 5 um), "
                  "%.2f deg (r = 10 um)\n",
                  r5, r10);
    /* Laven's MiePlot: near 176 degrees for r = 5 um */
    assert_true(r5 > 175.0 && r5 < 177.0);
    /* ring radius ~ 1/x: about half as far from 180 at twice the radius */
    double ratio = (180.0 - r10) / (180.0 - r5);
    assert_true(ratio > 0.35 && ratio < 0.65);
}

/* ------------------------------------------------------------------ tables */

typedef struct table {
    size_t n;
    double *th, *v; /* degrees; 3 n */
    int header_first, comments;
    double g[3];
} table;

static void read_table(const char *path, table *t)
{
    memset(t, 0, sizeof *t);
    FILE *f = fopen(path, "r");
    if (!f)
        fail_msg("cannot open %s", path);
    char line[1024];
    size_t cap = 4096, lineno = 0;
    t->th = malloc(cap * sizeof *t->th);
    t->v = malloc(3 * cap * sizeof *t->v);
    while (fgets(line, sizeof line, f)) {
        ++lineno;
        assert_non_null(strchr(line, '\n')); /* lines fit host/io/phase_csv.c's buffer */
        assert_true(strlen(line) < 512);
        if (lineno == 1) {
            t->header_first = !strcmp(line, "theta_deg,r,g,b\n");
            continue;
        }
        if (line[0] == '#') {
            ++t->comments;
            const char *p = strstr(line, "# channel ");
            if (p) {
                int c = line[10] == 'r' ? 0 : line[10] == 'g' ? 1 : 2;
                const char *q = strstr(line, " g=");
                assert_non_null(q);
                t->g[c] = strtod(q + 3, NULL);
            }
            continue;
        }
        if (t->n == cap)
            fail_msg("%s: more rows than expected", path);
        double a, b, c, d;
        assert_int_equal(sscanf(line, "%lf,%lf,%lf,%lf", &a, &b, &c, &d), 4);
        t->th[t->n] = a;
        t->v[3 * t->n] = b;
        t->v[3 * t->n + 1] = c;
        t->v[3 * t->n + 2] = d;
        t->n++;
    }
    fclose(f);
}

/* (1/2) integral of the piecewise-linear interpolant times sin theta */
static double table_integral(const table *t, int c)
{
    double s = 0;
    for (size_t i = 1; i < t->n; ++i) {
        double a = t->th[i - 1] * PI / 180, b = t->th[i] * PI / 180, h = b - a;
        double fa = t->v[3 * (i - 1) + c], fb = t->v[3 * i + c];
        s += fa * (cos(a) - cos(b)) + (fb - fa) * (sin(b) - sin(a) - h * cos(b)) / h;
    }
    return 0.5 * s;
}

static size_t argext(const table *t, int c, double lo, double hi, int want_max)
{
    size_t best = 0;
    int found = 0;
    for (size_t i = 0; i < t->n; ++i) {
        if (t->th[i] < lo || t->th[i] > hi)
            continue;
        double v = t->v[3 * i + c];
        if (!found || (want_max ? v > t->v[3 * best + c] : v < t->v[3 * best + c]))
            best = i;
        found = 1;
    }
    assert_true(found);
    return best;
}

static void test_default_table(void **state)
{
    (void)state;
    const char *path = tu_tmp("mie_default.csv");
    remove(path);
    cls_mie_options opt;
    memset(&opt, 0, sizeof opt);
    cls_mie_result res;
    double t0 = cls__now();
    tu_assert_ok(cls_mie_table_write(&opt, path, &res));
    double wall = cls__now() - t0;
    print_message("default table (gamma r_eff 10 um, v_eff 0.1; 680/550/440 nm; step %.4g): "
                  "%zu angles, %zu/%zu/%zu radii, solver %.2f s, call %.2f s\n",
                  CLS_MIE_DEFAULT_STEP_X, res.angles, res.radii[0], res.radii[1], res.radii[2],
                  res.seconds, wall);
    table t;
    read_table(path, &t);
    assert_true(t.header_first);
    assert_true(t.comments >= 5);
    assert_int_equal(t.n, res.angles);
    assert_true(t.th[0] == 0.0 && t.th[t.n - 1] == 180.0);
    for (size_t i = 1; i < t.n; ++i)
        assert_true(t.th[i] > t.th[i - 1]);
    /* the grid: hundredths of a degree at both ends, <= 0.1 from 120 to 180 */
    for (size_t i = 1; i < t.n; ++i) {
        double h = t.th[i] - t.th[i - 1], mid = 0.5 * (t.th[i] + t.th[i - 1]);
        if (mid < 2 || mid > 178)
            assert_true(h < 0.0100001);
        else if (mid > 120)
            assert_true(h < 0.1000001);
    }
    const double g_ref[3] = {0.861, 0.864, 0.866}; /* ALGORITHM.md §8 */
    const char *name[3] = {"red", "green", "blue"};
    double ring[3];
    for (int c = 0; c < 3; ++c) {
        double integral = table_integral(&t, c);
        tu_assert_near(integral, 1.0, 1e-4, 0, "table normalisation, channel", c);
        tu_assert_near(res.g[c], g_ref[c], 0.005, 0, "g vs ALGORITHM.md, channel", c);
        tu_assert_near(t.g[c], res.g[c], 1e-6, 0, "g in the header, channel", c);
        assert_true(res.q_ext[c] > 2.0 && res.q_ext[c] < 2.2);
        assert_true(res.albedo[c] > 0.9999 && res.albedo[c] < 1.0);
        size_t fog = argext(&t, c, 120, 160, 1), lo = argext(&t, c, 80, 125, 0);
        size_t gmin = argext(&t, c, 155, 176, 0);
        double v180 = t.v[3 * (t.n - 1) + c];
        /* first bright ring: down from 180 past the central peak, to the next maximum */
        size_t i = t.n - 2;
        while (i > 0 && t.v[3 * i + c] <= t.v[3 * (i + 1) + c])
            --i;
        while (i > 0 && t.v[3 * (i - 1) + c] >= t.v[3 * i + c])
            --i;
        ring[c] = t.th[i];
        print_message("%-5s %.0f nm: integral %.6f, g %.5f (ref %.3f), Q_ext %.5f, albedo "
                      "%.8f, 4 pi p(0) %.0f; fogbow max %.2f deg (%.4f) = %.1f x min at %.2f; "
                      "glory min %.2f, p(180)/min %.2f, first ring %.2f deg\n",
                      name[c], res.wavelength_nm[c], integral, res.g[c], g_ref[c],
                      res.q_ext[c], res.albedo[c], t.v[c], t.th[fog], t.v[3 * fog + c],
                      t.v[3 * fog + c] / t.v[3 * lo + c], t.th[lo], t.th[gmin],
                      v180 / t.v[3 * gmin + c], ring[c]);
        assert_true(t.th[fog] > 135.0 && t.th[fog] < 145.0);
        assert_true(t.th[lo] > 95.0 && t.th[lo] < 110.0);
        assert_true(t.v[3 * fog + c] / t.v[3 * lo + c] > 10.0);
        assert_true(t.th[gmin] > 160.0 && t.th[gmin] < 172.0);
        assert_true(v180 / t.v[3 * gmin + c] > 3.0);
        assert_true(ring[c] > 177.0 && ring[c] < 179.5);
    }
    /* red outermost: the ring radius grows with the wavelength */
    assert_true(ring[0] < ring[1] && ring[1] < ring[2]);
    /* forward peak about 600 per steradian at 550 nm (ALGORITHM.md §8) */
    assert_true(t.v[1] / (4 * PI) > 500 && t.v[1] / (4 * PI) < 700);

    /* the project's table reader takes it */
    cls__phase_csv csv;
    tu_assert_ok(cls__phase_read_csv(path, &csv));
    assert_int_equal(csv.n, t.n);
    for (int c = 0; c < 3; ++c)
        tu_assert_near(csv.val[c], t.v[c], 0, 2e-4, "phase.c's renormalised p(0), channel", c);
    cls__phase_free_csv(&csv);
    free(t.th);
    free(t.v);
}

static void test_table_mono_and_errors(void **state)
{
    (void)state;
    const char *path = tu_tmp("mie_mono.csv");
    cls_mie_options opt;
    memset(&opt, 0, sizeof opt);
    opt.radius_um = 2.0;
    opt.wavelength_nm[0] = 650;
    opt.wavelength_nm[1] = 500;
    opt.wavelength_nm[2] = 450;
    cls_mie_result res;
    tu_assert_ok(cls_mie_table_write(&opt, path, &res));
    assert_int_equal(res.radii[0], 1);
    table t;
    read_table(path, &t);
    for (int c = 0; c < 3; ++c) {
        tu_assert_near(table_integral(&t, c), 1.0, 1e-4, 0, "mono table normalisation", c);
        /* the same as one sphere */
        double x = 2 * PI * 2.0 / (res.wavelength_nm[c] * 1e-3), qe, qs, g;
        tu_assert_ok(cls__mie_sphere(x, res.m_re[c], res.m_im[c], 0, NULL, &qe, &qs, &g, NULL));
        tu_assert_near(res.g[c], g, 0, 1e-12, "mono g", c);
        tu_assert_near(res.q_ext[c], qe, 0, 1e-12, "mono Q_ext", c);
    }
    free(t.th);
    free(t.v);

    /* bad options: nothing written */
    const char *bad = tu_tmp("mie_bad.csv");
    remove(bad);
    memset(&opt, 0, sizeof opt);
    opt.wavelength_nm[2] = 380;
    assert_int_equal(cls_mie_table_write(&opt, bad, NULL), CLS_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(cls_last_error(), "380"));
    assert_non_null(strstr(cls_last_error(), "wavelength_nm:")); /* the field, for the CLI */
    memset(&opt, 0, sizeof opt);
    opt.v_eff = 0.6;
    assert_int_equal(cls_mie_table_write(&opt, bad, NULL), CLS_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(cls_last_error(), "v_eff:"));
    memset(&opt, 0, sizeof opt);
    opt.r_eff_um = -3;
    assert_int_equal(cls_mie_table_write(&opt, bad, NULL), CLS_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(cls_last_error(), "r_eff_um:"));
    memset(&opt, 0, sizeof opt);
    opt.step_x = 20;
    assert_int_equal(cls_mie_table_write(&opt, bad, NULL), CLS_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(cls_last_error(), "step_x:"));
    memset(&opt, 0, sizeof opt);
    opt.radius_um = -1;
    assert_int_equal(cls_mie_table_write(&opt, bad, NULL), CLS_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(cls_last_error(), "radius_um:"));
    memset(&opt, 0, sizeof opt);
    opt.radius_um = 2000; /* x = 28,000 at 440 nm */
    assert_int_equal(cls_mie_table_write(&opt, bad, NULL), CLS_ERROR_INVALID_ARGUMENT);
    assert_false(tu_file_exists(bad));
    assert_int_equal(cls_mie_table_write(NULL, NULL, NULL), CLS_ERROR_INVALID_ARGUMENT);
    /* an unwritable folder: CLS_ERROR_IO naming the path */
    memset(&opt, 0, sizeof opt);
    opt.radius_um = 1.0;
    assert_int_equal(cls_mie_table_write(&opt, "/nonexistent-dir/x.csv", NULL), CLS_ERROR_IO);
    assert_non_null(strstr(cls_last_error(), "/nonexistent-dir/x.csv"));
}

/* Every finite option value is refused up front by the field it is about (so
 * the CLI names the flag), never by the solver's own "Mie: ..." checks; the
 * three cases of the issue "Every reader as strict as the glTF one" first
 * (--radius 1e5, --reff 1e4, --mie-step 1e-300 used to say "Mie: ..."). */
static void test_option_bounds_name_the_field(void **state)
{
    (void)state;
    static const struct {
        double r_eff_um, v_eff, radius_um, step_x, wl;
        const char *field;
    } cases[] = {
        {0, 0, 1e5, 0, 0, "radius_um:"},
        {1e4, 0, 0, 0, 0, "r_eff_um:"},
        {0, 0, 0, 1e-300, 0, "step_x:"},
        {0, 0, 1e-300, 0, 0, "radius_um:"},   /* x = 9e-300: the series is noise */
        {0, 0, 1401, 0, 0, "radius_um:"},     /* x = 20007 at 440 nm */
        {0, 0, 1e-4, 0, 0, "radius_um:"},     /* x = 9.2e-4 at 680 nm */
        {1e300, 0, 0, 0, 0, "r_eff_um:"},
        {1e-300, 0, 0, 0, 0, "r_eff_um:"},    /* used to be "scatters nothing" */
        {330, 0, 0, 0, 0, "r_eff_um:"},       /* radii up to 1422 um: x 20300 */
        {0, 1e-300, 0, 0, 0, "v_eff:"},       /* used to be "scatters nothing" */
        {0, 5e-7, 0, 0, 0, "v_eff:"},
        {0, 0, 0, 1e-5, 0, "step_x:"},        /* 6e7 steps */
        {0.01, 0, 0, 0, 0, "r_eff_um:"},      /* 25 steps across: 2 radii */
        {0.01, 0, 0, 0.01, 0, "step_x:"},
        {2, 1e-5, 0, 0, 0, "v_eff:"},         /* 47 steps across at 680 nm */
        {1e3, 0, 0, 0, 700, "r_eff_um:"},     /* at 440 nm (the blue default) */
    };
    for (size_t i = 0; i < sizeof cases / sizeof *cases; ++i) {
        cls_mie_options o = {0};
        o.r_eff_um = cases[i].r_eff_um;
        o.v_eff = cases[i].v_eff;
        o.radius_um = cases[i].radius_um;
        o.step_x = cases[i].step_x;
        o.wavelength_nm[0] = cases[i].wl;
        o.threads = 1;
        cls__mie_table t;
        cls_status s = cls__mie_table_compute(&o, &t, NULL);
        const char *msg = cls_last_error();
        if (s != CLS_ERROR_INVALID_ARGUMENT || strncmp(msg, cases[i].field, strlen(cases[i].field)))
            fail_msg("case %zu: %s \"%s\", expected a message starting with %s", i,
                     cls_status_string(s), msg, cases[i].field);
        assert_null(strstr(msg, "Mie:"));
        const char *bad = tu_tmp("mie_bounds.csv");
        remove(bad);
        assert_int_equal(cls_mie_table_write(&o, bad, NULL), CLS_ERROR_INVALID_ARGUMENT);
        assert_false(tu_file_exists(bad));
    }
    /* just inside the bounds: solved (one radius each, or few radii) */
    cls_mie_options o = {0};
    cls__mie_table t;
    cls_mie_result res;
    o.radius_um = 1.1e-4; /* x = 1.02e-3 at 680 nm: Rayleigh, 4 pi p(0) = 1.5 */
    tu_assert_ok(cls__mie_table_compute(&o, &t, &res));
    for (int c = 0; c < 3; ++c)
        tu_assert_near(t.val[c], 1.5, 0, 1e-5, "Rayleigh forward value", c);
    cls__mie_table_free(&t);
    memset(&o, 0, sizeof o);
    o.r_eff_um = 2;
    o.v_eff = 1e-5;
    o.step_x = 1.0 / 512; /* 430 steps across */
    tu_assert_ok(cls__mie_table_compute(&o, &t, &res));
    cls__mie_table_free(&t);

    /* the CLI puts the flag in the field's place */
    static const char *const cli[][2] = {
        {"--radius 1e5", "--radius: 100000 um"},
        {"--reff 1e4", "--reff: 10000 um"},
        {"--mie-step 1e-300", "--mie-step: 1e-300"},
    };
    for (size_t i = 0; i < 3; ++i) {
        char cmd[8192], log[4200];
        snprintf(log, sizeof log, "%s", tu_tmp("mie_bounds.log"));
        snprintf(cmd, sizeof cmd, "'%s' mie -o '%s' --quiet %s", CLS_CLI_PATH,
                 tu_tmp("mie_bounds_cli.csv"), cli[i][0]);
        assert_int_equal(tu_run(cmd, log), 1);
        char *out = tu_slurp(log, NULL);
        assert_non_null(out);
        if (!strstr(out, cli[i][1]) || strstr(out, "Mie:"))
            fail_msg("clscatter mie %s said: %s", cli[i][0], out);
        free(out);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_wiscombe),
        cmocka_unit_test(test_reference_vectors),
        cmocka_unit_test(test_single_normalisation),
        cmocka_unit_test(test_large_x),
        cmocka_unit_test(test_water_index),
        cmocka_unit_test(test_dist_convergence),
        cmocka_unit_test(test_dist_reference),
        cmocka_unit_test(test_dist_threads),
        cmocka_unit_test(test_glory_mono),
        cmocka_unit_test(test_default_table),
        cmocka_unit_test(test_table_mono_and_errors),
        cmocka_unit_test(test_option_bounds_name_the_field),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
