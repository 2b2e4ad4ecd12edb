/* libFuzzer target for the PLY reader (cls_points_read_ply).
 *
 * The reader takes a path, so each input is written to in.ply in a private
 * temporary folder first. A point set the reader accepts must keep the promises
 * of docs/input-files.md ("PLY point files": light in [0, 1e20], R and D in
 * [0, 1], a usable spacing) and must survive cls_points_write_ply and a second
 * read bit for bit; anything else aborts, and so does a failure without a message.
 * A 'comment phase table:FILE' names FILE relative to the current folder
 * (tools/fuzz.sh runs in its work folder).
 *
 * Built by CLS_FUZZ=ON as fuzz_ply (-fsanitize=fuzzer,address,undefined; see
 * tools/fuzz.sh ply). Built with CLS_FUZZ_REPLAY_MAIN (target fuzz_ply_replay, in
 * the CLS_SANITIZE and CLS_FUZZ builds) it is a plain program that runs the same
 * body on files given on the command line. */
#define _POSIX_C_SOURCE 200809L
#include <clscatter.h>
#include "fuzz_common.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static char g_dir[4096];
static char g_in[4200], g_out[4200];

static void cleanup(void)
{
    unlink(g_in);
    unlink(g_out);
    rmdir(g_dir);
}

/* The scratch folder for the input and the written copy (once, removed at exit). */
static void make_dir(void)
{
    const char *tmp = getenv("TMPDIR");
    snprintf(g_dir, sizeof g_dir, "%s/fuzz_ply.XXXXXX", tmp && *tmp ? tmp : "/tmp");
    if (!mkdtemp(g_dir)) {
        perror("fuzz_ply: mkdtemp");
        exit(1);
    }
    snprintf(g_in, sizeof g_in, "%s/in.ply", g_dir);
    snprintf(g_out, sizeof g_out, "%s/out.ply", g_dir);
    atexit(cleanup);
}

static int in01(float v) { return v >= 0.0f && v <= 1.0f; }

/* What an accepted point set promises. */
static void check_view(const cls_points_view *v)
{
    if (v->n == 0 || !(v->spacing >= 1e-11 && v->spacing <= 1e11))
        abort();
    for (int c = 0; c < 3; c++)
        if (!isfinite(v->origin[c]))
            abort();
    for (size_t i = 0; i < v->n; i++) {
        if (!in01(v->d[i]) || !in01(v->r[i]))
            abort();
        for (int c = 0; c < 3; c++) {
            size_t k = 3 * i + (size_t)c;
            if (!isfinite(v->p[k]) || !isfinite(v->l[k]))
                abort();
            if (!(v->ci[k] >= 0 && v->ci[k] <= 1e20f) || !(v->co[k] >= 0 && v->co[k] <= 1e20f) ||
                !(v->cd[k] >= 0 && v->cd[k] <= 1e20f))
                abort();
        }
    }
}

static void same_view(const cls_points_view *a, const cls_points_view *b)
{
    size_t n3 = 3 * a->n * sizeof(float), n1 = a->n * sizeof(float);
    if (a->n != b->n || a->spacing != b->spacing || a->solved != b->solved ||
        memcmp(a->origin, b->origin, sizeof a->origin) || memcmp(a->p, b->p, n3) ||
        memcmp(a->l, b->l, n3) || memcmp(a->ci, b->ci, n3) || memcmp(a->co, b->co, n3) ||
        memcmp(a->cd, b->cd, n3) || memcmp(a->r, b->r, n1) || memcmp(a->d, b->d, n1))
        abort();
}

/* Reads `path`; when it reads, checks the set, writes it to g_out and reads that
 * back. Returns the status of the first read. */
static cls_status run_path(const char *path)
{
    cls_points *pts = NULL;
    cls_status s = cls_points_read_ply(path, &pts);
    if (s != CLS_OK) {
        if (pts != NULL || cls_last_error()[0] == '\0')
            abort(); /* a failure leaves no points and says why */
        return s;
    }
    cls_points_view a, b;
    cls_points_get_view(pts, &a);
    check_view(&a);
    if (cls_points_write_ply(pts, g_out) != CLS_OK) {
        fprintf(stderr, "fuzz_ply: writing %s: %s\n", g_out, cls_last_error());
        abort();
    }
    cls_points *again = NULL;
    if (cls_points_read_ply(g_out, &again) != CLS_OK) {
        fprintf(stderr, "fuzz_ply: the written copy does not read: %s\n", cls_last_error());
        abort();
    }
    cls_points_get_view(again, &b);
    same_view(&a, &b);
    cls_points_destroy(again);
    cls_points_destroy(pts);
    unlink(g_out);
    return s;
}

#ifndef CLS_FUZZ_REPLAY_MAIN

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    make_dir();
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_run_input(g_in, data, size, run_path);
    return 0;
}

#else /* CLS_FUZZ_REPLAY_MAIN */

int main(int argc, char **argv)
{
    make_dir();
    return fuzz_replay_main(argc, argv,
                            "Reads each .ply, and writes and reads back what reads, as the fuzz "
                            "target does",
                            run_path);
}

#endif
