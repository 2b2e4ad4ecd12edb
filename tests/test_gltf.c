/* glTF loading: every file is generated here (JSON + base64 / .bin / .glb), so the
 * expected world-space vertices are known exactly. No OpenCL needed. */
#include "testutil.h"
#include "model/model.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define PI 3.14159265358979323846

/* Declared in clscatter.h once public; repeated so that this file builds either way. */

/* ---------------------------------------------------------------- file builders */

typedef struct {
    unsigned char b[4096];
    size_t n;
} bin_t;

static size_t bin_add(bin_t *bin, const void *data, size_t len)
{
    while (bin->n % 4)  /* every bufferView starts 4-aligned */
        bin->b[bin->n++] = 0;
    size_t off = bin->n;
    assert_true(off + len <= sizeof bin->b);
    memcpy(bin->b + off, data, len);
    bin->n += len;
    return off;
}

enum { EMBEDDED, EXTERNAL, GLB };

static void put_u32(unsigned char *p, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        p[i] = (unsigned char)(v >> (8 * i));
}

/* Writes `body` (a glTF JSON object without its closing brace and without "buffers")
 * plus buffer 0 = bin, in the given container; returns the path (static). */
static const char *write_gltf(const char *name, const char *body, const bin_t *bin, int kind)
{
    static char path[4096];
    static char json[16384];
    char b64[8192];
    const char *ext = kind == GLB ? ".glb" : ".gltf";
    char fname[256];
    snprintf(fname, sizeof fname, "%s%s", name, ext);
    snprintf(path, sizeof path, "%s", tu_tmp(fname));

    if (kind == EMBEDDED) {
        tu_base64(bin->b, bin->n, b64);
        snprintf(json, sizeof json,
                 "%s,\"buffers\":[{\"byteLength\":%zu,"
                 "\"uri\":\"data:application/octet-stream;base64,%s\"}]}", body, bin->n, b64);
    } else if (kind == EXTERNAL) {
        char binname[256];
        snprintf(binname, sizeof binname, "%s.bin", name);
        assert_int_equal(tu_write_file(tu_tmp(binname), bin->b, bin->n), 0);
        /* tu_tmp prefixes the program name; the .gltf refers to the file next to it */
        const char *full = tu_tmp(binname), *slash = strrchr(full, '/');
        snprintf(json, sizeof json, "%s,\"buffers\":[{\"byteLength\":%zu,\"uri\":\"%s\"}]}",
                 body, bin->n, slash + 1);
    } else {
        snprintf(json, sizeof json, "%s,\"buffers\":[{\"byteLength\":%zu}]}", body, bin->n);
    }

    if (kind != GLB) {
        assert_int_equal(tu_write_file(path, json, strlen(json)), 0);
        return path;
    }
    size_t jl = strlen(json), jp = (jl + 3) & ~(size_t)3, bp = (bin->n + 3) & ~(size_t)3;
    size_t total = 12 + 8 + jp + 8 + bp;
    unsigned char *g = calloc(1, total);
    assert_non_null(g);
    memcpy(g, "glTF", 4);
    put_u32(g + 4, 2);
    put_u32(g + 8, (uint32_t)total);
    put_u32(g + 12, (uint32_t)jp);
    memcpy(g + 16, "JSON", 4);
    memset(g + 20, ' ', jp);
    memcpy(g + 20, json, jl);
    put_u32(g + 20 + jp, (uint32_t)bp);
    memcpy(g + 24 + jp, "BIN", 4);  /* "BIN\0" */
    memcpy(g + 28 + jp, bin->b, bin->n);
    assert_int_equal(tu_write_file(path, g, total), 0);
    free(g);
    return path;
}

/* A closed tetrahedron (0,0,0) (1,0,0) (0,1,0) (0,0,1) with uint16 indices, whose first
 * triangle is (0,0,0) (1,0,0) (0,1,0): accessors 0 = POSITION, 1 = indices, bufferViews 0
 * and 1. (A lone triangle is flat, and the loader refuses geometry with no inside.) */
static void one_tetra(bin_t *bin, size_t *pos_off, size_t *idx_off)
{
    const float p[12] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
    const uint16_t i[12] = {0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 2};
    *pos_off = bin_add(bin, p, sizeof p);
    *idx_off = bin_add(bin, i, sizeof i);
}

#define TRI_VIEWS_ACCESSORS                                                                \
    "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":48},"               \
    "{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":24}],"                                \
    "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":4,\"type\":\"VEC3\"," \
    "\"min\":[0,0,0],\"max\":[1,1,1]},"                                                      \
    "{\"bufferView\":1,\"componentType\":5123,\"count\":12,\"type\":\"SCALAR\"}]"

#define TRI_MESH(name) "{\"name\":\"" name "\",\"primitives\":[{\"attributes\":{\"POSITION\":0},\"indices\":1}]}"

static cls_scene *new_scene(void)
{
    cls_scene *s = NULL;
    tu_assert_ok(cls_scene_create(&s));
    return s;
}

static void expect_error(const char *path, const char *select, cls_status want, const char *needle)
{
    cls_scene *s = new_scene();
    cls_gltf_options o = {select};
    cls_status st = cls_scene_load_gltf(s, path, &o);
    if (st != want)
        fail_msg("%s: got %s (%s), expected %s", path, cls_status_string(st), cls_last_error(),
                 cls_status_string(want));
    const char *msg = cls_last_error();
    if (!strstr(msg, path))
        fail_msg("message does not name the file: %s", msg);
    if (needle && !strstr(msg, needle))
        fail_msg("message lacks '%s': %s", needle, msg);
    assert_int_equal(cls_scene_triangle_count(s), 0);  /* nothing half-added */
    cls_scene_destroy(s);
}

/* As the CLI goes: load, then (when it loads) fill with points. Expects status `want`;
 * a failure must name the file (a load failure) or contain `needle` (a mesh name, for
 * a failure of the points stage), and contain `needle` in any case. On success the
 * points must exist. Returns the scene's warnings (static copy). */
static const char *expect_pipeline(const char *path, cls_status want, const char *needle)
{
    static char warnings[4096];
    cls_scene *s = new_scene();
    cls_points *pts = NULL;
    cls_status st = cls_scene_load_gltf(s, path, NULL);
    int loaded = st == CLS_OK;
    if (loaded) {
        cls_points_options po = {0};
        po.spacing_rel = 0.1;
        st = cls_points_create(s, &po, &pts);
    }
    if (st != want)
        fail_msg("%s: got %s (%s), expected %s", path, cls_status_string(st), cls_last_error(),
                 cls_status_string(want));
    if (want != CLS_OK) {
        const char *msg = cls_last_error();
        if (!loaded && !strstr(msg, path))
            fail_msg("message does not name the file: %s", msg);
        if (needle && !strstr(msg, needle))
            fail_msg("message lacks '%s': %s", needle, msg);
        if (strchr(msg, '\n'))
            fail_msg("message is more than one line: %s", msg);
        if (!loaded)
            assert_int_equal(cls_scene_triangle_count(s), 0);
    } else {
        assert_true(cls_points_count(pts) > 0);
    }
    snprintf(warnings, sizeof warnings, "%s", cls_scene_warnings(s));
    cls_points_destroy(pts);
    cls_scene_destroy(s);
    return warnings;
}

#define HEAD "{\"asset\":{\"version\":\"2.0\"},"
#define ONE_NODE "\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"mesh\":0}],"

/* ---------------------------------------------------------------- tests */

static void test_hierarchy(void **state)
{
    (void)state;
    bin_t bin = {{0}, 0};
    size_t po, io;
    one_tetra(&bin, &po, &io);
    /* parent: T (1,2,3) * Rz(90 deg) * S 2; child matrix: translate (1,0,5), scale y 3 */
    char body[4096];
    snprintf(body, sizeof body,
             "{\"asset\":{\"version\":\"2.0\"},\"scene\":0,\"scenes\":[{\"nodes\":[0]}],"
             "\"nodes\":[{\"name\":\"parent\",\"children\":[1],\"translation\":[1,2,3],"
             "\"rotation\":[0,0,%.17g,%.17g],\"scale\":[2,2,2]},"
             "{\"name\":\"child\",\"mesh\":0,\"matrix\":[1,0,0,0, 0,3,0,0, 0,0,1,0, 1,0,5,1]}],"
             "\"meshes\":[" TRI_MESH("tri") "]," TRI_VIEWS_ACCESSORS,
             sqrt(0.5), sqrt(0.5), po, io);
    const char *path = write_gltf("hier", body, &bin, EMBEDDED);
    cls_scene *s = new_scene();
    tu_assert_ok(cls_scene_load_gltf(s, path, NULL));
    assert_int_equal(cls_scene_triangle_count(s), 4);
    assert_string_equal(cls_scene_warnings(s), "");
    /* child: (1,0,5) (2,0,5) (1,3,5); scale 2; Rz90 (x,y)->(-y,x); + (1,2,3) */
    const double want[9] = {1, 4, 13, 1, 6, 13, -5, 4, 13};
    for (int i = 0; i < 9; i++)
        tu_assert_near(s->tri[i], want[i], 1e-6, 0, "vertex", i);
    assert_int_equal(s->nmesh, 1);
    assert_string_equal(s->mesh[0].name, "tri");
    double lo[3], hi[3];
    cls_scene_bounds(s, lo, hi);
    tu_assert_near(lo[0], -5, 1e-6, 0, "lo", 0);
    tu_assert_near(hi[1], 6, 1e-6, 0, "hi", 1);
    assert_int_equal(cls_scene_camera(s, NULL), 0);
    assert_int_equal(cls_scene_sun(s, NULL), 0);
    assert_string_equal(cls_scene_camera_name(s), "");
    assert_string_equal(cls_scene_sun_name(s), "");
    cls_scene_destroy(s);
}

static void test_containers(void **state)
{
    (void)state;
    /* a folded quad (two triangles, not in one plane) placed by a translated node,
     * interleaved with a dummy attribute so that byteStride matters */
    bin_t bin = {{0}, 0};
    const float v[4 * 6] = {0, 0, 0, 9, 9, 9, 1, 0, 0, 9, 9, 9, 1, 1, 0, 9, 9, 9, 0, 1, 1, 9, 9, 9};
    const uint32_t idx[6] = {0, 1, 2, 0, 2, 3};
    size_t vo = bin_add(&bin, v, sizeof v), ioff = bin_add(&bin, idx, sizeof idx);
    char body[4096];
    snprintf(body, sizeof body,
             "{\"asset\":{\"version\":\"2.0\"},\"scenes\":[{\"nodes\":[0]}],"
             "\"nodes\":[{\"mesh\":0,\"translation\":[0.5,-2,7]}],"
             "\"meshes\":[{\"primitives\":[{\"attributes\":{\"POSITION\":0},\"indices\":1}]}],"
             "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":96,\"byteStride\":24},"
             "{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":24}],"
             "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":4,\"type\":\"VEC3\"},"
             "{\"bufferView\":1,\"componentType\":5125,\"count\":6,\"type\":\"SCALAR\"}]",
             vo, ioff);
    double first[18];
    for (int kind = EMBEDDED; kind <= GLB; kind++) {
        const char *path = write_gltf("containers", body, &bin, kind);
        cls_scene *s = new_scene();
        tu_assert_ok(cls_scene_load_gltf(s, path, NULL));
        assert_int_equal(cls_scene_triangle_count(s), 2);
        assert_string_equal(s->mesh[0].name, "mesh0");  /* neither mesh nor node named */
        if (kind == EMBEDDED) {
            memcpy(first, s->tri, sizeof first);
            const double want[9] = {0.5, -2, 7, 1.5, -2, 7, 1.5, -1, 7};
            for (int i = 0; i < 9; i++)
                tu_assert_near(first[i], want[i], 1e-12, 0, "vertex", i);
        } else {
            assert_memory_equal(first, s->tri, sizeof first);
        }
        cls_scene_destroy(s);
    }
}

static void test_modes_sparse_quantized(void **state)
{
    (void)state;
    /* 4 vertices as normalized SHORT (KHR_mesh_quantization), a sparse override of
     * vertex 3, drawn as a strip (mesh 0) and as a fan (mesh 1), plus a POINTS primitive */
    bin_t bin = {{0}, 0};
    const int16_t q[4 * 4] = {0, 0, 0, 0, 32767, 0, 0, 0, 0, 32767, 0, 0, 0, 0, 32767, 0};
    const uint8_t sidx[1] = {3};
    const float sval[3] = {1, 1, 0};
    size_t qo = bin_add(&bin, q, sizeof q), so = bin_add(&bin, sidx, 1), svo = bin_add(&bin, sval, 12);
    char body[4096];
    snprintf(body, sizeof body,
             "{\"asset\":{\"version\":\"2.0\"},\"extensionsUsed\":[\"KHR_mesh_quantization\"],"
             "\"extensionsRequired\":[\"KHR_mesh_quantization\"],\"scenes\":[{\"nodes\":[0,1]}],"
             "\"nodes\":[{\"mesh\":0},{\"mesh\":1,\"translation\":[10,0,0]}],"
             "\"meshes\":[{\"name\":\"strip\",\"primitives\":[{\"attributes\":{\"POSITION\":0},\"mode\":5},"
             "{\"attributes\":{\"POSITION\":0},\"mode\":0}]},"
             "{\"name\":\"fan\",\"primitives\":[{\"attributes\":{\"POSITION\":1},\"mode\":6}]}],"
             "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":32,\"byteStride\":8},"
             "{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":1},{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":12}],"
             "\"accessors\":[{\"bufferView\":0,\"componentType\":5122,\"normalized\":true,\"count\":4,\"type\":\"VEC3\"},"
             "{\"componentType\":5126,\"count\":4,\"type\":\"VEC3\",\"sparse\":{\"count\":1,"
             "\"indices\":{\"bufferView\":1,\"componentType\":5121},\"values\":{\"bufferView\":2}}}]",
             qo, so, svo);
    const char *path = write_gltf("modes", body, &bin, EMBEDDED);
    cls_scene *s = new_scene();
    tu_assert_ok(cls_scene_load_gltf(s, path, NULL));
    assert_int_equal(cls_scene_triangle_count(s), 4);
    /* strip (0,1,2), (1,3,2) (odd triangles keep the winding); vertex 3 is (0,0,1) */
    const double strip[18] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 0, 0, 0, 0, 1, 0, 1, 0};
    for (int i = 0; i < 18; i++)
        tu_assert_near(s->tri[i], strip[i], 1e-12, 0, "strip", i);
    /* fan over the sparse accessor: zeros except vertex 3 = (1,1,0); then +10 in x */
    const double fan[18] = {10, 0, 0, 10, 0, 0, 10, 0, 0, 10, 0, 0, 10, 0, 0, 11, 1, 0};
    for (int i = 0; i < 18; i++)
        tu_assert_near(s->tri[18 + i], fan[i], 1e-12, 0, "fan", i);
    /* the POINTS primitive is skipped with a warning naming the file and the primitive */
    const char *w = cls_scene_warnings(s);
    if (!strstr(w, path) || !strstr(w, "mesh 0 'strip' primitive 1 is POINTS"))
        fail_msg("warnings: %s", w);
    cls_scene_destroy(s);
}

static void test_camera_and_sun(void **state)
{
    (void)state;
    bin_t bin = {{0}, 0};
    size_t po, io;
    one_tetra(&bin, &po, &io);
    char body[4096];
    snprintf(body, sizeof body,
             "{\"asset\":{\"version\":\"2.0\"},\"extensionsUsed\":[\"KHR_lights_punctual\"],"
             "\"extensions\":{\"KHR_lights_punctual\":{\"lights\":["
             "{\"type\":\"point\",\"intensity\":50},"
             "{\"type\":\"directional\",\"color\":[1,0.9,0.8],\"intensity\":3},"
             "{\"type\":\"directional\"}]}},"
             "\"scenes\":[{\"nodes\":[0,1,2,3,4]}],"
             "\"cameras\":[{\"type\":\"perspective\",\"perspective\":{\"yfov\":0.8,\"znear\":0.1}}],"
             "\"nodes\":[{\"mesh\":0},"
             "{\"name\":\"cam\",\"camera\":0,\"translation\":[0,1,10]},"
             "{\"extensions\":{\"KHR_lights_punctual\":{\"light\":0}}},"
             "{\"name\":\"sun\",\"rotation\":[%.17g,0,0,%.17g],"
             "\"extensions\":{\"KHR_lights_punctual\":{\"light\":1}}},"
             "{\"extensions\":{\"KHR_lights_punctual\":{\"light\":2}}}],"
             "\"meshes\":[" TRI_MESH("tri") "]," TRI_VIEWS_ACCESSORS,
             -sqrt(0.5), sqrt(0.5), po, io);
    const char *path = write_gltf("camsun", body, &bin, GLB);
    cls_scene *s = new_scene();
    tu_assert_ok(cls_scene_load_gltf(s, path, NULL));
    cls_camera c;
    cls_sun sun;
    assert_int_equal(cls_scene_camera(s, &c), 1);
    assert_int_equal(cls_scene_sun(s, &sun), 1);
    const double eye[3] = {0, 1, 10}, target[3] = {0, 1, 9}, up[3] = {0, 1, 0};
    for (int k = 0; k < 3; k++) {
        tu_assert_near(c.eye[k], eye[k], 1e-9, 0, "eye", k);
        tu_assert_near(c.target[k], target[k], 1e-9, 0, "target", k);
        tu_assert_near(c.up[k], up[k], 1e-9, 0, "up", k);
    }
    tu_assert_near(c.yfov_deg, 0.8 * 180 / PI, 1e-9, 0, "yfov", 0);
    /* Rx(-90 deg) turns the light's -Z into -Y: straight down */
    const double dir[3] = {0, -1, 0}, col[3] = {1, 0.9, 0.8};
    for (int k = 0; k < 3; k++) {
        tu_assert_near(sun.direction[k], dir[k], 1e-9, 0, "sun.direction", k);
        tu_assert_near(sun.color[k], col[k], 1e-9, 0, "sun.color", k);
    }
    /* 3 lux, glTF's unit, is a dim sun: the load says how dim and what shows it */
    tu_assert_near(sun.intensity, 3 / CLS_SUN_UNIT_LUX, 1e-12, 0, "sun.intensity", 0);
    const char *w = cls_scene_warnings(s);
    if (!strstr(w, "lights[1]: 3 lux (0.00439 W/m2 in Blender's units) is 0.000549 x the renderer's sun of 5464 lux: "
                   "the image is black at the default exposure 8; an exposure of about 1.46e+04 shows it"))
        fail_msg("warnings: %s", w);
    /* neither has a name of its own: their nodes' names stand for them */
    assert_string_equal(cls_scene_camera_name(s), "cam");
    assert_string_equal(cls_scene_sun_name(s), "sun");
    cls_scene_destroy(s);
}

static void test_select(void **state)
{
    (void)state;
    bin_t bin = {{0}, 0};
    size_t po, io;
    one_tetra(&bin, &po, &io);
    /* nodeA -> mesh "cloudA"; nodeB -> mesh "rock", child nodeC -> unnamed mesh 2 */
    char body[4096];
    snprintf(body, sizeof body,
             "{\"asset\":{\"version\":\"2.0\"},\"scenes\":[{\"nodes\":[0,1]}],"
             "\"nodes\":[{\"name\":\"nodeA\",\"mesh\":0},{\"name\":\"nodeB\",\"mesh\":1,\"children\":[2]},"
             "{\"name\":\"nodeC\",\"mesh\":2,\"translation\":[0,0,1]}],"
             "\"meshes\":[" TRI_MESH("cloudA") "," TRI_MESH("rock") ","
             "{\"primitives\":[{\"attributes\":{\"POSITION\":0},\"indices\":1}]}]," TRI_VIEWS_ACCESSORS,
             po, io);
    const char *path = write_gltf("select", body, &bin, EMBEDDED);
    static const struct {
        const char *select;
        size_t n;
        const char *first;
    } cases[] = {{NULL, 1, "cloudA"} /* the default rule: only the mesh named cloud */,
                 {"cloudA", 1, "cloudA"}, {"rock", 1, "rock"},
                 {"nodeB", 2, "rock"}, {" nodeC , cloudA", 2, "cloudA"}};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        cls_scene *s = new_scene();
        cls_gltf_options o = {cases[i].select};
        tu_assert_ok(cls_scene_load_gltf(s, path, &o));
        if (s->nmesh != cases[i].n)
            fail_msg("select '%s': %zu meshes, expected %zu", cases[i].select, s->nmesh, cases[i].n);
        assert_string_equal(s->mesh[0].name, cases[i].first);
        cls_scene_destroy(s);
    }
    {   /* the unnamed mesh takes its node's name */
        cls_scene *s = new_scene();
        cls_gltf_options o = {"nodeC"};
        tu_assert_ok(cls_scene_load_gltf(s, path, &o));
        assert_string_equal(s->mesh[0].name, "nodeC");
        tu_assert_near(s->tri[2], 1.0, 0, 0, "z", 2);
        cls_scene_destroy(s);
    }
    expect_error(path, "nothing,nowhere", CLS_ERROR_EMPTY_SCENE, "nothing,nowhere");
    expect_error(path, "nothing", CLS_ERROR_EMPTY_SCENE, "nodeB");  /* lists the names */
}

/* Two tetrahedra, mesh 0 at the origin and mesh 1 moved by x + 5, with the
 * mesh names, node names and mesh/material extras given; loads it without a
 * selection and returns the scene. */
static cls_scene *load_two(const char *name, const char *m0, const char *m1, const char *n0,
                           const char *n1, const char *x0, const char *x1, const char *materials)
{
    bin_t bin = {{0}, 0};
    size_t po, io;
    one_tetra(&bin, &po, &io);
    char body[8192];
    snprintf(body, sizeof body,
             HEAD "\"scenes\":[{\"nodes\":[0,1]}],"
             "\"nodes\":[{\"name\":\"%s\",\"mesh\":0},{\"name\":\"%s\",\"mesh\":1,\"translation\":[5,0,0]}],"
             "\"meshes\":[{\"name\":\"%s\"%s,\"primitives\":[{\"attributes\":{\"POSITION\":0},\"indices\":1%s}]},"
             "{\"name\":\"%s\"%s,\"primitives\":[{\"attributes\":{\"POSITION\":0},\"indices\":1%s}]}],"
             "%s" TRI_VIEWS_ACCESSORS,
             n0, n1, m0, x0, materials ? ",\"material\":0" : "", m1, x1,
             materials ? ",\"material\":1" : "", materials ? materials : "", po, io);
    const char *path = write_gltf(name, body, &bin, EMBEDDED);
    cls_scene *s = new_scene();
    tu_assert_ok(cls_scene_load_gltf(s, path, NULL));
    return s;
}

#define CLOUD_FALSE ",\"extras\":{\"clscatter\":{\"cloud\":false}}"
#define CLOUD_TRUE ",\"extras\":{\"clscatter\":{\"cloud\":true}}"

/* The default rule for files with several meshes: only what is marked cloud
 * (by name or extras) becomes cloud, and the rest is not even kept. */
static void test_default_cloud_rule(void **state)
{
    (void)state;
    /* "cloud" and "ground": only the cloud, 4 triangles at the origin */
    cls_scene *s = load_two("rule1", "cloud", "ground", "", "", "", "", NULL);
    assert_int_equal(s->nmesh, 1);
    assert_string_equal(s->mesh[0].name, "cloud");
    assert_int_equal(cls_scene_triangle_count(s), 4);
    double lo[3], hi[3];
    cls_scene_bounds(s, lo, hi);
    tu_assert_near(hi[0], 1, 0, 0, "x extent without the ground", 0);
    assert_string_equal(cls_scene_left_out(s),
                        "ground\tnot named cloud (other meshes of the file are marked cloud)");
    cls_points *pts;
    cls_points_options po = {0};
    po.spacing_rel = 0.1;
    tu_assert_ok(cls_points_create(s, &po, &pts));
    cls_points_stats ps;
    tu_assert_ok(cls_points_get_stats(pts, &ps));
    assert_int_equal(ps.meshes, 1);
    cls_points_mesh_stats ms;
    tu_assert_ok(cls_points_get_mesh_stats(pts, 0, &ms));
    assert_string_equal(ms.name, "cloud");
    assert_int_equal(ms.points, cls_points_count(pts));
    cls_points_destroy(pts);
    cls_scene_destroy(s);

    /* neither named cloud: both, each with its points */
    s = load_two("rule2", "a", "b", "", "", "", "", NULL);
    assert_int_equal(s->nmesh, 2);
    assert_int_equal(cls_scene_triangle_count(s), 8);
    assert_string_equal(cls_scene_left_out(s), "");
    po.spacing_rel = 0; /* automatic: the tetrahedra's thickness sets it */
    tu_assert_ok(cls_points_create(s, &po, &pts));
    tu_assert_ok(cls_points_get_stats(pts, &ps));
    assert_int_equal(ps.meshes, 2);
    size_t sum = 0;
    for (size_t i = 0; i < 2; i++) {
        tu_assert_ok(cls_points_get_mesh_stats(pts, i, &ms));
        assert_true(ms.points > 0);
        sum += ms.points;
    }
    assert_int_equal(sum, cls_points_count(pts));
    cls_points_destroy(pts);
    cls_scene_destroy(s);

    /* extras false excludes, even a mesh named cloud */
    s = load_two("rule3", "a", "cloudy", "", "", "", CLOUD_FALSE, NULL);
    assert_int_equal(s->nmesh, 1);
    assert_string_equal(s->mesh[0].name, "a");
    assert_string_equal(cls_scene_left_out(s), "cloudy\textras clscatter.cloud is false");
    cls_scene_destroy(s);

    /* the node's name counts too (any case) */
    s = load_two("rule4", "m0", "m1", "floor", "My_CLOUD_01", "", "", NULL);
    assert_int_equal(s->nmesh, 1);
    assert_string_equal(s->mesh[0].name, "m1");
    cls_scene_destroy(s);

    /* a material's extras mark its mesh */
    s = load_two("rule5", "a", "b", "", "", "", "",
                 "\"materials\":[{\"name\":\"grass\"},{\"name\":\"vapour\"" CLOUD_TRUE "}],");
    assert_int_equal(s->nmesh, 1);
    assert_string_equal(s->mesh[0].name, "b");
    cls_scene_destroy(s);

    /* a mesh's extras true marks it as a name would */
    s = load_two("rule6", "a", "b", "", "", CLOUD_TRUE, "", NULL);
    assert_int_equal(s->nmesh, 1);
    assert_string_equal(s->mesh[0].name, "a");
    cls_scene_destroy(s);

    /* --select still decides alone */
    {
        char body[4096];
        size_t po2, io2;
        bin_t b2 = {{0}, 0};
        one_tetra(&b2, &po2, &io2);
        snprintf(body, sizeof body,
                 HEAD "\"scenes\":[{\"nodes\":[0,1]}],\"nodes\":[{\"mesh\":0},{\"mesh\":1}],"
                 "\"meshes\":[" TRI_MESH("cloud") "," TRI_MESH("ground") "]," TRI_VIEWS_ACCESSORS,
                 po2, io2);
        const char *path = write_gltf("rule7", body, &b2, EMBEDDED);
        s = new_scene();
        cls_gltf_options o = {"ground"};
        tu_assert_ok(cls_scene_load_gltf(s, path, &o));
        assert_int_equal(s->nmesh, 1);
        assert_string_equal(s->mesh[0].name, "ground");
        assert_string_equal(cls_scene_left_out(s), "cloud\tnot in the selection (select)");
        cls_scene_destroy(s);
    }

    /* every mesh excluded: a clear error */
    {
        bin_t b3 = {{0}, 0};
        size_t po3, io3;
        one_tetra(&b3, &po3, &io3);
        char body[4096];
        snprintf(body, sizeof body,
                 HEAD ONE_NODE "\"meshes\":[{\"name\":\"m\"" CLOUD_FALSE
                 ",\"primitives\":[{\"attributes\":{\"POSITION\":0},\"indices\":1}]}],"
                 TRI_VIEWS_ACCESSORS, po3, io3);
        expect_error(write_gltf("rule8", body, &b3, EMBEDDED), NULL, CLS_ERROR_EMPTY_SCENE,
                     "every mesh is left out");
    }
}

static void test_errors(void **state)
{
    (void)state;
    char body[4096];
    bin_t bin = {{0}, 0};
    size_t po, io;
    one_tetra(&bin, &po, &io);

    expect_error(tu_tmp("does-not-exist.gltf"), NULL, CLS_ERROR_IO, "cannot open");

    /* an index past the 3 vertices */
    bin_t bad = bin;
    const uint16_t badidx[3] = {0, 1, 7};
    memcpy(bad.b + io, badidx, sizeof badidx);
    snprintf(body, sizeof body,
             "{\"asset\":{\"version\":\"2.0\"},\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"mesh\":0}],"
             "\"meshes\":[" TRI_MESH("tri") "]," TRI_VIEWS_ACCESSORS, po, io);
    expect_error(write_gltf("badindex", body, &bad, EMBEDDED), NULL, CLS_ERROR_GLTF,
                 "index 7 out of range (4 vertices)");

    /* a NaN coordinate */
    bad = bin;
    const float nan = NAN;
    memcpy(bad.b + po + 4, &nan, 4);
    expect_error(write_gltf("nan", body, &bad, EXTERNAL), NULL, CLS_ERROR_GLTF, "non-finite");

    /* an unsupported required extension */
    snprintf(body, sizeof body,
             "{\"asset\":{\"version\":\"2.0\"},\"extensionsUsed\":[\"KHR_draco_mesh_compression\"],"
             "\"extensionsRequired\":[\"KHR_draco_mesh_compression\"],"
             "\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"mesh\":0}],"
             "\"meshes\":[" TRI_MESH("tri") "]," TRI_VIEWS_ACCESSORS, po, io);
    expect_error(write_gltf("draco", body, &bin, GLB), NULL, CLS_ERROR_UNSUPPORTED,
                 "KHR_draco_mesh_compression");

    /* only points: no triangles */
    snprintf(body, sizeof body,
             "{\"asset\":{\"version\":\"2.0\"},\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"mesh\":0}],"
             "\"meshes\":[{\"primitives\":[{\"attributes\":{\"POSITION\":0},\"mode\":0}]}],"
             TRI_VIEWS_ACCESSORS, po, io);
    expect_error(write_gltf("points", body, &bin, EMBEDDED), NULL, CLS_ERROR_EMPTY_SCENE,
                 "no triangle geometry");

    /* a node cycle: 0 -> 1 -> 0 */
    snprintf(body, sizeof body,
             "{\"asset\":{\"version\":\"2.0\"},\"scenes\":[{\"nodes\":[0]}],"
             "\"nodes\":[{\"mesh\":0,\"children\":[1]},{\"children\":[0]}],"
             "\"meshes\":[" TRI_MESH("tri") "]," TRI_VIEWS_ACCESSORS, po, io);
    expect_error(write_gltf("cycle", body, &bin, EMBEDDED), NULL, CLS_ERROR_GLTF, "cycle");

    /* an accessor reading past its bufferView */
    snprintf(body, sizeof body,
             "{\"asset\":{\"version\":\"2.0\"},\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"mesh\":0}],"
             "\"meshes\":[" TRI_MESH("tri") "],"
             "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":48},"
             "{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":24}],"
             "\"accessors\":[{\"bufferView\":0,\"byteOffset\":4,\"componentType\":5126,\"count\":4,\"type\":\"VEC3\"},"
             "{\"bufferView\":1,\"componentType\":5123,\"count\":12,\"type\":\"SCALAR\"}]", po, io);
    expect_error(write_gltf("oob", body, &bin, EMBEDDED), NULL, CLS_ERROR_GLTF, "accessor 0");

    /* a truncated .glb */
    snprintf(body, sizeof body,
             "{\"asset\":{\"version\":\"2.0\"},\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"mesh\":0}],"
             "\"meshes\":[" TRI_MESH("tri") "]," TRI_VIEWS_ACCESSORS, po, io);
    const char *glb = write_gltf("full", body, &bin, GLB);
    cls_scene *s = new_scene();
    tu_assert_ok(cls_scene_load_gltf(s, glb, NULL));  /* the complete file loads */
    cls_scene_destroy(s);
    FILE *f = fopen(glb, "rb");
    assert_non_null(f);
    unsigned char buf[8192];
    size_t n = fread(buf, 1, sizeof buf, f);
    fclose(f);
    const char *cut = tu_tmp("truncated.glb");
    assert_int_equal(tu_write_file(cut, buf, n - 20), 0);
    expect_error(cut, NULL, CLS_ERROR_GLTF, NULL);
    assert_int_equal(tu_write_file(cut, buf, 10), 0);
    expect_error(cut, NULL, CLS_ERROR_GLTF, NULL);
}

static void test_add_triangles(void **state)
{
    (void)state;
    cls_scene *s = new_scene();
    const float xyz[9] = {0, 0, 0, 1, 0, 0, 0, 2, -1};
    const uint32_t ok[3] = {0, 1, 2}, bad[3] = {0, 1, 3};
    assert_int_equal(cls_scene_add_triangles(s, "t", xyz, 3, bad, 3), CLS_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(cls_last_error(), "index 3"));
    assert_int_equal(cls_scene_add_triangles(s, "t", xyz, 3, ok, 2), CLS_ERROR_INVALID_ARGUMENT);
    assert_int_equal(cls_scene_triangle_count(s), 0);
    double lo[3], hi[3];
    cls_scene_bounds(s, lo, hi);
    assert_true(lo[0] == 0 && hi[2] == 0);
    tu_assert_ok(cls_scene_add_triangles(s, "t", xyz, 3, ok, 3));
    assert_int_equal(cls_scene_triangle_count(s), 1);
    cls_scene_bounds(s, lo, hi);
    tu_assert_near(lo[2], -1, 0, 0, "lo", 2);
    tu_assert_near(hi[1], 2, 0, 0, "hi", 1);
    const float inf[9] = {0, 0, 0, INFINITY, 0, 0, 0, 1, 0};
    assert_int_equal(cls_scene_add_triangles(s, "inf", inf, 3, ok, 3), CLS_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(cls_last_error(), "inf"));
    assert_int_equal(cls_scene_triangle_count(s), 1);
    cls_scene_destroy(s);
    cls_scene_destroy(NULL);
    assert_string_equal(cls_cl_error_name(-5), "CL_OUT_OF_RESOURCES");
    assert_string_equal(cls_cl_error_name(-1001), "CL_PLATFORM_NOT_FOUND_KHR");
    assert_string_equal(cls_cl_error_name(12345), "CL_UNKNOWN_ERROR");
}


static void test_non_finite(void **state)
{
    (void)state;
    bin_t bin = {{0}, 0};
    size_t po, io;
    one_tetra(&bin, &po, &io);
    char body[4096];
    snprintf(body, sizeof body, HEAD ONE_NODE "\"meshes\":[" TRI_MESH("tri") "]," TRI_VIEWS_ACCESSORS, po, io);
    const float bad[3] = {NAN, INFINITY, -INFINITY};
    const char *const names[3] = {"pos-nan", "pos-inf", "pos-neginf"};
    for (int k = 0; k < 3; k++) {
        bin_t b = bin;
        memcpy(b.b + po + 2 * 12 + 4 * (size_t)k, &bad[k], 4);  /* vertex 2, component k */
        expect_pipeline(write_gltf(names[k], body, &b, k == 1 ? GLB : EMBEDDED), CLS_ERROR_GLTF,
                        "mesh 0 'tri' primitive 0: non-finite POSITION at vertex 2");
    }
    /* finite data, but the node transforms overflow to infinity */
    snprintf(body, sizeof body,
             HEAD "\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"scale\":[1e300,1e300,1e300],\"children\":[1]},"
             "{\"mesh\":0,\"scale\":[1e300,1e300,1e300]}],\"meshes\":[" TRI_MESH("tri") "]," TRI_VIEWS_ACCESSORS,
             po, io);
    expect_pipeline(write_gltf("world-inf", body, &bin, EMBEDDED), CLS_ERROR_GLTF,
                    "non-finite world position (transform of node 1)");
    /* JSON has no infinity: an overflowing literal is refused as such */
    const char *lit = tu_tmp("literal-inf.gltf");
    const char *json = HEAD "\"nodes\":[{\"translation\":[1e309,0,0]}]}";
    assert_int_equal(tu_write_file(lit, json, strlen(json)), 0);
    expect_pipeline(lit, CLS_ERROR_GLTF, "1e309");
}

static void test_bad_indices(void **state)
{
    (void)state;
    bin_t bin = {{0}, 0};
    size_t po, io;
    one_tetra(&bin, &po, &io);
    char body[4096];
    /* uint32 indices, one of them 0xffffffff */
    const uint32_t idx32[12] = {0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 0xffffffffu};
    size_t i32 = bin_add(&bin, idx32, sizeof idx32);
    snprintf(body, sizeof body,
             HEAD ONE_NODE "\"meshes\":[" TRI_MESH("big") "],"
             "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":48},"
             "{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":48}],"
             "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":4,\"type\":\"VEC3\"},"
             "{\"bufferView\":1,\"componentType\":5125,\"count\":12,\"type\":\"SCALAR\"}]", po, i32);
    expect_pipeline(write_gltf("index-huge", body, &bin, GLB), CLS_ERROR_GLTF,
                    "index 4294967295 out of range (4 vertices) at position 11");
    /* 256 vertices and a uint8 index 255: in range, but the forbidden restart value */
    bin_t b2 = {{0}, 0};
    float p256[256 * 3] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
    const uint8_t idx8[12] = {0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 255};
    size_t p2 = bin_add(&b2, p256, sizeof p256), i8 = bin_add(&b2, idx8, sizeof idx8);
    snprintf(body, sizeof body,
             HEAD ONE_NODE "\"meshes\":[" TRI_MESH("restart") "],"
             "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":3072},"
             "{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":12}],"
             "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":256,\"type\":\"VEC3\"},"
             "{\"bufferView\":1,\"componentType\":5121,\"count\":12,\"type\":\"SCALAR\"}]", p2, i8);
    expect_pipeline(write_gltf("index-restart", body, &b2, EXTERNAL), CLS_ERROR_GLTF,
                    "index 255 at position 11 is the primitive-restart value");
}

/* Writes a 4-vertex mesh with the tetrahedron's indices and the given positions. */
static const char *write_positions(const char *name, const float p[12], const char *extra_index_json,
                                   int kind)
{
    bin_t bin = {{0}, 0};
    const uint16_t idx[15] = {0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 2, 3, 3, 3};
    size_t po = bin_add(&bin, p, 48), io = bin_add(&bin, idx, sizeof idx);
    char body[4096];
    snprintf(body, sizeof body,
             HEAD ONE_NODE "\"meshes\":[" TRI_MESH("shape") "],"
             "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":48},"
             "{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":30}],"
             "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":4,\"type\":\"VEC3\"},"
             "{\"bufferView\":1,\"componentType\":5123,%s,\"type\":\"SCALAR\"}]",
             po, io, extra_index_json);
    return write_gltf(name, body, &bin, kind);
}

static void test_no_volume(void **state)
{
    (void)state;
    /* every triangle of zero area: all four vertices on one line */
    const float line[12] = {0, 0, 0, 1, 0, 0, 2, 0, 0, 3, 0, 0};
    expect_pipeline(write_positions("zero-area", line, "\"count\":12", EMBEDDED), CLS_ERROR_EMPTY_SCENE,
                    "all 4 triangles have zero area");
    /* all four vertices at one point */
    const float point[12] = {2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2};
    expect_pipeline(write_positions("one-point", point, "\"count\":12", GLB), CLS_ERROR_EMPTY_SCENE,
                    "zero area");
    /* a tilted plane: non-zero area, but no inside */
    const float plane[12] = {0, 0, 0, 1, 0, 1, 0, 1, 0, 1, 1, 1};
    expect_pipeline(write_positions("flat", plane, "\"count\":12", EMBEDDED), CLS_ERROR_EMPTY_SCENE,
                    "all 4 triangles lie in one plane");
    /* the tetrahedron plus one zero-area triangle (3,3,3): loads and fills */
    const float tet[12] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
    const char *w = expect_pipeline(write_positions("tet-plus-degenerate", tet, "\"count\":15", EXTERNAL),
                                    CLS_OK, NULL);
    assert_string_equal(w, "");
    /* 14 indices: 4 whole triangles and 2 left over, which are ignored with a warning */
    w = expect_pipeline(write_positions("leftover", tet, "\"count\":14", EMBEDDED), CLS_OK, NULL);
    if (!strstr(w, "14 vertices do not make whole triangles; the last 2 ignored"))
        fail_msg("warnings: %s", w);
}

static void test_empty_meshes(void **state)
{
    (void)state;
    bin_t bin = {{0}, 0};
    size_t po, io;
    one_tetra(&bin, &po, &io);
    char body[4096];
    /* mesh 'good' (the tetrahedron) and a broken mesh 'empty', in a file each alone
     * and together: alone the file has nothing to fill, together it loads and warns */
    static const struct {
        const char *name, *mesh, *accessor, *alone;
    } cases[] = {
        {"count0", "{\"name\":\"empty\",\"primitives\":[{\"attributes\":{\"POSITION\":2}}]}",
         ",{\"bufferView\":0,\"componentType\":5126,\"count\":0,\"type\":\"VEC3\"}",
         "mesh 1 'empty' primitive 0: POSITION accessor 2 has count 0"},
        {"index-count0", "{\"name\":\"empty\",\"primitives\":[{\"attributes\":{\"POSITION\":0},\"indices\":2}]}",
         ",{\"bufferView\":1,\"componentType\":5123,\"count\":0,\"type\":\"SCALAR\"}",
         "mesh 1 'empty' primitive 0: indices accessor 2 has count 0"},
        {"no-primitives", "{\"name\":\"empty\",\"primitives\":[]}", "", "mesh 1 'empty' has no primitives"},
        {"primitives-absent", "{\"name\":\"empty\"}", "", "mesh 1 'empty' has no primitives"},
        {"no-position", "{\"name\":\"empty\",\"primitives\":[{\"attributes\":{\"NORMAL\":0}}]}", "",
         "mesh 1 'empty' primitive 0 has no POSITION attribute"},
        {"lines", "{\"name\":\"empty\",\"primitives\":[{\"attributes\":{\"POSITION\":0},\"mode\":1}]}", "",
         "mesh 1 'empty' primitive 0 is LINES"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char name[64];
        /* alone: node 0 instances mesh 1 only */
        snprintf(body, sizeof body,
                 HEAD "\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"mesh\":1}],\"meshes\":[" TRI_MESH("good") ",%s],"
                 "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":48},"
                 "{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":24}],"
                 "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":4,\"type\":\"VEC3\"},"
                 "{\"bufferView\":1,\"componentType\":5123,\"count\":12,\"type\":\"SCALAR\"}%s]",
                 cases[i].mesh, po, io, cases[i].accessor);
        snprintf(name, sizeof name, "%s-alone", cases[i].name);
        expect_pipeline(write_gltf(name, body, &bin, EMBEDDED), CLS_ERROR_EMPTY_SCENE, cases[i].alone);
        /* with the good mesh */
        snprintf(body, sizeof body,
                 HEAD "\"scenes\":[{\"nodes\":[0,1]}],\"nodes\":[{\"mesh\":0},{\"mesh\":1}],\"meshes\":["
                 TRI_MESH("good") ",%s],"
                 "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":48},"
                 "{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":24}],"
                 "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":4,\"type\":\"VEC3\"},"
                 "{\"bufferView\":1,\"componentType\":5123,\"count\":12,\"type\":\"SCALAR\"}%s]",
                 cases[i].mesh, po, io, cases[i].accessor);
        snprintf(name, sizeof name, "%s-with-good", cases[i].name);
        const char *path = write_gltf(name, body, &bin, GLB);
        const char *w = expect_pipeline(path, CLS_OK, NULL);
        if (!strstr(w, path) || !strstr(w, cases[i].alone))
            fail_msg("%s: warnings lack '%s': %s", name, cases[i].alone, w);
    }
    /* a file with no meshes at all */
    const char *none = tu_tmp("no-meshes.gltf");
    const char *json = HEAD "\"nodes\":[{\"name\":\"n\"}]}";
    assert_int_equal(tu_write_file(none, json, strlen(json)), 0);
    expect_pipeline(none, CLS_ERROR_EMPTY_SCENE, "no triangle geometry: the file has no meshes");
}

/* Values that tinygltf 2.7 replaced by defaults without a word (wrong geometry). */
static void test_strict_values(void **state)
{
    (void)state;
    bin_t bin = {{0}, 0};
    size_t po, io;
    one_tetra(&bin, &po, &io);
    char body[4096];
    static const struct {
        const char *name, *nodes, *views, *accessors, *needle;
    } cases[] = {
        {"neg-offset", "[{\"mesh\":0}]", "{\"buffer\":0,\"byteOffset\":-12,\"byteLength\":48}", "",
         "bufferView 0: byteOffset -12 is negative"},
        {"mesh-2p32", "[{\"mesh\":4294967296}]", "{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":48}", "",
         "node 0: mesh 4294967296 out of range (1 meshes)"},
        {"frac-offset", "[{\"mesh\":0}]", "{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":48}",
         ",\"byteOffset\":1.5", "POSITION accessor 0: byteOffset 1.5 is not a non-negative integer"},
        {"bad-child", "[{\"children\":[1,\"x\"]},{\"mesh\":0}]",
         "{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":48}", "", "node 0: children[1] is \"x\""},
        {"string-count", "[{\"mesh\":0}]", "{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":48}",
         ",\"count\":\"4\"", "count is a string, not an integer"},
        {"two-parents", "[{\"children\":[2]},{\"children\":[2]},{\"mesh\":0}]",
         "{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":48}", "", "node 2 is reached twice"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char views[256], roots[64];
        snprintf(views, sizeof views, cases[i].views, po);
        snprintf(roots, sizeof roots, "%s", strstr(cases[i].nodes, "children") ? "[0,1]" : "[0]");
        if (!strcmp(cases[i].name, "bad-child"))
            snprintf(roots, sizeof roots, "[0]");
        snprintf(body, sizeof body,
                 HEAD "\"scenes\":[{\"nodes\":%s}],\"nodes\":%s,\"meshes\":[" TRI_MESH("tri") "],"
                 "\"bufferViews\":[%s,{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":24}],"
                 "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"type\":\"VEC3\"%s%s},"
                 "{\"bufferView\":1,\"componentType\":5123,\"count\":12,\"type\":\"SCALAR\"}]",
                 roots, cases[i].nodes, views, io, cases[i].accessors,
                 strstr(cases[i].accessors, "count") ? "" : ",\"count\":4");
        expect_pipeline(write_gltf(cases[i].name, body, &bin, EMBEDDED), CLS_ERROR_GLTF, cases[i].needle);
    }
}

static void test_glb_container(void **state)
{
    (void)state;
    bin_t bin = {{0}, 0};
    size_t po, io;
    one_tetra(&bin, &po, &io);
    char body[4096];
    snprintf(body, sizeof body, HEAD ONE_NODE "\"meshes\":[" TRI_MESH("tri") "]," TRI_VIEWS_ACCESSORS, po, io);
    const char *glb = write_gltf("container", body, &bin, GLB);
    unsigned char buf[8192];
    FILE *f = fopen(glb, "rb");
    assert_non_null(f);
    size_t n = fread(buf, 1, sizeof buf - 16, f);
    fclose(f);
    const uint32_t jlen = (uint32_t)buf[12] | (uint32_t)buf[13] << 8 | (uint32_t)buf[14] << 16 | (uint32_t)buf[15] << 24;

    /* trailing bytes after the declared end: loaded, with a warning */
    const char *p = tu_tmp("trailing.glb");
    memcpy(buf + n, "12345", 5);
    assert_int_equal(tu_write_file(p, buf, n + 5), 0);
    const char *w = expect_pipeline(p, CLS_OK, NULL);
    if (!strstr(w, "5 bytes after the end of the GLB"))
        fail_msg("warnings: %s", w);

    /* the JSON chunk alone (buffer 0 then has no data) */
    unsigned char cut[8192];
    memcpy(cut, buf, 20 + jlen);
    put_u32(cut + 8, 20 + jlen);
    p = tu_tmp("no-bin.glb");
    assert_int_equal(tu_write_file(p, cut, 20 + jlen), 0);
    expect_pipeline(p, CLS_ERROR_GLTF, "buffer 0 refers to the GLB's BIN chunk, but the file has none");

    /* the BIN chunk first */
    memcpy(cut, buf, n);
    memcpy(cut + 16, "BIN", 4);
    p = tu_tmp("bin-first.glb");
    assert_int_equal(tu_write_file(p, cut, n), 0);
    expect_pipeline(p, CLS_ERROR_GLTF, "the first GLB chunk is BIN");

    /* a header that declares more than the file has */
    memcpy(cut, buf, n);
    put_u32(cut + 8, (uint32_t)n + 100);
    p = tu_tmp("short.glb");
    assert_int_equal(tu_write_file(p, cut, n), 0);
    expect_pipeline(p, CLS_ERROR_GLTF, "truncated GLB");

    /* GLB version 1 */
    memcpy(cut, buf, n);
    put_u32(cut + 4, 1);
    p = tu_tmp("v1.glb");
    assert_int_equal(tu_write_file(p, cut, n), 0);
    expect_pipeline(p, CLS_ERROR_UNSUPPORTED, "GLB version 1");
}

static void test_warnings(void **state)
{
    (void)state;
    assert_string_equal(cls_scene_warnings(NULL), "");
    bin_t bin = {{0}, 0};
    size_t po, io;
    one_tetra(&bin, &po, &io);
    char body[4096];
    /* a camera without a valid yfov: ignored with a warning, the geometry loads */
    snprintf(body, sizeof body,
             HEAD "\"scenes\":[{\"nodes\":[0,1]}],\"cameras\":[{\"type\":\"perspective\",\"perspective\":{\"yfov\":0}}],"
             "\"nodes\":[{\"mesh\":0},{\"camera\":0}],\"meshes\":[" TRI_MESH("tri") "]," TRI_VIEWS_ACCESSORS, po, io);
    char cam[4096];  /* write_gltf returns a static buffer */
    snprintf(cam, sizeof cam, "%s", write_gltf("badcam", body, &bin, EMBEDDED));
    snprintf(body, sizeof body,
             HEAD "\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"mesh\":0}],\"meshes\":[{\"name\":\"m\",\"primitives\":["
             "{\"attributes\":{\"POSITION\":0},\"indices\":1},{\"attributes\":{\"POSITION\":0},\"mode\":0}]}],"
             TRI_VIEWS_ACCESSORS, po, io);
    char pts_path[4096];
    snprintf(pts_path, sizeof pts_path, "%s", write_gltf("withpoints", body, &bin, GLB));
    cls_scene *s = new_scene();
    tu_assert_ok(cls_scene_load_gltf(s, cam, NULL));
    assert_int_equal(cls_scene_camera(s, NULL), 0);
    char first[4096];
    snprintf(first, sizeof first, "%s", cls_scene_warnings(s));
    if (!strstr(first, cam) || !strstr(first, "cameras[0].perspective.yfov = 0") ||
        !strstr(first, "the default camera is used") || strchr(first, '\n'))
        fail_msg("warnings: %s", first);
    /* a second file's warnings are added on a line of their own */
    tu_assert_ok(cls_scene_load_gltf(s, pts_path, NULL));
    const char *all = cls_scene_warnings(s), *nl = strchr(all, '\n');
    assert_non_null(nl);
    assert_int_equal((size_t)(nl - all), strlen(first));
    if (strncmp(all, first, strlen(first)) || !strstr(nl + 1, pts_path) ||
        !strstr(nl + 1, "mesh 0 'm' primitive 1 is POINTS"))
        fail_msg("warnings: %s", all);
    /* a failed load adds nothing */
    size_t len = strlen(all);
    assert_int_equal(cls_scene_load_gltf(s, tu_tmp("missing.gltf"), NULL), CLS_ERROR_IO);
    assert_int_equal(strlen(cls_scene_warnings(s)), len);
    cls_scene_destroy(s);
}

/* ---------------------------------------------------------------- the scene's camera and sun */

/* A tetrahedron (node 0) and node 1 = `node` (a JSON object), the scene's cameras and
 * lights given; returns the path (static). */
static const char *camera_light_file(const char *name, const char *cameras, const char *lights,
                                     const char *node)
{
    bin_t bin = {{0}, 0};
    size_t po, io;
    one_tetra(&bin, &po, &io);
    char body[8192];
    snprintf(body, sizeof body,
             HEAD "\"extensionsUsed\":[\"KHR_lights_punctual\"],"
             "\"extensions\":{\"KHR_lights_punctual\":{\"lights\":[%s]}},\"cameras\":[%s],"
             "\"scenes\":[{\"nodes\":[0,1,2]}],\"nodes\":[{\"mesh\":0},%s,"
             "{\"camera\":1,\"extensions\":{\"KHR_lights_punctual\":{\"light\":1}}}],"
             "\"meshes\":[" TRI_MESH("tri") "]," TRI_VIEWS_ACCESSORS,
             lights, cameras, node, po, io);
    return write_gltf(name, body, &bin, GLB);
}

/* two suns of the renderer's unit intensity (CLS_SUN_UNIT_LUX) */
#define TWO_SUNS "{\"type\":\"directional\",\"intensity\":5464},{\"type\":\"directional\",\"intensity\":5464}"
#define TWO_CAMERAS                                                                         \
    "{\"type\":\"perspective\",\"perspective\":{\"yfov\":0.5}},"                           \
    "{\"type\":\"perspective\",\"perspective\":{\"yfov\":0.6}}"

/* Loads path: it must load, with one warning, holding path and every needle. */
static void expect_one_warning(const char *path, cls_scene *s, const char *n1, const char *n2)
{
    cls_status st = cls_scene_load_gltf(s, path, NULL);
    if (st != CLS_OK)
        fail_msg("%s: got %s (%s), expected it to load", path, cls_status_string(st), cls_last_error());
    const char *w = cls_scene_warnings(s);
    if (!strstr(w, path) || !strstr(w, n1) || (n2 && !strstr(w, n2)) || strchr(w, '\n'))
        fail_msg("%s: expected one warning with '%s' and '%s', got: %s", path, n1, n2 ? n2 : "", w);
    assert_int_equal(cls_scene_triangle_count(s), 4);
}

/* A camera the renderer cannot take, or one glTF forbids, is not used: the load
 * warns, naming the element, and the scene has no camera (the renderer's default
 * frames the cloud). Camera 1 (a good one, on node 2) comes after the bad one and
 * is not used either: the first camera the scene reaches decides. */
static void test_bad_camera_warns(void **state)
{
    (void)state;
    static const struct {
        const char *name, *perspective, *node, *needle;
    } cases[] = {
        {"fov-pi", "\"yfov\":3.1415926535897931", "{\"camera\":0}",
         "cameras[0].perspective.yfov = 3.14159 (180 degrees) is not in (0, 179) degrees"},
        {"fov-3.14159", "\"yfov\":3.14159", "{\"camera\":0}", "cameras[0].perspective.yfov = 3.14159"},
        {"fov-1e39", "\"yfov\":1e39", "{\"camera\":0}", "cameras[0].perspective.yfov = 1e+39"},
        {"fov-string", "\"yfov\":\"wide\"", "{\"camera\":0}", "cameras[0].perspective.yfov is a string"},
        {"fov-none", "\"znear\":1", "{\"camera\":0}", "cameras[0].perspective.yfov is missing"},
        {"aspect", "\"yfov\":0.8,\"aspectRatio\":-1.5", "{\"camera\":0}",
         "cameras[0].perspective.aspectRatio = -1.5 is not positive"},
        {"znear", "\"yfov\":0.8,\"znear\":0", "{\"camera\":0}", "cameras[0].perspective.znear = 0 is not positive"},
        {"zfar", "\"yfov\":0.8,\"znear\":10,\"zfar\":5", "{\"camera\":0}",
         "cameras[0].perspective.zfar = 5 is not more than znear = 10"},
        {"no-forward", "\"yfov\":0.8", "{\"camera\":0,\"scale\":[1,1,0]}",
         "nodes[1]: the world transform gives cameras[0] no forward direction"},
        {"no-up", "\"yfov\":0.8", "{\"camera\":0,\"scale\":[1,0,1]}",
         "nodes[1]: the world transform gives cameras[0] no up direction"},
        {"far-eye", "\"yfov\":0.8", "{\"camera\":0,\"translation\":[0,5,1e20]}",
         "nodes[1]: cameras[0] at (0, 5, 1e+20) is too far from the origin to aim from"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char cameras[512], name[64];
        snprintf(cameras, sizeof cameras,
                 "{\"type\":\"perspective\",\"perspective\":{%s}},"
                 "{\"type\":\"perspective\",\"perspective\":{\"yfov\":0.5}}",
                 cases[i].perspective);
        snprintf(name, sizeof name, "cam-%s", cases[i].name);
        const char *path = camera_light_file(name, cameras, TWO_SUNS, cases[i].node);
        cls_scene *s = new_scene();
        expect_one_warning(path, s, cases[i].needle, ": the default camera is used");
        if (cls_scene_camera(s, NULL))
            fail_msg("%s: the scene has a camera", cases[i].name);
        assert_int_equal(cls_scene_sun(s, NULL), 1);  /* the light is fine */
        cls_scene_destroy(s);
    }
    /* the same file with a good camera 0 uses it, without a word */
    const char *path = camera_light_file("cam-good",
                                         "{\"type\":\"perspective\",\"perspective\":{\"yfov\":3.1,"
                                         "\"aspectRatio\":1.5,\"znear\":0.01,\"zfar\":100}},"
                                         "{\"type\":\"perspective\",\"perspective\":{\"yfov\":0.5}}",
                                         TWO_SUNS, "{\"camera\":0,\"translation\":[1e6,0,5]}");
    cls_scene *s = new_scene();
    tu_assert_ok(cls_scene_load_gltf(s, path, NULL));
    assert_string_equal(cls_scene_warnings(s), "");
    cls_camera c;
    assert_int_equal(cls_scene_camera(s, &c), 1);
    tu_assert_near(c.yfov_deg, 3.1 * 180 / PI, 1e-9, 0, "yfov", 0);
    tu_assert_near(c.eye[0], 1e6, 0, 0, "eye", 0);
    /* no names in the file: the elements stand for them */
    assert_string_equal(cls_scene_camera_name(s), "cameras[0]");
    assert_string_equal(cls_scene_sun_name(s), "extensions.KHR_lights_punctual.lights[1]");
    cls_scene_destroy(s);
}

/* A directional light with a negative colour or intensity, or one brighter than
 * the renderer takes (colour x intensity past 1e6 in a channel), is not used: the
 * load warns, naming the element, and the scene has no sun (the default one
 * lights it). Light 1 (a good one, on node 2) is not used either. */
static void test_bad_light_warns(void **state)
{
    (void)state;
    static const struct {
        const char *name, *light, *needle;
    } cases[] = {
        {"neg-color", "\"color\":[-1,1,1]",
         "extensions.KHR_lights_punctual.lights[0].color = (-1, 1, 1) is negative"},
        {"neg-intensity", "\"intensity\":-2",
         "extensions.KHR_lights_punctual.lights[0].intensity = -2 is negative"},
        {"intensity-1e39", "\"intensity\":1e39",
         "extensions.KHR_lights_punctual.lights[0]: intensity 1e+39 lux x color (1, 1, 1) is more than 5.46e+09 lux"},
        {"color-1e39", "\"color\":[1,1e39,1]",
         "extensions.KHR_lights_punctual.lights[0]: intensity 1 lux x color (1, 1e+39, 1) is more than 5.46e+09 lux"},
        {"product", "\"color\":[1,1,2e4],\"intensity\":1e6,\"name\":\"hot\"",
         "lights[0] 'hot': intensity 1e+06 lux x color (1, 1, 20000) is more than 5.46e+09 lux"},
        {"intensity-string", "\"intensity\":\"bright\"",
         "extensions.KHR_lights_punctual.lights[0].intensity is a string, not a number"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char lights[512], name[64];
        snprintf(lights, sizeof lights, "{\"type\":\"directional\",%s},{\"type\":\"directional\"}",
                 cases[i].light);
        snprintf(name, sizeof name, "sun-%s", cases[i].name);
        const char *path = camera_light_file(name, TWO_CAMERAS, lights, "{\"extensions\":{\"KHR_lights_punctual\":{\"light\":0}}}");
        cls_scene *s = new_scene();
        expect_one_warning(path, s, cases[i].needle, ": the default sun is used");
        if (cls_scene_sun(s, NULL))
            fail_msg("%s: the scene has a sun", cases[i].name);
        assert_int_equal(cls_scene_camera(s, NULL), 1);  /* the camera is fine */
        cls_scene_destroy(s);
    }
    /* the bound admits a physical sun: 1.2e5 lux, 22 renderer suns, which the load
     * says is white at the default exposure */
    const char *path = camera_light_file("sun-lux", TWO_CAMERAS,
                                         "{\"type\":\"directional\",\"color\":[1,0.95,0.9],\"intensity\":1.2e5},"
                                         "{\"type\":\"directional\"}",
                                         "{\"extensions\":{\"KHR_lights_punctual\":{\"light\":0}}}");
    cls_scene *s = new_scene();
    tu_assert_ok(cls_scene_load_gltf(s, path, NULL));
    const char *w = cls_scene_warnings(s);
    if (!strstr(w, "lights[0]: 120000 lux (176 W/m2 in Blender's units) is 22 x the renderer's sun of 5464 lux: "
                   "the image is white at the default exposure 8; an exposure of about 0.364 shows it"))
        fail_msg("warnings: %s", w);
    cls_sun sun;
    assert_int_equal(cls_scene_sun(s, &sun), 1);
    tu_assert_near(sun.intensity, 1.2e5 / CLS_SUN_UNIT_LUX, 1e-12, 0, "intensity", 0);
    cls_scene_destroy(s);
}

/* ---------------------------------------------------------------- memory */

/* Loads path with max_memory = limit; returns the status, the message in msg. */
static cls_status load_limited(const char *path, size_t limit, cls_scene **out, char *msg, size_t cap)
{
    cls_scene *s = new_scene();
    cls_gltf_options o = {.select = NULL, .max_memory = limit};
    cls_status st = cls_scene_load_gltf(s, path, &o);
    snprintf(msg, cap, "%s", st == CLS_OK ? "" : cls_last_error());
    if (st != CLS_OK)
        assert_int_equal(cls_scene_triangle_count(s), 0);
    if (out)
        *out = s;
    else
        cls_scene_destroy(s);
    return st;
}

/* The .gltf (external .bin) of one tetrahedron instanced n times; returns its path
 * (static) and the .bin's in bin_path. */
static const char *instanced_file(const char *name, int n, char *bin_path, size_t cap)
{
    bin_t bin = {{0}, 0};
    size_t po, io;
    one_tetra(&bin, &po, &io);
    static char body[12288];
    int len = snprintf(body, sizeof body, HEAD "\"scenes\":[{\"nodes\":[");
    for (int i = 0; i < n; i++)
        len += snprintf(body + len, sizeof body - len, "%s%d", i ? "," : "", i);
    len += snprintf(body + len, sizeof body - len, "]}],\"nodes\":[");
    for (int i = 0; i < n; i++)
        len += snprintf(body + len, sizeof body - len, "%s{\"mesh\":0,\"translation\":[%d,0,0]}", i ? "," : "",
                        2 * i);
    len += snprintf(body + len, sizeof body - len, "],\"meshes\":[" TRI_MESH("tet") "]," TRI_VIEWS_ACCESSORS,
                    po, io);
    assert_true((size_t)len < sizeof body);
    char bname[64];
    snprintf(bname, sizeof bname, "%s.bin", name);
    snprintf(bin_path, cap, "%s", tu_tmp(bname));
    return write_gltf(name, body, &bin, EXTERNAL);
}

/* The estimate comes from the JSON, before anything is decoded: 150 instances of
 * a 4-triangle mesh (600 world triangles, about 90 KiB) are refused under a
 * 64 KiB max_memory, with the estimate and what it is made of in the message,
 * even with the .bin gone; under 1 MiB, or the default, the file loads. */
static void test_memory_limit(void **state)
{
    (void)state;
    char bin_path[4096], path[4096], msg[2048];
    snprintf(path, sizeof path, "%s", instanced_file("instanced", 150, bin_path, sizeof bin_path));
    assert_int_equal(remove(bin_path), 0);
    assert_int_equal(load_limited(path, 64 << 10, NULL, msg, sizeof msg), CLS_ERROR_OUT_OF_MEMORY);
    double kib = 0;
    const char *at = strstr(msg, "needs about ");
    if (!strstr(msg, path) || !at || sscanf(at, "needs about %lf KiB", &kib) != 1 || kib < 80 || kib > 110 ||
        !strstr(msg, "(600 triangles from 150 instances of mesh 0 'tet')") ||
        !strstr(msg, "over the limit of 64 KiB (max_memory)") || strchr(msg, '\n'))
        fail_msg("message: %s", msg);
    /* past the estimate, the decoding finds the .bin missing */
    assert_int_equal(load_limited(path, 1 << 20, NULL, msg, sizeof msg), CLS_ERROR_GLTF);
    if (!strstr(msg, "not found"))
        fail_msg("message: %s", msg);
    snprintf(path, sizeof path, "%s", instanced_file("instanced", 150, bin_path, sizeof bin_path));
    cls_scene *s;
    assert_int_equal(load_limited(path, 1 << 20, &s, msg, sizeof msg), CLS_OK);
    assert_int_equal(cls_scene_triangle_count(s), 600);
    assert_string_equal(cls_scene_warnings(s), "");
    cls_scene_destroy(s);
    assert_int_equal(load_limited(path, 0, NULL, msg, sizeof msg), CLS_OK);
    assert_int_equal(load_limited(path, SIZE_MAX, NULL, msg, sizeof msg), CLS_OK);
    /* the file alone past the limit: refused before it is read */
    assert_int_equal(load_limited(path, 1000, NULL, msg, sizeof msg), CLS_ERROR_OUT_OF_MEMORY);
    if (!strstr(msg, "the file alone is ") || !strstr(msg, "over the limit of 1000 bytes (max_memory)"))
        fail_msg("message: %s", msg);
}

/* The buffers read count: a 6 MiB .bin (sparse on disk) behind one small mesh
 * is refused under 4 MiB, loads under 16 MiB. */
static void test_memory_limit_buffers(void **state)
{
    (void)state;
    bin_t bin = {{0}, 0};
    size_t po, io;
    one_tetra(&bin, &po, &io);
    const size_t big = 6 << 20;
    char bin_path[4096], json[4096], path[4096], msg[2048];
    snprintf(bin_path, sizeof bin_path, "%s", tu_tmp("bigbuf.bin"));
    assert_int_equal(tu_write_file(bin_path, bin.b, bin.n), 0);
    assert_int_equal(truncate(bin_path, (off_t)big), 0);
    snprintf(json, sizeof json,
             HEAD ONE_NODE "\"meshes\":[" TRI_MESH("tet") "]," TRI_VIEWS_ACCESSORS
             ",\"buffers\":[{\"byteLength\":%zu,\"uri\":\"%s\"}]}",
             po, io, big, strrchr(bin_path, '/') + 1);
    snprintf(path, sizeof path, "%s", tu_tmp("bigbuf.gltf"));
    assert_int_equal(tu_write_file(path, json, strlen(json)), 0);
    assert_int_equal(load_limited(path, 4 << 20, NULL, msg, sizeof msg), CLS_ERROR_OUT_OF_MEMORY);
    if (!strstr(msg, "needs about 6.0 MiB to load (4 triangles from 1 instance of mesh 0 'tet', and 6.0 MiB of "
                     "file and buffer data), over the limit of 4 MiB (max_memory)"))
        fail_msg("message: %s", msg);
    assert_int_equal(load_limited(path, 16 << 20, NULL, msg, sizeof msg), CLS_OK);
}

/* The triangle limits still hold, and are found before anything is decoded: an
 * index accessor without a bufferView (2^20 zeros: 349525 triangles) instanced
 * 97 times is more than 2^25 world triangles; 97 such primitives in one mesh are
 * more than 2^25 for the mesh. (Decoded, either would take gigabytes.) */
static void test_triangle_limits(void **state)
{
    (void)state;
    bin_t bin = {{0}, 0};
    size_t po, io;
    one_tetra(&bin, &po, &io);
    static char body[12288];
    char msg[2048];
    const char *acc = "\"bufferViews\":[{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":48}],"
                      "\"accessors\":[{\"bufferView\":0,\"componentType\":5126,\"count\":4,\"type\":\"VEC3\"},"
                      "{\"componentType\":5125,\"count\":1048576,\"type\":\"SCALAR\"}]";
    for (int one_mesh = 0; one_mesh < 2; one_mesh++) {
        int len = snprintf(body, sizeof body, HEAD "\"scenes\":[{\"nodes\":[");
        for (int i = 0; i < (one_mesh ? 1 : 97); i++)
            len += snprintf(body + len, sizeof body - len, "%s%d", i ? "," : "", i);
        len += snprintf(body + len, sizeof body - len, "]}],\"nodes\":[");
        for (int i = 0; i < (one_mesh ? 1 : 97); i++)
            len += snprintf(body + len, sizeof body - len, "%s{\"mesh\":0}", i ? "," : "");
        len += snprintf(body + len, sizeof body - len, "],\"meshes\":[{\"primitives\":[");
        for (int i = 0; i < (one_mesh ? 97 : 1); i++)
            len += snprintf(body + len, sizeof body - len, "%s{\"attributes\":{\"POSITION\":0},\"indices\":1}",
                            i ? "," : "");
        len += snprintf(body + len, sizeof body - len, "]}],");
        len += snprintf(body + len, sizeof body - len, acc, po);
        assert_true((size_t)len < sizeof body);
        const char *path = write_gltf(one_mesh ? "toomany-mesh" : "toomany", body, &bin, GLB);
        assert_int_equal(load_limited(path, SIZE_MAX, NULL, msg, sizeof msg), CLS_ERROR_UNSUPPORTED);
        if (!strstr(msg, one_mesh ? "mesh 0: more than 33554432 triangles"
                                  : "more than 33554432 triangles (mesh instances included)"))
            fail_msg("message: %s", msg);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_hierarchy),      cmocka_unit_test(test_containers),
        cmocka_unit_test(test_modes_sparse_quantized), cmocka_unit_test(test_camera_and_sun),
        cmocka_unit_test(test_select),         cmocka_unit_test(test_errors),
        cmocka_unit_test(test_default_cloud_rule),
        cmocka_unit_test(test_add_triangles),  cmocka_unit_test(test_non_finite),
        cmocka_unit_test(test_bad_indices),    cmocka_unit_test(test_no_volume),
        cmocka_unit_test(test_empty_meshes),   cmocka_unit_test(test_strict_values),
        cmocka_unit_test(test_glb_container),  cmocka_unit_test(test_warnings),
        cmocka_unit_test(test_bad_camera_warns), cmocka_unit_test(test_bad_light_warns),
        cmocka_unit_test(test_memory_limit),   cmocka_unit_test(test_memory_limit_buffers),
        cmocka_unit_test(test_triangle_limits),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
