/* Stage 1 (§3): points on a lattice inside the cloud meshes, their density.
 *
 * Inside/outside: for each of the three axes a ray is cast along every lattice
 * column in both directions and the signed crossings are summed (the winding
 * number along that ray). Where all 6 rays agree the answer stands: overlapping
 * parts give winding 2 and stay inside (no hollow slabs). A hole lets the rays
 * through it escape; the few nodes whose rays disagree are settled by the
 * generalised winding number (the solid angle of the mesh seen from the node
 * over 4 pi), which a hole lowers only by the solid angle it subtends, so a
 * mesh with holes fills without the streaks a single parity ray leaves. */
#include "physics/medium.h"
#include "stages/stages.h"

#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct crossing { double t; int sign; } crossing;

static int cmp_crossing(const void *a, const void *b)
{
    double x = ((const crossing *)a)->t, y = ((const crossing *)b)->t;
    return (x > y) - (x < y);
}

/* Half-open edge rule: a point on an edge shared by two triangles is counted by
 * exactly one of them (the edge runs in opposite directions in the two). */
static int edge_in(double w, double dx, double dy)
{
    return w > 0.0 || (w == 0.0 && (dy > 0.0 || (dy == 0.0 && dx < 0.0)));
}

/* The triangles of one mesh (a range of the scene's soup). */
typedef struct tri_set {
    const double *tri;        /* 9 doubles a triangle */
    size_t ntri;
} tri_set;

typedef struct lattice {
    int n[3];
    double x0[3];   /* local position of node (0,0,0) */
    double h;
} lattice;

static size_t lat_index(const lattice *L, int i, int j, int k)
{
    return ((size_t)k * L->n[1] + j) * L->n[0] + i;
}

/* Adds this axis's two votes to `votes` for every lattice node. */
static cls_status vote_axis(const tri_set *sc, const double *ctr, const lattice *L, int a,
                            unsigned char *votes)
{
    int ua = (a + 1) % 3, va = (a + 2) % 3;
    int nu = L->n[ua], nv = L->n[va];
    size_t ncol = (size_t)nu * nv;
    size_t *cnt = calloc(ncol + 1, sizeof *cnt);
    if (!cnt)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "inside test: out of host memory");
    crossing *cr = NULL;
    for (int pass = 0; pass < 2; ++pass) {
        for (size_t t = 0; t < sc->ntri; ++t) {
            const double *v = sc->tri + 9 * t;
            double P[3][3];
            for (int q = 0; q < 3; ++q)
                for (int c = 0; c < 3; ++c)
                    P[q][c] = v[3 * q + c] - ctr[c];
            double area = (P[1][ua] - P[0][ua]) * (P[2][va] - P[0][va]) -
                          (P[2][ua] - P[0][ua]) * (P[1][va] - P[0][va]);
            if (area == 0.0)
                continue; /* edge-on or degenerate: no crossing */
            int sign = area > 0 ? 1 : -1;
            if (sign < 0) { /* orient counter-clockwise in (u, v) */
                for (int c = 0; c < 3; ++c) {
                    double tmp = P[1][c]; P[1][c] = P[2][c]; P[2][c] = tmp;
                }
                area = -area;
            }
            double umin = fmin(P[0][ua], fmin(P[1][ua], P[2][ua]));
            double umax = fmax(P[0][ua], fmax(P[1][ua], P[2][ua]));
            double vmin = fmin(P[0][va], fmin(P[1][va], P[2][va]));
            double vmax = fmax(P[0][va], fmax(P[1][va], P[2][va]));
            int i0 = (int)ceil((umin - L->x0[ua]) / L->h), i1 = (int)floor((umax - L->x0[ua]) / L->h);
            int j0 = (int)ceil((vmin - L->x0[va]) / L->h), j1 = (int)floor((vmax - L->x0[va]) / L->h);
            if (i0 < 0) i0 = 0;
            if (j0 < 0) j0 = 0;
            if (i1 >= nu) i1 = nu - 1;
            if (j1 >= nv) j1 = nv - 1;
            for (int j = j0; j <= j1; ++j)
                for (int i = i0; i <= i1; ++i) {
                    double pu = L->x0[ua] + i * L->h, pv = L->x0[va] + j * L->h;
                    double w[3];
                    int in = 1;
                    for (int e = 0; e < 3 && in; ++e) {
                        const double *A = P[e], *B = P[(e + 1) % 3];
                        double dx = B[ua] - A[ua], dy = B[va] - A[va];
                        w[e] = dx * (pv - A[va]) - dy * (pu - A[ua]);
                        in = edge_in(w[e], dx, dy);
                    }
                    if (!in)
                        continue;
                    size_t col = (size_t)j * nu + i;
                    if (pass == 0) {
                        cnt[col + 1]++;
                        continue;
                    }
                    /* barycentric weights: w[e] is opposite vertex (e + 2) % 3 */
                    double t = (w[1] * P[0][a] + w[2] * P[1][a] + w[0] * P[2][a]) / area;
                    /* With counter-clockwise (u, v) and the outward normal, the
                     * normal's a-component has the sign of the original area. */
                    cr[cnt[col]++] = (crossing){t, sign};
                }
        }
        if (pass == 0) {
            for (size_t c = 0; c < ncol; ++c)
                cnt[c + 1] += cnt[c];
            cr = malloc((cnt[ncol] ? cnt[ncol] : 1) * sizeof *cr);
            if (!cr) {
                free(cnt);
                return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "inside test: out of host memory");
            }
            /* cnt[c] is now the start of column c; the fill pass advances it. */
        }
    }
    /* After the fill, cnt[c] is the end of column c and cnt[c-1] its start. */
    for (size_t col = 0; col < ncol; ++col) {
        size_t s = col ? cnt[col - 1] : 0, e = cnt[col];
        crossing *c = cr + s;
        size_t m = e - s;
        if (m == 0)
            continue;
        qsort(c, m, sizeof *c, cmp_crossing);
        int i = (int)(col % nu), j = (int)(col / nu);
        int total = 0;
        for (size_t q = 0; q < m; ++q)
            total += c[q].sign;
        size_t q = 0;
        int before = 0; /* sum of signs of crossings below the node */
        for (int k = 0; k < L->n[a]; ++k) {
            double x = L->x0[a] + k * L->h;
            while (q < m && c[q].t < x)
                before += c[q++].sign;
            int plus = total - before;  /* ray towards +a: crossings above */
            int minus = -before;        /* ray towards -a: crossings below, reversed */
            int idx[3];
            idx[a] = k; idx[ua] = i; idx[va] = j;
            size_t node = lat_index(L, idx[0], idx[1], idx[2]);
            votes[node] += (plus != 0) + (minus != 0);
        }
    }
    free(cr);
    free(cnt);
    return CLS_OK;
}

/* ---- generalised winding number for the nodes whose rays disagree */
typedef struct gwn_job {
    const cls__winding *tree;
    const double *ctr;
    const lattice *L;
    const size_t *nodes;
    size_t count;
    unsigned char *inside;
    int stride, offset;
} gwn_job;

static void *gwn_worker(void *arg)
{
    gwn_job *j = arg;
    const lattice *L = j->L;
    for (size_t q = (size_t)j->offset; q < j->count; q += (size_t)j->stride) {
        size_t id = j->nodes[q];
        size_t i = id % L->n[0], jj = (id / L->n[0]) % L->n[1], k = id / ((size_t)L->n[0] * L->n[1]);
        double p[3] = {j->ctr[0] + L->x0[0] + i * L->h, j->ctr[1] + L->x0[1] + jj * L->h,
                       j->ctr[2] + L->x0[2] + k * L->h};
        /* |w|: an inverted mesh winds -1 inside; overlaps wind 2. */
        double w = fabs(cls__winding_at(j->tree, p, CLS_WINDING_BETA));
        if (fabs(w - 0.5) < CLS_WINDING_MARGIN) /* too near to call: every triangle */
            w = fabs(cls__winding_at(j->tree, p, 0.0));
        j->inside[id] = w >= 0.5;
    }
    return NULL;
}

/* Settles nodes with 1..5 inside votes (by the majority of the votes where
 * `majority`, for a fill that only plans); the rest keep the unanimous answer.
 * The winding number comes from a tree of the mesh's triangles
 * (model/winding.c), a few hundred solid angles a node instead of one a
 * triangle: the bunny's 4,000-odd disputed nodes against its 69,451
 * triangles took 6-8 s one by one. Beyond DISPUTED_MAX nodes (a badly broken
 * mesh, where most nodes are disputed) the majority of the votes decides. */
#define DISPUTED_MAX 2000000
static cls_status settle_disputed(const tri_set *sc, const double *ctr, const lattice *L,
                                  unsigned char *votes, const int box[6], int majority)
{
#define BOX_LOOP(body)                                                                        \
    for (int bk = box[4]; bk <= box[5]; ++bk)                                                 \
        for (int bj = box[2]; bj <= box[3]; ++bj)                                             \
            for (size_t i = lat_index(L, box[0], bj, bk), ie = i + (size_t)(box[1] - box[0]); \
                 i <= ie; ++i) {                                                              \
                body                                                                          \
            }
    size_t count = 0;
    BOX_LOOP(count += votes[i] > 0 && votes[i] < 6;)
    if (count == 0)
        return CLS_OK;
    cls__winding *tree = NULL;
    size_t *nodes = NULL;
    if (!majority && count <= DISPUTED_MAX) {
        cls_status s = cls__winding_build(sc->tri, sc->ntri, &tree);
        if (s != CLS_OK)
            return s;
        nodes = malloc(count * sizeof *nodes);
        if (!nodes) {
            cls__winding_free(tree);
            return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "inside test: out of host memory for %zu "
                             "disputed nodes", count);
        }
    }
    if (!nodes) {
        BOX_LOOP(votes[i] = votes[i] >= 4;)
        return CLS_OK;
    }
    count = 0;
    BOX_LOOP(if (votes[i] > 0 && votes[i] < 6) nodes[count++] = i; votes[i] = votes[i] == 6;)
#undef BOX_LOOP
    enum { THREADS = 8 };
    pthread_t th[THREADS];
    gwn_job jobs[THREADS];
    int started = 0;
    for (int t = 0; t < THREADS; ++t) {
        jobs[t] = (gwn_job){tree, ctr, L, nodes, count, votes, THREADS, t};
        if (pthread_create(&th[t], NULL, gwn_worker, &jobs[t]) == 0)
            started |= 1 << t;
        else
            gwn_worker(&jobs[t]);
    }
    for (int t = 0; t < THREADS; ++t)
        if (started & (1 << t))
            pthread_join(th[t], NULL);
    free(nodes);
    cls__winding_free(tree);
    return CLS_OK;
}

/* ---- fBm value noise, deterministic for a seed */
static double hash3(int x, int y, int z, uint32_t seed)
{
    uint32_t h = seed ^ 0x9e3779b9u;
    h ^= (uint32_t)x * 0x85ebca6bu; h = (h << 13) | (h >> 19);
    h ^= (uint32_t)y * 0xc2b2ae35u; h = (h << 13) | (h >> 19);
    h ^= (uint32_t)z * 0x27d4eb2fu;
    h ^= h >> 16; h *= 0x7feb352du; h ^= h >> 15; h *= 0x846ca68bu; h ^= h >> 16;
    return (double)h / 4294967295.0;
}

static double value_noise(double x, double y, double z, uint32_t seed)
{
    double fx = floor(x), fy = floor(y), fz = floor(z);
    int ix = (int)fx, iy = (int)fy, iz = (int)fz;
    double tx = x - fx, ty = y - fy, tz = z - fz;
    tx = tx * tx * (3 - 2 * tx); ty = ty * ty * (3 - 2 * ty); tz = tz * tz * (3 - 2 * tz);
    double acc = 0;
    for (int k = 0; k < 8; ++k) {
        int dx = k & 1, dy = (k >> 1) & 1, dz = (k >> 2) & 1;
        double w = (dx ? tx : 1 - tx) * (dy ? ty : 1 - ty) * (dz ? tz : 1 - tz);
        acc += w * hash3(ix + dx, iy + dy, iz + dz, seed);
    }
    return acc;
}

/* CLS_FIELD_BASE_OCTAVES (five) octaves, gain 1/2: result in [0, 1]. The
 * render's field evaluates the same in float (kernels/field.cl). */
static double fbm01(double x, double y, double z, uint32_t seed)
{
    double sum = 0, amp = 0.5, norm = 0;
    for (int o = 0; o < CLS_FIELD_BASE_OCTAVES; ++o) {
        sum += amp * value_noise(x, y, z, seed + (uint32_t)o * 101u);
        norm += amp;
        x *= 2.03; y *= 2.03; z *= 2.03;
        amp *= 0.5;
    }
    return sum / norm;
}

/* Chamfer distance (in lattice units) from each inside node to the nearest
 * outside node: two raster sweeps with 26-neighbour weights 1, sqrt 2, sqrt 3. */
static void chamfer(const lattice *L, const unsigned char *inside, float *dist)
{
    size_t total = (size_t)L->n[0] * L->n[1] * L->n[2];
    for (size_t i = 0; i < total; ++i)
        dist[i] = inside[i] ? 1e30f : 0.0f;
    for (int sweep = 0; sweep < 2; ++sweep) {
        int s = sweep ? -1 : 1;
        for (int kk = 0; kk < L->n[2]; ++kk)
            for (int jj = 0; jj < L->n[1]; ++jj)
                for (int ii = 0; ii < L->n[0]; ++ii) {
                    int k = sweep ? L->n[2] - 1 - kk : kk, j = sweep ? L->n[1] - 1 - jj : jj,
                        i = sweep ? L->n[0] - 1 - ii : ii;
                    size_t id = lat_index(L, i, j, k);
                    if (!inside[id])
                        continue;
                    float best = dist[id];
                    for (int dz = -1; dz <= 0; ++dz)
                        for (int dy = -1; dy <= 1; ++dy)
                            for (int dx = -1; dx <= 1; ++dx) {
                                if (dz == 0 && (dy > 0 || (dy == 0 && dx >= 0)))
                                    continue; /* only already-visited neighbours */
                                int x = i + s * dx, y = j + s * dy, z = k + s * dz;
                                float c = (float)sqrt((double)(dx * dx + dy * dy + dz * dz));
                                float nd = (x < 0 || y < 0 || z < 0 || x >= L->n[0] ||
                                            y >= L->n[1] || z >= L->n[2])
                                               ? c /* outside the lattice is outside */
                                               : dist[lat_index(L, x, y, z)] + c;
                                if (nd < best)
                                    best = nd;
                            }
                    dist[id] = best;
                }
    }
}

/* ---- the spacing the scene needs (issue 6, item 1) */

/* Points across the thinnest part of a mesh, and the spacing per mean free
 * path: at the defaults (sigma_e = 12 / size, D = 1) 0.3 mean free paths is
 * size / 40, the fixed default this rule replaced. */
#define CLS_POINTS_ACROSS 3.5
#define CLS_SPACING_PER_MFP 0.3
#define CLS_THICKNESS_SAMPLES 256
/* The pair budget: pairs a scattering pass may visit, about 5 s a pass on two
 * CPU cores (PoCL, ~2e7 pairs/s) and a fraction of a second on a GPU. It wins:
 * a thin part it leaves under CLS_POINTS_MIN_ACROSS points across is warned
 * about (with the cost of resolving it), and keeps them only with keep_thin. */
#define CLS_PAIR_BUDGET 1e8
#define CLS_POINTS_MIN_ACROSS 2.5
/* Points of the lattice the estimate fills when the spacing is finer (about
 * a tenth of a second of fill for the teapot's 6,320 triangles). */
#define CLS_PAIR_SAMPLE_POINTS 20000
/* Point-source pairs drawn: the relative noise of p is sqrt((1 - p) / (S p)),
 * under 1 % wherever p >= 0.15. */
#define CLS_PAIR_SAMPLES 65536
#define CLS_PAIR_EPS 0.05         /* the solve's default eps */

/* Pairs a pass visits at spacing h: N = volume / h^3 points, each with the
 * points within the cutoff r_c (at most all N). Both factors go as h^-3. */
static double pairs_estimate(double volume, double h, double rc)
{
    double n = volume / (h * h * h), k = 4.0 / 3.0 * M_PI * rc * rc * rc / (h * h * h);
    return n * fmin(n, k);
}

/* Moller-Trumbore: the ray parameter of the hit, or -1. */
static double ray_tri(const double o[3], const double d[3], const double *v)
{
    double e1[3], e2[3], pv[3], tv[3], qv[3];
    for (int c = 0; c < 3; ++c) {
        e1[c] = v[3 + c] - v[c];
        e2[c] = v[6 + c] - v[c];
    }
    pv[0] = d[1] * e2[2] - d[2] * e2[1];
    pv[1] = d[2] * e2[0] - d[0] * e2[2];
    pv[2] = d[0] * e2[1] - d[1] * e2[0];
    double det = e1[0] * pv[0] + e1[1] * pv[1] + e1[2] * pv[2];
    if (det == 0.0)
        return -1;
    double inv = 1.0 / det;
    for (int c = 0; c < 3; ++c)
        tv[c] = o[c] - v[c];
    double u = (tv[0] * pv[0] + tv[1] * pv[1] + tv[2] * pv[2]) * inv;
    if (u < 0.0 || u > 1.0)
        return -1;
    qv[0] = tv[1] * e1[2] - tv[2] * e1[1];
    qv[1] = tv[2] * e1[0] - tv[0] * e1[2];
    qv[2] = tv[0] * e1[1] - tv[1] * e1[0];
    double w = (d[0] * qv[0] + d[1] * qv[1] + d[2] * qv[2]) * inv;
    if (w < 0.0 || u + w > 1.0)
        return -1;
    return (e2[0] * qv[0] + e2[1] * qv[1] + e2[2] * qv[2]) * inv;
}

static int cmp_float(const void *a, const void *b)
{
    float x = *(const float *)a, y = *(const float *)b;
    return (x > y) - (x < y);
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* The thickness of a mesh's thinnest parts: at CLS_THICKNESS_SAMPLES surface
 * points, spread evenly by area, a ray goes inwards along the normal to the
 * next surface it meets (the local chord); the estimate is the 5th percentile
 * of those chords, so that a thin part covering a twentieth of the surface
 * (the bunny's ears, a sheet's faces) sets it while one sliver triangle or a
 * crease does not. The inward side is found from the sign of the enclosed
 * volume, so inverted meshes work too. Returns 0 when no chord closes (an
 * open mesh, or a flat one, or sample is 0: only the volume is wanted);
 * *volume gets |enclosed volume|. Costs samples x
 * ntri ray-triangle tests: 256 samples, fewer (down to 32) above 120,000
 * triangles so that the work stays near 3e7 tests (0.1-0.2 s). */
static double mesh_thickness(const tri_set *m, double *volume, int sample)
{
    *volume = 0;
    if (m->ntri == 0)
        return 0;
    double c0[3] = {m->tri[0], m->tri[1], m->tri[2]};
    double vol = 0, area = 0;
    double *cum = malloc(m->ntri * sizeof *cum);
    if (!cum)
        return 0;
    for (size_t t = 0; t < m->ntri; ++t) {
        const double *v = m->tri + 9 * t;
        double a[3], b[3], c[3], n[3];
        for (int k = 0; k < 3; ++k) {
            a[k] = v[k] - c0[k];
            b[k] = v[3 + k] - c0[k];
            c[k] = v[6 + k] - c0[k];
        }
        vol += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
                a[2] * (b[0] * c[1] - b[1] * c[0])) / 6.0;
        for (int k = 0; k < 3; ++k) {
            b[k] -= a[k];
            c[k] -= a[k];
        }
        n[0] = b[1] * c[2] - b[2] * c[1];
        n[1] = b[2] * c[0] - b[0] * c[2];
        n[2] = b[0] * c[1] - b[1] * c[0];
        area += 0.5 * sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        cum[t] = area;
    }
    *volume = fabs(vol);
    if (!sample || !(area > 0) || vol == 0.0) {
        free(cum);
        return 0;
    }
    double inward = vol > 0 ? -1.0 : 1.0; /* positive volume: normals point out */
    /* Each triangle's bounding ball (centre at the vertices' mean): a ray
     * that passes it by, or meets it only behind the nearest hit so far,
     * skips the exact test (conservatively, with margins: the same chords to
     * the bit, at a third of the cost on the bunny). */
    double *ball = malloc(m->ntri * 4 * sizeof *ball);
    if (!ball) {
        free(cum);
        return 0;
    }
    cls__triangle_balls(m->tri, m->ntri, NULL, ball);
    double chords[CLS_THICKNESS_SAMPLES];
    int nch = 0, samples = CLS_THICKNESS_SAMPLES;
    if ((double)m->ntri * samples > 3e7)
        samples = (int)fmax(32.0, 3e7 / (double)m->ntri);
    size_t j = 0;
    for (int q = 0; q < samples; ++q) {
        double target = (q + 0.5) / samples * area;
        while (j + 1 < m->ntri && cum[j] < target)
            ++j;
        const double *v = m->tri + 9 * j;
        double e1[3], e2[3], n[3], o[3];
        for (int k = 0; k < 3; ++k) {
            e1[k] = v[3 + k] - v[k];
            e2[k] = v[6 + k] - v[k];
            o[k] = (v[k] + v[3 + k] + v[6 + k]) / 3.0;
        }
        n[0] = e1[1] * e2[2] - e1[2] * e2[1];
        n[1] = e1[2] * e2[0] - e1[0] * e2[2];
        n[2] = e1[0] * e2[1] - e1[1] * e2[0];
        double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        if (!(len > 0))
            continue;
        for (int k = 0; k < 3; ++k)
            n[k] *= inward / len;
        double best = INFINITY;
        for (size_t t = 0; t < m->ntri; ++t) {
            if (t == j)
                continue;
            const double *bl = ball + 4 * t;
            double wx = bl[0] - o[0], wy = bl[1] - o[1], wz = bl[2] - o[2];
            double tc = wx * n[0] + wy * n[1] + wz * n[2]; /* n is a unit vector */
            double w2 = wx * wx + wy * wy + wz * wz, perp2 = w2 - tc * tc;
            /* margins far above the rounding of tc, and of perp2 (of w2's order) */
            double slack = 1e-9 * (fabs(tc) + bl[3]);
            if (tc + bl[3] + slack < 0 || tc - bl[3] - slack >= best ||
                perp2 > (bl[3] + slack) * (bl[3] + slack) + 1e-12 * w2)
                continue;
            double h = ray_tri(o, n, m->tri + 9 * t);
            /* a hit at the start is a neighbour sharing the sample's edge */
            if (h > 1e-9 * sqrt(len) && h < best)
                best = h;
        }
        if (isfinite(best))
            chords[nch++] = best;
    }
    free(cum);
    free(ball);
    if (nch == 0)
        return 0;
    qsort(chords, (size_t)nch, sizeof chords[0], cmp_double);
    return chords[(size_t)(0.05 * (nch - 1))];
}

/* One entry of the point set's mesh table, by name (the default cloud's
 * puffs share one). */
static cls__points_mesh *mesh_entry(cls_points *pts, const char *name)
{
    /* Entries hold the name cut to their field: compare the cut name, or a
     * long name would never find its own entry. */
    char key[sizeof pts->mesh[0].name];
    snprintf(key, sizeof key, "%s", name);
    for (size_t i = 0; i < pts->nmesh; ++i)
        if (!strcmp(pts->mesh[i].name, key))
            return &pts->mesh[i];
    cls__points_mesh *e = &pts->mesh[pts->nmesh++];
    memset(e, 0, sizeof *e);
    memcpy(e->name, key, sizeof key);
    return e;
}

/* What a fill was asked for, checked, with its defaults resolved. */
typedef struct fill_plan {
    const cls_points_options *opt;
    double lo[3], hi[3], ctr[3], size;
    double dens, noise, nscale, edge, quality, sigma;
    size_t max_points, budget;
    const cls__volume_grid *grid; /* the scene's density volume; NULL: meshes */
} fill_plan;

/* The scene's extent and the options, checked. */
static cls_status plan_fill(const cls_scene *scene, const cls_points_options *opt, fill_plan *f)
{
    memset(f, 0, sizeof *f);
    f->opt = opt;
    if (scene->ntri == 0 && !scene->volume)
        return cls__fail(CLS_ERROR_EMPTY_SCENE, "the scene has no cloud triangles");
    if (scene->ntri && scene->volume)
        return cls__fail(CLS_ERROR_UNSUPPORTED,
                         "the scene holds triangle meshes and the volume %s: fill one or the "
                         "other (one lattice cannot follow both)",
                         scene->volume->path);
    cls_scene_bounds(scene, f->lo, f->hi);
    for (int c = 0; c < 3; ++c) {
        f->ctr[c] = f->lo[c] + 0.5 * (f->hi[c] - f->lo[c]); /* lo + hi can overflow */
        if (f->hi[c] - f->lo[c] > f->size)
            f->size = f->hi[c] - f->lo[c];
    }
    const double size = f->size;
    if (!(size > 0) || !isfinite(size))
        return cls__fail(CLS_ERROR_EMPTY_SCENE, "the cloud meshes have no extent (all vertices "
                                                "coincide)");
    /* The kernels work in float relative to the cloud's centre: h^3 and the
     * squared distances must stay inside float's exponent range. */
    if (size < 1e-9 || size > 1e12)
        return cls__fail(CLS_ERROR_UNSUPPORTED,
                         "the cloud is %g units across: sizes from 1e-9 to 1e12 scene units are "
                         "supported (scale the scene)",
                         size);
    f->dens = opt->density == 0.0 ? 1.0 : opt->density;
    if (!(f->dens > 0.0 && f->dens <= 1.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "density: %g must lie in (0, 1]", f->dens);
    f->noise = opt->noise > 0 ? opt->noise : 0.0;
    if (!(f->noise <= 1.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "noise: %g must lie in [0, 1]", f->noise);
    if (!(opt->noise_scale >= 0.0) || !isfinite(opt->noise_scale))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "noise_scale: %g must be a positive length (0 = a third of the size)",
                         opt->noise_scale);
    f->nscale = opt->noise_scale > 0 ? opt->noise_scale : size / 3.0;
    f->edge = opt->edge_rel > 0 ? opt->edge_rel * size : opt->edge;
    if (!(opt->edge_rel >= 0.0) || !isfinite(opt->edge_rel))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "edge_rel: %g must be >= 0", opt->edge_rel);
    if (!(f->edge >= 0.0) || !isfinite(f->edge))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "edge: %g must be >= 0", f->edge);
    /* No point lies deeper than half the largest extent below the surface: a
     * wider soft edge leaves every point faint and the cloud all but gone. */
    if (f->edge > 0.5 * size)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "%s: %g is wider than half the cloud (%g): no point would reach its "
                         "full density",
                         opt->edge_rel > 0 ? "edge_rel" : "edge",
                         opt->edge_rel > 0 ? opt->edge_rel : f->edge, 0.5 * size);
    /* The extent rule caps the automatic spacing at size / (CLS_EXTENT_POINTS x
     * quality): below CLS_QUALITY_MIN that leaves fewer than 2 points across the
     * cloud (and at 1e-300 a spacing larger than the cloud, which would be
     * blamed on the spacing). */
    f->quality = opt->quality == 0.0 ? 1.0 : opt->quality;
    if (!(f->quality >= CLS_QUALITY_MIN && f->quality <= 1000.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "quality: %g must lie in [%g, 1000] (below %g the automatic spacing, "
                         "at most the extent / (%g x quality), leaves fewer than 2 points across "
                         "the cloud)",
                         opt->quality, CLS_QUALITY_MIN, CLS_QUALITY_MIN, CLS_EXTENT_POINTS);
    /* The extinction the solve will use (physics/medium.c, the same default). */
    cls_status s = cls__extinction(opt->sigma_e, opt->sigma_e_rel, size, &f->sigma);
    if (s != CLS_OK)
        return s;
    if (opt->pair_budget != 0.0 && !(opt->pair_budget >= 1e3 && opt->pair_budget <= 1e15))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "pair_budget: %g must lie in [1e3, 1e15]",
                         opt->pair_budget);
    if (opt->view) { /* the render the points are for, checked as the render will */
        s = cls_render_check_options(NULL, opt->view);
        if (s != CLS_OK)
            return s;
    }
    f->grid = scene->volume;
    f->max_points = opt->max_points ? opt->max_points : (size_t)16 << 20;
    f->budget = opt->point_budget ? opt->point_budget : (size_t)1 << 20;
    if (f->budget > f->max_points)
        f->budget = f->max_points;
    return CLS_OK;
}

/* The meshes of a fill: each part's triangles, thickness, volume and points,
 * and the table of named meshes (cls__points_mesh) they add up to. */
typedef struct fill_meshes {
    size_t nparts;
    tri_set *parts;
    double *thick, *pvol, volume;
    size_t *ppoints;
    cls_points names; /* only its mesh table, for mesh_entry() */
} fill_meshes;

static void free_meshes(fill_meshes *fm)
{
    free(fm->parts);
    free(fm->thick);
    free(fm->pvol);
    free(fm->ppoints);
    free(fm->names.mesh);
}

static const char *part_name(const cls_scene *scene, size_t m)
{
    return scene->nmesh && scene->mesh[m].name ? scene->mesh[m].name : "mesh";
}

/* The meshes: thickness and volume of each (the default cloud's puffs are
 * separate meshes under one name; the table groups them by name), and the
 * spacing each named mesh needs with the rule that sets it (with a given
 * spacing, the mean free path's only). */
static cls_status measure_meshes(const cls_scene *scene, const fill_plan *f, fill_meshes *fm)
{
    memset(fm, 0, sizeof *fm);
    const cls_points_options *opt = f->opt;
    size_t nparts = fm->nparts = scene->nmesh ? scene->nmesh : 1;
    fm->parts = malloc(nparts * sizeof *fm->parts);
    fm->thick = malloc(nparts * sizeof *fm->thick);
    fm->pvol = malloc(nparts * sizeof *fm->pvol);
    fm->ppoints = calloc(nparts, sizeof *fm->ppoints);
    fm->names.mesh = calloc(nparts, sizeof *fm->names.mesh);
    if (!fm->parts || !fm->thick || !fm->pvol || !fm->ppoints || !fm->names.mesh)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "points: out of host memory");
    if (opt->progress)
        opt->progress(opt->progress_user, "measuring meshes", 0, (int)nparts);
    for (size_t m = 0; m < nparts; ++m) {
        if (scene->nmesh)
            fm->parts[m] = (tri_set){scene->tri + 9 * scene->mesh[m].first_tri,
                                     scene->mesh[m].tri_count};
        else
            fm->parts[m] = (tri_set){scene->tri, scene->ntri};
        /* a given spacing needs no thickness (the fuzzer's and the asset runs' time) */
        fm->thick[m] = mesh_thickness(&fm->parts[m], &fm->pvol[m],
                                      opt->spacing == 0.0 && opt->spacing_rel == 0.0);
        if (opt->progress)
            opt->progress(opt->progress_user, "measuring meshes", (int)(m + 1), (int)nparts);
    }
    double mfp = 1.0 / (f->sigma * f->dens);
    for (size_t m = 0; m < nparts; ++m)
        fm->volume += fm->pvol[m];
    if (!(fm->volume > 0))
        fm->volume = (f->hi[0] - f->lo[0]) * (f->hi[1] - f->lo[1]) * (f->hi[2] - f->lo[2]);
    for (size_t m = 0; m < nparts; ++m) {
        cls__points_mesh *e = mesh_entry(&fm->names, part_name(scene, m));
        double need = CLS_SPACING_PER_MFP * mfp / f->quality;
        const char *why = "mean free path";
        if (fm->thick[m] > 0 && fm->thick[m] / (CLS_POINTS_ACROSS * f->quality) < need) {
            need = fm->thick[m] / (CLS_POINTS_ACROSS * f->quality);
            why = "thinnest part";
        }
        if (e->triangles == 0 || need < e->spacing_needed) {
            e->spacing_needed = need;
            e->rule = why;
        }
        if (fm->thick[m] > 0 && (e->thickness == 0 || fm->thick[m] < e->thickness))
            e->thickness = fm->thick[m];
        e->triangles += fm->parts[m].ntri;
        e->volume += fm->pvol[m];
    }
    return CLS_OK;
}

/* What the spacing rules decided, for the point set and its stats. */
typedef struct spacing_plan {
    double h;
    char rule[320];
    const char *name;         /* cls_points_stats.rule_name */
    double footprint;         /* the view's pixel footprint at the cloud; 0 = no view */
    char warnings[2048];
} spacing_plan;

/* Pairs a pass at spacing h from the sample: a / h^6 (see pair_plan). */
typedef struct pair_plan {
    double a;                 /* pairs a pass = a / h^6 */
    double rc, dmed;          /* the cutoff the solve will take, and the median density */
    double hs;                /* the spacing of the lattice sampled; 0: none (bulk formula) */
} pair_plan;

/* The lattice of spacing h over the cloud's box, centred on it. */
static cls_status make_lattice(const fill_plan *f, double h, lattice *L, size_t *total)
{
    L->h = h;
    double nodes = 1;
    /* A small irrational offset keeps lattice columns off mesh vertices and
     * axis-aligned faces, where crossings would be ambiguous. */
    const double jitter = 0.01734 * h;
    for (int c = 0; c < 3; ++c) {
        double ext = f->hi[c] - f->lo[c];
        double n = ceil(ext / h) + 1;
        nodes *= n;
        L->n[c] = (int)fmin(n, 2e9);
        L->x0[c] = -0.5 * (n - 1) * h + jitter * (c + 1);
    }
    if (nodes > 16.0 * (double)f->max_points || nodes > 2e9)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "spacing: %g gives a lattice of %.3g nodes for a cloud %g across "
                         "(at most %zu points are allowed)",
                         h, nodes, f->size, f->max_points);
    *total = (size_t)nodes;
    return CLS_OK;
}

/* Marks the lattice nodes inside the meshes: each mesh is filled on its own
 * (within its bounding box) and the union taken; a point belongs to the first
 * mesh that holds it. *n gets the points. A fill that is not `final` (the
 * pair estimate's) settles disputed nodes by their votes and reports no
 * progress. */
static cls_status fill_lattice(const fill_plan *f, fill_meshes *fm, const lattice *L,
                               size_t total, unsigned char *inside, size_t *n, int final)
{
    const cls_points_options *opt = f->opt;
    int report = final && opt->progress;
    if (report)
        opt->progress(opt->progress_user, "filling meshes", 0, (int)fm->nparts);
    unsigned char *votes = malloc(total);
    if (!votes)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "lattice of %zu nodes: out of host memory",
                         total);
    const double h = L->h;
    cls_status s = CLS_OK;
    *n = 0;
    for (size_t m = 0; m < fm->nparts && s == CLS_OK; ++m) {
        const tri_set *ts = &fm->parts[m];
        if (ts->ntri == 0)
            continue;
        int box[6] = {INT32_MAX, -1, INT32_MAX, -1, INT32_MAX, -1};
        for (size_t q = 0; q < 3 * ts->ntri; ++q)
            for (int c = 0; c < 3; ++c) {
                double u = (ts->tri[3 * q + c] - f->ctr[c] - L->x0[c]) / h;
                int i0 = (int)fmax(floor(u) - 1, 0), i1 = (int)fmin(ceil(u) + 1, L->n[c] - 1);
                if (i0 < box[2 * c]) box[2 * c] = i0;
                if (i1 > box[2 * c + 1]) box[2 * c + 1] = i1;
            }
        memset(votes, 0, total);
        for (int a = 0; a < 3 && s == CLS_OK; ++a)
            s = vote_axis(ts, f->ctr, L, a, votes);
        if (s != CLS_OK)
            break;
        s = settle_disputed(ts, f->ctr, L, votes, box, !final);
        if (s != CLS_OK)
            break;
        for (int k = box[4]; k <= box[5]; ++k)
            for (int j = box[2]; j <= box[3]; ++j)
                for (int i = box[0]; i <= box[1]; ++i) {
                    size_t id = lat_index(L, i, j, k);
                    if (votes[id] && !inside[id]) {
                        inside[id] = 1;
                        fm->ppoints[m]++;
                        (*n)++;
                    }
                }
        if (report)
            opt->progress(opt->progress_user, "filling meshes", (int)(m + 1), (int)fm->nparts);
    }
    free(votes);
    if (s != CLS_OK)
        return s;
    if (*n == 0)
        return cls__fail(CLS_ERROR_EMPTY_SCENE,
                         "no lattice point lies inside the cloud meshes at spacing %g (a "
                         "flat, open or degenerate mesh, or a spacing too coarse)",
                         h);
    if (*n > f->max_points)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "spacing: %g gives %zu points, more than the limit of %zu", h, *n,
                         f->max_points);
    return CLS_OK;
}

/* The density of inside node id at local position (x, y, z): base x fBm
 * noise x a smoothstep of its depth below the surface (sdf, the signed
 * distance on the lattice; NULL: the chamfer depth in dist, NULL without a
 * soft edge). The render's fine field (kernels/field.cl) is the same
 * function of position, so the points sample the field it draws. */
static double node_density(const fill_plan *f, const lattice *L, const float *dist,
                           const float *sdf, size_t id, double x, double y, double z)
{
    double d = f->dens;
    if (f->noise > 0)
        d *= (1.0 - f->noise) +
             f->noise * fbm01(x / f->nscale, y / f->nscale, z / f->nscale, f->opt->seed);
    if (f->edge > 0 && (sdf || dist)) {
        /* the surface lies about half a spacing beyond the last node */
        double depth = sdf ? -(double)sdf[id] : (dist[id] - 0.5) * L->h;
        double t = depth / f->edge;
        t = t < 0 ? 0 : t > 1 ? 1 : t;
        d *= t * t * (3 - 2 * t);
    }
    return d;
}

/* The inside nodes become points with their node_density; with sdf, each
 * keeps its distance and the outside nodes next to the cloud become the
 * field's shell (cls_points.sdf, .shell). */
static cls_status place_points(const fill_plan *f, const lattice *L, const unsigned char *inside,
                               const float *dist, const float *sdf, cls_points *pts)
{
    const double h = L->h;
    size_t m = 0, nshell = 0;
    if (sdf) {
        size_t total = (size_t)L->n[0] * L->n[1] * L->n[2];
        for (size_t id = 0; id < total; ++id)
            nshell += !inside[id] && isfinite(sdf[id]);
        pts->sdf = malloc((pts->n ? pts->n : 1) * sizeof *pts->sdf);
        pts->shell = malloc((nshell ? nshell : 1) * 4 * sizeof *pts->shell);
        if (!pts->sdf || !pts->shell)
            return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "density field: out of host memory");
        pts->nshell = nshell;
        pts->field = (cls__field_spec){f->dens, f->noise, f->nscale, f->edge, f->opt->seed, f->quality};
    }
    nshell = 0;
    for (int k = 0; k < L->n[2]; ++k)
        for (int j = 0; j < L->n[1]; ++j)
            for (int i = 0; i < L->n[0]; ++i) {
                size_t id = lat_index(L, i, j, k);
                double x = L->x0[0] + i * h, y = L->x0[1] + j * h, z = L->x0[2] + k * h;
                if (!inside[id]) {
                    if (sdf && isfinite(sdf[id])) {
                        float *e = pts->shell + 4 * nshell++;
                        e[0] = (float)x; e[1] = (float)y; e[2] = (float)z; e[3] = sdf[id];
                    }
                    continue;
                }
                double d = node_density(f, L, dist, sdf, id, x, y, z);
                pts->p[3 * m] = (float)x;
                pts->p[3 * m + 1] = (float)y;
                pts->p[3 * m + 2] = (float)z;
                pts->d[m] = (float)d;
                pts->r[m] = 1.0f;
                if (sdf)
                    pts->sdf[m] = sdf[id];
                m++;
            }
    return CLS_OK;
}

/* ---- a density volume (a VDB grid, model/volume.c) instead of meshes */

/* The volume as the one "mesh" of the spacing rules: no thinnest part (the
 * grid's own falloff is its shape), its volume that of the voxels with a
 * value, the mean-free-path rule at the base density. */
static cls_status measure_volume(const cls__volume_grid *g, const fill_plan *f, fill_meshes *fm)
{
    memset(fm, 0, sizeof *fm);
    fm->nparts = 1;
    fm->parts = calloc(1, sizeof *fm->parts);
    fm->thick = calloc(1, sizeof *fm->thick);
    fm->pvol = calloc(1, sizeof *fm->pvol);
    fm->ppoints = calloc(1, sizeof *fm->ppoints);
    fm->names.mesh = calloc(1, sizeof *fm->names.mesh);
    if (!fm->parts || !fm->thick || !fm->pvol || !fm->ppoints || !fm->names.mesh)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "points: out of host memory");
    fm->pvol[0] = fm->volume = g->volume;
    cls__points_mesh *e = mesh_entry(&fm->names, g->grid);
    e->spacing_needed = CLS_SPACING_PER_MFP / (f->sigma * f->dens) / f->quality;
    e->rule = "mean free path";
    e->volume = g->volume;
    return CLS_OK;
}

/* The density of a lattice node (local position x): the grid's, times the
 * base density and the noise as on meshes. */
static double volume_density(const fill_plan *f, const cls__volume_grid *g, const double x[3])
{
    double w[3] = {f->ctr[0] + x[0], f->ctr[1] + x[1], f->ctr[2] + x[2]};
    double d = cls__volume_grid_sample(g, w);
    if (d <= 0)
        return 0;
    d *= f->dens;
    if (f->noise > 0)
        d *= (1.0 - f->noise) + f->noise * fbm01(x[0] / f->nscale, x[1] / f->nscale,
                                                 x[2] / f->nscale, f->opt->seed);
    return d;
}

/* The lattice nodes where the volume has density become points (pts NULL:
 * only counted into *n). */
static void place_volume(const fill_plan *f, const cls__volume_grid *g, const lattice *L,
                         cls_points *pts, size_t *n)
{
    size_t m = 0;
    for (int k = 0; k < L->n[2]; ++k)
        for (int j = 0; j < L->n[1]; ++j)
            for (int i = 0; i < L->n[0]; ++i) {
                double x[3] = {L->x0[0] + i * L->h, L->x0[1] + j * L->h, L->x0[2] + k * L->h};
                double d = volume_density(f, g, x);
                if (!(d > 0))
                    continue;
                if (pts) {
                    for (int c = 0; c < 3; ++c)
                        pts->p[3 * m + c] = (float)x[c];
                    pts->d[m] = (float)fmin(d, 1.0);
                    pts->r[m] = 1.0f;
                }
                m++;
            }
    *n = m;
}

/* ---- the pairs a pass, estimated from a fill of the cloud
 *
 * The solve's pass visits, for every point, the points within the cutoff r_c
 * (sized by the median density) whose transmittance exp(-d sigma_e (D_i +
 * D_j) / 2) is at least eps. At spacing h that is n(h) x (4/3 pi r_c^3 / h^3)
 * x p, with p the chance that a source drawn uniformly in the cutoff sphere
 * of a point lies in the cloud and passes eps: p is drawn here from a filled
 * lattice (its points, densities and inside nodes), and n(h) h^3 and p do not
 * depend on h, so pairs = a / h^6 with a = n h^3 4/3 pi r_c^3 p. */


/* splitmix64 in [0, 1): the estimate is the same on every run. */
static double rnd01(uint64_t *state)
{
    uint64_t z = (*state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    z ^= z >> 31;
    return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}

/* A filled lattice: inside flags and soft-edge distances (meshes), or the
 * volume's grid. */
typedef struct lattice_field {
    const fill_plan *f;
    const lattice *L;
    const unsigned char *inside;
    const float *dist;
} lattice_field;

/* The density of the point at node (i, j, k), or -1 where there is none. */
static double field_density(const lattice_field *lf, int i, int j, int k)
{
    const lattice *L = lf->L;
    if (i < 0 || j < 0 || k < 0 || i >= L->n[0] || j >= L->n[1] || k >= L->n[2])
        return -1;
    double x[3] = {L->x0[0] + i * L->h, L->x0[1] + j * L->h, L->x0[2] + k * L->h};
    if (lf->f->grid) {
        double d = volume_density(lf->f, lf->f->grid, x);
        return d > 0 ? fmin(d, 1.0) : -1;
    }
    size_t id = lat_index(L, i, j, k);
    return lf->inside[id] ? node_density(lf->f, L, lf->dist, NULL, id, x[0], x[1], x[2]) : -1;
}

/* The pair plan of the points pts filled on lf's lattice. */
static cls_status estimate_pairs(const lattice_field *lf, const cls_points *pts, pair_plan *pp)
{
    const fill_plan *f = lf->f;
    const lattice *L = lf->L;
    const size_t S = CLS_PAIR_SAMPLES, n = pts->n;
    memset(pp, 0, sizeof *pp);
    if (n == 0)
        return CLS_OK;
    uint32_t *pick = malloc(S * sizeof *pick);
    float *dd = malloc(S * sizeof *dd);
    if (!pick || !dd) {
        free(pick);
        free(dd);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "points: out of host memory");
    }
    uint64_t state = 0x636c7363u; /* "clsc" */
    for (size_t q = 0; q < S; ++q) {
        pick[q] = (uint32_t)fmin(rnd01(&state) * (double)n, (double)(n - 1));
        dd[q] = pts->d[pick[q]];
    }
    /* the solve's median density (physics/medium.c), from the drawn points */
    qsort(dd, S, sizeof *dd, cmp_float);
    double dmed = dd[S / 2];
    if (!(dmed > 0))
        dmed = dd[S - 1] > 0 ? dd[S - 1] : 1.0;
    /* The solve's extinction and cutoff cap follow the scene's extent that
     * the spacing was planned with (physics/medium.c, cls__points_extent). */
    double size = f->size, sigma;
    cls_status s = cls__extinction(f->opt->sigma_e, f->opt->sigma_e_rel, size, &sigma);
    if (s != CLS_OK) {
        free(pick);
        free(dd);
        return s;
    }
    const double neg_log_eps = -log(CLS_PAIR_EPS);
    const double rc = fmin(neg_log_eps / (sigma * dmed), size * 1.7321 + L->h);
    size_t hits = 0;
    for (size_t q = 0; q < S; ++q) {
        double u[3], r2;
        do {
            for (int c = 0; c < 3; ++c)
                u[c] = 2.0 * rnd01(&state) - 1.0;
            r2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
        } while (r2 > 1.0);
        const float *x = pts->p + 3 * (size_t)pick[q];
        int node[3];
        for (int c = 0; c < 3; ++c)
            node[c] = (int)lround((x[c] + rc * u[c] - L->x0[c]) / L->h);
        double dy = field_density(lf, node[0], node[1], node[2]);
        if (dy >= 0 && rc * sqrt(r2) * 0.5 * (pts->d[pick[q]] + dy) * sigma <= neg_log_eps)
            hits++;
    }
    free(pick);
    free(dd);
    double h3 = L->h * L->h * L->h;
    pp->a = (double)n * h3 * (4.0 / 3.0 * M_PI * rc * rc * rc) * ((double)hits / (double)S);
    pp->rc = rc;
    pp->dmed = dmed;
    pp->hs = L->h;
    return CLS_OK;
}

/* The pair plan from a fill of the cloud at spacing hs. Where that fill
 * finds no point (a coarse lattice misses thin meshes), the bulk formula of
 * the meshes' volume at the base density stands in. */
static cls_status sample_pairs(const fill_plan *f, const fill_meshes *fm, double hs,
                               pair_plan *pp)
{
    lattice L;
    size_t total = 0, n = 0;
    unsigned char *inside = NULL;
    float *dist = NULL;
    cls_points *pts = NULL;
    fill_meshes scratch = *fm; /* the fill counts points per part: not into fm */
    scratch.ppoints = NULL;
    cls_status s = make_lattice(f, hs, &L, &total);
    if (s == CLS_OK && f->grid) {
        place_volume(f, f->grid, &L, NULL, &n);
    } else if (s == CLS_OK) {
        inside = calloc(total, 1);
        scratch.ppoints = calloc(fm->nparts, sizeof *scratch.ppoints);
        s = inside && scratch.ppoints
                ? fill_lattice(f, &scratch, &L, total, inside, &n, 0)
                : cls__fail(CLS_ERROR_OUT_OF_MEMORY, "points: out of host memory");
        if (s == CLS_OK && f->edge > 0) {
            if ((dist = malloc(total * sizeof *dist)))
                chamfer(&L, inside, dist);
            else
                s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "points: out of host memory");
        }
    }
    if (s == CLS_OK && n > 0)
        s = cls__points_alloc(n, &pts);
    if (s == CLS_OK && n > 0) {
        if (f->grid)
            place_volume(f, f->grid, &L, pts, &n);
        else
            s = place_points(f, &L, inside, dist, NULL, pts);
        lattice_field lf = {f, &L, inside, dist};
        if (s == CLS_OK)
            s = estimate_pairs(&lf, pts, pp);
    }
    if (s != CLS_OK && s != CLS_ERROR_OUT_OF_MEMORY) {
        s = CLS_OK; /* no point, or too many: the bulk formula */
        n = 0;
    }
    if (s == CLS_OK && n == 0) {
        cls__clear_error();
        double rc = -log(CLS_PAIR_EPS) / (f->sigma * f->dens);
        memset(pp, 0, sizeof *pp);
        pp->a = pairs_estimate(fm->volume, 1.0, rc);
        pp->rc = rc;
        pp->dmed = f->dens;
    }
    cls_points_destroy(pts);
    free(inside);
    free(dist);
    free(scratch.ppoints);
    return s;
}

/* Appends one line to the plan's warnings. */
#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
static void plan_warn(spacing_plan *sp, const char *fmt, ...)
{
    size_t len = strlen(sp->warnings);
    if (len + 2 >= sizeof sp->warnings)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(sp->warnings + len, sizeof sp->warnings - len - 1, fmt, ap);
    va_end(ap);
    len = strlen(sp->warnings);
    sp->warnings[len] = '\n';
    sp->warnings[len + 1] = '\0';
}

/* The view's pixel footprint at the cloud: the eye's distance to the nearest
 * point of the cloud's box x 2 tan(yfov / 2) / image height, with the view's
 * camera or the default view of the box (cls_points_default_camera of points
 * filling it at spacing h). 0 when the eye is inside the box. *dist gets the
 * distance. */
static double view_footprint(const fill_plan *f, double h, double *dist, int *height)
{
    const cls_render_options *v = f->opt->view;
    cls_camera cam;
    if (v->camera_set) {
        cam = v->camera;
    } else {
        double lo[3], hi[3];
        for (int c = 0; c < 3; ++c) {
            lo[c] = f->lo[c] - f->ctr[c];
            hi[c] = f->hi[c] - f->ctr[c];
        }
        cls__default_camera_box(f->ctr, lo, hi, h, &cam);
    }
    double d2 = 0;
    for (int c = 0; c < 3; ++c) {
        double out = fmax(fmax(f->lo[c] - cam.eye[c], cam.eye[c] - f->hi[c]), 0.0);
        d2 += out * out;
    }
    *dist = sqrt(d2);
    *height = v->height ? v->height : CLS_DEFAULT_HEIGHT;
    return *dist * 2.0 * tan(0.5 * cam.yfov_deg * M_PI / 180.0) / *height;
}

/* The thinnest part over the meshes (0 = none known) and its mesh's entry. */
static double thinnest(const fill_meshes *fm, const cls__points_mesh **which)
{
    double thin = 0;
    *which = NULL;
    for (size_t m = 0; m < fm->names.nmesh; ++m) {
        const cls__points_mesh *e = &fm->names.mesh[m];
        if (e->thickness > 0 && (thin == 0 || e->thickness < thin)) {
            thin = e->thickness;
            *which = e;
        }
    }
    return thin;
}

/* The warnings of thin parts the budgets leave under CLS_POINTS_MIN_ACROSS x
 * quality points across: the mesh, its thickness, the points across it, and
 * what resolving it asks and costs. */
static void warn_thin_parts(const fill_plan *f, const fill_meshes *fm, const pair_plan *pp,
                            double budget, spacing_plan *sp)
{
    const double q = f->quality, h = sp->h;
    int pair_rule = !strcmp(sp->name, "pair budget");
    for (size_t m = 0; m < fm->names.nmesh; ++m) {
        const cls__points_mesh *e = &fm->names.mesh[m];
        double hr = e->thickness / (CLS_POINTS_MIN_ACROSS * q);
        if (!(e->thickness > 0) || !(h > hr * (1 + 1e-9)))
            continue;
        double across = e->thickness / h, cost = pp->a / pow(hr, 6);
        if (pair_rule)
            plan_warn(sp,
                      "mesh '%s': its thinnest part, %.4g thick, gets %.2g points across at "
                      "spacing %.4g, which the pair budget of %.3g pairs a pass sets: it may show "
                      "holes or break up. %.2g points across (spacing %.4g) costs about %.3g "
                      "pairs a pass, %.3gx the budget: `keep_thin` pays it, or a `pair_budget` "
                      "of %.3g or a `spacing` of %.4g",
                      e->name, e->thickness, across, h, budget, CLS_POINTS_MIN_ACROSS * q, hr,
                      cost, cost / budget, cost, hr);
        else
            plan_warn(sp,
                      "mesh '%s': its thinnest part, %.4g thick, gets %.2g points across at "
                      "spacing %.4g, which the %s sets: it may show holes or break up. %.2g "
                      "points across needs a spacing of %.4g (`spacing`; about %.3g points and "
                      "%.3g pairs a pass)",
                      e->name, e->thickness, across, h, sp->name, CLS_POINTS_MIN_ACROSS * q, hr,
                      fm->volume / (hr * hr * hr), cost);
    }
}

/* The automatic spacing: the finest any mesh needs, capped by the extent
 * rule, no finer than the view's pixels, then coarsened to the pair budget
 * (estimated from a sample of the cloud) and the point budget. */
static cls_status automatic_spacing(const fill_plan *f, const fill_meshes *fm, spacing_plan *sp)
{
    const double quality = f->quality, size = f->size, volume = fm->volume;
    char *rule = sp->rule;
    const size_t cap = sizeof sp->rule;
    /* One lattice for the scene: the finest spacing any mesh needs. (A
     * spacing per mesh would need a volume per point in the passes and
     * one binning grid per spacing.) */
    const cls__points_mesh *fine = NULL;
    for (size_t m = 0; m < fm->names.nmesh; ++m)
        if (!fine || fm->names.mesh[m].spacing_needed < fine->spacing_needed)
            fine = &fm->names.mesh[m];
    double h = fine->spacing_needed;
    sp->name = fine->rule;
    if (!strcmp(fine->rule, "thinnest part"))
        snprintf(rule, cap,
                 "thinnest part of mesh '%s': %.4g thick / %.1f points across / quality %g",
                 fine->name, fine->thickness, CLS_POINTS_ACROSS, quality);
    else
        snprintf(rule, cap, "mean free path: %.2f x 1/(sigma_e %.4g x D %.3g) / quality %g",
                 CLS_SPACING_PER_MFP, f->sigma, f->dens, quality);
    /* An optically thin cloud would get a spacing as large as itself. */
    double extent_cap = size / (CLS_EXTENT_POINTS * quality);
    if (h > extent_cap) {
        h = extent_cap;
        sp->name = "extent";
        snprintf(rule, cap, "extent: %.4g across / %.1f points across / quality %g", size,
                 CLS_EXTENT_POINTS, quality);
    }
    const cls__points_mesh *thin_mesh;
    const double thin = thinnest(fm, &thin_mesh);
    /* The camera: a lattice finer than the pixels at the cloud adds nothing
     * the image shows, but a thin part keeps its points across (its light
     * and its silhouette are seen at any size). */
    if (f->opt->view) {
        double dist;
        int height;
        double fp = view_footprint(f, h, &dist, &height);
        double hv = CLS_FOOTPRINT_SPACING * fp / quality;
        double limit = thin > 0 ? thin / (CLS_POINTS_MIN_ACROSS * quality) : INFINITY;
        double hn = fmin(hv, fmax(h, limit));
        sp->footprint = fp;
        if (hn > h) {
            h = hn;
            sp->name = "camera";
            int n = snprintf(rule, cap,
                             "camera: %g x the pixel footprint %.4g (%.4g from the cloud, %d px "
                             "high) / quality %g",
                             CLS_FOOTPRINT_SPACING, fp, dist, height, quality);
            if (hn < hv && n > 0 && (size_t)n < cap)
                snprintf(rule + n, cap - (size_t)n,
                         "; thinnest part of mesh '%s' (%.4g) keeps %.1f points across",
                         thin_mesh->name, thin, CLS_POINTS_MIN_ACROSS * quality);
        }
    }
    /* The pair budget, at the solve's default eps (0.05), estimated from a
     * fill of the cloud: at this spacing, or where that holds more than
     * CLS_PAIR_SAMPLE_POINTS points, at a coarser one (pairs go as h^-6). */
    const double budget = f->opt->pair_budget > 0 ? f->opt->pair_budget : CLS_PAIR_BUDGET;
    pair_plan pp;
    double hs = fmax(h, cbrt(volume / CLS_PAIR_SAMPLE_POINTS));
    cls_status s = sample_pairs(f, fm, hs, &pp);
    if (s != CLS_OK)
        return s;
    double pairs = pp.a / pow(h, 6);
    if (pairs > budget) {
        double want = h, hb = pow(pp.a / budget, 1.0 / 6.0);
        int kept = f->opt->keep_thin && thin > 0 && thin / (CLS_POINTS_MIN_ACROSS * quality) < hb;
        if (kept)
            hb = fmax(want, thin / (CLS_POINTS_MIN_ACROSS * quality));
        if (hb > want) {
            h = hb;
            sp->name = "pair budget";
            char from[96] = "a lattice like it";
            if (pp.hs > 0 && fabs(pp.hs - want) > 1e-9 * want)
                snprintf(from, sizeof from, "a lattice of spacing %.4g", pp.hs);
            int n = snprintf(rule, cap,
                             "pair budget: %.3g pairs a pass (the finer rules asked for %.4g: "
                             "%.3g pairs, estimated from %s) / quality %g",
                             pp.a / pow(h, 6), want, pairs, from, quality);
            if (kept && n > 0 && (size_t)n < cap)
                snprintf(rule + n, cap - (size_t)n,
                         "; thinnest part of mesh '%s' (%.4g) keeps %.1f points across "
                         "(keep_thin), over the budget of %.3g",
                         thin_mesh->name, thin, CLS_POINTS_MIN_ACROSS * quality, budget);
        }
    }
    if (volume / (h * h * h) > (double)f->budget) {
        double want = h;
        h = cbrt(volume / (double)f->budget);
        sp->name = "point budget";
        snprintf(rule, cap,
                 "point budget: %zu points in a volume of %.4g (the finer rules asked for %.4g)",
                 f->budget, volume, want);
    }
    sp->h = h;
    warn_thin_parts(f, fm, &pp, budget, sp);
    return CLS_OK;
}

/* The spacing: given (absolute or relative) or automatic, with its rule. */
static cls_status choose_spacing(const fill_plan *f, const fill_meshes *fm, spacing_plan *sp)
{
    const cls_points_options *opt = f->opt;
    memset(sp, 0, sizeof *sp);
    sp->name = "given";
    if (opt->spacing_rel != 0.0) {
        if (!(opt->spacing_rel > 0) || !isfinite(opt->spacing_rel))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "spacing_rel: %g must be > 0",
                             opt->spacing_rel);
        sp->h = opt->spacing_rel * f->size;
        snprintf(sp->rule, sizeof sp->rule, "given: spacing %gr of the extent %g",
                 opt->spacing_rel, f->size);
    } else if (opt->spacing != 0.0) {
        if (!(opt->spacing > 0) || !isfinite(opt->spacing))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "spacing: %g must be a positive length",
                             opt->spacing);
        sp->h = opt->spacing;
        snprintf(sp->rule, sizeof sp->rule, "given: spacing %g", opt->spacing);
    } else {
        cls_status s = automatic_spacing(f, fm, sp);
        if (s != CLS_OK)
            return s;
    }
    if (sp->h > f->size)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "spacing: %g is larger than the cloud (%g across)", sp->h, f->size);
    return CLS_OK;
}

/* What the point set keeps of its plan: the rule, the warnings, and the pairs
 * a pass estimated from its own lattice. */
static cls_status keep_plan(const fill_plan *f, const fill_meshes *fm, spacing_plan *sp,
                            const lattice_field *lf, cls_points *pts)
{
    pair_plan pp;
    cls_status s = estimate_pairs(lf, pts, &pp);
    if (s != CLS_OK)
        return s;
    double h = sp->h;
    for (size_t m = 0; m < pts->nmesh; ++m) /* a mesh the lattice missed */
        if (pts->mesh[m].points == 0 && pts->mesh[m].triangles > 0 && !f->grid)
            plan_warn(sp,
                      "mesh '%s' got no points of its own at spacing %.4g (thinner than the "
                      "lattice, or inside a mesh filled before it)",
                      pts->mesh[m].name, h);
    memcpy(pts->spacing_rule, sp->rule, sizeof pts->spacing_rule);
    memcpy(pts->warnings, sp->warnings, sizeof pts->warnings);
    pts->rule_name = sp->name;
    pts->footprint = sp->footprint;
    pts->planned_pairs = pp.a / pow(h, 6);
    pts->quality = f->quality;
    pts->plan_sigma_e = f->sigma;
    pts->extent = f->size;
    pts->planned_points = fm->volume / (h * h * h);
    return CLS_OK;
}

/* cls_points_create for a scene whose cloud is a density volume. */
static cls_status create_from_volume(const cls_scene *scene, const fill_plan *f, cls_points **out)
{
    const cls__volume_grid *g = scene->volume;
    if (f->edge > 0)
        return cls__fail(CLS_ERROR_UNSUPPORTED,
                         "a soft edge (edge, edge_rel) is for meshes: the volume's grid '%s' "
                         "fades as its values do",
                         g->grid);
    fill_meshes fm;
    cls_status s = measure_volume(g, f, &fm);
    spacing_plan sp;
    double h = 0;
    if (s == CLS_OK)
        s = choose_spacing(f, &fm, &sp);
    if (s == CLS_OK) {
        h = sp.h;
        /* name the grid and the file (its base name: the rule has 320 bytes) */
        const char *base = strrchr(g->path, '/');
        size_t len = strlen(sp.rule);
        snprintf(sp.rule + len, sizeof sp.rule - len, " (the volume's grid '%.60s' of %.100s)",
                 g->grid, base ? base + 1 : g->path);
    }
    lattice L;
    size_t total = 0, n = 0;
    if (s == CLS_OK)
        s = make_lattice(f, h, &L, &total);
    if (s == CLS_OK) {
        place_volume(f, g, &L, NULL, &n);
        if (n == 0)
            s = cls__fail(CLS_ERROR_EMPTY_SCENE,
                          "no lattice point at spacing %g meets density in the volume's grid '%s'",
                          h, g->grid);
        else if (n > f->max_points)
            s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                          "spacing: %g gives %zu points, more than the limit of %zu", h, n,
                          f->max_points);
    }
    cls_points *pts = NULL;
    if (s == CLS_OK)
        s = cls__points_alloc(n, &pts);
    if (s == CLS_OK) {
        memcpy(pts->origin, f->ctr, sizeof f->ctr);
        pts->spacing = h;
        place_volume(f, g, &L, pts, &n);
        fm.names.mesh[0].points = n;
        pts->mesh = fm.names.mesh;
        pts->nmesh = fm.names.nmesh;
        fm.names.mesh = NULL;
        lattice_field lf = {f, &L, NULL, NULL};
        s = keep_plan(f, &fm, &sp, &lf, pts);
    }
    if (s == CLS_OK)
        *out = pts;
    else
        cls_points_destroy(pts);
    free_meshes(&fm);
    return s;
}

cls_status cls_points_create(const cls_scene *scene, const cls_points_options *opt,
                             cls_points **out)
{
    cls__clear_error();
    if (!scene || !out)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_points_create: NULL argument");
    *out = NULL;
    static const cls_points_options defaults;
    fill_plan f;
    cls_status s = plan_fill(scene, opt ? opt : &defaults, &f);
    if (s != CLS_OK)
        return s;
    if (scene->volume)
        return create_from_volume(scene, &f, out);
    fill_meshes fm;
    s = measure_meshes(scene, &f, &fm);
    spacing_plan sp;
    double h = 0;
    if (s == CLS_OK)
        s = choose_spacing(&f, &fm, &sp);
    if (s == CLS_OK)
        h = sp.h;
    lattice L;
    size_t total = 0, n = 0;
    if (s == CLS_OK)
        s = make_lattice(&f, h, &L, &total);
    unsigned char *inside = NULL;
    float *dist = NULL;
    if (s == CLS_OK && !(inside = calloc(total, 1)))
        s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "lattice of %zu nodes: out of host memory", total);
    if (s == CLS_OK)
        s = fill_lattice(&f, &fm, &L, total, inside, &n, 1);
    if (s == CLS_OK && f.edge > 0) {
        if ((dist = malloc(total * sizeof *dist)))
            chamfer(&L, inside, dist);
        else
            s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "soft edges: out of host memory");
    }
    /* The surface as a signed distance on the lattice: the render's fine
     * density field (model/surface.c). */
    float *sdf = NULL;
    if (s == CLS_OK && !(sdf = malloc(total * sizeof *sdf)))
        s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "density field: out of host memory");
    if (s == CLS_OK)
        s = cls__surface_sdf(scene->tri, scene->ntri, f.ctr, L.n, L.x0, h, inside, dist, f.edge,
                             sdf);
    cls_points *pts = NULL;
    if (s == CLS_OK)
        s = cls__points_alloc(n, &pts);
    if (s == CLS_OK) {
        memcpy(pts->origin, f.ctr, sizeof f.ctr);
        pts->spacing = h;
        s = place_points(&f, &L, inside, dist, sdf, pts);
    }
    if (s == CLS_OK) {
        /* The mesh table: points per name. */
        for (size_t q = 0; q < fm.nparts; ++q)
            mesh_entry(&fm.names, part_name(scene, q))->points += fm.ppoints[q];
        pts->mesh = fm.names.mesh;
        pts->nmesh = fm.names.nmesh;
        fm.names.mesh = NULL;
        lattice_field lf = {&f, &L, inside, dist};
        s = keep_plan(&f, &fm, &sp, &lf, pts);
    }
    if (s == CLS_OK)
        *out = pts;
    else
        cls_points_destroy(pts);
    free_meshes(&fm);
    free(inside);
    free(dist);
    free(sdf);
    return s;
}
