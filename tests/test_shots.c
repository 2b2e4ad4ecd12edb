/* Shots from one solve: the glTF camera animation (every file generated here,
 * so the camera at each time is known by hand), broken animations refused with
 * a warning, and the CLI's --frames / --orbit / --resume writing frame files. */
#include "testutil.h"
#include "image_read.h"
#include "io/io.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define PI 3.14159265358979323846

/* ---------------------------------------------------------------- the file */

/* The data arrays of the generated files, one bufferView and accessor each. */
enum {
    A_POS, A_IDX,       /* a closed tetrahedron, 2 units wide */
    A_T3, A_TR3,        /* times 0, 1, 2; translations (0,0,6) (2,0,6) (2,2,6) */
    A_T2, A_ROT2,       /* times 0, 2; rotations: none, 90 degrees about +Y */
    A_TSTEP, A_VSTEP,   /* times 0, 1.5; translations (0,0,0) (0,10,0) */
    A_TCUB, A_VCUB,     /* times 0, 1; CUBICSPLINE in-tangent, value, out-tangent a key */
    A_T1, A_QSHORT,     /* time 0; 90 degrees about +Y as normalized SHORTs */
    A_TBAD, A_VNAN,     /* times 0, 1, 1; translations with a NaN */
    A_VZERO,            /* scales (1,1,1) (0,0,0) */
    A_COUNT
};

typedef struct array {
    const char *type;
    int ctype, count, normalized;
    const void *data;
    size_t bytes;
} array;

static const float k_pos[12] = {-1, -1, -1, 1, -1, -1, -1, 1, -1, -1, -1, 1};
static const uint16_t k_idx[12] = {0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 2};
static const float k_t3[3] = {0, 1, 2}, k_tr3[9] = {0, 0, 6, 2, 0, 6, 2, 2, 6};
static const float k_t2[2] = {0, 2}, k_rot2[8] = {0, 0, 0, 1, 0, 0.70710678f, 0, 0.70710678f};
static const float k_tstep[2] = {0, 1.5f}, k_vstep[6] = {0, 0, 0, 0, 10, 0};
static const float k_tcub[2] = {0, 1};
static const float k_vcub[18] = {0, 0, 0, 0, 0, 6, 3, 0, 0, /* key 0: a, v, b */
                                 0, 0, 0, 1, 0, 6, 0, 0, 0}; /* key 1 */
static const float k_t1[1] = {0};
static const int16_t k_qshort[4] = {0, 23170, 0, 23170};
static const float k_tbad[3] = {0, 1, 1}, k_vzero[6] = {1, 1, 1, 0, 0, 0};

static array k_arrays[A_COUNT];

static void init_arrays(void)
{
    static float nan3[9];
    for (int i = 0; i < 9; ++i)
        nan3[i] = k_tr3[i];
    nan3[4] = NAN;
#define ARR(i, t, c, n, norm, d) k_arrays[i] = (array){t, c, n, norm, d, sizeof d}
    ARR(A_POS, "VEC3", 5126, 4, 0, k_pos);
    ARR(A_IDX, "SCALAR", 5123, 12, 0, k_idx);
    ARR(A_T3, "SCALAR", 5126, 3, 0, k_t3);
    ARR(A_TR3, "VEC3", 5126, 3, 0, k_tr3);
    ARR(A_T2, "SCALAR", 5126, 2, 0, k_t2);
    ARR(A_ROT2, "VEC4", 5126, 2, 0, k_rot2);
    ARR(A_TSTEP, "SCALAR", 5126, 2, 0, k_tstep);
    ARR(A_VSTEP, "VEC3", 5126, 2, 0, k_vstep);
    ARR(A_TCUB, "SCALAR", 5126, 2, 0, k_tcub);
    ARR(A_VCUB, "VEC3", 5126, 6, 0, k_vcub);
    ARR(A_T1, "SCALAR", 5126, 1, 0, k_t1);
    ARR(A_QSHORT, "VEC4", 5122, 1, 1, k_qshort);
    ARR(A_TBAD, "SCALAR", 5126, 3, 0, k_tbad);
    ARR(A_VZERO, "VEC3", 5126, 2, 0, k_vzero);
    k_arrays[A_VNAN] = (array){"VEC3", 5126, 3, 0, nan3, sizeof nan3};
#undef ARR
}

/* Writes NAME.gltf: node 0 the cloud, node 1 "rig" (rest pose `rig`, a JSON
 * fragment such as "\"rotation\":[0,1,0,0]") whose child node 2 "cam" holds
 * the camera at translation (0,0,6); `animations` is the JSON array (or NULL). */
static const char *write_file(const char *name, const char *rig, const char *animations)
{
    static char path[4096];
    static char json[32768];
    unsigned char bin[2048];
    char b64[4096], views[4096] = "", accs[8192] = "";
    size_t n = 0;
    init_arrays();
    for (int i = 0; i < A_COUNT; ++i) {
        const array *a = &k_arrays[i];
        while (n % 4)
            bin[n++] = 0;
        assert_true(n + a->bytes <= sizeof bin);
        memcpy(bin + n, a->data, a->bytes);
        size_t lv = strlen(views), la = strlen(accs);
        snprintf(views + lv, sizeof views - lv, "%s{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":%zu}",
                 i ? "," : "", n, a->bytes);
        snprintf(accs + la, sizeof accs - la,
                 "%s{\"bufferView\":%d,\"componentType\":%d,\"count\":%d,\"type\":\"%s\"%s}", i ? "," : "",
                 i, a->ctype, a->count, a->type, a->normalized ? ",\"normalized\":true" : "");
        n += a->bytes;
    }
    tu_base64(bin, n, b64);
    snprintf(json, sizeof json,
             "{\"asset\":{\"version\":\"2.0\"},\"scene\":0,\"scenes\":[{\"nodes\":[0,1]}],"
             "\"nodes\":[{\"name\":\"cloud\",\"mesh\":0},{\"name\":\"rig\",\"children\":[2]%s%s},"
             "{\"name\":\"cam\",\"camera\":0,\"translation\":[0,0,6]}],"
             "\"cameras\":[{\"type\":\"perspective\",\"perspective\":{\"yfov\":0.7,\"znear\":0.1}}],"
             "\"meshes\":[{\"name\":\"cloud\",\"primitives\":[{\"attributes\":{\"POSITION\":0},\"indices\":1}]}],"
             "\"bufferViews\":[%s],\"accessors\":[%s]%s%s,"
             "\"buffers\":[{\"byteLength\":%zu,\"uri\":\"data:application/octet-stream;base64,%s\"}]}",
             rig && *rig ? "," : "", rig ? rig : "", views, accs, animations ? ",\"animations\":" : "",
             animations ? animations : "", n, b64);
    char fname[256];
    snprintf(fname, sizeof fname, "%s.gltf", name);
    snprintf(path, sizeof path, "%s", tu_tmp(fname));
    assert_int_equal(tu_write_file(path, json, strlen(json)), 0);
    return path;
}

/* A channel: "{\"sampler\":S,\"target\":{\"node\":N,\"path\":\"P\"}}" */
#define CH(s, n, p) "{\"sampler\":" #s ",\"target\":{\"node\":" #n ",\"path\":\"" p "\"}}"
#define SAMP(in, out, interp) "{\"input\":" #in ",\"output\":" #out ",\"interpolation\":\"" interp "\"}"

static cls_scene *load(const char *path)
{
    cls_scene *s = NULL;
    tu_assert_ok(cls_scene_create(&s));
    tu_assert_ok(cls_scene_load_gltf(s, path, NULL));
    return s;
}

/* The camera at t has eye `eye` and looks along `fwd`. */
static void expect_camera(const cls_scene *s, double t, const double eye[3], const double fwd[3])
{
    cls_camera c;
    tu_assert_ok(cls_scene_camera_at(s, t, &c));
    for (int k = 0; k < 3; ++k) {
        if (!tu_near(c.eye[k], eye[k], 1e-5, 0))
            fail_msg("t = %g: eye[%d] = %.7g, expected %.7g", t, k, c.eye[k], eye[k]);
        if (!tu_near(c.target[k] - c.eye[k], fwd[k], 1e-5, 0))
            fail_msg("t = %g: forward[%d] = %.7g, expected %.7g", t, k, c.target[k] - c.eye[k], fwd[k]);
    }
    if (!tu_near(c.yfov_deg, 0.7 * 180 / PI, 1e-9, 1e-9))
        fail_msg("t = %g: yfov %g, expected %g", t, c.yfov_deg, 0.7 * 180 / PI);
}

/* -Z turned by a degrees about +Y. */
static void fwd_about_y(double a_deg, double f[3])
{
    double a = a_deg * PI / 180;
    f[0] = -sin(a);
    f[1] = 0;
    f[2] = -cos(a);
}

/* ---------------------------------------------------------------- library */

/* LINEAR translation, slerped rotation (22.5 degrees a quarter of the way; a
 * normalised lerp would give 21.6), and the parent's STEP translation. */
static void test_linear_slerp_step_ancestor(void **state)
{
    (void)state;
    const char *path = write_file("anim", NULL,
                                  "[{\"name\":\"fly\",\"channels\":[" CH(0, 2, "translation") "," CH(1, 2, "rotation") ","
                                  CH(2, 1, "translation") "],\"samplers\":[" SAMP(2, 3, "LINEAR") "," SAMP(4, 5, "LINEAR")
                                  "," SAMP(6, 7, "STEP") "]}]");
    cls_scene *s = load(path);
    double t0 = -1, t1 = -1, f[3];
    assert_int_equal(cls_scene_camera_animation(s, &t0, &t1), 1);
    assert_true(t0 == 0 && t1 == 2);
    fwd_about_y(22.5, f);
    expect_camera(s, 0.5, (double[]){1, 0, 6}, f);
    fwd_about_y(45, f);
    expect_camera(s, 1.0, (double[]){2, 0, 6}, f);
    fwd_about_y(63, f);
    expect_camera(s, 1.4, (double[]){2, 0.8, 6}, f); /* the parent's STEP still at 0 */
    fwd_about_y(72, f);
    expect_camera(s, 1.6, (double[]){2, 11.2, 6}, f);
    fwd_about_y(90, f);
    expect_camera(s, 5.0, (double[]){2, 12, 6}, f); /* after the last key the last pose holds */
    fwd_about_y(0, f);
    expect_camera(s, -1.0, (double[]){0, 0, 6}, f);
    tu_expect_status(cls_scene_camera_at(s, NAN, &(cls_camera){{0}}), CLS_ERROR_INVALID_ARGUMENT, "time_s");
    /* the still camera is the rest pose */
    cls_camera rest;
    assert_int_equal(cls_scene_camera(s, &rest), 1);
    assert_true(rest.eye[0] == 0 && rest.eye[2] == 6);
    cls_scene_destroy(s);
}

/* The ancestor's rest rotation (180 degrees about +Y) turns the child's
 * animated translation: the world transform is the product along the path. */
static void test_ancestor_rest_transform(void **state)
{
    (void)state;
    const char *path = write_file("anim-rig", "\"rotation\":[0,1,0,0],\"translation\":[0,0,1]",
                                  "[{\"channels\":[" CH(0, 2, "translation") "],\"samplers\":[" SAMP(2, 3, "LINEAR") "]}]");
    cls_scene *s = load(path);
    double f[3];
    fwd_about_y(180, f);
    /* local (1,0,6) turned about Y by 180 is (-1,0,-6), plus the rig's (0,0,1) */
    expect_camera(s, 0.5, (double[]){-1, 0, -5}, f);
    cls_scene_destroy(s);
}

/* CUBICSPLINE with the file's tangents; a rotation as normalized SHORTs. */
static void test_cubic_and_normalized_rotation(void **state)
{
    (void)state;
    const char *path = write_file("anim-cubic", NULL,
                                  "[{\"channels\":[" CH(0, 2, "translation") "," CH(1, 2, "rotation") "],\"samplers\":["
                                  SAMP(8, 9, "CUBICSPLINE") "," SAMP(10, 11, "STEP") "]}]");
    cls_scene *s = load(path);
    double f[3];
    fwd_about_y(90, f);
    /* Hermite at u = 0.5: 0.5 v0 + 0.125 b0 + 0.5 v1 - 0.125 a1 = 0 + 0.375 + 0.5 */
    expect_camera(s, 0.5, (double[]){0.875, 0, 6}, f);
    expect_camera(s, 1.0, (double[]){1, 0, 6}, f);
    cls_scene_destroy(s);
}

/* A broken animation loads the scene with a warning that names it and says
 * why, and leaves no animation (so that a shot is refused, never still). */
static void expect_ignored(const char *name, const char *anim, const char *why)
{
    const char *path = write_file(name, NULL, anim);
    cls_scene *s = load(path);
    const char *w = cls_scene_warnings(s);
    if (!strstr(w, path) || !strstr(w, why) || !strstr(w, "the camera animation is ignored"))
        fail_msg("%s: warnings lack '%s' and 'the camera animation is ignored': %s", name, why, w);
    assert_int_equal(cls_scene_camera_animation(s, NULL, NULL), 0);
    tu_expect_status(cls_scene_camera_at(s, 0, &(cls_camera){{0}}), CLS_ERROR_INVALID_ARGUMENT, "not animated");
    assert_int_equal(cls_scene_camera(s, NULL), 1); /* the still camera stays */
    cls_scene_destroy(s);
}

static void test_broken_animations_ignored(void **state)
{
    (void)state;
    expect_ignored("bad-times", "[{\"channels\":[" CH(0, 2, "translation") "],\"samplers\":[" SAMP(12, 3, "LINEAR") "]}]",
                   "not strictly increasing");
    expect_ignored("bad-count", "[{\"channels\":[" CH(0, 2, "translation") "],\"samplers\":[" SAMP(2, 7, "LINEAR") "]}]",
                   "2 output values for 3 input times");
    expect_ignored("bad-nan", "[{\"channels\":[" CH(0, 2, "translation") "],\"samplers\":[" SAMP(2, 13, "LINEAR") "]}]",
                   "element 1 is not finite");
    expect_ignored("bad-accessor", "[{\"channels\":[" CH(0, 2, "translation") "],\"samplers\":[" SAMP(2, 99, "LINEAR") "]}]",
                   "accessor 99 out of range");
    expect_ignored("bad-interp", "[{\"channels\":[" CH(0, 2, "translation") "],\"samplers\":[" SAMP(2, 3, "BEZIER") "]}]",
                   "interpolation \"BEZIER\"");
    expect_ignored("bad-type", "[{\"channels\":[" CH(0, 2, "translation") "],\"samplers\":[" SAMP(4, 5, "LINEAR") "]}]",
                   "must be VEC3 FLOAT");
    expect_ignored("bad-sampler", "[{\"channels\":[" CH(3, 2, "translation") "],\"samplers\":[" SAMP(2, 3, "LINEAR") "]}]",
                   "sampler 3 out of range");
    expect_ignored("bad-cubic", "[{\"channels\":[" CH(0, 2, "translation") "],\"samplers\":[" SAMP(2, 3, "CUBICSPLINE") "]}]",
                   "CUBICSPLINE needs 3 a key");
}

/* Weights are ignored with a warning; an animation of another node is no
 * camera animation; a second animation of the camera is named as unused. */
static void test_weights_other_nodes_second_animation(void **state)
{
    (void)state;
    const char *path = write_file("anim-weights", NULL,
                                  "[{\"channels\":[" CH(0, 0, "translation") "],\"samplers\":[" SAMP(2, 3, "LINEAR") "]},"
                                  "{\"name\":\"a\",\"channels\":[" CH(0, 2, "weights") "," CH(1, 2, "translation")
                                  "],\"samplers\":[" SAMP(2, 3, "LINEAR") "," SAMP(2, 3, "LINEAR") "]},"
                                  "{\"name\":\"b\",\"channels\":[" CH(0, 1, "translation") "],\"samplers\":["
                                  SAMP(6, 7, "STEP") "]}]");
    cls_scene *s = load(path);
    const char *w = cls_scene_warnings(s);
    if (!strstr(w, "morph target weights of node 2 ignored") ||
        !strstr(w, "animation 2 'b' also moves the camera; only animation 1 'a' is used"))
        fail_msg("warnings: %s", w);
    double f[3];
    fwd_about_y(0, f);
    expect_camera(s, 1.5, (double[]){2, 1, 6}, f); /* animation 'b' (the rig's STEP) unused */
    cls_scene_destroy(s);

    path = write_file("anim-other", NULL,
                      "[{\"channels\":[" CH(0, 0, "translation") "],\"samplers\":[" SAMP(2, 3, "LINEAR") "]}]");
    s = load(path);
    assert_int_equal(cls_scene_camera_animation(s, NULL, NULL), 0);
    assert_string_equal(cls_scene_warnings(s), "");
    cls_scene_destroy(s);
}

/* ---------------------------------------------------------------- CLI */

#define FAST "--res 32x24 --spacing 0.12r --passes 2"

static int run(const char *args, const char *log)
{
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "'%s' %s", CLS_CLI_PATH, args);
    return tu_run(cmd, log);
}

static void expect_log(const char *log, const char *needle)
{
    char *t = tu_slurp(log, NULL);
    assert_non_null(t);
    if (!strstr(t, needle))
        fail_msg("%s lacks '%s':\n%s", log, needle, t);
    free(t);
}

static float *read_rgb(const char *path, int *n)
{
    int w, h, nch;
    char names[32][32];
    float *px = NULL;
    tu_assert_ok(cls__image_read_oiio_for_test(path, &w, &h, &nch, names, 32, &px));
    assert_int_equal(w, 32);
    assert_int_equal(h, 24);
    *n = w * h * nch;
    return px;
}

static double mean_abs_diff(const char *a, const char *b)
{
    int na, nb;
    float *pa = read_rgb(a, &na), *pb = read_rgb(b, &nb);
    assert_int_equal(na, nb);
    double d = 0;
    for (int i = 0; i < na; ++i)
        d += fabs(pa[i] - pb[i]);
    free(pa);
    free(pb);
    return d / na;
}

/* The shots' own folder, so that what a run leaves there can be listed. */
static const char *frames_dir(void)
{
    static char d[4096];
    snprintf(d, sizeof d, "%s", tu_tmp("frames"));
    mkdir(d, 0755);
    return d;
}

static void frame_name(char *buf, size_t cap, const char *stem, int f)
{
    snprintf(buf, cap, "%s/%s.%04d.exr", frames_dir(), stem, f);
}

/* Three frames of the animation at --fps 1 (t = 0, 1, 2), --resume after one
 * is deleted renders only that one, and the frames differ where the camera moved. */
static void test_cli_frames_resume(void **state)
{
    (void)state;
    const char *scene = write_file("cli-anim", NULL,
                                   "[{\"channels\":[" CH(0, 2, "translation") "],\"samplers\":[" SAMP(2, 3, "LINEAR") "]}]");
    char scene_path[4096], pattern[4096], f[3][4096], args[16384];
    snprintf(scene_path, sizeof scene_path, "%s", scene);
    snprintf(pattern, sizeof pattern, "%s/shot.%%04d.exr", frames_dir());
    for (int i = 0; i < 3; ++i) {
        frame_name(f[i], sizeof f[i], "shot", i);
        remove(f[i]);
    }
    char extra[4096];
    frame_name(extra, sizeof extra, "shot", 3);
    snprintf(args, sizeof args, "render '%s' -o '%s' --frames 0-2 --fps 1 " FAST, scene_path, pattern);
    const char *log = tu_tmp("shot.log");
    char logp[4096];
    snprintf(logp, sizeof logp, "%s", log);
    assert_int_equal(run(args, logp), 0);
    for (int i = 0; i < 3; ++i)
        if (!tu_file_exists(f[i]))
            fail_msg("%s missing", f[i]);
    assert_false(tu_file_exists(extra));
    expect_log(logp, "frame 1/3 (");
    expect_log(logp, "frame 3/3 (");
    expect_log(logp, "left");
    /* the camera moved 2 units sideways from frame 0 to 1, then 2 up to 2 */
    double d01 = mean_abs_diff(f[0], f[1]), d12 = mean_abs_diff(f[1], f[2]);
    if (!(d01 > 1e-4 && d12 > 1e-4))
        fail_msg("frames do not differ: %g %g", d01, d12);

    struct stat st0, st2, st0b, st2b;
    assert_int_equal(stat(f[0], &st0), 0);
    assert_int_equal(stat(f[2], &st2), 0);
    assert_int_equal(remove(f[1]), 0);
    sleep(1); /* so that a re-rendered file's mtime would differ */
    snprintf(args, sizeof args, "render '%s' -o '%s' --frames 0-2 --fps 1 --resume " FAST, scene_path, pattern);
    assert_int_equal(run(args, logp), 0);
    expect_log(logp, "resume: 2 of 3 frames exist, 1 to render");
    expect_log(logp, "frame 1/1 (");
    assert_true(tu_file_exists(f[1]));
    assert_int_equal(stat(f[0], &st0b), 0);
    assert_int_equal(stat(f[2], &st2b), 0);
    assert_true(st0b.st_mtime == st0.st_mtime && st2b.st_mtime == st2.st_mtime);
    /* everything there: nothing to do, no solve */
    assert_int_equal(run(args, logp), 0);
    expect_log(logp, "resume: 3 of 3 frames exist, 0 to render");
    char *t = tu_slurp(logp, NULL);
    assert_null(strstr(t, "solved"));
    free(t);
    /* the same shot from saved points, its camera animation from --view: the
     * same frames, value for value */
    char ply[4096], g[4096];
    snprintf(ply, sizeof ply, "%s", tu_tmp("shot.ply"));
    snprintf(args, sizeof args, "solve '%s' -o '%s' --spacing 0.12r --passes 2 --quiet", scene_path, ply);
    assert_int_equal(run(args, NULL), 0);
    snprintf(args, sizeof args, "render --points '%s' --view '%s' -o '%s/viewed.%%04d.exr' --frames 0-2 "
             "--fps 1 --res 32x24 --quiet", ply, scene_path, frames_dir());
    assert_int_equal(run(args, NULL), 0);
    for (int i = 0; i < 3; ++i) {
        frame_name(g, sizeof g, "viewed", i);
        double d = mean_abs_diff(f[i], g);
        if (d != 0)
            fail_msg("frame %d from --points --view differs from the scene's by %g", i, d);
    }
    /* no staging folder left behind */
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "ls -a '%s' | grep -q '^\\.cls-'", frames_dir());
    assert_int_not_equal(tu_run(cmd, NULL), 0);
}

/* What a shot refuses, before any work. */
static void test_cli_refusals(void **state)
{
    (void)state;
    const char *scene = write_file("cli-still", NULL, NULL);
    char scene_path[4096], args[16384], logp[4096];
    snprintf(scene_path, sizeof scene_path, "%s", scene);
    snprintf(logp, sizeof logp, "%s", tu_tmp("refuse.log"));
    static const struct { const char *o, *extra, *needle; int rc; } cases[] = {
        {"x.exr", "--frames 0-2", "3 frames need the frame number in the name", 2},
        {"x.%s.exr", "--frames 0-2", "one %d or %0Nd", 2},
        {"x.%d.%d.exr", "--frames 0-2", "more than one frame number", 2},
        {"x.%04x.exr", "--frames 0-2", "one %d or %0Nd", 2},
        {"x.%d.exr", "--frames 2-1", "0 <= A <= B", 2},
        {"x.%d.exr", "--frames a-b", "0 <= A <= B", 2},
        {"x.%d.exr", "--orbit 4 --frames 2-5", "--orbit 4 has frames 0..3", 2},
        {"x.%d.exr", "--orbit 0", "1..1000000 frames", 2},
        {"x.%d.exr", "--frames 0-1 --camera 0,0,5:0,0,0:40", "--camera fixes the camera", 2},
        {"x.%d.exr", "--frames 0-1 --fps -2", "--fps -2", 2},
        {"x.%d.exr", "--orbit 2 --stats s.json", "--stats is written by a single render", 2},
        {"x.%d.exr", "--frames 0-1", "no camera animation", 1}, /* names the scene */
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; ++i) {
        char out[4096];
        snprintf(out, sizeof out, "%s", tu_tmp(cases[i].o));
        snprintf(args, sizeof args, "render '%s' -o '%s' %s " FAST, scene_path, out, cases[i].extra);
        int rc = run(args, logp);
        if (rc != cases[i].rc)
            fail_msg("%s: rc %d, expected %d", cases[i].extra, rc, cases[i].rc);
        expect_log(logp, cases[i].needle);
        if (cases[i].rc == 1)
            expect_log(logp, scene_path);
    }
    /* a pose with no direction (the rig scaled to 0 at 2 s) is refused before
     * the solve, and no frame is written */
    const char *zero = write_file("cli-zero", NULL,
                                  "[{\"channels\":[" CH(0, 1, "scale") "],\"samplers\":[" SAMP(4, 14, "LINEAR") "]}]");
    char zero_path[4096], out0[4096];
    snprintf(zero_path, sizeof zero_path, "%s", zero);
    frame_name(out0, sizeof out0, "zero", 0);
    remove(out0);
    snprintf(args, sizeof args, "render '%s' -o '%s/zero.%%04d.exr' --frames 0-2 --fps 1 " FAST, zero_path,
             frames_dir());
    assert_int_equal(run(args, logp), 1);
    expect_log(logp, "at 2 s the camera's world transform gives no position");
    char *t = tu_slurp(logp, NULL);
    assert_null(strstr(t, "solved"));
    free(t);
    assert_false(tu_file_exists(out0));
    /* the shot's options without a shot */
    snprintf(args, sizeof args, "render -o '%s' --resume " FAST, tu_tmp("z.exr"));
    assert_int_equal(run(args, logp), 2);
    expect_log(logp, "--resume goes with a shot");
    /* the built-in cloud has no animation either */
    snprintf(args, sizeof args, "render -o '%s' --frames 0-1 " FAST, tu_tmp("y.%d.exr"));
    assert_int_equal(run(args, logp), 1);
    expect_log(logp, "the built-in cloud: no camera animation");
    char none[4096];
    snprintf(none, sizeof none, "%s", tu_tmp("none.ply"));
    snprintf(args, sizeof args, "render --points '%s' -o '%s' --frames 0-1 --res 32x24", none,
             tu_tmp("y.%d.exr"));
    assert_int_equal(run(args, logp), 2);
    expect_log(logp, "--frames with --points needs --view SCENE (its camera animation) or --orbit N");
}

/* A turntable of 4 frames from the scene, and 2 of 3 from saved points. */
static void test_cli_orbit(void **state)
{
    (void)state;
    char f[4][4096], args[16384], logp[4096], ply[4096];
    for (int i = 0; i < 4; ++i) {
        frame_name(f[i], sizeof f[i], "orbit", i);
        remove(f[i]);
    }
    snprintf(logp, sizeof logp, "%s", tu_tmp("orbit.log"));
    snprintf(args, sizeof args, "render -o '%s/orbit.%%04d.exr' --orbit 4 " FAST, frames_dir());
    assert_int_equal(run(args, logp), 0);
    for (int i = 0; i < 4; ++i)
        assert_true(tu_file_exists(f[i]));
    /* a quarter turn of the default cumulus (wider than deep) changes the picture */
    assert_true(mean_abs_diff(f[0], f[1]) > 1e-4);

    snprintf(ply, sizeof ply, "%s", tu_tmp("orbit.ply"));
    snprintf(args, sizeof args, "solve -o '%s' --spacing 0.12r --passes 2 --quiet", ply);
    assert_int_equal(run(args, logp), 0);
    char g[3][4096];
    for (int i = 0; i < 3; ++i) {
        frame_name(g[i], sizeof g[i], "orbitp", i);
        remove(g[i]);
    }
    snprintf(args, sizeof args, "render --points '%s' -o '%s/orbitp.%%04d.exr' --orbit 3 --frames 1-2 --res 32x24",
             ply, frames_dir());
    assert_int_equal(run(args, logp), 0);
    assert_false(tu_file_exists(g[0]));
    assert_true(tu_file_exists(g[1]) && tu_file_exists(g[2]));
    expect_log(logp, "frame 2/2 (");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_linear_slerp_step_ancestor),
        cmocka_unit_test(test_ancestor_rest_transform),
        cmocka_unit_test(test_cubic_and_normalized_rotation),
        cmocka_unit_test(test_broken_animations_ignored),
        cmocka_unit_test(test_weights_other_nodes_second_animation),
        cmocka_unit_test(test_cli_frames_resume),
        cmocka_unit_test(test_cli_refusals),
        cmocka_unit_test(test_cli_orbit),
    };
    return cmocka_run_group_tests(tests, NULL, tu_teardown);
}
