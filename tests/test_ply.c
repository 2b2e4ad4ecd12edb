/* The PLY reader refuses what would hang it or render wrong: FIFOs and devices (as
 * the file or as its phase table), every value outside what a solve could have
 * written, a cloud whose render grid would not fit, and it names the file in the
 * render's "not solved" message. Every input is generated here. The CLI test needs
 * OpenCL (PoCL); the rest does not. */
#define _POSIX_C_SOURCE 200809L
#include "testutil.h"
#include "io/io.h"

#include <float.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/* A regression that blocks (a FIFO opened for reading) fails instead of hanging. */
static void on_alarm(int sig)
{
    (void)sig;
    static const char msg[] = "test_ply: timed out: the reader blocked\n";
    ssize_t w = write(2, msg, sizeof msg - 1);
    (void)w;
    _exit(1);
}

static void arm(unsigned seconds)
{
    signal(SIGALRM, on_alarm);
    alarm(seconds);
}

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* A 3x3x3 lattice of spacing 0.1 around (1, 2, 3), solved: what cls_solve writes. */
static cls_points *valid_points(void)
{
    cls_points *p;
    tu_assert_ok(cls__points_alloc(27, &p));
    for (size_t i = 0; i < 27; i++) {
        p->p[3 * i] = 0.1f * (float)(i % 3) - 0.1f;
        p->p[3 * i + 1] = 0.1f * (float)(i / 3 % 3) - 0.1f;
        p->p[3 * i + 2] = 0.1f * (float)(i / 9) - 0.1f;
        p->l[3 * i + 1] = -1.0f;
        for (int c = 0; c < 3; c++) {
            p->cd[3 * i + c] = 0.5f;
            p->ci[3 * i + c] = 0.75f;
            p->co[3 * i + c] = 0.125f;
        }
        p->r[i] = 0.5f;
        p->d[i] = 1.0f;
    }
    p->origin[0] = 1;
    p->origin[1] = 2;
    p->origin[2] = 3;
    p->spacing = 0.1;
    p->sigma_e = 10;
    p->iteration = CLS_ITER_ORDERS;
    p->solved = 1;
    p->sun_dir[1] = -1;
    return p;
}

/* Writes p (the writer checks nothing) and destroys it; returns the path. */
static const char *write_points(cls_points *p, const char *name)
{
    const char *path = tu_tmp(name);
    tu_assert_ok(cls_points_write_ply(p, path));
    cls_points_destroy(p);
    return path;
}

static void expect_ok(const char *path, const char *what)
{
    cls_points *p = NULL;
    cls_status s = cls_points_read_ply(path, &p);
    if (s != CLS_OK)
        fail_msg("%s: refused: %s", what, cls_last_error());
    cls_points_destroy(p);
}

/* Refused with `status`, out NULL, the message naming the file and `needle`. */
static void expect_refused(const char *path, cls_status status, const char *needle,
                           const char *what)
{
    cls_points *p = (cls_points *)1;
    cls_status s = cls_points_read_ply(path, &p);
    if (s == CLS_OK) {
        cls_points_destroy(p);
        fail_msg("%s: %s was accepted", what, path);
    }
    if (p != NULL)
        fail_msg("%s: out not NULL after an error", what);
    const char *msg = cls_last_error();
    if (s != status || !strstr(msg, path) || !strstr(msg, needle))
        fail_msg("%s: got %s \"%s\", expected %s naming the file and \"%s\"", what,
                 cls_status_string(s), msg, cls_status_string(status), needle);
}

enum { A_P, A_L, A_CI, A_CO, A_CD, A_R, A_D };

/* Valid points with array `a`, component c of vertex 17, set to v. */
static const char *with_value(int a, int c, float v)
{
    cls_points *p = valid_points();
    float *arr[] = {p->p, p->l, p->ci, p->co, p->cd, p->r, p->d};
    arr[a][(a >= A_R ? 1 : 3) * 17 + (a >= A_R ? 0 : c)] = v;
    return write_points(p, "value.ply");
}

static void refuse_value(int a, int c, float v, const char *needle)
{
    expect_refused(with_value(a, c, v), CLS_ERROR_INVALID_ARGUMENT, needle, needle);
}

static void accept_value(int a, int c, float v, const char *what)
{
    expect_ok(with_value(a, c, v), what);
}

static const char *write_text(const char *name, const char *text)
{
    const char *path = tu_tmp(name);
    assert_int_equal(tu_write_file(path, text, strlen(text)), 0);
    return path;
}

#define ASC "ply\nformat ascii 1.0\n"
#define XYZ "property float x\nproperty float y\nproperty float z\n"

/* ---------------------------------------------------------------- not files */

static void test_ply_fifo_and_devices(void **state)
{
    (void)state;
    char dir[4096], fifo[4200];
    snprintf(dir, sizeof dir, "%s", tu_tmp("fifo.XXXXXX"));
    assert_non_null(mkdtemp(dir));
    snprintf(fifo, sizeof fifo, "%s/points.ply", dir);
    assert_int_equal(mkfifo(fifo, 0600), 0);
    arm(20);
    double t0 = now();
    /* No writer: a blocking open would wait forever. */
    expect_refused(fifo, CLS_ERROR_IO, "not a regular file", "a FIFO as the PLY");
    expect_refused("/dev/zero", CLS_ERROR_IO, "not a regular file", "/dev/zero as the PLY");
    expect_refused(dir, CLS_ERROR_IO, "not a regular file", "a directory as the PLY");

    /* The phase table the PLY names: the render would read it. */
    const char *targets[] = {fifo, "/dev/zero"};
    for (int k = 0; k < 2; k++) {
        cls_points *p = valid_points();
        cls_phase ph;
        char spec[4300];
        snprintf(spec, sizeof spec, "table:%s", targets[k]);
        tu_assert_ok(cls_phase_parse(spec, &ph));
        cls__points_set_phase(p, &ph);
        const char *path = write_points(p, "table.ply");
        char needle[4400];
        snprintf(needle, sizeof needle, "%s: not a regular file", targets[k]);
        expect_refused(path, CLS_ERROR_IO, needle, spec);
    }
    if (now() - t0 > 5)
        fail_msg("refusing FIFOs and devices took %.1f s", now() - t0);
    alarm(0);
    /* A table that is a regular file, or not there yet (reported when read), is kept. */
    cls_points *p = valid_points();
    cls_phase ph;
    tu_assert_ok(cls_phase_parse("table:" CLS_SOURCE_DIR "/assets/mie-reff10-veff0.1.csv", &ph));
    cls__points_set_phase(p, &ph);
    expect_ok(write_points(p, "table.ply"), "a regular phase table");
    unlink(fifo);
    rmdir(dir);
}

/* ---------------------------------------------------------------- values */

static void test_ply_light_range(void **state)
{
    (void)state;
    refuse_value(A_CO, 1, -1.0f, "vertex 17: co_g = -1 must lie in [0, 1e20]");
    refuse_value(A_CD, 0, -0.5f, "vertex 17: cd_r = -0.5 must lie in [0, 1e20]");
    refuse_value(A_CI, 2, -1e-30f, "vertex 17: ci_b = -1e-30 must lie in [0, 1e20]");
    refuse_value(A_CI, 0, FLT_MAX, "vertex 17: ci_r = 3.40282e+38 must lie in [0, 1e20]");
    accept_value(A_CI, 0, 1e20f, "light at the solver's cap");
    accept_value(A_CO, 0, -0.0f, "light -0");
}

static void test_ply_ratio_range(void **state)
{
    (void)state;
    refuse_value(A_R, 0, 5.0f, "vertex 17: r = 5 must lie in [0, 1]");
    refuse_value(A_R, 0, -1.0f, "vertex 17: r = -1 must lie in [0, 1]");
    accept_value(A_R, 0, 0.0f, "r = 0");
    accept_value(A_R, 0, 1.0f, "r = 1");
}

static void test_ply_direction(void **state)
{
    (void)state;
    refuse_value(A_L, 1, 0.0f, "vertex 17: l = (0, 0, 0) has length 0");
    refuse_value(A_L, 1, -2.0f, "vertex 17: l = (0, -2, 0) has length 2");
    refuse_value(A_L, 0, NAN, "vertex 17: lx = ");
    /* Where r = 0 the direction is not used: any finite l will do. */
    cls_points *p = valid_points();
    p->r[17] = 0;
    p->l[3 * 17 + 1] = 0;
    expect_ok(write_points(p, "r0.ply"), "l = 0 where r = 0");
    /* The sun of a solve is a unit vector too. */
    p = valid_points();
    p->sun_dir[1] = 0;
    expect_refused(write_points(p, "sun.ply"), CLS_ERROR_INVALID_ARGUMENT,
                   "'comment sun_dir' (0, 0, 0) has length 0", "sun_dir 0");
}

static void test_ply_density_range(void **state)
{
    (void)state;
    refuse_value(A_D, 0, 1.5f, "vertex 17: d = 1.5 must lie in [0, 1]");
    refuse_value(A_D, 0, -0.5f, "vertex 17: d = -0.5 must lie in [0, 1]");
    accept_value(A_D, 0, 0.0f, "d = 0");
    /* Another tool's "density" is named as the file names it. */
    const char *path = write_text("density.ply", ASC "element vertex 2\n" XYZ
                                  "property float density\nend_header\n0 0 0 1\n1 0 0 2\n");
    expect_refused(path, CLS_ERROR_INVALID_ARGUMENT, "vertex 1: density = 2 must lie in [0, 1]",
                   "density 2");
}

static void test_ply_sigma_e(void **state)
{
    (void)state;
    cls_points *p = valid_points();
    p->sigma_e = 0;
    expect_refused(write_points(p, "sigma.ply"), CLS_ERROR_INVALID_ARGUMENT,
                   "'comment sigma_e' = 0", "solved with sigma_e 0");
    p = valid_points();
    p->sigma_e = -1;
    expect_refused(write_points(p, "sigma.ply"), CLS_ERROR_IO, "sigma_e", "sigma_e -1");
    p = valid_points();
    p->sigma_e = 1e39;
    expect_refused(write_points(p, "sigma.ply"), CLS_ERROR_INVALID_ARGUMENT,
                   "optical thickness", "sigma_e 1e39");
    p = valid_points();
    p->sigma_e = 1e8; /* over the cloud's 0.2: 2e7 */
    expect_refused(write_points(p, "sigma.ply"), CLS_ERROR_INVALID_ARGUMENT,
                   "optical thickness of 2e+07", "sigma_e 1e8");
    p = valid_points();
    p->sigma_e = 1e6; /* 2e5: dense, but allowed */
    expect_ok(write_points(p, "sigma.ply"), "sigma_e 1e6");
    /* Unsolved points carry no extinction yet. */
    p = valid_points();
    p->sigma_e = 0;
    p->solved = 0;
    expect_ok(write_points(p, "sigma.ply"), "unsolved with sigma_e 0");
}

static void test_ply_nonfinite(void **state)
{
    (void)state;
    refuse_value(A_P, 0, INFINITY, "vertex 17: x = inf is not a finite float");
    refuse_value(A_CI, 1, NAN, "vertex 17: ci_g = ");
    refuse_value(A_R, 0, -INFINITY, "vertex 17: r = -inf is not a finite float");
    refuse_value(A_D, 0, NAN, "vertex 17: d = ");
    /* In the header: every comment number must be finite. */
    const char *fields[] = {"origin", "spacing", "sigma_e", "sun_dir"};
    for (int k = 0; k < 4; k++) {
        cls_points *p = valid_points();
        double *v[] = {&p->origin[1], &p->spacing, &p->sigma_e, &p->sun_dir[2]};
        *v[k] = k % 2 ? NAN : INFINITY;
        expect_refused(write_points(p, "header.ply"), CLS_ERROR_IO, fields[k], fields[k]);
    }
    /* Another tool's doubles that no float holds. */
    const char *path =
        write_text("double.ply", ASC "comment origin 0 0 0\nelement vertex 1\n"
                                 "property double x\nproperty double y\nproperty double z\n"
                                 "end_header\n0 1e39 0\n");
    expect_refused(path, CLS_ERROR_INVALID_ARGUMENT, "vertex 0: y = 1e+39 is not a finite float",
                   "y = 1e39");
}

static void test_ply_origin(void **state)
{
    (void)state;
    cls_points *p = valid_points();
    p->origin[0] = 1e300;
    expect_refused(write_points(p, "origin.ply"), CLS_ERROR_UNSUPPORTED,
                   "'comment origin' (1e+300, 2, 3) lies more than 1e10 spacings", "origin 1e300");
    /* Without an origin the positions' centre is the origin. */
    const char *path = write_text("far.ply", ASC "element vertex 2\n"
                                  "property double x\nproperty double y\nproperty double z\n"
                                  "end_header\n1e300 0 0\n1e300 1 0\n");
    expect_refused(path, CLS_ERROR_UNSUPPORTED, "the points' centre (1e+300, 0.5, 0)",
                   "points at 1e300");
    p = valid_points();
    p->origin[0] = 6.4e6; /* an Earth-centred frame, 1 dm spacing: fine */
    expect_ok(write_points(p, "origin.ply"), "origin 6.4e6");
}

static void test_ply_spacing(void **state)
{
    (void)state;
    const double bad[] = {0, -0.1, 1e-300, 1e300};
    const char *needles[] = {"spacing", "spacing", "'comment spacing' 1e-300 lies outside",
                             "'comment spacing' 1e+300 lies outside"};
    for (int k = 0; k < 4; k++) {
        cls_points *p = valid_points();
        p->spacing = bad[k];
        expect_refused(write_points(p, "spacing.ply"), k < 2 ? CLS_ERROR_IO : CLS_ERROR_UNSUPPORTED,
                       needles[k], needles[k]);
    }
    /* An estimated spacing too: points 1e-20 apart. */
    const char *path = write_text("tiny.ply", ASC "element vertex 2\n" XYZ
                                  "end_header\n0 0 0\n1e-20 0 0\n");
    expect_refused(path, CLS_ERROR_UNSUPPORTED, "the estimated spacing 1e-20 lies outside",
                   "estimated spacing 1e-20");
}

/* The field's settings ('comment field': density, noise, noise scale, edge,
 * seed and, since the render's octaves follow it, the fill's quality) are
 * refused when malformed: a quality outside [2/32, 1000], or words after it. */
static void test_ply_field_comment(void **state)
{
    (void)state;
    const char *bad[] = {"1 0.35 0.5 0.03 1 0", "1 0.35 0.5 0.03 1 2000", "1 0.35 0.5 0.03 1 2 x",
                         "1 0.35 0.5 0.03"};
    for (int k = 0; k < 4; k++) {
        char text[512], name[32];
        snprintf(text, sizeof text,
                 ASC "comment field %s\nelement vertex 2\n" XYZ "end_header\n0 0 0\n1 0 0\n",
                 bad[k]);
        snprintf(name, sizeof name, "field%d.ply", k);
        const char *path = write_text(name, text);
        expect_refused(path, CLS_ERROR_IO, "malformed 'comment field'", bad[k]);
        expect_refused(path, CLS_ERROR_IO, name, bad[k]);
    }
}

/* ---------------------------------------------------------------- grid limit */

static void test_ply_grid_limit(void **state)
{
    (void)state;
    /* The render grid runs from lo - h to hi + 1.0001 h: an extent of E spacings
     * needs floor(E + 2.0001) + 1 cells, fewer than 2^20 = 1048576. */
    char text[512];
    snprintf(text, sizeof text,
             ASC "comment spacing 1\nelement vertex 2\n" XYZ "end_header\n0 0 0\n%d 0 0\n",
             1048572);
    expect_ok(write_text("grid-ok.ply", text), "1048575 cells");
    snprintf(text, sizeof text,
             ASC "comment spacing 1\nelement vertex 2\n" XYZ "end_header\n0 0 0\n%d 0 0\n",
             1048573);
    expect_refused(write_text("grid.ply", text), CLS_ERROR_UNSUPPORTED,
                   "the points span 1.04857e+06 along x, 1.05e+06 cells of the spacing 1",
                   "1048576 cells");
    /* A solved cloud with a fine spacing. */
    cls_points *p = valid_points();
    p->spacing = 1e-7;
    expect_refused(write_points(p, "grid-solved.ply"), CLS_ERROR_UNSUPPORTED,
                   "render grid has at most 1048575 cells an axis", "spacing 1e-7");
}

/* ---------------------------------------------------------------- the render */

static void test_ply_unsolved_render(void **state)
{
    (void)state;
    /* Another tool's point cloud: positions only, no light. */
    char text[4096];
    int n = snprintf(text, sizeof text, ASC "element vertex 27\n" XYZ "end_header\n");
    for (int i = 0; i < 27; i++)
        n += snprintf(text + n, sizeof text - (size_t)n, "%d %d %d\n", i % 3, i / 3 % 3, i / 9);
    char ply[4096], png[4096], log[4096], cmd[16384];
    snprintf(ply, sizeof ply, "%s", write_text("unsolved.ply", text));
    snprintf(png, sizeof png, "%s", tu_tmp("unsolved.png"));
    snprintf(log, sizeof log, "%s", tu_tmp("unsolved.log"));
    remove(png);
    snprintf(cmd, sizeof cmd, "'%s' render --points '%s' -o '%s' --res 32x24", CLS_CLI_PATH, ply,
             png);
    int rc = tu_run(cmd, log);
    char *out = tu_slurp(log, NULL);
    assert_non_null(out);
    char needle[4200];
    snprintf(needle, sizeof needle, "%s: the points have not been solved", ply);
    if (rc != 1 || !strstr(out, needle) || !strstr(out, "--method pathtrace") ||
        !strstr(out, "clscatter solve"))
        fail_msg("exit %d, output \"%s\": expected 1 and a message naming %s, "
                 "--method pathtrace and clscatter solve",
                 rc, out, ply);
    free(out);
    assert_false(tu_file_exists(png));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_ply_fifo_and_devices), cmocka_unit_test(test_ply_light_range),
        cmocka_unit_test(test_ply_ratio_range),      cmocka_unit_test(test_ply_direction),
        cmocka_unit_test(test_ply_density_range),    cmocka_unit_test(test_ply_sigma_e),
        cmocka_unit_test(test_ply_nonfinite),        cmocka_unit_test(test_ply_origin),
        cmocka_unit_test(test_ply_spacing),          cmocka_unit_test(test_ply_grid_limit),
        cmocka_unit_test(test_ply_field_comment),
        cmocka_unit_test(test_ply_unsolved_render),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
