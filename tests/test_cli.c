/* The command-line tool as an artist runs it: default render, a glTF render,
 * a render from saved points, and clear failures that leave no output. */
#include "testutil.h"
#include "image_read.h"
#include "io/io.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>


/* Small and quick: the defaults' look at a fraction of the cost. */
#define FAST "--res 64x48 --spacing 0.06r --passes 2 --quiet"
/* The same without a pass count: for the path tracer, which solves nothing,
 * and for --tolerance, which stops the automatic passes. */
#define FAST_NO_PASSES "--res 64x48 --spacing 0.06r --quiet"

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

/* The unit box's positions and indices (24 floats, 36 indices), base64 for
 * a glTF data URI. */
static void box_buffer_base64(char enc[512])
{
    static const float pos[8][3] = {{-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1},
                                    {-1, -1, 1},  {1, -1, 1},  {1, 1, 1},  {-1, 1, 1}};
    static const uint16_t idx[36] = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                                     3, 6, 2, 3, 7, 6, 0, 4, 7, 0, 7, 3, 1, 2, 6, 1, 6, 5};
    unsigned char bin[96 + 72];
    memcpy(bin, pos, 96);
    memcpy(bin + 96, idx, 72);
    tu_base64(bin, sizeof bin, enc);
}

/* A generated glTF: a box (as two nested nodes with a translation) in a
 * .gltf with an embedded buffer. */
static void write_box_gltf(const char *path)
{
    char enc[512];
    box_buffer_base64(enc);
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
     * opaque, the corners are sky. (sigma_e 12 / 4 across the box's 2 units:
     * optical depth 6 at full density, less where the tool's noise and soft
     * edge thin it: alpha 0.989 measured.) */
    int a = channel(names, nch, "A");
    assert_true(px[((size_t)(h / 2) * w + w / 2) * nch + a] > 0.98f);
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
    expect_failure(args, 2, "--res is an option of `render`, not `solve`", NULL);
}

/* Every option of the table is in --help, on a line of its own; an option
 * dropped from the table (or added without a line here) fails. */
static void test_cli_help_lists_every_option(void **state)
{
    (void)state;
    static const char *const want[] = {
        /* scene and points */
        "--select", "--grid", "--max-memory", "--spacing", "--quality", "--pair-budget", "--keep-thin", "--density", "--noise",
        "--noise-scale", "--edge", "--seed",
        /* scattering */
        "--sigma-e", "--eps", "--passes", "--tolerance", "--tail", "--far-field", "--far-theta", "--lobes", "--iteration", "--lsum",
        "--cells-per-cutoff", "--phase", "--sun-dir",
        /* render */
        "--res", "--camera", "--sun-color", "--sun-intensity", "--sky", "--no-sky", "--density-field", "--step",
        "--mie-scale", "--iso-scale", "--exposure", "--half", "--transparent", "--method", "--spp",
        "--pt-seed", "--albedo", "--max-depth", "--export-density", "--view",
        "--frames", "--orbit", "--fps", "--resume", /* a shot */
        /* mie */
        "--reff", "--veff", "--radius", "--wavelengths", "--mie-step",
        /* general */
        "-o", "--output", "--points", "--device", "--platform", "--build-options", "--no-cache",
        "--stats", "--quiet", "-h", "--help", "--version"};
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
        {"render -o '%s' " FAST_NO_PASSES " --tolerance 2", "--tolerance: 2", 1},
        {"render -o '%s' " FAST " --eps 1.5", "--eps: 1.5", 1},
        {"render -o '%s' " FAST " --cells-per-cutoff 9", "--cells-per-cutoff: 9", 1},
        {"render -o '%s' " FAST " --density 2", "--density: 2", 1},
        {"render -o '%s' " FAST " --quality 5000", "--quality: 5000", 1},
        {"render -o '%s' " FAST " --pair-budget 10", "--pair-budget: 10", 1},
        {"render -o '%s' " FAST_NO_PASSES " --method pathtrace --spp 20000000", "--spp: 20000000", 1},
        {"render -o '%s' " FAST_NO_PASSES " --method pathtrace --spp -4", "--spp: -4", 1},
        {"render -o '%s' " FAST_NO_PASSES " --method pathtrace --res -5x10", "--res: -5x10", 1},
        {"render -o '%s' " FAST_NO_PASSES " --method pathtrace --camera 0,0,5:0,0,0:200", "--camera:", 1},
        {"render -o '%s' " FAST_NO_PASSES " --method pathtrace --sun-intensity -1", "--sun-intensity:", 1},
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

/* --version prints the library's version, alone or after a command, exits 0
 * and does no work (no output file: -o is not needed). */
static void test_cli_version(void **state)
{
    (void)state;
    static const char *const args[] = {"--version", "render --version", "mie --version",
                                       "devices --version", "render -o x.png --version"};
    assert_string_equal(cls_version(), CLS_VERSION);
    for (size_t k = 0; k < sizeof args / sizeof args[0]; ++k) {
        const char *log = tu_tmp("version.log");
        int rc = run(args[k], log);
        char *text = tu_slurp(log, NULL);
        if (rc != 0 || !text || strcmp(text, "clscatter " CLS_VERSION "\n"))
            fail_msg("clscatter %s: exit %d, printed \"%s\" (expected \"clscatter %s\")", args[k],
                     rc, text ? text : "(unreadable)", CLS_VERSION);
        free(text);
    }
    assert_false(tu_file_exists("x.png"));
}

/* A scene with what the summary lines name: a camera "Shot", a directional
 * light "Sun" (10928 lux: intensity 2), the cloud mesh "cloudbox" and a mesh "ground"
 * that is left out (another mesh is named cloud). */
static void write_scene_gltf(const char *path)
{
    char enc[512];
    box_buffer_base64(enc);
    char json[8192];
    snprintf(json, sizeof json,
             "{\"asset\":{\"version\":\"2.0\"},\"scene\":0,\"scenes\":[{\"nodes\":[0,1,2,3]}],"
             "\"extensionsUsed\":[\"KHR_lights_punctual\"],"
             "\"extensions\":{\"KHR_lights_punctual\":{\"lights\":[{\"name\":\"Sun\","
             "\"type\":\"directional\",\"color\":[1,0.9,0.8],\"intensity\":10928}]}},"
             "\"cameras\":[{\"name\":\"Shot\",\"type\":\"perspective\","
             "\"perspective\":{\"yfov\":0.6,\"znear\":0.1}}],"
             "\"nodes\":[{\"name\":\"box\",\"mesh\":0},"
             "{\"name\":\"ground\",\"mesh\":1,\"translation\":[0,-3,0]},"
             "{\"name\":\"cam\",\"camera\":0,\"translation\":[0,0,8]},"
             "{\"name\":\"sun\",\"rotation\":[-0.3826834,0,0,0.9238795],"
             "\"extensions\":{\"KHR_lights_punctual\":{\"light\":0}}}],"
             "\"meshes\":[{\"name\":\"cloudbox\",\"primitives\":[{\"attributes\":{\"POSITION\":0},"
             "\"indices\":1}]},{\"name\":\"ground\",\"primitives\":[{\"attributes\":"
             "{\"POSITION\":0},\"indices\":1}]}],"
             "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":8,\"type\":\"VEC3\","
             "\"min\":[-1,-1,-1],\"max\":[1,1,1]},"
             "{\"bufferView\":1,\"componentType\":5123,\"count\":36,\"type\":\"SCALAR\"}],"
             "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":0,\"byteLength\":96},"
             "{\"buffer\":0,\"byteOffset\":96,\"byteLength\":72}],"
             "\"buffers\":[{\"byteLength\":168,\"uri\":\"data:application/octet-stream;base64,%s\"}]}",
             enc);
    assert_int_equal(tu_write_file(path, json, strlen(json)), 0);
}

/* The text of a log, or a failure naming what is missing. */
static void expect_in_log(const char *log, const char *const *needles, int present)
{
    char *text = tu_slurp(log, NULL);
    assert_non_null(text);
    for (const char *const *n = needles; *n; ++n)
        if ((strstr(text, *n) != NULL) != present)
            fail_msg("%s \"%s\" in the output:\n%s", present ? "expected" : "did not expect", *n,
                     text);
    free(text);
}

/* A value is never the next option unless typed --flag=VALUE: "--stats
 * --quiet" is refused and writes no file named --quiet; --flag=VALUE works
 * for values, and a negative number still is a value. */
static void test_cli_option_values(void **state)
{
    (void)state;
    char out[4096], stats[4096], args[16384];
    snprintf(out, sizeof out, "%s", tu_tmp("values.png"));
    snprintf(stats, sizeof stats, "%s", tu_tmp("values.json"));
    remove("--quiet");
    snprintf(args, sizeof args, "render -o '%s' --stats --quiet", out);
    expect_failure(args, 2, "--stats needs a value: got --quiet, an option; write --stats=--quiet",
                   out);
    assert_false(tu_file_exists("--quiet"));
    snprintf(args, sizeof args, "render -o '%s' --stats -o x.json", out);
    expect_failure(args, 2, "--stats=-o", out);
    snprintf(args, sizeof args, "render -o '%s' --quiet=1", out);
    expect_failure(args, 2, "--quiet takes no value", out);
    snprintf(args, sizeof args, "render -o '%s' --spacing=", out);
    expect_failure(args, 2, "--spacing needs a value", out);
    /* the = form reaches the library's checks under the flag */
    snprintf(args, sizeof args, "render -o '%s' --quiet --density=2", out);
    expect_failure(args, 1, "--density: 2", out);
    remove(stats);
    snprintf(args, sizeof args,
             "render --output='%s' --res=64x48 --spacing=0.06r --passes=2 --stats='%s' "
             "--sun-dir -1,-0.2,0 --quiet",
             out, stats);
    assert_int_equal(run(args, NULL), 0);
    assert_true(tu_file_exists(out));
    char *json = tu_slurp(stats, NULL);
    assert_non_null(json);
    assert_non_null(strstr(json, "\"passes\""));
    free(json);
}

/* An option that cannot have an effect with the others is refused, naming
 * both, before any work; --help says where each such option applies. */
static void test_cli_options_that_cannot_apply_are_refused(void **state)
{
    (void)state;
    static const struct {
        const char *args, *needle;
    } cases[] = {
        {"render -o '%s.png' --spp 4", "--spp has no effect without --method pathtrace"},
        {"render -o '%s.png' --pt-seed 3", "--pt-seed has no effect without --method pathtrace"},
        {"render -o '%s.png' --method pathtrace --passes 3",
         "--passes has no effect with --method pathtrace"},
        {"render -o '%s.png' --method=pathtrace --step 2",
         "--step has no effect with --method pathtrace"},
        {"render -o '%s.png' --points p.ply --eps 0.1", "--eps has no effect with --points"},
        {"render -o '%s.png' --points p.ply --spacing 0.1", "--spacing has no effect with --points"},
        {"render -o '%s.png' --points p.ply --sun-dir 1,0,0", "--sun-dir has no effect with --points"},
        {"render -o '%s.exr' --exposure 4", "--exposure has no effect on -o"},
        {"render -o '%s.png' --half", "--half has no effect on -o"},
        {"render -o '%s.png' --passes 3 --tolerance 0.1", "--tolerance has no effect with --passes"},
        {"solve -o '%s.ply' --select cloud", "--select has no effect without a SCENE file"},
        {"render -o '%s.png' --sky 1,1,1 --no-sky", "--sky has no effect with --no-sky"},
    };
    char base[4096], args[8192], out[4200];
    snprintf(base, sizeof base, "%s", tu_tmp("noeffect"));
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; ++k) {
        snprintf(args, sizeof args, cases[k].args, base);
        const char *ext = strstr(cases[k].args, ".exr") ? ".exr"
                          : strstr(cases[k].args, ".ply") ? ".ply" : ".png";
        snprintf(out, sizeof out, "%s%s", base, ext);
        expect_failure(args, 2, cases[k].needle, out);
    }
    const char *log = tu_tmp("help-needs.log");
    assert_int_equal(run("--help", log), 0);
    char *text = tu_slurp(log, NULL);
    assert_non_null(text);
    const char *spp = strstr(text, "  --spp N");
    assert_non_null(spp);
    const char *next = strstr(spp + 1, "\n  -");
    const char *rule = strstr(spp, "[only with --method pathtrace]");
    assert_true(rule && (!next || rule < next));
    free(text);
}

/* An unknown option names the nearest one of the command, or the command
 * an option belongs to. */
static void test_cli_unknown_option_suggests_the_nearest(void **state)
{
    (void)state;
    char out[4096], args[8192];
    snprintf(out, sizeof out, "%s", tu_tmp("unknown.png"));
    snprintf(args, sizeof args, "render -o '%s' --specing 0.1", out);
    expect_failure(args, 2, "unknown option --specing; did you mean --spacing?", out);
    snprintf(args, sizeof args, "render -o '%s' --sigam-e=4r", out); /* a swap, and the = form */
    expect_failure(args, 2, "unknown option --sigam-e; did you mean --sigma-e?", out);
    snprintf(args, sizeof args, "render -o '%s' --reff 10", out);
    expect_failure(args, 2, "--reff is an option of `mie`, not `render`", out);
    snprintf(args, sizeof args, "render -o '%s' --wavelenghts 680,550,440", out);
    expect_failure(args, 2, "did you mean --wavelengths (an option of `mie`, not `render`)?", out);
    snprintf(args, sizeof args, "render -o '%s' --frobnicate 1", out);
    expect_failure(args, 2, "unknown option --frobnicate", out);
    char *text = tu_slurp(tu_tmp("fail.log"), NULL);
    assert_non_null(text);
    assert_null(strstr(text, "did you mean"));
    free(text);
}

/* Unless --quiet, one line each names the camera, the light and the meshes
 * used and left out, with where each came from. */
static void test_cli_summary_lines(void **state)
{
    (void)state;
    char gltf[4096], out[4096], args[16384];
    snprintf(gltf, sizeof gltf, "%s", tu_tmp("summary.gltf"));
    snprintf(out, sizeof out, "%s", tu_tmp("summary.png"));
    write_scene_gltf(gltf);
    const char *log = tu_tmp("summary.log");
    snprintf(args, sizeof args, "render '%s' -o '%s' --res 32x24 --spacing 0.2r --passes 1", gltf,
             out);
    assert_int_equal(run(args, log), 0);
    const char *scene_lines[] = {
        "camera: the scene's camera \"Shot\" from ", "eye (0, 0, 8), target (0, 0, 7), fov 34.38 deg",
        "light: the scene's directional light \"Sun\" from ",
        "travelling (0, -0.7071, -0.7071), colour (1, 0.9, 0.8) x intensity 2 (the light's glTF "
        "color, and its 10928 lux in units of the renderer's sun, 5464 lux)",
        "meshes: cloudbox (12 triangles, ", "left out: ground: not named cloud", NULL};
    expect_in_log(log, scene_lines, 1);
    /* what the command line gives instead */
    snprintf(args, sizeof args,
             "render '%s' -o '%s' --res 32x24 --spacing 0.2r --passes 1 --camera 0,0,6:0,0,0:30 "
             "--sun-dir -1,0,0 --sun-color 1,1,0.5 --sun-intensity 3",
             gltf, out);
    assert_int_equal(run(args, log), 0);
    const char *given_lines[] = {"camera: --camera: eye (0, 0, 6), target (0, 0, 0), fov 30 deg",
                                 "light: --sun-dir, travelling (-1, 0, 0), colour (1, 1, 0.5) x "
                                 "intensity 3 (--sun-color, --sun-intensity)",
                                 NULL};
    expect_in_log(log, given_lines, 1);
    /* the built-in cloud with the defaults */
    snprintf(args, sizeof args, "render -o '%s' --res 32x24 --spacing 0.2r --passes 1", out);
    assert_int_equal(run(args, log), 0);
    const char *default_lines[] = {"meshes: the built-in cumulus: ", "camera: the default view",
                                   "light: the default sun, travelling (0.8504, -0.372, 0.372)",
                                   NULL};
    expect_in_log(log, default_lines, 1);
    const char *none[] = {"left out:", NULL};
    expect_in_log(log, none, 0);
    /* --quiet: none of them */
    snprintf(args, sizeof args, "render '%s' -o '%s' --res 32x24 --spacing 0.2r --passes 1 --quiet",
             gltf, out);
    assert_int_equal(run(args, log), 0);
    const char *quiet[] = {"camera:", "light:", "meshes:", "left out:", NULL};
    expect_in_log(log, quiet, 0);
}

/* The elapsed seconds of each "clscatter: STAGE k/N, 1.2s" line of stage in
 * text, in order; *last gets whether the final one is k = N. */
static int stage_lines(const char *text, const char *stage, double *t, int cap, int *last)
{
    char pat[128];
    snprintf(pat, sizeof pat, "clscatter: %s ", stage);
    int n = 0;
    *last = 0;
    for (const char *p = strstr(text, pat); p && n < cap; p = strstr(p + 1, pat)) {
        int k, total;
        char unit[8] = "";
        double v;
        if (sscanf(p + strlen(pat), "%d/%d, %lf%7[a-z]", &k, &total, &v, unit) != 4)
            fail_msg("a progress line of %s that does not parse: %.80s", stage, p);
        if (strcmp(unit, "s"))
            fail_msg("a quick test stage took minutes: %.80s", p);
        t[n++] = v;
        *last = k == total;
    }
    return n;
}

/* Progress on a pipe (not a terminal): plain lines, no carriage return nor
 * escape; per stage at most a line a second (consecutive lines, and the first
 * but the last, at least a second into the stage by their own clocks) and
 * the last always; the fill reports as the passes do. --quiet prints none of
 * it, while a warning (the pair budget leaving the cloud's thin puffs under
 * 2.5 points across) is printed all the same, naming the flags. */
static void test_cli_progress_plain_lines(void **state)
{
    (void)state;
    char out[4096], args[8192];
    snprintf(out, sizeof out, "%s", tu_tmp("progress.png"));
    const char *log = tu_tmp("progress.log");
    snprintf(args, sizeof args, "render -o '%s' --res 32x24 --spacing 0.05r --passes 12", out);
    assert_int_equal(run(args, log), 0);
    char *text = tu_slurp(log, NULL);
    assert_non_null(text);
    assert_null(strchr(text, '\r'));
    assert_null(strchr(text, '\033'));
    const char *stages[] = {"measuring meshes", "filling meshes", "scattering pass"};
    for (size_t i = 0; i < 3; ++i) {
        double t[64];
        int last, n = stage_lines(text, stages[i], t, 64, &last);
        if (n < 1 || !last)
            fail_msg("stage %s: %d lines, the last %scomplete:\n%s", stages[i], n,
                     last ? "" : "not ", text);
        for (int k = 0; k + 1 < n; ++k) /* 0.1 s of rounding in "%.1fs" */
            if (t[k] < 0.9 || (k > 0 && t[k] - t[k - 1] < 0.9))
                fail_msg("stage %s: line %d at %.1f s follows %.1f s: more than one a second:\n%s",
                         stages[i], k + 1, t[k], k ? t[k - 1] : 0.0, text);
    }
    free(text);
    snprintf(args, sizeof args, "render -o '%s' --res 32x24 --pair-budget 1e4 --passes 1 --quiet",
             out);
    assert_int_equal(run(args, log), 0);
    const char *warned[] = {"warning: mesh 'default_cloud': its thinnest part, ", " points across",
                            "--keep-thin pays it, or a --pair-budget of ", NULL};
    expect_in_log(log, warned, 1);
    const char *quiet[] = {"scattering pass", "filling meshes", "measuring meshes", "`", NULL};
    expect_in_log(log, quiet, 0);
}

/* cls_render_view, which the summary lines print: the given camera or the
 * default view framing the points from the front and above; the solve
 * options' sun (normalised) for unsolved points, else the default sun. */
static void test_render_view_names_the_camera_and_sun(void **state)
{
    (void)state;
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    cls_points_options po = {0};
    po.spacing_rel = 0.1;
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    double lo[3], hi[3];
    cls_scene_bounds(sc, lo, hi);
    cls_scene_destroy(sc);
    cls_camera cam;
    double sun[3];
    tu_assert_ok(cls_render_view(pts, NULL, &cam, sun));
    tu_assert_near(cam.yfov_deg, 40, 0, 0, "default fov", 0);
    for (int k = 0; k < 3; ++k) /* it looks at the cloud */
        assert_true(cam.target[k] > lo[k] && cam.target[k] < hi[k]);
    assert_true(cam.eye[2] > hi[2] && cam.eye[1] > cam.target[1]); /* in front, above */
    const double def[3] = {0.8, -0.35, 0.35}, n = sqrt(0.8 * 0.8 + 2 * 0.35 * 0.35);
    for (int k = 0; k < 3; ++k)
        tu_assert_near(sun[k], def[k] / n, 1e-12, 0, "default sun", k);
    cls_solve_options so = {0};
    so.sun_dir[0] = -2;
    cls_render_options ro = {0};
    ro.medium = &so;
    ro.camera_set = 1;
    ro.camera = (cls_camera){{1, 2, 3}, {0, 0, 0}, {0, 1, 0}, 25};
    tu_assert_ok(cls_render_view(pts, &ro, &cam, sun));
    assert_memory_equal(&cam, &ro.camera, sizeof cam);
    tu_assert_near(sun[0], -1, 1e-12, 0, "given sun", 0);
    tu_assert_near(fabs(sun[1]) + fabs(sun[2]), 0, 1e-12, 0, "given sun", 1);
    tu_expect_status(cls_render_view(NULL, &ro, &cam, sun), CLS_ERROR_INVALID_ARGUMENT, "pts");
    cls_points_destroy(pts);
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
        cmocka_unit_test(test_cli_version),
        cmocka_unit_test(test_cli_option_values),
        cmocka_unit_test(test_cli_options_that_cannot_apply_are_refused),
        cmocka_unit_test(test_cli_unknown_option_suggests_the_nearest),
        cmocka_unit_test(test_cli_summary_lines),
        cmocka_unit_test(test_cli_progress_plain_lines),
        cmocka_unit_test(test_render_view_names_the_camera_and_sun),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
