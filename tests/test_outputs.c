/* The command-line tool's outputs: no output names an input or another output,
 * every output's folder is checked before the work, a run writes all of its
 * outputs or none, a long legal name works, and an interrupted run (SIGINT,
 * SIGTERM at several points) leaves the old output intact and nothing else;
 * a run killed with SIGKILL leaves temporary files that the next run removes. */
#define _XOPEN_SOURCE 700
#define _DEFAULT_SOURCE
#include "testutil.h"

#include <dirent.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define FAST "--res 32x24 --spacing 0.08r --passes 1 --quiet"
/* saved points take no scene or solve options */
#define FAST_POINTS "--res 32x24 --quiet"

/* A fresh, empty folder under the test tree for one test. */
static const char *fresh_dir(const char *name)
{
    static char dir[4096];
    snprintf(dir, sizeof dir, "%s", tu_tmp(name));
    char cmd[8300];
    snprintf(cmd, sizeof cmd, "rm -rf '%s' && mkdir -p '%s'", dir, dir);
    assert_int_equal(tu_run(cmd, NULL), 0);
    return dir;
}

static int cli(const char *args, const char *log)
{
    char cmd[16384];
    snprintf(cmd, sizeof cmd, "'%s' %s", CLS_CLI_PATH, args);
    return tu_run(cmd, log);
}

/* Names in dir (hidden ones too), sorted, space-separated, into buf. */
static const char *listing(const char *dir, char *buf, size_t cap)
{
    char cmd[8300];
    snprintf(cmd, sizeof cmd, "ls -A '%s' | sort | tr '\\n' ' ' > '%s/../listing.txt'", dir, dir);
    assert_int_equal(tu_run(cmd, NULL), 0);
    char path[8300];
    snprintf(path, sizeof path, "%s/../listing.txt", dir);
    char *s = tu_slurp(path, NULL);
    snprintf(buf, cap, "%s", s ? s : "");
    free(s);
    return buf;
}

static void put(const char *dir, const char *name, const char *text)
{
    char path[8300];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    assert_int_equal(tu_write_file(path, text, strlen(text)), 0);
}

static void expect_content(const char *dir, const char *name, const char *text)
{
    char path[8300];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    char *s = tu_slurp(path, NULL);
    if (!s || strcmp(s, text) != 0)
        fail_msg("%s: expected its old content \"%s\", found \"%.40s\"", path, text,
                 s ? s : "(missing)");
    free(s);
}

static void test_no_output_names_an_input(void **state)
{
    (void)state;
    const char *d = fresh_dir("outputs-inputs");
    char args[16384], log[8300];
    snprintf(log, sizeof log, "%s.log", d);
    /* a saved point set as input, then outputs that name it, one way or another */
    snprintf(args, sizeof args, "solve -o '%s/p.ply' --spacing 0.1r --passes 1 --quiet", d);
    assert_int_equal(cli(args, NULL), 0);
    put(d, "t.csv", "0,1,1,1\n180,1,1,1\n");
    char cmd[8300];
    snprintf(cmd, sizeof cmd, "mkdir '%s/sub'", d);
    assert_int_equal(tu_run(cmd, NULL), 0);
    char ply[8300];
    snprintf(ply, sizeof ply, "%s/p.ply", d);
    char *before = tu_slurp(ply, NULL);
    assert_non_null(before);
    const char *cases[] = {
        "render --points '%1$s/p.ply' -o '%1$s/x.png' --stats '%1$s/p.ply' " FAST_POINTS,
        "render --points '%1$s/p.ply' -o '%1$s/x.exr' --export-density '%1$s/p.ply' " FAST_POINTS,
        "render --points '%1$s/sub/../p.ply' -o '%1$s/x.png' --stats '%1$s/./p.ply' " FAST_POINTS,
        "render -o '%1$s/x.png' --phase 'table:%1$s/t.csv' --stats '%1$s/t.csv' " FAST,
        "render -o '%1$s/t.csv.png' --phase 'table:%1$s/t.csv' --export-density '%1$s/t' " FAST
        " --stats '%1$s/t.json'",
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; ++i) {
        snprintf(args, sizeof args, cases[i], d);
        int rc = cli(args, log);
        char *msg = tu_slurp(log, NULL);
        const char *want = i < 4 ? "no input is ever written over" : "are the same file";
        if (rc != 2 || !msg || !strstr(msg, want))
            fail_msg("case %zu: exit %d, \"%s\": expected a refusal: \"%s\"", i, rc,
                     msg ? msg : "", want);
        free(msg);
    }
    char *after = tu_slurp(ply, NULL);
    assert_non_null(after);
    assert_string_equal(before, after);
    expect_content(d, "t.csv", "0,1,1,1\n180,1,1,1\n");
    free(before);
    free(after);
    /* two outputs that are one file (one through a symbolic link) */
    snprintf(cmd, sizeof cmd, "ln -s x.png '%s/link.png'", d);
    assert_int_equal(tu_run(cmd, NULL), 0);
    snprintf(args, sizeof args, "render -o '%1$s/link.png' --stats '%1$s/x.png' " FAST, d);
    assert_int_equal(cli(args, NULL), 2);
    snprintf(args, sizeof args, "render -o '%1$s/y.exr' --export-density '%1$s/y' --stats "
                                "'%1$s/y.json' " FAST, d);
    assert_int_equal(cli(args, NULL), 2);
}

/* A missing or unwritable folder for any output is refused before the work:
 * no other output appears. */
static void test_output_folders_checked_first_all_or_none(void **state)
{
    (void)state;
    const char *d = fresh_dir("outputs-folders");
    char args[16384], list[4096];
    snprintf(args, sizeof args, "render -o '%1$s/x.png' --stats '%1$s/nodir/s.json' " FAST, d);
    assert_int_equal(cli(args, NULL), 2);
    snprintf(args, sizeof args,
             "render -o '%1$s/x.png' --export-density '%1$s/nodir/d' " FAST, d);
    assert_int_equal(cli(args, NULL), 2);
    assert_string_equal(listing(d, list, sizeof list), "");
    /* a failure after some outputs were made leaves none of them: the density
     * export is made from a plain point cloud (no light), then the render
     * refuses the unsolved points */
    char ply[8192];
    int len = snprintf(ply, sizeof ply, "ply\nformat ascii 1.0\nelement vertex 125\n"
                                        "property float x\nproperty float y\nproperty float z\n"
                                        "end_header\n");
    for (int i = 0; i < 125; ++i)
        len += snprintf(ply + len, sizeof ply - (size_t)len, "%g %g %g\n", 0.1 * (i % 5),
                        0.1 * (i / 5 % 5), 0.1 * (i / 25));
    put(d, "cloud.ply", ply);
    put(d, "old.png", "old");
    snprintf(args, sizeof args,
             "render --points '%1$s/cloud.ply' -o '%1$s/old.png' --export-density '%1$s/d' "
             "--stats '%1$s/s.json' --quiet", d);
    assert_int_equal(cli(args, NULL), 1);
    assert_string_equal(listing(d, list, sizeof list), "cloud.ply old.png ");
    expect_content(d, "old.png", "old");
}

/* 250 characters is a legal file name; its temporary name must fit too. */
static void test_long_output_name(void **state)
{
    (void)state;
    const char *d = fresh_dir("outputs-long");
    char name[300], args[16384], list[4096];
    memset(name, 'n', 246);
    snprintf(name + 246, sizeof name - 246, ".png");
    assert_int_equal(strlen(name), 250);
    snprintf(args, sizeof args, "render -o '%s/%s' " FAST, d, name);
    assert_int_equal(cli(args, NULL), 0);
    char want[400];
    snprintf(want, sizeof want, "%s ", name);
    assert_string_equal(listing(d, list, sizeof list), want);
}

/* Staged outputs keep their names: the density export's JSON names its raw
 * file as it ends up, and nothing else is left beside them. */
static void test_staged_export_names_its_file(void **state)
{
    (void)state;
    const char *d = fresh_dir("outputs-export");
    char args[16384], list[4096], json[8300];
    snprintf(args, sizeof args,
             "render -o '%1$s/x.exr' --export-density '%1$s/grid.raw' --stats '%1$s/s.json' " FAST,
             d);
    assert_int_equal(cli(args, NULL), 0);
    assert_string_equal(listing(d, list, sizeof list), "grid.raw grid.raw.json s.json x.exr ");
    snprintf(json, sizeof json, "%s/grid.raw.json", d);
    char *text = tu_slurp(json, NULL);
    assert_non_null(text);
    if (!strstr(text, "\"file\": \"grid.raw\""))
        fail_msg("%s does not name grid.raw: %.200s", json, text);
    free(text);
}

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

/* Starts the CLI with args (split on spaces, no quoting) in the background. */
static pid_t start(char *args)
{
    char *argv[64];
    int n = 0;
    argv[n++] = (char *)CLS_CLI_PATH;
    for (char *t = strtok(args, " "); t && n < 63; t = strtok(NULL, " "))
        argv[n++] = t;
    argv[n] = NULL;
    pid_t pid = fork();
    if (pid == 0) {
        execv(CLS_CLI_PATH, argv);
        _exit(127);
    }
    return pid;
}

/* SIGINT and SIGTERM at many points of a run, from the start to the write:
 * afterwards the folder holds the old output, unchanged, and nothing else, or,
 * when the signal came once the outputs were committed, both new outputs
 * complete; never one new output without the other, nor a staged file. */
static void test_interrupted_runs_leave_old_output(void **state)
{
    (void)state;
    const char *d = fresh_dir("outputs-signals");
    char args[8300], list[4096];
    /* how long a whole run takes here, to spread the signals over it */
    snprintf(args, sizeof args, "render -o %s/probe.exr --stats %s/probe.json " FAST, d, d);
    double t0 = now();
    pid_t p = start(args);
    int st;
    waitpid(p, &st, 0);
    double whole = now() - t0;
    assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 0);
    char cmd[8300];
    snprintf(cmd, sizeof cmd, "rm -f '%s'/probe.*", d);
    tu_run(cmd, NULL);
    put(d, "out.exr", "old");
    int interrupted = 0;
    for (int k = 0; k < 12; ++k) {
        snprintf(args, sizeof args, "render -o %s/out.exr --stats %s/s.json " FAST, d, d);
        p = start(args);
        /* 5 % .. 82 % of a run as long as the probe; a loaded machine (CI
         * runs tests side by side) may finish a run sooner or later */
        double at = whole * (0.05 + 0.07 * k);
        usleep((useconds_t)(at * 1e6));
        kill(p, k % 2 ? SIGTERM : SIGINT);
        waitpid(p, &st, 0);
        int done = WIFEXITED(st) && WEXITSTATUS(st) == 0;
        if (WIFSIGNALED(st)) {
            listing(d, list, sizeof list);
            char path[8300];
            snprintf(path, sizeof path, "%s/out.exr", d);
            char *now_out = tu_slurp(path, NULL);
            int old = now_out && !strcmp(now_out, "old");
            free(now_out);
            if (!strcmp(list, "out.exr ") && old)
                ++interrupted; /* stopped before the commit: nothing new */
            else if (!strcmp(list, "out.exr s.json ") && !old)
                done = 1; /* stopped after the commit: all new */
            else
                fail_msg("signal %d at %.2f s: left \"%s\" (out.exr %s)", k % 2 ? SIGTERM : SIGINT,
                         at, list, old ? "old" : "new");
        }
        if (done) { /* the new outputs, complete: back to the old state */
            snprintf(cmd, sizeof cmd, "rm -f '%s/s.json' && echo -n old > '%s/out.exr'", d, d);
            tu_run(cmd, NULL);
        }
    }
    print_message("%d of 12 runs interrupted (a run takes %.2f s)\n", interrupted, whole);
    assert_true(interrupted >= 4);
}

/* A run killed by SIGKILL cannot clean up; the next run into the folder
 * removes what a dead process left, and nothing of a live one. */
static void test_stale_temporary_files_removed(void **state)
{
    (void)state;
    const char *d = fresh_dir("outputs-stale");
    char args[16384], list[4096];
    /* a pid that does not exist: above the kernel's pid_max */
    put(d, ".cls-2147483646-out.exr", "half");
    put(d, ".cls-2147483646-99999999-nnnn.png", "half");
    char mine[64];
    snprintf(mine, sizeof mine, ".cls-%ld-keep.exr", (long)getpid()); /* alive: kept */
    put(d, mine, "live");
    snprintf(args, sizeof args, "render -o '%s/out.png' " FAST, d);
    assert_int_equal(cli(args, NULL), 0);
    char want[128];
    snprintf(want, sizeof want, "%s out.png ", mine);
    assert_string_equal(listing(d, list, sizeof list), want);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_no_output_names_an_input),
        cmocka_unit_test(test_output_folders_checked_first_all_or_none),
        cmocka_unit_test(test_long_output_name),
        cmocka_unit_test(test_staged_export_names_its_file),
        cmocka_unit_test(test_interrupted_runs_leave_old_output),
        cmocka_unit_test(test_stale_temporary_files_removed),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
