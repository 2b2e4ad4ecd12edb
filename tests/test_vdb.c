/* OpenVDB in and out (issue 15): a density grid written by the library's own
 * VDB writer (io/vdb.cpp) becomes the cloud; its transform places it (a rotated,
 * non-uniformly scaled one too); the bounds are where the trilinear field
 * can be non-zero, the active voxels' index box grown by one voxel; the density export round-trips through .vdb;
 * broken files are refused with the file named; the CLI renders a .vdb. */
#define _GNU_SOURCE /* memmem */
#include "testutil.h"
#include "io/io.h"
#include "model/model.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Writes one grid of dims voxels (value f(i, j, k) each) to path; xf is the
 * index-to-world map, row-major 3x4. */
static void write_grid(const char *path, const char *name, int channels, const int dims[3],
                       const double xf[12], double (*f)(int, int, int, const int *))
{
    size_t n = (size_t)dims[0] * dims[1] * dims[2];
    float *v = calloc(n * channels, sizeof *v);
    assert_non_null(v);
    for (int k = 0; k < dims[2]; ++k)
        for (int j = 0; j < dims[1]; ++j)
            for (int i = 0; i < dims[0]; ++i)
                for (int c = 0; c < channels; ++c)
                    v[(((size_t)k * dims[1] + j) * dims[0] + i) * channels + c] =
                        (float)f(i, j, k, dims);
    cls__vdb_out g = {name, channels, v, NULL};
    tu_assert_ok(cls__vdb_write(path, NULL, &g, 1, dims, xf, NULL));
    free(v);
}

/* A ball of density 1, radius 16 voxels, in a 33^3 box. */
#define BALL_R 16.0
static double ball(int i, int j, int k, const int *d)
{
    double x = i - 16.0, y = j - 16.0, z = k - 16.0;
    return x * x + y * y + z * z <= BALL_R * BALL_R ? 1.0 : 0.0;
}
/* The ball's world transform: voxel 1/16, voxel (16,16,16) at (3, -1, 2): a ball of radius 1. */
static const double k_ball_xf[12] = {1.0 / 16, 0, 0, 2, 0, 1.0 / 16, 0, -2, 0, 0, 1.0 / 16, 1};
static const int k_ball_dims[3] = {33, 33, 33};

static const char *ball_file(void)
{
    static char path[4096];
    snprintf(path, sizeof path, "%s", tu_tmp("ball.vdb"));
    write_grid(path, "density", 1, k_ball_dims, k_ball_xf, ball);
    return path;
}

static double mass(const cls_points *pts)
{
    cls_points_view v;
    cls_points_get_view(pts, &v);
    double m = 0;
    for (size_t i = 0; i < v.n; ++i)
        m += v.d[i];
    return m * v.spacing * v.spacing * v.spacing;
}

/* The ball fills with the automatic spacing (the rule named with the grid and
 * file: the pair budget at the defaults, the mean free path with a larger
 * budget), lands at its world place, and holds the ball's volume of density:
 * sum D h^3 within 3 % of 4/3 pi. */
static void test_ball_fill(void **state)
{
    (void)state;
    const char *path = ball_file();
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_load_vdb(sc, path, NULL));
    double lo[3], hi[3];
    cls_scene_bounds(sc, lo, hi);
    const double ctr[3] = {3, -1, 2};
    for (int c = 0; c < 3; ++c) { /* the active voxels 0..32 +- one voxel */
        tu_assert_near(lo[c], ctr[c] - 17.0 / 16, 1e-9, 0, "lo", c);
        tu_assert_near(hi[c], ctr[c] + 17.0 / 16, 1e-9, 0, "hi", c);
    }
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, NULL, &pts));
    cls_points_stats st;
    tu_assert_ok(cls_points_get_stats(pts, &st));
    /* the mean free path asks for 0.3 / (12 / 2.125) = 0.053, within the pair
     * budget (estimated from the grid's own densities), which a tenth of it coarsens */
    if (!strstr(st.rule, "mean free path: 0.30 x 1/(sigma_e 5.647") ||
        !strstr(st.rule, "ball.vdb") || !(st.planned_pairs > 0 && st.planned_pairs <= 1e8))
        fail_msg("rule: %s, %.3g pairs a pass", st.rule, st.planned_pairs);
    tu_assert_near(st.spacing, 0.3 / (12 / 2.125), 1e-9, 0, "spacing", 0);
    cls_points_options tenth = {.pair_budget = 0.1 * st.planned_pairs};
    cls_points *coarse;
    tu_assert_ok(cls_points_create(sc, &tenth, &coarse));
    cls_points_stats cst;
    tu_assert_ok(cls_points_get_stats(coarse, &cst));
    if (!strstr(cst.rule, "pair budget") || !strstr(cst.rule, "the volume's grid 'density' of") ||
        !strstr(cst.rule, "ball.vdb") || !(cst.spacing > st.spacing))
        fail_msg("rule: %s", cst.rule);
    cls_points_destroy(coarse);
    assert_int_equal(st.meshes, 1);
    cls_points_mesh_stats ms;
    tu_assert_ok(cls_points_get_mesh_stats(pts, 0, &ms));
    assert_string_equal(ms.name, "density");
    assert_string_equal(ms.rule, "mean free path");
    assert_int_equal(ms.points, cls_points_count(pts));
    double want = 4.0 / 3.0 * M_PI;
    tu_assert_near(mass(pts), want, 0, 0.03, "sum D h^3", 0);
    tu_assert_near(ms.volume, want, 0, 0.03, "volume", 0);
    /* every point within a voxel of the ball, none with D above 1 */
    cls_points_view v;
    cls_points_get_view(pts, &v);
    for (size_t i = 0; i < v.n; ++i) {
        double r2 = 0;
        for (int c = 0; c < 3; ++c) {
            double x = v.origin[c] + v.p[3 * i + c] - ctr[c];
            r2 += x * x;
        }
        if (sqrt(r2) > 1.0 + 1.8 / 16 || !(v.d[i] > 0 && v.d[i] <= 1))
            fail_msg("point %zu: r %g, D %g", i, sqrt(r2), v.d[i]);
    }
    cls_points_options big = {.pair_budget = 1e10};
    cls_points *fine;
    tu_assert_ok(cls_points_create(sc, &big, &fine));
    tu_assert_ok(cls_points_get_stats(fine, &st));
    if (!strstr(st.rule, "mean free path: 0.30 x 1/(sigma_e 5.647") || !strstr(st.rule, "ball.vdb"))
        fail_msg("rule: %s", st.rule);
    tu_assert_near(st.spacing, 0.3 / (12 / 2.125), 1e-9, 0, "spacing", 0);
    tu_assert_near(mass(fine), want, 0, 0.03, "sum D h^3", 1);
    cls_points_destroy(fine);
    /* a soft edge is for meshes */
    cls_points_options o = {.edge = 0.1};
    cls_points *bad = NULL;
    tu_expect_status(cls_points_create(sc, &o, &bad), CLS_ERROR_UNSUPPORTED, "edge");
    assert_null(bad);
    cls_points_destroy(pts);
    cls_scene_destroy(sc);
}

/* Export to .vdb and back: the re-read grid at every point is the point's D
 * (the node grid's nodes sit on the points), to 1e-5; solved points also
 * export `direct` (Cd in (0, 1]) and `scattered`, a vec3s grid (refused as
 * the density: it is the wrong type). */
static void test_roundtrip(void **state)
{
    (void)state;
    cls_context *ctx = tu_context();
    const char *path = ball_file();
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_load_vdb(sc, path, NULL));
    cls_points_options po = {.spacing = 0.1};
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    char out[4096];
    snprintf(out, sizeof out, "%s", tu_tmp("roundtrip.vdb"));
    remove(out);
    cls_render_options ro = {.width = 32, .height = 24};
    tu_assert_ok(cls_export_density(ctx, pts, &ro, out));
    cls_scene *back;
    tu_assert_ok(cls_scene_create(&back));
    tu_assert_ok(cls_scene_load_vdb(back, out, NULL));
    cls_points_view v;
    cls_points_get_view(pts, &v);
    for (size_t i = 0; i < v.n; ++i) {
        double w[3];
        for (int c = 0; c < 3; ++c)
            w[c] = v.origin[c] + v.p[3 * i + c];
        tu_assert_near(cls__volume_grid_sample(back->volume, w), v.d[i], 1e-5, 0, "D", i);
    }
    /* a fill of the re-read grid at the same spacing holds the same density */
    cls_points *again;
    tu_assert_ok(cls_points_create(back, &po, &again));
    tu_assert_near(mass(again), mass(pts), 0, 0.02, "sum D h^3 after the round trip", 0);
    cls_points_destroy(again);
    cls_scene_destroy(back);

    /* solved: the light as grids */
    cls_solve_options so = {.passes = 2};
    tu_assert_ok(cls_solve(ctx, pts, &so, NULL));
    remove(out);
    tu_assert_ok(cls_export_density(ctx, pts, &ro, out));
    cls_vdb_options dg = {.grid = "direct"};
    tu_assert_ok(cls_scene_create(&back));
    tu_assert_ok(cls_scene_load_vdb(back, out, &dg));
    if (!(back->volume->vmax > 0.05 && back->volume->vmax <= 1.0 + 1e-5))
        fail_msg("direct: peak %g, expected in (0.05, 1]", back->volume->vmax);
    cls_scene_destroy(back);
    cls_vdb_options sg = {.grid = "scattered"};
    tu_assert_ok(cls_scene_create(&back));
    tu_expect_status(cls_scene_load_vdb(back, out, &sg), CLS_ERROR_UNSUPPORTED, "vec3s");
    cls_scene_destroy(back);
    cls_points_destroy(pts);
    cls_scene_destroy(sc);
}

/* A 20 x 10 x 5 box of voxels, scaled (0.1, 0.2, 0.3), rotated 30 degrees
 * about z and translated: its world bounds are the rotated corners', every
 * point maps back into the index box (within a voxel), and the points hold
 * its volume of density. */
static double slab(int i, int j, int k, const int *d) { return 1.0; }

static void test_rotated(void **state)
{
    (void)state;
    double a = M_PI / 6, s[3] = {0.1, 0.2, 0.3}, t[3] = {5, -2, 1};
    double R[3][3] = {{cos(a), -sin(a), 0}, {sin(a), cos(a), 0}, {0, 0, 1}};
    double xf[12];
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c)
            xf[4 * r + c] = R[r][c] * s[c];
        xf[4 * r + 3] = t[r];
    }
    const int dims[3] = {20, 10, 5};
    char path[4096];
    snprintf(path, sizeof path, "%s", tu_tmp("rotated.vdb"));
    write_grid(path, "density", 1, dims, xf, slab);
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_load_vdb(sc, path, NULL));
    double lo[3], hi[3], wlo[3] = {INFINITY, INFINITY, INFINITY}, whi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (int q = 0; q < 8; ++q)
        for (int r = 0; r < 3; ++r) {
            double w = xf[4 * r + 3];
            for (int c = 0; c < 3; ++c)
                w += xf[4 * r + c] * ((q >> c & 1) ? dims[c] : -1.0);
            wlo[r] = fmin(wlo[r], w);
            whi[r] = fmax(whi[r], w);
        }
    cls_scene_bounds(sc, lo, hi);
    for (int c = 0; c < 3; ++c) {
        tu_assert_near(lo[c], wlo[c], 1e-9, 0, "lo", c);
        tu_assert_near(hi[c], whi[c], 1e-9, 0, "hi", c);
    }
    cls_points_options po = {.spacing = 0.04};
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_points_view v;
    cls_points_get_view(pts, &v);
    size_t corner = 0; /* points in the bounding box's corners, outside the rotated box */
    for (size_t i = 0; i < v.n; ++i) {
        double w[3], u[3];
        for (int c = 0; c < 3; ++c)
            w[c] = v.origin[c] + v.p[3 * i + c] - t[c];
        for (int c = 0; c < 3; ++c) /* the inverse: R^T, then 1/s */
            u[c] = (R[0][c] * w[0] + R[1][c] * w[1] + R[2][c] * w[2]) / s[c];
        for (int c = 0; c < 3; ++c)
            if (u[c] < -1.0 - 1e-6 || u[c] > dims[c] + 1e-6) {
                corner++;
                break;
            }
    }
    if (corner)
        fail_msg("%zu of %zu points lie outside the rotated box", corner, v.n);
    double want = 20 * 10 * 5 * s[0] * s[1] * s[2];
    tu_assert_near(mass(pts), want, 0, 0.03, "sum D h^3", 0);
    /* the box spans more of its bounding box's corners than a point set
     * without the rotation would leave empty: check the fill is not the AABB */
    double aabb = (whi[0] - wlo[0]) * (whi[1] - wlo[1]) * (whi[2] - wlo[2]);
    if (!(v.n * pow(v.spacing, 3) < 0.9 * aabb))
        fail_msg("%zu points fill %g of the bounding box's %g", v.n, v.n * pow(v.spacing, 3), aabb);
    cls_points_destroy(pts);
    cls_scene_destroy(sc);
}

/* ---- broken files: refused with the file named, the scene left without a volume */
static double nan_at_5(int i, int j, int k, const int *d) { return i == 5 && j == 2 && k == 1 ? NAN : 0.5; }
static double negative(int i, int j, int k, const int *d) { return i == 3 ? -0.25 : 0.5; }
static double zeros(int i, int j, int k, const int *d) { return 0.0; }
static double huge(int i, int j, int k, const int *d) { return i == 0 ? 1e30 : 0.5; }
static double peak4(int i, int j, int k, const int *d) { return i == 1 ? 4.0 : 1.0; }

static void expect_refused(const char *path, const char *grid, cls_status want, const char *needle)
{
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    cls_vdb_options o = {.grid = grid};
    cls_status s = cls_scene_load_vdb(sc, path, &o);
    if (s != want || !strstr(cls_last_error(), path) || !strstr(cls_last_error(), needle))
        fail_msg("%s: got %s \"%s\", expected %s naming the file and \"%s\"", path,
                 cls_status_string(s), cls_last_error(), cls_status_string(want), needle);
    assert_null(sc->volume);
    cls_points *pts = NULL;
    assert_int_equal(cls_points_create(sc, NULL, &pts), CLS_ERROR_EMPTY_SCENE);
    cls_scene_destroy(sc);
}

static void test_broken(void **state)
{
    (void)state;
    const char *ball = ball_file();
    size_t len = 0;
    char *bytes = tu_slurp(ball, &len);
    assert_non_null(bytes);
    char path[4096];
    /* truncated at several lengths: inside the header, the metadata, the tree */
    const size_t cuts[] = {3, 8, 40, 200, len / 2, len - 10};
    for (size_t q = 0; q < sizeof cuts / sizeof cuts[0]; ++q) {
        snprintf(path, sizeof path, "%s", tu_tmp("truncated.vdb"));
        assert_int_equal(tu_write_file(path, bytes, cuts[q]), 0);
        if (q == 0)
            expect_refused(path, NULL, CLS_ERROR_IO, "not a VDB file");
        else
            expect_refused(path, NULL, CLS_ERROR_IO, "VDB file");
    }
    /* a length in the grid descriptors or the metadata OpenVDB would allocate
     * before reading (3.7 GB: it took minutes) is refused at once */
    const char *marks[] = {"\x07\0\0\0density", "\x07\0\0\0creator", "\x05\0\0\0class"};
    for (size_t q = 0; q < sizeof marks / sizeof marks[0]; ++q) {
        char *copy = malloc(len);
        assert_non_null(copy);
        memcpy(copy, bytes, len);
        char *at = memmem(copy, len, marks[q], 4 + strlen(marks[q] + 4));
        assert_non_null(at);
        memcpy(at, "\0\0\0\xdd", 4);
        snprintf(path, sizeof path, "%s", tu_tmp("long-string.vdb"));
        assert_int_equal(tu_write_file(path, copy, len), 0);
        free(copy);
        expect_refused(path, NULL, CLS_ERROR_IO, "corrupt VDB file");
    }
    /* the magic number and then random bytes; random bytes alone; a text file */
    uint32_t x = 99;
    for (size_t i = 4; i < len; ++i) {
        x = x * 1664525u + 1013904223u;
        bytes[i] = (char)(x >> 24);
    }
    snprintf(path, sizeof path, "%s", tu_tmp("garbage.vdb"));
    assert_int_equal(tu_write_file(path, bytes, len), 0);
    expect_refused(path, NULL, CLS_ERROR_IO, "VDB");
    bytes[0] = 'x';
    assert_int_equal(tu_write_file(path, bytes, len), 0);
    expect_refused(path, NULL, CLS_ERROR_IO, "not a VDB file");
    free(bytes);
    snprintf(path, sizeof path, "%s", tu_tmp("text.vdb"));
    assert_int_equal(tu_write_file(path, "{\"asset\": 1}\n", 13), 0);
    expect_refused(path, NULL, CLS_ERROR_IO, "not a VDB file");
    expect_refused(tu_tmp("missing.vdb"), NULL, CLS_ERROR_IO, "cannot open");
    /* a grid that is not there: the message lists the file's */
    expect_refused(ball, "smoke", CLS_ERROR_INVALID_ARGUMENT, "'density' (float)");
    /* the wrong type */
    const int dims[3] = {8, 6, 4};
    const double xf[12] = {0.5, 0, 0, 0, 0, 0.5, 0, 0, 0, 0, 0.5, 0};
    snprintf(path, sizeof path, "%s", tu_tmp("vec3.vdb"));
    write_grid(path, "density", 3, dims, xf, slab);
    expect_refused(path, NULL, CLS_ERROR_UNSUPPORTED, "vec3s");
    /* bad values */
    snprintf(path, sizeof path, "%s", tu_tmp("nan.vdb"));
    write_grid(path, "density", 1, dims, xf, nan_at_5);
    expect_refused(path, NULL, CLS_ERROR_INVALID_ARGUMENT, "voxel (5, 2, 1) holds nan");
    snprintf(path, sizeof path, "%s", tu_tmp("negative.vdb"));
    write_grid(path, "density", 1, dims, xf, negative);
    expect_refused(path, NULL, CLS_ERROR_INVALID_ARGUMENT, "-0.25");
    snprintf(path, sizeof path, "%s", tu_tmp("huge.vdb"));
    write_grid(path, "density", 1, dims, xf, huge);
    expect_refused(path, NULL, CLS_ERROR_INVALID_ARGUMENT, "1e+30");
    snprintf(path, sizeof path, "%s", tu_tmp("empty.vdb"));
    write_grid(path, "density", 1, dims, xf, zeros);
    expect_refused(path, NULL, CLS_ERROR_EMPTY_SCENE, "no active voxels");
    /* a peak above 1 is divided out, with a warning that says by what */
    snprintf(path, sizeof path, "%s", tu_tmp("peak4.vdb"));
    write_grid(path, "density", 1, dims, xf, peak4);
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_load_vdb(sc, path, NULL));
    if (!strstr(cls_scene_warnings(sc), "peaks at 4") || !strstr(cls_scene_warnings(sc), path))
        fail_msg("warnings: %s", cls_scene_warnings(sc));
    double c[3] = {0.5, 1.0, 1.0}, w[3] = {3.0, 1.0, 1.0}; /* voxel (1,2,2) and (6,2,2) */
    tu_assert_near(cls__volume_grid_sample(sc->volume, c), 1.0, 1e-6, 0, "D at the peak", 0);
    tu_assert_near(cls__volume_grid_sample(sc->volume, w), 0.25, 1e-6, 0, "D elsewhere", 0);
    /* one volume a scene; meshes and a volume do not fill together */
    tu_expect_status(cls_scene_load_vdb(sc, ball, NULL), CLS_ERROR_UNSUPPORTED, "one volume");
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    cls_points *pts = NULL;
    tu_expect_status(cls_points_create(sc, NULL, &pts), CLS_ERROR_UNSUPPORTED, path);
    cls_scene_destroy(sc);
}

/* The CLI renders a .vdb end to end (and exports it as .vdb), and refuses a
 * missing grid naming --grid. */
static int cli(const char *args, const char *log)
{
    char cmd[16384];
    snprintf(cmd, sizeof cmd, "'%s' %s", CLS_CLI_PATH, args);
    return tu_run(cmd, log);
}

static void test_cli(void **state)
{
    (void)state;
    const char *ball = ball_file();
    char b[4096], png[4096], dens[4096], log[4096], args[16384];
    snprintf(b, sizeof b, "%s", ball);
    snprintf(png, sizeof png, "%s", tu_tmp("cli.png"));
    snprintf(dens, sizeof dens, "%s", tu_tmp("cli-density.vdb"));
    snprintf(log, sizeof log, "%s", tu_tmp("cli.log"));
    remove(png);
    remove(dens);
    snprintf(args, sizeof args,
             "render '%s' -o '%s' --res 64x48 --spacing 0.12 --passes 3 --export-density '%s'", b,
             png, dens);
    int rc = cli(args, log);
    char *text = tu_slurp(log, NULL);
    if (rc != 0)
        fail_msg("rc %d: %s", rc, text ? text : "");
    free(text);
    assert_true(tu_file_exists(png));
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_expect_status(cls_scene_load_vdb(sc, dens, &(cls_vdb_options){.grid = "scattered"}),
                     CLS_ERROR_UNSUPPORTED, "vec3s");
    tu_assert_ok(cls_scene_load_vdb(sc, dens, &(cls_vdb_options){.grid = "direct"}));
    cls_scene_destroy(sc);
    snprintf(args, sizeof args, "render '%s' -o '%s' --res 64x48 --grid smoke", b, png);
    rc = cli(args, log);
    text = tu_slurp(log, NULL);
    if (rc == 0 || !text || !strstr(text, "--grid") || !strstr(text, "'density'"))
        fail_msg("rc %d: %s", rc, text ? text : "");
    free(text);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_ball_fill), cmocka_unit_test(test_rotated),
        cmocka_unit_test(test_broken),    cmocka_unit_test(test_roundtrip),
        cmocka_unit_test(test_cli),
    };
    return cmocka_run_group_tests(tests, NULL, tu_teardown);
}
