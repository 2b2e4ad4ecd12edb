/* Work and values the options allow are bounded and refused before the work:
 * a typed 0 that the library would read as "the default", a soft edge wider
 * than the cloud, a pass count or a march step past their bounds, a sun or sky
 * that would overflow the image; long stages report progress with the time
 * left; a kernel cache PoCL cannot write is named. Through the CLI, as an
 * artist meets them. */
#include "testutil.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FAST "--res 32x24 --spacing 0.08r --passes 1"

/* Runs the CLI; its exit status, and its stderr in *text (free it). */
static int cli(const char *args, char **text)
{
    const char *log = tu_tmp("cli.log");
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "'%s' %s", CLS_CLI_PATH, args);
    int rc = tu_run(cmd, log);
    *text = tu_slurp(log, NULL);
    if (!*text)
        *text = calloc(1, 1);
    return rc;
}

/* The run fails with `status`, names `needle`, and did no work: no solve and
 * no render started, no output. */
static void expect_refused_early(const char *opts, int status, const char *needle)
{
    char out[4096];
    snprintf(out, sizeof out, "%s", tu_tmp("limits.png"));
    remove(out);
    char args[4096], *text;
    snprintf(args, sizeof args, "render -o '%s' %s", out, opts);
    int rc = cli(args, &text);
    if (rc != status || !strstr(text, needle) || strstr(text, "scattering pass") ||
        strstr(text, "rendering ") || tu_file_exists(out))
        fail_msg("%s: exit %d (expected %d), stderr \"%s\": expected an early refusal naming "
                 "\"%s\"",
                 opts, rc, status, text, needle);
    free(text);
}

static void test_typed_zero_that_means_default_is_refused(void **state)
{
    (void)state;
    expect_refused_early("--sun-intensity 0", 2, "--sun-intensity");
    expect_refused_early("--mie-scale 0", 2, "--mie-scale");
    expect_refused_early("--iso-scale 0", 2, "--iso-scale");
}

static void test_soft_edge_wider_than_the_cloud(void **state)
{
    (void)state;
    expect_refused_early("--edge 1e300", 1, "--edge");
    expect_refused_early("--edge 0.6r", 1, "wider than half the cloud");
}

static void test_work_bounds(void **state)
{
    (void)state;
    expect_refused_early("--passes 1000000000", 1, "--passes");
    expect_refused_early("--step 1e-6", 1, "samples a ray");
    expect_refused_early("--method pathtrace --spp 16777217", 1, "--spp");
}

static void test_light_that_would_overflow(void **state)
{
    (void)state;
    expect_refused_early("--sky 1e39,0,0", 1, "--sky");
    expect_refused_early("--sun-intensity 1e39", 1, "overflows");
    expect_refused_early("--sun-color 1e30,1,1", 1, "--sun-color");
}

/* A half-float EXR cannot hold a value past 65504: refused at the write, with
 * no file, rather than written as infinity. */
static void test_half_float_overflow_refused(void **state)
{
    (void)state;
    char out[4096], args[4096], *text;
    snprintf(out, sizeof out, "%s", tu_tmp("half.exr"));
    remove(out);
    snprintf(args, sizeof args, "render -o '%s' --half --sun-intensity 1e9 " FAST " --quiet", out);
    int rc = cli(args, &text);
    if (rc != 1 || !strstr(text, "past the largest half float") || tu_file_exists(out))
        fail_msg("exit %d, \"%s\": expected a refusal and no file", rc, text);
    free(text);
    /* the same light in a float EXR is written */
    snprintf(args, sizeof args, "render -o '%s' --sun-intensity 1e9 " FAST " --quiet", out);
    assert_int_equal(cli(args, &text), 0);
    free(text);
    assert_true(tu_file_exists(out));
}

/* A path tracer run on a pipe: plain progress lines with the elapsed time and
 * the samples done, the last complete. */
static void test_progress_lines(void **state)
{
    (void)state;
    char args[4096], *text;
    char out[4096];
    snprintf(out, sizeof out, "%s", tu_tmp("progress.png"));
    snprintf(args, sizeof args, "render -o '%s' --method pathtrace --spp 40 --res 64x48", out);
    assert_int_equal(cli(args, &text), 0);
    if (!strstr(text, "path tracing 40/40, "))
        fail_msg("no final progress line in \"%s\"", text);
    assert_null(strchr(text, '\r')); /* not a terminal: no carriage returns */
    free(text);
    snprintf(args, sizeof args, "render -o '%s' --res 32x24 --spacing 0.08r --passes 3", out);
    assert_int_equal(cli(args, &text), 0);
    if (!strstr(text, "scattering pass 3/3, "))
        fail_msg("no final pass line in \"%s\"", text);
    free(text);
}

/* PoCL offers no device when it cannot write its kernel cache: say so. */
static void test_unwritable_kernel_cache_named(void **state)
{
    (void)state;
    char file[4096];
    snprintf(file, sizeof file, "%s", tu_tmp("not-a-folder"));
    assert_int_equal(tu_write_file(file, "x", 1), 0);
    char args[4096], *text;
    snprintf(args, sizeof args, "devices");
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "POCL_CACHE_DIR='%s/cache' '%s' %s", file, CLS_CLI_PATH, args);
    const char *log = tu_tmp("cache.log");
    int rc = tu_run(cmd, log);
    text = tu_slurp(log, NULL);
    assert_non_null(text);
    if (rc != 1 || !strstr(text, "POCL_CACHE_DIR") || !strstr(text, "not a folder"))
        fail_msg("exit %d, \"%s\": expected the kernel cache named", rc, text);
    free(text);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_typed_zero_that_means_default_is_refused),
        cmocka_unit_test(test_soft_edge_wider_than_the_cloud),
        cmocka_unit_test(test_work_bounds),
        cmocka_unit_test(test_light_that_would_overflow),
        cmocka_unit_test(test_half_float_overflow_refused),
        cmocka_unit_test(test_progress_lines),
        cmocka_unit_test(test_unwritable_kernel_cache_named),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
