/* Every file of the shared test assets through the CLI, as a user would run it:
 *
 *   clscatter render FILE -o OUT.png --res 32x24 --spacing 0.08r --passes 1 --quiet
 *
 * The assets are not part of the repository: they are looked for at
 * CLS_SOURCE_DIR/../shared/assets, and without them the program exits with 77
 * (CTest: skipped). Cases are every file under invalid/ except the companions the
 * cases need (.bin, .report.json, .tsv, .md and images), and every .gltf/.glb under
 * models/. Each one is looked up in the table below (the decisions documented, with
 * the reasons, in docs/input-files.md):
 *   REFUSE  exit 1, exactly one line on stderr, naming the file and containing the
 *           expected text; no output file (nor temporary) left behind;
 *   RENDER  exit 0, an image written, no error on stderr, and no warning from the
 *           library (cls_scene_warnings);
 *   WARN    the same, but the library does warn.
 * Any run that crashes (exit >= 128), hangs (timeout 60 s; the environment variable
 * CLS_ASSETS_TIMEOUT sets other seconds, e.g. for a sanitizer build), or prints a sanitizer
 * report fails. A file that is not in the table is run, then reported as a failure,
 * so that the table (and the document) stays complete. The order of the files does
 * not matter: they are sorted. */
#define _POSIX_C_SOURCE 200809L
#include "testutil.h"

#include <dirent.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/* Declared in clscatter.h once public; repeated so that this file builds either way. */

typedef enum { REFUSE, RENDER, WARN } outcome;

typedef struct {
    const char *file;    /* relative to the assets folder */
    outcome want;
    const char *needle;  /* REFUSE: text the error line must contain */
} asset_case;

static const asset_case table[] = {
    {"invalid/assimp/BoxBadNormals.glb", RENDER, NULL},
    {"invalid/assimp/BoxWithInfinites.glb", REFUSE, "non-finite POSITION at vertex 0"},
    {"invalid/assimp/IndexOutOfRange/AllIndicesOutOfRange.gltf", REFUSE, "index 65535 out of range (24 vertices)"},
    {"invalid/assimp/IndexOutOfRange/IndexOutOfRange.gltf", REFUSE, "index 255 out of range (24 vertices)"},
    {"invalid/assimp/MissingBin/BoxTextured.gltf", REFUSE, "buffer 0: file 'BoxTextured0.bin' not found"},
    {"invalid/assimp/RecursiveNodes.gltf", REFUSE, "node hierarchy has a cycle"},
    {"invalid/glTF-Asset-Generator/Mesh_PrimitiveMode_00.gltf", REFUSE, "primitive 0 is POINTS"},
    {"invalid/glTF-Asset-Generator/Mesh_PrimitiveMode_01.gltf", REFUSE, "primitive 0 is LINES"},
    {"invalid/glTF-Asset-Generator/Mesh_PrimitiveMode_04.gltf", REFUSE, "the geometry is flat"},
    {"invalid/glTF-Asset-Generator/Mesh_PrimitiveMode_05.gltf", REFUSE, "the geometry is flat"},
    {"invalid/glTF-Asset-Generator/Mesh_PrimitiveMode_12.gltf", REFUSE, "the geometry is flat"},
    {"invalid/glTF-SDK/glb/CubeInvalidAccessorByteLength.glb", REFUSE, "GLB version 1 (glTF 1.0) is not supported"},
    {"invalid/glTF-SDK/glb/WrongBinHeaderLength.glb", REFUSE, "the GLB's JSON chunk is empty"},
    {"invalid/glTF-SDK/glb/WrongJsonLength.glb", REFUSE, "GLB chunk 0 (JSON) declares 3168 bytes, but only 12 follow"},
    {"invalid/glTF-SDK/glb/WrongReportedLength.glb", REFUSE, "the header declares 563112 bytes, the file has 32"},
    {"invalid/glTF-SDK/gltf/DuplicateNodes.gltf", REFUSE, "no \"asset\" object"},
    {"invalid/glTF-SDK/gltf/MissingNodeRef.gltf", REFUSE, "no \"asset\" object"},
    {"invalid/glTF-Validator/accessor/invalid_sparse_count_and_stride.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/accessor/small_stride.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/accessor/unknown_type.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/accessor/unresolved_bufferviews.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/accessor_data/invalid_elements_float.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/accessor_data/out_of_range_elements_float.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/asset/1_0_version.gltf", REFUSE, "glTF 1.0 is not supported (only 2.x)"},
    {"invalid/glTF-Validator/asset/invalid_version.gltf", REFUSE, "glTF 1.0.1-dev is not supported (only 2.x)"},
    {"invalid/glTF-Validator/buffer/invalid_uri_data.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/buffer/invalid_uri_data_bytelength.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/buffer/invalid_uri_scheme.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/buffer/no_bin_chunk.glb", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/buffer/non_relative_uri.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/buffer/not_found.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/buffer/wrong_bytelength.glb", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/buffer_view/invalid_length.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/buffer_view/unresolved_buffer.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/ext/KHR_mesh_quantization/data/primitive/unexpected_extension.gltf", REFUSE, "the only triangle has zero area"},
    {"invalid/glTF-Validator/glb/chunk_too_big.glb", REFUSE, "chunk 0 header at byte 12 is cut off (the header declares a total length of 13"},
    {"invalid/glTF-Validator/glb/empty_file.glb", REFUSE, "the file is empty"},
    {"invalid/glTF-Validator/glb/empty_json_chunk.glb", REFUSE, "the GLB's JSON chunk is empty"},
    {"invalid/glTF-Validator/glb/extra_data.glb", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/glb/invalid_json_chunk.glb", REFUSE, "invalid JSON: parse error at line 1, column 2"},
    {"invalid/glTF-Validator/glb/invalid_magic.glb", REFUSE, "not a GLB file"},
    {"invalid/glTF-Validator/glb/invalid_version.glb", REFUSE, "invalid GLB version 0"},
    {"invalid/glTF-Validator/glb/length_mismatch.glb", REFUSE, "the header declares 49 bytes, the file has 48"},
    {"invalid/glTF-Validator/glb/no_header.glb", REFUSE, "not a GLB file"},
    {"invalid/glTF-Validator/glb/only_bin_chunk.glb", REFUSE, "the first GLB chunk is BIN"},
    {"invalid/glTF-Validator/glb/only_header.glb", REFUSE, "the GLB has no JSON chunk"},
    {"invalid/glTF-Validator/glb/truncated_chunk_data.glb", REFUSE, "the header declares 48 bytes, the file has 47"},
    {"invalid/glTF-Validator/glb/truncated_chunk_header.glb", REFUSE, "chunk 0 header at byte 12 is cut off"},
    {"invalid/glTF-Validator/glb/unaligned_chunk.glb", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/json/bom.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/json/empty_file.gltf", REFUSE, "the file is empty"},
    {"invalid/glTF-Validator/json/invalid_object.gltf", REFUSE, "the JSON root is an array, not an object"},
    {"invalid/glTF-Validator/json/invalid_syntax.gltf", REFUSE, "invalid JSON: parse error at line 1, column 2"},
    {"invalid/glTF-Validator/mesh/accessor_attribute_uint32.gltf", REFUSE, "the only triangle has zero area"},
    {"invalid/glTF-Validator/mesh/accessor_unequal_count.gltf", REFUSE, "the only triangle has zero area"},
    {"invalid/glTF-Validator/mesh/empty_object.gltf", REFUSE, "mesh 1: primitives is an object, not an array"},
    {"invalid/glTF-Validator/mesh/indices_invalid_format.gltf", REFUSE, "indices must be SCALAR UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT, not SCALAR FLOAT"},
    {"invalid/glTF-Validator/mesh/position_accessor_invalid_format.gltf", REFUSE, "POSITION must be VEC3"},
    {"invalid/glTF-Validator/mesh/primitive_incompatible_mode.gltf", REFUSE, "the only triangle has zero area"},
    {"invalid/glTF-Validator/mesh/primitive_no_position.gltf", REFUSE, "primitive 0 has no POSITION attribute"},
    {"invalid/glTF-Validator/mesh/unresolved_positions.gltf", REFUSE, "POSITION: accessor 0 out of range (0 accessors)"},
    {"invalid/glTF-Validator/mesh_data/index_buffer_degenerate_triangle.gltf", REFUSE, "all 3 triangles have zero area"},
    {"invalid/glTF-Validator/mesh_data/index_buffer_oob.gltf", REFUSE, "index 5 out of range (4 vertices)"},
    {"invalid/glTF-Validator/mesh_data/index_buffer_primitive_restart.gltf", REFUSE, "is the primitive-restart value"},
    {"invalid/glTF-Validator/node/infinite_transform.gltf", REFUSE, "invalid JSON: number overflow parsing '1e309'"},
    {"invalid/glTF-Validator/node/node_loop.gltf", REFUSE, "node hierarchy has a cycle"},
    {"invalid/glTF-Validator/node/unresolved_mesh.gltf", REFUSE, "node 0: mesh 0 out of range (0 meshes)"},
    {"invalid/glTF-Validator/root/empty_object.gltf", REFUSE, "no \"asset\" object"},
    {"invalid/glTF-Validator/root/invalid_collection_type.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/glTF-Validator/scene/unresolved_node.gltf", REFUSE, "scene 0: node 0 out of range (0 nodes)"},
    {"invalid/magnum-plugins/mesh-invalid.gltf", REFUSE, "mesh 0 'unrecognized primitive' primitive 0: unknown mode 666"},
    {"invalid/tinygltf/BoundsChecking/integer-out-of-bounds.gltf", REFUSE, "byteLength 1e+300 is not a non-negative integer"},
    {"invalid/tinygltf/BoundsChecking/invalid-buffer-index.gltf", REFUSE, "primitive 0 has no POSITION attribute"},
    {"invalid/tinygltf/BoundsChecking/invalid-buffer-view-index.gltf", REFUSE, "primitive 0 has no POSITION attribute"},
    {"invalid/tinygltf/BoundsChecking/invalid-primitive-indices.gltf", REFUSE, "primitive 0 has no POSITION attribute"},
    {"invalid/tinygltf/issue-416.gltf", REFUSE, "no triangle geometry: the file has no meshes"},
    {"invalid/tinygltf/regression/zero-sized-bin-chunk-issue-440.glb", REFUSE, "the geometry is flat: a single triangle"},
    {"models/Box/glTF-Binary/Box.glb", RENDER, NULL},
    {"models/Box/glTF-Embedded/Box.gltf", RENDER, NULL},
    {"models/BoxInterleaved/glTF-Binary/BoxInterleaved.glb", RENDER, NULL},
    {"models/Box_Draco/Box_Draco.glb", REFUSE, "required extension KHR_draco_mesh_compression is not supported"},
    {"models/CesiumMilkTruck/glTF/CesiumMilkTruck.gltf", RENDER, NULL},
    {"models/Duck/glTF-Binary/Duck.glb", RENDER, NULL},
    {"models/SimpleMeshes/glTF-Embedded/SimpleMeshes.gltf", REFUSE, "the geometry is flat"},
    {"models/SimpleSparseAccessor/glTF-Embedded/SimpleSparseAccessor.gltf", REFUSE, "the geometry is flat"},
    {"models/SimpleSparseAccessor/glTF/SimpleSparseAccessor.gltf", REFUSE, "the geometry is flat"},
    {"models/stanford-bunny/stanford-bunny.glb", RENDER, NULL},
    {"models/suzanne/suzanne.glb", RENDER, NULL},
    {"models/teapot/teapot.glb", RENDER, NULL},
    {"models/triangle_mesh_quantized/triangle_mesh_quantized.gltf", REFUSE, "the geometry is flat: a single triangle"},
};
#define NTABLE (sizeof table / sizeof table[0])

typedef struct {
    char *rel;
    const asset_case *c;  /* NULL: not in the table */
} item;

static char g_assets[2048], g_outdir[2048];
static item *g_items;
static size_t g_nitems, g_cap;
static int g_seen[NTABLE];
static double g_slowest;
static int g_timeout = 60;  /* seconds a run; CLS_ASSETS_TIMEOUT overrides (slow sanitizer builds) */
static char g_slowest_file[512];
static size_t g_refused, g_rendered, g_warned;

static int ends_with(const char *s, const char *suffix)
{
    size_t n = strlen(s), k = strlen(suffix);
    return n >= k && strcasecmp(s + n - k, suffix) == 0;
}

static int is_case(const char *rel)
{
    if (!strncmp(rel, "models/", 7))
        return ends_with(rel, ".gltf") || ends_with(rel, ".glb");
    static const char *const companions[] = {".bin", ".report.json", ".tsv", ".md",
                                             ".png", ".jpg", ".jpeg"};
    for (size_t i = 0; i < sizeof companions / sizeof companions[0]; i++)
        if (ends_with(rel, companions[i]))
            return 0;
    return 1;
}

static void walk(const char *rel)
{
    char dir[8192];
    snprintf(dir, sizeof dir, "%s/%s", g_assets, rel);  
    DIR *d = opendir(dir);
    if (!d)
        return;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.')
            continue;
        char sub[4096], full[8192];
        snprintf(sub, sizeof sub, "%s/%s", rel, e->d_name);
        snprintf(full, sizeof full, "%s/%s", g_assets, sub);
        struct stat sb;
        if (stat(full, &sb) != 0)
            continue;
        if (S_ISDIR(sb.st_mode)) {
            walk(sub);
        } else if (S_ISREG(sb.st_mode) && is_case(sub)) {
            if (g_nitems == g_cap) {
                g_cap = g_cap ? 2 * g_cap : 128;
                g_items = realloc(g_items, g_cap * sizeof *g_items);
                if (!g_items)
                    abort();
            }
            g_items[g_nitems].rel = strdup(sub);
            g_items[g_nitems].c = NULL;
            for (size_t i = 0; i < NTABLE; i++)
                if (!strcmp(table[i].file, sub)) {
                    g_items[g_nitems].c = &table[i];
                    g_seen[i] = 1;
                }
            g_nitems++;
        }
    }
    closedir(d);
}

static int by_name(const void *a, const void *b)
{
    return strcmp(((const item *)a)->rel, ((const item *)b)->rel);
}

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

/* The start of a file (at most 64 KiB), in a static buffer: a failing check longjmps. */
static const char *slurp(const char *path)
{
    static char buf[65536];
    size_t n = 0;
    FILE *f = fopen(path, "rb");
    if (f) {
        n = fread(buf, 1, sizeof buf - 1, f);
        fclose(f);
    }
    buf[n] = 0;
    return buf;
}

/* Names of the files left in the output folder (space-separated), which it then empties. */
static void leftovers(char *names, size_t cap)
{
    names[0] = 0;
    DIR *d = opendir(g_outdir);
    if (!d)
        return;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, ".."))
            continue;
        size_t n = strlen(names);
        snprintf(names + n, cap - n, "%s%s", n ? " " : "", e->d_name);
        char p[8192];
        snprintf(p, sizeof p, "%s/%s", g_outdir, e->d_name);
        remove(p);
    }
    closedir(d);
}

static int count_lines(const char *s)
{
    int n = 0;
    for (; *s; s++)
        n += *s == '\n';
    return n;
}

static void run_file(void **state)
{
    const item *it = *state;
    char path[8192], out[4096], so[4096], se[4096], cmd[65536], left[4096];
    snprintf(path, sizeof path, "%s/%s", g_assets, it->rel);
    if (strchr(path, '\''))
        fail_msg("%s: a quote in the name is not supported by this test", it->rel);
    snprintf(out, sizeof out, "%s/out.png", g_outdir);
    snprintf(so, sizeof so, "%s.stdout", g_outdir);
    snprintf(se, sizeof se, "%s.stderr", g_outdir);
    leftovers(left, sizeof left);
    snprintf(cmd, sizeof cmd,
             "timeout %d '%s' render '%s' -o '%s' --res 32x24 --spacing 0.08r --passes 1 --quiet "
             ">'%s' 2>'%s'", g_timeout, CLS_CLI_PATH, path, out, so, se);
    double t0 = now();
    int rc = tu_run(cmd, NULL);
    double dt = now() - t0;
    if (dt > g_slowest) {
        g_slowest = dt;
        snprintf(g_slowest_file, sizeof g_slowest_file, "%s", it->rel);
    }
    const char *err = slurp(se);
    int exists = tu_file_exists(out);
    leftovers(left, sizeof left);

    if (rc == 126 || rc == 127)
        fail_msg("%s: could not run the CLI (exit %d): %.600s", it->rel, rc, err);
    if (rc == 124)
        fail_msg("%s: still running after %d s (killed)", it->rel, g_timeout);
    if (rc < 0 || rc >= 128)
        fail_msg("%s: crashed (exit %d): %.600s", it->rel, rc, err);
    if (strstr(err, "Sanitizer") || strstr(err, "runtime error:"))
        fail_msg("%s: sanitizer report: %.2000s", it->rel, err);
    if (!it->c)
        fail_msg("%s is not in the table of tests/test_assets.c (and docs/input-files.md): add it. "
                 "It gave exit %d in %.2f s, stderr: %.600s", it->rel, rc, dt, err);

    if (it->c->want == REFUSE) {
        if (rc != 1)
            fail_msg("%s: expected a refusal (exit 1), got exit %d; stderr: %.600s", it->rel, rc, err);
        if (count_lines(err) != 1 || err[strlen(err) - 1] != '\n')
            fail_msg("%s: a refusal must print exactly one line, got: %.600s", it->rel, err);
        if (strncmp(err, "clscatter: error: ", 18) || !strstr(err, path))
            fail_msg("%s: the error line does not name the file: %s", it->rel, err);
        if (it->c->needle && !strstr(err, it->c->needle))
            fail_msg("%s: expected a message with \"%s\", got: %s", it->rel, it->c->needle, err);
        if (exists || left[0])
            fail_msg("%s: refused, but left files behind: %s", it->rel, left);
        g_refused++;
    } else {
        if (rc != 0 || !exists)
            fail_msg("%s: expected an image (exit 0), got exit %d%s; stderr: %.600s", it->rel, rc,
                     exists ? "" : ", no image", err);
        if (strstr(err, "error"))
            fail_msg("%s: rendered, but stderr has an error: %.600s", it->rel, err);
        /* the library's verdict on warnings, whatever the CLI prints of them */
        cls_scene *s = NULL;
        tu_assert_ok(cls_scene_create(&s));
        tu_assert_ok(cls_scene_load_gltf(s, path, NULL));
        const char *w = cls_scene_warnings(s);
        if (it->c->want == RENDER && w[0])
            fail_msg("%s: expected no warning, the library says: %s", it->rel, w);
        if (it->c->want == WARN && !w[0])
            fail_msg("%s: expected a warning, the library has none", it->rel);
        cls_scene_destroy(s);
        if (it->c->want == RENDER)
            g_rendered++;
        else
            g_warned++;
    }
}

static int summary(void **state)
{
    (void)state;
    size_t missing = 0;
    for (size_t i = 0; i < NTABLE; i++)
        if (!g_seen[i] && missing++ < 3)
            printf("note: table entry %s: no such file in %s\n", table[i].file, g_assets);
    if (missing > 3)
        printf("note: %zu table entries in all have no file\n", missing);
    printf("%zu files: %zu refused, %zu rendered, %zu rendered with warnings as expected; "
           "slowest run %.2f s (%s)\n",
           g_nitems, g_refused, g_rendered, g_warned, g_slowest, g_slowest_file);
    return 0;
}

int main(void)
{
    snprintf(g_assets, sizeof g_assets, "%s", CLS_SOURCE_DIR "/../shared/assets");
    struct stat sb;
    if (stat(g_assets, &sb) != 0 || !S_ISDIR(sb.st_mode)) {
        printf("assets folder not found: skipped\n");
        printf("(looked for %s)\n", g_assets);
        return 77;
    }
    const char *t = getenv("CLS_ASSETS_TIMEOUT");
    if (t && atoi(t) > 0)
        g_timeout = atoi(t);
    walk("invalid");
    walk("models");
    if (g_nitems == 0) {
        printf("assets folder not found: skipped\n");
        printf("(%s has no invalid/ or models/ files)\n", g_assets);
        return 77;
    }
    qsort(g_items, g_nitems, sizeof *g_items, by_name);
    snprintf(g_outdir, sizeof g_outdir, "%s/assets-out", CLS_TEST_TMPDIR);
    mkdir(CLS_TEST_TMPDIR, 0755);
    if (mkdir(g_outdir, 0755) != 0 && errno != EEXIST) {
        fprintf(stderr, "cannot create %s\n", g_outdir);
        return 1;
    }
    struct CMUnitTest *tests = calloc(g_nitems, sizeof *tests);
    if (!tests)
        return 1;
    for (size_t i = 0; i < g_nitems; i++) {
        tests[i].name = g_items[i].rel;
        tests[i].test_func = run_file;
        tests[i].initial_state = &g_items[i];
    }
    int failed = _cmocka_run_group_tests("assets", tests, g_nitems, NULL, summary);
    free(tests);
    for (size_t i = 0; i < g_nitems; i++)
        free(g_items[i].rel);
    free(g_items);
    return failed;
}
