/* The cloud's surface as a signed distance on the point lattice: what the
 * render's fine density field interpolates (kernels/field.cl). Trilinear
 * interpolation of a signed distance puts the surface within O(h^2 / radius)
 * of the mesh wherever the mesh is smooth on the scale of a spacing, so the
 * silhouette is as sharp as the pixels, where interpolating the points'
 * density blurs it over a spacing. */
#include "model/model.h"

#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* Squared distance from p to the triangle (a, b, c) and the closest point q,
 * by the triangle's Voronoi regions (vertices, edges, face). */
static double tri_dist2(const double p[3], const double *a, const double *b, const double *c,
                        double q[3])
{
    double ab[3], ac[3], ap[3];
    for (int k = 0; k < 3; ++k) {
        ab[k] = b[k] - a[k];
        ac[k] = c[k] - a[k];
        ap[k] = p[k] - a[k];
    }
#define DOT(u, v) ((u)[0] * (v)[0] + (u)[1] * (v)[1] + (u)[2] * (v)[2])
    double d1 = DOT(ab, ap), d2 = DOT(ac, ap);
    if (d1 <= 0 && d2 <= 0) {
        memcpy(q, a, 3 * sizeof *q);
    } else {
        double bp[3], cp[3];
        for (int k = 0; k < 3; ++k) {
            bp[k] = p[k] - b[k];
            cp[k] = p[k] - c[k];
        }
        double d3 = DOT(ab, bp), d4 = DOT(ac, bp), d5 = DOT(ab, cp), d6 = DOT(ac, cp);
        double vc = d1 * d4 - d3 * d2, vb = d5 * d2 - d1 * d6, va = d3 * d6 - d5 * d4;
        if (d3 >= 0 && d4 <= d3) {
            memcpy(q, b, 3 * sizeof *q);
        } else if (d6 >= 0 && d5 <= d6) {
            memcpy(q, c, 3 * sizeof *q);
        } else if (vc <= 0 && d1 >= 0 && d3 <= 0) {
            double v = d1 / (d1 - d3);
            for (int k = 0; k < 3; ++k)
                q[k] = a[k] + v * ab[k];
        } else if (vb <= 0 && d2 >= 0 && d6 <= 0) {
            double w = d2 / (d2 - d6);
            for (int k = 0; k < 3; ++k)
                q[k] = a[k] + w * ac[k];
        } else if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
            double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
            for (int k = 0; k < 3; ++k)
                q[k] = b[k] + w * (c[k] - b[k]);
        } else {
            double den = va + vb + vc;
            if (!(fabs(den) > 0)) { /* degenerate: the nearest vertex */
                double da = DOT(ap, ap), db = DOT(bp, bp), dc = DOT(cp, cp);
                memcpy(q, da <= db && da <= dc ? a : db <= dc ? b : c, 3 * sizeof *q);
                return fmin(da, fmin(db, dc));
            }
            double v = vb / den, w = vc / den;
            for (int k = 0; k < 3; ++k)
                q[k] = a[k] + v * ab[k] + w * ac[k];
        }
    }
    double e[3] = {p[0] - q[0], p[1] - q[1], p[2] - q[2]};
    return DOT(e, e);
#undef DOT
}

void cls__triangle_balls(const double *tri, size_t ntri, const double shift[3], double *out)
{
    const double zero[3] = {0, 0, 0};
    if (!shift)
        shift = zero;
    for (size_t t = 0; t < ntri; ++t) {
        const double *v = tri + 9 * t;
        double *b = out + 4 * t, r2 = 0;
        for (int c = 0; c < 3; ++c)
            b[c] = (v[c] + v[3 + c] + v[6 + c]) / 3.0 - shift[c];
        for (int w = 0; w < 3; ++w) {
            double dx = v[3 * w] - shift[0] - b[0], dy = v[3 * w + 1] - shift[1] - b[1],
                   dz = v[3 * w + 2] - shift[2] - b[2];
            r2 = fmax(r2, dx * dx + dy * dy + dz * dz);
        }
        b[3] = sqrt(r2) * (1 + 1e-9) + 1e-300; /* the centre's rounding, covered */
    }
}

/* Node (i, j, k) of the lattice, or -1 beyond it. */
static long long node_at(const int n[3], int i, int j, int k)
{
    if (i < 0 || j < 0 || k < 0 || i >= n[0] || j >= n[1] || k >= n[2])
        return -1;
    return ((long long)k * n[1] + j) * n[0] + i;
}

/* Whether a 26-neighbour of node (i, j, k) has the other inside flag (a
 * node beyond the lattice counts as outside). */
static int on_boundary(const int n[3], const unsigned char *inside, int i, int j, int k)
{
    int me = inside[node_at(n, i, j, k)] != 0;
    for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
                long long q = node_at(n, i + dx, j + dy, k + dz);
                int other = q >= 0 && inside[q];
                if (other != me)
                    return 1;
            }
    return 0;
}

/* The distances of every node in the lattice's z-slabs t, t + stride, ...:
 * threads write disjoint nodes. */
typedef struct sdf_job {
    const double *tri, *ctr;
    const double *ball;       /* per triangle: centre (less ctr) and radius */
    const int *n;
    const double *x0;
    double h;
    const unsigned char *inside;
    const float *depth;
    float *sdf;
    const uint32_t *start, *list;
    int gn[3];
    double reach, cell;
    int t, stride;
} sdf_job;

static void *sdf_worker(void *arg)
{
    const sdf_job *J = arg;
    const double *tri = J->tri, *ctr = J->ctr, *x0 = J->x0, h = J->h, reach = J->reach,
                 cell = J->cell;
    const int *n = J->n, *gn = J->gn;
    const unsigned char *inside = J->inside;
    const float *depth = J->depth;
    float *sdf = J->sdf;
    const uint32_t *start = J->start, *list = J->list;
    const double *ball = J->ball;
    for (int k = J->t; k < n[2]; k += J->stride)
        for (int j = 0; j < n[1]; ++j)
            for (int i = 0; i < n[0]; ++i) {
                size_t id = (size_t)node_at(n, i, j, k);
                int in = inside[id] != 0;
                /* chamfer depth: the surface lies about half a spacing beyond
                 * the last inside node (as the points' soft edge had it) */
                double approx = in ? (depth ? (depth[id] - 0.5) * h : reach) : INFINITY;
                int near = on_boundary(n, inside, i, j, k) ||
                           (in && depth && (depth[id] - 0.5) * h <= reach);
                if (!near) {
                    sdf[id] = in ? (float)-approx : INFINITY;
                    continue;
                }
                double p[3] = {x0[0] + i * h, x0[1] + j * h, x0[2] + k * h};
                int g[3];
                for (int c = 0; c < 3; ++c)
                    g[c] = (int)fmin(fmax(floor((p[c] - x0[c]) / cell), 0), gn[c] - 1);
                size_t q = ((size_t)g[2] * gn[1] + g[1]) * gn[0] + g[0];
                double best = reach * reach, lim = reach;
                for (uint32_t e = start[q]; e < start[q + 1]; ++e) {
                    /* A triangle whose ball lies beyond the nearest so far
                     * cannot be nearer: skipped before the exact distance
                     * (with a margin, so that only those tri_dist2 would
                     * reject go: the distances are the same to the bit). */
                    const double *bs = ball + 4 * (size_t)list[e];
                    double ex = p[0] - bs[0], ey = p[1] - bs[1], ez = p[2] - bs[2];
                    double far = lim * (1 + 1e-9) + bs[3];
                    if (ex * ex + ey * ey + ez * ez > far * far)
                        continue;
                    const double *v = tri + 9 * (size_t)list[e];
                    double a[3], b[3], c3[3];
                    for (int c = 0; c < 3; ++c) {
                        a[c] = v[c] - ctr[c];
                        b[c] = v[3 + c] - ctr[c];
                        c3[c] = v[6 + c] - ctr[c];
                    }
                    double qp[3];
                    double d2 = tri_dist2(p, a, b, c3, qp);
                    if (!(d2 < best))
                        continue;
                    /* Overlapping meshes (the default cloud's puffs) bury parts
                     * of each other's surfaces inside the union: only a point
                     * near nodes of both kinds lies on the cloud's surface. */
                    int qi = (int)lround((qp[0] - x0[0]) / h), qj = (int)lround((qp[1] - x0[1]) / h),
                        qk = (int)lround((qp[2] - x0[2]) / h);
                    if (node_at(n, qi, qj, qk) >= 0 && !on_boundary(n, inside, qi, qj, qk))
                        continue;
                    best = d2;
                    lim = sqrt(best);
                }
                double d = sqrt(best);
                if (d >= reach) /* nothing within reach: the chamfer's estimate */
                    d = in ? approx : reach;
                sdf[id] = (float)(in ? -d : d);
            }
    return NULL;
}

cls_status cls__surface_sdf(const double *tri, size_t ntri, const double ctr[3], const int n[3],
                            const double x0[3], double h, const unsigned char *inside,
                            const float *depth, double ramp, float *sdf)
{
    /* Exact distances out to `reach`: the nodes next to the surface (within
     * sqrt 3 spacings of it) and, for a soft edge, the inside nodes down to a
     * spacing below its ramp (deeper, the density no longer depends on the
     * depth). Buckets of 2 spacings. */
    const double reach = fmin(fmax(2.0 * h, ramp + 1.5 * h), 4.5 * h), cell = 2.0 * h;
    int gn[3];
    for (int c = 0; c < 3; ++c)
        gn[c] = (int)fmin(ceil((n[c] - 1) * h / cell) + 1, 1024);
    const size_t ncell = (size_t)gn[0] * gn[1] * gn[2];
    uint32_t *start = calloc(ncell + 1, sizeof *start);
    if (!start)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "surface distance: out of host memory");
    /* Triangles listed under every bucket their box (grown by reach) meets. */
    uint32_t *list = NULL;
    for (int pass = 0; pass < 2; ++pass) {
        if (pass == 1) {
            for (size_t q = 0; q < ncell; ++q)
                start[q + 1] += start[q];
            if (start[ncell] > (uint32_t)INT32_MAX ||
                !(list = malloc(((size_t)start[ncell] + 1) * sizeof *list))) {
                free(start);
                return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "surface distance: out of host memory");
            }
        }
        uint32_t *fill = pass == 1 ? calloc(ncell, sizeof *fill) : NULL;
        if (pass == 1 && !fill) {
            free(start);
            free(list);
            return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "surface distance: out of host memory");
        }
        for (size_t t = 0; t < ntri; ++t) {
            int b0[3], b1[3];
            for (int c = 0; c < 3; ++c) {
                double lo = INFINITY, hi = -INFINITY;
                for (int v = 0; v < 3; ++v) {
                    double u = tri[9 * t + 3 * v + c] - ctr[c] - x0[c];
                    lo = fmin(lo, u);
                    hi = fmax(hi, u);
                }
                b0[c] = (int)fmax(floor((lo - reach) / cell), 0);
                b1[c] = (int)fmin(floor((hi + reach) / cell), gn[c] - 1);
            }
            for (int z = b0[2]; z <= b1[2]; ++z)
                for (int y = b0[1]; y <= b1[1]; ++y)
                    for (int x = b0[0]; x <= b1[0]; ++x) {
                        size_t q = ((size_t)z * gn[1] + y) * gn[0] + x;
                        if (pass == 0)
                            start[q + 1]++;
                        else
                            list[start[q] + fill[q]++] = (uint32_t)t;
                    }
        }
        free(fill);
    }
    /* Each triangle's bounding ball (centre at the vertices' mean, less ctr):
     * the workers' cheap test before the exact distance. */
    double *ball = malloc((ntri ? ntri : 1) * 4 * sizeof *ball);
    if (!ball) {
        free(start);
        free(list);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "surface distance: out of host memory");
    }
    cls__triangle_balls(tri, ntri, ctr, ball);
    enum { THREADS = 8 };
    pthread_t th[THREADS];
    sdf_job jobs[THREADS];
    int started = 0;
    for (int t = 0; t < THREADS; ++t) {
        jobs[t] = (sdf_job){tri, ctr, ball, n, x0, h, inside, depth, sdf, start, list,
                            {gn[0], gn[1], gn[2]},
                            reach, cell, t, THREADS};
        if (pthread_create(&th[t], NULL, sdf_worker, &jobs[t]) == 0)
            started |= 1 << t;
        else
            sdf_worker(&jobs[t]);
    }
    for (int t = 0; t < THREADS; ++t)
        if (started & (1 << t))
            pthread_join(th[t], NULL);
    free(ball);
    free(start);
    free(list);
    return CLS_OK;
}
