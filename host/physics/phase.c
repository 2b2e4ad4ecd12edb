/* Phase functions (§4, §6): Henyey-Greenstein, the HG + Draine fit to cloud
 * droplets (Jendersie and d'Eon 2023, "An Approximate Mie Scattering Function
 * for Fog and Cloud Rendering"), tabulated CSV files, and the tables the
 * kernels read. All values are relative to isotropic: 4 pi p(theta). */
#include "physics/phase.h"
#include "io/io.h"
#include "core/embedded.h"
#include "core/cache.h"

#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define PI 3.14159265358979323846

static double hg(double g, double c)
{
    double d = 1.0 + g * g - 2.0 * g * c;
    return (1.0 - g * g) / (d * sqrt(d)); /* 4 pi p_HG */
}

static double draine(double g, double alpha, double c)
{
    return hg(g, c) * (1.0 + alpha * c * c) / (1.0 + alpha * (1.0 + 2.0 * g * g) / 3.0);
}

/* Fitted parameters for droplet diameters 5-50 um (their Eq 4-7). */
static double hg_draine(double d_um, double c)
{
    double g_hg = exp(-0.0990567 / (d_um - 1.67154));
    double g_d = exp(-2.20679 / (d_um + 3.91029) - 0.428934);
    double alpha = exp(3.62489 - 8.29288 / (d_um + 5.52825));
    double w_d = exp(-0.599085 / (d_um - 0.641583) - 0.665888);
    return (1.0 - w_d) * hg(g_hg, c) + w_d * draine(g_d, alpha, c);
}







static void csv_eval(const cls__phase_csv *t, double theta, double out[3])
{
    size_t lo = 0, hi = t->n - 1;
    while (hi - lo > 1) {
        size_t mid = (lo + hi) / 2;
        if (t->theta[mid] <= theta)
            lo = mid;
        else
            hi = mid;
    }
    double u = (theta - t->theta[lo]) / (t->theta[hi] - t->theta[lo]);
    u = u < 0 ? 0 : u > 1 ? 1 : u;
    for (int c = 0; c < 3; ++c)
        out[c] = t->val[3 * lo + c] * (1 - u) + t->val[3 * hi + c] * u;
}

static void analytic_eval(const cls_phase *ph, double theta, double out[3])
{
    double c = cos(theta), v = 1.0;
    switch (ph->kind) {
    case CLS_PHASE_HG: v = hg(ph->g, c); break;
    case CLS_PHASE_DRAINE: v = hg_draine(ph->diameter_um, c); break;
    default: v = 1.0; break;
    }
    out[0] = out[1] = out[2] = v;
}

/* The library's default phase function is the Lorenz-Mie table of cumulus
 * droplets in assets/ (gamma distribution, r_eff 10 um, v_eff 0.1; 680, 550
 * and 440 nm), embedded at build time (core/embedded.h); parsed once, as it
 * is constant. */
static cls__phase_csv builtin;
static cls_status builtin_status;
static pthread_once_t builtin_once = PTHREAD_ONCE_INIT;

static void parse_builtin(void)
{
    builtin_status = cls__phase_parse_csv(cls_asset_sources[0], cls_asset_lengths[0],
                                          "built-in Mie table", &builtin);
}

/* The table of ph into t; *owned says whether t must be freed. */
static cls_status load_table(const cls_phase *ph, cls__phase_csv *t, int *owned)
{
    *owned = ph->kind == CLS_PHASE_TABLE;
    if (*owned)
        return cls__phase_read_csv(ph->path, t);
    pthread_once(&builtin_once, parse_builtin);
    if (builtin_status != CLS_OK)
        return cls__fail(builtin_status, "the built-in Mie table does not parse");
    *t = builtin;
    return CLS_OK;
}

static int is_table(const cls_phase *ph)
{
    return ph->kind == CLS_PHASE_TABLE || ph->kind == CLS_PHASE_DEFAULT;
}

cls_status cls_phase_eval(const cls_phase *ph, double theta, double out[3])
{
    if (!is_table(ph)) {
        analytic_eval(ph, theta, out);
        return CLS_OK;
    }
    cls__phase_csv t;
    int owned;
    cls_status s = load_table(ph, &t, &owned);
    if (s != CLS_OK)
        return s;
    csv_eval(&t, theta, out);
    if (owned)
        cls__phase_free_csv(&t);
    return CLS_OK;
}

double cls__phase_theta(int i)
{
    const int H = CLS_PHASE_N / 2;
    int k = i < H ? i : i - H;
    double x = (double)k / (H - 1);
    return acos(i < H ? 1.0 - x * x : -1.0 + x * x);
}

/* The base function on a fine grid in the kernels' two-sided mapping (by
 * cos theta): 0.005 degrees near 0 and 180, fine enough for the forward peak
 * of the narrowest fit (about 0.3 degrees wide) and the cone averages below. */
#define FINE_H 16384

static double fine_theta(int i)
{
    int k = i < FINE_H ? i : i - FINE_H;
    double x = (double)k / (FINE_H - 1);
    return acos(i < FINE_H ? 1.0 - x * x : -1.0 + x * x);
}

/* The fine samples in increasing angle: the forward half as stored, then the
 * backward half reversed (its first sample, 90 degrees, is the forward
 * half's last). */
static size_t fine_sorted(const double *fine, double *theta, double *val)
{
    size_t m = 0;
    for (int i = 0; i < FINE_H; ++i, ++m) {
        theta[m] = fine_theta(i);
        val[m] = fine[i];
    }
    for (int i = 2 * FINE_H - 2; i >= FINE_H; --i, ++m) {
        theta[m] = fine_theta(i);
        val[m] = fine[i];
    }
    return m;
}

/* The fine samples in increasing angle (fine_sorted) with their sines and
 * cosines, and the three channels' values. */
typedef struct fine_grid {
    size_t m;
    double *th, *sn, *cs, *val[3];
} fine_grid;

/* Rec. 709 luminance of three channels (the table's moment channel is the
 * luminance's, cls_shared.h). */
static double lum_of(const double v[3])
{
    return CLS_LUM_R * v[0] + CLS_LUM_G * v[1] + CLS_LUM_B * v[2];
}

/* Average of f over the spherical cap of half-angle alpha around a direction
 * at angle theta from the axis, as a 1-D integral over the angle t from the
 * axis: the directions at angle t inside the cap form an arc of azimuthal
 * extent 2 phi(t), so the average is int f(t) 2 phi(t) sin t dt over the same
 * integral of 1 (so that a constant is reproduced exactly). The trapezoid runs
 * over the fine samples, every one of them within 3 degrees of the two poles,
 * where the forward peak and the glory are narrower than any cone. The
 * weights depend on the angles only, so the three channels share them.
 * *perp gets the cap's first moment across its centre w: the mean over the
 * cap, weighted by f's luminance, of omega . e, e the unit vector
 * perpendicular to w towards the axis (0 on a pole). Over the arc at t, with
 * psi its azimuth from the plane of the axis and w, omega . e = sin theta
 * cos t - cos theta sin t cos psi, whose integral over the arc is
 * 2 phi sin theta cos t - 2 sin phi cos theta sin t. */
static void cone_average(const fine_grid *g, double theta, double alpha, double out[3],
                         double *perp)
{
    const double *th = g->th;
    const size_t m = g->m;
    /* the samples from the last one below theta - alpha to the first above theta + alpha */
    size_t l = 0, r = m - 1;
    while (r - l > 1) {
        size_t mid = (l + r) / 2;
        if (th[mid] < theta - alpha) l = mid; else r = mid;
    }
    const size_t a = l;
    l = 0;
    r = m - 1;
    while (r - l > 1) {
        size_t mid = (l + r) / 2;
        if (th[mid] <= theta + alpha) l = mid; else r = mid;
    }
    const size_t b = r;
    const double ct = cos(theta), st = sin(theta), ca = cos(alpha);
    const double pole = 3.0 * PI / 180.0;
    const size_t stride = (b - a) / 512 + 1;
    const double *f0 = g->val[0], *f1 = g->val[1], *f2 = g->val[2];
    double num[3] = {0, 0, 0}, den = 0, pw = 0, pf[3] = {0, 0, 0}, pt = 0;
    double mnum = 0, mden = 0, pe = 0; /* the luminance's perpendicular moment */
    for (size_t j = a;;) {
        double t = th[j], w, e = 0;
        if (st < 1e-12) { /* cap centred on a pole: whole rings */
            w = fabs(t - theta) <= alpha ? 2.0 * PI * g->sn[j] : 0.0;
        } else {
            double stt = g->sn[j], cphi = stt > 0 ? (ca - ct * g->cs[j]) / (st * stt) : 2.0;
            double phi = cphi >= 1 ? 0 : cphi <= -1 ? PI : acos(cphi);
            double sphi = cphi >= 1 || cphi <= -1 ? 0 : sqrt(1.0 - cphi * cphi);
            w = 2.0 * phi * stt;
            e = stt * (2.0 * phi * st * g->cs[j] - 2.0 * sphi * ct * stt);
        }
        const double fj[3] = {f0[j], f1[j], f2[j]};
        const double fl = lum_of(fj);
        if (j > a) {
            for (int c = 0; c < 3; ++c)
                num[c] += 0.5 * (t - pt) * (pw * pf[c] + w * fj[c]);
            den += 0.5 * (t - pt) * (pw + w);
            const double pfl = lum_of(pf);
            mnum += 0.5 * (t - pt) * (pe * pfl + e * fl);
            mden += 0.5 * (t - pt) * (pw * pfl + w * fl);
        }
        pw = w;
        pe = e;
        for (int c = 0; c < 3; ++c)
            pf[c] = fj[c];
        pt = t;
        if (j == b)
            break;
        size_t step = (t < pole || t > PI - pole) ? 1 : stride;
        j = j + step > b ? b : j + step;
    }
    for (int c = 0; c < 3; ++c)
        out[c] = den > 0 ? num[c] / den : g->val[c][a];
    *perp = mden > 0 ? fmax(-sin(alpha), fmin(mnum / mden, sin(alpha))) : 0.0;
}

/* How the kernels evaluate ph (CLS_PHASE_EVAL_*), and the HG g for the
 * analytic path (0 otherwise). The table is not read in CLS_PHASE_EVAL_HG. */
static int phase_eval_mode(const cls_phase *ph, float *g)
{
    *g = ph->kind == CLS_PHASE_HG ? (float)ph->g : 0.0f;
    return ph->kind == CLS_PHASE_HG && !ph->tabulate ? CLS_PHASE_EVAL_HG : CLS_PHASE_EVAL_TABLE;
}

/* Work shared out among threads in chunks of CHUNK items: fn(arg, i) for
 * every i < total. Each item is computed alone, so the result does not
 * depend on the threads. */
#define THREADS_MAX 8
#define CHUNK 16
typedef struct par_job {
    void (*fn)(void *arg, int i);
    void *arg;
    int total;
    atomic_int next; /* the first item not yet taken */
} par_job;

static void *par_worker(void *p)
{
    par_job *job = p;
    for (;;) {
        int e0 = atomic_fetch_add(&job->next, CHUNK);
        if (e0 >= job->total)
            return NULL;
        for (int e = e0; e < e0 + CHUNK && e < job->total; ++e)
            job->fn(job->arg, e);
    }
}

static void parallel_for(int total, void (*fn)(void *arg, int i), void *arg)
{
    par_job job = {fn, arg, total, 0};
    long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
    int nth = ncpu < 1 ? 1 : ncpu > THREADS_MAX ? THREADS_MAX : (int)ncpu;
    pthread_t tid[THREADS_MAX];
    int started[THREADS_MAX] = {0};
    for (int k = 1; k < nth; ++k)
        started[k] = pthread_create(&tid[k], NULL, par_worker, &job) == 0;
    par_worker(&job); /* and whatever threads could not start leave */
    for (int k = 1; k < nth; ++k)
        if (started[k])
            pthread_join(tid[k], NULL);
}

/* Block 0 of the table: the cone average of every entry. */
typedef struct cone_job {
    const fine_grid *g;
    float *table4;
} cone_job;

static void cone_entry(void *arg, int e)
{
    const cone_job *job = arg;
    const int l = e / CLS_PHASE_N, i = e % CLS_PHASE_N;
    double alpha = CLS_PHASE_CONE0 * ldexp(1.0, l), v[3], perp;
    cone_average(job->g, cls__phase_theta(i), alpha, v, &perp);
    float *out = job->table4 + (size_t)4 * e;
    for (int c = 0; c < 3; ++c)
        out[c] = (float)v[c];
    out[3] = (float)perp;
}

/* 1 - R of block r (cls_shared.h). */
double cls__phase_block_eps(int r)
{
    if (r <= 0)
        return 0.0;
    if (r >= CLS_PHASE_RLEVELS - 1)
        return 1.0;
    return (double)CLS_PHASE_EPS1 * pow((double)CLS_PHASE_EPSX, r - 1);
}

/* The blocks r >= 1 (cls_shared.h): the phase convolved with a cap of each
 * cone level and with the light of mean resultant R_r, by their Legendre
 * series,
 *     T(theta) = sum_l (2 l + 1) chi_l cap_l (chi_l / chi_0)^n P_l(cos theta),
 * n = ln R_r / ln(chi_1 / chi_0), chi_l = 1/2 int p P_l(mu) dmu over the fine
 * samples (trapezoid in theta), cap_l = (P_{l-1} - P_{l+1})(cos alpha) /
 * ((2 l + 1)(1 - cos alpha)). A block's series ends after its last term above
 * RL_TINY, at most RL_LMAX. */
#define RL_TINY 1e-6
#define RL_LMAX 4096
#define RL_BLOCKS (CLS_PHASE_RLEVELS - 2) /* the blocks with a series */
typedef struct rl_job {
    int lmax[RL_BLOCKS + 1];
    double *coef; /* [l][block][level][channel], (RL_LMAX + 1) x RL_BLOCKS x LEVELS x 3 */
    double *pcoef; /* [l][block][level]: the luminance's perpendicular moment */
    float *table4;
} rl_job;

#define RL_STRIDE (RL_BLOCKS * CLS_PHASE_LEVELS * 3)
#define RL_PSTRIDE (RL_BLOCKS * CLS_PHASE_LEVELS)

static void rl_entry(void *arg, int i)
{
    const rl_job *job = arg;
    const double th = cls__phase_theta(i), mu = cos(th), sn = sin(th);
    double acc[RL_STRIDE] = {0}, accp[RL_PSTRIDE] = {0};
    double p0 = 1.0, p1 = mu;
    int nb = RL_BLOCKS; /* blocks whose series reach l: lmax falls with the block */
    for (int l = 0; l <= job->lmax[0]; ++l) {
        const double pl = l == 0 ? 1.0 : l == 1 ? mu : p1;
        while (nb > 0 && job->lmax[nb - 1] < l)
            --nb;
        const double *cf = job->coef + (size_t)l * RL_STRIDE;
        for (int k = 0; k < nb * CLS_PHASE_LEVELS * 3; ++k)
            acc[k] += cf[k] * pl;
        if (l >= 1 && sn > 1e-9) { /* sin(theta) P_l'(mu) = l (P_{l-1} - mu P_l) / sin(theta) */
            const double dp = l * (p0 - mu * p1) / sn;
            const double *pc = job->pcoef + (size_t)l * RL_PSTRIDE;
            for (int k = 0; k < nb * CLS_PHASE_LEVELS; ++k)
                accp[k] += pc[k] * dp;
        }
        if (l >= 1) { /* P_{l+1} from P_l, P_{l-1} */
            double pn = ((2.0 * l + 1.0) * mu * p1 - l * p0) / (l + 1.0);
            p0 = p1;
            p1 = pn;
        }
    }
    for (int b = 0; b < RL_BLOCKS; ++b)
        for (int lv = 0; lv < CLS_PHASE_LEVELS; ++lv) {
            float *out = job->table4 +
                         4 * ((size_t)((b + 1) * CLS_PHASE_LEVELS + lv) * CLS_PHASE_N + i);
            const double *v = acc + (b * CLS_PHASE_LEVELS + lv) * 3;
            for (int c = 0; c < 3; ++c)
                out[c] = (float)(v[c] > 0.0 ? v[c] : 0.0); /* a convolution of positive functions */
            const double fl = lum_of(v);
            const double cap = sin(CLS_PHASE_CONE0 * ldexp(1.0, lv));
            const double m = fl > 0.0 ? accp[b * CLS_PHASE_LEVELS + lv] / fl : 0.0;
            out[3] = (float)fmax(-cap, fmin(m, cap));
        }
}

/* The moments chi_l (l <= lmax) of the fine samples, per channel: the
 * samples in MOMENT_PARTS parts (one a thread), each part's sums into its own
 * slot, the slots added in order, so the result does not depend on the
 * threads. */
#define MOMENT_PARTS 16
typedef struct moment_job {
    const fine_grid *g;
    int lmax;
    double *part; /* MOMENT_PARTS x (lmax + 1) x 3 */
} moment_job;

static void moment_part(void *arg, int k)
{
    const moment_job *job = arg;
    const fine_grid *g = job->g;
    const int lmax = job->lmax;
    double *chi = job->part + (size_t)k * (lmax + 1) * 3;
    const size_t j0 = g->m * (size_t)k / MOMENT_PARTS, j1 = g->m * (size_t)(k + 1) / MOMENT_PARTS;
    for (size_t j = j0; j < j1; ++j) {
        /* the trapezoid's weight of sample j in 1/2 int f sin(t) dt */
        double lo = j > 0 ? g->th[j - 1] : g->th[j], hi = j + 1 < g->m ? g->th[j + 1] : g->th[j];
        double w = 0.25 * (hi - lo) * g->sn[j];
        const double mu = g->cs[j], f[3] = {w * g->val[0][j], w * g->val[1][j], w * g->val[2][j]};
        double p0 = 1.0, p1 = mu;
        for (int l = 0; l <= lmax; ++l) {
            const double pl = l == 0 ? 1.0 : l == 1 ? mu : p1;
            for (int c = 0; c < 3; ++c)
                chi[3 * l + c] += f[c] * pl;
            if (l >= 1) {
                double pn = ((2.0 * l + 1.0) * mu * p1 - l * p0) / (l + 1.0);
                p0 = p1;
                p1 = pn;
            }
        }
    }
}

static cls_status moments(const fine_grid *g, int lmax, double *chi)
{
    const size_t per = (size_t)(lmax + 1) * 3;
    moment_job job = {g, lmax, calloc(MOMENT_PARTS * per, sizeof(double))};
    if (!job.part)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "phase table: out of host memory");
    parallel_for(MOMENT_PARTS, moment_part, &job);
    memset(chi, 0, per * sizeof *chi);
    for (int k = 0; k < MOMENT_PARTS; ++k)
        for (size_t e = 0; e < per; ++e)
            chi[e] += job.part[k * per + e];
    free(job.part);
    return CLS_OK;
}

/* The light's moments relative to chi_0 in block b >= 1: (chi_l / chi_0)^n,
 * n = ln R / ln(chi_1 / chi_0) (cls_shared.h). A phase function whose first
 * moment is not in (0, 1) (isotropic, or backward like HG with g < 0) has no
 * such family: its light is taken as an HG lobe of mean cosine R, moments
 * R^l, the same family for HG. */
static double light_moment(const double *chi, int b, int l, int c)
{
    const double R = 1.0 - cls__phase_block_eps(b);
    const double u = chi[3 * l + c] / chi[c], u1 = chi[3 + c] / chi[c];
    if (!(u1 > 1e-6 && u1 < 1.0))
        return pow(R, l);
    const double n = log(R) / log(u1);
    return u > 0.0 ? pow(u, n) : 0.0;
}

static cls_status r_blocks(const fine_grid *g, float *table4)
{
    rl_job job;
    const int lmax = RL_LMAX;
    double *chi = malloc((size_t)(lmax + 1) * 3 * sizeof *chi);
    job.coef = calloc((size_t)(lmax + 1) * RL_STRIDE, sizeof *job.coef);
    job.pcoef = calloc((size_t)(lmax + 1) * RL_PSTRIDE, sizeof *job.pcoef);
    double *caps = malloc((size_t)(lmax + 2) * sizeof *caps);
    /* the light's moments, [l][block][channel], once for every cone level */
    double *lm = malloc((size_t)(lmax + 1) * RL_BLOCKS * 3 * sizeof *lm);
    cls_status st = chi && job.coef && job.pcoef && caps && lm
                        ? moments(g, lmax, chi)
                        : cls__fail(CLS_ERROR_OUT_OF_MEMORY, "phase table: out of host memory");
    if (st != CLS_OK)
        goto done;
    for (int l = 0; l <= lmax; ++l)
        for (int b = 0; b < RL_BLOCKS; ++b)
            for (int c = 0; c < 3; ++c)
                lm[((size_t)l * RL_BLOCKS + b) * 3 + c] = light_moment(chi, b + 1, l, c);
    /* A block's series ends after its last term above RL_TINY (of a table
     * whose isotropic value is 1); blocks of smaller R end sooner. */
    for (int b = 0; b < RL_BLOCKS; ++b) {
        int last = 1;
        for (int l = 1; l <= lmax; ++l)
            for (int c = 0; c < 3; ++c)
                if ((2.0 * l + 1.0) * fabs(chi[3 * l + c]) * lm[((size_t)l * RL_BLOCKS + b) * 3 + c] >
                    RL_TINY)
                    last = l;
        job.lmax[b] = b > 0 && last > job.lmax[b - 1] ? job.lmax[b - 1] : last;
    }
    job.lmax[RL_BLOCKS] = -1;
    /* The cap's moments cap_l = (P_{l-1} - P_{l+1})(cos alpha) / ((2 l + 1)(1 - cos
     * alpha)) give the cap average of P_l(omega . L) as cap_l P_l(cos theta) and
     * the cap's first moment across its centre (cone_average) as
     * (cap_{l-1} - cap_{l+1}) / (2 l + 1) sin(theta) P_l'(cos theta) (the
     * Funk-Hecke theorem for the kernels 1 and mu on the cap, and the
     * recurrences of mu P_l and (1 - mu^2) P_l'). */
    for (int lv = 0; lv < CLS_PHASE_LEVELS; ++lv) {
        const double x = cos(CLS_PHASE_CONE0 * ldexp(1.0, lv)), omx = 1.0 - x;
        double q0 = 1.0, q1 = x; /* P_{l-1}, P_l at cos alpha */
        caps[0] = 1.0;
        for (int l = 1; l <= lmax + 1; ++l) {
            double q2 = ((2.0 * l + 1.0) * x * q1 - l * q0) / (l + 1.0);
            caps[l] = (q0 - q2) / ((2.0 * l + 1.0) * omx);
            q0 = q1;
            q1 = q2;
        }
        for (int l = 0; l <= lmax; ++l)
            for (int b = 0; b < RL_BLOCKS; ++b) {
                if (l > job.lmax[b])
                    break;
                const int k = b * CLS_PHASE_LEVELS + lv;
                double a[3];
                for (int c = 0; c < 3; ++c) {
                    a[c] = (2.0 * l + 1.0) * chi[3 * l + c] * lm[((size_t)l * RL_BLOCKS + b) * 3 + c];
                    job.coef[(size_t)l * RL_STRIDE + k * 3 + c] = a[c] * caps[l];
                }
                if (l >= 1)
                    job.pcoef[(size_t)l * RL_PSTRIDE + k] =
                        lum_of(a) * (caps[l - 1] - caps[l + 1]) / (2.0 * l + 1.0);
            }
    }
    job.table4 = table4;
    parallel_for(CLS_PHASE_N, rl_entry, &job);
    /* the last block, R = 0: isotropic light scatters isotropically */
    float *last = table4 + 4 * (size_t)(CLS_PHASE_RLEVELS - 1) * CLS_PHASE_LEVELS * CLS_PHASE_N;
    for (size_t e = 0; e < (size_t)CLS_PHASE_LEVELS * CLS_PHASE_N; ++e)
        for (int c = 0; c < 4; ++c)
            last[4 * e + c] = c < 3 ? (float)chi[c] : 0.0f;
done:
    free(lm);
    free(chi);
    free(job.coef);
    free(job.pcoef);
    free(caps);
    return st;
}

/* The table of ph into table4, from its source t (the table kinds; unread
 * for the analytic ones). */
static cls_status build_table(const cls_phase *ph, const cls__phase_csv *t, float *table4)
{
    const size_t nf = 2 * FINE_H;
    double *fine = malloc(3 * nf * sizeof *fine), *th = malloc(3 * nf * sizeof *th),
           *val = malloc(3 * nf * sizeof *val);
    if (!fine || !th || !val) {
        free(fine);
        free(th);
        free(val);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "phase table: out of host memory");
    }
    for (size_t i = 0; i < nf; ++i) {
        double v[3];
        if (is_table(ph))
            csv_eval(t, fine_theta((int)i), v);
        else
            analytic_eval(ph, fine_theta((int)i), v);
        for (int c = 0; c < 3; ++c)
            fine[c * nf + i] = v[c];
    }
    fine_grid g = {0, th, th + nf, th + 2 * nf, {val, val + nf, val + 2 * nf}};
    for (int c = 0; c < 3; ++c)
        g.m = fine_sorted(fine + c * nf, th, g.val[c]);
    for (size_t j = 0; j < g.m; ++j) {
        g.sn[j] = sin(th[j]);
        g.cs[j] = cos(th[j]);
    }
    cone_job job = {&g, table4};
    parallel_for(CLS_PHASE_LEVELS * CLS_PHASE_N, cone_entry, &job);
    cls_status st = r_blocks(&g, table4);
    free(th);
    free(val);
    free(fine);
    return st;
}

cls_status cls__phase_table(const cls_phase *ph, float *table4)
{
    cls__phase_csv t = {0};
    int owned = 0;
    if (is_table(ph)) {
        cls_status s = load_table(ph, &t, &owned);
        if (s != CLS_OK)
            return s;
    }
    cls_status s = build_table(ph, &t, table4);
    if (owned)
        cls__phase_free_csv(&t);
    return s;
}

/* Bump when the table's values would change for the same inputs: the fine
 * grid, the cone averaging, the evaluation of a kind, the table's layout. */
#define PHASE_TABLE_ALGORITHM 7

/* The text every input of the table is in: the format and the library, the
 * kernels' table shape, the fine grid and this code's revision, the host's
 * float layout, the kind and its parameters (a file's path is not an input,
 * its values are: two 64-bit hashes of them), so that an entry is used only
 * where computing would give the same bits. */
static void cache_key(const cls_phase *ph, const cls__phase_csv *t, char *key, size_t cap)
{
    char spec[64];
    if (ph->kind == CLS_PHASE_TABLE)
        snprintf(spec, sizeof spec, "table");
    else
        cls__phase_format(ph, spec, sizeof spec);
    char src[96] = "none";
    if (is_table(ph)) {
        uint64_t h[2];
        for (int k = 0; k < 2; ++k) {
            h[k] = CLS__HASH64_SEED + (uint64_t)k;
            h[k] = cls__hash64(h[k], &t->n, sizeof t->n);
            h[k] = cls__hash64(h[k], t->theta, t->n * sizeof *t->theta);
            h[k] = cls__hash64(h[k], t->val, 3 * t->n * sizeof *t->val);
        }
        snprintf(src, sizeof src, "%zu rows %016llx%016llx", t->n, (unsigned long long)h[0],
                 (unsigned long long)h[1]);
    }
    const float one = 1.0f;
    uint32_t one_bits;
    memcpy(&one_bits, &one, sizeof one_bits);
    snprintf(key, cap,
             "clscatter phase table\nlibrary %s\nalgorithm %d\nN %d\nlevels %d x %d\ncone0 %a\n"
             "closure %a %a\n"
             "fine %d\nfloat %zu %08x\nspec %s\nsource %s\n",
             CLS_VERSION, PHASE_TABLE_ALGORITHM, CLS_PHASE_N, CLS_PHASE_RLEVELS, CLS_PHASE_LEVELS,
             (double)CLS_PHASE_CONE0, (double)CLS_PHASE_EPS1, (double)CLS_PHASE_EPSX, FINE_H, sizeof(float), (unsigned)one_bits, spec, src);
}

/* The table of ph into table4: from the cache folder when it holds this
 * key's entry, else computed (and written there). ctx->phase_note says which. */
static cls_status cached_table(cls_context *ctx, const cls_phase *ph, float *table4)
{
    cls__phase_csv t = {0};
    int owned = 0;
    if (is_table(ph)) {
        cls_status s = load_table(ph, &t, &owned);
        if (s != CLS_OK)
            return s;
    }
    char key[512], why[1200] = "no cache", where[1200];
    cache_key(ph, &t, key, sizeof key);
    const char *dir = ctx->cache_dir;
    double t0 = cls__now();
    cls_status s = CLS_OK;
    if (*dir && cls__cache_load(dir, "phase", key, table4, CLS_PHASE_TABLE_BYTES, why, sizeof why)) {
        snprintf(ctx->phase_note, sizeof ctx->phase_note, "read from the cache %s", why);
    } else {
        s = build_table(ph, &t, table4);
        double secs = cls__now() - t0;
        if (s != CLS_OK)
            ctx->phase_note[0] = '\0';
        else if (!*dir)
            snprintf(ctx->phase_note, sizeof ctx->phase_note, "computed in %.2f s (no cache)", secs);
        else if (cls__cache_store(dir, "phase", key, table4, CLS_PHASE_TABLE_BYTES, where,
                                  sizeof where))
            snprintf(ctx->phase_note, sizeof ctx->phase_note,
                     "computed in %.2f s (%s), cached in %s", secs, why, where);
        else
            snprintf(ctx->phase_note, sizeof ctx->phase_note,
                     "computed in %.2f s (%s), not cached: %s", secs, why, where);
    }
    if (owned)
        cls__phase_free_csv(&t);
    return s;
}

/* The tables are also kept in the context, keyed by the phase's text form. */
cls_status cls__context_phase_table(cls_context *ctx, const cls_phase *ph, const float **out)
{
    char key[sizeof ctx->phase_key];
    cls__phase_format(ph, key, sizeof key);
    if (!ctx->phase_table || strcmp(key, ctx->phase_key) != 0) {
        if (!ctx->phase_table && !(ctx->phase_table = malloc(CLS_PHASE_TABLE_BYTES)))
            return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "phase table: out of host memory");
        ctx->phase_key[0] = '\0';
        cls_status s = cached_table(ctx, ph, ctx->phase_table);
        if (s != CLS_OK)
            return s;
        snprintf(ctx->phase_key, sizeof ctx->phase_key, "%s", key);
    }
    *out = ctx->phase_table;
    return CLS_OK;
}

void cls__phase_first_moment(const float *table4, int eval, float hg_g, float g1[3])
{
    if (eval == CLS_PHASE_EVAL_HG || !table4) {
        g1[0] = g1[1] = g1[2] = eval == CLS_PHASE_EVAL_HG ? hg_g : 0.0f;
        return;
    }
    /* chi_1 = 1/2 int p mu dmu over the sun's level, trapezoid in mu over the
     * entries in increasing mu: the backward half as stored, then the forward
     * half reversed */
    double m[3] = {0, 0, 0}, pm = -1.0, pv[3] = {0, 0, 0};
    for (int k = 0; k < CLS_PHASE_N; ++k) {
        const int i = k < CLS_PHASE_N / 2 ? CLS_PHASE_N / 2 + k : CLS_PHASE_N - 1 - k;
        const double mu = cos(cls__phase_theta(i));
        for (int c = 0; c < 3; ++c) {
            const double v = table4[4 * i + c] * mu;
            if (k > 0)
                m[c] += 0.25 * (mu - pm) * (v + pv[c]);
            pv[c] = v;
        }
        pm = mu;
    }
    for (int c = 0; c < 3; ++c)
        g1[c] = (float)m[c];
}

cls_status cls__context_phase_setup(cls_context *ctx, const cls_phase *ph, const float **table,
                                     int *eval, float *g)
{
    if (ph->kind == CLS_PHASE_HG && !(ph->g > -1.0 && ph->g < 1.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "phase: hg needs an anisotropy g with -1 < g < 1, not %g", ph->g);
    *eval = phase_eval_mode(ph, g);
    *table = NULL;
    return *eval == CLS_PHASE_EVAL_TABLE ? cls__context_phase_table(ctx, ph, table) : CLS_OK;
}
