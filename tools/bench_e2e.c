/* cls_bench --e2e: what a user waits for. Runs the `clscatter` program built
 * beside cls_bench as an artist would (`clscatter render MODEL -o OUT.exr --res
 * 640x480`, every other setting at its default), N times per model, and prints
 * the median wall time and CPU-seconds of the whole command (start-up, points,
 * solve, render, write), the stage times of its --stats, and the same command
 * with the exact method of the previous release (every pair gathered, the
 * plain series: E2E_EXACT_FLAGS) beside it as the ratio, with the fast image
 * scored against the exact one over the cloud's pixels.
 *
 * Models: the built-in cumulus, and from --assets DIR (a copy of the shared
 * glTF models: Box/glTF-Binary/Box.glb, stanford-bunny/stanford-bunny.glb,
 * teapot/teapot.glb) those that exist. Never asserts a timing. */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include "bench_e2e.h"

#include "clscatter.h"
#include "image_read.h"
#include "io/io.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

/* The previous release's method on the same points: every pair to the cutoff,
 * the series run pass by pass to the tolerance. */
static const char *const E2E_EXACT_FLAGS[] = {"--far-field", "off", "--tail", "off", NULL};

/* The targets, seconds end to end at 640x480 on two cores. */
typedef struct e2e_model {
    const char *name, *rel_path; /* rel_path under --assets; NULL: built in */
    double target_s;
} e2e_model;

static const e2e_model MODELS[] = {
    {"cloud", NULL, 2.0},
    {"Box", "Box/glTF-Binary/Box.glb", 3.0},
    {"bunny", "stanford-bunny/stanford-bunny.glb", 5.0},
    {"teapot", "teapot/teapot.glb", 8.0},
};
#define E2E_MODELS (int)(sizeof MODELS / sizeof MODELS[0])
#define E2E_MAX_RUNS 32
/* Cloud pixels: alpha above this (the trade's threshold). */
#define E2E_ALPHA 0.05

typedef struct run_result {
    double wall, cpu;            /* seconds: the command, and its user + sys */
    double points, passes, pairs, s_points, s_solve, s_render;
    int ok;
} run_result;

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median_of(double *v, int n)
{
    if (n <= 0)
        return NAN;
    qsort(v, (size_t)n, sizeof *v, cmp_double);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/* The number after "key": in a JSON text (the first one), or NAN. */
static double json_number(const char *text, const char *key)
{
    char pat[96];
    snprintf(pat, sizeof pat, "\"%s\":", key);
    const char *p = text ? strstr(text, pat) : NULL;
    if (!p)
        return NAN;
    p += strlen(pat);
    while (*p == ' ' || *p == '\n' || *p == '\t')
        ++p;
    char *end;
    double v = strtod(p, &end);
    return end == p ? NAN : v;
}

/* The object after "key": in text, or NULL. */
static const char *json_section(const char *text, const char *key)
{
    char pat[96];
    snprintf(pat, sizeof pat, "\"%s\": {", key);
    return text ? strstr(text, pat) : NULL;
}

static char *slurp(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    char *buf = NULL;
    size_t len = 0, cap = 0;
    for (;;) {
        if (len + 4096 + 1 > cap) {
            cap = cap ? 2 * cap : 16384;
            char *nb = realloc(buf, cap);
            if (!nb) {
                free(buf);
                fclose(f);
                return NULL;
            }
            buf = nb;
        }
        size_t got = fread(buf + len, 1, 4096, f);
        len += got;
        if (got < 4096)
            break;
    }
    fclose(f);
    buf[len] = '\0';
    return buf;
}

/* Runs argv (argv[0] a path) with stdout and stderr to log_path; wall and CPU
 * seconds of the child. Returns its exit status, or -1 if it did not run. */
static int run_timed(char *const argv[], const char *log_path, double *wall, double *cpu)
{
    double t0 = now_s();
    pid_t pid = fork();
    if (pid < 0)
        return -1;
    if (pid == 0) {
        FILE *log = freopen(log_path, "w", stdout);
        if (log)
            dup2(fileno(stdout), 2);
        execv(argv[0], argv);
        _exit(127);
    }
    int status = 0;
    struct rusage ru;
    pid_t got;
    do
        got = wait4(pid, &status, 0, &ru);
    while (got < 0 && errno == EINTR);
    *wall = now_s() - t0;
    if (got != pid)
        return -1;
    *cpu = ru.ru_utime.tv_sec + 1e-6 * ru.ru_utime.tv_usec + ru.ru_stime.tv_sec +
           1e-6 * ru.ru_stime.tv_usec;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

/* One render of a model; exact adds E2E_EXACT_FLAGS. */
static run_result run_once(const char *exe, const char *model_path, int exact, const char *dir,
                           const char *tag)
{
    run_result r;
    memset(&r, 0, sizeof r);
    char out[1024], stats[1024], log[1024];
    snprintf(out, sizeof out, "%s/%s.exr", dir, tag);
    snprintf(stats, sizeof stats, "%s/%s.json", dir, tag);
    snprintf(log, sizeof log, "%s/%s.log", dir, tag);
    char *argv[32];
    int a = 0;
    argv[a++] = (char *)exe;
    argv[a++] = "render";
    if (model_path)
        argv[a++] = (char *)model_path;
    argv[a++] = "-o";
    argv[a++] = out;
    argv[a++] = "--res";
    argv[a++] = "640x480";
    argv[a++] = "--stats";
    argv[a++] = stats;
    argv[a++] = "--quiet";
    for (int k = 0; exact && E2E_EXACT_FLAGS[k]; ++k)
        argv[a++] = (char *)E2E_EXACT_FLAGS[k];
    argv[a] = NULL;
    int rc = run_timed(argv, log, &r.wall, &r.cpu);
    if (rc != 0) {
        fprintf(stderr, "cls_bench: %s: clscatter exited with %d; its output is in %s\n", tag, rc,
                log);
        return r;
    }
    char *js = slurp(stats);
    const char *solve = json_section(js, "solve"), *render = json_section(js, "render");
    r.points = json_number(solve, "points");
    r.passes = json_number(solve, "passes");
    r.pairs = json_number(solve, "interactions_per_pass");
    r.s_points = json_number(js, "seconds_points");
    r.s_solve = json_number(solve, "seconds_direct") + json_number(solve, "seconds_binning") +
                json_number(solve, "seconds_passes");
    r.s_render = json_number(render, "seconds_march") + json_number(render, "seconds_resample");
    r.ok = 1;
    free(js);
    return r;
}

/* Over the pixels where either image's alpha exceeds E2E_ALPHA: the ratio of
 * the mean RGB (fast / exact) and the per-pixel relative RMS of RGB. */
static int compare_images(const char *fast, const char *exact, double *mean_ratio, double *rel_rms,
                          int *cloud_px)
{
    int w[2], h[2], nch[2];
    char names[2][32][32];
    float *px[2] = {NULL, NULL};
    const char *path[2] = {fast, exact};
    for (int i = 0; i < 2; ++i)
        if (cls__image_read_oiio_for_test(path[i], &w[i], &h[i], &nch[i], names[i], 32, &px[i]) !=
            CLS_OK) {
            free(px[0]);
            return 0;
        }
    int ok = w[0] == w[1] && h[0] == h[1] && nch[0] == nch[1] && nch[0] >= 4;
    double sf = 0, se = 0, sq = 0;
    int n = 0;
    for (int p = 0; ok && p < w[0] * h[0]; ++p) {
        const float *a = px[0] + (size_t)p * nch[0], *b = px[1] + (size_t)p * nch[1];
        if (!(a[3] > E2E_ALPHA || b[3] > E2E_ALPHA))
            continue;
        double la = a[0] + a[1] + a[2], lb = b[0] + b[1] + b[2];
        sf += la;
        se += lb;
        if (lb > 0) {
            double d = (la - lb) / lb;
            sq += d * d;
        }
        ++n;
    }
    free(px[0]);
    free(px[1]);
    if (!ok || n == 0 || !(se > 0))
        return 0;
    *mean_ratio = sf / se;
    *rel_rms = sqrt(sq / n);
    *cloud_px = n;
    return 1;
}

int e2e_report(const char *self, const char *assets, int repeats, int with_exact)
{
    char exe[1024];
    const char *slash = strrchr(self, '/');
    snprintf(exe, sizeof exe, "%.*sclscatter", slash ? (int)(slash - self + 1) : 0, self);
    if (!slash)
        snprintf(exe, sizeof exe, "./clscatter");
    if (access(exe, X_OK) != 0) {
        fprintf(stderr, "cls_bench: error: --e2e needs the clscatter program beside cls_bench (%s)\n",
                exe);
        return 1;
    }
    if (repeats > E2E_MAX_RUNS)
        repeats = E2E_MAX_RUNS;
    char dir[] = "/tmp/cls-e2e-XXXXXX";
    if (!mkdtemp(dir)) {
        fprintf(stderr, "cls_bench: error: cannot make a temporary directory: %s\n", strerror(errno));
        return 1;
    }
    printf("clscatter end to end: `clscatter render MODEL -o OUT.exr --res 640x480` at the\n"
           "defaults, the whole command (start-up, points, solve, render, write), median of %d\n"
           "run%s; CPU s = user + sys of the command; stage s from its --stats. exact: the same\n"
           "command with",
           repeats, repeats > 1 ? "s" : "");
    for (int k = 0; E2E_EXACT_FLAGS[k]; ++k)
        printf(" %s", E2E_EXACT_FLAGS[k]);
    printf(" (every pair, the plain series), run once;\nx = exact wall / fast wall; image: the fast RGB "
           "against the exact over pixels with\nalpha > %.2g (mean ratio, per-pixel relative RMS).\n\n",
           E2E_ALPHA);
    printf("%-7s %8s %6s %10s %8s %8s %8s %8s %8s %7s %9s %9s %7s %8s %8s\n", "model", "points",
           "passes", "pairs/pass", "points s", "solve s", "render s", "wall s", "CPU s", "target",
           "exact s", "exact CPU", "x", "mean", "rel RMS");
    fflush(stdout);
    int failures = 0;
    for (int m = 0; m < E2E_MODELS; ++m) {
        char path[1024];
        const char *model = NULL;
        if (MODELS[m].rel_path) {
            if (!assets)
                continue;
            snprintf(path, sizeof path, "%s/%s", assets, MODELS[m].rel_path);
            struct stat sb;
            if (stat(path, &sb) != 0) {
                printf("%-7s (not found: %s)\n", MODELS[m].name, MODELS[m].rel_path);
                continue;
            }
            model = path;
        }
        double wall[E2E_MAX_RUNS], cpu[E2E_MAX_RUNS], xwall[E2E_MAX_RUNS], xcpu = NAN;
        run_result last = {0}, xlast = {0};
        int n = 0, xn = 0;
        char tag[64], xtag[64];
        for (int k = 0; k < repeats; ++k) {
            snprintf(tag, sizeof tag, "%s-fast", MODELS[m].name);
            fprintf(stderr, "cls_bench: e2e %s run %d/%d\n", MODELS[m].name, k + 1, repeats);
            run_result r = run_once(exe, model, 0, dir, tag);
            if (!r.ok)
                break;
            wall[n] = r.wall, cpu[n] = r.cpu, ++n;
            last = r;
        }
        /* The exact method once: it is the slow side of the ratio. */
        snprintf(xtag, sizeof xtag, "%s-exact", MODELS[m].name);
        if (with_exact && n > 0) {
            fprintf(stderr, "cls_bench: e2e %s exact\n", MODELS[m].name);
            xlast = run_once(exe, model, 1, dir, xtag);
            if (xlast.ok) {
                xwall[xn++] = xlast.wall;
                xcpu = xlast.cpu;
            }
        }
        if (n == 0) {
            printf("%-7s FAILED (see stderr)\n", MODELS[m].name);
            ++failures;
            continue;
        }
        double w = median_of(wall, n), c = median_of(cpu, n);
        printf("%-7s %8.0f %6.0f %10.3g %8.2f %8.2f %8.2f %8.2f %8.2f %7.1f", MODELS[m].name,
               last.points, last.passes, last.pairs, last.s_points, last.s_solve, last.s_render, w,
               c, MODELS[m].target_s);
        double ratio = NAN, rms = NAN;
        int cloud_px = 0;
        if (xn > 0) {
            char fpath[1100], xpath[1100];
            snprintf(fpath, sizeof fpath, "%s/%s.exr", dir, tag);
            snprintf(xpath, sizeof xpath, "%s/%s.exr", dir, xtag);
            compare_images(fpath, xpath, &ratio, &rms, &cloud_px);
            printf(" %9.2f %9.2f %7.2f %8.4f %8.4f\n", xwall[0], xcpu, xwall[0] / w, ratio, rms);
        } else {
            printf(" %9s %9s %7s %8s %8s\n", "-", "-", "-", "-", "-");
        }
        fflush(stdout);
    }
    printf("\nwall s and CPU s include the program's start-up and the EXR write; the exact run\n"
           "is timed once. Outputs, logs and --stats files: %s\n",
           dir);
    fflush(stdout);
    return failures ? 1 : 0;
}
