/* The command-line tool as an artist runs it: default render, a glTF render,
 * a render from saved points, and clear failures that leave no output. */
#include "testutil.h"
#include "io/io.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>


/* Small and quick: the defaults' look at a fraction of the cost. */
#define FAST "--res 64x48 --spacing 0.06r --passes 2 --quiet"

static int channel(char names[][32], int nch, const char *name)
{
    for (int c = 0; c < nch; ++c)
        if (!strcmp(names[c], name))
            return c;
    fail_msg("channel %s missing", name);
    return -1;
}

static int run(const char *args, const char *log)
{
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "'%s' %s", CLS_CLI_PATH, args);
    return tu_run(cmd, log);
}

static void test_cli_renders_default_cloud_png_and_exr(void **state)
{
    (void)state;
    char args[4096];
    const char *png = tu_tmp("default.png");
    remove(png);
    snprintf(args, sizeof args, "render -o '%s' " FAST, png);
    assert_int_equal(run(args, tu_tmp("default.log")), 0);
    assert_true(tu_file_exists(png));

    char exr[4096];
    snprintf(exr, sizeof exr, "%s", tu_tmp("default.exr"));
    snprintf(args, sizeof args, "render -o '%s' --stats '%s' " FAST, exr, tu_tmp("stats.json"));
    assert_int_equal(run(args, NULL), 0);
    int w, h, nch;
    char names[32][32];
    float *px = NULL;
    tu_assert_ok(cls__image_read_oiio_for_test(exr, &w, &h, &nch, names, 32, &px));
    assert_int_equal(w, 64);
    assert_int_equal(h, 48);
    assert_int_equal(nch, CLS_CHANNELS);
    /* every layer a compositor looks for, by name (EXR stores them sorted) */
    static const char *want[] = {"R", "G", "B", "A", "direct.R", "mie.G", "iso.B", "ambient.R"};
    int alpha = -1;
    for (size_t k = 0; k < sizeof want / sizeof want[0]; ++k) {
        int found = -1;
        for (int c = 0; c < nch; ++c)
            if (!strcmp(names[c], want[k]))
                found = c;
        if (found < 0)
            fail_msg("channel %s missing from %s", want[k], exr);
        if (!strcmp(want[k], "A"))
            alpha = found;
    }
    /* the cloud is in the picture: some pixels are opaque */
    int opaque = 0;
    for (int i = 0; i < w * h; ++i)
        opaque += px[(size_t)i * nch + alpha] > 0.9f;
    assert_true(opaque > 100);
    free(px);
    char *stats = tu_slurp(tu_tmp("stats.json"), NULL);
    assert_non_null(stats);
    assert_non_null(strstr(stats, "\"interactions_per_pass\""));
    assert_non_null(strstr(stats, "\"seconds_march\""));
    /* the sparse render grid and the march's counts (issue 6) */
    double bricks = -1, bricks_total = -1, rays = -1, steps = -1;
    const char *q;
    if ((q = strstr(stats, "\"bricks_occupied\": ")))
        sscanf(q + strlen("\"bricks_occupied\": "), "%lf", &bricks);
    if ((q = strstr(stats, "\"bricks_total\": ")))
        sscanf(q + strlen("\"bricks_total\": "), "%lf", &bricks_total);
    if ((q = strstr(stats, "\"rays_marched\": ")))
        sscanf(q + strlen("\"rays_marched\": "), "%lf", &rays);
    if ((q = strstr(stats, "\"steps_per_pixel\": ")))
        sscanf(q + strlen("\"steps_per_pixel\": "), "%lf", &steps);
    print_message("  stats: %.0f of %.0f bricks, %.0f rays met the cloud, %.2f samples a pixel\n",
                  bricks, bricks_total, rays, steps);
    assert_true(bricks >= 1 && bricks <= bricks_total);
    assert_true(rays >= opaque && rays <= w * h); /* every opaque pixel's ray met it */
    assert_true(steps > 0);
    free(stats);
}

/* A generated glTF: a box (as two nested nodes with a translation) in a
 * .gltf with an embedded buffer; 24 floats of positions and 36 indices. */
static void write_box_gltf(const char *path)
{
    static const float pos[8][3] = {{-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1},
                                    {-1, -1, 1},  {1, -1, 1},  {1, 1, 1},  {-1, 1, 1}};
    static const uint16_t idx[36] = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                                     3, 6, 2, 3, 7, 6, 0, 4, 7, 0, 7, 3, 1, 2, 6, 1, 6, 5};
    unsigned char bin[96 + 72];
    memcpy(bin, pos, 96);
    memcpy(bin + 96, idx, 72);
    static const char b64[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    char enc[512];
    size_t o = 0;
    for (size_t i = 0; i < sizeof bin; i += 3) {
        unsigned v = (unsigned)bin[i] << 16 | (i + 1 < sizeof bin ? bin[i + 1] : 0) << 8 |
                     (i + 2 < sizeof bin ? bin[i + 2] : 0);
        enc[o++] = b64[v >> 18 & 63];
        enc[o++] = b64[v >> 12 & 63];
        enc[o++] = i + 1 < sizeof bin ? b64[v >> 6 & 63] : '=';
        enc[o++] = i + 2 < sizeof bin ? b64[v & 63] : '=';
    }
    enc[o] = '\0';
    char json[4096];
    snprintf(json, sizeof json,
             "{\"asset\":{\"version\":\"2.0\"},\"scene\":0,\"scenes\":[{\"nodes\":[0]}],"
             "\"nodes\":[{\"name\":\"root\",\"translation\":[10,0,0],\"children\":[1]},"
             "{\"name\":\"box\",\"mesh\":0,\"scale\":[2,1,1]}],"
             "\"meshes\":[{\"name\":\"cloudbox\",\"primitives\":[{\"attributes\":{\"POSITION\":0},"
             "\"indices\":1}]}],"
             "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":8,\"type\":\"VEC3\","
             "\"min\":[-1,-1,-1],\"max\":[1,1,1]},"
             "{\"bufferView\":1,\"componentType\":5123,\"count\":36,\"type\":\"SCALAR\"}],"
             "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":0,\"byteLength\":96},"
             "{\"buffer\":0,\"byteOffset\":96,\"byteLength\":72}],"
             "\"buffers\":[{\"byteLength\":168,\"uri\":\"data:application/octet-stream;base64,%s\"}]}",
             enc);
    assert_int_equal(tu_write_file(path, json, strlen(json)), 0);
}

static void test_cli_renders_gltf_scene(void **state)
{
    (void)state;
    const char *gltf = tu_tmp("box.gltf");
    write_box_gltf(gltf);
    char g[4096], args[8192];
    snprintf(g, sizeof g, "%s", gltf);
    char out[4096];
    snprintf(out, sizeof out, "%s", tu_tmp("box.exr"));
    snprintf(args, sizeof args, "render '%s' -o '%s' " FAST, g, out);
    assert_int_equal(run(args, tu_tmp("box.log")), 0);
    int w, h, nch;
    char names[32][32];
    float *px = NULL;
    tu_assert_ok(cls__image_read_oiio_for_test(out, &w, &h, &nch, names, 32, &px));
    /* The default camera frames the box (4 x 2 x 2, at x = 10): the centre is
     * opaque, the corners are sky. */
    int a = channel(names, nch, "A");
    assert_true(px[((size_t)(h / 2) * w + w / 2) * nch + a] > 0.99f);
    assert_true(px[a] < 0.01f);
    free(px);
}

/* Solving once and rendering the saved points gives the image a direct render
 * gives, bit for bit, and a new view renders without solving again. */
static void test_cli_renders_from_saved_points(void **state)
{
    (void)state;
    char ply[4096], a_exr[4096], b_exr[4096], args[16384];
    snprintf(ply, sizeof ply, "%s", tu_tmp("cloud.ply"));
    snprintf(a_exr, sizeof a_exr, "%s", tu_tmp("direct.exr"));
    snprintf(b_exr, sizeof b_exr, "%s", tu_tmp("from_points.exr"));
    snprintf(args, sizeof args, "solve -o '%s' --spacing 0.06r --passes 2 --quiet", ply);
    assert_int_equal(run(args, NULL), 0);
    snprintf(args, sizeof args, "render -o '%s' " FAST, a_exr);
    assert_int_equal(run(args, NULL), 0);
    snprintf(args, sizeof args, "render --points '%s' -o '%s' --res 64x48 --quiet", ply, b_exr);
    assert_int_equal(run(args, NULL), 0);
    int w, h, nch, w2, h2, nch2;
    char names[32][32];
    float *a = NULL, *b = NULL;
    tu_assert_ok(cls__image_read_oiio_for_test(a_exr, &w, &h, &nch, names, 32, &a));
    tu_assert_ok(cls__image_read_oiio_for_test(b_exr, &w2, &h2, &nch2, names, 32, &b));
    assert_int_equal(w * h * nch, w2 * h2 * nch2);
    assert_memory_equal(a, b, (size_t)w * h * nch * sizeof(float));
    free(a);
    free(b);
    /* another camera and sun colour from the same points */
    snprintf(args, sizeof args,
             "render --points '%s' -o '%s' --res 32x32 --camera 3,1,3:0,0.7,0:35 --sun-color 1,0.8,0.6 "
             "--quiet",
             ply, b_exr);
    assert_int_equal(run(args, NULL), 0);
}

static void expect_failure(const char *args, int code, const char *needle, const char *out)
{
    const char *log = tu_tmp("fail.log");
    if (out)
        remove(out);
    int rc = run(args, log);
    char *text = tu_slurp(log, NULL);
    if (rc != code || !text || !strstr(text, needle))
        fail_msg("clscatter %s: exit %d (expected %d), stderr \"%s\" (expected to mention \"%s\")",
                 args, rc, code, text ? text : "(unreadable)", needle);
    if (out && tu_file_exists(out))
        fail_msg("clscatter %s failed but left %s behind", args, out);
    free(text);
}

static void test_cli_bad_input_fails_clearly_without_output(void **state)
{
    (void)state;
    char out[4096], args[8192];
    snprintf(out, sizeof out, "%s", tu_tmp("never.png"));
    snprintf(args, sizeof args, "render does-not-exist.glb -o '%s' --quiet", out);
    expect_failure(args, 1, "does-not-exist.glb", out);
    snprintf(args, sizeof args, "render -o '%s' --sigma-e -3", out); /* the library's range */
    expect_failure(args, 1, "--sigma-e", out);
    snprintf(args, sizeof args, "render -o '%s' --res 0x10", out);
    expect_failure(args, 2, "--res", out);
    snprintf(args, sizeof args, "render -o '%s' --sun-dir 0,0,0", out);
    expect_failure(args, 2, "--sun-dir", out);
    snprintf(args, sizeof args, "render -o '%s' --phase mie:7", out);
    expect_failure(args, 2, "--phase", out);
    snprintf(args, sizeof args, "render -o '%s' --passes -1", out);
    expect_failure(args, 2, "--passes", out);
    snprintf(args, sizeof args, "render -o '%s' --spacing 5r --quiet", out);
    expect_failure(args, 1, "--spacing", out);
    expect_failure("render -o /nonexistent-dir/x.png " FAST, 2, "/nonexistent-dir/x.png", NULL);
    snprintf(args, sizeof args, "render -o '%s' --frobnicate 1", out);
    expect_failure(args, 2, "--frobnicate", out);
    snprintf(args, sizeof args, "render -o '%s.tiff' " FAST, out);
    expect_failure(args, 2, ".exr or .png", NULL);
    assert_int_equal(run("--help", tu_tmp("help.log")), 0);
    /* an option of another command */
    snprintf(args, sizeof args, "solve -o '%s.ply' --res 64x48", out);
    expect_failure(args, 2, "--res goes with render", NULL);
}

/* Every option of the table is in --help, on a line of its own; an option
 * dropped from the table (or added without a line here) fails. */
static void test_cli_help_lists_every_option(void **state)
{
    (void)state;
    static const char *const want[] = {
        /* scene and points */
        "--select", "--grid", "--max-memory", "--spacing", "--quality", "--pair-budget", "--density", "--noise",
        "--noise-scale", "--edge", "--seed",
        /* scattering */
        "--sigma-e", "--eps", "--passes", "--tolerance", "--iteration", "--lsum",
        "--cells-per-cutoff", "--phase", "--sun-dir",
        /* render */
        "--res", "--camera", "--sun-color", "--sun-intensity", "--sky", "--no-sky", "--step",
        "--mie-scale", "--iso-scale", "--exposure", "--half", "--transparent", "--method", "--spp",
        "--pt-seed", "--albedo", "--export-density",
        /* mie */
        "--reff", "--veff", "--radius", "--wavelengths", "--mie-step",
        /* general */
        "-o", "--output", "--points", "--device", "--platform", "--build-options", "--stats",
        "--quiet", "-h", "--help"};
    enum { N = sizeof want / sizeof want[0] };
    const char *log = tu_tmp("help-all.log");
    assert_int_equal(run("--help", log), 0);
    char *text = tu_slurp(log, NULL);
    assert_non_null(text);
    int seen[N] = {0};
    /* option lines: two spaces, then "-x, --flag ARG" or "--flag ARG" */
    for (char *line = text; line && *line;) {
        char *end = strchr(line, '\n');
        if (end)
            *end = '\0';
        if (line[0] == ' ' && line[1] == ' ' && line[2] == '-') {
            char *p = line + 2;
            for (int more = 1; more;) {
                size_t len = strcspn(p, " ,");
                int k = 0;
                while (k < N && !(strlen(want[k]) == len && !strncmp(p, want[k], len)))
                    ++k;
                if (k == N)
                    fail_msg("--help lists %.*s, which this test does not know", (int)len, p);
                seen[k] = 1;
                more = p[len] == ',' && p[len + 1] == ' ' && p[len + 2] == '-';
                p += len + 2;
            }
        }
        line = end ? end + 1 : NULL;
    }
    for (int k = 0; k < N; ++k)
        if (!seen[k])
            fail_msg("--help does not list %s", want[k]);
    free(text);
    /* and each is an option the parser knows (not "unknown option") */
    for (int k = 0; k < N; ++k) {
        char args[256];
        snprintf(args, sizeof args, "render %s", want[k]);
        const char *flog = tu_tmp("help-opt.log");
        run(args, flog);
        char *t = tu_slurp(flog, NULL);
        if (!t || strstr(t, "unknown option"))
            fail_msg("%s is in --help but the parser does not know it: %s", want[k], t ? t : "");
        free(t);
    }
}

/* A value out of the library's range reaches the user under the flag typed,
 * not under the option-struct field the library names ("spp: ..."); a 0
 * where the field's 0 means "the default" is refused before any work. */
static void test_cli_library_range_errors_name_the_flag(void **state)
{
    (void)state;
    static const struct {
        const char *args, *flag;
        int code;
    } cases[] = {
        {"render -o '%s' " FAST " --tolerance 2", "--tolerance: 2", 1},
        {"render -o '%s' " FAST " --eps 1.5", "--eps: 1.5", 1},
        {"render -o '%s' " FAST " --cells-per-cutoff 9", "--cells-per-cutoff: 9", 1},
        {"render -o '%s' " FAST " --density 2", "--density: 2", 1},
        {"render -o '%s' " FAST " --quality 5000", "--quality: 5000", 1},
        {"render -o '%s' " FAST " --pair-budget 10", "--pair-budget: 10", 1},
        {"render -o '%s' " FAST " --method pathtrace --spp 20000000", "--spp: 20000000", 1},
        {"render -o '%s' " FAST " --method pathtrace --spp -4", "--spp: -4", 1},
        {"render -o '%s' " FAST " --method pathtrace --res -5x10", "--res: -5x10", 1},
        {"render -o '%s' " FAST " --method pathtrace --camera 0,0,5:0,0,0:200", "--camera:", 1},
        {"render -o '%s' " FAST " --method pathtrace --sun-intensity -1", "--sun-intensity:", 1},
        {"render -o '%s' " FAST " --spp 0", "--spp 0:", 2},
        {"mie -o '%s.csv' --quiet --mie-step 20", "--mie-step: 20", 1},
        {"mie -o '%s.csv' --quiet --wavelengths 380,550,440", "--wavelengths: 380", 1},
        {"mie -o '%s.csv' --quiet --veff 0.7", "--veff: 0.7", 1},
    };
    char out[4096], args[8192];
    snprintf(out, sizeof out, "%s", tu_tmp("range.png"));
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; ++k) {
        snprintf(args, sizeof args, cases[k].args, out);
        expect_failure(args, cases[k].code, cases[k].flag, out);
        /* the field name does not show instead of the flag */
        char *text = tu_slurp(tu_tmp("fail.log"), NULL);
        const char *field = strstr(cases[k].flag, "--");
        if (text && strstr(text, "error: ") && !strncmp(strstr(text, "error: ") + 7, field + 2,
                                                       strcspn(field + 2, ": ")))
            fail_msg("clscatter %s: the message names the field: %s", args, text);
        free(text);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cli_renders_default_cloud_png_and_exr),
        cmocka_unit_test(test_cli_renders_gltf_scene),
        cmocka_unit_test(test_cli_renders_from_saved_points),
        cmocka_unit_test(test_cli_bad_input_fails_clearly_without_output),
        cmocka_unit_test(test_cli_help_lists_every_option),
        cmocka_unit_test(test_cli_library_range_errors_name_the_flag),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
