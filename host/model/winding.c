/* The generalised winding number of a triangle soup (model.h), exact and by a
 * tree of triangle clusters.
 *
 * Exact: the sum over the triangles of their solid angles seen from p
 * (Van Oosterom and Strackee), over 4 pi: 1 inside a closed mesh, 0 outside,
 * and in between where holes let the outside in.
 *
 * By the tree: the triangles are split recursively at the median of their
 * centroids along the longest axis of their box, down to leaves of
 * WINDING_LEAF. A cluster seen from further than beta times its radius (the
 * largest distance from its area-weighted centroid c to a vertex) counts as
 * the dipole of its area vector N = sum (b - a) x (c - a) / 2: solid angle
 * N . (c - p) / |c - p|^3, exact for a flat cluster far away, with an error
 * of order (r / d)^2 of the cluster's own solid angle (the quadrupole left
 * out, as in Barill et al., "Fast winding numbers for soups and clouds",
 * SIGGRAPH 2018, at first order). Nearer clusters open; a leaf that must
 * open sums its triangles exactly. Deterministic: a fixed traversal order. */
#include "model/model.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define WINDING_LEAF 8

typedef struct wnode {
    double n[3], c[3], r;     /* area vector, area-weighted centroid, radius */
    size_t first, count;      /* triangles (indices into order) */
    int32_t kid[2];           /* children, -1 for a leaf */
} wnode;

struct cls__winding {
    const double *tri;
    size_t ntri;
    size_t *order;            /* triangle indices, each node's range contiguous */
    double *cen;              /* centroid of each triangle */
    wnode *node;
    size_t nnodes, cap;
};

/* The solid angle of triangle t seen from p. */
static double solid_angle(const double *v, const double p[3])
{
    double a[3], b[3], c[3];
    for (int k = 0; k < 3; ++k) {
        a[k] = v[k] - p[k];
        b[k] = v[3 + k] - p[k];
        c[k] = v[6 + k] - p[k];
    }
    double la = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    double lb = sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
    double lc = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
    double det = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
                 a[2] * (b[0] * c[1] - b[1] * c[0]);
    double den = la * lb * lc + (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) * lc +
                 (a[0] * c[0] + a[1] * c[1] + a[2] * c[2]) * lb +
                 (b[0] * c[0] + b[1] * c[1] + b[2] * c[2]) * la;
    return 2.0 * atan2(det, den);
}

double cls__winding_exact(const double *tri, size_t ntri, const double p[3])
{
    double sum = 0;
    for (size_t t = 0; t < ntri; ++t)
        sum += solid_angle(tri + 9 * t, p);
    return sum / (4.0 * M_PI);
}

/* Orders by the centroid's coordinate along `axis`, ties by index: a total
 * order, so the tree is the same on every run. */
static int before(const double *cen, int axis, size_t x, size_t y)
{
    double a = cen[3 * x + axis], b = cen[3 * y + axis];
    return a < b || (a == b && x < y);
}

/* Moves the k-th smallest of o[0 .. n) into place k, the smaller before it
 * and the larger after (Hoare's selection, pivot the median of three). */
static void select_kth(size_t *o, size_t n, size_t k, const double *cen, int axis)
{
    size_t lo = 0, hi = n - 1;
    while (hi > lo) {
        size_t mid = lo + (hi - lo) / 2, t;
        if (before(cen, axis, o[mid], o[lo])) { t = o[mid]; o[mid] = o[lo]; o[lo] = t; }
        if (before(cen, axis, o[hi], o[lo])) { t = o[hi]; o[hi] = o[lo]; o[lo] = t; }
        if (before(cen, axis, o[hi], o[mid])) { t = o[hi]; o[hi] = o[mid]; o[mid] = t; }
        size_t pv = o[mid], i = lo, j = hi;
        while (i <= j) {
            while (before(cen, axis, o[i], pv))
                ++i;
            while (before(cen, axis, pv, o[j]))
                --j;
            if (i <= j) {
                t = o[i]; o[i] = o[j]; o[j] = t;
                ++i;
                if (j == 0)
                    break;
                --j;
            }
        }
        if (k <= j)
            hi = j;
        else if (k >= i)
            lo = i;
        else
            return;
    }
}

/* Fills node i over order[first .. first + count) and splits it at the
 * median; `next` is the first free node, and what follows the subtree is
 * returned. Only a node of more than WINDING_LEAF triangles splits, into
 * halves of at least 4, so every leaf but a lone root holds 4 or more: at
 * most ntri / 4 leaves and ntri / 2 nodes (the cap is checked all the same). */
static size_t build(cls__winding *w, size_t i, size_t first, size_t count, size_t next)
{
    wnode *nd = &w->node[i];
    memset(nd, 0, sizeof *nd);
    nd->first = first;
    nd->count = count;
    nd->kid[0] = nd->kid[1] = -1;
    double area = 0, lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    double wc[3] = {0, 0, 0}, plain[3] = {0, 0, 0};
    for (size_t q = first; q < first + count; ++q) {
        size_t t = w->order[q];
        const double *v = w->tri + 9 * t;
        double e1[3], e2[3], x[3];
        for (int k = 0; k < 3; ++k) {
            e1[k] = v[3 + k] - v[k];
            e2[k] = v[6 + k] - v[k];
        }
        x[0] = 0.5 * (e1[1] * e2[2] - e1[2] * e2[1]);
        x[1] = 0.5 * (e1[2] * e2[0] - e1[0] * e2[2]);
        x[2] = 0.5 * (e1[0] * e2[1] - e1[1] * e2[0]);
        double a = sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
        area += a;
        for (int k = 0; k < 3; ++k) {
            nd->n[k] += x[k];
            wc[k] += a * w->cen[3 * t + k];
            plain[k] += w->cen[3 * t + k];
            lo[k] = fmin(lo[k], w->cen[3 * t + k]);
            hi[k] = fmax(hi[k], w->cen[3 * t + k]);
        }
    }
    for (int k = 0; k < 3; ++k) /* degenerate triangles only: the plain mean */
        nd->c[k] = area > 0 ? wc[k] / area : plain[k] / (double)count;
    double r2 = 0;
    for (size_t q = first; q < first + count; ++q) {
        const double *v = w->tri + 9 * w->order[q];
        for (int j = 0; j < 3; ++j) {
            double dx = v[3 * j] - nd->c[0], dy = v[3 * j + 1] - nd->c[1], dz = v[3 * j + 2] - nd->c[2];
            r2 = fmax(r2, dx * dx + dy * dy + dz * dz);
        }
    }
    nd->r = sqrt(r2);
    if (count <= WINDING_LEAF || next + 2 > w->cap)
        return next;
    int axis = 0;
    for (int k = 1; k < 3; ++k)
        if (hi[k] - lo[k] > hi[axis] - lo[axis])
            axis = k;
    size_t half = count / 2;
    select_kth(w->order + first, count, half, w->cen, axis);
    int32_t a = (int32_t)next, b = (int32_t)(next + 1);
    next += 2;
    next = build(w, (size_t)a, first, half, next);
    next = build(w, (size_t)b, first + half, count - half, next);
    w->node[i].kid[0] = a;
    w->node[i].kid[1] = b;
    return next;
}

cls_status cls__winding_build(const double *tri, size_t ntri, cls__winding **out)
{
    *out = NULL;
    cls__winding *w = calloc(1, sizeof *w);
    size_t cap = ntri / 2 + 2;
    if (w) {
        w->order = malloc((ntri ? ntri : 1) * sizeof *w->order);
        w->cen = malloc((ntri ? ntri : 1) * 3 * sizeof *w->cen);
        w->node = malloc(cap * sizeof *w->node);
    }
    if (!w || !w->order || !w->cen || !w->node) {
        cls__winding_free(w);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "winding number: out of host memory for %zu "
                         "triangles", ntri);
    }
    w->tri = tri;
    w->ntri = ntri;
    w->cap = cap;
    for (size_t t = 0; t < ntri; ++t) {
        w->order[t] = t;
        for (int k = 0; k < 3; ++k)
            w->cen[3 * t + k] = (tri[9 * t + k] + tri[9 * t + 3 + k] + tri[9 * t + 6 + k]) / 3.0;
    }
    w->nnodes = ntri ? build(w, 0, 0, ntri, 1) : 0;
    *out = w;
    return CLS_OK;
}

double cls__winding_at(const cls__winding *w, const double p[3], double beta)
{
    if (!w->nnodes)
        return 0;
    int32_t stack[128];
    int top = 0;
    stack[top++] = 0;
    double sum = 0;
    while (top > 0) {
        const wnode *nd = &w->node[stack[--top]];
        double x[3] = {nd->c[0] - p[0], nd->c[1] - p[1], nd->c[2] - p[2]};
        double d2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
        if (beta > 0 && d2 > beta * beta * nd->r * nd->r) {
            sum += (nd->n[0] * x[0] + nd->n[1] * x[1] + nd->n[2] * x[2]) / (d2 * sqrt(d2));
        } else if (nd->kid[0] < 0 || top + 2 > (int)(sizeof stack / sizeof stack[0])) {
            for (size_t q = nd->first; q < nd->first + nd->count; ++q)
                sum += solid_angle(w->tri + 9 * w->order[q], p);
        } else {
            stack[top++] = nd->kid[1];
            stack[top++] = nd->kid[0];
        }
    }
    return sum / (4.0 * M_PI);
}

void cls__winding_free(cls__winding *w)
{
    if (!w)
        return;
    free(w->order);
    free(w->cen);
    free(w->node);
    free(w);
}
