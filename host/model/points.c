/* Point set allocation, destruction and read-only views (shared by the point
 * generator, the PLY reader and the solver). */
#include "model/model.h"
#include <stdint.h>
#include <math.h>
#include <stdlib.h>

cls_status cls__points_alloc(size_t n, cls_points **out)
{
    *out = NULL;
    /* 17 floats a point in total; the largest single array is 3n. */
    if (n > SIZE_MAX / (17 * sizeof(float)))
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%zu points: size overflows", n);
    size_t m = n ? n : 1; /* calloc(0) may return NULL, which would read as failure */
    cls_points *p = calloc(1, sizeof *p);
    if (p) {
        p->n = n;
        p->p = calloc(3 * m, sizeof(float));
        p->l = calloc(3 * m, sizeof(float));
        p->ci = calloc(3 * m, sizeof(float));
        p->co = calloc(3 * m, sizeof(float));
        p->cd = calloc(3 * m, sizeof(float));
        p->d = calloc(m, sizeof(float));
        p->r = calloc(m, sizeof(float));
    }
    if (!p || !p->p || !p->l || !p->ci || !p->co || !p->cd || !p->d || !p->r) {
        cls_points_destroy(p);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "cannot allocate %zu points (%.1f MiB)", n,
                         (double)n * 17 * sizeof(float) / 1048576.0);
    }
    *out = p;
    return CLS_OK;
}

cls_status cls__points_set_lobes(cls_points *pts, int on)
{
    float **a[6] = {&pts->co1, &pts->l1, &pts->r1, &pts->co2, &pts->l2, &pts->r2};
    const size_t m = pts->n ? pts->n : 1;
    int ok = 1;
    for (int k = 0; k < 6; ++k) {
        if (!on) {
            free(*a[k]);
            *a[k] = NULL;
        } else if (!*a[k]) {
            *a[k] = calloc((k % 3 == 2 ? 1 : 3) * m, sizeof(float));
            ok &= *a[k] != NULL;
        }
    }
    if (ok)
        return CLS_OK;
    cls__points_set_lobes(pts, 0);
    return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "cannot allocate the light's two lobes for %zu points",
                     pts->n);
}

void cls_points_destroy(cls_points *pts)
{
    if (!pts)
        return;
    cls__points_set_lobes(pts, 0);
    free(pts->p);
    free(pts->l);
    free(pts->ci);
    free(pts->co);
    free(pts->cd);
    free(pts->d);
    free(pts->r);
    free(pts->mesh);
    free(pts->sdf);
    free(pts->shell);
    free(pts);
}

size_t cls_points_count(const cls_points *pts) { return pts ? pts->n : 0; }

double cls_points_spacing(const cls_points *pts) { return pts ? pts->spacing : 0.0; }

cls_status cls_points_get_stats(const cls_points *pts, cls_points_stats *out)
{
    cls__clear_error();
    if (!pts || !out)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_points_get_stats: NULL argument");
    *out = (cls_points_stats){pts->spacing,       pts->spacing_rule,   pts->quality,
                              pts->plan_sigma_e,  pts->planned_points, pts->nmesh,
                              pts->rule_name ? pts->rule_name : "", pts->planned_pairs,
                              pts->footprint};
    return CLS_OK;
}

const char *cls_points_warnings(const cls_points *pts)
{
    return pts ? pts->warnings : "";
}

cls_status cls_points_get_mesh_stats(const cls_points *pts, size_t i, cls_points_mesh_stats *out)
{
    cls__clear_error();
    if (!pts || !out)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_points_get_mesh_stats: NULL argument");
    if (i >= pts->nmesh)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "cls_points_get_mesh_stats: mesh %zu of %zu", i, pts->nmesh);
    const cls__points_mesh *m = &pts->mesh[i];
    *out = (cls_points_mesh_stats){m->name, m->triangles, m->points, m->thickness,
                                   m->volume, m->spacing_needed, m->rule};
    return CLS_OK;
}

void cls_points_get_view(const cls_points *pts, cls_points_view *out)
{
    if (!out)
        return;
    *out = (cls_points_view){0};
    if (!pts)
        return;
    out->n = pts->n;
    for (int k = 0; k < 3; k++)
        out->origin[k] = pts->origin[k];
    out->spacing = pts->spacing;
    out->p = pts->p;
    out->d = pts->d;
    out->cd = pts->cd;
    out->ci = pts->ci;
    out->co = pts->co;
    out->l = pts->l;
    out->r = pts->r;
    out->solved = pts->solved;
    out->co1 = pts->co1;
    out->l1 = pts->l1;
    out->r1 = pts->r1;
    out->co2 = pts->co2;
    out->l2 = pts->l2;
    out->r2 = pts->r2;
}

cls_status cls_points_from_arrays(size_t n, const double *xyz, const float *density,
                                  double spacing, cls_points **out)
{
    cls__clear_error();
    if (!out || (n && !xyz))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_points_from_arrays: NULL argument");
    *out = NULL;
    if (n == 0)
        return cls__fail(CLS_ERROR_EMPTY_SCENE, "cls_points_from_arrays: no points");
    if (!(spacing > 0) || !isfinite(spacing))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "cls_points_from_arrays: spacing %g must be positive", spacing);
    /* as cls_points_create: the float kernels need h^3 inside float range */
    if (spacing < 1e-11 || spacing > 1e11)
        return cls__fail(CLS_ERROR_UNSUPPORTED,
                         "cls_points_from_arrays: spacing %g outside 1e-11..1e11 scene units "
                         "(scale the points)",
                         spacing);
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t i = 0; i < n; ++i) {
        for (int c = 0; c < 3; ++c) {
            double v = xyz[3 * i + c];
            if (!isfinite(v))
                return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                                 "cls_points_from_arrays: point %zu is not finite", i);
            lo[c] = fmin(lo[c], v);
            hi[c] = fmax(hi[c], v);
        }
        if (density && !(density[i] >= 0.0f && density[i] <= 1.0f))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "cls_points_from_arrays: density %g of point %zu is outside [0, 1]",
                             (double)density[i], i);
    }
    cls_points *p;
    cls_status s = cls__points_alloc(n, &p);
    if (s != CLS_OK)
        return s;
    /* Positions relative to the bounding-box centre, computed in double, keep
     * float precision for clouds far from the origin. */
    for (int c = 0; c < 3; ++c)
        p->origin[c] = 0.5 * (lo[c] + hi[c]);
    p->spacing = spacing;
    for (size_t i = 0; i < n; ++i) {
        for (int c = 0; c < 3; ++c)
            p->p[3 * i + c] = (float)(xyz[3 * i + c] - p->origin[c]);
        p->d[i] = density ? density[i] : 1.0f;
        p->r[i] = 1.0f;
    }
    *out = p;
    return CLS_OK;
}

double cls__points_extent(const cls_points *pts)
{
    if (pts->extent > 0)
        return pts->extent;
    double lo[3], hi[3], size = 0;
    cls__points_bounds(pts, lo, hi);
    for (int c = 0; c < 3; ++c)
        size = fmax(size, hi[c] - lo[c]);
    return fmax(size, pts->spacing);
}

void cls__points_bounds(const cls_points *pts, double lo[3], double hi[3])
{
    for (int c = 0; c < 3; ++c) {
        lo[c] = INFINITY;
        hi[c] = -INFINITY;
    }
    for (size_t i = 0; i < pts->n; ++i)
        for (int c = 0; c < 3; ++c) {
            double v = pts->p[3 * i + c];
            if (v < lo[c]) lo[c] = v;
            if (v > hi[c]) hi[c] = v;
        }
    if (pts->n == 0)
        for (int c = 0; c < 3; ++c)
            lo[c] = hi[c] = 0;
}
