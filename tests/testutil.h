/* Helpers shared by the CMocka tests. */
#ifndef CLS_TESTUTIL_H
#define CLS_TESTUTIL_H
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include "clscatter.h"

/* One OpenCL context for a whole test program (created on first use, PoCL in CI). */
cls_context *tu_context(void);
void tu_context_release(void);
/* A group teardown for cmocka_run_group_tests that releases the context. */
int tu_teardown(void **state);

/* A path under the build tree's test folder: tu_tmp("x.gltf") -> ".../tmp/<prog>-x.gltf".
 * Returns a static buffer that the next call overwrites. */
const char *tu_tmp(const char *name);

/* |a - b| <= abs_tol + rel_tol * |b| */
int tu_near(double a, double b, double abs_tol, double rel_tol);

/* Fails the test with both values and the index when not near. */
#define tu_assert_near(a, b, abs_tol, rel_tol, what, idx)                                  \
    do {                                                                                   \
        double _a = (a), _b = (b);                                                          \
        if (!tu_near(_a, _b, (abs_tol), (rel_tol)))                                        \
            fail_msg("%s[%zu]: got %.9g, expected %.9g (abs %.3g + rel %.3g)", (what),     \
                     (size_t)(idx), _a, _b, (double)(abs_tol), (double)(rel_tol));          \
    } while (0)

#define tu_assert_ok(call)                                                                 \
    do {                                                                                   \
        cls_status _s = (call);                                                            \
        if (_s != CLS_OK)                                                                  \
            fail_msg("%s -> %s: %s", #call, cls_status_string(_s), cls_last_error());      \
    } while (0)

/* Fails the test unless `call` returns `status` with an error message that
 * mentions `needle` (the option or file it must name). */
#define tu_expect_status(call, status, needle)                                               \
    do {                                                                                     \
        cls_status _s = (call);                                                              \
        if (_s != (status) || !strstr(cls_last_error(), (needle)))                           \
            fail_msg("%s: got %s \"%s\", expected %s mentioning \"%s\"", #call,              \
                     cls_status_string(_s), cls_last_error(), cls_status_string(status),     \
                     (needle));                                                              \
    } while (0)

/* The whole file, NUL-terminated (free it); *len its size when len is not
 * NULL. NULL if it cannot be read. */
char *tu_slurp(const char *path, size_t *len);

/* A UV sphere about the origin (outward, counter-clockwise), optionally
 * with holes: triangles whose centroid lies within hole_r of one of the hole
 * centres are left out. Vertices (3 floats each) and indices are malloc'd;
 * returns the vertex count. */
size_t tu_uv_sphere(double radius, int stacks, int slices, const double (*holes)[3], int nholes,
                    double hole_r, float **out_xyz, uint32_t **out_idx, size_t *nidx);

/* The built-in cloud as the clscatter tool fills it (its fBm noise, soft
 * edge and seed) at spacing_rel of its extent. */
cls_points *tu_tool_cloud(double spacing_rel);
/* The same with the fill's quality (0 = 1), which the render's octaves follow. */
cls_points *tu_tool_cloud_quality(double spacing_rel, double quality);

/* Writes a file; returns 0 on success. */
int tu_write_file(const char *path, const void *data, size_t len);
/* Runs a shell command, returns its exit status (or -1). Output goes to `log` if non-NULL. */
int tu_run(const char *cmd, const char *log);
int tu_file_exists(const char *path);
/* in[0..n) as base64 (for glTF data URIs) into out, 4 (n + 2) / 3 + 1 bytes. */
void tu_base64(const unsigned char *in, size_t n, char *out);
#endif
