/* The whole pipeline on generated meshes and the built-in cloud: the inside
 * test, the effects the method must show (§7 of ALGORITHM.md), determinism. */
#include "testutil.h"

#include "model/model.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static cls_points *fill_sphere(const double (*holes)[3], int nholes, double hole_r)
{
    float *v;
    uint32_t *ix;
    size_t nidx, nv = tu_uv_sphere(1.0, 24, 48, holes, nholes, hole_r, &v, &ix, &nidx);
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_triangles(sc, "sphere", v, nv, ix, nidx));
    cls_points_options po = {0};
    po.spacing = 0.08;
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_scene_destroy(sc);
    free(v);
    free(ix);
    return pts;
}

/* Checks that every node of the points' own lattice within r < r_in of the
 * sphere's centre is a point, and that no point lies beyond r_out. */
static void check_filled(const cls_points *pts, double r_in, double r_out, const char *what)
{
    enum { R = 40, S = 2 * R + 1 };
    cls_points_view v;
    cls_points_get_view(pts, &v);
    unsigned char *have = calloc((size_t)S * S * S, 1);
    const double h = v.spacing;
    double x0[3];
    for (int c = 0; c < 3; ++c)
        x0[c] = v.p[c] + v.origin[c];
    for (size_t i = 0; i < v.n; ++i) {
        int q[3];
        double r2 = 0;
        for (int c = 0; c < 3; ++c) {
            double x = v.p[3 * i + c] + v.origin[c];
            r2 += x * x;
            q[c] = (int)lround((x - x0[c]) / h);
            assert_true(q[c] > -R && q[c] < R);
        }
        if (sqrt(r2) > r_out)
            fail_msg("%s: point %zu at r = %.4g, outside the sphere", what, i, sqrt(r2));
        have[((size_t)(q[2] + R) * S + (q[1] + R)) * S + (q[0] + R)] = 1;
    }
    size_t checked = 0;
    for (int k = -R + 1; k < R; ++k)
        for (int j = -R + 1; j < R; ++j)
            for (int i = -R + 1; i < R; ++i) {
                double x = x0[0] + i * h, y = x0[1] + j * h, z = x0[2] + k * h;
                if (x * x + y * y + z * z >= r_in * r_in)
                    continue;
                ++checked;
                if (!have[((size_t)(k + R) * S + (j + R)) * S + (i + R)])
                    fail_msg("%s: lattice node (%.3f, %.3f, %.3f) inside the sphere has no point "
                             "(a streak or a hollow)", what, x, y, z);
            }
    assert_true(checked > 1000);
    free(have);
}

/* Five holes, one at the bottom pole as in the bunny's base, three of them on
 * the axes the rays follow: the inside must still fill completely. */
static void test_inside_mesh_with_holes_fills(void **state)
{
    (void)state;
    static const double holes[5][3] = {{0, -1, 0}, {1, 0, 0}, {0, 0.3, 0.95}, {-0.7, 0.7, 0}, {0, 0, -1}};
    cls_points *closed = fill_sphere(NULL, 0, 0), *holed = fill_sphere(holes, 5, 0.25);
    /* The closed sphere fills to its surface (the UV sphere's facets lie
     * inside r = 1 by up to 1 - cos(pi/24) = 0.9%). */
    check_filled(closed, 0.98, 1.001, "closed sphere");
    /* With holes, nodes 0.25 or more from every hole's rim */
    check_filled(holed, 0.75, 1.001, "sphere with 5 holes");
    double ratio = (double)cls_points_count(holed) / cls_points_count(closed);
    if (fabs(ratio - 1) > 0.03)
        fail_msg("holed sphere has %zu points, closed %zu", cls_points_count(holed),
                 cls_points_count(closed));
    /* volume check: 4/3 pi / h^3 nodes expected within a few percent */
    double expect = 4.0 / 3.0 * M_PI / (0.08 * 0.08 * 0.08);
    tu_assert_near((double)cls_points_count(closed), expect, 0, 0.03, "closed sphere points", 0);
    cls_points_destroy(closed);
    cls_points_destroy(holed);
}

/* The winding number's tree (model/winding.c) against the sum over every
 * triangle, on spheres with the five holes above (2,000 and 32,328
 * triangles): through the tree with no dipoles it is the same sum, and with
 * dipoles beyond CLS_WINDING_BETA radii its largest error must stay below a
 * quarter of CLS_WINDING_MARGIN, the band about 1/2 the inside test recomputes
 * exactly. Points: uniform in the box around the sphere, and on shells of
 * radius 0.9 to 1.1 through the holes' rims, where the number crosses 1/2. */
static void test_winding_tree_matches_exact(void **state)
{
    (void)state;
    static const double holes[5][3] = {{0, -1, 0}, {1, 0, 0}, {0, 0.3, 0.95}, {-0.7, 0.7, 0}, {0, 0, -1}};
    static const int res[2][2] = {{24, 48}, {96, 192}};
    for (int m = 0; m < 2; ++m) {
        float *v;
        uint32_t *ix;
        size_t nidx;
        tu_uv_sphere(1.0, res[m][0], res[m][1], holes, 5, 0.25, &v, &ix, &nidx);
        size_t ntri = nidx / 3;
        double *tri = malloc(ntri * 9 * sizeof *tri);
        assert_non_null(tri);
        for (size_t t = 0; t < ntri; ++t)
            for (int c = 0; c < 3; ++c)
                for (int k = 0; k < 3; ++k)
                    tri[9 * t + 3 * c + k] = v[3 * ix[3 * t + c] + k];
        cls__winding *w;
        tu_assert_ok(cls__winding_build(tri, ntri, &w));
        uint32_t seed = 12345;
        double worst = 0, worst_tree = 0, near_half = 0;
        for (int q = 0; q < 1500; ++q) {
            double u[3];
            for (int c = 0; c < 3; ++c) {
                seed = seed * 1664525u + 1013904223u;
                u[c] = (double)seed / 4294967296.0;
            }
            double p[3];
            if (q % 2 == 0) {
                for (int c = 0; c < 3; ++c)
                    p[c] = 2.6 * u[c] - 1.3;
            } else { /* around hole q / 2 % 5, off its axis by up to its radius */
                const double *a = holes[(q / 2) % 5];
                double len = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]), r = 0.9 + 0.2 * u[0];
                for (int c = 0; c < 3; ++c)
                    p[c] = r * (a[c] / len + 0.3 * (u[(c + 1) % 3] - 0.5));
            }
            double e = cls__winding_exact(tri, ntri, p);
            double t0 = cls__winding_at(w, p, 0.0), tb = cls__winding_at(w, p, CLS_WINDING_BETA);
            worst_tree = fmax(worst_tree, fabs(t0 - e));
            worst = fmax(worst, fabs(tb - e));
            near_half += fabs(fabs(e) - 0.5) < 0.25;
        }
        print_message("%zu triangles: largest error through the tree %.2g, with dipoles beyond "
                      "%.1f radii %.2g (%.0f points with 1/4 < |w| < 3/4)\n", ntri, worst_tree,
                      CLS_WINDING_BETA, worst, near_half);
        if (!(worst_tree < 1e-9))
            fail_msg("%zu triangles: the tree's exact sum differs by %.3g", ntri, worst_tree);
        if (!(worst < 0.25 * CLS_WINDING_MARGIN))
            fail_msg("%zu triangles: the dipoles err by %.3g, more than a quarter of the margin %g",
                     ntri, worst, CLS_WINDING_MARGIN);
        assert_true(near_half > 20);
        cls__winding_free(w);
        free(tri);
        free(v);
        free(ix);
    }
}

static void test_empty_or_degenerate_mesh_is_a_clear_error(void **state)
{
    (void)state;
    cls_scene *sc;
    cls_points *pts = NULL;
    tu_assert_ok(cls_scene_create(&sc));
    cls_points_options po = {0};
    assert_int_equal(cls_points_create(sc, &po, &pts), CLS_ERROR_EMPTY_SCENE);
    assert_null(pts);
    assert_non_null(strstr(cls_last_error(), "no cloud triangles"));
    /* a flat square: it has extent but no inside */
    const float sq[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
    const uint32_t ix[] = {0, 1, 2, 0, 2, 3};
    tu_assert_ok(cls_scene_add_triangles(sc, "flat", sq, 4, ix, 6));
    assert_int_equal(cls_points_create(sc, &po, &pts), CLS_ERROR_EMPTY_SCENE);
    assert_non_null(strstr(cls_last_error(), "no lattice point lies inside"));
    /* all vertices in one place: no extent */
    cls_scene_destroy(sc);
    tu_assert_ok(cls_scene_create(&sc));
    const float pt[] = {2, 2, 2, 2, 2, 2, 2, 2, 2};
    const uint32_t ix3[] = {0, 1, 2};
    tu_assert_ok(cls_scene_add_triangles(sc, "point", pt, 3, ix3, 3));
    assert_int_equal(cls_points_create(sc, &po, &pts), CLS_ERROR_EMPTY_SCENE);
    cls_scene_destroy(sc);
}

/* ---- the default cloud, small enough for CI */
static cls_points *default_cloud(double spacing_rel)
{
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    cls_points_options po = {0};
    po.spacing_rel = spacing_rel;
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_scene_destroy(sc);
    return pts;
}

static void solve_sigma(cls_points *pts, cls_iteration it, int passes, double sx, double sy,
                        double sz, double sigma_rel)
{
    cls_solve_options so = {0};
    so.sigma_e_rel = sigma_rel;
    so.iteration = it;
    so.passes = passes;
    so.sun_dir[0] = sx;
    so.sun_dir[1] = sy;
    so.sun_dir[2] = sz;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, NULL));
}

static void solve(cls_points *pts, cls_iteration it, int passes, double sx, double sy, double sz)
{
    solve_sigma(pts, it, passes, sx, sy, sz, 0);
}

static cls_image *render_cam(const cls_points *pts, int w, int h, const cls_camera *cam)
{
    cls_render_options ro = {0};
    if (cam) {
        ro.camera = *cam;
        ro.camera_set = 1;
    }
    ro.width = w;
    ro.height = h;
    ro.no_sky = 1;
    cls_image *img;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &img, NULL));
    return img;
}

static cls_image *render_front(const cls_points *pts, int w, int h)
{
    return render_cam(pts, w, h, NULL);
}

/* Mean luminance over pixels whose alpha lies in [amin, amax] and whose x lies
 * in [x0, x1) (fractions of the width). */
static double mean_lum(const cls_image *img, double amin, double amax, double x0, double x1, int *count)
{
    const float *px = cls_image_pixels_const(img);
    int w = cls_image_width(img), h = cls_image_height(img), n = 0;
    double sum = 0;
    for (int y = 0; y < h; ++y)
        for (int x = (int)(x0 * w); x < (int)(x1 * w); ++x) {
            const float *p = px + ((size_t)y * w + x) * CLS_CHANNELS;
            if (p[CLS_CH_A] < amin || p[CLS_CH_A] > amax)
                continue;
            sum += 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
            ++n;
        }
    if (count)
        *count = n;
    return n ? sum / n : 0;
}

/* A scene written by Blender's own glTF exporter (tools/make_blender_scene.py):
 * an icosphere "Cloud" of radius 1 at glTF (0, 1, 0), a camera at (6, 3, 6)
 * aimed at it (50 mm lens, 640x480), and a sun of strength 3 W/m2, which
 * Blender writes as 2049 lux. Rendered as the command line does (the scene's
 * camera and sun, the default exposure), the cloud is exposed as Blender shows
 * it, neither black nor white, and it lies in the image where the camera's
 * frustum puts the sphere. */
static void test_blender_scene_exposed_and_framed(void **state)
{
    (void)state;
    const char *path = CLS_SOURCE_DIR "/tests/data/blender_sun.glb";
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_load_gltf(sc, path, NULL));
    assert_string_equal(cls_scene_warnings(sc), "");
    cls_render_options ro = {0};
    ro.width = 160;
    ro.height = 120;
    assert_int_equal(cls_scene_camera(sc, &ro.camera), 1);
    assert_int_equal(cls_scene_sun(sc, &ro.sun), 1);
    ro.camera_set = ro.sun_set = 1;
    tu_assert_near(ro.sun.intensity, 3.0 * 683 / CLS_SUN_UNIT_LUX, 1e-6, 0, "sun.intensity", 0);
    /* Blender's Z-up (6, -6, 3) is glTF's Y-up (6, 3, 6) */
    const double eye[3] = {6, 3, 6};
    for (int k = 0; k < 3; ++k)
        tu_assert_near(ro.camera.eye[k], eye[k], 1e-5, 0, "camera.eye", k);
    cls_points_options po = {0};
    po.spacing = 0.1;
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_solve_options so = {0};
    assert_int_equal(cls_scene_sun(sc, NULL), 1);
    memcpy(so.sun_dir, ro.sun.direction, sizeof so.sun_dir);
    so.passes = 4;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, NULL));
    cls_image *img;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &img, NULL));

    /* exposure: the PNG's tone map at the default exposure, over the cloud */
    const float *px = cls_image_pixels_const(img);
    double sum = 0, cx = 0, cy = 0, area = 0;
    int n = 0, white = 0;
    for (int y = 0; y < ro.height; ++y)
        for (int x = 0; x < ro.width; ++x) {
            const float *p = px + ((size_t)y * ro.width + x) * CLS_CHANNELS;
            area += p[CLS_CH_A];
            cx += p[CLS_CH_A] * (x + 0.5);
            cy += p[CLS_CH_A] * (y + 0.5);
            if (p[CLS_CH_A] < 0.9)
                continue;
            double t[3];
            for (int c = 0; c < 3; ++c)
                t[c] = 1 - exp(-CLS_DEFAULT_EXPOSURE * p[c]);
            sum += 0.2126 * t[0] + 0.7152 * t[1] + 0.0722 * t[2];
            white += t[0] > 0.98 && t[1] > 0.98 && t[2] > 0.98;
            ++n;
        }
    assert_true(n > 500);
    double mean = sum / n;
    if (!(mean > 0.3 && mean < 0.85) || white > n / 10)
        fail_msg("tone-mapped cloud: mean %.3f (want 0.3..0.85), %d of %d pixels white", mean, white, n);

    /* framing: the sphere's centre projects to the middle of the image, and its
     * disc (angular radius asin(1 / distance)) has the area the cloud covers */
    const double c[3] = {0, 1, 0};
    double fwd[3], d2 = 0;
    for (int k = 0; k < 3; ++k) {
        fwd[k] = c[k] - eye[k];
        d2 += fwd[k] * fwd[k];
    }
    double f = 0.5 * ro.height / tan(0.5 * ro.camera.yfov_deg * M_PI / 180);
    double r_px = f * tan(asin(1 / sqrt(d2)));
    cx /= area;
    cy /= area;
    if (fabs(cx - 0.5 * ro.width) > 2 || fabs(cy - 0.5 * ro.height) > 2)
        fail_msg("cloud centred at (%.1f, %.1f), the frustum puts it at (%.1f, %.1f)", cx, cy,
                 0.5 * ro.width, 0.5 * ro.height);
    if (!(fabs(area / (M_PI * r_px * r_px) - 1) < 0.15))
        fail_msg("cloud covers %.0f pixels, the sphere's disc %.0f", area, M_PI * r_px * r_px);
    print_message("blender scene: tone-mapped cloud mean %.3f, %d of %d pixels white; centre (%.2f, "
                  "%.2f) of (%.1f, %.1f); area %.0f px, the disc's %.0f px\n",
                  mean, white, n, cx, cy, 0.5 * ro.width, 0.5 * ro.height, area, M_PI * r_px * r_px);
    cls_image_destroy(img);
    cls_points_destroy(pts);
    cls_scene_destroy(sc);
}

/* Sun from the left (travelling +x), camera in front: the left half of the
 * cloud's image is far brighter than the right. */
static void test_lit_side_much_brighter_than_unlit(void **state)
{
    (void)state;
    cls_points *pts = default_cloud(1.0 / 24);
    solve(pts, CLS_ITER_ORDERS, 6, 1, -0.2, 0);
    cls_image *img = render_front(pts, 96, 72);
    int nl, nr;
    double lit = mean_lum(img, 0.9, 1, 0.0, 0.5, &nl), unlit = mean_lum(img, 0.9, 1, 0.5, 1.0, &nr);
    assert_true(nl > 50 && nr > 50);
    if (!(lit > 3.0 * unlit))
        fail_msg("lit half %.4g, unlit half %.4g: expected a ratio above 3", lit, unlit);
    cls_image_destroy(img);
    cls_points_destroy(pts);
}

/* Sun right behind the cloud, shining towards a distant camera (the whole
 * cloud within 1.5 degrees of the sun): the thin rim glows brighter than the
 * optically thick core, which the forward lobe cannot cross. */
static void test_silver_lining_thin_backlit_part_brighter(void **state)
{
    (void)state;
    cls_points *pts = default_cloud(1.0 / 24);
    double dir[3] = {0, 0.18, 1}, len = sqrt(1 + 0.18 * 0.18);
    solve_sigma(pts, CLS_ITER_ORDERS, 6, dir[0], dir[1], dir[2], 30);
    cls_points_view v;
    cls_points_get_view(pts, &v);
    cls_camera cam = {{0}, {0}, {0, 1, 0}, 3.0};
    for (int c = 0; c < 3; ++c) {
        cam.target[c] = v.origin[c];
        cam.eye[c] = v.origin[c] + 60.0 * dir[c] / len;
    }
    cls_image *img = render_cam(pts, 192, 144, &cam);
    int nt, nc;
    double thin = mean_lum(img, 0.05, 0.8, 0, 1, &nt), thick = mean_lum(img, 0.995, 1, 0, 1, &nc);
    print_message("backlit: %d rim pixels (alpha 0.05-0.8) at %.4g, %d core pixels at %.4g\n", nt,
                  thin, nc, thick);
    /* The density field's silhouette is sharp (at sigma_e 30r the rim is
     * under a pixel wide at 96x72): a finer image and a wider alpha band. */
    assert_true(nt > 20 && nc > 50);
    if (!(thin > 2.0 * thick))
        fail_msg("backlit: thin rim %.4g, thick core %.4g: expected the rim above twice the core",
                 thin, thick);
    cls_image_destroy(img);
    cls_points_destroy(pts);
}

/* Figure 9: with more passes light reaches the points in the sun's shadow. */
static void test_more_passes_spread_light_into_interior(void **state)
{
    (void)state;
    const int passes[] = {CLS_PASSES_NONE, 1, 2, 4};
    double prev = -1;
    for (int k = 0; k < 4; ++k) {
        cls_points *pts = default_cloud(1.0 / 24);
        solve(pts, CLS_ITER_ORDERS, passes[k], 1, -0.2, 0);
        cls_points_view v;
        cls_points_get_view(pts, &v);
        double sum = 0;
        size_t n = 0;
        for (size_t i = 0; i < v.n; ++i)
            if (v.cd[3 * i] < 0.02) { /* deep in the sun's shadow */
                sum += v.ci[3 * i + 1];
                ++n;
            }
        assert_true(n > 100);
        double mean = sum / n;
        if (!(mean > prev * 1.05))
            fail_msg("shadowed points' mean light %.4g after %d passes, %.4g before: expected growth",
                     mean, passes[k] < 0 ? 0 : passes[k], prev);
        prev = mean;
        cls_points_destroy(pts);
    }
}

/* Figure 8 (thesis mode): points on the lit side receive forward and back
 * scattering, so their R falls; a band across the middle keeps a higher R. */
static void test_ratio_lower_on_lit_side_than_in_band(void **state)
{
    (void)state;
    cls_points *pts = default_cloud(1.0 / 24);
    solve(pts, CLS_ITER_THESIS, 4, 1, 0, 0);
    cls_points_view v;
    cls_points_get_view(pts, &v);
    double xmin = 1e30, xmax = -1e30;
    for (size_t i = 0; i < v.n; ++i) {
        xmin = fmin(xmin, v.p[3 * i]);
        xmax = fmax(xmax, v.p[3 * i]);
    }
    double lit = 0, band = 0;
    size_t nl = 0, nb = 0;
    for (size_t i = 0; i < v.n; ++i) {
        double u = (v.p[3 * i] - xmin) / (xmax - xmin); /* 0 at the lit side */
        if (u < 0.15) {
            lit += v.r[i];
            ++nl;
        } else if (u > 0.45 && u < 0.55) {
            band += v.r[i];
            ++nb;
        }
    }
    assert_true(nl > 20 && nb > 20);
    lit /= nl;
    band /= nb;
    if (!(lit < band - 0.05))
        fail_msg("mean R on the lit side %.4g, in the middle band %.4g: expected lower on the lit side",
                 lit, band);
    cls_points_destroy(pts);
}

/* The glory: sun straight behind the camera, the built-in Lorenz-Mie table.
 * Along a radius from the anti-solar point the red/blue ratio of the image
 * oscillates: blue's first bright ring (178.8 degrees from the sun in the
 * table) lies inside red's (178.2), so the ratio has a minimum near 1.1
 * degrees from the anti-solar point and a maximum further out. */
static void test_glory_red_ring_outside_blue(void **state)
{
    (void)state;
    cls_points *pts = default_cloud(1.0 / 24);
    solve(pts, CLS_ITER_ORDERS, 4, 0, 0, -1);
    cls_points_view v;
    cls_points_get_view(pts, &v);
    const double fov = 12.0;
    cls_camera cam = {{v.origin[0], v.origin[1], v.origin[2] + 8}, {v.origin[0], v.origin[1], v.origin[2]},
                      {0, 1, 0}, fov};
    enum { W = 200, BINS = 24 };
    cls_image *img = render_cam(pts, W, W, &cam);
    const float *px = cls_image_pixels_const(img);
    double r[BINS] = {0}, b[BINS] = {0};
    const double t = tan(0.5 * fov * M_PI / 180.0);
    for (int y = 0; y < W; ++y)
        for (int x = 0; x < W; ++x) {
            double sx = (2.0 * (x + 0.5) / W - 1) * t, sy = (1 - 2.0 * (y + 0.5) / W) * t;
            int bin = (int)(atan(sqrt(sx * sx + sy * sy)) * 180 / M_PI / 0.25); /* 0.25 degree rings */
            const float *p = px + ((size_t)y * W + x) * CLS_CHANNELS;
            if (bin < BINS && p[CLS_CH_A] > 0.99f) {
                r[bin] += p[0];
                b[bin] += p[2];
            }
        }
    double lo = 1e30, hi = 0;
    int at_lo = -1, at_hi = -1;
    for (int k = 2; k <= 6; ++k) /* 0.5 to 1.75 degrees: blue's ring */
        if (r[k] / b[k] < lo) {
            lo = r[k] / b[k];
            at_lo = k;
        }
    for (int k = at_lo + 1; k <= 12; ++k) /* further out: red's ring */
        if (r[k] / b[k] > hi) {
            hi = r[k] / b[k];
            at_hi = k;
        }
    print_message("  glory: R/B minimum %.4f at %.2f deg, maximum %.4f at %.2f deg from the anti-solar point\n",
                  lo, (at_lo + 0.5) * 0.25, hi, (at_hi + 0.5) * 0.25);
    /* a ring, not a trend: the ratio rises again by 3% or more after the minimum */
    if (!(at_hi > at_lo && hi > 1.03 * lo && at_hi < 12))
        fail_msg("no glory: R/B minimum %.4f at bin %d, maximum after it %.4f at bin %d", lo, at_lo,
                 hi, at_hi);
    cls_image_destroy(img);
    cls_points_destroy(pts);
}

static void test_two_runs_bitwise_identical(void **state)
{
    (void)state;
    cls_image *img[2];
    for (int k = 0; k < 2; ++k) {
        cls_points *pts = default_cloud(1.0 / 20);
        solve(pts, CLS_ITER_ORDERS, 3, 0.8, -0.35, 0.35);
        img[k] = render_front(pts, 64, 48);
        cls_points_destroy(pts);
    }
    size_t bytes = (size_t)64 * 48 * CLS_CHANNELS * sizeof(float);
    assert_memory_equal(cls_image_pixels_const(img[0]), cls_image_pixels_const(img[1]), bytes);
    cls_image_destroy(img[0]);
    cls_image_destroy(img[1]);
}

/* Every output value of a default render is finite and non-negative, and
 * alpha lies in [0, 1]. */
static void test_render_values_finite_and_bounded(void **state)
{
    (void)state;
    cls_points *pts = default_cloud(1.0 / 20);
    solve(pts, CLS_ITER_ORDERS, 3, 0.8, -0.35, 0.35);
    cls_image *img = render_front(pts, 64, 48);
    const float *px = cls_image_pixels_const(img);
    for (size_t i = 0; i < (size_t)64 * 48 * CLS_CHANNELS; ++i)
        if (!(isfinite(px[i]) && px[i] >= 0))
            fail_msg("value %zu (channel %zu) is %g", i, i % CLS_CHANNELS, px[i]);
    for (size_t i = 0; i < (size_t)64 * 48; ++i)
        assert_true(px[i * CLS_CHANNELS + CLS_CH_A] <= 1.0f);
    cls_image_destroy(img);
    cls_points_destroy(pts);
}

/* Light-weighted statistics of one view for comparing two renders. */
static void view_stats(const cls_image *img, double *alpha, double *lum)
{
    const float *px = cls_image_pixels_const(img);
    size_t n = (size_t)cls_image_width(img) * cls_image_height(img);
    *alpha = *lum = 0;
    for (size_t i = 0; i < n; ++i) {
        const float *p = px + i * CLS_CHANNELS;
        *alpha += p[CLS_CH_A] / n;
        *lum += (0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]) / n;
    }
}

/* Two copies of a cloud 1000 units apart (issue 6): binning and the render
 * grid store only what is occupied, so points, cells and device memory are
 * about twice one cloud's (the bounding box is 400 times longer), each copy
 * gets the light one cloud alone gets, and a view of each from the middle,
 * 500 units of empty box away, shows it as the lone cloud's view does. */
static void test_two_far_apart_clouds_cost_twice_one(void **state)
{
    (void)state;
    cls_points *base = default_cloud(1.0 / 20);
    cls_points_view v;
    cls_points_get_view(base, &v);
    const size_t n = v.n;
    /* Absolute settings: relative ones would follow the pair's bounding box. */
    cls_solve_options so = {0};
    so.sigma_e = 5.0;
    so.passes = 3;
    cls_solve_stats s1, s2;
    /* The gap: a whole number of spacings, so that the render grid's nodes sit
     * on both copies' lattices alike (resampling an offset lattice changes the
     * edge), and of the far field's coarsest cells (the binning cell times
     * 2^levels, from the lone cloud's solve below), so that both copies' sources
     * group alike: its groups follow the pyramid's cells, and another
     * alignment moves a point's light by up to 8 % (the default thetas). */
    double *xyz = malloc(2 * n * 3 * sizeof *xyz);
    float *d = malloc(2 * n * sizeof *d);
    assert_non_null(xyz);
    assert_non_null(d);
    for (size_t i = 0; i < n; ++i) {
        for (int c = 0; c < 3; ++c)
            xyz[3 * i + c] = v.p[3 * i + c] + v.origin[c];
        d[i] = d[n + i] = v.d[i];
    }
    cls_points *one, *two;
    tu_assert_ok(cls_points_from_arrays(n, xyz, d, v.spacing, &one));
    tu_assert_ok(cls_solve(tu_context(), one, &so, &s1));
    double unit = v.spacing;
    if (s1.far_field_used)
        unit = s1.cell_size * ldexp(1.0, s1.far_levels);
    assert_true(fabs(unit / v.spacing - round(unit / v.spacing)) < 1e-6);
    const double gap = round(1000.0 / unit) * unit;
    for (size_t i = 0; i < n; ++i) {
        for (int c = 0; c < 3; ++c)
            xyz[3 * (n + i) + c] = xyz[3 * i + c];
        xyz[3 * (n + i)] += gap;
    }
    tu_assert_ok(cls_points_from_arrays(2 * n, xyz, d, v.spacing, &two));
    cls_points_destroy(base);
    free(d);
    tu_assert_ok(cls_solve(tu_context(), two, &so, &s2));
    print_message("  one cloud: %zu points, %zu of %zu cells, %zu device bytes; "
                  "two: %zu points, %zu of %zu cells, %zu device bytes\n",
                  s1.points, s1.cells_occupied, s1.cells, s1.device_bytes, s2.points,
                  s2.cells_occupied, s2.cells, s2.device_bytes);
    assert_true(s2.points == 2 * s1.points);
    assert_true(s2.cells > 100 * s1.cells); /* the box is far larger ... */
    assert_true(s2.cells_occupied <= 2.5 * s1.cells_occupied); /* ... what is stored is not */
    assert_true(s2.device_bytes <= 2.5 * s1.device_bytes);
    assert_true(s1.cutoff_radius == s2.cutoff_radius && s1.cell_size == s2.cell_size);
    /* Determinism through the sparse binning and hashes: solving again gives
     * the same light bit for bit. */
    {
        cls_points_view a;
        cls_points_get_view(two, &a);
        float *ci0 = malloc(2 * n * 3 * sizeof *ci0);
        memcpy(ci0, a.ci, 2 * n * 3 * sizeof *ci0);
        tu_assert_ok(cls_solve(tu_context(), two, &so, NULL));
        cls_points_get_view(two, &a);
        assert_memory_equal(ci0, a.ci, 2 * n * 3 * sizeof *ci0);
        free(ci0);
    }

    /* Each copy gets the lone cloud's light. The pair's local frame is centred
     * 500 units away, where a float position carries 3e-5 of rounding (2e-4
     * of a spacing): 1e-3 relative on the mean and 2e-2 on any point. */
    cls_points_view v1, v2;
    cls_points_get_view(one, &v1);
    cls_points_get_view(two, &v2);
    double m1 = 0, m2[2] = {0, 0}, worst = 0;
    for (size_t i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) {
            double a = v1.ci[3 * i + c];
            m1 += a;
            for (int k = 0; k < 2; ++k) {
                double b = v2.ci[3 * (k * n + i) + c];
                m2[k] += b;
                worst = fmax(worst, fabs(b - a) / fmax(fabs(a), 1e-3));
            }
        }
    print_message("  mean Ci: one %.6g, copies %.6g and %.6g; worst point %.2g relative\n",
                  m1 / (3.0 * n), m2[0] / (3.0 * n), m2[1] / (3.0 * n), worst);
    for (int k = 0; k < 2; ++k)
        assert_true(fabs(m2[k] - m1) <= 1e-3 * m1);
    assert_true(worst <= 2e-2);

    /* Views: from the middle of the pair towards each copy (the rays cross 500
     * units of empty box first), against the lone cloud seen from the same
     * place relative to it. A narrow field of view frames the cloud. */
    double c0[3];
    for (int c = 0; c < 3; ++c)
        c0[c] = v1.origin[c];
    cls_render_options ro = {0};
    ro.width = 48;
    ro.height = 32;
    ro.no_sky = 1;
    ro.camera_set = 1;
    ro.camera.up[1] = 1;
    ro.camera.yfov_deg = 0.2;
    for (int k = 0; k < 2; ++k) {
        cls_camera *cam = &ro.camera;
        cls_image *img1, *img2;
        cls_render_stats r1, r2;
        /* the lone cloud, 500 units to its +x (k = 0) or -x (k = 1) */
        for (int c = 0; c < 3; ++c)
            cam->eye[c] = cam->target[c] = c0[c];
        cam->eye[0] += k == 0 ? gap / 2 : -gap / 2;
        cam->eye[2] += 0.1; /* not quite along the axis */
        tu_assert_ok(cls_render(tu_context(), one, &ro, &img1, &r1));
        /* the pair: the same view of copy k */
        cam->eye[0] += k * gap;
        cam->target[0] += k * gap;
        tu_assert_ok(cls_render(tu_context(), two, &ro, &img2, &r2));
        double a1, l1, a2, l2;
        view_stats(img1, &a1, &l1);
        view_stats(img2, &a2, &l2);
        print_message("  view of copy %d: alpha %.4f / %.4f, luminance %.5f / %.5f (one / two); "
                      "bricks %zu / %zu of %.0f / %.0f; %.2f / %.2f samples a pixel; "
                      "%zu / %zu device bytes\n",
                      k, a1, a2, l1, l2, r1.bricks_occupied, r2.bricks_occupied, r1.bricks_total,
                      r2.bricks_total, r1.steps_per_pixel, r2.steps_per_pixel, r1.device_bytes,
                      r2.device_bytes);
        /* each copy is in view and looks like the lone cloud */
        assert_true(a1 > 0.15 && l1 > 0.0);
        assert_true(fabs(a2 - a1) <= 0.01 * a1 && fabs(l2 - l1) <= 0.02 * l1);
        assert_true(r2.bricks_total > 100 * r1.bricks_total);
        assert_true(r2.bricks_occupied <= 2.5 * r1.bricks_occupied);
        assert_true(r2.device_bytes <= 2.5 * r1.device_bytes);
        assert_true(r2.steps_per_pixel <= 2.5 * r1.steps_per_pixel);
        assert_true(r2.rays_marched > 0 && r2.rays_marched <= (size_t)ro.width * ro.height);
        cls_image_destroy(img1);
        cls_image_destroy(img2);
    }
    free(xyz);
    cls_points_destroy(one);
    cls_points_destroy(two);
}

/* Henyey-Greenstein as a formula (hg:G) and through the cone-averaged table
 * (hg-table:G): solve and render the default cloud both ways. An `orders`
 * solve reads the table for both (solve.c plan_medium: its exact cone
 * averages and their first moments), so the points' light must come out bit
 * for bit the same; the march reads the formula for hg:G, whose image differs
 * by the table's interpolation and the formula's cone average at the sun's
 * disc. */
static void hg_paths(double g, int passes, double *co_tot_rel, double *co_mean_rel,
                     double *px_max_rel, double *px_sum_rel)
{
    char spec[2][64];
    snprintf(spec[0], sizeof spec[0], "hg:%g", g);
    snprintf(spec[1], sizeof spec[1], "hg-table:%g", g);
    cls_points *pts[2];
    cls_image *img[2];
    for (int k = 0; k < 2; ++k) {
        pts[k] = default_cloud(1.0 / 20);
        cls_solve_options so = {0};
        so.passes = passes;
        tu_assert_ok(cls_phase_parse(spec[k], &so.phase));
        assert_int_equal(so.phase.tabulate, k);
        tu_assert_ok(cls_solve(tu_context(), pts[k], &so, NULL));
        img[k] = render_front(pts[k], 64, 48);
    }
    cls_points_view v[2];
    cls_points_get_view(pts[0], &v[0]);
    cls_points_get_view(pts[1], &v[1]);
    assert_int_equal(v[0].n, v[1].n);
    double ta = 0, tb = 0, mean = 0;
    size_t cnt = 0;
    for (size_t i = 0; i < 3 * v[0].n; ++i) {
        double a = v[0].co[i], b = v[1].co[i];
        ta += a;
        tb += b;
        if (b > 0) {
            mean += fabs(a - b) / b;
            ++cnt;
        }
    }
    assert_true(cnt > 0 && tb > 0);
    *co_tot_rel = fabs(ta - tb) / tb;
    *co_mean_rel = mean / cnt;
    const float *pa = cls_image_pixels_const(img[0]), *pb = cls_image_pixels_const(img[1]);
    double peak = 0, mx = 0, sa = 0, sb = 0;
    for (size_t i = 0; i < (size_t)64 * 48; ++i)
        for (int c = 0; c < 3; ++c)
            peak = fmax(peak, pb[i * CLS_CHANNELS + c]);
    assert_true(peak > 0);
    for (size_t i = 0; i < (size_t)64 * 48; ++i)
        for (int c = 0; c < 3; ++c) {
            double a = pa[i * CLS_CHANNELS + c], b = pb[i * CLS_CHANNELS + c];
            mx = fmax(mx, fabs(a - b) / peak);
            sa += a;
            sb += b;
        }
    *px_max_rel = mx;
    *px_sum_rel = fabs(sa - sb) / sb;
    for (int k = 0; k < 2; ++k) {
        cls_image_destroy(img[k]);
        cls_points_destroy(pts[k]);
    }
}

static void test_hg_formula_matches_hg_table(void **state)
{
    (void)state;
    /* Measured: the image 0.84 % (g 0.5) and 0.43 % (g 0.85) of its peak at
     * the worst pixel, 0.23 % and 0.38 % in sum: bounds 2 % and 1 %. */
    const double gs[2] = {0.5, 0.85};
    for (int k = 0; k < 2; ++k) {
        double tot, mean, pxmax, pxsum;
        hg_paths(gs[k], 3, &tot, &mean, &pxmax, &pxsum);
        print_message("hg %.2f: Co total %.3e, Co mean %.3e; image max %.3e of peak, sum %.3e\n",
                      gs[k], tot, mean, pxmax, pxsum);
        assert_true(tot == 0.0 && mean == 0.0);
        assert_true(pxmax < 0.02 && pxsum < 0.01);
    }
    /* an HG g the formula cannot take is refused, through the API too */
    cls_points *pts = default_cloud(1.0 / 12);
    cls_solve_options so = {0};
    so.phase.kind = CLS_PHASE_HG;
    so.phase.g = 1.5;
    assert_int_equal(cls_solve(tu_context(), pts, &so, NULL), CLS_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(cls_last_error(), "hg needs an anisotropy g"));
    cls_points_destroy(pts);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_inside_mesh_with_holes_fills),
        cmocka_unit_test(test_winding_tree_matches_exact),
        cmocka_unit_test(test_empty_or_degenerate_mesh_is_a_clear_error),
        cmocka_unit_test(test_lit_side_much_brighter_than_unlit),
        cmocka_unit_test(test_silver_lining_thin_backlit_part_brighter),
        cmocka_unit_test(test_more_passes_spread_light_into_interior),
        cmocka_unit_test(test_ratio_lower_on_lit_side_than_in_band),
        cmocka_unit_test(test_glory_red_ring_outside_blue),
        cmocka_unit_test(test_two_runs_bitwise_identical),
        cmocka_unit_test(test_render_values_finite_and_bounded),
        cmocka_unit_test(test_two_far_apart_clouds_cost_twice_one),
        cmocka_unit_test(test_hg_formula_matches_hg_table),
        cmocka_unit_test(test_blender_scene_exposed_and_framed),
    };
    return cmocka_run_group_tests(tests, NULL, tu_teardown);
}
