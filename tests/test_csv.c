/* Phase tables as CSV (host/io/phase_csv.c), read as strictly as the glTF
 * reader: nothing blocks or spins (FIFOs, devices, NUL bytes), nothing wrong
 * renders (rows out of order, duplicate angles, trailing characters, a fifth
 * column, values whose normalisation overflows), lines of any length, and the
 * in-memory form (cls__phase_parse_csv) refuses and accepts exactly what the
 * file form does, with the same message. All inputs are generated here.
 * Also the points stage's quality check (docs/input-files.md). */
#define _POSIX_C_SOURCE 200809L
#include "testutil.h"
#include "io/io.h"

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

/* A test that would block or spin is killed by SIGALRM (the program fails,
 * it does not hang CTest for its 900 s). */
#define GUARD_S 20

static const char *dir(void)
{
    static char buf[4096];
    if (!buf[0]) {
        snprintf(buf, sizeof buf, "%s", tu_tmp("XXXXXX"));
        if (!mkdtemp(buf))
            fail_msg("mkdtemp %s: %s", buf, strerror(errno));
    }
    return buf;
}

static const char *path_in(const char *name)
{
    static char buf[4200];
    snprintf(buf, sizeof buf, "%s/%s", dir(), name);
    return buf;
}

/* A valid table, one row a line: value columns differ so that a mix-up shows. */
#define VALID "theta_deg,r,g,b\n0,4,2,1\n30,3,2,1\n90,1,1,1\n150,0.5,1,1\n180,0.25,1,2\n"

/* Reads text through the file form (written to name) and the in-memory form;
 * both must give `status`; the file form's message must hold every needle and
 * the in-memory form's must be the same. On CLS_OK *t holds the file form's
 * table (the in-memory one must equal it exactly). */
static void both(const char *name, const char *text, size_t len, cls_status status,
                 const char *const *needles, cls__phase_csv *t)
{
    const char *path = path_in(name);
    char p[4200];
    snprintf(p, sizeof p, "%s", path);
    assert_int_equal(tu_write_file(p, text, len), 0);
    cls__phase_csv a, b;
    alarm(GUARD_S);
    cls_status sa = cls__phase_read_csv(p, &a);
    alarm(0);
    char msg[1024];
    snprintf(msg, sizeof msg, "%s", cls_last_error());
    if (sa != status)
        fail_msg("%s: got %s \"%s\", expected %s", name, cls_status_string(sa), msg,
                 cls_status_string(status));
    for (size_t i = 0; needles && needles[i]; ++i)
        if (!strstr(msg, needles[i]))
            fail_msg("%s: \"%s\" does not mention \"%s\"", name, msg, needles[i]);
    alarm(GUARD_S);
    cls_status sb = cls__phase_parse_csv(text, len, p, &b);
    alarm(0);
    if (sb != sa || (sa != CLS_OK && strcmp(cls_last_error(), msg)))
        fail_msg("%s: in memory %s \"%s\", from the file %s \"%s\"", name,
                 cls_status_string(sb), cls_last_error(), cls_status_string(sa), msg);
    if (sa == CLS_OK) {
        assert_int_equal(a.n, b.n);
        assert_memory_equal(a.theta, b.theta, a.n * sizeof *a.theta);
        assert_memory_equal(a.val, b.val, 3 * a.n * sizeof *a.val);
        cls__phase_free_csv(&b);
        if (t)
            *t = a;
        else
            cls__phase_free_csv(&a);
    }
}

#define REFUSED(name, text, ...)                                                           \
    do {                                                                                   \
        static const char *const n_[] = {__VA_ARGS__, NULL};                               \
        both((name), (text), strlen(text), CLS_ERROR_INVALID_ARGUMENT, n_, NULL);          \
    } while (0)

static void assert_same_table(const cls__phase_csv *a, const cls__phase_csv *b, double rel)
{
    assert_int_equal(a->n, b->n);
    for (size_t i = 0; i < a->n; ++i) {
        tu_assert_near(a->theta[i], b->theta[i], 0, 0, "theta", i);
        for (int c = 0; c < 3; ++c)
            tu_assert_near(a->val[3 * i + c], b->val[3 * i + c], 0, rel, "value", 3 * i + c);
    }
}

/* ---------------------------------------------------------------- not files */

/* A FIFO with no writer: fopen() used to wait for one forever. */
static void test_fifo(void **state)
{
    (void)state;
    char p[4200];
    snprintf(p, sizeof p, "%s", path_in("table.fifo"));
    remove(p);
    assert_int_equal(mkfifo(p, 0600), 0);
    cls__phase_csv t;
    alarm(GUARD_S);
    tu_expect_status(cls__phase_read_csv(p, &t), CLS_ERROR_IO, "not a regular file (a FIFO)");
    assert_non_null(strstr(cls_last_error(), p));
    /* and through the public API, as --phase table:FILE does */
    char spec[4300];
    snprintf(spec, sizeof spec, "table:%s", p);
    cls_phase ph;
    tu_assert_ok(cls_phase_parse(spec, &ph));
    double v[3];
    tu_expect_status(cls_phase_eval(&ph, 0.1, v), CLS_ERROR_IO, "not a regular file");
    alarm(0);
    remove(p);
}

/* /dev/zero: NUL-only "lines" used to be skipped without end. */
static void test_dev_zero(void **state)
{
    (void)state;
    cls__phase_csv t;
    alarm(GUARD_S);
    tu_expect_status(cls__phase_read_csv("/dev/zero", &t), CLS_ERROR_IO,
                     "/dev/zero: not a regular file (a device)");
    alarm(0);
}

/* A directory used to be "needs rows from theta 0 to 180". */
static void test_directory(void **state)
{
    (void)state;
    cls__phase_csv t;
    alarm(GUARD_S);
    tu_expect_status(cls__phase_read_csv(dir(), &t), CLS_ERROR_IO,
                     "not a regular file (a directory)");
    alarm(0);
    assert_null(strstr(cls_last_error(), "needs rows"));
}

/* NUL bytes: an error naming the line, in a row, a comment or alone; and a
 * long run of them (what /dev/zero gives) ends at once in memory too. */
static void test_nul_bytes(void **state)
{
    (void)state;
    static const char in_row[] = "theta_deg,r,g,b\n0,1,1,1\n90,1\0,1,1\n180,1,1,1\n";
    static const char *const n3[] = {":3: a NUL byte", NULL};
    both("nul_row.csv", in_row, sizeof in_row - 1, CLS_ERROR_INVALID_ARGUMENT, n3, NULL);
    static const char alone[] = "0,1,1,1\n\0\0\0\n180,1,1,1\n";
    static const char *const n2[] = {":2: a NUL byte", NULL};
    both("nul_alone.csv", alone, sizeof alone - 1, CLS_ERROR_INVALID_ARGUMENT, n2, NULL);
    static const char comment[] = "0,1,1,1\n# a \0 comment\n180,1,1,1\n";
    both("nul_comment.csv", comment, sizeof comment - 1, CLS_ERROR_INVALID_ARGUMENT, n2, NULL);
    size_t big = (size_t)1 << 20;
    char *zeros = calloc(big, 1);
    assert_non_null(zeros);
    static const char *const n1[] = {":1: a NUL byte", NULL};
    both("nul_many.csv", zeros, big, CLS_ERROR_INVALID_ARGUMENT, n1, NULL);
    free(zeros);
}

/* ---------------------------------------------------------------- order */

/* Rows out of order used to render: the check compared degrees with radians. */
static void test_swapped_rows(void **state)
{
    (void)state;
    REFUSED("swapped.csv", "theta_deg,r,g,b\n0,1,1,1\n90,1,1,1\n45,1,1,1\n180,1,1,1\n",
            "swapped.csv:4:", "theta_deg 45 after 90 on line 3", "increase");
    /* the first angle below the previous one in radians but above it in degrees:
     * 1 degree after 0.5 is fine, 1 after 2 is not */
    REFUSED("swapped2.csv", "0,1,1,1\n2,1,1,1\n1,1,1,1\n180,1,1,1\n", ":3:",
            "theta_deg 1 after 2 on line 2");
}

/* A repeated angle used to be refused as "integrates to zero". */
static void test_duplicate_angle(void **state)
{
    (void)state;
    REFUSED("duplicate.csv", "theta_deg,r,g,b\n0,1,1,1\n90,1,1,1\n90,2,2,2\n180,1,1,1\n",
            "duplicate.csv:4: duplicate angle", "90", "line 3");
    assert_null(strstr(cls_last_error(), "integrates to zero"));
}

/* ---------------------------------------------------------------- columns */

static void test_trailing_garbage(void **state)
{
    (void)state;
    REFUSED("garbage.csv", "theta_deg,r,g,b\n0,1,1,1xyz\n180,1,1,1\n", "garbage.csv:2:",
            "column 4", "1xyz");
    REFUSED("garbage2.csv", "0,1,1,1\n90 x,1,1,1\n180,1,1,1\n", ":2:", "column 1");
    REFUSED("garbage3.csv", "0,1,1,1 # an inline comment\n180,1,1,1\n", ":1:", "column 4");
    REFUSED("empty_col.csv", "0,1,,1\n180,1,1,1\n", ":1: column 3 is empty");
    REFUSED("three_cols.csv", "0,1,1\n180,1,1,1\n", ":1: 3 columns");
}

static void test_fifth_column(void **state)
{
    (void)state;
    REFUSED("five.csv", "theta_deg,r,g,b\n0,1,1,1,5\n180,1,1,1\n", "five.csv:2:",
            "more than 4 columns");
    REFUSED("five2.csv", "0,1,1,1\n180,1,1,1,\n", ":2:", "more than 4 columns");
    REFUSED("header2.csv", "theta_deg,r,g,b\ntheta,r,g,b\n0,1,1,1\n180,1,1,1\n", ":2:",
            "a second header line");
    /* a row without its angle is not a header */
    REFUSED("no_angle.csv", ",1,1,1\n0,1,1,1\n180,1,1,1\n", ":1: not a row");
    REFUSED("half_header.csv", "theta,1,g,b\n0,1,1,1\n180,1,1,1\n", ":1: not a row");
}

/* ---------------------------------------------------------------- long lines */

/* A comment over 511 characters used to be split and its tail read as data. */
static void test_long_lines(void **state)
{
    (void)state;
    cls__phase_csv plain, commented, padded;
    both("plain.csv", VALID, strlen(VALID), CLS_OK, NULL, &plain);
    assert_int_equal(plain.n, 5);

    char *text = malloc(8192);
    assert_non_null(text);
    char comment[602];
    comment[0] = '#';
    for (int i = 1; i < 600; ++i)
        comment[i] = "x,1 "[i % 4];
    comment[600] = '\n';
    comment[601] = '\0';
    /* after the first row, where a tail read as data cannot pass for a header */
    snprintf(text, 8192, "theta_deg,r,g,b\n0,4,2,1\n%s30,3,2,1\n%s90,1,1,1\n150,0.5,1,1\n"
                         "180,0.25,1,2\n",
             comment, comment);
    assert_int_equal(strlen(comment), 601);
    both("comment600.csv", text, strlen(text), CLS_OK, NULL, &commented);
    assert_same_table(&commented, &plain, 0);

    /* a row padded to 700 characters */
    char pad[701];
    memset(pad, ' ', 700);
    pad[700] = '\0';
    snprintf(text, 8192, "theta_deg,r,g,b\n0,4,2,%s1\n30,3,2,1\n90,1,1,1\n150,0.5,1,1\n"
                         "180,0.25,1,2%s\n",
             pad, pad);
    both("padded.csv", text, strlen(text), CLS_OK, NULL, &padded);
    assert_same_table(&padded, &plain, 0);
    cls__phase_free_csv(&padded);

    /* CRLF line ends, a byte-order mark, blank lines and comments anywhere */
    snprintf(text, 8192, "\xEF\xBB\xBF# made by hand\r\n\r\ntheta_deg,r,g,b\r\n0,4,2,1\r\n"
                         "  30 , 3 ,\t2 , 1\r\n\r\n# a note\r\n90,1,1,1\r\n150,0.5,1,1\r\n"
                         "180,0.25,1,2");
    both("crlf.csv", text, strlen(text), CLS_OK, NULL, &padded);
    assert_same_table(&padded, &plain, 0);
    cls__phase_free_csv(&padded);
    cls__phase_free_csv(&commented);
    cls__phase_free_csv(&plain);
    free(text);
}

/* ---------------------------------------------------------------- values */

/* (1/2) int f sin of the piecewise-linear table, in long double (the short
 * first interval of the tests below loses digits to cancellation in double). */
static double half_integral(const cls__phase_csv *t, int c)
{
    long double s = 0;
    for (size_t i = 1; i < t->n; ++i) {
        long double a = t->theta[i - 1], b = t->theta[i], h = b - a;
        long double fa = t->val[3 * (i - 1) + c], fb = t->val[3 * i + c];
        s += fa * (cosl(a) - cosl(b)) + (fb - fa) * (sinl(b) - sinl(a) - h * cosl(b)) / h;
    }
    return (double)(0.5L * s);
}

/* Values near the top of the double range used to overflow the normalisation
 * and load as a table of zeros. */
static void test_huge_values(void **state)
{
    (void)state;
    cls__phase_csv ones, huge;
    both("ones.csv", "0,1,1,1\n90,1,1,1\n180,1,1,1\n", 27, CLS_OK, NULL, &ones);
    const char *text = "0,1.7e308,1.7e308,1.7e308\n90,1.7e308,1.7e308,1.7e308\n"
                       "180,1.7e308,1.7e308,1.7e308\n";
    both("huge.csv", text, strlen(text), CLS_OK, NULL, &huge);
    assert_same_table(&huge, &ones, 1e-15);
    for (int c = 0; c < 3; ++c)
        tu_assert_near(huge.val[c], 1.0, 0, 1e-15, "a constant table normalises to 1", c);
    cls__phase_free_csv(&huge);

    /* a peak at the top of the range over a small background: finite, normalised */
    text = "0,1.7e308,1,1\n1,1e300,1,1\n90,1,1,1\n180,1,1,1\n";
    both("peak.csv", text, strlen(text), CLS_OK, NULL, &huge);
    for (int c = 0; c < 3; ++c) {
        tu_assert_near(half_integral(&huge, c), 1.0, 0, 1e-12, "normalised", c);
    }
    for (size_t i = 0; i < 3 * huge.n; ++i)
        assert_true(isfinite(huge.val[i]));
    cls__phase_free_csv(&huge);
    cls__phase_free_csv(&ones);

    /* a value whose normalised size no float table can hold: refused */
    REFUSED("spike.csv", "0,1,1,1\n1e-20,0,1,1\n180,0,1,1\n", "channel r",
            "times its mean over the sphere");
    /* overflow to infinity in the text itself */
    REFUSED("inf.csv", "0,1e999,1,1\n180,1,1,1\n", ":1:", "finite");
    REFUSED("nan.csv", "0,1,nan,1\n180,1,1,1\n", ":1:", "finite");
    REFUSED("negative.csv", "0,1,1,-1\n180,1,1,1\n", ":1:", ">= 0");
    REFUSED("zero.csv", "0,1,0,1\n180,1,0,1\n", "channel g", "integrates to zero");
    REFUSED("range.csv", "0,1,1,1\n181,1,1,1\n", ":2:", "outside [0, 180]");
    REFUSED("ends.csv", "0,1,1,1\n170,1,1,1\n", "from theta 0 to 180");
    REFUSED("empty.csv", "# nothing\n", "from theta 0 to 180");
}

/* A table path that a solved point set (and the table cache) would cut short:
 * refused when the phase is parsed, naming the phase. */
static void test_long_path(void **state)
{
    (void)state;
    char spec[1200] = "table:";
    memset(spec + 6, 'a', 1100);
    spec[1106] = '\0';
    cls_phase ph;
    tu_expect_status(cls_phase_parse(spec, &ph), CLS_ERROR_INVALID_ARGUMENT, "1100 characters");
    assert_int_equal(strncmp(cls_last_error(), "phase ", 6), 0);
    spec[6 + 1023] = '\0';
    tu_assert_ok(cls_phase_parse(spec, &ph));
}

/* ---------------------------------------------------------------- quality */

/* --quality 1e-300 used to give a spacing of 6e298 and blame --spacing. */
static void test_quality_named(void **state)
{
    (void)state;
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    static const double bad[] = {1e-300, 1e-3, 0.05, 2000, -1};
    for (size_t i = 0; i < sizeof bad / sizeof *bad; ++i) {
        cls_points_options o = {0};
        o.quality = bad[i];
        cls_points *pts = NULL;
        tu_expect_status(cls_points_create(sc, &o, &pts), CLS_ERROR_INVALID_ARGUMENT, "quality:");
        if (strncmp(cls_last_error(), "quality:", 8))
            fail_msg("quality %g: \"%s\" does not start with the field", bad[i],
                     cls_last_error());
        assert_null(pts);
    }
    cls_points_options o = {0};
    o.quality = 0.0625;
    cls_points *pts = NULL;
    tu_assert_ok(cls_points_create(sc, &o, &pts));
    cls_points_destroy(pts);
    cls_scene_destroy(sc);
    /* and the CLI names the flag */
    char cmd[8192], log[4200];
    snprintf(log, sizeof log, "%s", path_in("quality.log"));
    snprintf(cmd, sizeof cmd, "'%s' render -o '%s' --quiet --quality 1e-300", CLS_CLI_PATH,
             path_in("quality.png"));
    assert_int_not_equal(tu_run(cmd, log), 0);
    char *out = tu_slurp(log, NULL);
    assert_non_null(out);
    if (!strstr(out, "--quality: 1e-300") || strstr(out, "error: spacing"))
        fail_msg("clscatter --quality 1e-300 said: %s", out);
    free(out);
}

/* The generated inputs go with the folder (a FIFO left behind would trip
 * whatever walks the build tree next). */
static void remove_dir(void)
{
    const char *d = dir();
    DIR *h = opendir(d);
    if (!h)
        return;
    struct dirent *e;
    while ((e = readdir(h)))
        if (strcmp(e->d_name, ".") && strcmp(e->d_name, ".."))
            remove(path_in(e->d_name));
    closedir(h);
    rmdir(d);
}

int main(int argc, char **argv)
{
    signal(SIGALRM, SIG_DFL);
    if (argc > 1)
        cmocka_set_test_filter(argv[1]);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fifo),
        cmocka_unit_test(test_dev_zero),
        cmocka_unit_test(test_directory),
        cmocka_unit_test(test_nul_bytes),
        cmocka_unit_test(test_swapped_rows),
        cmocka_unit_test(test_duplicate_angle),
        cmocka_unit_test(test_trailing_garbage),
        cmocka_unit_test(test_fifth_column),
        cmocka_unit_test(test_long_lines),
        cmocka_unit_test(test_huge_values),
        cmocka_unit_test(test_long_path),
        cmocka_unit_test(test_quality_named),
    };
    int failed = cmocka_run_group_tests(tests, NULL, NULL);
    remove_dir();
    return failed;
}
