/* Image and PLY input/output: formats, exact round trips, and that bad input or a
 * failed write never crashes, never leaves a file behind, never clobbers a target.
 * No OpenCL needed. */
#include "testutil.h"
#include "image_read.h"
#include "io/io.h"
#include <dirent.h>
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The images are read back with OpenImageIO (tests/oiio/image_read.h), not the writers. */

static const char *const k_names[CLS_CHANNELS] = {
    "R",        "G",        "B",     "A",     "direct.R", "direct.G",  "direct.B",  "mie.R",
    "mie.G",    "mie.B",    "iso.R", "iso.G", "iso.B",    "ambient.R", "ambient.G", "ambient.B"};

/* Temporary files a writer left in the test folder: ".cls-PID-test_io-NAME.EXT"
 * (cls_temp_path). */
static int count_temp_files(void)
{
    DIR *d = opendir(CLS_TEST_TMPDIR);
    if (!d)
        return 0;
    int n = 0;
    for (struct dirent *e; (e = readdir(d));)
        if (strncmp(e->d_name, ".cls-", 5) == 0 && strstr(e->d_name, "-test_io-"))
            n++;
    closedir(d);
    return n;
}

static uint32_t g_rng = 12345;
static float rnd(void) /* in [-2, 2) */
{
    g_rng = g_rng * 1664525u + 1013904223u;
    return (float)(g_rng >> 8) / (float)(1u << 24) * 4.0f - 2.0f;
}

/* ---------------------------------------------------------------- images */

static void test_image_create_sizes(void **state)
{
    (void)state;
    const int bad[][2] = {{0, 10}, {10, 0}, {-1, 5}, {5, -1}, {65536, 65536},
                          {INT_MAX, INT_MAX}, {INT_MAX, 1}};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        cls_image *img = (cls_image *)1;
        assert_int_equal(cls_image_create(bad[i][0], bad[i][1], &img), CLS_ERROR_INVALID_ARGUMENT);
        assert_null(img);
        char want[64];
        snprintf(want, sizeof want, "%d x %d", bad[i][0], bad[i][1]);
        if (!strstr(cls_last_error(), want))
            fail_msg("message does not name the size %s: %s", want, cls_last_error());
    }
    cls_image *img;
    tu_assert_ok(cls_image_create(3, 2, &img));
    assert_int_equal(cls_image_width(img), 3);
    assert_int_equal(cls_image_height(img), 2);
    assert_ptr_equal(cls_image_pixels(img), cls_image_pixels_const(img));
    for (int i = 0; i < 3 * 2 * CLS_CHANNELS; i++)
        assert_true(cls_image_pixels(img)[i] == 0.0f);
    cls_image_destroy(img);
    cls_image_destroy(NULL);
    assert_int_equal(cls_image_width(NULL), 0);
}

static void test_image_bad_extension(void **state)
{
    (void)state;
    cls_image *img;
    tu_assert_ok(cls_image_create(2, 2, &img));
    const char *path = tu_tmp("img.jpg");
    remove(path);
    assert_int_equal(cls_image_write(img, path, NULL), CLS_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(cls_last_error(), "unknown image extension (use .exr or .png)"));
    assert_non_null(strstr(cls_last_error(), path));
    assert_false(tu_file_exists(path));
    assert_int_equal(cls_image_write(img, tu_tmp("noext"), NULL), CLS_ERROR_INVALID_ARGUMENT);
    assert_int_equal(cls_image_write(NULL, tu_tmp("x.exr"), NULL), CLS_ERROR_INVALID_ARGUMENT);
    cls_image_destroy(img);
}

static float exr_value(int x, int y, int c)
{
    if (c == CLS_CH_A)
        return (float)((x + 2 * y) % 5) / 4.0f;
    return (float)(x * 7 + y * 13 + c) * 0.0137f - 0.3f;
}

static void exr_roundtrip(int half, const char *name)
{
    const int W = 5, H = 3;
    cls_image *img;
    tu_assert_ok(cls_image_create(W, H, &img));
    float *px = cls_image_pixels(img);
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++)
            for (int c = 0; c < CLS_CHANNELS; c++)
                px[((size_t)y * W + x) * CLS_CHANNELS + c] = exr_value(x, y, c);
    const char *path = tu_tmp(name);
    remove(path);
    cls_image_write_options o = {0};
    o.half = half;
    tu_assert_ok(cls_image_write(img, path, &o));
    cls_image_destroy(img);
    assert_int_equal(count_temp_files(), 0);

    int w, h, nch;
    char names[32][32];
    float *rd;
    tu_assert_ok(cls__image_read_oiio_for_test(path, &w, &h, &nch, names, 32, &rd));
    assert_int_equal(w, W);
    assert_int_equal(h, H);
    assert_int_equal(nch, CLS_CHANNELS);
    /* EXR stores channels sorted by name; match by name, not position. */
    for (int c = 0; c < CLS_CHANNELS; c++) {
        int k = 0;
        while (k < nch && strcmp(names[k], k_names[c]) != 0)
            k++;
        if (k == nch)
            fail_msg("channel %s missing from %s", k_names[c], path);
        for (int y = 0; y < H; y++)
            for (int x = 0; x < W; x++) {
                float got = rd[((size_t)y * W + x) * nch + k], want = exr_value(x, y, c);
                if (half)
                    tu_assert_near(got, want, 1e-6, 1e-3, k_names[c], y * W + x);
                else if (got != want)
                    fail_msg("%s at (%d,%d): got %.9g, wrote %.9g", k_names[c], x, y, got, want);
            }
    }
    free(rd);
}

static void test_exr_float(void **state) { (void)state; exr_roundtrip(0, "float.exr"); }
static void test_exr_half(void **state) { (void)state; exr_roundtrip(1, "half.EXR"); }

static double srgb(double c)
{
    c = c < 0 ? 0 : c > 1 ? 1 : c;
    return c <= 0.0031308 ? 12.92 * c : 1.055 * pow(c, 1 / 2.4) - 0.055;
}
static int to8(double v) { return (int)floor((v < 0 ? 0 : v > 1 ? 1 : v) * 255.0 + 0.5); }

/* Reads a PNG back as 8-bit values. */
static int *read_png8(const char *path, int *w, int *h, int *nch)
{
    char names[8][32];
    float *rd;
    tu_assert_ok(cls__image_read_oiio_for_test(path, w, h, nch, names, 8, &rd));
    size_t n = (size_t)*w * *h * *nch;
    int *v = malloc(n * sizeof *v);
    for (size_t i = 0; i < n; i++)
        v[i] = (int)lround(rd[i] * 255.0);
    free(rd);
    return v;
}

static void set_px(cls_image *img, int i, float r, float g, float b, float a)
{
    float *p = cls_image_pixels(img) + (size_t)i * CLS_CHANNELS;
    p[CLS_CH_R] = r;
    p[CLS_CH_G] = g;
    p[CLS_CH_B] = b;
    p[CLS_CH_A] = a;
    p[CLS_CH_MIE_G] = 123.0f; /* other channels must not leak into the PNG */
}

static void test_png_composited(void **state)
{
    (void)state;
    cls_image *img;
    tu_assert_ok(cls_image_create(3, 1, &img));
    set_px(img, 0, 0.3f, 0.8f, 2.0f, 1.0f);
    set_px(img, 1, 0, 0, 0, 0);
    set_px(img, 2, 0.1f, 0.05f, 0.0f, 0.5f);
    const char *path = tu_tmp("comp.png");
    const double def_bg[3] = {0.08, 0.18, 0.45}, my_bg[3] = {0.9, 0.1, 0.0};
    for (int pass = 0; pass < 2; pass++) {
        cls_image_write_options o = {0};
        o.exposure = pass ? 0 : 1.5; /* 0 means CLS_DEFAULT_EXPOSURE */
        const double *bg = def_bg;
        if (pass) {
            memcpy(o.background, my_bg, sizeof my_bg);
            bg = my_bg;
        }
        double e = pass ? CLS_DEFAULT_EXPOSURE : 1.5;
        tu_assert_ok(cls_image_write(img, path, &o));
        int w, h, nch;
        int *v = read_png8(path, &w, &h, &nch);
        assert_int_equal(w, 3);
        assert_int_equal(h, 1);
        assert_int_equal(nch, 3);
        const float *px = cls_image_pixels_const(img);
        for (int i = 0; i < 3; i++)
            for (int c = 0; c < 3; c++) {
                double x = px[i * CLS_CHANNELS + c], a = px[i * CLS_CHANNELS + CLS_CH_A];
                int want = to8(srgb(1 - exp(-e * x) + (1 - a) * bg[c]));
                if (v[i * 3 + c] != want)
                    fail_msg("pass %d pixel %d channel %d: got %d, expected %d", pass, i, c,
                             v[i * 3 + c], want);
            }
        free(v);
    }
    /* A hand-checked value: the default sky background alone, R = 0.08 -> 80 (79.9). */
    cls_image_destroy(img);
    assert_int_equal(to8(srgb(0.08)), 80);
    assert_int_equal(count_temp_files(), 0);
}

static void test_png_transparent(void **state)
{
    (void)state;
    cls_image *img;
    tu_assert_ok(cls_image_create(2, 2, &img));
    set_px(img, 0, 0.2f, 0.1f, 0.05f, 0.5f);
    set_px(img, 1, 0, 0, 0, 0);
    set_px(img, 2, 5.0f, 5.0f, 5.0f, 1.0f);
    set_px(img, 3, 0.01f, 0.02f, 0.03f, 0.25f);
    const char *path = tu_tmp("alpha.png");
    cls_image_write_options o = {0};
    o.transparent = 1;
    o.exposure = 1; /* the default 8 would saturate these values */
    tu_assert_ok(cls_image_write(img, path, &o));
    int w, h, nch;
    int *v = read_png8(path, &w, &h, &nch);
    assert_int_equal(nch, 4);
    const float *px = cls_image_pixels_const(img);
    for (int i = 0; i < 4; i++) {
        double a = px[i * CLS_CHANNELS + CLS_CH_A];
        for (int c = 0; c < 3; c++) {
            double y = 1 - exp(-(double)px[i * CLS_CHANNELS + c]);
            int want = to8(srgb(a > 0 ? y / a : 0));
            if (v[i * 4 + c] != want)
                fail_msg("pixel %d channel %d: got %d, expected %d", i, c, v[i * 4 + c], want);
        }
        assert_int_equal(v[i * 4 + 3], to8(a));
    }
    assert_int_equal(v[3], 128); /* alpha 0.5 */
    free(v);
    cls_image_destroy(img);
}

static void test_image_unwritable(void **state)
{
    (void)state;
    cls_image *img;
    tu_assert_ok(cls_image_create(4, 4, &img));
    const char *exts[] = {"exr", "png"};
    for (int k = 0; k < 2; k++) {
        char path[4200], dir[4200];
        snprintf(dir, sizeof dir, "%s", tu_tmp("no-such-dir"));
        snprintf(path, sizeof path, "%.4000s/out.%s", dir, exts[k]);
        assert_int_equal(cls_image_write(img, path, NULL), CLS_ERROR_IO);
        if (!strstr(cls_last_error(), path))
            fail_msg("error does not name %s: %s", path, cls_last_error());
        assert_null(strchr(cls_last_error(), '\n'));
        assert_false(tu_file_exists(path));
        assert_false(tu_file_exists(dir));
    }
    assert_int_equal(count_temp_files(), 0);
    /* The encoders alone: their own error text, on one line, naming the file. */
    cls_image_write_options o = {0};
    for (int k = 0; k < 2; k++) {
        char path[4200];
        snprintf(path, sizeof path, "%.4000s/direct.%s", tu_tmp("no-such-dir"), exts[k]);
        assert_int_not_equal(k ? cls__png_write(img, path, &o) : cls__exr_write(img, path, &o),
                             CLS_OK);
        if (!strstr(cls_last_error(), path))
            fail_msg("error does not name %s: %s", path, cls_last_error());
        assert_null(strchr(cls_last_error(), '\n'));
        assert_false(tu_file_exists(path));
    }
    cls_image_destroy(img);
}

static void test_image_nonfinite(void **state)
{
    (void)state;
    cls_image *img;
    tu_assert_ok(cls_image_create(4, 3, &img));
    for (int k = 0; k < 2; k++) {
        const char *path = tu_tmp(k ? "keep.png" : "keep.exr");
        const char keep[] = "previous contents";
        assert_int_equal(tu_write_file(path, keep, sizeof keep - 1), 0);
        float *p = cls_image_pixels(img);
        memset(p, 0, 4 * 3 * CLS_CHANNELS * sizeof(float));
        p[(2 * 4 + 1) * CLS_CHANNELS + 5] = k ? INFINITY : NAN;
        assert_int_equal(cls_image_write(img, path, NULL), CLS_ERROR_IMAGE);
        if (!strstr(cls_last_error(), "non-finite pixel at (1,2) channel 5"))
            fail_msg("unexpected message: %s", cls_last_error());
        size_t len;
        char *now = tu_slurp(path, &len);
        assert_non_null(now);
        assert_int_equal(len, sizeof keep - 1);
        assert_memory_equal(now, keep, len);
        free(now);
        assert_int_equal(count_temp_files(), 0);
    }
    /* A file that did not exist is not created. */
    const char *fresh = tu_tmp("never.exr");
    remove(fresh);
    assert_int_equal(cls_image_write(img, fresh, NULL), CLS_ERROR_IMAGE);
    assert_false(tu_file_exists(fresh));
    cls_image_destroy(img);
}

/* ---------------------------------------------------------------- PLY */

static cls_points *make_points(size_t n)
{
    cls_points *p;
    tu_assert_ok(cls__points_alloc(n, &p));
    /* Values the reader accepts (light in [0, 1e20], R and D in [0, 1], unit l),
     * with edge cases whose bits must survive. */
    const float special[] = {-0.0f, 1e-40f /* denormal */, 1e20f /* CLS_LIGHT_MAX */, FLT_MIN,
                             0.1f};
    float *arr3[] = {p->p, p->l, p->ci, p->co, p->cd};
    for (size_t i = 0; i < n; i++) {
        for (int a = 0; a < 5; a++)
            for (int c = 0; c < 3; c++)
                arr3[a][3 * i + c] = a == 0 ? rnd() : fabsf(rnd());
        float *l = p->l + 3 * i;
        l[1] -= 2.5f; /* never zero */
        double len = sqrt((double)l[0] * l[0] + (double)l[1] * l[1] + (double)l[2] * l[2]);
        for (int c = 0; c < 3; c++)
            l[c] = (float)(l[c] / len);
        p->r[i] = fabsf(rnd()) * 0.5f;
        p->d[i] = fabsf(rnd()) * 0.5f;
    }
    for (size_t k = 0; k < sizeof special / sizeof special[0] && k < n; k++)
        p->ci[3 * k + 1] = special[k];
    p->origin[0] = 1.25;
    p->origin[1] = -3.5;
    p->origin[2] = 1000000.1;
    p->spacing = 0.1;
    p->sigma_e = 12.5;
    p->iteration = CLS_ITER_THESIS;
    p->solved = 1;
    p->sun_dir[0] = 0.48; /* a unit vector, as the solve writes */
    p->sun_dir[1] = -0.6;
    p->sun_dir[2] = 0.64;
    return p;
}

static void assert_points_equal(const cls_points *a, const cls_points *b)
{
    assert_int_equal(a->n, b->n);
    assert_memory_equal(a->p, b->p, 3 * a->n * sizeof(float));
    assert_memory_equal(a->l, b->l, 3 * a->n * sizeof(float));
    assert_memory_equal(a->ci, b->ci, 3 * a->n * sizeof(float));
    assert_memory_equal(a->co, b->co, 3 * a->n * sizeof(float));
    assert_memory_equal(a->cd, b->cd, 3 * a->n * sizeof(float));
    assert_memory_equal(a->r, b->r, a->n * sizeof(float));
    assert_memory_equal(a->d, b->d, a->n * sizeof(float));
    assert_memory_equal(a->origin, b->origin, sizeof a->origin);
    assert_memory_equal(a->sun_dir, b->sun_dir, sizeof a->sun_dir);
    assert_true(a->spacing == b->spacing);
    assert_true(a->sigma_e == b->sigma_e);
    assert_int_equal(a->iteration, b->iteration);
    assert_int_equal(a->solved, b->solved);
}

static void test_ply_roundtrip(void **state)
{
    (void)state;
    cls_points *a = make_points(4099); /* more than one write chunk */
    char path[4200], path2[4200];
    snprintf(path, sizeof path, "%s", tu_tmp("round.ply"));
    snprintf(path2, sizeof path2, "%s", tu_tmp("round2.ply"));
    assert_int_equal(tu_write_file(path, "old", 3), 0); /* replaced by rename */
    tu_assert_ok(cls_points_write_ply(a, path));
    assert_int_equal(count_temp_files(), 0);
    cls_points *b = NULL;
    tu_assert_ok(cls_points_read_ply(path, &b));
    assert_points_equal(a, b);
    assert_int_equal(cls_points_count(b), 4099);
    assert_true(cls_points_spacing(b) == 0.1);
    cls_points_view v;
    cls_points_get_view(b, &v);
    assert_int_equal(v.n, 4099);
    assert_ptr_equal(v.ci, b->ci);
    assert_int_equal(v.solved, 1);
    /* A written file reads back and writes again byte for byte. */
    tu_assert_ok(cls_points_write_ply(b, path2));
    size_t l1, l2;
    char *f1 = tu_slurp(path, &l1), *f2 = tu_slurp(path2, &l2);
    assert_int_equal(l1, l2);
    assert_memory_equal(f1, f2, l1);
    assert_int_equal(l1, strstr(f1, "end_header\n") - f1 + 11 + 4099 * 17 * 4);
    free(f1);
    free(f2);
    cls_points_destroy(a);
    cls_points_destroy(b);
    cls_points_destroy(NULL);
}

static void expect_read_error(const char *path, const char *what)
{
    cls_points *p = (cls_points *)1;
    cls_status s = cls_points_read_ply(path, &p);
    if (s == CLS_OK)
        fail_msg("%s: read succeeded", what);
    if (p != NULL)
        fail_msg("%s: out not NULL after an error", what);
    if (s != CLS_ERROR_IO && s != CLS_ERROR_INVALID_ARGUMENT && s != CLS_ERROR_UNSUPPORTED &&
        s != CLS_ERROR_EMPTY_SCENE)
        fail_msg("%s: unexpected status %s", what, cls_status_string(s));
    if (!strstr(cls_last_error(), path))
        fail_msg("%s: message does not name the file: %s", what, cls_last_error());
}

/* The light's two lobes (cls_points.co1 .. r2) travel with the points: back
 * bit for bit, 14 floats a vertex more; a file with only some of their
 * properties, or a lobe with a ratio out of [0, 1] or a direction not a unit
 * vector, is refused naming the property. */
static void test_ply_lobes_roundtrip(void **state)
{
    (void)state;
    cls_points *a = make_points(4099);
    tu_assert_ok(cls__points_set_lobes(a, 1));
    for (size_t i = 0; i < a->n; i++) {
        for (int c = 0; c < 3; c++) {
            a->co1[3 * i + c] = 0.25f * a->co[3 * i + c];
            a->co2[3 * i + c] = a->co[3 * i + c] - a->co1[3 * i + c];
            a->l1[3 * i + c] = a->l[3 * i + c];
            a->l2[3 * i + c] = -a->l[3 * i + (c + 1) % 3];
        }
        a->r1[i] = 0.5f + 0.5f * fminf(a->r[i], 1.0f);
        a->r2[i] = 0.5f * a->r[i];
    }
    const char *path = tu_tmp("lobes.ply");
    tu_assert_ok(cls_points_write_ply(a, path));
    cls_points *b = NULL;
    tu_assert_ok(cls_points_read_ply(path, &b));
    assert_points_equal(a, b);
    cls_points_view v;
    cls_points_get_view(b, &v);
    assert_non_null(v.co1);
    assert_memory_equal(v.co1, a->co1, 3 * a->n * sizeof(float));
    assert_memory_equal(v.l1, a->l1, 3 * a->n * sizeof(float));
    assert_memory_equal(v.r1, a->r1, a->n * sizeof(float));
    assert_memory_equal(v.co2, a->co2, 3 * a->n * sizeof(float));
    assert_memory_equal(v.l2, a->l2, 3 * a->n * sizeof(float));
    assert_memory_equal(v.r2, a->r2, a->n * sizeof(float));
    size_t len;
    char *f = tu_slurp(path, &len);
    assert_non_null(f);
    assert_int_equal(len, strstr(f, "end_header\n") - f + 11 + 4099 * (17 + 14) * 4);
    /* one lobe property renamed: the rest must not be read as a lobe */
    char *r2 = strstr(f, "property float r2\n");
    assert_non_null(r2);
    r2[15] = 'q';
    const char *cut = tu_tmp("lobes-cut.ply");
    assert_int_equal(tu_write_file(cut, f, len), 0);
    expect_read_error(cut, "a lobe property missing");
    if (!strstr(cls_last_error(), "'r2' missing"))
        fail_msg("the message does not name r2: %s", cls_last_error());
    free(f);
    /* a lobe's ratio and direction are checked like the total's */
    b->r2[7] = 1.5f;
    tu_assert_ok(cls_points_write_ply(b, path));
    expect_read_error(path, "r2 = 1.5");
    if (!strstr(cls_last_error(), "vertex 7: r2 = 1.5 must lie in [0, 1]"))
        fail_msg("unexpected message: %s", cls_last_error());
    b->r2[7] = 0.5f;
    b->l1[3 * 9] = 3.0f;
    tu_assert_ok(cls_points_write_ply(b, path));
    expect_read_error(path, "l1 not a unit vector");
    if (!strstr(cls_last_error(), "vertex 9: l1 = (3,"))
        fail_msg("unexpected message: %s", cls_last_error());
    cls_points_destroy(a);
    cls_points_destroy(b);
}

static void expect_bytes_error(const void *data, size_t len, const char *what)
{
    const char *path = tu_tmp("bad.ply");
    assert_int_equal(tu_write_file(path, data, len), 0);
    expect_read_error(path, what);
}

static void test_ply_truncated(void **state)
{
    (void)state;
    cls_points *a = make_points(10);
    const char *path = tu_tmp("full.ply");
    tu_assert_ok(cls_points_write_ply(a, path));
    cls_points_destroy(a);
    size_t len;
    char *b = tu_slurp(path, &len);
    assert_non_null(b);
    size_t hdr = (size_t)(strstr(b, "end_header\n") - b) + 11;
    const size_t cuts[] = {0, 1, 3, 4, hdr / 2, hdr - 1, hdr, hdr + 1, hdr + 68, len - 68,
                           len - 1};
    for (size_t k = 0; k < sizeof cuts / sizeof cuts[0]; k++) {
        char what[64];
        snprintf(what, sizeof what, "cut at %zu of %zu", cuts[k], len);
        expect_bytes_error(b, cuts[k], what);
    }
    free(b);
    expect_read_error(tu_tmp("does-not-exist.ply"), "missing file");
    expect_read_error(CLS_TEST_TMPDIR, "a directory");
}

#define HDR "ply\nformat binary_little_endian 1.0\n"
#define ASC "ply\nformat ascii 1.0\n"
#define XYZ "property float x\nproperty float y\nproperty float z\n"

static void test_ply_garbage(void **state)
{
    (void)state;
    unsigned char junk[4096];
    for (size_t i = 0; i < sizeof junk; i++)
        junk[i] = (unsigned char)(rnd() * 256);
    expect_bytes_error(junk, sizeof junk, "random bytes");
    memcpy(junk, "ply\n", 4);
    expect_bytes_error(junk, sizeof junk, "ply then random bytes");

    static char longline[6000];
    memset(longline, 'a', sizeof longline - 1);
    memcpy(longline, "ply\ncomment ", 12);
    static const char zeros[64];
    const char *hdrs[] = {
        "hello world\n",
        "ply\n",
        "ply\nformat binary_little_endian 1.0\n",
        HDR "element vertex 1\nproperty float x\nproperty float y\nend_header\n",
        "ply\nformat binary_middle_endian 1.0\nelement vertex 1\n" XYZ "end_header\n",
        "ply\nformat binary_little_endian 2.0\nelement vertex 1\n" XYZ "end_header\n",
        "ply\nelement vertex 1\n" XYZ "end_header\n",
        HDR "element vertex 1\n" XYZ "property list uchar int idx\nend_header\n",
        HDR "element vertex 1\nproperty float128 x\nproperty float y\nproperty float z\n"
            "end_header\n",
        HDR "element vertex -5\n" XYZ "end_header\n",
        HDR "element vertex 18446744073709551616\n" XYZ "end_header\n",
        HDR "element vertex 1e3\n" XYZ "end_header\n",
        HDR "element vertex\n" XYZ "end_header\n",
        HDR "element vertex 0\n" XYZ "end_header\n",
        HDR "element vertex 1\n" XYZ "element vertex 1\n" XYZ "end_header\n",
        HDR "element vertex 1\n" XYZ "property float x\nend_header\n",
        HDR "comment clscatter 1\nelement vertex 1\n" XYZ "end_header\n",
        HDR "comment clscatter 2\nelement vertex 1\n" XYZ "end_header\n",
        HDR "comment origin nan 0 0\nelement vertex 1\n" XYZ "end_header\n",
        HDR "comment origin 1 2\nelement vertex 1\n" XYZ "end_header\n",
        HDR "comment spacing -1\nelement vertex 1\n" XYZ "end_header\n",
        HDR "comment spacing 0.1 junk\nelement vertex 1\n" XYZ "end_header\n",
        HDR "comment solved 2\nelement vertex 1\n" XYZ "end_header\n",
        HDR "property float x\nelement vertex 1\n" XYZ "end_header\n",
        HDR "element face 2\nproperty list uchar int vertex_indices\nelement vertex 1\n" XYZ
            "end_header\n",
        HDR "element vertex 1\n" XYZ "what is this\nend_header\n",
        HDR "element vertex 1000000000000\n" XYZ "end_header\n",
        ASC "element vertex 1000000000000\n" XYZ "end_header\n1 2 3\n",
        ASC "element vertex 2\n" XYZ "end_header\n1 2 3\n4 5\n",
        ASC "element vertex 2\n" XYZ "end_header\n1 2 3\n4 5            \n",
        ASC "element vertex 1\n" XYZ "end_header\n1 nan 3\n",
        ASC "element vertex 1\n" XYZ "end_header\n1 abc 3\n",
        ASC "element vertex 1\n" XYZ "comment origin 0 0 0\nend_header\n1 1e39 3\n",
        ASC "element vertex 1\n" XYZ "property float d\nend_header\n1 2 3 -0.5\n",
        ASC "element vertex 1\n" XYZ "end_header\n1 2 "
        "333333333333333333333333333333333333333333333333333333333333333333333\n",
        longline,
    };
    for (size_t k = 0; k < sizeof hdrs / sizeof hdrs[0]; k++) {
        char *buf = malloc(strlen(hdrs[k]) + sizeof zeros);
        size_t n = strlen(hdrs[k]);
        memcpy(buf, hdrs[k], n);
        memcpy(buf + n, zeros, sizeof zeros); /* enough data for the small binary cases */
        char what[80];
        snprintf(what, sizeof what, "header case %zu (%.40s)", k, hdrs[k] + 4);
        /* ASCII cases are exact text; binary ones get trailing zero data. */
        expect_bytes_error(buf, strstr(hdrs[k], "ascii") ? n : n + sizeof zeros, what);
        free(buf);
    }

    /* Binary non-finite values. */
    const float inf = INFINITY;
    char b[256];
    int n = snprintf(b, sizeof b, HDR "element vertex 1\n" XYZ "end_header\n");
    float v[3] = {1, inf, 3};
    memcpy(b + n, v, sizeof v);
    expect_bytes_error(b, (size_t)n + sizeof v, "binary inf");
}

/* A little-endian or big-endian scalar, independent of the host's byte order. */
static unsigned char *put(unsigned char *b, const void *v, int size, int big)
{
    uint64_t u = 0;
    memcpy(&u, v, (size_t)size); /* low bytes on little-endian hosts (all we run on) */
    for (int k = 0; k < size; k++)
        b[big ? size - 1 - k : k] = (unsigned char)(u >> (8 * k));
    return b + size;
}

static void test_ply_foreign_ascii(void **state)
{
    (void)state;
    char txt[8192];
    int n = snprintf(txt, sizeof txt,
                     "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nelement vertex 27\r\n"
                     "property float x\r\nproperty float y\r\nproperty float z\r\nend_header\r\n");
    for (int i = 0; i < 27; i++)
        n += snprintf(txt + n, sizeof txt - n, "%g %g %g\r\n", 10 + 0.5 * (i % 3),
                      20 + 0.5 * (i / 3 % 3), 30 + 0.5 * (i / 9));
    const char *path = tu_tmp("foreign.ply");
    assert_int_equal(tu_write_file(path, txt, (size_t)n), 0);
    cls_points *p;
    tu_assert_ok(cls_points_read_ply(path, &p));
    assert_int_equal(p->n, 27);
    assert_true(p->origin[0] == 10.5 && p->origin[1] == 20.5 && p->origin[2] == 30.5);
    assert_true(p->spacing == 0.5);
    assert_int_equal(p->solved, 0);
    for (size_t i = 0; i < 27; i++) {
        assert_true(p->p[3 * i] == 0.5f * (float)(i % 3) - 0.5f);
        assert_true(p->p[3 * i + 2] == 0.5f * (float)(i / 9) - 0.5f);
        assert_true(p->d[i] == 1.0f && p->r[i] == 1.0f);
        assert_true(p->l[3 * i] == 0.0f && p->l[3 * i + 1] == -1.0f && p->l[3 * i + 2] == 0.0f);
        assert_true(p->ci[3 * i] == 0.0f && p->co[3 * i + 1] == 0.0f && p->cd[3 * i + 2] == 0.0f);
    }
    cls_points_destroy(p);
}

static void test_ply_foreign_binary(void **state)
{
    (void)state;
    for (int big = 0; big < 2; big++) {
        unsigned char buf[4096], *b = buf;
        b += sprintf((char *)b,
                     "ply\nformat binary_%s_endian 1.0\nobj_info scanner\nelement vertex 4\n"
                     "property double x\nproperty double y\nproperty double z\n"
                     "property uchar red\nproperty float density\n"
                     "element face 1\nproperty list uchar int vertex_indices\nend_header\n",
                     big ? "big" : "little");
        const double xyz[4][3] = {{1e6, 0, 0}, {1e6 + 2, 0, 0}, {1e6, 2, 0}, {1e6, 0, 2}};
        for (int i = 0; i < 4; i++) {
            for (int c = 0; c < 3; c++)
                b = put(b, &xyz[i][c], 8, big);
            *b++ = 200;
            float d = 0.25f * (float)i;
            b = put(b, &d, 4, big);
        }
        const unsigned char face[] = {3, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 2}; /* ignored */
        memcpy(b, face, sizeof face);
        b += sizeof face;
        const char *path = tu_tmp("foreign-bin.ply");
        assert_int_equal(tu_write_file(path, buf, (size_t)(b - buf)), 0);
        cls_points *p;
        tu_assert_ok(cls_points_read_ply(path, &p));
        assert_int_equal(p->n, 4);
        assert_true(p->origin[0] == 1e6 + 1 && p->origin[1] == 1 && p->origin[2] == 1);
        assert_true(p->p[3] == 1.0f && p->p[4] == -1.0f);
        assert_true(p->spacing == 2.0);
        for (int i = 0; i < 4; i++)
            assert_true(p->d[i] == 0.25f * (float)i);
        cls_points_destroy(p);
    }
}

static void test_ply_unwritable(void **state)
{
    (void)state;
    cls_points *a = make_points(3);
    char path[4200];
    snprintf(path, sizeof path, "%s/x.ply", tu_tmp("no-such-dir"));
    assert_int_equal(cls_points_write_ply(a, path), CLS_ERROR_IO);
    assert_non_null(strstr(cls_last_error(), path));
    assert_false(tu_file_exists(path));
    assert_int_equal(cls_points_write_ply(NULL, path), CLS_ERROR_INVALID_ARGUMENT);
    assert_int_equal(count_temp_files(), 0);
    cls_points_destroy(a);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_image_create_sizes), cmocka_unit_test(test_image_bad_extension),
        cmocka_unit_test(test_exr_float),          cmocka_unit_test(test_exr_half),
        cmocka_unit_test(test_png_composited),     cmocka_unit_test(test_png_transparent),
        cmocka_unit_test(test_image_unwritable),   cmocka_unit_test(test_image_nonfinite),
        cmocka_unit_test(test_ply_roundtrip),      cmocka_unit_test(test_ply_lobes_roundtrip),
        cmocka_unit_test(test_ply_truncated),
        cmocka_unit_test(test_ply_garbage),        cmocka_unit_test(test_ply_foreign_ascii),
        cmocka_unit_test(test_ply_foreign_binary), cmocka_unit_test(test_ply_unwritable),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
