/* The phase tables the kernels read (host/physics/phase.c, cls__phase_table)
 * and the kernels' analytic HG path (kernels/phase.cl): every level of each
 * table normalised under the kernels' interpolant (ref_table_integral), level
 * 0 the function itself, each level's forward value the exact cone average,
 * and the HG formula's cone average against the table's levels. */
#include "testutil_kernels.h"
#include "physics/phase.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

/* Table `which` against its phase function (tu_phase_of). theta_max_deg:
 * level 0 is compared with the function below this angle only (the Mie
 * table's glory rings are narrower than some cones near 180). */
static void check_phase_table(const char *label, int which, double theta_max_deg)
{
    const float *table = tu_phase_table(which);
    const cls_phase phase = tu_phase_of(which), *ph = &phase;
    tu_chk c;
    tu_chk_init(&c, label);
    for (int l = 0; l < CLS_PHASE_LEVELS; ++l) {
        const float *row = table + (size_t)4 * CLS_PHASE_N * l;
        for (int ch = 0; ch < 3; ++ch) {
            char what[64];
            snprintf(what, sizeof what, "normalisation of level %d channel %d", l, ch);
            tu_chk_near(&c, what, (size_t)l, ref_table_integral(row, ch), 1.0, 1e-3, 0.0);
        }
    }
    /* Level 0 (the sun's disc, 0.27 degrees) is the function itself away from
     * the forward peak. */
    const float *row0 = table;
    for (int i = 0; i < CLS_PHASE_N; ++i) {
        double theta = ref_table_theta(i);
        if (theta <= 5.0 * REF_PI / 180.0 || theta > theta_max_deg * REF_PI / 180.0)
            continue;
        double v[3];
        tu_assert_ok(cls_phase_eval(ph, theta, v));
        for (int ch = 0; ch < 3; ++ch)
            tu_chk_near(&c, "level 0 vs cls_phase_eval (theta > 5 deg)", (size_t)i,
                        row0[4 * i + ch], v[ch], 0.0, 0.02);
    }
    /* Each level at theta = 0 is the average of the function over its cone:
     * (integral of f sin over [0, alpha]) / (1 - cos alpha), here by the
     * midpoint rule in x with theta = alpha x^2 (dense where a forward peak is).
     * 10%: the host's 12 x 12 sample cone average is that good for a lobe as
     * wide as HG 0.85's (6% low at the widest cone, 34 degrees); it must not
     * be off by factors. */
    for (int l = 0; l < CLS_PHASE_LEVELS; ++l) {
        double alpha = (double)CLS_PHASE_CONE0 * ldexp(1.0, l), sum = 0;
        enum { M = 20000 };
        for (int k = 0; k < M; ++k) {
            double x = (k + 0.5) / M, th = alpha * x * x, v[3];
            tu_assert_ok(cls_phase_eval(ph, th, v));
            sum += v[0] * sin(th) * 2.0 * alpha * x / M;
        }
        double want = sum / (1.0 - cos(alpha));
        char what[96];
        snprintf(what, sizeof what, "level %d (cone %.3g deg) at theta = 0 vs the exact cone average",
                 l, alpha * 180.0 / REF_PI);
        tu_chk_near(&c, what, (size_t)l, table[(size_t)4 * CLS_PHASE_N * l], want, 0.0, 0.10);
    }
    /* Wider cones are smoother: the forward maximum falls level by level. */
    for (int l = 1; l < CLS_PHASE_LEVELS; ++l)
        for (int ch = 0; ch < 3; ++ch) {
            const float *prev = table + (size_t)4 * CLS_PHASE_N * (l - 1);
            const float *cur = table + (size_t)4 * CLS_PHASE_N * l;
            c.checked++;
            if (!(cur[ch] < prev[ch] && cur[ch] < row0[ch]))
                tu_chk_fail(&c,
                            "level %d at theta = 0, channel %d: got %.9g, expected below level %d "
                            "(%.9g) and level 0 (%.9g)",
                            l, ch, cur[ch], l - 1, prev[ch], row0[ch]);
        }
    tu_chk_finish(&c);
}

static void test_phase_table_hg_normalised_and_smoothed(void **state)
{
    (void)state;
    check_phase_table("phase table hg 0.85", TU_TAB_HG085, 180);
}

/* The analytic path's cone average (HG of g (1 + cos c) / 2, the exact first
 * moment) against the table's cone-averaged levels, which integrate HG over
 * each cap (host/physics/phase.c), at every table angle: the largest relative error
 * and the fraction of the light the approximation puts in the wrong place
 * (half the integral of |approx - table| over the sphere, from
 * ref_table_integral's rule). A single HG keeps the first moment but attenuates
 * the higher moments less than a cap does, so its forward peak is too high
 * for cones comparable to the lobe's width (1 - g radians). The bounds are the
 * measured values plus 10 %: a change of the formula or the table shows. */
static void check_hg_formula_levels(double g, int which, const double max_rel[CLS_PHASE_LEVELS],
                                    const double max_moved[CLS_PHASE_LEVELS])
{
    const float *table = tu_phase_table(which);
    char label[64];
    snprintf(label, sizeof label, "hg %.2f formula vs table levels", g);
    tu_chk c;
    tu_chk_init(&c, label);
    float *diff = tu_xcalloc((size_t)CLS_PHASE_N, 16);
    for (int l = 0; l < CLS_PHASE_LEVELS; ++l) {
        const float *row = table + (size_t)4 * CLS_PHASE_N * l;
        double cone = (double)CLS_PHASE_CONE0 * ldexp(1.0, l), worst = 0;
        int at = 0;
        for (int i = 0; i < CLS_PHASE_N; ++i) {
            double v[3];
            ref_phase_cone_hg(g, cos(ref_table_theta(i)), cone, v);
            double rel = fabs(v[0] / row[4 * i] - 1.0);
            if (rel > worst) {
                worst = rel;
                at = i;
            }
            diff[4 * i] = (float)fabs(v[0] - row[4 * i]);
        }
        double moved = 0.5 * ref_table_integral(diff, 0);
        print_message("  %s: level %d (cone %.2f deg): max relative %.3e at %.2f deg, "
                      "light moved %.3e\n",
                      label, l, cone * 180.0 / REF_PI, worst, ref_table_theta(at) * 180.0 / REF_PI,
                      moved);
        tu_chk_near(&c, "max relative error", (size_t)l, worst, 0.0, max_rel[l], 0.0);
        tu_chk_near(&c, "light moved", (size_t)l, moved, 0.0, max_moved[l], 0.0);
    }
    free(diff);
    tu_chk_finish(&c);
}

static void test_hg_formula_cone_average_vs_table(void **state)
{
    (void)state;
    /* Measured (PoCL and host agree: this is double arithmetic on the float
     * table): the error grows as cone^2, about 6.3 cone^2 (g 0.7) and
     * 25 cone^2 (g 0.85) relative at the forward peak, so it is within 1 % for
     * cones up to 2.1 degrees (g 0.7) and 1.1 degrees (g 0.85); at the widest
     * cone (34 degrees) the formula's peak is 1.9 (g 0.7) and 3.9 (g 0.85)
     * times the cap average and moves 10 % and 24 % of the light. */
    const double rel07[CLS_PHASE_LEVELS] = {1.1e-4, 4.4e-4, 1.8e-3, 7.0e-3,
                                            2.8e-2, 0.106, 0.371, 0.959};
    const double mov07[CLS_PHASE_LEVELS] = {1.2e-5, 4.7e-5, 1.9e-4, 7.4e-4,
                                            2.9e-3, 1.13e-2, 3.96e-2, 0.106};
    const double rel085[CLS_PHASE_LEVELS] = {6.1e-4, 2.5e-3, 9.7e-3, 3.9e-2,
                                             0.150, 0.546, 1.66, 3.14};
    const double mov085[CLS_PHASE_LEVELS] = {5.9e-5, 2.4e-4, 9.5e-4, 3.8e-3,
                                             1.46e-2, 5.2e-2, 0.145, 0.260};
    check_hg_formula_levels(0.7, TU_TAB_HG07, rel07, mov07);
    check_hg_formula_levels(0.85, TU_TAB_HG085, rel085, mov085);
}

static void test_phase_table_default_draine_normalised_and_smoothed(void **state)
{
    (void)state;
    check_phase_table("phase table hg+draine 20 um", TU_TAB_DEFAULT, 180);
}

/* The built-in Lorenz-Mie table: normalised at every level, level 0 the table
 * itself up to 170 degrees (beyond, the sun's 0.27 degree disc averages the
 * glory's rings, spaced about 1 degree, by a few percent). */
static void test_phase_table_builtin_mie_normalised_and_smoothed(void **state)
{
    (void)state;
    check_phase_table("phase table built-in Mie", TU_TAB_MIE, 170);
}

static void test_phase_table_isotropic_is_one(void **state)
{
    (void)state;
    const float *t = tu_phase_table(TU_TAB_ISO);
    for (size_t k = 0; k < (size_t)CLS_PHASE_RLEVELS * CLS_PHASE_LEVELS * CLS_PHASE_N; ++k)
        for (int ch = 0; ch < 3; ++ch)
            if (fabsf(t[4 * k + ch] - 1.0f) > 1e-6f)
                fail_msg("isotropic table[%zu].%d: got %.9g, expected 1", k, ch, t[4 * k + ch]);
}

/* The blocks of the light's closure (cls_shared.h): every row of block r
 * keeps the phase's normalisation, its first moment is the phase's times
 * R_r = 1 - eps_r (times the cone level's cap factor (1 + cos alpha) / 2),
 * and for HG the family is HG(g R) itself, which the analytic path
 * (phase_closure_hg) evaluates: the Legendre series of the table agrees with
 * the formula at the sun's level. A family with the isotropic share of the
 * thesis, R x phase + (1 - R), keeps the normalisation but not HG(g R). */
static void check_blocks(int which, double g_hg)
{
    const float *table = tu_phase_table(which);
    tu_chk c;
    tu_chk_init(&c, g_hg > 0 ? "closure blocks, HG 0.85" : "closure blocks, Mie");
    double chi1[3];
    for (int ch = 0; ch < 3; ++ch) {
        const float *row0 = table; /* block 0, level 0: the phase (on the sun's disc) */
        double m = 0;
        const int H = CLS_PHASE_N / 2;
        for (int half = 0; half < 2; ++half)
            for (int i = 0; i + 1 < H; ++i) {
                double c0 = cos(ref_table_theta(half * H + i)), c1 = cos(ref_table_theta(half * H + i + 1));
                m += 0.25 * (c0 - c1) * (row0[4 * (half * H + i) + ch] * c0 + row0[4 * (half * H + i + 1) + ch] * c1) *
                     (half ? -1.0 : 1.0);
            }
        chi1[ch] = m;
    }
    for (int b = 1; b < CLS_PHASE_RLEVELS; ++b) {
        const double R = 1.0 - cls__phase_block_eps(b);
        for (int l = 0; l < CLS_PHASE_LEVELS; l += 3) {
            const float *row = table + (size_t)4 * CLS_PHASE_N * (b * CLS_PHASE_LEVELS + l);
            const double alpha = (double)CLS_PHASE_CONE0 * ldexp(1.0, l);
            for (int ch = 0; ch < 3; ++ch) {
                char what[96];
                snprintf(what, sizeof what, "block %d (R %.3f) level %d: normalisation", b, R, l);
                tu_chk_near(&c, what, (size_t)ch, ref_table_integral(row, ch), 1.0, 0.0, 2e-3);
                double m = 0;
                const int H = CLS_PHASE_N / 2;
                for (int half = 0; half < 2; ++half)
                    for (int i = 0; i + 1 < H; ++i) {
                        double c0 = cos(ref_table_theta(half * H + i)),
                               c1 = cos(ref_table_theta(half * H + i + 1));
                        m += 0.25 * (c0 - c1) *
                             (row[4 * (half * H + i) + ch] * c0 + row[4 * (half * H + i + 1) + ch] * c1) *
                             (half ? -1.0 : 1.0);
                    }
                snprintf(what, sizeof what, "block %d (R %.3f) level %d: first moment", b, R, l);
                tu_chk_near(&c, what, (size_t)ch, m, chi1[ch] * R * 0.5 * (1.0 + cos(alpha)), 2e-3, 0.0);
            }
        }
        if (g_hg > 0) /* HG(g) with light HG(R): HG(g R) */
            for (int i = 0; i < CLS_PHASE_N; i += 61) {
                const double ct = cos(ref_table_theta(i)), gr = g_hg * R;
                const double d = 1.0 + gr * gr - 2.0 * gr * ct, want = (1.0 - gr * gr) / (d * sqrt(d));
                char what[96];
                snprintf(what, sizeof what, "block %d (R %.3f), sun's level: HG(g R)", b, R);
                tu_chk_near(&c, what, (size_t)i,
                            table[(size_t)4 * (CLS_PHASE_N * (size_t)(b * CLS_PHASE_LEVELS) + i)], want,
                            1e-3, 0.01);
            }
    }
    tu_chk_finish(&c);
}

static void test_phase_table_closure_blocks(void **state)
{
    (void)state;
    check_blocks(TU_TAB_HG085, 0.85);
    check_blocks(TU_TAB_MIE, 0.0);
    /* a backward phase (first moment < 0) read through the table: its blocks
     * are HG(g R) too, finite and normalised */
    cls_phase back = {0};
    back.kind = CLS_PHASE_HG;
    back.g = -0.3;
    back.tabulate = 1;
    float *t = malloc(CLS_PHASE_TABLE_BYTES);
    assert_non_null(t);
    tu_assert_ok(cls__phase_table(&back, t));
    tu_chk c;
    tu_chk_init(&c, "closure blocks, HG -0.3 tabulated");
    for (int b = 1; b < CLS_PHASE_RLEVELS; ++b) {
        const double gr = -0.3 * (1.0 - cls__phase_block_eps(b));
        const float *row = t + (size_t)4 * CLS_PHASE_N * (b * CLS_PHASE_LEVELS);
        tu_chk_near(&c, "normalisation", (size_t)b, ref_table_integral(row, 1), 1.0, 2e-3, 0.0);
        for (int i = 0; i < CLS_PHASE_N; i += 127) {
            const double ct = cos(ref_table_theta(i)), d = 1.0 + gr * gr - 2.0 * gr * ct;
            tu_chk_near(&c, "HG(g R)", (size_t)i, row[4 * i + 1], (1.0 - gr * gr) / (d * sqrt(d)),
                        1e-3, 0.01);
        }
    }
    tu_chk_finish(&c);
    free(t);
}

/* The table's w: the first moment across the cap's centre, towards the axis,
 * of the phase over the cap (phase.c cone_average, and the series blocks),
 * against a brute-force quadrature over the cap for HG 0.85 at the cone
 * levels the scattering pass reads: block 0 (the cap average of HG(g)) and
 * two series blocks (HG(g R)). */
static double ref_cap_moment(double g, double theta, double alpha)
{
    enum { NT = 400, NP = 400 };
    double num = 0, den = 0;
    const double st = sin(theta), ct = cos(theta), ca = cos(alpha);
    for (int a = 0; a < NT; ++a) { /* uniform in cos over the cap about w = z */
        const double cu = 1.0 - (1.0 - ca) * (a + 0.5) / NT, su = sqrt(1.0 - cu * cu);
        for (int b = 0; b < NP; ++b) {
            const double ph = 2.0 * M_PI * (b + 0.5) / NP;
            const double ox = su * cos(ph), oz = cu;
            /* the axis L = (-sin theta, 0, cos theta); e = (-1, 0, 0) */
            const double mu = -st * ox + ct * oz, d = 1.0 + g * g - 2.0 * g * mu;
            const double f = (1.0 - g * g) / (d * sqrt(d));
            num += f * -ox;
            den += f;
        }
    }
    return num / den;
}

static void test_phase_table_cap_moment(void **state)
{
    (void)state;
    const float *t = tu_phase_table(TU_TAB_HG085);
    tu_chk c;
    tu_chk_init(&c, "cap first moment, HG 0.85");
    const int blocks[] = {0, 5, 12}, levels[] = {5, 6, 7};
    for (int bi = 0; bi < 3; ++bi)
        for (int li = 0; li < 3; ++li) {
            const int b = blocks[bi], l = levels[li];
            const double gr = 0.85 * (1.0 - cls__phase_block_eps(b));
            const double alpha = CLS_PHASE_CONE0 * ldexp(1.0, l);
            const float *row = t + (size_t)4 * CLS_PHASE_N * (b * CLS_PHASE_LEVELS + l);
            for (int i = 37; i < CLS_PHASE_N; i += 311) {
                const double want = ref_cap_moment(gr, ref_table_theta(i), alpha);
                tu_chk_near(&c, "moment", (size_t)(b * 100000 + l * 10000 + i), row[4 * i + 3],
                            want, 2e-4, 0.003);
            }
        }
    tu_chk_finish(&c);
}

/* The block coordinate's literals (cls_shared.h) are their formulas. */
static void test_phase_rlevel_constants(void **state)
{
    (void)state;
    const double last = (double)CLS_PHASE_EPS1 * pow((double)CLS_PHASE_EPSX, CLS_PHASE_RLEVELS - 3);
    tu_assert_near(CLS_PHASE_EPS_LAST, last, 0, 2e-7, "eps of the last series block", 0);
    tu_assert_near(CLS_PHASE_INV_LN_EPSX, 1.0 / log((double)CLS_PHASE_EPSX), 0, 2e-7,
                   "1 / ln eps_x", 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_phase_table_hg_normalised_and_smoothed),
        cmocka_unit_test(test_phase_table_default_draine_normalised_and_smoothed),
        cmocka_unit_test(test_hg_formula_cone_average_vs_table),
        cmocka_unit_test(test_phase_table_builtin_mie_normalised_and_smoothed),
        cmocka_unit_test(test_phase_table_isotropic_is_one),
        cmocka_unit_test(test_phase_table_closure_blocks),
        cmocka_unit_test(test_phase_table_cap_moment),
        cmocka_unit_test(test_phase_rlevel_constants),
    };
    return cmocka_run_group_tests_name("kernels: phase tables", tests, tu_kernel_setup,
                                       tu_kernel_teardown);
}
