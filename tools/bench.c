/* cls_bench: figures for the solve, the render and the scattering pass against a
 * straightforward multi-threaded O(n^2) C loop over all pairs (the kernel tests'
 * reference of the pass, tests/reference/, in double). It prints numbers
 * and never asserts timings; it only checks that the C loop and the kernel did
 * the same work (their Co must agree), because a comparison of different work is
 * worthless.
 *
 *   cls_bench [--bunny PATH.glb] [--repeats N] [--threads T] [--quick] [--pathtrace-only]
 *             [--phase-cost-only] [--phase-g G]
 *   cls_bench --e2e [--assets DIR] [--repeats N] [--no-exact]
 *             [--phase-cost-only] [--phase-g G] [--kernel [--dense]]
 *
 * Progress goes to stderr, the table to stdout. */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#ifndef CL_TARGET_OPENCL_VERSION
#define CL_TARGET_OPENCL_VERSION 120
#endif
#include "clscatter.h"
#include "core/core.h"
#include "device/device.h"
#include "io/io.h"
#include "physics/medium.h"
#include "physics/phase.h"
#include "reference.h"
#include "bench_e2e.h"

#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

/* The O(n^2) loop is timed on every k-th destination when the whole loop would
 * take longer than this (seconds; --cloop-budget), and scaled to all destinations. */
static double g_cloop_budget = 45.0;
/* Agreement of the C loop with the kernel: relative, with an absolute floor. */
#define AGREE_REL 1e-3
#define AGREE_ABS 1e-6

/* ------------------------------------------------------------------ helpers */

static void progress(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("cls_bench: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static void die(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("cls_bench: error: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    exit(1);
}

static void check(cls_status s, const char *what)
{
    if (s != CLS_OK)
        die("%s: %s (%s)", what, cls_last_error()[0] ? cls_last_error() : "no message",
            cls_status_string(s));
}

static void *xmalloc(size_t bytes)
{
    void *p = malloc(bytes ? bytes : 1);
    if (!p)
        die("out of host memory (%zu bytes)", bytes);
    return p;
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *v, int n)
{
    qsort(v, (size_t)n, sizeof *v, cmp_d);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static double peak_rss_mib(void)
{
    struct rusage ru;
    if (getrusage(RUSAGE_SELF, &ru) != 0)
        return -1;
    return ru.ru_maxrss / 1024.0; /* Linux: kilobytes */
}

/* ------------------------------------------------- the reference O(n^2) loop */

/* The loop is the kernel test's reference of the pass (tests/reference/,
 * ref_scatter_point): the maths of kernels/scatter.cl in double, every source
 * tested against the cutoff. */
typedef struct cloop_job {
    ref_pass pass;            /* the points, the table and the pass parameters */
    const int *dst;           /* the destinations to compute */
    int ndst;
    atomic_int next;          /* next chunk of dst */
    float *co4, *lsum4;       /* outputs, indexed by point */
    uint32_t *pairs;
} cloop_job;

/* One destination, stored in float like the kernel's output. */
static void cloop_dst(const cloop_job *j, int di)
{
    double co[3], lsum[4];
    uint32_t pairs = ref_scatter_point(&j->pass, di, co, lsum, NULL);
    float *o = j->co4 + 4 * (size_t)di, *l = j->lsum4 + 4 * (size_t)di;
    o[0] = (float)co[0], o[1] = (float)co[1], o[2] = (float)co[2], o[3] = 0.0f;
    l[0] = (float)lsum[0], l[1] = (float)lsum[1], l[2] = (float)lsum[2], l[3] = (float)lsum[3];
    j->pairs[di] = pairs;
}

#define CLOOP_CHUNK 8

static void *cloop_thread(void *arg)
{
    cloop_job *j = arg;
    for (;;) {
        int b = atomic_fetch_add(&j->next, CLOOP_CHUNK);
        if (b >= j->ndst)
            break;
        int e = b + CLOOP_CHUNK < j->ndst ? b + CLOOP_CHUNK : j->ndst;
        for (int k = b; k < e; ++k)
            cloop_dst(j, j->dst[k]);
    }
    return NULL;
}

/* Runs the loop over j->dst with `threads` threads; returns the wall seconds. */
static double cloop_run(cloop_job *j, int threads)
{
    pthread_t *tid = xmalloc(sizeof *tid * (size_t)threads);
    atomic_store(&j->next, 0);
    double t0 = cls__now();
    int started = 0;
    for (; started < threads; ++started)
        if (pthread_create(&tid[started], NULL, cloop_thread, j) != 0)
            break;
    if (started == 0)
        die("could not start a thread for the C loop");
    for (int k = 0; k < started; ++k)
        pthread_join(tid[k], NULL);
    double t = cls__now() - t0;
    free(tid);
    return t;
}

/* Every k-th destination, starting at `first`. */
static int stride_list(int n, int k, int first, int *out)
{
    int m = 0;
    for (int i = first; i < n; i += k)
        out[m++] = i;
    return m;
}

/* ------------------------------------------------------------------ a case */

/* The input of a first scattering pass over pts (solved for the direct light
 * here): float4 positions and D, L = the sun's direction and R = 1, and the
 * direct light Cd as the light to scatter. The three arrays are malloc'd. */
static void first_pass_input(cls_context *ctx, cls_points *pts, float **pos4_out,
                             float **lr4_out, float **c4_out)
{
    cls_solve_options dopt = {0};
    dopt.passes = CLS_PASSES_NONE;
    check(cls_solve(ctx, pts, &dopt, NULL), "cls_solve (direct light only)");
    const int n = (int)cls_points_count(pts);
    cls_points_view v;
    cls_points_get_view(pts, &v);
    float *pos4 = xmalloc((size_t)n * 16), *lr4 = xmalloc((size_t)n * 16);
    float *c4 = xmalloc((size_t)n * 16);
    for (int i = 0; i < n; ++i) {
        for (int k = 0; k < 3; ++k) {
            pos4[4 * i + k] = v.p[3 * i + k];
            lr4[4 * i + k] = (float)pts->sun_dir[k];
            c4[4 * i + k] = v.cd[3 * i + k];
        }
        pos4[4 * i + 3] = v.d[i];
        lr4[4 * i + 3] = 1.0f; /* R = 1 for the first pass */
        c4[4 * i + 3] = 0.0f;
    }
    *pos4_out = pos4;
    *lr4_out = lr4;
    *c4_out = c4;
}

typedef struct case_result {
    char name[64];
    int rel_den;              /* spacing = largest extent / rel_den */
    double h;
    size_t points;
    double inter, s_pass, inter_s, kernel_s, render_s;
    double dev_mib, rss_mib;
    double cloop_s, ratio, max_rel_co, max_rel_lsum, max_co;
    int cloop_k, cloop_ndst, cloop_reps;
    double kernel_pairs_sel, cloop_pairs_sel, kernel_pairs_all;
    double cutoff;
    size_t cells;
    int agree;
} case_result;

/* max |a - b| / max(|a|, |b|, AGREE_ABS / AGREE_REL) over the destinations:
 * the relative difference, with values below the absolute floor compared
 * absolutely, so that it exceeds AGREE_REL exactly when |a - b| exceeds both
 * AGREE_REL |a| and AGREE_ABS. `comp` floats of each 4; NaN propagates. */
static double max_rel_diff(const float *a4, const float *b4, const int *dst, int ndst, int comp,
                           double *max_abs_b)
{
    double m = 0, mb = 0;
    for (int q = 0; q < ndst; ++q) {
        size_t i = (size_t)dst[q];
        for (int k = 0; k < comp; ++k) {
            double a = a4[4 * i + k], b = b4[4 * i + k];
            double r = fabs(a - b) / fmax(fmax(fabs(a), fabs(b)), AGREE_ABS / AGREE_REL);
            if (!(r <= m))
                m = r;
            mb = fmax(mb, fabs(b));
        }
    }
    if (max_abs_b)
        *max_abs_b = mb;
    return m;
}

static void run_case(cls_context *ctx, const cls_scene *scene, const char *name, int rel_den,
                     int repeats, int threads, case_result *res)
{
    memset(res, 0, sizeof *res);
    snprintf(res->name, sizeof res->name, "%s", name);
    res->rel_den = rel_den;

    progress("%s 1/%d: creating points", name, rel_den);
    cls_points_options popt = {0};
    popt.spacing_rel = 1.0 / rel_den;
    cls_points *pts = NULL;
    check(cls_points_create(scene, &popt, &pts), "cls_points_create");
    const int n = (int)cls_points_count(pts);
    res->points = (size_t)n;
    res->h = cls_points_spacing(pts);
    progress("%s 1/%d: %d points, spacing %g", name, rel_den, n, res->h);

    /* The direct light: the input of the first pass. */
    float *pos4, *lr4, *c4;
    first_pass_input(ctx, pts, &pos4, &lr4, &c4);

    /* The pass parameters of a default solve. */
    cls_solve_options sopt = {0};
    sopt.passes = 4;
    cls_pass_params pp;
    double rc;
    check(cls__solve_settings(pts, &sopt, &pp, &rc), "pass settings");
    pp.reach = 1;
    res->cutoff = rc;
    float *table = xmalloc(CLS_PHASE_TABLE_BYTES);
    check(cls__phase_table(&sopt.phase, table), "phase table");

    /* One kernel pass on the same input (the kernel's seconds alone). */
    float *kco = xmalloc((size_t)n * 16), *kls = xmalloc((size_t)n * 16);
    uint32_t *kpairs = xmalloc((size_t)n * 4);
    double *tv = xmalloc(sizeof(double) * (size_t)(repeats > 0 ? repeats : 1));
    for (int r = 0; r < repeats; ++r) {
        progress("%s 1/%d: kernel pass %d/%d", name, rel_den, r + 1, repeats);
        check(cls__scatter_pass_host(ctx, n, pos4, lr4, c4, &pp, fmax(rc, res->h), table, kco,
                                     kls, kpairs, &tv[r]),
              "kernel pass (cls__scatter_pass_host)");
    }
    res->kernel_s = median(tv, repeats);
    for (int i = 0; i < n; ++i)
        res->kernel_pairs_all += kpairs[i];

    /* The full solve. */
    double dev = 0, inter = 0;
    for (int r = 0; r < repeats; ++r) {
        progress("%s 1/%d: solve (4 passes) %d/%d", name, rel_den, r + 1, repeats);
        cls_solve_stats st;
        check(cls_solve(ctx, pts, &sopt, &st), "cls_solve");
        tv[r] = st.seconds_per_pass;
        inter = st.interactions_per_pass;
        res->cells = st.cells;
        dev = fmax(dev, (double)st.device_bytes);
    }
    res->s_pass = median(tv, repeats);
    res->inter = inter;
    res->inter_s = res->s_pass > 0 ? inter / res->s_pass : 0;

    /* The render. */
    for (int r = 0; r < repeats; ++r) {
        progress("%s 1/%d: render 640x480 %d/%d", name, rel_den, r + 1, repeats);
        cls_render_options ropt = {0};
        ropt.width = 640;
        ropt.height = 480;
        cls_image *img = NULL;
        cls_render_stats rs;
        check(cls_render(ctx, pts, &ropt, &img, &rs), "cls_render");
        cls_image_destroy(img);
        tv[r] = rs.seconds_resample + rs.seconds_march;
        dev = fmax(dev, (double)rs.device_bytes);
    }
    res->render_s = median(tv, repeats);
    res->dev_mib = dev / (1024.0 * 1024.0);

    /* The O(n^2) C loop: a probe on a few destinations sizes the timed run. */
    float *cco = xmalloc((size_t)n * 16), *clsum = xmalloc((size_t)n * 16);
    uint32_t *cpairs = xmalloc((size_t)n * 4);
    int *dst = xmalloc(sizeof(int) * (size_t)n);
    cloop_job job = {.pass = {n, pos4, lr4, c4, table, &pp}, .dst = dst, .co4 = cco,
                     .lsum4 = clsum, .pairs = cpairs};
    int kprobe = n / (64 * threads) > 1 ? n / (64 * threads) : 1;
    job.ndst = stride_list(n, kprobe, kprobe / 2, dst);
    progress("%s 1/%d: C loop probe on %d destinations", name, rel_den, job.ndst);
    double tprobe = cloop_run(&job, threads);
    double est = tprobe * (double)n / job.ndst;
    int k = (int)ceil(est / g_cloop_budget);
    if (k < 1)
        k = 1;
    int reps = est * repeats <= g_cloop_budget / 3 ? repeats : 1; /* median of N if fast */
    job.ndst = stride_list(n, k, 0, dst);
    progress("%s 1/%d: C loop over %d destinations x %d sources (all: about %.1f s; "
             "this: %d run(s) of about %.1f s)", name, rel_den, job.ndst, n, est, reps, est / k);
    for (int r = 0; r < reps; ++r)
        tv[r] = cloop_run(&job, threads);
    double tc = median(tv, reps);
    res->cloop_s = tc * (double)n / job.ndst;
    res->cloop_k = k;
    res->cloop_ndst = job.ndst;
    res->cloop_reps = reps;
    res->ratio = res->kernel_s > 0 ? res->cloop_s / res->kernel_s : 0;
    res->max_rel_co = max_rel_diff(cco, kco, dst, job.ndst, 3, &res->max_co);
    res->max_rel_lsum = max_rel_diff(clsum, kls, dst, job.ndst, 4, NULL);
    for (int q = 0; q < job.ndst; ++q) {
        res->cloop_pairs_sel += cpairs[dst[q]];
        res->kernel_pairs_sel += kpairs[dst[q]];
    }
    res->agree = res->max_rel_co <= AGREE_REL;
    if (!res->agree) {
        /* Say where: the worst destination and both values. */
        double worst = -1;
        int wi = -1, wk = 0;
        for (int q = 0; q < job.ndst; ++q)
            for (int c = 0; c < 3; ++c) {
                size_t i = (size_t)dst[q];
                double a = cco[4 * i + c], b = kco[4 * i + c], diff = fabs(a - b);
                double r = diff / fmax(fmax(fabs(a), fabs(b)), AGREE_ABS / AGREE_REL);
                if (!(r <= worst)) {
                    worst = r;
                    wi = (int)i;
                    wk = c;
                }
            }
        if (wi >= 0)
            progress("%s 1/%d: worst Co[%d].%c: C loop %.9g, kernel %.9g (pairs %u vs %u)",
                     name, rel_den, wi, "rgb"[wk], cco[4 * (size_t)wi + wk],
                     kco[4 * (size_t)wi + wk], cpairs[wi], kpairs[wi]);
    }
    res->rss_mib = peak_rss_mib();

    free(dst);
    free(cpairs);
    free(clsum);
    free(cco);
    free(tv);
    free(kpairs);
    free(kls);
    free(kco);
    free(table);
    free(c4);
    free(lr4);
    free(pos4);
    cls_points_destroy(pts);
}

/* Compiles every kernel once (PoCL builds work-group functions on first use),
 * so that no timed run pays for it. */
static void warm_up(cls_context *ctx)
{
    progress("warm-up (kernel compilation)");
    cls_scene *scene = NULL;
    check(cls_scene_create(&scene), "cls_scene_create");
    check(cls_scene_add_default_cloud(scene), "cls_scene_add_default_cloud");
    cls_points_options popt = {0};
    popt.spacing_rel = 1.0 / 10;
    cls_points *pts = NULL;
    check(cls_points_create(scene, &popt, &pts), "cls_points_create (warm-up)");
    cls_solve_options sopt = {0};
    sopt.passes = 1;
    check(cls_solve(ctx, pts, &sopt, NULL), "cls_solve (warm-up)");
    cls_render_options ropt = {0};
    ropt.width = 640;
    ropt.height = 480;
    cls_image *img = NULL;
    check(cls_render(ctx, pts, &ropt, &img, NULL), "cls_render (warm-up)");
    cls_image_destroy(img);
    cls_points_destroy(pts);
    cls_scene_destroy(scene);
}

/* ----------------------------------------- HG formula against the table */

/* The cost of the phase lookup: the same cloud and the same HG g with the
 * kernels reading the cone-averaged table (hg-table:G) and evaluating the HG
 * formula (hg:G), interleaved run by run so that drift of a shared machine
 * hits both alike. Three figures a path: one scattering pass alone on the
 * direct light (cls__scatter_pass_host), the s/pass of a full solve (4 passes,
 * scatter + update) and the march of a 640x480 render of the same solved
 * points (resample excluded: it reads no phase function). */
static void phase_cost_report(cls_context *ctx, const cls_scene *scene, int rel_den, int repeats,
                              double g)
{
    const int reps = repeats < 5 ? 5 : repeats;
    cls_points_options popt = {0};
    popt.spacing_rel = 1.0 / rel_den;
    cls_points *pts = NULL;
    check(cls_points_create(scene, &popt, &pts), "cls_points_create");
    const int n = (int)cls_points_count(pts);
    const double h = cls_points_spacing(pts);
    float *pos4, *lr4, *c4;
    first_pass_input(ctx, pts, &pos4, &lr4, &c4);
    float *co4 = xmalloc((size_t)n * 16), *ls4 = xmalloc((size_t)n * 16);
    uint32_t *pairs = xmalloc((size_t)n * 4);
    char spec[2][48];
    snprintf(spec[0], sizeof spec[0], "hg-table:%g", g);
    snprintf(spec[1], sizeof spec[1], "hg:%g", g);
    cls_phase ph[2];
    for (int k = 0; k < 2; ++k)
        check(cls_phase_parse(spec[k], &ph[k]), "cls_phase_parse");
    float *table = xmalloc(CLS_PHASE_TABLE_BYTES);
    check(cls__phase_table(&ph[0], table), "phase table");
    double *tk[2], *ts[2], *tr[2], total[2] = {0, 0};
    for (int k = 0; k < 2; ++k) {
        tk[k] = xmalloc(sizeof(double) * (size_t)reps);
        ts[k] = xmalloc(sizeof(double) * (size_t)reps);
        tr[k] = xmalloc(sizeof(double) * (size_t)reps);
    }
    cls_solve_options sopt = {0};
    sopt.passes = 4;
    cls_pass_params pp;
    double rc;
    check(cls__solve_settings(pts, &sopt, &pp, &rc), "pass settings");
    pp.reach = 1;
    for (int r = 0; r < reps; ++r)
        for (int k = 0; k < 2; ++k) {
            progress("phase cost 1/%d: %s, run %d/%d", rel_den, spec[k], r + 1, reps);
            pp.phase_eval = k ? CLS_PHASE_EVAL_HG : CLS_PHASE_EVAL_TABLE;
            pp.hg_g = (float)g;
            check(cls__scatter_pass_host(ctx, n, pos4, lr4, c4, &pp, fmax(rc, h), table, co4, ls4,
                                         pairs, &tk[k][r]),
                  "kernel pass (cls__scatter_pass_host)");
            if (r == 0)
                for (int i = 0; i < n; ++i)
                    total[k] += co4[4 * i] + co4[4 * i + 1] + co4[4 * i + 2];
            sopt.phase = ph[k];
            cls_solve_stats st;
            check(cls_solve(ctx, pts, &sopt, &st), "cls_solve");
            ts[k][r] = st.seconds_per_pass;
        }
    /* Render the same solved points both ways: only the march's phase differs. */
    sopt.phase = ph[0];
    check(cls_solve(ctx, pts, &sopt, NULL), "cls_solve");
    for (int r = 0; r < reps; ++r)
        for (int k = 0; k < 2; ++k) {
            cls_render_options ropt = {0};
            ropt.width = 640;
            ropt.height = 480;
            ropt.phase = ph[k];
            cls_image *img = NULL;
            cls_render_stats rs;
            check(cls_render(ctx, pts, &ropt, &img, &rs), "cls_render");
            cls_image_destroy(img);
            tr[k][r] = rs.seconds_march;
        }
    double mk[2], ms[2], mr[2];
    for (int k = 0; k < 2; ++k) {
        mk[k] = median(tk[k], reps);
        ms[k] = median(ts[k], reps);
        mr[k] = median(tr[k], reps);
    }
    printf("\nPhase lookup cost: the default cloud at 1/%d (%d points), HG g = %g, medians of %d "
           "interleaved runs\n", rel_den, n, g, reps);
    printf("%-34s %14s %14s %18s\n", "", "table s", "formula s", "table / formula");
    printf("%-34s %14.4f %14.4f %18.3f\n", "scattering pass alone (kernel)", mk[0], mk[1],
           mk[0] / mk[1]);
    printf("%-34s %14.4f %14.4f %18.3f\n", "solve s/pass (4 passes, + update)", ms[0], ms[1],
           ms[0] / ms[1]);
    printf("%-34s %14.4f %14.4f %18.3f\n", "render march 640x480", mr[0], mr[1], mr[0] / mr[1]);
    printf("(first pass total Co: table %.6g, formula %.6g, relative difference %.3g)\n",
           total[0], total[1], fabs(total[1] - total[0]) / total[0]);
    for (int k = 0; k < 2; ++k) {
        free(tk[k]);
        free(ts[k]);
        free(tr[k]);
    }
    free(table);
    free(pos4);
    free(lr4);
    free(c4);
    free(co4);
    free(ls4);
    free(pairs);
    cls_points_destroy(pts);
}

/* ------------------------------------------------ far field: scaling in N */

/* Seconds per pass against the number of points on the built-in cloud: the
 * spacing set so that N is about 10k, 30k, 100k, 300k, 1M (up to max_n),
 * each solved with `passes` passes (median of `repeats` solves of seconds per
 * pass), far field on; the exact gather beside it while N <= exact_max. The
 * exponent is the least-squares slope of log s/pass against log N. */
static void scaling_report(cls_context *ctx, const cls_scene *cloud, int repeats, double max_n,
                           double exact_max, int passes)
{
    const double targets[] = {1e4, 3e4, 1e5, 3e5, 1e6};
    printf("\nFar field scaling (built-in cloud, %d pass%s a solve, median of %d; exact gather "
           "while N <= %.0f):\n", passes, passes > 1 ? "es" : "", repeats, exact_max);
    printf("%8s %9s %10s %10s %10s %7s %9s %10s %10s %10s\n", "points", "h", "s/pass", "near/pt",
           "far/pt", "levels", "pyr B/pt", "dev B/pt", "exact s", "exact/pt");
    {
        /* warm_up's cloud needs no far field: compile its kernels here */
        progress("scaling: warm-up of the far field's kernels");
        cls_points_options popt = {0};
        popt.spacing_rel = 1.0 / 32;
        cls_points *pts = NULL;
        check(cls_points_create(cloud, &popt, &pts), "cls_points_create (warm-up)");
        cls_solve_options so = {0};
        so.passes = 1;
        cls_solve_stats st;
        check(cls_solve(ctx, pts, &so, &st), "cls_solve (warm-up)");
        if (!st.far_field_used)
            die("scaling: the warm-up solve did not use the far field");
        cls_points_destroy(pts);
    }
    double lx[5], ly[5];
    int m = 0;
    double *tv = xmalloc(sizeof(double) * (size_t)repeats);
    for (int t = 0; t < 5 && targets[t] <= max_n * 1.0001; ++t) {
        /* N ~ 4950 (den / 32)^3 on this cloud; corrected once by the count seen */
        double den = 32.0 * cbrt(targets[t] / 4950.0);
        cls_points *pts = NULL;
        for (int it = 0; it < 2; ++it) {
            cls_points_options popt = {0};
            popt.spacing_rel = 1.0 / den;
            cls_points_destroy(pts);
            pts = NULL;
            progress("scaling: points at spacing 1/%.1f", den);
            check(cls_points_create(cloud, &popt, &pts), "cls_points_create (scaling)");
            den *= cbrt(targets[t] / (double)cls_points_count(pts));
        }
        const double n = (double)cls_points_count(pts);
        cls_solve_stats st = {0}, ex = {0};
        for (int r = 0; r < repeats; ++r) {
            progress("scaling: %.0f points, far field, solve %d/%d", n, r + 1, repeats);
            cls_solve_options so = {0};
            so.passes = passes;
            check(cls_solve(ctx, pts, &so, &st), "cls_solve (far field)");
            tv[r] = st.seconds_per_pass;
        }
        double sp = median(tv, repeats), se = 0;
        if (n <= exact_max) {
            for (int r = 0; r < repeats; ++r) {
                progress("scaling: %.0f points, exact gather, solve %d/%d", n, r + 1, repeats);
                cls_solve_options so = {0};
                so.passes = passes;
                so.far_field = CLS_FAR_FIELD_OFF;
                check(cls_solve(ctx, pts, &so, &ex), "cls_solve (exact)");
                tv[r] = ex.seconds_per_pass;
            }
            se = median(tv, repeats);
        }
        char es[16] = "-", ep[16] = "-";
        if (se > 0) {
            snprintf(es, sizeof es, "%.3f", se);
            snprintf(ep, sizeof ep, "%.0f", ex.interactions_per_pass / n);
        }
        printf("%8.0f %9.5f %10.3f %10.0f %10.0f %7d %9.1f %10.1f %10s %10s\n", n,
               cls_points_spacing(pts), sp, st.interactions_per_pass / n,
               st.far_interactions_per_pass / n, st.far_levels,
               (double)st.far_device_bytes / n, (double)st.device_bytes / n, es, ep);
        fflush(stdout);
        lx[m] = log(n);
        ly[m] = log(sp);
        ++m;
        cls_points_destroy(pts);
    }
    free(tv);
    if (m >= 2) {
        double mx = 0, my = 0, sxx = 0, sxy = 0;
        for (int i = 0; i < m; ++i) {
            mx += lx[i] / m;
            my += ly[i] / m;
        }
        for (int i = 0; i < m; ++i) {
            sxx += (lx[i] - mx) * (lx[i] - mx);
            sxy += (lx[i] - mx) * (ly[i] - my);
        }
        printf("seconds per pass grow as N^%.3f (least squares over %d sizes, %.0f to %.0f "
               "points; target <= 1.2)\n", sxy / sxx, m, exp(lx[0]), exp(lx[m - 1]));
    }
    printf("near/pt: exact pairs a point in the near block; far/pt: groups a point gathers; "
           "pyr B/pt: device bytes of the far field's pyramid and lookups a point; dev B/pt: "
           "peak device bytes of the whole solve a point\n");
}

/* ------------------------------------------------ kernel throughput */

/* Floating-point operations of one pair in the `orders` pass with the phase
 * table (kernels/scatter.cl, scatter_pair), counted from its source with an
 * FMA as 2 and a compare, select, min/max, conversion, sqrt or division as 1:
 * offset and d^2 8, sqrt 1, Eq 3's exponent 3 and exp2 18, the masks and
 * 1/d 6, the direction 3 and its cosine 7, log2 of d^2 20, the cone level 5,
 * the table index and blend factors 11, the two-level, two-sample blend of
 * rgb 18, isotropic fallback 3, the weight 3, the transfer 12, Co 3, the
 * luminance 5, Lsum 7: about 130 (integer index arithmetic not counted).
 * The kernel also spends them on the candidate pairs that the cutoff, eps
 * or an idle lane then mask, so the fraction of this peak that useful pairs
 * reach understates how busy the arithmetic is. */
#define KERNEL_FLOPS_PAIR 130.0
/* Two Zen 3 cores at AVX2 + FMA: 2 cores x 2 FMA pipes x 8 lanes x 2 flops x
 * 2.45 GHz (the clock the machine's cores sustain under this load). */
#define PEAK_GFLOPS 157.0

typedef struct kernel_case {
    const char *name;
    double h, rc, cell;
    int n, reach;
    double pairs, s_kernel, cpu_kernel, s_cloop, cpu_cloop, cloop_pairs, max_rel_co, max_rel_ls;
} kernel_case;

/* CPU seconds of the whole process (PoCL's worker threads included). */
static double cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* One pass's input from `pts`: the direct light Cd to scatter, with L = the
 * sun and R = 1 (the first pass) or, with `later`, L and R of a solve of 3
 * passes (the light's spread of later passes, where R < 1 widens the cone). */
static void kernel_input(cls_context *ctx, cls_points *pts, int later, float **pos4,
                         float **lr4, float **c4)
{
    first_pass_input(ctx, pts, pos4, lr4, c4);
    if (!later)
        return;
    cls_solve_options so = {0};
    so.passes = 3;
    check(cls_solve(ctx, pts, &so, NULL), "cls_solve (3 passes, for L and R)");
    cls_points_view v;
    cls_points_get_view(pts, &v);
    for (size_t i = 0; i < v.n; ++i) {
        for (int k = 0; k < 3; ++k)
            (*lr4)[4 * i + k] = v.l[3 * i + k];
        (*lr4)[4 * i + 3] = v.r[i];
    }
}

static void kernel_case_run(cls_context *ctx, const cls_scene *scene, double spacing_scale,
                            int later, int repeats, int threads, kernel_case *kc)
{
    cls_points_options popt = {0};
    cls_points *pts = NULL;
    if (spacing_scale != 1.0) {
        check(cls_points_create(scene, &popt, &pts), "cls_points_create");
        popt.spacing = cls_points_spacing(pts) * spacing_scale;
        cls_points_destroy(pts);
        pts = NULL;
    }
    check(cls_points_create(scene, &popt, &pts), "cls_points_create");
    const int n = (int)cls_points_count(pts);
    kc->n = n;
    kc->h = cls_points_spacing(pts);
    float *pos4, *lr4, *c4;
    kernel_input(ctx, pts, later, &pos4, &lr4, &c4);
    cls_solve_options sopt = {0};
    cls_pass_params pp;
    check(cls__solve_settings(pts, &sopt, &pp, &kc->rc), "pass settings");
    float *table = xmalloc(CLS_PHASE_TABLE_BYTES);
    check(cls__phase_table(&sopt.phase, table), "phase table");
    /* the solve's binning (stages/solve.c, bin_points): cells of r_c / 2, at
     * least 2.5 spacings */
    kc->cell = fmax(kc->rc / 2, 2.5 * kc->h);
    pp.reach = (cls_int)ceil(kc->rc / kc->cell - 1e-6);
    if (pp.reach < 1)
        pp.reach = 1;
    kc->reach = pp.reach;
    float *kco = xmalloc((size_t)n * 16), *kls = xmalloc((size_t)n * 16);
    uint32_t *kp = xmalloc((size_t)n * 4);
    double *tv = xmalloc(sizeof(double) * (size_t)repeats);
    double *tc = xmalloc(sizeof(double) * (size_t)repeats);
    for (int r = 0; r < repeats; ++r) {
        progress("kernel %s: pass %d/%d", kc->name, r + 1, repeats);
        double c0 = cpu_now();
        check(cls__scatter_pass_host(ctx, n, pos4, lr4, c4, &pp, kc->cell, table, kco, kls, kp,
                                     &tv[r]),
              "kernel pass (cls__scatter_pass_host)");
        tc[r] = cpu_now() - c0;
    }
    kc->s_kernel = median(tv, repeats);
    kc->cpu_kernel = median(tc, repeats);
    free(tc);
    kc->pairs = 0;
    for (int i = 0; i < n; ++i)
        kc->pairs += kp[i];
    /* The C loop on every k-th destination, sized to about 10 s. */
    float *cco = xmalloc((size_t)n * 16), *cls4 = xmalloc((size_t)n * 16);
    uint32_t *cp = xmalloc((size_t)n * 4);
    int *dst = xmalloc(sizeof(int) * (size_t)n);
    cloop_job job = {.pass = {n, pos4, lr4, c4, table, &pp}, .dst = dst, .co4 = cco,
                     .lsum4 = cls4, .pairs = cp};
    int kprobe = n / (32 * threads) > 1 ? n / (32 * threads) : 1;
    job.ndst = stride_list(n, kprobe, kprobe / 2, dst);
    double tprobe = cloop_run(&job, threads);
    int k = (int)ceil(tprobe * (double)n / job.ndst / 10.0);
    job.ndst = stride_list(n, k < 1 ? 1 : k, 0, dst);
    progress("kernel %s: C loop on %d destinations", kc->name, job.ndst);
    double c0 = cpu_now();
    kc->s_cloop = cloop_run(&job, threads);
    kc->cpu_cloop = cpu_now() - c0;
    kc->cloop_pairs = 0;
    for (int q = 0; q < job.ndst; ++q)
        kc->cloop_pairs += cp[dst[q]];
    kc->max_rel_co = max_rel_diff(cco, kco, dst, job.ndst, 3, NULL);
    kc->max_rel_ls = max_rel_diff(cls4, kls, dst, job.ndst, 4, NULL);
    free(dst);
    free(cp);
    free(cls4);
    free(cco);
    free(tv);
    free(kp);
    free(kls);
    free(kco);
    free(table);
    free(c4);
    free(lr4);
    free(pos4);
    cls_points_destroy(pts);
}

/* The scattering pass's pairs a second (cls__scatter_pass_host, default
 * settings of a solve, table phase) beside the O(n^2) C loop and the peak
 * estimate: the built-in cloud at the default spacing, first and later
 * passes, and with `dense` at half the spacing. */
static void kernel_report(cls_context *ctx, const cls_scene *cloud, int repeats, int threads,
                          int dense)
{
    kernel_case kc[3] = {{.name = "cloud, pass 1"}, {.name = "cloud, pass 4"},
                         {.name = "cloud h/2, pass 1"}};
    int nk = dense ? 3 : 2;
    for (int c = 0; c < nk; ++c)
        kernel_case_run(ctx, cloud, c == 2 ? 0.5 : 1.0, c == 1, repeats, threads, &kc[c]);
    const double peak = PEAK_GFLOPS * 1e9 / KERNEL_FLOPS_PAIR;
    printf("\nKernel throughput: device %s (%s); the built-in cloud, default solve settings\n"
           "(orders, Mie table), one scattering pass (cls__scatter_pass_host), median of %d;\n"
           "C loop: the O(n^2) reference (double, %d threads) on a stride of destinations;\n"
           "peak: %.0f GFLOP/s / %.0f flops a pair = %.3g pairs/s (an estimate, see bench.c).\n"
           "The machine may be shared: p/s wall = pairs / wall seconds; p/s 2 CPU = pairs /\n"
           "(CPU seconds / 2), the rate of two cores had they been free (the kernel's CPU\n"
           "seconds include the call's binning and copies, under 1 %%).\n"
           "Max rel diff: C loop against the kernel, |a-b| / max(|a|,|b|,%g).\n\n",
           cls_context_device_name(ctx), cls_context_platform_name(ctx), repeats, threads,
           PEAK_GFLOPS, KERNEL_FLOPS_PAIR, peak, AGREE_ABS / AGREE_REL);
    printf("%-18s %7s %8s %5s %11s %9s %9s %11s %11s %11s %11s %7s %8s %9s %9s\n", "case",
           "points", "h", "reach", "pairs/pass", "kernel s", "CPU s", "kernel p/s",
           "k p/s 2CPU", "C-loop p/s", "C p/s 2CPU", "k / C", "of peak", "Co diff",
           "Lsum diff");
    for (int c = 0; c < nk; ++c) {
        const kernel_case *r = &kc[c];
        double kps = r->pairs / r->s_kernel, cps = r->cloop_pairs / r->s_cloop;
        double kcpu = r->pairs / (r->cpu_kernel / 2), ccpu = r->cloop_pairs / (r->cpu_cloop / 2);
        printf("%-18s %7d %8.5f %5d %11.4g %9.4f %9.4f %11.4g %11.4g %11.4g %11.4g %7.2f %7.1f%% "
               "%9.3g %9.3g\n",
               r->name, r->n, r->h, r->reach, r->pairs, r->s_kernel, r->cpu_kernel, kps, kcpu,
               cps, ccpu, kcpu / ccpu, 100.0 * kcpu / peak, r->max_rel_co, r->max_rel_ls);
    }
    printf("(k / C and of peak use the 2-CPU rates)\n");
}

/* ------------------------------------------------------------------ main */

/* The Lorenz-Mie table: the solver's time for the default table, the memory
 * of the kernels' table, and how far the kernels' lookup (level 0: the table
 * averaged over the sun's 0.27 degree disc) is from the solver's values at
 * the solver's own angles. */
static void mie_report(void)
{
    char path[] = "/tmp/cls_bench_mie_XXXXXX";
    int fd = mkstemp(path);
    if (fd < 0)
        die("mie: cannot create a temporary file");
    close(fd);
    cls_mie_result r;
    check(cls_mie_table_write(NULL, path, &r), "cls_mie_table_write");
    cls__phase_csv csv;
    check(cls__phase_read_csv(path, &csv), "reading the Mie table back");
    remove(path);
    float *table = xmalloc(CLS_PHASE_TABLE_BYTES);
    cls_phase ph = {.kind = CLS_PHASE_DEFAULT}; /* the built-in table: the same parameters */
    double t0 = (double)clock() / CLOCKS_PER_SEC;
    check(cls__phase_table(&ph, table), "cls__phase_table");
    double t_table = (double)clock() / CLOCKS_PER_SEC - t0;
    const double bands[4] = {0, 5, 170, 180.0001};
    double err[3] = {0, 0, 0};
    for (size_t i = 0; i < csv.n; ++i) {
        double deg = csv.theta[i] * 180.0 / M_PI;
        int b = deg < bands[1] ? 0 : deg < bands[2] ? 1 : 2;
        double v[3];
        ref_phase_level(table, 0, cos(csv.theta[i]), v);
        for (int c = 0; c < 3; ++c) {
            double want = csv.val[3 * i + c];
            err[b] = fmax(err[b], fabs(v[c] - want) / want);
        }
    }
    printf("Mie table (r_eff 10 um, v_eff 0.1, 680/550/440 nm): solver %.2f s (%zu angles, "
           "%zu/%zu/%zu radii); kernel table %zu KiB (%d levels x %d angles x rgb), built in "
           "%.2f s CPU\n",
           r.seconds, r.angles, r.radii[0], r.radii[1], r.radii[2],
           (size_t)CLS_PHASE_TABLE_BYTES / 1024, CLS_PHASE_LEVELS, CLS_PHASE_N, t_table);
    printf("kernel lookup (level 0, sun disc) vs the solver at its %zu angles, max relative "
           "error: %.3g below 5 deg, %.3g from 5 to 170 deg, %.3g from 170 to 180 deg (the "
           "glory's rings under the 0.27 deg disc)\n",
           csv.n, err[0], err[1], err[2]);
    free(table);
    cls__phase_free_csv(&csv);
}

/* The reference path tracer's speed: the default cloud as the CLI makes it
 * (noise 0.35, soft edge 0.03r, default spacing), not solved, at 160x120
 * and 16 spp with the default Mie phase function, sun and sky. The time is
 * the tracing launches alone (median of N renders); a path is one sample of
 * one pixel, an event a real collision (scattering) of a path. */
static void pathtrace_report(cls_context *ctx, const cls_scene *cloud, int repeats)
{
    progress("path tracer");
    cls_points_options popt = {0};
    popt.noise = 0.35;
    popt.edge_rel = 0.03;
    popt.seed = 1;
    cls_points *pts = NULL;
    check(cls_points_create(cloud, &popt, &pts), "cls_points_create (path tracer)");
    cls_render_options ro = {0};
    ro.width = 160;
    ro.height = 120;
    ro.method = CLS_METHOD_PATHTRACE;
    ro.spp = 16;
    double *sec = xmalloc((size_t)repeats * sizeof *sec);
    cls_render_stats rs;
    memset(&rs, 0, sizeof rs);
    for (int r = 0; r < repeats; ++r) {
        cls_image *img = NULL;
        ro.seed = (uint32_t)r;
        check(cls_render(ctx, pts, &ro, &img, &rs), "cls_render (path tracer)");
        sec[r] = rs.seconds_march;
        cls_image_destroy(img);
    }
    double t = median(sec, repeats);
    printf("path tracer (default cloud, %zu points, %d x %d, %d spp, Mie table, median of %d): "
           "%.3f s, %.4g paths/s, %.4g scattering events/s, %.2f events a path\n",
           cls_points_count(pts), ro.width, ro.height, ro.spp, repeats, t, rs.paths / t,
           rs.scatter_events / t, rs.scatter_events / rs.paths);
    free(sec);
    cls_points_destroy(pts);
}

static const char *const usage_text =
    "usage: cls_bench [--bunny PATH.glb] [--repeats N] [--threads T] [--quick]\n"
    "                 [--cloop-budget S] [--phase-cost-only] [--phase-g G] [--pathtrace-only]\n"
    "                 [--kernel [--dense]]\n"
    "  --bunny PATH   also benchmark a glTF model (e.g. the Stanford bunny .glb)\n"
    "  --repeats N    runs of each timed stage; the median is reported (default 3)\n"
    "  --threads T    threads of the reference C loop (default: online CPUs)\n"
    "  --quick        coarser spacings (1/24 and 1/32 instead of 1/32 and 1/40)\n"
    "  --phase-cost-only  only the phase lookup cost: HG through the table against the\n"
    "                 HG formula (pass, solve and render), on the cloud at the first spacing\n"
    "  --phase-g G    the HG g of that comparison (default 0.85)\n"
    "  --cloop-budget S  time the O(n^2) C loop on every k-th destination when all of\n"
    "                 them would take longer than S seconds (default 45)\n"
    "  --pathtrace-only  only the path tracer's paths/s and events/s\n"
    "  --e2e          only the clscatter program end to end at 640x480 (tools/bench_e2e.c):\n"
    "                 the built-in cloud and, with --assets DIR, Box, bunny and teapot from\n"
    "                 DIR/Box/glTF-Binary/Box.glb, DIR/stanford-bunny/stanford-bunny.glb,\n"
    "                 DIR/teapot/teapot.glb, beside the exact method\n"
    "  --assets DIR   the models' directory for --e2e\n"
    "  --no-exact     --e2e without the exact method's runs\n"
    "  --scaling      only the far field's seconds per pass against N (10k to 1M points\n"
    "                 of the built-in cloud) with its fitted exponent\n"
    "  --scaling-max N    largest point count of --scaling (default 1000000)\n"
    "  --scaling-exact N  also time the exact gather up to N points (default 30000)\n"
    "  --scaling-passes P passes a solve in --scaling (default 2)\n"
    "  --kernel       only the scattering kernel's pairs/s beside the C loop and the peak\n"
    "                 estimate (the built-in cloud at its default spacing)\n"
    "  --dense        with --kernel: also at half the default spacing (8x the points)\n";

static int parse_int(const char *s, const char *opt, int lo)
{
    char *end;
    long v = s ? strtol(s, &end, 10) : 0;
    if (!s || *s == '\0' || *end != '\0' || v < lo || v > 1000000) {
        fprintf(stderr, "cls_bench: error: %s needs an integer >= %d (got %s)\n%s", opt, lo,
                s ? s : "nothing", usage_text);
        exit(2);
    }
    return (int)v;
}

int main(int argc, char **argv)
{
    const char *bunny = NULL;
    int repeats = 3, quick = 0, pt_only = 0, phase_only = 0, e2e = 0, with_exact = 1;
    int scaling = 0, scaling_passes = 2;
    const char *assets = NULL;
    double scaling_max = 1e6, scaling_exact = 3e4;
    int kernel_only = 0, dense = 0;
    double phase_g = 0.85;
    long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
    int threads = ncpu > 0 ? (int)ncpu : 1;
    for (int i = 1; i < argc; ++i) {
        const char *a = argv[i];
        if (!strcmp(a, "--bunny")) {
            if (++i >= argc) {
                fprintf(stderr, "cls_bench: error: --bunny needs a path\n%s", usage_text);
                return 2;
            }
            bunny = argv[i];
        } else if (!strcmp(a, "--repeats")) {
            repeats = parse_int(++i < argc ? argv[i] : NULL, a, 1);
        } else if (!strcmp(a, "--threads")) {
            threads = parse_int(++i < argc ? argv[i] : NULL, a, 1);
        } else if (!strcmp(a, "--cloop-budget")) {
            const char *v = ++i < argc ? argv[i] : NULL;
            char *end = NULL;
            g_cloop_budget = v ? strtod(v, &end) : 0;
            if (!v || end == v || *end != '\0' || !(g_cloop_budget > 0) || !isfinite(g_cloop_budget)) {
                fprintf(stderr, "cls_bench: error: --cloop-budget needs seconds > 0 (got %s)\n%s",
                        v ? v : "nothing", usage_text);
                return 2;
            }
        } else if (!strcmp(a, "--e2e")) {
            e2e = 1;
        } else if (!strcmp(a, "--no-exact")) {
            with_exact = 0;
        } else if (!strcmp(a, "--assets")) {
            if (++i >= argc) {
                fprintf(stderr, "cls_bench: error: --assets needs a directory\n%s", usage_text);
                return 2;
            }
            assets = argv[i];
        } else if (!strcmp(a, "--pathtrace-only")) {
            pt_only = 1;
        } else if (!strcmp(a, "--kernel")) {
            kernel_only = 1;
        } else if (!strcmp(a, "--dense")) {
            dense = 1;
        } else if (!strcmp(a, "--phase-cost-only")) {
            phase_only = 1;
        } else if (!strcmp(a, "--phase-g")) {
            const char *v = ++i < argc ? argv[i] : NULL;
            char *end = NULL;
            phase_g = v ? strtod(v, &end) : NAN;
            if (!v || *end || !(phase_g > -1 && phase_g < 1)) {
                fprintf(stderr, "cls_bench: error: --phase-g needs -1 < G < 1 (got %s)\n%s",
                        v ? v : "nothing", usage_text);
                return 2;
            }
        } else if (!strcmp(a, "--scaling")) {
            scaling = 1;
        } else if (!strcmp(a, "--scaling-max")) {
            scaling_max = parse_int(++i < argc ? argv[i] : NULL, a, 10000);
        } else if (!strcmp(a, "--scaling-exact")) {
            scaling_exact = parse_int(++i < argc ? argv[i] : NULL, a, 0);
        } else if (!strcmp(a, "--scaling-passes")) {
            scaling_passes = parse_int(++i < argc ? argv[i] : NULL, a, 1);
        } else if (!strcmp(a, "--quick")) {
            quick = 1;
        } else if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            fputs(usage_text, stdout);
            return 0;
        } else {
            fprintf(stderr, "cls_bench: error: unknown argument '%s'\n%s", a, usage_text);
            return 2;
        }
    }
    const int dens[2] = {quick ? 24 : 32, quick ? 32 : 40};
    if (e2e)
        return e2e_report(argv[0], assets, repeats, with_exact);

    /* Load the model first: a bad path fails before anything slow runs. */
    cls_scene *cloud = NULL, *model = NULL;
    check(cls_scene_create(&cloud), "cls_scene_create");
    check(cls_scene_add_default_cloud(cloud), "cls_scene_add_default_cloud");
    if (bunny) {
        progress("loading %s", bunny);
        check(cls_scene_create(&model), "cls_scene_create");
        cls_status s = cls_scene_load_gltf(model, bunny, NULL);
        if (s != CLS_OK)
            die("cannot load --bunny '%s': %s (%s)", bunny, cls_last_error(),
                cls_status_string(s));
    }

    cls_context *ctx = NULL;
    cls_context_options copt = {0};
    cls_status s = cls_context_create(&copt, &ctx);
    if (s == CLS_ERROR_BUILD_PROGRAM)
        die("kernel build failed:\n%s", cls_context_build_log(ctx));
    check(s, "cls_context_create");
    if (pt_only) {
        printf("clscatter benchmark: device %s (%s)\n", cls_context_device_name(ctx),
               cls_context_platform_name(ctx));
        pathtrace_report(ctx, cloud, repeats);
        cls_context_destroy(ctx);
        cls_scene_destroy(model);
        cls_scene_destroy(cloud);
        return 0;
    }
    warm_up(ctx);
    if (scaling) {
        printf("clscatter benchmark: device %s (%s)\n", cls_context_device_name(ctx),
               cls_context_platform_name(ctx));
        scaling_report(ctx, cloud, repeats, scaling_max, scaling_exact, scaling_passes);
        fflush(stdout);
        cls_context_destroy(ctx);
        cls_scene_destroy(model);
        cls_scene_destroy(cloud);
        return 0;
    }

    if (kernel_only) {
        kernel_report(ctx, cloud, repeats, threads, dense);
        fflush(stdout);
        cls_context_destroy(ctx);
        cls_scene_destroy(model);
        cls_scene_destroy(cloud);
        return 0;
    }
    if (phase_only) {
        printf("clscatter benchmark: device %s (%s)\n", cls_context_device_name(ctx),
               cls_context_platform_name(ctx));
        phase_cost_report(ctx, cloud, dens[0], repeats, phase_g);
        fflush(stdout);
        cls_context_destroy(ctx);
        cls_scene_destroy(model);
        cls_scene_destroy(cloud);
        return 0;
    }
    int ncases = bunny ? 4 : 2;
    case_result res[4];
    for (int c = 0; c < ncases; ++c)
        run_case(ctx, c < 2 ? cloud : model, c < 2 ? "cloud" : "bunny", dens[c % 2], repeats,
                 threads, &res[c]);

    printf("clscatter benchmark: device %s (%s), repeats N = %d, C-loop threads T = %d\n",
           cls_context_device_name(ctx), cls_context_platform_name(ctx), repeats, threads);
    printf("Times are medians of N runs (the C loop: of N runs when fast, else one run); all\n"
           "numbers come from this one run, side by side on the same machine. s/pass: a full\n"
           "solve (default options, 4 passes), scatter + update kernels; kernel s: one scatter\n"
           "pass alone on the direct light; C-loop s: the same pass as a plain O(n^2) loop over\n"
           "all pairs (T threads, double); ratio = C-loop s / kernel s; max rel diff: Co of the\n"
           "C loop against the kernel, |a-b| / max(|a|,|b|,%g) (must be <= %g). device\n"
           "MiB: peak of the library's device buffers (solve or render); peak RSS: the\n"
           "process's peak so far. render s: resample + march at 640x480.\n\n",
           AGREE_ABS / AGREE_REL, AGREE_REL);
    printf("%-6s %7s %9s %8s %14s %9s %13s %9s %9s %8s %8s %9s %8s %12s\n", "case", "spacing",
           "h", "points", "inter/pass", "s/pass", "inter/s", "kernel s", "render s", "dev MiB",
           "RSS MiB", "C-loop s", "ratio", "max rel diff");
    for (int c = 0; c < ncases; ++c) {
        const case_result *r = &res[c];
        char sp[16];
        snprintf(sp, sizeof sp, "1/%d", r->rel_den);
        printf("%-6s %7s %9.5f %8zu %14.4g %9.4f %13.4g %9.4f %9.4f %8.1f %8.1f %9.2f %8.1f "
               "%12.3g\n",
               r->name, sp, r->h, r->points, r->inter, r->s_pass, r->inter_s, r->kernel_s,
               r->render_s, r->dev_mib, r->rss_mib, r->cloop_s, r->ratio, r->max_rel_co);
    }
    printf("\n");
    for (int c = 0; c < ncases; ++c) {
        const case_result *r = &res[c];
        printf("%s 1/%d: cutoff %.4g, %zu cells, max Co %.4g; ", r->name, r->rel_den, r->cutoff,
               r->cells, r->max_co);
        if (r->cloop_k > 1)
            printf("C loop timed on 1/%d of the destinations (%d of %zu, all sources) and "
                   "scaled; ", r->cloop_k, r->cloop_ndst, r->points);
        else
            printf("C loop over all destinations (%d run%s); ", r->cloop_reps,
                   r->cloop_reps > 1 ? "s, median" : "");
        printf("pairs on the checked destinations: C loop %.0f, kernel %.0f; Lsum max rel diff "
               "%.3g; kernel-pass pairs %.0f vs solve %.0f\n",
               r->cloop_pairs_sel, r->kernel_pairs_sel, r->max_rel_lsum, r->kernel_pairs_all,
               r->inter);
        if (!r->agree) {
            printf("WARNING: %s 1/%d: the C loop and the kernel DISAGREE: max relative "
                   "difference of Co %.3g > %g: the timings compare different work\n",
                   r->name, r->rel_den, r->max_rel_co, AGREE_REL);
        }
        if (r->cloop_pairs_sel != r->kernel_pairs_sel || r->kernel_pairs_all != r->inter)
            printf("WARNING: %s 1/%d: pair counts differ (see above)\n", r->name, r->rel_den);
    }
    mie_report();
    pathtrace_report(ctx, cloud, repeats);
    phase_cost_report(ctx, cloud, dens[0], repeats, phase_g);
    fflush(stdout);
    cls_context_destroy(ctx);
    cls_scene_destroy(model);
    cls_scene_destroy(cloud);
    return 0;
}
