/* The view of a render: the camera's up vector, and --view, which takes the
 * camera and the sun of a glTF scene (saved points rendered from the scene's
 * camera), through the library and the command line. */
#include "testutil.h"
#include "image_read.h"
#include "io/io.h"
#include "model/model.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define BLENDER CLS_SOURCE_DIR "/tests/data/blender_sun.glb"
#define COARSE "--spacing 0.1 --passes 3"

static int run(const char *args, const char *log)
{
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "'%s' %s", CLS_CLI_PATH, args);
    return tu_run(cmd, log);
}

/* The pixels of an EXR (malloc'd, CLS_CHANNELS a pixel in the file's order). */
static float *read_exr(const char *path, int *w, int *h)
{
    int nch;
    char names[32][32];
    float *px = NULL;
    tu_assert_ok(cls__image_read_oiio_for_test(path, w, h, &nch, names, 32, &px));
    assert_int_equal(nch, CLS_CHANNELS);
    return px;
}

/* The default cloud (not symmetric) seen along -z with the image's up along +x:
 * the picture turns a quarter: pixel (row r, column k) shows what the upright
 * image shows at (row k, column W-1-r). */
static void test_camera_up_turns_the_image(void **state)
{
    (void)state;
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    cls_points_options po = {0};
    po.spacing_rel = 1.0 / 20;
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_solve_options so = {0};
    so.passes = 2;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, NULL));
    enum { N = 48 };
    cls_render_options ro = {0};
    ro.width = ro.height = N;
    ro.camera_set = 1;
    const cls_camera cam = {{-0.03, 0.76, 6}, {-0.03, 0.76, 0}, {0, 0, 0}, 30};
    ro.camera = cam;
    cls_image *upright, *turned;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &upright, NULL));
    ro.camera.up[0] = 1;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &turned, NULL));
    const float *a = cls_image_pixels_const(upright), *b = cls_image_pixels_const(turned);
    double diff = 0, sum = 0, asym = 0;
    for (int r = 0; r < N; ++r)
        for (int k = 0; k < N; ++k) {
            float t = b[((size_t)r * N + k) * CLS_CHANNELS + CLS_CH_A];
            float u = a[((size_t)k * N + (N - 1 - r)) * CLS_CHANNELS + CLS_CH_A];
            float same = a[((size_t)r * N + k) * CLS_CHANNELS + CLS_CH_A];
            diff += fabs(t - u);
            asym += fabs(t - same);
            sum += u;
        }
    assert_true(sum > 100);
    /* the turned image is the upright one turned, and not the upright one */
    if (!(diff < 0.01 * sum && asym > 0.1 * sum))
        fail_msg("turned vs upright turned: %.4g, vs upright: %.4g (alpha sum %.4g)", diff, asym, sum);
    /* an up along the view direction turns to +X, as the default does */
    ro.camera.up[0] = 0;
    ro.camera.up[2] = -2;
    cls_image *along;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &along, NULL));
    assert_memory_equal(cls_image_pixels_const(along), b, sizeof(float) * N * N * CLS_CHANNELS);
    cls_image_destroy(along);
    ro.camera.up[2] = NAN;
    tu_expect_status(cls_render_check_options(pts, &ro), CLS_ERROR_INVALID_ARGUMENT, "camera.up");
    cls_image_destroy(upright);
    cls_image_destroy(turned);
    cls_points_destroy(pts);
    cls_scene_destroy(sc);
}

/* view_only: a file with a camera and a light but no mesh loads as a view (and
 * is refused as a cloud); a file with neither is refused as a view. */
static void test_view_only_load(void **state)
{
    (void)state;
    const char *cam_light =
        "{\"asset\":{\"version\":\"2.0\"},\"extensionsUsed\":[\"KHR_lights_punctual\"],"
        "\"extensions\":{\"KHR_lights_punctual\":{\"lights\":[{\"type\":\"directional\",\"intensity\":2732}]}},"
        "\"cameras\":[{\"type\":\"perspective\",\"perspective\":{\"yfov\":0.7,\"znear\":0.1}}],"
        "\"scenes\":[{\"nodes\":[0,1]}],\"nodes\":[{\"camera\":0,\"translation\":[0,1,9]},"
        "{\"extensions\":{\"KHR_lights_punctual\":{\"light\":0}}}]}";
    char path[4096];
    snprintf(path, sizeof path, "%s", tu_tmp("view.gltf"));
    assert_int_equal(tu_write_file(path, cam_light, strlen(cam_light)), 0);
    cls_scene *s;
    tu_assert_ok(cls_scene_create(&s));
    cls_gltf_options g = {0};
    tu_expect_status(cls_scene_load_gltf(s, path, &g), CLS_ERROR_EMPTY_SCENE, "no triangle geometry");
    g.view_only = 1;
    tu_assert_ok(cls_scene_load_gltf(s, path, &g));
    cls_camera c;
    cls_sun sun;
    assert_int_equal(cls_scene_camera(s, &c), 1);
    assert_int_equal(cls_scene_sun(s, &sun), 1);
    tu_assert_near(c.eye[2], 9, 1e-12, 0, "eye.z", 2);
    tu_assert_near(sun.intensity, 0.5, 1e-12, 0, "sun.intensity (2732 lux)", 0);
    assert_int_equal(cls_scene_triangle_count(s), 0);
    cls_scene_destroy(s);
    const char *nothing = "{\"asset\":{\"version\":\"2.0\"},\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{}]}";
    snprintf(path, sizeof path, "%s", tu_tmp("noview.gltf"));
    assert_int_equal(tu_write_file(path, nothing, strlen(nothing)), 0);
    tu_assert_ok(cls_scene_create(&s));
    tu_expect_status(cls_scene_load_gltf(s, path, &g), CLS_ERROR_EMPTY_SCENE, "nothing to view from");
    cls_scene_destroy(s);
}

/* render --points p.ply --view SCENE gives the image that rendering SCENE
 * directly gives: the same camera and the same sun, colour and intensity. */
static void test_cli_view_renders_points_from_the_scene_camera(void **state)
{
    (void)state;
    char ply[4096], direct[4096], viewed[4096], plain[4096], args[16384];
    snprintf(ply, sizeof ply, "%s", tu_tmp("blender.ply"));
    snprintf(direct, sizeof direct, "%s", tu_tmp("direct.exr"));
    snprintf(viewed, sizeof viewed, "%s", tu_tmp("viewed.exr"));
    snprintf(plain, sizeof plain, "%s", tu_tmp("plain.exr"));
    snprintf(args, sizeof args, "solve '%s' -o '%s' " COARSE " --quiet", BLENDER, ply);
    assert_int_equal(run(args, NULL), 0);
    snprintf(args, sizeof args, "render '%s' -o '%s' --res 80x60 " COARSE " --quiet", BLENDER, direct);
    assert_int_equal(run(args, NULL), 0);
    snprintf(args, sizeof args, "render --points '%s' --view '%s' -o '%s' --res 80x60 --quiet", ply,
             BLENDER, viewed);
    assert_int_equal(run(args, NULL), 0);
    snprintf(args, sizeof args, "render --points '%s' -o '%s' --res 80x60 --quiet", ply, plain);
    assert_int_equal(run(args, NULL), 0);
    int w, h, w2, h2, w3, h3;
    float *a = read_exr(direct, &w, &h), *b = read_exr(viewed, &w2, &h2), *c = read_exr(plain, &w3, &h3);
    assert_int_equal(w * h, w2 * h2);
    assert_int_equal(w * h, w3 * h3);
    size_t n = (size_t)w * h * CLS_CHANNELS, differ_view = 0, differ_plain = 0;
    for (size_t i = 0; i < n; ++i) {
        differ_view += a[i] != b[i];
        differ_plain += a[i] != c[i];
    }
    if (differ_view)
        fail_msg("%zu of %zu values differ between the scene's render and --view's", differ_view, n);
    /* without --view the default camera and the white sun: another image */
    assert_true(differ_plain > n / 10);
    /* a view whose sun travels along -Z, not where the points were solved for: told */
    const char *other = "{\"asset\":{\"version\":\"2.0\"},\"extensionsUsed\":[\"KHR_lights_punctual\"],"
                        "\"extensions\":{\"KHR_lights_punctual\":{\"lights\":[{\"type\":\"directional\","
                        "\"intensity\":5464}]}},\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"extensions\":"
                        "{\"KHR_lights_punctual\":{\"light\":0}}}]}";
    char other_path[4096], log[4096];
    snprintf(other_path, sizeof other_path, "%s", tu_tmp("other-sun.gltf"));
    snprintf(log, sizeof log, "%s", tu_tmp("other-sun.log"));
    assert_int_equal(tu_write_file(other_path, other, strlen(other)), 0);
    snprintf(args, sizeof args, "render --points '%s' --view '%s' -o '%s' --res 40x30 --quiet", ply,
             other_path, plain);
    assert_int_equal(run(args, log), 0);
    char *msg = tu_slurp(log, NULL);
    if (!msg || !strstr(msg, "degrees away from the one") || !strstr(msg, "solve again for this sun"))
        fail_msg("no warning of the view's other sun: %s", msg ? msg : "");
    free(msg);
    free(a);
    free(b);
    free(c);
}

/* The command line's --camera EYE:TARGET:FOV:UP: malformed ups, and a typed up
 * along the view, refused before any work (exit 2). */
static void test_cli_camera_up(void **state)
{
    (void)state;
    char out[4096], args[8192], log[4096];
    snprintf(out, sizeof out, "%s", tu_tmp("up.png"));
    snprintf(log, sizeof log, "%s", tu_tmp("up.log"));
    static const struct {
        const char *cam, *needle;
        int rc;
    } cases[] = {
        {"0,0,5:0,0,0:40:0,0,0", "has no direction", 2},
        {"0,0,5:0,0,0:40:1,0", "--camera up", 2},
        {"0,0,5:0,0,0:40:0,1,0:1", "EYE:TARGET:FOV:UP", 2},
        {"0,0,5:0,0,0:40:0,0,3", "--camera up: 0,0,3 lies along the view direction", 2},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; ++i) {
        remove(out);
        snprintf(args, sizeof args, "render -o '%s' --res 32x24 --spacing 0.1r --passes 1 --camera %s",
                 out, cases[i].cam);
        int rc = run(args, log);
        char *msg = tu_slurp(log, NULL);
        if (rc != cases[i].rc || !msg || !strstr(msg, cases[i].needle))
            fail_msg("--camera %s: exit %d, expected %d with \"%s\"; got: %s", cases[i].cam, rc,
                     cases[i].rc, cases[i].needle, msg ? msg : "");
        free(msg);
        assert_false(tu_file_exists(out));
    }
    /* looking straight down without an up: the default turns to +X */
    snprintf(args, sizeof args, "render -o '%s' --res 32x24 --spacing 0.1r --passes 1 --quiet "
             "--camera 0,6,0:0,0,0:40", out);
    assert_int_equal(run(args, NULL), 0);
    assert_true(tu_file_exists(out));
}

/* The render's second lobe (cls_points co1 .. r2; the resample's D and E,
 * the march's later-orders closure): points given two lobes with the same
 * direction and R render as one lobe, bit for bit when the second holds no
 * light, and within float rounding when the light is split between them (HG
 * 0.85 through its formula, where both lobes' closures are HG(g R)); a
 * second lobe with its own direction changes the image. */
static void test_second_lobe_adds_linearly(void **state)
{
    (void)state;
    cls_points *pts = tu_tool_cloud(1.0 / 20.0);
    cls_solve_options so = {0};
    so.phase.kind = CLS_PHASE_HG;
    so.phase.g = 0.85;
    so.lobes = 1;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, NULL));
    cls_render_options ro = {0};
    ro.width = 48;
    ro.height = 36;
    ro.phase = so.phase;
    cls_image *one, *split, *empty, *turned;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &one, NULL));
    const size_t n = pts->n;
    tu_assert_ok(cls__points_set_lobes(pts, 1));
    for (size_t i = 0; i < n; ++i) {
        for (int c = 0; c < 3; ++c) {
            pts->co1[3 * i + c] = pts->co[3 * i + c];
            pts->co2[3 * i + c] = 0.0f;
            pts->l1[3 * i + c] = pts->l2[3 * i + c] = pts->l[3 * i + c];
        }
        pts->r1[i] = pts->r2[i] = pts->r[i];
    }
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &empty, NULL));
    for (size_t i = 0; i < 3 * n; ++i) {
        pts->co2[i] = 0.375f * pts->co[i];
        pts->co1[i] = pts->co[i] - pts->co2[i];
    }
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &split, NULL));
    for (size_t i = 0; i < n; ++i) /* the later orders' light sent the other way */
        for (int c = 0; c < 3; ++c)
            pts->l2[3 * i + c] = -pts->l[3 * i + c];
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &turned, NULL));
    const float *a = cls_image_pixels_const(one), *e = cls_image_pixels_const(empty),
                *b = cls_image_pixels_const(split), *t = cls_image_pixels_const(turned);
    const size_t nv = (size_t)ro.width * ro.height * CLS_CHANNELS;
    assert_memory_equal(a, e, nv * sizeof(float));
    double worst = 0, moved = 0, sum = 0;
    for (size_t i = 0; i < nv; ++i) {
        worst = fmax(worst, fabs((double)b[i] - a[i]) / fmax(fabs((double)a[i]), 1e-3));
        moved += fabs((double)t[i] - a[i]);
        sum += fabs((double)a[i]);
    }
    print_message("split between two lobes: largest relative difference %.2e; the second lobe "
                  "turned round: the image moves by %.3f of its sum\n",
                  worst, moved / sum);
    assert_true(worst < 1e-4);
    assert_true(moved > 0.01 * sum);
    cls_image_destroy(one);
    cls_image_destroy(empty);
    cls_image_destroy(split);
    cls_image_destroy(turned);
    cls_points_destroy(pts);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_camera_up_turns_the_image),
        cmocka_unit_test(test_view_only_load),
        cmocka_unit_test(test_cli_view_renders_points_from_the_scene_camera),
        cmocka_unit_test(test_cli_camera_up),
        cmocka_unit_test(test_second_lobe_adds_linearly),
    };
    return cmocka_run_group_tests(tests, NULL, tu_teardown);
}
