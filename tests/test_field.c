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
 * spacing, its light solved in one pass (the alpha needs none). */
static cls_points *sphere_points(double *sigma_e)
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
    so.passes = 1;
    cls_solve_stats st;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, &st));
    *sigma_e = st.sigma_e;
    return pts;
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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_silhouette_sharpness),
    };
    return cmocka_run_group_tests(tests, NULL, tu_teardown);
}
