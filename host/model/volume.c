/* The density volume of a scene (a VDB float grid read by io/vdb.cpp): its
 * world bounds and its value anywhere, for the point fill (stages/points.c). */
#include "model/model.h"

#include <math.h>
#include <stdlib.h>

void cls__volume_grid_bounds(const cls__volume_grid *g, double lo[3], double hi[3])
{
    for (int c = 0; c < 3; ++c) {
        lo[c] = INFINITY;
        hi[c] = -INFINITY;
    }
    for (int k = 0; k < 8; ++k) {
        double ijk[3];
        for (int c = 0; c < 3; ++c)
            ijk[c] = (k >> c & 1) ? g->lo[c] + g->n[c] : g->lo[c] - 1.0;
        for (int r = 0; r < 3; ++r) {
            const double *m = g->m + 4 * r;
            double w = m[0] * ijk[0] + m[1] * ijk[1] + m[2] * ijk[2] + m[3];
            lo[r] = fmin(lo[r], w);
            hi[r] = fmax(hi[r], w);
        }
    }
}

/* The stored value of voxel (i, j, k) of the box, 0 outside it. */
static double voxel(const cls__volume_grid *g, long i, long j, long k)
{
    if (i < 0 || j < 0 || k < 0 || i >= g->n[0] || j >= g->n[1] || k >= g->n[2])
        return 0.0;
    return g->v[((size_t)k * g->n[1] + (size_t)j) * g->n[0] + (size_t)i];
}

double cls__volume_grid_sample(const cls__volume_grid *g, const double w[3])
{
    double u[3];
    for (int r = 0; r < 3; ++r) {
        const double *m = g->inv + 4 * r;
        u[r] = m[0] * w[0] + m[1] * w[1] + m[2] * w[2] + m[3] - g->lo[r];
    }
    /* one voxel beyond the box every weight is 0 (and the long casts stay safe) */
    for (int c = 0; c < 3; ++c)
        if (!(u[c] > -1.0 && u[c] < g->n[c]))
            return 0.0;
    double f[3];
    long i0[3];
    for (int c = 0; c < 3; ++c) {
        double fl = floor(u[c]);
        i0[c] = (long)fl;
        f[c] = u[c] - fl;
    }
    double acc = 0.0;
    for (int q = 0; q < 8; ++q) {
        int dx = q & 1, dy = q >> 1 & 1, dz = q >> 2 & 1;
        double wt = (dx ? f[0] : 1 - f[0]) * (dy ? f[1] : 1 - f[1]) * (dz ? f[2] : 1 - f[2]);
        if (wt > 0)
            acc += wt * voxel(g, i0[0] + dx, i0[1] + dy, i0[2] + dz);
    }
    return acc * g->scale;
}

void cls__volume_grid_free(cls__volume_grid *g)
{
    if (!g)
        return;
    free(g->v);
    free(g);
}
