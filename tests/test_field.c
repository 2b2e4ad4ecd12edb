/* The density field at the pixels' resolution (kernels/field.cl): the
 * silhouette of a uniform, hard-edged sphere is as sharp as the physics
 * makes it, where the density resampled from the points blurs it over a
 * lattice spacing; the field is the points' density where the points are. */
#include "testutil.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define W 320
#define H 240
#define EYE_Z 4.0
#define FOV_DEG 40.0

/* The unit sphere, hard-edged and uniform (no noise), at the automatic
 * spacing, its light solved in `passes` passes (0: as the solve decides) with
 * the sun travelling along sun (NULL: the default). */
static cls_points *sphere_points_lit(double *sigma_e, int passes, const double *sun)
{
    float *v;
    uint32_t *ix;
    size_t nidx, nv = tu_uv_sphere(1.0, 48, 96, NULL, 0, 0, &v, &ix, &nidx);
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_triangles(sc, "sphere", v, nv, ix, nidx));
    cls_points_options po = {0};
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_scene_destroy(sc);
    free(v);
    free(ix);
    cls_solve_options so = {0};
    so.passes = passes;
    if (sun)
        memcpy(so.sun_dir, sun, sizeof so.sun_dir);
    cls_solve_stats st;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, &st));
    *sigma_e = st.sigma_e;
    return pts;
}

/* The alpha needs no light: one pass. */
static cls_points *sphere_points(double *sigma_e)
{
    return sphere_points_lit(sigma_e, 1, NULL);
}

static cls_image *render_sphere(cls_points *pts, int coarse)
{
    cls_render_options ro = {0};
    ro.width = W;
    ro.height = H;
    ro.camera_set = 1;
    ro.camera.eye[2] = EYE_Z;
    ro.camera.yfov_deg = FOV_DEG;
    ro.coarse_density = coarse;
    cls_image *img;
    cls_render_stats rs;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &img, &rs));
    assert_int_equal(rs.field, !coarse);
    return img;
}

/* The 10-90 % width in pixels of alpha along the middle rows, from the
 * disc's centre out to its right edge (linear interpolation between
 * pixels), averaged over the two middle rows. */
static double edge_width(const float *alpha)
{
    double sum = 0;
    for (int y = H / 2 - 1; y <= H / 2; ++y) {
        const float *row = alpha + (size_t)y * W;
        double x90 = -1, x10 = -1;
        for (int x = W / 2; x + 1 < W; ++x) {
            float a0 = row[x], a1 = row[x + 1];
            if (x90 < 0 && a0 >= 0.9f && a1 < 0.9f)
                x90 = x + (a0 - 0.9) / (a0 - a1);
            if (x10 < 0 && a0 >= 0.1f && a1 < 0.1f)
                x10 = x + (a0 - 0.1) / (a0 - a1);
        }
        if (x90 < 0 || x10 < 0)
            fail_msg("row %d: alpha never falls through 0.9 and 0.1", y);
        sum += x10 - x90;
    }
    return sum / 2;
}

/* Alpha of pixel (x, y) for a uniform ball of radius r and extinction
 * sigma: 1 - exp(-sigma chord) along the camera ray (ray.cl, camera_ray). */
static float ball_alpha(int x, int y, double r, double sigma)
{
    double th = tan(0.5 * FOV_DEG * M_PI / 180.0), aspect = (double)W / H;
    double sx = 2.0 * (x + 0.5) / W - 1.0, sy = 1.0 - 2.0 * (y + 0.5) / H;
    double d[3] = {sx * th * aspect, sy * th, -1.0};
    double l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    /* distance of the ray from the centre: |eye x d| / |d| */
    double b2 = EYE_Z * EYE_Z * (d[0] * d[0] + d[1] * d[1]) / (l * l);
    return b2 < r * r ? (float)(1.0 - exp(-sigma * 2.0 * sqrt(r * r - b2))) : 0.0f;
}

static void test_silhouette_sharpness(void **state)
{
    (void)state;
    double sigma;
    cls_points *pts = sphere_points(&sigma);
    float *alpha = malloc(sizeof(float) * W * H);
    /* The truth: the ball's own alpha (the facets of a 48 x 96 UV sphere lie
     * within 0.06 % of the radius). */
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
            alpha[(size_t)y * W + x] = ball_alpha(x, y, 1.0, sigma);
    double truth = edge_width(alpha);
    double width[2];
    for (int coarse = 0; coarse < 2; ++coarse) {
        cls_image *img = render_sphere(pts, coarse);
        for (size_t i = 0; i < (size_t)W * H; ++i)
            alpha[i] = cls_image_pixels(img)[i * CLS_CHANNELS + 3];
        width[coarse] = edge_width(alpha);
        cls_image_destroy(img);
    }
    printf("silhouette 10-90%% width: field %.2f px, resampled points %.2f px, exact ball "
           "%.2f px (spacing %.4g, sigma_e %.4g)\n",
           width[0], width[1], truth, cls_points_spacing(pts), sigma);
    /* The field's silhouette is the ball's, within a quarter; the points'
     * density is not (this is what the test tells apart). */
    assert_true(width[0] <= 1.25 * truth && width[0] >= truth / 1.25);
    assert_true(width[1] > 1.25 * truth);
    free(alpha);
    cls_points_destroy(pts);
}

/* The lattice's trace in an image of a uniform ball lit from the side: the
 * relative RMS, over the disc's inside (alpha > 0.999, at least 12 pixels in
 * from its edge), of the luminance's departure from its own Gaussian blur of
 * sigma 4 px (a high pass that keeps periods under about 10 px: the lattice's
 * is 5.5 px at the front of the ball). The ball's true image is smooth at
 * that scale. */
static double lattice_residual(const cls_image *img)
{
    const float *px = cls_image_pixels_const(img);
    enum { R = 12 };
    static double lum[H][W], tmp[H][W], blur[H][W];
    double g[2 * R + 1], gs = 0;
    for (int k = -R; k <= R; ++k)
        gs += g[k + R] = exp(-0.5 * k * k / 16.0);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const float *p = px + ((size_t)y * W + x) * CLS_CHANNELS;
            lum[y][x] = 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
        }
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            double a = 0;
            for (int k = -R; k <= R; ++k)
                a += g[k + R] * lum[y][x + k < 0 ? 0 : x + k >= W ? W - 1 : x + k];
            tmp[y][x] = a / gs;
        }
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            double a = 0;
            for (int k = -R; k <= R; ++k)
                a += g[k + R] * tmp[y + k < 0 ? 0 : y + k >= H ? H - 1 : y + k][x];
            blur[y][x] = a / gs;
        }
    double num = 0, den = 0;
    int n = 0;
    for (int y = R; y < H - R; ++y)
        for (int x = R; x < W - R; ++x) {
            int inside = 1;
            for (int dy = -R; dy <= R && inside; dy += R)
                for (int dx = -R; dx <= R && inside; dx += R)
                    inside = px[((size_t)(y + dy) * W + x + dx) * CLS_CHANNELS + 3] > 0.999f;
            if (!inside)
                continue;
            double d = lum[y][x] - blur[y][x];
            num += d * d;
            den += blur[y][x] * blur[y][x];
            n++;
        }
    if (n < 1000)
        fail_msg("only %d pixels inside the disc", n);
    return sqrt(num / den);
}

static void test_no_lattice_pattern(void **state)
{
    (void)state;
    double sigma, sun[3] = {1, -0.2, -0.3};
    cls_points *pts = sphere_points_lit(&sigma, 0, sun);
    double res[2];
    for (int coarse = 0; coarse < 2; ++coarse) {
        cls_image *img = render_sphere(pts, coarse);
        res[coarse] = lattice_residual(img);
        cls_image_destroy(img);
    }
    printf("ball lit from the side: high-pass residual %.5f with the field, %.5f resampled\n",
           res[0], res[1]);
    /* Measured on PoCL: 0.0174 with the field (the light's R and L averaged
     * over tents of two spacings), 0.0393 resampled; 0.029 with the field's
     * density and direct light but R and L through tents of one spacing: the
     * pattern on the lit side is the lattice of the solved light's direction
     * and ratio, which the Mie phase's forward peak turns into stripes. What
     * is left is mostly the Mie layer's bright patch on the lit side, whose
     * edge still shows the lattice faintly. */
    assert_true(res[0] < 0.6 * res[1]);
    assert_true(res[0] < 0.02);
    cls_points_destroy(pts);
}

/* Saved points keep their field: the render of a PLY from the solve is the
 * render of the points that wrote it, bit for bit; a PLY cut short inside the
 * field's shell is refused, naming the file and the shell. */
static void test_field_survives_ply(void **state)
{
    (void)state;
    cls_points *pts = tu_tool_cloud(1.0 / 16), *back;
    cls_solve_options so = {0};
    so.passes = 2;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, NULL));
    const char *path = tu_tmp("field.ply");
    tu_assert_ok(cls_points_write_ply(pts, path));
    tu_assert_ok(cls_points_read_ply(path, &back));
    cls_render_options ro = {0};
    ro.width = 80;
    ro.height = 60;
    cls_image *a, *b;
    cls_render_stats ra, rb;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &a, &ra));
    tu_assert_ok(cls_render(tu_context(), back, &ro, &b, &rb));
    assert_true(ra.field && rb.field);
    assert_memory_equal(cls_image_pixels_const(a), cls_image_pixels_const(b),
                        (size_t)80 * 60 * CLS_CHANNELS * sizeof(float));
    cls_image_destroy(a);
    cls_image_destroy(b);
    cls_points_destroy(back);

    size_t len;
    char *data = tu_slurp(path, &len);
    assert_non_null(data);
    const char *cut = tu_tmp("field-cut.ply");
    assert_int_equal(tu_write_file(cut, data, len - 40), 0); /* the last shell nodes */
    free(data);
    tu_expect_status(cls_points_read_ply(cut, &back), CLS_ERROR_IO, "shell");
    tu_expect_status(cls_points_read_ply(cut, &back), CLS_ERROR_IO, "field-cut.ply");
    cls_points_destroy(pts);
}

/* The field's finest octave follows the pixel footprint and the fill's
 * quality (render.c view_octaves): a finer quality adds about one octave per
 * doubling, within the four extra octaves, and the quality travels with the
 * points through a PLY. */
static int octaves_at(double quality, int width, int height, int through_ply)
{
    cls_points *pts = tu_tool_cloud_quality(1.0 / 16, quality);
    cls_solve_options so = {0};
    so.passes = CLS_PASSES_NONE;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, NULL));
    if (through_ply) {
        const char *path = tu_tmp("quality.ply");
        cls_points *back;
        tu_assert_ok(cls_points_write_ply(pts, path));
        tu_assert_ok(cls_points_read_ply(path, &back));
        cls_points_destroy(pts);
        pts = back;
    }
    cls_render_options ro = {0};
    ro.width = width;
    ro.height = height;
    cls_image *img;
    cls_render_stats rs;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &img, &rs));
    assert_true(rs.field);
    cls_image_destroy(img);
    cls_points_destroy(pts);
    return rs.field_octaves;
}

static void test_octaves_follow_quality(void **state)
{
    (void)state;
    /* quality 4 and 1/4 move the finest wavelength by 1.97 octaves (the
     * octaves step by 2.03), so the count moves by at least one; measured
     * 5 and 6 at 64x48, 6 and 8 at 640x480 */
    const int q1 = octaves_at(1.0, 64, 48, 0), q4 = octaves_at(4.0, 64, 48, 0),
              ply = octaves_at(4.0, 64, 48, 1), quarter = octaves_at(0.25, 640, 480, 0),
              full = octaves_at(1.0, 640, 480, 0);
    print_message("field octaves at 64x48: quality 1 %d, 4 %d (through a PLY: %d); at 640x480: "
                  "quality 1/4 %d, 1 %d\n",
                  q1, q4, ply, quarter, full);
    assert_true(q4 >= q1 + 1);
    assert_int_equal(ply, q4);
    assert_true(quarter <= full - 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_silhouette_sharpness),
        cmocka_unit_test(test_no_lattice_pattern),
        cmocka_unit_test(test_field_survives_ply),
        cmocka_unit_test(test_octaves_follow_quality),
    };
    return cmocka_run_group_tests(tests, NULL, tu_teardown);
}
