#include "testutil.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

static cls_context *g_ctx;

cls_context *tu_context(void)
{
    if (!g_ctx) {
        cls_context_options o = {0};
        cls_status s = cls_context_create(&o, &g_ctx);
        if (s != CLS_OK) {
            fprintf(stderr, "no OpenCL context: %s: %s\n", cls_status_string(s), cls_last_error());
            return NULL;
        }
    }
    return g_ctx;
}

void tu_context_release(void)
{
    cls_context_destroy(g_ctx);
    g_ctx = NULL;
}

int tu_teardown(void **state)
{
    (void)state;
    tu_context_release();
    return 0;
}

const char *tu_tmp(const char *name)
{
    static char buf[4096];
    extern const char *__progname;
    mkdir(CLS_TEST_TMPDIR, 0755);
    snprintf(buf, sizeof buf, "%s/%s-%s", CLS_TEST_TMPDIR, __progname, name);
    return buf;
}

int tu_near(double a, double b, double abs_tol, double rel_tol)
{
    if (isnan(a) || isnan(b))
        return 0;
    return fabs(a - b) <= abs_tol + rel_tol * fabs(b);
}

int tu_write_file(const char *path, const void *data, size_t len)
{
    FILE *f = fopen(path, "wb");
    if (!f)
        return -1;
    size_t w = fwrite(data, 1, len, f);
    return (fclose(f) == 0 && w == len) ? 0 : -1;
}

int tu_run(const char *cmd, const char *log)
{
    char full[8192];
    if (log)
        snprintf(full, sizeof full, "%s >'%s' 2>&1", cmd, log);
    else
        snprintf(full, sizeof full, "%s", cmd);
    int st = system(full);
    if (st == -1 || !WIFEXITED(st))
        return -1;
    return WEXITSTATUS(st);
}

int tu_file_exists(const char *path)
{
    struct stat sb;
    return stat(path, &sb) == 0;
}

char *tu_slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *b = n >= 0 ? malloc((size_t)n + 1) : NULL;
    if (b && fread(b, 1, (size_t)n, f) != (size_t)n) {
        free(b);
        b = NULL;
    }
    fclose(f);
    if (b) {
        b[n] = '\0';
        if (len)
            *len = (size_t)n;
    }
    return b;
}

void tu_base64(const unsigned char *in, size_t n, char *out)
{
    static const char t[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    size_t o = 0;
    for (size_t i = 0; i < n; i += 3) {
        unsigned v = in[i] << 16 | (i + 1 < n ? in[i + 1] << 8 : 0) | (i + 2 < n ? in[i + 2] : 0);
        out[o++] = t[v >> 18 & 63];
        out[o++] = t[v >> 12 & 63];
        out[o++] = i + 1 < n ? t[v >> 6 & 63] : '=';
        out[o++] = i + 2 < n ? t[v & 63] : '=';
    }
    out[o] = 0;
}

/* A UV sphere (outward, counter-clockwise), optionally with holes: triangles
 * whose centroid lies within `hole_r` of one of the hole centres are left out. */
size_t tu_uv_sphere(double radius, int stacks, int slices, const double (*holes)[3], int nholes,
                        double hole_r, float **out_xyz, uint32_t **out_idx, size_t *nidx)
{
    size_t nv = (size_t)(stacks + 1) * slices;
    float *v = malloc(nv * 3 * sizeof *v);
    uint32_t *ix = malloc((size_t)stacks * slices * 6 * sizeof *ix);
    for (int i = 0; i <= stacks; ++i)
        for (int j = 0; j < slices; ++j) {
            double th = M_PI * i / stacks, ph = 2 * M_PI * j / slices;
            float *p = v + 3 * ((size_t)i * slices + j);
            p[0] = (float)(radius * sin(th) * cos(ph));
            p[1] = (float)(radius * cos(th));
            p[2] = (float)(radius * sin(th) * sin(ph));
        }
    size_t n = 0;
    for (int i = 0; i < stacks; ++i)
        for (int j = 0; j < slices; ++j) {
            uint32_t a = (uint32_t)(i * slices + j), b = (uint32_t)(i * slices + (j + 1) % slices);
            uint32_t c = a + (uint32_t)slices, d = b + (uint32_t)slices;
            uint32_t t[2][3] = {{a, b, c}, {b, d, c}};
            for (int k = 0; k < 2; ++k) {
                double cen[3] = {0, 0, 0};
                for (int q = 0; q < 3; ++q)
                    for (int r = 0; r < 3; ++r)
                        cen[r] += v[3 * t[k][q] + r] / 3.0;
                int skip = 0;
                for (int h = 0; h < nholes; ++h) {
                    double dx = cen[0] - holes[h][0], dy = cen[1] - holes[h][1], dz = cen[2] - holes[h][2];
                    skip |= dx * dx + dy * dy + dz * dz < hole_r * hole_r;
                }
                if (skip)
                    continue;
                /* (a, b, c) runs clockwise seen from outside with this
                 * parametrisation; emit (a, c, b) for outward winding. */
                ix[n++] = t[k][0];
                ix[n++] = t[k][2];
                ix[n++] = t[k][1];
            }
        }
    *out_xyz = v;
    *out_idx = ix;
    *nidx = n;
    return nv;
}

cls_points *tu_tool_cloud(double spacing_rel)
{
    return tu_tool_cloud_quality(spacing_rel, 0.0);
}

cls_points *tu_tool_cloud_quality(double spacing_rel, double quality)
{
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    cls_points_options po = {0};
    po.spacing_rel = spacing_rel;
    po.noise = CLS_TOOL_NOISE;
    po.edge_rel = CLS_TOOL_EDGE_REL;
    po.seed = CLS_TOOL_SEED;
    po.quality = quality;
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_scene_destroy(sc);
    return pts;
}
