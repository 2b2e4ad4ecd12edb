/* Lorenz-Mie phase tables for cloud droplets (ALGORITHM.md §6, §8).
 *
 * One sphere
 * ----------
 * Bohren & Huffman (1983, "Absorption and Scattering of Light by Small
 * Particles", ch. 4 and BHMIE) in double precision, with the choices Wiscombe
 * (1980, "Improved Mie scattering algorithms", Appl. Opt. 19, 1505) showed to be
 * stable for large size parameters:
 *  - terms: N = x + 4 x^(1/3) + 1 (x <= 8), x + 4.05 x^(1/3) + 2 (8 < x < 4200),
 *    x + 4 x^(1/3) + 2 (4200 <= x <= 20000), his piecewise criterion;
 *  - the logarithmic derivative D_n(mx) = psi_n'(mx)/psi_n(mx) by downward
 *    recurrence D_{n-1} = n/z - 1/(D_n + n/z) from D = 0 at
 *    n = max(N, |mx|) + 8 |mx|^(1/3) + 16: above |mx| the error of the start
 *    shrinks like psi_n/chi_n, and 8 |mx|^(1/3) orders past the turning point
 *    bring that below 1e-16 (the Debye exponent is about 1.9 c^1.5 for
 *    c |z|^(1/3) orders); for n < |mx| the recurrence neither grows nor damps;
 *  - the Riccati-Bessel functions psi_n(x), chi_n(x) of the real argument by
 *    upward recurrence (they are only needed up to N, just past x);
 *  - a_n = [(D_n/m + n/x) psi_n - psi_{n-1}] / [(D_n/m + n/x) xi_n - xi_{n-1}],
 *    b_n the same with m D_n, xi_n = psi_n - i chi_n; m = n + ik (k >= 0 absorbs;
 *    time factor exp(-i omega t));
 *  - Q_ext, Q_sca, g Q_sca, Q_back from the series (B&H 4.61, 4.62, Wiscombe's
 *    g); S1, S2 with pi_n, tau_n by upward recurrence. The phase function is
 *    p(theta) = (|S1|^2 + |S2|^2) / (2 pi x^2 Q_sca), integral over the sphere 1.
 * pi_n(-mu) = (-1)^(n-1) pi_n(mu) and tau_n(-mu) = (-1)^n tau_n(mu), so one
 * recurrence with the odd and even orders summed apart gives theta and 180 -
 * theta: the table's angle grid is symmetric about 90 degrees for that reason.
 * Checked in tests/test_mie.c against Wiscombe's MIEV0 test answers (x = 0.056
 * to 10000, m from 0.75 to 10 + 10i: 4e-7) and against miepython
 * (tests/data/mie_reference.csv from tools/mie_reference.py: 1e-8). The
 * default distribution is checked against miepython summed independently on
 * equal steps of 1/4096 in x, 1.6-2.5 million radii a channel, its own
 * sampling error < 5e-5 (tests/data/mie_distribution_reference.csv): within
 * 1e-4 at 0 and 5 degrees and in g and Q_ext (2e-5) at the default step, but
 * only to 1e-4..3.3e-3 at 30-180 degrees; at step 1/1024 (16x the radii
 * and the time) within 1e-4 except at 180 degrees (2.3e-4), at step 1/2048
 * within 6e-5 at every angle (see the radius step below and
 * test_dist_reference).
 *
 * Size distributions
 * ------------------
 * Monodisperse, or the gamma distribution of Hansen & Travis (1974, "Light
 * scattering in planetary atmospheres", Space Sci. Rev. 16, 527):
 * n(r) ~ r^((1-3v)/v) exp(-r/(r_eff v)), whose effective radius (the
 * area-weighted mean radius) is r_eff and effective variance v. Cross-section
 * weighted:
 *   p(theta) = int n C_sca p(r, theta) dr / int n C_sca dr,
 *   g = int n C_sca g dr / int n C_sca dr,  Q_ext = int n C_ext dr / int n pi r^2 dr,
 *   albedo = int n C_sca dr / int n C_ext dr.
 * The radii span [r_lo, r_hi] where n(r) r^2 is exp(-20) of its peak (for the
 * default 0.37..43 um; exp(-16) or exp(-28) instead move g and 4 pi p(0) by
 * < 3e-5, within the sampling noise below).
 *
 * The radius step. The single-droplet phase function is not smooth in the size
 * parameter x: besides the interference ripple (periods ~ 1 in x, which an
 * equally spaced sum integrates well at steps of a few tenths) it has narrow
 * resonances (widths from ~0.1 down to 1e-7 and below) that add O(1) to S near
 * 180 degrees and at the side-scattering minimum. A sum at step h resolves the
 * ones wider than h and samples the narrower ones, so its error falls only
 * like h^(1/2)..h, not spectrally: ripple averaging at a step of 0.1-0.5 leaves
 * 1-5 % errors in 4 pi p. Measured for the default distribution at 550 nm
 * against a sum at step 1/1024 (max |relative deviation| of 4 pi p on a
 * 0.25-degree grid, by angle band; the step in x at the distribution's peak):
 *   step   radii   0-10    10-90   90-120  120-150 150-170 170-175 175-180
 *   1/8      939   1.5e-3  1.2e-2  2.4e-2  1.7e-2  9.4e-3  9.9e-3  1.2e-2
 *   1/16    1877   4.0e-4  7.0e-3  1.0e-2  6.8e-3  6.1e-3  6.6e-3  8.9e-3
 *   1/32    3752   2.7e-4  3.5e-3  4.3e-3  2.5e-3  3.7e-3  3.2e-3  3.6e-3
 *   1/64    7503   1.6e-4  1.0e-3  2.0e-3  1.1e-3  1.2e-3  6.6e-4  1.7e-3
 *   1/128  15004   1.0e-4  5.3e-4  8.7e-4  7.4e-4  5.2e-4  6.7e-4  7.7e-4
 * g and Q_ext move by < 3e-5 at every step; the co-albedo (~1e-6) comes largely
 * from resonance-enhanced absorption and moves by tens of percent. Halving the
 * step at 175-180 degrees changes 4 pi p by < 1e-3 only from about 1/256 on.
 * So the step is chosen by cost: a resonance's sampling error counts with the
 * weight of its radius, and spending the radii where the weight is minimises
 * the total (h ~ 1/weight): the step is step_x at the peak of n(r) r^2 and
 * grows to 16 step_x in the tails (gamma_nodes), which needs 4x fewer radii
 * than equal steps for the same error. The default step_x = 1/64 keeps the
 * default table at ~5 s of one core (AVX2) with errors ~1e-3 (2e-3 at the
 * glory and the side-scattering minimum); the glory's and fogbow's positions
 * and contrasts are settled long before (ALGORITHM.md §8: this code gives
 * g 0.8609/0.8640/0.8659, fogbow maxima 141.7/141.5/141.7 degrees, 14-19 x the
 * minimum near 101, glory minima 165-168, 180-degree value 5.4-6.0 x that,
 * first bright rings 178.20/178.53/178.81 degrees for 680/550/440 nm).
 *
 * Water
 * -----
 * Hale, G. M. & Querry, M. R. (1973), "Optical constants of water in the
 * 200-nm to 200-um wavelength region", Applied Optics 12, 555-563, Table I
 * (25 C), 0.400-0.700 um every 0.025 um. The paper itself was not at hand; the
 * digits come from two transcriptions that agree digit for digit: the table of
 * the 6S code (Vermote et al.) as carried by LIDORT's BRDF water supplement,
 * er3t and Mitsuba's ocean BSDF (one lineage; it labels the 0.450 um row
 * "0.445"), and the GLSL water table of C. Heiland-Allen's Fragmentarium
 * materials (2018-2020; rows every 25 nm from 375 nm, 0.450 as 450 nm).
 * Between rows: n linear, k log-linear in wavelength.
 *
 * Tables
 * ------
 * theta_deg,r,g,b rows of 4 pi p(theta) on 0-2 degrees step 0.01, 2-6 step
 * 0.02, 6-10 step 0.05, 10-60 step 0.1, 60-120 step 0.25 and the mirror image
 * up to 180 (2201 angles): the forward peak (width ~ 1/x), the fogbow (0.1
 * degree) and the glory (0.05 from 170, 0.01 from 178). The values are the Mie
 * values as computed, not renormalised to the grid: the written file's
 * piecewise-linear integral is 1 + 1.3e-5..1.9e-5. The column header is the
 * first line (host/io/phase_csv.c takes one header line, before the rows), '#'
 * lines naming the parameters follow it.
 */
#include "physics/mie.h"

#include <complex.h>
#if !defined(CMPLX) && defined(__clang__)
/* glibc defines CMPLX for gcc only */
#define CMPLX(x, y) __builtin_complex((double)(x), (double)(y))
#endif
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define PI 3.14159265358979323846
/* The size parameters the solver holds for. Above MIE_X_MAX Wiscombe's term
 * criterion (and his tests) end; each radius sums about x + 4 x^(1/3) terms at
 * every angle. Below MIE_X_MIN the series loses precision: a_1 ~ x^3 comes out
 * of differences of O(1) terms, and Q_sca against Rayleigh's 8/3 x^4 |L|^2
 * (m = 1.333) is off by 7e-8 at x = 1e-3, 1.6e-5 at 1e-5, 1e-3 at 1e-6 and
 * meaningless from 1e-8 (and a distribution of such droplets scatters nothing
 * in double precision). Checked up front, by option, in check_table_options. */
#define MIE_X_MAX 20000.0
#define MIE_X_MIN 1e-3
/* At most this many steps of step_x across a channel's radii (the graded
 * steps sum up to 16x fewer radii): the default distribution sums 7503 radii
 * in ~5 s of one core, so 5e7 is hours of solver time. */
#define MIE_MAX_RADII 5e7
/* At least this many steps of step_x across a gamma distribution's radii (in
 * size parameter, at the longest wavelength): fewer sample it with a handful
 * of radii. Measured (r_eff 0.05 um at 680 nm, v_eff 0.1; or r_eff 2 um,
 * v_eff 1e-5 at 550 nm) against a sum at 1/16 the step: 138 steps (32 radii)
 * leave 1e-3 in g and Q_ext, 74 steps 2.5 % at 180 degrees, 62 steps 20 % in
 * Q_ext, 20 steps 90 % at 180 degrees; the default table has ~25000. */
#define MIE_MIN_STEPS 128.0
/* v_eff below this: the weights exp((a2 - 2) ln r - r / b - peak), a2 ~ 1 /
 * v_eff, are differences of terms of size |ln r| / v_eff that lose ~1e-16 /
 * v_eff to rounding (1e-9 here), and the radii lie within 0.3 % of r_eff: one
 * radius (radius_um) is the same table. */
#define MIE_VEFF_MIN 1e-6
/* The gamma distribution is cut where n(r) r^2 is exp(-MIE_TAIL) of its peak. */
#ifndef MIE_TAIL
#define MIE_TAIL 20.0
#endif

/* ---------------------------------------------------------------- water */

/* Hale & Querry 1973, Table I: wavelength (um), n, k. */
static const double water_hq[13][3] = {
    {0.400, 1.339, 1.86e-9}, {0.425, 1.338, 1.30e-9}, {0.450, 1.337, 1.02e-9},
    {0.475, 1.336, 9.35e-10}, {0.500, 1.335, 1.00e-9}, {0.525, 1.334, 1.32e-9},
    {0.550, 1.333, 1.96e-9}, {0.575, 1.333, 3.60e-9}, {0.600, 1.332, 1.09e-8},
    {0.625, 1.332, 1.39e-8}, {0.650, 1.331, 1.64e-8}, {0.675, 1.331, 2.23e-8},
    {0.700, 1.331, 3.35e-8},
};

cls_status cls__water_index(double wavelength_nm, double *n, double *k)
{
    double um = wavelength_nm * 1e-3;
    if (!(um >= water_hq[0][0] - 1e-12 && um <= water_hq[12][0] + 1e-12))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "wavelength %g nm: the embedded water index (Hale & Querry 1973) "
                         "covers 400 to 700 nm",
                         wavelength_nm);
    int i = (int)floor((um - water_hq[0][0]) / 0.025 + 1e-9);
    if (i > 11)
        i = 11;
    if (i < 0)
        i = 0;
    double t = (um - water_hq[i][0]) / (water_hq[i + 1][0] - water_hq[i][0]);
    t = t < 0 ? 0 : t > 1 ? 1 : t;
    if (n)
        *n = water_hq[i][1] + t * (water_hq[i + 1][1] - water_hq[i][1]);
    if (k)
        *k = exp(log(water_hq[i][2]) + t * (log(water_hq[i + 1][2]) - log(water_hq[i][2])));
    return CLS_OK;
}

/* ---------------------------------------------------------------- one sphere */

size_t cls__mie_nstop(double x)
{
    double c = cbrt(x), n;
    if (x <= 8.0)
        n = x + 4.0 * c + 1.0;
    else if (x < 4200.0)
        n = x + 4.05 * c + 2.0;
    else
        n = x + 4.0 * c + 2.0;
    size_t k = (size_t)n;
    return k < 1 ? 1 : k;
}

typedef struct mie_ws {
    size_t cap;               /* terms */
    double complex *D;        /* D_n(mx), n = 0..cap */
    double *ab;               /* 4 per order n = 1..: c_n a_n (re, im), c_n b_n (re, im) */
    size_t cap_mu;
    double *sp, *sm;          /* 4 per angle: S1 (re, im), S2 (re, im) at +mu and -mu */
} mie_ws;

static void ws_free(mie_ws *w)
{
    free(w->D);
    free(w->ab);
    free(w->sp);
    free(w->sm);
    memset(w, 0, sizeof *w);
}

static int ws_reserve(mie_ws *w, size_t nterms, size_t nmu)
{
    if (nterms > w->cap) {
        double complex *D = realloc(w->D, (nterms + 1) * sizeof *D);
        if (!D)
            return 0;
        w->D = D;
        double *ab = realloc(w->ab, 4 * (nterms + 1) * sizeof *ab);
        if (!ab)
            return 0;
        w->ab = ab;
        w->cap = nterms;
    }
    if (nmu > w->cap_mu || !w->sp) {
        size_t m = nmu ? nmu : 1;
        double *sp = realloc(w->sp, 4 * m * sizeof *sp);
        if (!sp)
            return 0;
        w->sp = sp;
        double *sm = realloc(w->sm, 4 * m * sizeof *sm);
        if (!sm)
            return 0;
        w->sm = sm;
        w->cap_mu = m;
    }
    return 1;
}

static cls_status check_sphere(double x, double m_re, double m_im)
{
    if (!(x > 0.0 && x <= MIE_X_MAX))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "Mie: size parameter %g outside (0, %g]", x, MIE_X_MAX);
    if (!(m_re > 0.0 && isfinite(m_re)) || !(m_im >= 0.0 && isfinite(m_im)))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "Mie: refractive index %g%+gi: need a positive real part and an "
                         "imaginary part >= 0 (m = n + ik)",
                         m_re, m_im);
    return CLS_OK;
}

/* p / q without the library's scaling (|q| stays far from the overflow range
 * here: it is at least of order psi_n and at most chi_N). */
static inline double complex cdiv(double complex p, double complex q)
{
    double qr = creal(q), qi = cimag(q), pr = creal(p), pi = cimag(p);
    double d = 1.0 / (qr * qr + qi * qi);
    return CMPLX((pr * qr + pi * qi) * d, (pi * qr - pr * qi) * d);
}

/* a_n, b_n for n = 1..nstop into w->ab (times c_n = (2n+1)/(n(n+1))) and the
 * efficiencies q = {Q_ext, Q_sca, g Q_sca, Q_back}. */
static void mie_coeffs(double x, double complex m, size_t nstop, mie_ws *w, double q[4])
{
    const double complex z = m * x;
    const double az = cabs(z);
    size_t nstart = (size_t)ceil(az) > nstop ? (size_t)ceil(az) : nstop;
    nstart += 16 + (size_t)ceil(8.0 * cbrt(az));
    const double complex zinv = 1.0 / z;
    double complex D = 0.0;
    for (size_t n = nstart; n >= 1; --n) {
        if (n <= nstop)
            w->D[n] = D;
        double complex t = D + (double)n * zinv;
        double tr = creal(t), ti = cimag(t), d = tr * tr + ti * ti;
        D = (double)n * zinv - CMPLX(tr / d, -ti / d);
    }

    const double complex minv = 1.0 / m;
    double psim = cos(x), psi0 = sin(x);  /* psi_{n-2}, psi_{n-1} for n = 1 */
    double chim = -sin(x), chi0 = cos(x);
    double qext = 0, qsca = 0, gq = 0;
    double complex back = 0, ap = 0, bp = 0;
    for (size_t n = 1; n <= nstop; ++n) {
        const double fn = (double)n;
        const double f = (2.0 * fn - 1.0) / x;
        double psi = f * psi0 - psim, chi = f * chi0 - chim;
        double complex xi = CMPLX(psi, -chi), xi1 = CMPLX(psi0, -chi0);
        double complex Dn = w->D[n];
        double complex da = Dn * minv + fn / x, db = m * Dn + fn / x;
        double complex a = cdiv(da * psi - psi0, da * xi - xi1);
        double complex b = cdiv(db * psi - psi0, db * xi - xi1);
        const double c2 = 2.0 * fn + 1.0;
        qext += c2 * (creal(a) + creal(b));
        qsca += c2 * (creal(a) * creal(a) + cimag(a) * cimag(a) + creal(b) * creal(b) +
                      cimag(b) * cimag(b));
        if (n > 1) {
            double fm = fn - 1.0;
            gq += fm * (fm + 2.0) / (fm + 1.0) * creal(ap * conj(a) + bp * conj(b));
        }
        gq += c2 / (fn * (fn + 1.0)) * creal(a * conj(b));
        back += (n & 1 ? -c2 : c2) * (a - b);
        const double cn = c2 / (fn * (fn + 1.0));
        double *ab = w->ab + 4 * (n - 1);
        ab[0] = cn * creal(a);
        ab[1] = cn * cimag(a);
        ab[2] = cn * creal(b);
        ab[3] = cn * cimag(b);
        ap = a;
        bp = b;
        psim = psi0;
        psi0 = psi;
        chim = chi0;
        chi0 = chi;
    }
    const double x2 = x * x;
    q[0] = 2.0 * qext / x2;
    q[1] = 2.0 * qsca / x2;
    q[2] = 4.0 * gq / x2;
    q[3] = (creal(back) * creal(back) + cimag(back) * cimag(back)) / x2;
}

/* S1, S2 at +mu and -mu for each mu, LANES angles at a time: that many
 * independent recurrences in flight, in short arrays the compiler vectorises
 * (8 angles with SSE2, 4 in the AVX2 clone below: the fastest of 2, 4, 8).
 * The odd and even orders are summed apart (pi_n(-mu) = (-1)^(n-1) pi_n(mu),
 * tau_n(-mu) = (-1)^n tau_n(mu)): with
 * A = c_n a_n, B = c_n b_n, U = A pi, V = B tau, W = A tau, Z = B pi,
 * S1(+) = U + V over all n, S1(-) = (U - V)odd - (U - V)even,
 * S2(+) = W + Z, S2(-) = (Z - W)odd - (Z - W)even. */
#define MIE_STEP(N, UR, UI, VR, VI, WR, WI, ZR, ZI, LANES)                                 \
    do {                                                                                   \
        const double *q_ = ab + 4 * ((N) - 1);                                             \
        const double ar = q_[0], ai = q_[1], br = q_[2], bi = q_[3];                       \
        const double fn = (double)(N), f1 = fn + 1.0;                                      \
        const double fa = (2.0 * fn + 1.0) / fn, fb = f1 / fn;                             \
        for (int l = 0; l < (LANES); ++l) {                                                \
            double t = c[l] * p[l];                                                        \
            double tau = fn * t - f1 * pm[l];                                              \
            double pn = fa * t - fb * pm[l];                                               \
            UR[l] += ar * p[l];                                                            \
            UI[l] += ai * p[l];                                                            \
            VR[l] += br * tau;                                                             \
            VI[l] += bi * tau;                                                             \
            WR[l] += ar * tau;                                                             \
            WI[l] += ai * tau;                                                             \
            ZR[l] += br * p[l];                                                            \
            ZI[l] += bi * p[l];                                                            \
            pm[l] = p[l];                                                                  \
            p[l] = pn;                                                                     \
        }                                                                                  \
    } while (0)

#define MIE_DEFINE_ANGLES(NAME, LANES, ATTR)                                               \
    ATTR static void NAME(size_t nstop, const double *ab, size_t nmu, const double *mu,    \
                          double *sp, double *sm)                                          \
    {                                                                                      \
        for (size_t j0 = 0; j0 < nmu; j0 += (LANES)) {                                     \
            size_t nl = nmu - j0 < (LANES) ? nmu - j0 : (LANES);                           \
            double c[LANES], pm[LANES], p[LANES];                                          \
            double uoR[LANES], uoI[LANES], voR[LANES], voI[LANES];                         \
            double woR[LANES], woI[LANES], zoR[LANES], zoI[LANES];                         \
            double ueR[LANES], ueI[LANES], veR[LANES], veI[LANES];                         \
            double weR[LANES], weI[LANES], zeR[LANES], zeI[LANES];                         \
            for (int l = 0; l < (LANES); ++l) {                                            \
                c[l] = (size_t)l < nl ? mu[j0 + l] : 0.0;                                  \
                pm[l] = 0.0;                                                               \
                p[l] = 1.0;                                                                \
                uoR[l] = uoI[l] = voR[l] = voI[l] = woR[l] = woI[l] = zoR[l] = zoI[l] = 0; \
                ueR[l] = ueI[l] = veR[l] = veI[l] = weR[l] = weI[l] = zeR[l] = zeI[l] = 0; \
            }                                                                              \
            size_t n = 1;                                                                  \
            for (; n + 1 <= nstop; n += 2) {                                               \
                MIE_STEP(n, uoR, uoI, voR, voI, woR, woI, zoR, zoI, LANES);                \
                MIE_STEP(n + 1, ueR, ueI, veR, veI, weR, weI, zeR, zeI, LANES);            \
            }                                                                              \
            if (n == nstop)                                                                \
                MIE_STEP(n, uoR, uoI, voR, voI, woR, woI, zoR, zoI, LANES);                \
            for (size_t l = 0; l < nl; ++l) {                                              \
                double *a = sp + 4 * (j0 + l), *b = sm + 4 * (j0 + l);                     \
                a[0] = uoR[l] + voR[l] + ueR[l] + veR[l];                                  \
                a[1] = uoI[l] + voI[l] + ueI[l] + veI[l];                                  \
                a[2] = woR[l] + zoR[l] + weR[l] + zeR[l];                                  \
                a[3] = woI[l] + zoI[l] + weI[l] + zeI[l];                                  \
                b[0] = (uoR[l] - voR[l]) - (ueR[l] - veR[l]);                              \
                b[1] = (uoI[l] - voI[l]) - (ueI[l] - veI[l]);                              \
                b[2] = (zoR[l] - woR[l]) - (zeR[l] - weR[l]);                              \
                b[3] = (zoI[l] - woI[l]) - (zeI[l] - weI[l]);                              \
            }                                                                              \
        }                                                                                  \
    }

MIE_DEFINE_ANGLES(mie_angles_generic, 8, )

/* The same loop compiled for AVX2 + FMA, chosen at run time where the CPU has
 * them (about twice as fast; results differ from the generic build in the last
 * bits only). */
#if defined(__GNUC__) && defined(__x86_64__) && !defined(CLS_MIE_GENERIC)
#define MIE_HAVE_AVX2 1
MIE_DEFINE_ANGLES(mie_angles_avx2, 4, __attribute__((target("avx2,fma"))))
#endif

static void mie_angles(size_t nstop, const double *ab, size_t nmu, const double *mu, double *sp,
                       double *sm)
{
#ifdef MIE_HAVE_AVX2
    static int have = -1;
    if (have < 0) {
        __builtin_cpu_init();
        have = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    }
    if (have) {
        mie_angles_avx2(nstop, ab, nmu, mu, sp, sm);
        return;
    }
#endif
    mie_angles_generic(nstop, ab, nmu, mu, sp, sm);
}

static double s11_of(const double *s)
{
    return 0.5 * (s[0] * s[0] + s[1] * s[1] + s[2] * s[2] + s[3] * s[3]);
}

cls_status cls__mie_amplitudes(double x, double m_re, double m_im, size_t nmu, const double *mu,
                               double *qext, double *qsca, double *g, double *qback, double *s1,
                               double *s2)
{
    cls_status s = check_sphere(x, m_re, m_im);
    if (s != CLS_OK)
        return s;
    if (nmu && !mu)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "Mie: %zu angles but no mu array", nmu);
    for (size_t j = 0; j < nmu; ++j)
        if (!(mu[j] >= -1.0 && mu[j] <= 1.0))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "Mie: mu[%zu] = %g outside [-1, 1]", j,
                             mu[j]);
    size_t nstop = cls__mie_nstop(x);
    mie_ws w = {0};
    if (!ws_reserve(&w, nstop, nmu)) {
        ws_free(&w);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "Mie: out of host memory (x = %g)", x);
    }
    double q[4];
    mie_coeffs(x, CMPLX(m_re, m_im), nstop, &w, q);
    if (qext)
        *qext = q[0];
    if (qsca)
        *qsca = q[1];
    if (g)
        *g = q[1] > 0 ? q[2] / q[1] : 0.0;
    if (qback)
        *qback = q[3];
    if (nmu && (s1 || s2)) {
        mie_angles(nstop, w.ab, nmu, mu, w.sp, w.sm);
        for (size_t j = 0; j < nmu; ++j) {
            if (s1) {
                s1[2 * j] = w.sp[4 * j];
                s1[2 * j + 1] = w.sp[4 * j + 1];
            }
            if (s2) {
                s2[2 * j] = w.sp[4 * j + 2];
                s2[2 * j + 1] = w.sp[4 * j + 3];
            }
        }
    }
    ws_free(&w);
    return CLS_OK;
}

cls_status cls__mie_sphere(double x, double m_re, double m_im, size_t nmu, const double *mu,
                           double *qext, double *qsca, double *g, double *s11)
{
    double *s = NULL;
    if (s11 && nmu) {
        s = malloc(4 * nmu * sizeof *s);
        if (!s)
            return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "Mie: out of host memory");
    }
    cls_status st = cls__mie_amplitudes(x, m_re, m_im, s ? nmu : 0, mu, qext, qsca, g, NULL, s,
                                        s ? s + 2 * nmu : NULL);
    if (st == CLS_OK && s)
        for (size_t j = 0; j < nmu; ++j) {
            const double *a = s + 2 * j, *b = s + 2 * nmu + 2 * j;
            s11[j] = 0.5 * (a[0] * a[0] + a[1] * a[1] + b[0] * b[0] + b[1] * b[1]);
        }
    free(s);
    return st;
}

/* ---------------------------------------------------------------- distributions */

typedef struct dist_job {
    /* the problem */
    double k;                 /* wavenumber, 1/um */
    double complex m;
    int mono;
    double *rad, *wdr;        /* nr radii (um) and their weights n(r) dr */
    size_t nr;
    double a2, b, lpeak;      /* weight exp((a2 - 2) ln r - r / b - lpeak) */
    size_t nmu;
    const double *mu;
    int want_minus;
    /* the work: blocks of radii, each summed into its own slot so that the
     * result does not depend on the number of threads */
    size_t block, nblocks, slot;
    double *part;             /* nblocks x slot */
    size_t next;
    pthread_mutex_t lock;
} dist_job;

typedef struct dist_worker {
    dist_job *job;
    mie_ws ws;
} dist_worker;

static void dist_block(dist_job *J, mie_ws *w, size_t blk)
{
    double *out = J->part + blk * J->slot;
    memset(out, 0, J->slot * sizeof *out);
    double *pp = out, *pm = out + J->nmu, *sc = out + 2 * J->nmu;
    size_t i0 = blk * J->block, i1 = i0 + J->block < J->nr ? i0 + J->block : J->nr;
    for (size_t i = i0; i < i1; ++i) {
        double r = J->rad[i], wgt = J->wdr[i];
        double x = J->k * r;
        size_t nstop = cls__mie_nstop(x);
        double q[4];
        mie_coeffs(x, J->m, nstop, w, q);
        mie_angles(nstop, w->ab, J->nmu, J->mu, w->sp, w->sm);
        /* (|S1|^2+|S2|^2)/2 / k^2 per steradian; the C_sca-weighted sum below
         * makes it a phase function */
        double f = wgt / (J->k * J->k);
        for (size_t j = 0; j < J->nmu; ++j) {
            pp[j] += f * s11_of(w->sp + 4 * j);
            if (J->want_minus)
                pm[j] += f * s11_of(w->sm + 4 * j);
        }
        double area = PI * r * r * wgt;
        sc[0] += area;        /* sum n pi r^2 */
        sc[1] += area * q[0]; /* C_ext */
        sc[2] += area * q[1]; /* C_sca */
        sc[3] += area * q[2]; /* g C_sca */
    }
}

static void *dist_worker_main(void *arg)
{
    dist_worker *W = arg;
    dist_job *J = W->job;
    for (;;) {
        pthread_mutex_lock(&J->lock);
        size_t blk = J->next++;
        pthread_mutex_unlock(&J->lock);
        if (blk >= J->nblocks)
            break;
        dist_block(J, &W->ws, blk);
    }
    return NULL;
}

static int online_cpus(void)
{
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n < 1 ? 1 : n > 16 ? 16 : (int)n;
}

/* Where (a2) ln r - r / b is MIE_TAIL below its peak at a2 b, below and above. */
static void gamma_bounds(double a2, double b, double *lo, double *hi)
{
    double rp = a2 * b, fp = a2 * log(rp) - rp / b, target = fp - MIE_TAIL;
    double l = log(rp) - 60.0, u = log(rp);
    for (int it = 0; it < 200; ++it) {
        double mid = 0.5 * (l + u), r = exp(mid);
        if (a2 * mid - r / b < target)
            l = mid;
        else
            u = mid;
    }
    *lo = exp(l);
    l = rp;
    u = rp * 2.0 + 10.0 * b;
    while (a2 * log(u) - u / b > target)
        u *= 2.0;
    for (int it = 0; it < 200; ++it) {
        double mid = 0.5 * (l + u);
        if (a2 * log(mid) - mid / b > target)
            l = mid;
        else
            u = mid;
    }
    *hi = u;
}

/* The radii of the gamma distribution: a trapezoid rule in u on the smooth map
 * x(u) with dx/du = h(x) = step / (w(x)^P + 1/16), w = n(r) r^2 relative to its
 * peak: the step in size parameter is step_x at the peak and grows to 16 step_x
 * in the tails, which carry little weight (the sampling error of a narrow
 * resonance counts with its weight; h ~ 1/w spends the radii where the weight
 * is, about 3x fewer for the same error). Halving step_x halves every step.
 * Weights: n(r) dr = n(r) h(x) / k, the map's Jacobian. */
#ifndef MIE_STEP_POWER
#define MIE_STEP_POWER 1.0
#endif
#define MIE_STEP_GROWTH 16.0
static double gamma_step(double x, double k, double a2, double b, double lw, double step)
{
    double r = x / k, w = exp(a2 * log(r) - r / b - lw);
    return step / (pow(w, MIE_STEP_POWER) + 1.0 / MIE_STEP_GROWTH);
}

static int gamma_nodes(dist_job *J, double rlo, double rhi, double step)
{
    const double k = J->k, a2 = J->a2, b = J->b;
    const double rp = a2 * b, lw = a2 * log(rp) - rp / b;
    const double xlo = k * rlo, xhi = k * rhi;
    size_t cap = 1024, n = 0;
    double *rad = malloc(cap * sizeof *rad), *wdr = malloc(cap * sizeof *wdr);
    double x = xlo;
    while (rad && wdr) {
        if (n == cap) {
            cap *= 2;
            double *nr_ = realloc(rad, cap * sizeof *rad);
            if (nr_)
                rad = nr_;
            double *nw = nr_ ? realloc(wdr, cap * sizeof *wdr) : NULL;
            if (!nw)
                break;
            wdr = nw;
        }
        double h = gamma_step(x, k, a2, b, lw, step), r = x / k;
        rad[n] = r;
        wdr[n] = exp((a2 - 2.0) * log(r) - r / b - J->lpeak) * h / k;
        ++n;
        if (x > xhi)
            break;
        /* RK4 for dx/du = h(x), du = 1 */
        double k1 = h, k2 = gamma_step(x + 0.5 * k1, k, a2, b, lw, step);
        double k3 = gamma_step(x + 0.5 * k2, k, a2, b, lw, step);
        double k4 = gamma_step(x + k3, k, a2, b, lw, step);
        x += (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0;
    }
    if (!rad || !wdr || n == 0 || x <= xhi) {
        free(rad);
        free(wdr);
        return 0;
    }
    J->rad = rad;
    J->wdr = wdr;
    J->nr = n;
    return 1;
}

cls_status cls__mie_dist_phase(const cls__mie_dist *d, size_t nmu, const double *mu,
                               double *phase, double *phase_minus, cls__mie_dist_out *out)
{
    double t0 = cls__now();
    if (!d)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "Mie: no distribution");
    if (nmu && (!mu || !phase))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "Mie: angles without mu or output arrays");
    for (size_t j = 0; j < nmu; ++j)
        if (!(mu[j] >= -1.0 && mu[j] <= 1.0))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "Mie: mu[%zu] = %g outside [-1, 1]", j,
                             mu[j]);
    if (!(d->wavelength_nm > 0.0 && isfinite(d->wavelength_nm)))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "Mie: wavelength %g nm", d->wavelength_nm);
    double step = d->step_x == 0.0 ? CLS_MIE_DEFAULT_STEP_X : d->step_x;
    if (!(step > 0.0 && step <= 10.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "Mie: radius step %g (in size parameter) outside (0, 10]", step);
    dist_job J;
    memset(&J, 0, sizeof J);
    J.k = 2.0 * PI / (d->wavelength_nm * 1e-3);
    J.m = CMPLX(d->m_re, d->m_im);
    J.nmu = nmu;
    J.mu = mu;
    J.want_minus = phase_minus != NULL;
    double rlo, rhi;
    if (d->radius_um != 0.0) {
        if (!(d->radius_um > 0.0 && isfinite(d->radius_um)))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "Mie: radius %g um", d->radius_um);
        J.mono = 1;
        rlo = rhi = d->radius_um;
        J.rad = malloc(sizeof *J.rad);
        J.wdr = malloc(sizeof *J.wdr);
        if (!J.rad || !J.wdr) {
            free(J.rad);
            free(J.wdr);
            return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "Mie: out of host memory");
        }
        J.rad[0] = rlo;
        J.wdr[0] = 1.0;
        J.nr = 1;
    } else {
        double reff = d->r_eff_um == 0.0 ? CLS_MIE_DEFAULT_REFF_UM : d->r_eff_um;
        double veff = d->v_eff == 0.0 ? CLS_MIE_DEFAULT_VEFF : d->v_eff;
        if (!(reff > 0.0 && isfinite(reff)))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "Mie: effective radius %g um", reff);
        if (!(veff > 0.0 && veff < 0.5))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "Mie: effective variance %g outside (0, 0.5)", veff);
        /* n(r) r^2 = r^a2 exp(-r/b) */
        J.b = reff * veff;
        J.a2 = (1.0 - 3.0 * veff) / veff + 2.0;
        gamma_bounds(J.a2, J.b, &rlo, &rhi);
        double rp = J.a2 * J.b;
        J.lpeak = J.a2 * log(rp) - rp / J.b - 2.0 * log(rp);
        if (J.k * (rhi - rlo) / step > MIE_MAX_RADII)
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "Mie: radius step %g (in size parameter) is too small for radii "
                             "%g..%g um",
                             step, rlo, rhi);
        cls_status s0 = check_sphere(J.k * rhi, d->m_re, d->m_im);
        if (s0 != CLS_OK)
            return cls__fail(s0, "Mie: radius %g um at %g nm gives size parameter %g (at most %g)",
                             rhi, d->wavelength_nm, J.k * rhi, MIE_X_MAX);
        if (!gamma_nodes(&J, rlo, rhi, step))
            return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "Mie: out of host memory");
    }
    double rmin = J.rad[0], rmax = J.rad[J.nr - 1];
    cls_status s = check_sphere(J.k * rmax, d->m_re, d->m_im);
    if (s != CLS_OK || !(J.k * rmin > 0.0)) {
        free(J.rad);
        free(J.wdr);
        if (s == CLS_OK)
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "Mie: zero radius");
        return cls__fail(s, "Mie: radius %g um at %g nm gives size parameter %g (at most %g)",
                         rmax, d->wavelength_nm, J.k * rmax, MIE_X_MAX);
    }

    J.block = 16;
    J.nblocks = (J.nr + J.block - 1) / J.block;
    J.slot = 2 * nmu + 4;
    J.part = malloc(J.nblocks * J.slot * sizeof *J.part);
    int nth = d->threads > 0 ? d->threads : online_cpus();
    if ((size_t)nth > J.nblocks)
        nth = (int)J.nblocks;
    dist_worker *W = calloc((size_t)nth, sizeof *W);
    int ok = J.part && W;
    size_t nstop_max = cls__mie_nstop(J.k * rmax);
    for (int t = 0; ok && t < nth; ++t) {
        W[t].job = &J;
        ok = ws_reserve(&W[t].ws, nstop_max, nmu);
    }
    if (!ok) {
        for (int t = 0; W && t < nth; ++t)
            ws_free(&W[t].ws);
        free(W);
        free(J.part);
        free(J.rad);
        free(J.wdr);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "Mie: out of host memory (%zu radii, %zu angles)",
                         J.nr, nmu);
    }
    pthread_mutex_init(&J.lock, NULL);
    pthread_t *th = calloc((size_t)nth, sizeof *th);
    unsigned char *started = calloc((size_t)nth, 1);
    for (int t = 1; th && started && t < nth; ++t)
        started[t] = pthread_create(&th[t], NULL, dist_worker_main, &W[t]) == 0;
    dist_worker_main(&W[0]);
    for (int t = 1; th && started && t < nth; ++t)
        if (started[t])
            pthread_join(th[t], NULL);
    pthread_mutex_destroy(&J.lock);
    free(th);
    free(started);

    /* Sum the blocks in order. */
    double sc[4] = {0, 0, 0, 0};
    for (size_t j = 0; j < nmu; ++j) {
        phase[j] = 0.0;
        if (phase_minus)
            phase_minus[j] = 0.0;
    }
    for (size_t b = 0; b < J.nblocks; ++b) {
        const double *pb = J.part + b * J.slot;
        for (size_t j = 0; j < nmu; ++j) {
            phase[j] += pb[j];
            if (phase_minus)
                phase_minus[j] += pb[nmu + j];
        }
        for (int c = 0; c < 4; ++c)
            sc[c] += pb[2 * nmu + c];
    }
    for (int t = 0; t < nth; ++t)
        ws_free(&W[t].ws);
    free(W);
    free(J.part);
    free(J.rad);
    free(J.wdr);
    if (!(sc[2] > 0.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "Mie: the distribution scatters nothing");
    double f = 4.0 * PI / sc[2];
    for (size_t j = 0; j < nmu; ++j) {
        phase[j] *= f;
        if (phase_minus)
            phase_minus[j] *= f;
    }
    if (out) {
        memset(out, 0, sizeof *out);
        out->q_ext = sc[1] / sc[0];
        out->q_sca = sc[2] / sc[0];
        out->g = sc[3] / sc[2];
        out->albedo = sc[2] / sc[1];
        out->r_min_um = rmin;
        out->r_max_um = rmax;
        out->radii = J.nr;
        out->seconds = cls__now() - t0;
    }
    return CLS_OK;
}

/* ---------------------------------------------------------------- tables */

/* The half grid 0..90 degrees in hundredths of a degree. */
static size_t half_grid(int *cdeg)
{
    size_t n = 0;
    for (int k = 0; k < 200; k += 1)
        cdeg[n++] = k;
    for (int k = 200; k < 600; k += 2)  /* keep the forward-peak shoulder's */
        cdeg[n++] = k;                    /* interpolation error ~1e-5 */
    for (int k = 600; k < 1000; k += 5)
        cdeg[n++] = k;
    for (int k = 1000; k < 6000; k += 10)
        cdeg[n++] = k;
    for (int k = 6000; k <= 9000; k += 25)
        cdeg[n++] = k;
    return n;
}
#define HALF_MAX 2000

cls_status cls__mie_grid(double **theta_deg, size_t *n)
{
    int cd[HALF_MAX];
    size_t h = half_grid(cd);
    double *t = malloc((2 * h - 1) * sizeof *t);
    if (!t)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "Mie: out of host memory");
    for (size_t i = 0; i < h; ++i)
        t[i] = cd[i] / 100.0;
    for (size_t i = 1; i < h; ++i)
        t[h - 1 + i] = (18000 - cd[h - 1 - i]) / 100.0;
    *theta_deg = t;
    *n = 2 * h - 1;
    return CLS_OK;
}

void cls__mie_table_free(cls__mie_table *t)
{
    if (!t)
        return;
    free(t->theta_deg);
    free(t->val);
    memset(t, 0, sizeof *t);
}

static const double default_wl[3] = {680.0, 550.0, 440.0};

/* The options' ranges, by field name (0 = the default in each), so that the
 * CLI names the flag: every finite value is either refused here or solvable,
 * and none reaches the solver's own "Mie: ..." checks. The bounds are the
 * solver's (MIE_X_MIN, MIE_X_MAX, MIE_MAX_RADII, MIE_MIN_STEPS, MIE_VEFF_MIN
 * above), applied to the radii each option leads to at the table's shortest
 * and longest wavelengths. */
static cls_status check_table_options(const cls_mie_options *o)
{
    if (o->r_eff_um != 0.0 && !(o->r_eff_um > 0.0 && isfinite(o->r_eff_um)))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "r_eff_um: %g must be a positive radius in um",
                         o->r_eff_um);
    if (o->v_eff != 0.0 && !(o->v_eff > 0.0 && o->v_eff < 0.5))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "v_eff: %g must lie in (0, 0.5)", o->v_eff);
    if (o->radius_um != 0.0 && !(o->radius_um > 0.0 && isfinite(o->radius_um)))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "radius_um: %g must be a positive radius in um", o->radius_um);
    if (o->step_x != 0.0 && !(o->step_x > 0.0 && o->step_x <= 10.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "step_x: %g must lie in (0, 10] (size parameter)", o->step_x);
    double wl_lo = 0.0, wl_hi = 0.0;
    for (int c = 0; c < 3; ++c) {
        double wl = o->wavelength_nm[c];
        if (wl != 0.0 && !(wl >= 400.0 && wl <= 700.0))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "wavelength_nm: %g nm must lie in 400..700 nm (the embedded water "
                             "index, Hale & Querry 1973)",
                             wl);
        if (wl == 0.0)
            wl = default_wl[c];
        if (c == 0 || wl < wl_lo)
            wl_lo = wl;
        if (c == 0 || wl > wl_hi)
            wl_hi = wl;
    }
    /* wavenumbers (1/um): the largest sets the largest size parameter */
    const double k_hi = 2.0 * PI / (wl_lo * 1e-3), k_lo = 2.0 * PI / (wl_hi * 1e-3);
    if (o->radius_um != 0.0) { /* one radius: r_eff_um, v_eff and step_x are not used */
        double r = o->radius_um;
        if (!(k_hi * r <= MIE_X_MAX))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "radius_um: %g um gives size parameter %.4g at %g nm; the solver "
                             "holds to %g (Wiscombe's term count, ~x terms at every angle): at "
                             "most %.4g um here",
                             r, k_hi * r, wl_lo, MIE_X_MAX, MIE_X_MAX / k_hi);
        if (!(k_lo * r >= MIE_X_MIN))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "radius_um: %g um gives size parameter %.3g at %g nm, below %g where "
                             "the series loses its precision: at least %.3g um here",
                             r, k_lo * r, wl_hi, MIE_X_MIN, MIE_X_MIN / k_lo);
        return CLS_OK;
    }
    const double reff = o->r_eff_um == 0.0 ? CLS_MIE_DEFAULT_REFF_UM : o->r_eff_um;
    const double veff = o->v_eff == 0.0 ? CLS_MIE_DEFAULT_VEFF : o->v_eff;
    const double step = o->step_x == 0.0 ? CLS_MIE_DEFAULT_STEP_X : o->step_x;
    if (!(veff >= MIE_VEFF_MIN))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "v_eff: %g is below %g, where the gamma weights (exponents ~ ln r / "
                         "v_eff) lose their digits to rounding; for one radius use radius_um",
                         veff, MIE_VEFF_MIN);
    if (!(k_lo * reff >= MIE_X_MIN))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "r_eff_um: %g um gives size parameter %.3g at %g nm, below %g where the "
                         "series loses its precision: at least %.3g um here",
                         reff, k_lo * reff, wl_hi, MIE_X_MIN, MIE_X_MIN / k_lo);
    /* the largest radius exceeds r_eff; checked before gamma_bounds, which
     * would overflow for radii near the top of the double range */
    if (!(k_hi * reff <= MIE_X_MAX))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "r_eff_um: %g um gives size parameter %.4g at %g nm; the solver holds "
                         "to %g (Wiscombe's term count, ~x terms at every angle)",
                         reff, k_hi * reff, wl_lo, MIE_X_MAX);
    double a2 = (1.0 - 3.0 * veff) / veff + 2.0, b = reff * veff, rlo, rhi;
    gamma_bounds(a2, b, &rlo, &rhi);
    /* gamma_nodes ends one step (at most MIE_STEP_GROWTH step_x) past rhi */
    if (!(k_hi * rhi + MIE_STEP_GROWTH * step <= MIE_X_MAX))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "r_eff_um: %g um (v_eff %g) takes radii up to %.4g um, size parameter "
                         "%.4g at %g nm; the solver holds to %g (Wiscombe's term count, ~x "
                         "terms at every angle)",
                         reff, veff, rhi, k_hi * rhi + MIE_STEP_GROWTH * step, wl_lo, MIE_X_MAX);
    /* the radii can only be too many when step_x is given: the default step
     * sums at most MIE_X_MAX / (1/64) = 1.3e6 */
    double steps_hi = k_hi * (rhi - rlo) / step, steps_lo = k_lo * (rhi - rlo) / step;
    if (!(steps_hi <= MIE_MAX_RADII))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "step_x: %g would take %.3g steps a channel across radii %.4g..%.4g "
                         "um, more than %g (hours of solver time: the default 1/64 sums 7503 "
                         "radii for the default droplets in ~5 s)",
                         step, steps_hi, rlo, rhi, MIE_MAX_RADII);
    if (!(steps_lo >= MIE_MIN_STEPS)) {
        /* name what was given: step_x (a lower one always helps), else the one
         * of r_eff_um and v_eff that narrows the span more (it goes as
         * r_eff sqrt(v_eff) for narrow distributions) */
        const char *field = o->step_x != 0.0 ? "step_x"
                            : reff / CLS_MIE_DEFAULT_REFF_UM <= sqrt(veff / CLS_MIE_DEFAULT_VEFF)
                                ? "r_eff_um"
                                : "v_eff";
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "%s: the droplets (r_eff_um %g, v_eff %g: radii %.4g..%.4g um) span "
                         "only %.3g radius steps of %g in size parameter at %g nm, fewer than "
                         "the %g that sample them to ~1e-3: use a smaller step_x, or one radius "
                         "(radius_um)",
                         field, reff, veff, rlo, rhi, steps_lo, step, wl_hi, MIE_MIN_STEPS);
    }
    return CLS_OK;
}

cls_status cls__mie_table_compute(const cls_mie_options *opt, cls__mie_table *t,
                                  cls_mie_result *out)
{
    static const cls_mie_options defaults;
    if (!opt)
        opt = &defaults;
    memset(t, 0, sizeof *t);
    cls_status sc = check_table_options(opt);
    if (sc != CLS_OK)
        return sc;
    double t0 = cls__now();
    int cd[HALF_MAX];
    size_t h = half_grid(cd);
    double mu[HALF_MAX];
    for (size_t i = 0; i < h; ++i)
        mu[i] = cd[i] == 9000 ? 0.0 : cos(cd[i] / 100.0 * PI / 180.0);
    cls_status s = cls__mie_grid(&t->theta_deg, &t->n);
    if (s != CLS_OK)
        return s;
    t->val = malloc(3 * t->n * sizeof *t->val);
    double *pp = malloc(2 * h * sizeof *pp);
    if (!t->val || !pp) {
        free(pp);
        cls__mie_table_free(t);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "Mie: out of host memory");
    }
    cls_mie_result res;
    memset(&res, 0, sizeof res);
    for (int c = 0; c < 3; ++c) {
        cls__mie_dist d;
        memset(&d, 0, sizeof d);
        d.wavelength_nm = opt->wavelength_nm[c] == 0.0 ? default_wl[c] : opt->wavelength_nm[c];
        s = cls__water_index(d.wavelength_nm, &d.m_re, &d.m_im);
        if (s != CLS_OK)
            break;
        d.r_eff_um = opt->r_eff_um;
        d.v_eff = opt->v_eff;
        d.radius_um = opt->radius_um;
        d.step_x = opt->step_x;
        d.threads = opt->threads;
        cls__mie_dist_out o;
        s = cls__mie_dist_phase(&d, h, mu, pp, pp + h, &o);
        if (s != CLS_OK)
            break;
        for (size_t i = 0; i < h; ++i)
            t->val[3 * i + c] = pp[i];
        for (size_t i = 1; i < h; ++i)
            t->val[3 * (h - 1 + i) + c] = pp[h + (h - 1 - i)];
        res.wavelength_nm[c] = d.wavelength_nm;
        res.m_re[c] = d.m_re;
        res.m_im[c] = d.m_im;
        res.g[c] = o.g;
        res.q_ext[c] = o.q_ext;
        res.q_sca[c] = o.q_sca;
        res.albedo[c] = o.albedo;
        res.forward[c] = pp[0];
        res.radii[c] = o.radii;
        if (c == 0 || o.r_min_um < res.r_min_um)
            res.r_min_um = o.r_min_um;
        if (o.r_max_um > res.r_max_um)
            res.r_max_um = o.r_max_um;
    }
    free(pp);
    if (s != CLS_OK) {
        cls__mie_table_free(t);
        return s;
    }
    res.angles = t->n;
    res.seconds = cls__now() - t0;
    if (out)
        *out = res;
    return CLS_OK;
}

cls_status cls_mie_table_write(const cls_mie_options *opt, const char *path, cls_mie_result *out)
{
    static const cls_mie_options defaults;
    if (!opt)
        opt = &defaults;
    if (!path || !*path)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_mie_table_write: no output path");
    cls__mie_table t;
    cls_mie_result res;
    cls_status s = cls__mie_table_compute(opt, &t, &res);
    if (s != CLS_OK)
        return s;
    char *tmp = cls__temp_path(path);
    if (!tmp) {
        cls__mie_table_free(&t);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of host memory", path);
    }
    FILE *f = fopen(tmp, "w");
    if (!f) {
        int e = errno;
        cls__mie_table_free(&t);
        s = cls__fail(CLS_ERROR_IO, "%s: cannot create %s: %s", path, tmp, strerror(e));
        free(tmp);
        return s;
    }
    double step = opt->step_x == 0.0 ? CLS_MIE_DEFAULT_STEP_X : opt->step_x;
    fprintf(f, "theta_deg,r,g,b\n");
    fprintf(f, "# clscatter %d.%d Lorenz-Mie phase table: 4*pi*p(theta), relative to isotropic; "
               "integral of p over the sphere = 1\n",
            CLS_VERSION_MAJOR, CLS_VERSION_MINOR);
    if (opt->radius_um > 0.0)
        fprintf(f, "# droplets: monodisperse, radius_um=%.9g\n", opt->radius_um);
    else
        fprintf(f,
                "# droplets: gamma distribution (Hansen & Travis 1974) r_eff_um=%.9g v_eff=%.9g; "
                "radii %.6g..%.6g um, step %.6g in size parameter at the peak (x16 in the tails)\n",
                opt->r_eff_um == 0.0 ? CLS_MIE_DEFAULT_REFF_UM : opt->r_eff_um,
                opt->v_eff == 0.0 ? CLS_MIE_DEFAULT_VEFF : opt->v_eff, res.r_min_um,
                res.r_max_um, step);
    fprintf(f, "# water: Hale & Querry 1973, Appl. Opt. 12, 555 (25 C; n linear, k log-linear "
               "between 25 nm rows)\n");
    static const char names[3] = {'r', 'g', 'b'};
    for (int c = 0; c < 3; ++c)
        fprintf(f,
                "# channel %c: wavelength_nm=%.6g m=%.6f%+.4ei g=%.6f q_ext=%.6f albedo=%.9f "
                "forward=%.6g radii=%zu\n",
                names[c], res.wavelength_nm[c], res.m_re[c], res.m_im[c], res.g[c], res.q_ext[c],
                res.albedo[c], res.forward[c], res.radii[c]);
    fprintf(f, "# angles=%zu solver_seconds=%.3f\n", t.n, res.seconds);
    for (size_t i = 0; i < t.n; ++i)
        fprintf(f, "%.2f,%.9g,%.9g,%.9g\n", t.theta_deg[i], t.val[3 * i], t.val[3 * i + 1],
                t.val[3 * i + 2]);
    int bad = ferror(f);
    bad |= fclose(f) != 0;
    cls__mie_table_free(&t);
    if (bad) {
        remove(tmp);
        free(tmp);
        return cls__fail(CLS_ERROR_IO, "%s: write failed", path);
    }
    s = cls__commit_temp(tmp, path);
    if (s != CLS_OK)
        return s;
    if (out)
        *out = res;
    return CLS_OK;
}
