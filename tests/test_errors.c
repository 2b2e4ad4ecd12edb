/* Bad parameters and OpenCL failures: each is a named status with a message
 * naming the option, the size or the OpenCL code; nothing crashes. */
#include "testutil.h"
#include "core/cl.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* A library message names the option-struct field it is about, first, and
 * never a CLI flag (the CLI puts the flag the user typed in its place). */
#define expect_field(call, status, field)                                                   \
    do {                                                                                    \
        tu_expect_status(call, status, field);                                              \
        if (strncmp(cls_last_error(), field, strlen(field)))                                \
            fail_msg("%s: \"%s\" does not start with the field %s", #call, cls_last_error(), \
                     field);                                                                \
    } while (0)

static cls_points *small_cloud(void)
{
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    cls_points_options po = {0};
    po.spacing_rel = 1.0 / 12;
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_scene_destroy(sc);
    return pts;
}

static void test_bad_solve_parameters_name_the_option(void **state)
{
    (void)state;
    cls_points *pts = small_cloud();
    cls_context *ctx = tu_context();
    cls_solve_options o = {0};
    o.sigma_e = -1;
    expect_field(cls_solve(ctx, pts, &o, NULL), CLS_ERROR_INVALID_ARGUMENT, "sigma_e");
    o.sigma_e = NAN;
    expect_field(cls_solve(ctx, pts, &o, NULL), CLS_ERROR_INVALID_ARGUMENT, "sigma_e");
    o.sigma_e = INFINITY;
    expect_field(cls_solve(ctx, pts, &o, NULL), CLS_ERROR_INVALID_ARGUMENT, "sigma_e");
    memset(&o, 0, sizeof o);
    o.eps = 1.5;
    expect_field(cls_solve(ctx, pts, &o, NULL), CLS_ERROR_INVALID_ARGUMENT, "eps");
    o.eps = -0.1;
    expect_field(cls_solve(ctx, pts, &o, NULL), CLS_ERROR_INVALID_ARGUMENT, "eps");
    memset(&o, 0, sizeof o);
    o.passes = -5;
    expect_field(cls_solve(ctx, pts, &o, NULL), CLS_ERROR_INVALID_ARGUMENT, "passes");
    memset(&o, 0, sizeof o);
    o.sun_dir[0] = NAN;
    expect_field(cls_solve(ctx, pts, &o, NULL), CLS_ERROR_INVALID_ARGUMENT, "sun_dir");
    memset(&o, 0, sizeof o);
    o.sun_dir[0] = 1e-300; /* not zero (so not the default) but no direction */
    expect_field(cls_solve(ctx, pts, &o, NULL), CLS_ERROR_INVALID_ARGUMENT, "sun_dir");
    memset(&o, 0, sizeof o);
    o.phase.kind = CLS_PHASE_TABLE;
    o.phase.path = "no-such-table.csv";
    tu_expect_status(cls_solve(ctx, pts, &o, NULL), CLS_ERROR_IO, "no-such-table.csv");
    /* nothing was solved by the failures */
    cls_points_view v;
    cls_points_get_view(pts, &v);
    assert_int_equal(v.solved, 0);
    cls_image *img = NULL;
    tu_expect_status(cls_render(ctx, pts, NULL, &img, NULL), CLS_ERROR_INVALID_ARGUMENT, "not been solved");
    assert_null(img);
    cls_points_destroy(pts);
}

static void test_bad_render_parameters_name_the_option(void **state)
{
    (void)state;
    cls_points *pts = small_cloud();
    cls_context *ctx = tu_context();
    cls_solve_options so = {0};
    so.passes = 1;
    tu_assert_ok(cls_solve(ctx, pts, &so, NULL));
    cls_image *img = NULL;
    cls_render_options o = {0};
    o.width = -1;
    expect_field(cls_render(ctx, pts, &o, &img, NULL), CLS_ERROR_INVALID_ARGUMENT,
                 "width x height");
    o.width = 100000;
    o.height = 100000;
    expect_field(cls_render(ctx, pts, &o, &img, NULL), CLS_ERROR_INVALID_ARGUMENT,
                 "width x height");
    memset(&o, 0, sizeof o);
    o.camera_set = 1; /* eye == target */
    o.camera.yfov_deg = 40;
    expect_field(cls_render(ctx, pts, &o, &img, NULL), CLS_ERROR_INVALID_ARGUMENT, "camera");
    o.camera.eye[2] = 5;
    o.camera.yfov_deg = 200;
    expect_field(cls_render(ctx, pts, &o, &img, NULL), CLS_ERROR_INVALID_ARGUMENT, "camera");
    memset(&o, 0, sizeof o);
    o.sun_set = 1;
    o.sun.color[0] = -1;
    expect_field(cls_render(ctx, pts, &o, &img, NULL), CLS_ERROR_INVALID_ARGUMENT, "sun.color");
    memset(&o, 0, sizeof o);
    o.step = -1;
    expect_field(cls_render(ctx, pts, &o, &img, NULL), CLS_ERROR_INVALID_ARGUMENT, "step");
    assert_null(img);
    cls_points_destroy(pts);
}

static void test_bad_point_parameters_name_the_option(void **state)
{
    (void)state;
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    cls_points *pts = NULL;
    cls_points_options o = {0};
    o.spacing = -0.1;
    expect_field(cls_points_create(sc, &o, &pts), CLS_ERROR_INVALID_ARGUMENT, "spacing");
    o.spacing = NAN;
    expect_field(cls_points_create(sc, &o, &pts), CLS_ERROR_INVALID_ARGUMENT, "spacing");
    o.spacing = 50; /* larger than the cloud */
    tu_expect_status(cls_points_create(sc, &o, &pts), CLS_ERROR_INVALID_ARGUMENT, "larger than the cloud");
    o.spacing = 1e-5; /* ~10^15 lattice nodes */
    expect_field(cls_points_create(sc, &o, &pts), CLS_ERROR_INVALID_ARGUMENT, "spacing");
    memset(&o, 0, sizeof o);
    o.density = 2;
    expect_field(cls_points_create(sc, &o, &pts), CLS_ERROR_INVALID_ARGUMENT, "density");
    memset(&o, 0, sizeof o);
    o.noise = 3;
    expect_field(cls_points_create(sc, &o, &pts), CLS_ERROR_INVALID_ARGUMENT, "noise");
    memset(&o, 0, sizeof o);
    o.noise_scale = -1;
    expect_field(cls_points_create(sc, &o, &pts), CLS_ERROR_INVALID_ARGUMENT, "noise_scale");
    memset(&o, 0, sizeof o);
    o.edge_rel = -0.1;
    expect_field(cls_points_create(sc, &o, &pts), CLS_ERROR_INVALID_ARGUMENT, "edge_rel");
    memset(&o, 0, sizeof o);
    o.quality = 5000;
    expect_field(cls_points_create(sc, &o, &pts), CLS_ERROR_INVALID_ARGUMENT, "quality");
    memset(&o, 0, sizeof o);
    o.pair_budget = 10;
    expect_field(cls_points_create(sc, &o, &pts), CLS_ERROR_INVALID_ARGUMENT, "pair_budget");
    memset(&o, 0, sizeof o);
    o.sigma_e_rel = -2;
    expect_field(cls_points_create(sc, &o, &pts), CLS_ERROR_INVALID_ARGUMENT, "sigma_e_rel");
    assert_null(pts);
    cls_phase ph;
    tu_expect_status(cls_phase_parse("mie:10", &ph), CLS_ERROR_INVALID_ARGUMENT, "unknown phase");
    expect_field(cls_phase_parse("mie:10", &ph), CLS_ERROR_INVALID_ARGUMENT, "phase");
    tu_expect_status(cls_phase_parse("hg:1.5", &ph), CLS_ERROR_INVALID_ARGUMENT, "hg");
    tu_expect_status(cls_phase_parse("draine:100", &ph), CLS_ERROR_INVALID_ARGUMENT, "5 to 50 um");
    /* sizes the float kernels cannot hold are refused, not rendered as NaN */
    cls_scene *tiny;
    tu_assert_ok(cls_scene_create(&tiny));
    const float tet[] = {0, 0, 0, 1e-20f, 0, 0, 0, 1e-20f, 0, 0, 0, 1e-20f};
    const uint32_t tix[] = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3};
    tu_assert_ok(cls_scene_add_triangles(tiny, "tiny", tet, 4, tix, 12));
    tu_expect_status(cls_points_create(tiny, NULL, &pts), CLS_ERROR_UNSUPPORTED, "units across");
    cls_scene_destroy(tiny);
    double bad[3] = {0, NAN, 0};
    tu_expect_status(cls_points_from_arrays(1, bad, NULL, 0.1, &pts), CLS_ERROR_INVALID_ARGUMENT, "not finite");
    cls_scene_destroy(sc);
}

static void test_image_write_to_unwritable_path_names_it(void **state)
{
    (void)state;
    cls_image *img;
    tu_assert_ok(cls_image_create(4, 4, &img));
    tu_expect_status(cls_image_write(img, "/nonexistent-dir/out.exr", NULL), CLS_ERROR_IO,
                  "/nonexistent-dir/out.exr");
    tu_expect_status(cls_image_write(img, "out.tiff", NULL), CLS_ERROR_INVALID_ARGUMENT, "out.tiff");
    cls_image_write_options wo = {0};
    wo.exposure = -1;
    expect_field(cls_image_write(img, "out.png", &wo), CLS_ERROR_INVALID_ARGUMENT, "exposure");
    cls_image_destroy(img);
}

/* Asking for more device memory than the device has is a status with the
 * size asked for, not a crash (on PoCL the device memory is host memory). */
static void test_device_out_of_memory_is_a_status_with_the_size(void **state)
{
    (void)state;
    cls_context *ctx = tu_context();
    cls__buf b = {0};
    size_t huge = (size_t)ctx->global_mem + ((size_t)1 << 30);
    char want[64];
    snprintf(want, sizeof want, "%zu bytes", huge);
    tu_expect_status(cls__buf_create(ctx, &b, huge, NULL, "test buffer"), CLS_ERROR_DEVICE_OUT_OF_MEMORY,
                  want);
    assert_null(b.mem);
    /* and the context still works afterwards */
    cls_points *pts = small_cloud();
    cls_solve_options so = {0};
    so.passes = 1;
    tu_assert_ok(cls_solve(ctx, pts, &so, NULL));
    cls_points_destroy(pts);
}

static void test_no_matching_device_or_platform(void **state)
{
    (void)state;
    cls_context *ctx = NULL;
    cls_context_options o = {0};
    o.device = "no-such-device-anywhere";
    tu_expect_status(cls_context_create(&o, &ctx), CLS_ERROR_NO_DEVICE, "no-such-device-anywhere");
    assert_null(ctx);
    o.device = "accelerator"; /* PoCL offers a CPU device only */
    tu_expect_status(cls_context_create(&o, &ctx), CLS_ERROR_NO_DEVICE, "accelerator");
    o.device = "99";
    tu_expect_status(cls_context_create(&o, &ctx), CLS_ERROR_NO_DEVICE, "devices: [0]");
    o.device = NULL;
    o.platform = "no-such-platform";
    tu_expect_status(cls_context_create(&o, &ctx), CLS_ERROR_NO_PLATFORM, "no-such-platform");
    assert_null(ctx);
}

/* A kernel build failure keeps the context, the raw code and the build log. */
static void test_kernel_build_failure_keeps_log_and_code(void **state)
{
    (void)state;
    cls_context *ctx = NULL;
    cls_context_options o = {0};
    o.build_options = "-Dfloat4=int"; /* breaks every kernel */
    tu_expect_status(cls_context_create(&o, &ctx), CLS_ERROR_BUILD_PROGRAM, "CL_BUILD_PROGRAM_FAILURE");
    assert_non_null(ctx);
    assert_int_equal(cls_context_cl_error(ctx), -11);
    assert_string_equal(cls_cl_error_name(cls_context_cl_error(ctx)), "CL_BUILD_PROGRAM_FAILURE");
    assert_non_null(strstr(cls_context_build_log(ctx), "error"));
    /* a context whose kernels did not build refuses work instead of crashing */
    cls_points *pts = small_cloud();
    tu_expect_status(cls_solve(ctx, pts, NULL, NULL), CLS_ERROR_BUILD_PROGRAM, "did not build");
    cls_points_destroy(pts);
    cls_context_destroy(ctx);
}

/* The CLI: no OpenCL platform at all (an empty ICD vendors folder), and a
 * build failure prints the log. */
static void test_cli_reports_opencl_failures(void **state)
{
    (void)state;
    char dir[4096], cmd[8192], out[4096];
    snprintf(dir, sizeof dir, "%s", tu_tmp("empty-icd"));
    mkdir(dir, 0755);
    snprintf(out, sizeof out, "%s", tu_tmp("x.png"));
    remove(out);
    const char *log = tu_tmp("icd.log");
    snprintf(cmd, sizeof cmd, "OCL_ICD_VENDORS='%s' '%s' render -o '%s' --quiet", dir, CLS_CLI_PATH, out);
    assert_int_equal(tu_run(cmd, log), 1);
    FILE *f = fopen(log, "r");
    char line[1024] = "";
    assert_non_null(f);
    assert_non_null(fgets(line, sizeof line, f));
    fclose(f);
    if (!strstr(line, "no OpenCL platform"))
        fail_msg("empty OCL_ICD_VENDORS: stderr \"%s\"", line);
    assert_false(tu_file_exists(out));

    snprintf(cmd, sizeof cmd, "'%s' render -o '%s' --quiet --build-options -Dfloat4=int", CLS_CLI_PATH,
             out);
    log = tu_tmp("build.log");
    assert_int_equal(tu_run(cmd, log), 1);
    f = fopen(log, "r");
    assert_non_null(f);
    int saw_log = 0, saw_error = 0;
    while (fgets(line, sizeof line, f)) {
        saw_log |= strstr(line, "kernel build log") != NULL;
        saw_error |= strstr(line, "CL_BUILD_PROGRAM_FAILURE") != NULL;
    }
    fclose(f);
    assert_true(saw_log && saw_error);
    assert_false(tu_file_exists(out));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bad_solve_parameters_name_the_option),
        cmocka_unit_test(test_bad_render_parameters_name_the_option),
        cmocka_unit_test(test_bad_point_parameters_name_the_option),
        cmocka_unit_test(test_image_write_to_unwritable_path_names_it),
        cmocka_unit_test(test_device_out_of_memory_is_a_status_with_the_size),
        cmocka_unit_test(test_no_matching_device_or_platform),
        cmocka_unit_test(test_kernel_build_failure_keeps_log_and_code),
        cmocka_unit_test(test_cli_reports_opencl_failures),
    };
    return cmocka_run_group_tests(tests, NULL, tu_teardown);
}
