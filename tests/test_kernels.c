/* Every kernel against a plain-C reference: binning (cell ids, counting sort,
 * two-level scan, per-cell sort), one scattering pass against an O(n^2) brute
 * force, the pass update, direct light, the ray march, the resampling onto the
 * render grid and the permutation into cell order; and the phase tables the
 * kernels read (host/phase.c).
 *
 * The references recompute the kernels' documented maths in double from the
 * same float inputs (and the same float phase table), so the only differences
 * are float rounding in the kernels; tolerances are absolute plus relative and
 * each says why it has the size it has. Decisions that a float rounding can tip
 * either way (a pair exactly at the cutoff, a point exactly on a cell face, a
 * step count exactly at an integer) are found by the reference and either
 * outcome is accepted there - only there. */
#define CL_TARGET_OPENCL_VERSION 120
#include "testutil.h"
#include "device.h"
#include "phase.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PI 3.14159265358979323846

static cls_context *g_ctx;

/* ---------------------------------------------------------------- helpers */

/* A fixed-seed 64-bit LCG (Knuth's MMIX constants); the high bits are used. */
typedef struct lcg {
    uint64_t s;
} lcg;

static uint32_t lcg_next(lcg *r)
{
    r->s = r->s * 6364136223846793005ULL + 1442695040888963407ULL;
    return (uint32_t)(r->s >> 32);
}

static double lcg_unit(lcg *r) /* [0, 1) */
{
    return lcg_next(r) * (1.0 / 4294967296.0);
}

static double lcg_range(lcg *r, double a, double b)
{
    return a + (b - a) * lcg_unit(r);
}

static void lcg_dir(lcg *r, double v[3]) /* uniform on the unit sphere */
{
    double z = lcg_range(r, -1.0, 1.0), phi = lcg_range(r, 0.0, 2.0 * PI);
    double s = sqrt(fmax(0.0, 1.0 - z * z));
    v[0] = s * cos(phi);
    v[1] = s * sin(phi);
    v[2] = z;
}

static void *xcalloc(size_t n, size_t size)
{
    void *p = calloc(n ? n : 1, size);
    assert_non_null(p);
    return p;
}

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void normalize3(double v[3])
{
    double l = sqrt(dot3(v, v));
    v[0] /= l;
    v[1] /= l;
    v[2] /= l;
}

static void cross3(const double a[3], const double b[3], double o[3])
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

static double lum3d(const double v[3])
{
    return (double)CLS_LUM_R * v[0] + (double)CLS_LUM_G * v[1] + (double)CLS_LUM_B * v[2];
}

/* A checker that collects failures (the first few printed with index, got and
 * expected), tracks the worst error relative to its tolerance, and fails the
 * test at the end with the count. */
typedef struct chk {
    char label[192];
    size_t checked, fails;
    double worst;              /* max |got - expected| / tolerance */
    char worst_msg[256];
} chk;

static void chk_init(chk *c, const char *label)
{
    memset(c, 0, sizeof *c);
    snprintf(c->label, sizeof c->label, "%s", label);
}

static void chk_fail(chk *c, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
static void chk_fail(chk *c, const char *fmt, ...)
{
    if (c->fails < 24) {
        char msg[512];
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(msg, sizeof msg, fmt, ap);
        va_end(ap);
        print_error("%s: %s\n", c->label, msg);
    }
    c->fails++;
}

static int chk_near(chk *c, const char *what, size_t idx, double got, double expected,
                    double abs_tol, double rel_tol)
{
    c->checked++;
    double tol = abs_tol + rel_tol * fabs(expected);
    double err = fabs(got - expected);
    double ratio = (isnan(got) || isnan(expected)) ? INFINITY : tol > 0 ? err / tol
                                                               : (err > 0 ? INFINITY : 0.0);
    if (ratio > c->worst) {
        c->worst = ratio;
        snprintf(c->worst_msg, sizeof c->worst_msg, "%s[%zu] got %.9g expected %.9g", what, idx,
                 got, expected);
    }
    if (!tu_near(got, expected, abs_tol, rel_tol)) {
        chk_fail(c, "%s[%zu]: got %.9g, expected %.9g (tolerance abs %.3g + rel %.3g)", what, idx,
                 got, expected, abs_tol, rel_tol);
        return 0;
    }
    return 1;
}

static void chk_finish(chk *c)
{
    print_message("  %s: %zu values, worst error/tolerance %.3g (%s)\n", c->label, c->checked,
                  c->worst, c->worst_msg[0] ? c->worst_msg : "-");
    if (c->fails)
        fail_msg("%s: %zu of %zu checks failed (the first are listed above)", c->label, c->fails,
                 c->checked);
}

/* The references below read the table with the mapping documented in
 * kernels/cls_shared.h: two halves of H = N/2 entries, the forward half at
 * cos(theta) = 1 - (k/(H-1))^2, the backward half at -1 + (k/(H-1))^2. The
 * host's cls__phase_theta() must agree, or these references need updating. */
static double table_theta(int i)
{
    const int H = CLS_PHASE_N / 2;
    int k = i < H ? i : i - H;
    double x = (double)k / (H - 1);
    return acos(i < H ? 1.0 - x * x : -1.0 + x * x);
}

static void check_table_mapping(void)
{
    for (int i = 0; i < CLS_PHASE_N; i += 97)
        if (fabs(cls__phase_theta(i) - table_theta(i)) > 1e-9)
            fail_msg("cls__phase_theta(%d): got %.12g, expected %.12g (two halves in sqrt(1 -+ "
                     "cos theta)): the phase table mapping changed; update table_theta(), "
                     "ref_phase_level() and table_integral()",
                     i, cls__phase_theta(i), table_theta(i));
}

/* Phase tables are built once (they take a fraction of a second each). */
enum { TAB_HG07, TAB_HG085, TAB_DEFAULT, TAB_ISO, TAB_MIE, TAB_COUNT };
static float *g_tables[TAB_COUNT];

static const float *phase_table(int which)
{
    if (!g_tables[which]) {
        check_table_mapping();
        cls_phase ph;
        memset(&ph, 0, sizeof ph);
        switch (which) {
        case TAB_HG07: ph.kind = CLS_PHASE_HG; ph.g = 0.7; break;
        case TAB_HG085: ph.kind = CLS_PHASE_HG; ph.g = 0.85; break;
        case TAB_ISO: ph.kind = CLS_PHASE_ISOTROPIC; break;
        case TAB_MIE: ph.kind = CLS_PHASE_DEFAULT; break; /* the built-in Mie table */
        default: ph.kind = CLS_PHASE_DRAINE; ph.diameter_um = 20; break;
        }
        float *t = malloc(CLS_PHASE_TABLE_BYTES);
        assert_non_null(t);
        tu_assert_ok(cls__phase_table(&ph, t));
        g_tables[which] = t;
    }
    return g_tables[which];
}

/* The kernels' phase lookup (kernels/cls_phase.cl) in double, on the same
 * float table: u = sqrt(1 -+ c) (H - 1) in the forward (c >= 0) or backward
 * half, linear in u. */
static void ref_phase_level(const float *table, int level, double c, double out[3])
{
    const int H = CLS_PHASE_N / 2;
    c = c > 1.0 ? 1.0 : c < -1.0 ? -1.0 : c;
    int back = c < 0.0;
    double u = sqrt(back ? 1.0 + c : 1.0 - c) * (H - 1);
    int i = (int)u;
    if (i > H - 2)
        i = H - 2;
    double t = u - i;
    const float *row = table + (size_t)4 * (CLS_PHASE_N * (size_t)level + (size_t)(back * H));
    for (int ch = 0; ch < 3; ++ch) {
        double a = row[4 * i + ch], b = row[4 * (i + 1) + ch];
        out[ch] = a + (b - a) * t;
    }
}

static void ref_phase_cone(const float *table, double c, double cone, double out[3])
{
    double lf = log2(cone / (double)CLS_PHASE_CONE0);
    double top = (double)(CLS_PHASE_LEVELS - 1) - 1e-4;
    lf = lf < 0.0 ? 0.0 : lf > top ? top : lf;
    int l = (int)lf;
    double t = lf - l;
    ref_phase_level(table, l, c, out);
    if (l + 1 >= CLS_PHASE_LEVELS || t == 0.0)
        return;
    double b[3];
    ref_phase_level(table, l + 1, c, b);
    for (int ch = 0; ch < 3; ++ch)
        out[ch] += (b[ch] - out[ch]) * t;
}

/* The kernels' analytic HG path (cls_phase.cl, CLS_PHASE_EVAL_HG) in double:
 * HG with g (1 + cos cone) / 2, the cone clamped to the table's level range. */
static void ref_phase_cone_hg(double g, double c, double cone, double out[3])
{
    double lo = (double)CLS_PHASE_CONE0, hi = lo * (1 << (CLS_PHASE_LEVELS - 1));
    cone = cone < lo ? lo : cone > hi ? hi : cone;
    c = c > 1.0 ? 1.0 : c < -1.0 ? -1.0 : c;
    double gc = g * 0.5 * (1.0 + cos(cone)), d = 1.0 + gc * gc - 2.0 * gc * c;
    out[0] = out[1] = out[2] = (1.0 - gc * gc) / (d * sqrt(d));
}

/* The lookup by the params' evaluation mode (kernels/cls_phase.cl phase_eval_cone). */
static void ref_phase_eval(const float *table, int eval, double g, double c, double cone,
                           double out[3])
{
    if (eval == CLS_PHASE_EVAL_HG)
        ref_phase_cone_hg(g, c, cone, out);
    else
        ref_phase_cone(table, c, cone, out);
}

/* Trilinear interpolation of a float4 node grid (nodes at origin + i * cell,
 * zero outside), like density_at (direct.cl) and march_sample (march.cl). */
static void ref_trilinear4(const cls_grid *g, const float *grid4, const double p[3], double out[4])
{
    double u[3], t[3];
    int i[3];
    const double o[3] = {g->ox, g->oy, g->oz};
    for (int c = 0; c < 3; ++c) {
        u[c] = (p[c] - o[c]) * (double)g->inv_cell;
        double f = floor(u[c]);
        i[c] = (int)f;
        t[c] = u[c] - f;
    }
    out[0] = out[1] = out[2] = out[3] = 0.0;
    for (int k = 0; k < 8; ++k) {
        int j[3] = {i[0] + (k & 1), i[1] + ((k >> 1) & 1), i[2] + ((k >> 2) & 1)};
        if (j[0] < 0 || j[1] < 0 || j[2] < 0 || j[0] >= g->nx || j[1] >= g->ny || j[2] >= g->nz)
            continue;
        double w = ((k & 1) ? t[0] : 1.0 - t[0]) * ((k & 2) ? t[1] : 1.0 - t[1]) *
                   ((k & 4) ? t[2] : 1.0 - t[2]);
        const float *v = grid4 + 4 * (size_t)((j[2] * g->ny + j[1]) * g->nx + j[0]);
        for (int c = 0; c < 4; ++c)
            out[c] += w * v[c];
    }
}

/* Nodes of a grid: n[c] nodes from o at spacing cell. */
static cls_grid node_grid(double ox, double oy, double oz, double cell, int nx, int ny, int nz)
{
    cls_grid g;
    g.ox = (float)ox;
    g.oy = (float)oy;
    g.oz = (float)oz;
    g.cell = (float)cell;
    g.inv_cell = (float)(1.0 / cell);
    g.nx = nx;
    g.ny = ny;
    g.nz = nz;
    g.ncells = nx * ny * nz;
    g.hash_mask = 0;
    return g;
}

/* Cells of a dense grid over g's box (the binning grid stores only occupied ones). */
static int dense_cells(const cls_grid *g)
{
    return g->nx * g->ny * g->nz;
}

/* Is x within tol of an integer? */
static int near_integer(double x, double tol)
{
    return fabs(x - nearbyint(x)) <= tol;
}

/* ---------------------------------------------------------------- 1. binning */

/* Checks a binning result against the C computation. pos4: n float4 points. */
static void check_binning(const char *label, int n, const float *pos4, const cls_grid *g,
                          const uint32_t *cell, const uint32_t *start, const uint32_t *count,
                          const uint32_t *order)
{
    chk c;
    chk_init(&c, label);
    const size_t nc = (size_t)dense_cells(g);
    uint32_t *hist = xcalloc(nc, 4);
    const double o[3] = {g->ox, g->oy, g->oz};
    const int dims[3] = {g->nx, g->ny, g->nz};
    /* A point within 1e-5 (world units) of a cell face may land on either side:
     * the kernel computes (p - origin) * inv_cell in float. */
    const double face_tol = 1e-5 * (double)g->inv_cell;
    size_t borderline = 0;
    for (int i = 0; i < n; ++i) {
        c.checked++;
        uint32_t id = cell[i];
        if (id >= nc) {
            chk_fail(&c, "cell[%d]: got %u, expected an id below ncells = %zu", i, id, nc);
            continue;
        }
        int got[3] = {(int)(id % (uint32_t)g->nx), (int)((id / (uint32_t)g->nx) % (uint32_t)g->ny),
                      (int)(id / ((uint32_t)g->nx * (uint32_t)g->ny))};
        int want[3], ok = 1, border = 0;
        for (int a = 0; a < 3; ++a) {
            double u = ((double)pos4[4 * i + a] - o[a]) * (double)g->inv_cell;
            int lo = (int)floor(u - face_tol), hi = (int)floor(u + face_tol);
            int f = (int)floor(u);
            lo = lo < 0 ? 0 : lo >= dims[a] ? dims[a] - 1 : lo;
            hi = hi < 0 ? 0 : hi >= dims[a] ? dims[a] - 1 : hi;
            f = f < 0 ? 0 : f >= dims[a] ? dims[a] - 1 : f;
            want[a] = f;
            border |= lo != hi;
            ok &= got[a] >= lo && got[a] <= hi;
        }
        borderline += border;
        if (!ok)
            chk_fail(&c,
                     "cell[%d] of point (%.9g, %.9g, %.9g): got %u = (%d, %d, %d), expected "
                     "%d = (%d, %d, %d)",
                     i, pos4[4 * i], pos4[4 * i + 1], pos4[4 * i + 2], id, got[0], got[1], got[2],
                     (want[2] * g->ny + want[1]) * g->nx + want[0], want[0], want[1], want[2]);
        /* The histogram uses the C cell, except at a face where the kernel's
         * (validated) choice counts. */
        hist[ok && border ? id : (uint32_t)((want[2] * g->ny + want[1]) * g->nx + want[0])]++;
    }
    uint64_t acc = 0;
    for (size_t k = 0; k < nc; ++k) {
        c.checked += 2;
        if (count[k] != hist[k])
            chk_fail(&c, "count[%zu]: got %u, expected %u (C histogram)", k, count[k], hist[k]);
        if (start[k] != acc)
            chk_fail(&c, "start[%zu]: got %u, expected %llu (exclusive prefix sum of counts)", k,
                     start[k], (unsigned long long)acc);
        acc += hist[k];
    }
    /* order is a permutation ... */
    unsigned char *seen = xcalloc((size_t)n, 1);
    for (int k = 0; k < n; ++k) {
        c.checked++;
        if (order[k] >= (uint32_t)n)
            chk_fail(&c, "order[%d]: got %u, expected a point index below n = %d", k, order[k], n);
        else if (seen[order[k]]++)
            chk_fail(&c, "order[%d]: point %u appears a second time", k, order[k]);
    }
    for (int i = 0; i < n; ++i)
        if (!seen[i])
            chk_fail(&c, "order: point %d never appears (expected exactly once)", i);
    /* ... whose ranges hold their cell's points in ascending index order. */
    for (size_t k = 0; k < nc && acc == (uint64_t)n; ++k) {
        for (uint32_t j = start[k]; j < start[k] + count[k] && j < (uint32_t)n; ++j) {
            c.checked++;
            uint32_t p = order[j];
            if (p < (uint32_t)n && cell[p] != k)
                chk_fail(&c, "order[%u] = point %u lies in cell %u, expected cell %zu (its range)",
                         j, p, cell[p], k);
            if (j > start[k] && !(order[j] > order[j - 1]))
                chk_fail(&c,
                         "order[%u] = %u after order[%u] = %u in cell %zu: expected strictly "
                         "ascending indices within a cell",
                         j, order[j], j - 1, order[j - 1], k);
        }
    }
    if (borderline)
        print_message("  %s: %zu point(s) within 1e-5 of a cell face\n", label, borderline);
    free(seen);
    free(hist);
    chk_finish(&c);
}

typedef struct bin_result {
    uint32_t *cell, *start, *count, *order;
    double seconds;
} bin_result;

static void run_binning(int n, const float *pos4, const cls_grid *g, bin_result *r)
{
    r->cell = xcalloc((size_t)n, 4);
    r->order = xcalloc((size_t)n, 4);
    r->start = xcalloc((size_t)dense_cells(g), 4);
    r->count = xcalloc((size_t)dense_cells(g), 4);
    double t0 = cls__now();
    tu_assert_ok(cls__bin_host(g_ctx, n, pos4, g, r->cell, r->start, r->count, r->order));
    r->seconds = cls__now() - t0;
}

static void free_binning(bin_result *r)
{
    free(r->cell);
    free(r->start);
    free(r->count);
    free(r->order);
}

static void test_binning_random_points_match_c(void **state)
{
    (void)state;
    const double lo[3] = {-1.0, -0.5, 0.0}, hi[3] = {1.3, 0.8, 0.9};
    cls_grid g;
    tu_assert_ok(cls__grid_make(lo, hi, 0.2, &g));
    assert_true(dense_cells(&g) >= 200 && dense_cells(&g) <= 1000); /* a few hundred: 12 x 7 x 5 */
    const int n = 5000;
    float *pos = xcalloc((size_t)n, 16);
    lcg r = {12345};
    for (int i = 0; i < n; ++i) {
        /* 2% of the points lie up to half a cell outside the box: clamped. */
        double m = i % 50 == 0 ? 0.1 : 0.0;
        for (int a = 0; a < 3; ++a)
            pos[4 * i + a] = (float)lcg_range(&r, lo[a] - m, hi[a] + m);
        pos[4 * i + 3] = (float)lcg_unit(&r);
    }
    /* A few points exactly on cell faces and corners of the box. */
    for (int a = 0; a < 3; ++a) {
        pos[4 * 1 + a] = (float)lo[a];
        pos[4 * 2 + a] = (float)hi[a];
        pos[4 * 3 + a] = (float)(lo[a] + 0.4);
    }
    bin_result br;
    run_binning(n, pos, &g, &br);
    check_binning("binning 5000 points, 420 cells", n, pos, &g, br.cell, br.start, br.count,
                  br.order);
    free_binning(&br);
    free(pos);
}

static void test_binning_grid_beyond_one_block_of_block_sums(void **state)
{
    (void)state;
    /* A box of 67^3 = 300763 cells with 200000 points, half of them clustered:
     * the occupied cells are a fraction of the box, in several sort passes'
     * worth of keys (z reaches the key's third 16-bit digit). */
    const double lo[3] = {0, 0, 0}, hi[3] = {6.65, 6.65, 6.65};
    cls_grid g;
    tu_assert_ok(cls__grid_make(lo, hi, 0.1, &g));
    assert_int_equal(dense_cells(&g), 67 * 67 * 67);
    const int n = 200000;
    float *pos = xcalloc((size_t)n, 16);
    lcg r = {777};
    for (int i = 0; i < n; ++i) {
        if (i % 2 == 0) { /* uniform */
            for (int a = 0; a < 3; ++a)
                pos[4 * i + a] = (float)lcg_range(&r, lo[a], hi[a]);
        } else { /* clustered: counts of tens in some cells, runs of empty ones elsewhere */
            double c[3] = {1.0 + (i % 3) * 2.0, 3.3, 5.0 - (i % 5) * 0.7};
            for (int a = 0; a < 3; ++a)
                pos[4 * i + a] = (float)(c[a] + 0.35 * (lcg_unit(&r) + lcg_unit(&r) - 1.0));
        }
        pos[4 * i + 3] = 1.0f;
    }
    bin_result br;
    run_binning(n, pos, &g, &br);
    check_binning("binning 200000 points, 300763 cells", n, pos, &g, br.cell, br.start, br.count,
                  br.order);
    print_message("  binning %d points into %d cells: %.3f s\n", n, dense_cells(&g), br.seconds);
    free_binning(&br);
    free(pos);
}

static void test_binning_every_point_in_one_cell(void **state)
{
    (void)state;
    const double lo[3] = {-1, -1, -1}, hi[3] = {1, 1, 1};
    cls_grid g;
    tu_assert_ok(cls__grid_make(lo, hi, 0.25, &g));
    /* 5000 coincident points, then 100000: a quadratic
     * per-cell sort would take minutes there; the heapsort takes milliseconds. */
    const int sizes[2] = {5000, 100000};
    for (int s = 0; s < 2; ++s) {
        int n = sizes[s];
        float *pos = xcalloc((size_t)n, 16);
        for (int i = 0; i < n; ++i) {
            pos[4 * i] = 0.33f;
            pos[4 * i + 1] = -0.61f;
            pos[4 * i + 2] = 0.07f;
            pos[4 * i + 3] = 1.0f;
        }
        bin_result br;
        run_binning(n, pos, &g, &br);
        char label[96];
        snprintf(label, sizeof label, "binning %d coincident points", n);
        check_binning(label, n, pos, &g, br.cell, br.start, br.count, br.order);
        /* Explicitly: one cell holds everything, in index order 0..n-1. */
        uint32_t c0 = br.cell[0];
        assert_int_equal(br.count[c0], (uint32_t)n);
        for (int k = 0; k < n; ++k)
            if (br.order[br.start[c0] + k] != (uint32_t)k)
                fail_msg("order[%u]: got %u, expected %d", br.start[c0] + k,
                         br.order[br.start[c0] + k], k);
        print_message("  %s: %.3f s\n", label, br.seconds);
        if (br.seconds > 10.0)
            fail_msg("%s took %.2f s, expected well under 10 s (the per-cell sort must not be "
                     "quadratic)", label, br.seconds);
        free_binning(&br);
        free(pos);
    }
}

/* ---------------------------------------------------------------- 2. scattering pass */

typedef struct scatter_case {
    int n;
    float *pos, *lr, *c;
    double h, rc;
    cls_pass_params pp;
} scatter_case;

/* A jittered lattice of spacing h (14 x 14 x 15) plus two points coincident
 * with lattice points (the kernel's d = 0 branch), random D, L, R and light. */
static void make_scatter_case(scatter_case *sc)
{
    enum { NX = 14, NY = 14, NZ = 15 };
    const double h = 0.1;
    int n = NX * NY * NZ + 2;
    sc->n = n;
    sc->h = h;
    sc->pos = xcalloc((size_t)n, 16);
    sc->lr = xcalloc((size_t)n, 16);
    sc->c = xcalloc((size_t)n, 16);
    lcg r = {0x5eed2024};
    int k = 0;
    for (int z = 0; z < NZ; ++z)
        for (int y = 0; y < NY; ++y)
            for (int x = 0; x < NX; ++x, ++k) {
                const int ijk[3] = {x, y, z}, dims[3] = {NX, NY, NZ};
                for (int a = 0; a < 3; ++a)
                    sc->pos[4 * k + a] =
                        (float)((ijk[a] - 0.5 * (dims[a] - 1)) * h + lcg_range(&r, -0.3, 0.3) * h);
            }
    for (int a = 0; a < 3; ++a) {
        sc->pos[4 * k + a] = sc->pos[4 * 100 + a];
        sc->pos[4 * (k + 1) + a] = sc->pos[4 * 1500 + a];
    }
    for (int i = 0; i < n; ++i) {
        sc->pos[4 * i + 3] = (float)lcg_range(&r, 0.3, 1.0);
        double l[3];
        lcg_dir(&r, l);
        for (int a = 0; a < 3; ++a)
            sc->lr[4 * i + a] = (float)l[a];
        sc->lr[4 * i + 3] = (float)lcg_unit(&r);
        for (int a = 0; a < 3; ++a)
            sc->c[4 * i + a] = (float)lcg_range(&r, 0.0, 2.0);
        sc->c[4 * i + 3] = 0.0f;
    }
    sc->lr[4 * 7 + 3] = 1.0f; /* pure Mie */
    sc->lr[4 * 8 + 3] = 0.0f; /* pure isotropic */
    /* The cutoff is 4 spacings (~270 neighbours); sigma_e makes Ad < eps cut
     * dense pairs before the cutoff, so both rules matter. */
    sc->rc = 4.0 * h;
    memset(&sc->pp, 0, sizeof sc->pp);
    double a = cbrt(3.0 / (4.0 * PI)) * h;
    sc->pp.sigma_e = 12.0f;
    sc->pp.eps = 0.05f;
    sc->pp.cutoff2 = (float)(sc->rc * sc->rc);
    sc->pp.volume = (float)(h * h * h);
    sc->pp.a = (float)a;
    sc->pp.a2 = (float)(a * a);
    sc->pp.n = n;
}

static void free_scatter_case(scatter_case *sc)
{
    free(sc->pos);
    free(sc->lr);
    free(sc->c);
}

typedef struct scatter_ref {
    double *co;       /* 3n */
    double *ls;       /* 4n */
    double *co_mag;   /* 3n: sum of |term| */
    double *ls_mag;   /* n: sum of |weight| of the direction sum */
    double *slack_co; /* 3n: |contribution| of borderline pairs */
    double *slack_ls; /* 4n */
    double *cond_co;  /* 3n: the float-acos conditioning bound of the phase values */
    double *cond_ls;  /* 4n */
    uint32_t *pairs_lo, *pairs_hi;
    size_t borderline;
} scatter_ref;

static void free_scatter_ref(scatter_ref *r)
{
    free(r->co);
    free(r->ls);
    free(r->co_mag);
    free(r->ls_mag);
    free(r->slack_co);
    free(r->slack_ls);
    free(r->cond_co);
    free(r->cond_ls);
    free(r->pairs_lo);
    free(r->pairs_hi);
}

/* A few ulps of 1: the error of the kernel's float dot(L, w) near |c| = 1. */
#define COS_ULPS (4.0 * FLT_EPSILON)

/* The brute force: every ordered pair, the maths of kernels/scatter.cl in double. */
static void ref_scatter(const scatter_case *sc, const cls_pass_params *pp, const float *table,
                        scatter_ref *r)
{
    const int n = sc->n;
    r->co = xcalloc((size_t)n * 3, sizeof(double));
    r->ls = xcalloc((size_t)n * 4, sizeof(double));
    r->co_mag = xcalloc((size_t)n * 3, sizeof(double));
    r->ls_mag = xcalloc((size_t)n, sizeof(double));
    r->slack_co = xcalloc((size_t)n * 3, sizeof(double));
    r->slack_ls = xcalloc((size_t)n * 4, sizeof(double));
    r->cond_co = xcalloc((size_t)n * 3, sizeof(double));
    r->cond_ls = xcalloc((size_t)n * 4, sizeof(double));
    r->pairs_lo = xcalloc((size_t)n, 4);
    r->pairs_hi = xcalloc((size_t)n, 4);
    r->borderline = 0;
    const double sigma = pp->sigma_e, eps = pp->eps, cut2 = pp->cutoff2;
    const double vol = pp->volume, a = pp->a, a2 = pp->a2;
    const int orders = pp->mode == CLS_MODE_ORDERS, printed = pp->lsum_form == CLS_LSUMF_PRINTED;
    for (int i = 0; i < n; ++i) {
        const float *pd = sc->pos + 4 * i;
        double co[3] = {0, 0, 0}, ls[4] = {0, 0, 0, 0};
        for (int j = 0; j < n; ++j) {
            if (j == i)
                continue;
            const float *ps = sc->pos + 4 * j, *lsrc = sc->lr + 4 * j, *cs = sc->c + 4 * j;
            double w[3] = {(double)pd[0] - ps[0], (double)pd[1] - ps[1], (double)pd[2] - ps[2]};
            double d2 = dot3(w, w);
            /* A pair whose distance is within 1e-5 (relative) of the cutoff, or
             * whose Ad is within 1e-5 of eps, may go either way in float. */
            int border = fabs(d2 - cut2) <= 2e-5 * cut2;
            if (d2 > cut2 && !border)
                continue;
            double d = sqrt(d2);
            double ad = exp(-d * 0.5 * ((double)ps[3] + pd[3]) * sigma);
            border |= fabs(ad - eps) <= 1e-5 * eps;
            int in = d2 <= cut2 && ad >= eps;
            if (!in && !border)
                continue;
            double am[3] = {1, 1, 1}, dam[3] = {0, 0, 0}, wd[3] = {w[0], w[1], w[2]};
            const double R = lsrc[3];
            const double L[3] = {lsrc[0], lsrc[1], lsrc[2]};
            if (d > 0.0) {
                for (int c = 0; c < 3; ++c)
                    wd[c] /= d;
                double cone = a / d; /* as kernels/scatter.cl: ~ the half-angle */
                if (orders)
                    cone = fmax(cone, acos(R));
                double cth = dot3(L, wd), lo3[3], hi3[3];
                ref_phase_eval(table, pp->phase_eval, pp->hg_g, cth, cone, am);
                /* The kernel's float cos(theta) is good to a few ulps of 1 only:
                 * near the forward direction acos() then moves theta by
                 * dc / sin(theta), and where the table is steep (up to 2% an
                 * entry) that moves the phase value. dam bounds that change. */
                ref_phase_eval(table, pp->phase_eval, pp->hg_g, cth - COS_ULPS, cone, lo3);
                ref_phase_eval(table, pp->phase_eval, pp->hg_g, cth + COS_ULPS, cone, hi3);
                for (int c = 0; c < 3; ++c)
                    dam[c] = fmax(fabs(lo3[c] - am[c]), fabs(hi3[c] - am[c]));
            }
            double blend[3], dir[3], tco[3], tdir;
            for (int c = 0; c < 3; ++c) {
                blend[c] = am[c] * R + (1.0 - R);
                dir[c] = printed ? L[c] : wd[c];
            }
            double dco[3], ddir; /* the change that dam allows */
            if (orders) {
                double geom = sigma * ps[3] * vol / (4.0 * PI) / fmax(d2, a2);
                for (int c = 0; c < 3; ++c) {
                    tco[c] = ad * geom * blend[c] * cs[c];
                    dco[c] = ad * geom * R * dam[c] * cs[c];
                }
                tdir = lum3d(tco);
                ddir = lum3d(dco);
            } else {
                for (int c = 0; c < 3; ++c) {
                    tco[c] = ad * blend[c] * cs[c];
                    dco[c] = ad * R * dam[c] * cs[c];
                }
                tdir = ad * (lum3d(am) * R + (1.0 - R));
                ddir = ad * R * lum3d(dam);
            }
            if (border) {
                r->borderline++;
                for (int c = 0; c < 3; ++c) {
                    r->slack_co[3 * i + c] += fabs(tco[c]);
                    r->slack_ls[4 * i + c] += fabs(tdir * dir[c]);
                }
                r->slack_ls[4 * i + 3] += orders ? fabs(tdir) : 0.0;
                r->pairs_hi[i]++;
            } else {
                r->pairs_lo[i]++;
                r->pairs_hi[i]++;
            }
            if (!in)
                continue;
            for (int c = 0; c < 3; ++c) {
                r->cond_co[3 * i + c] += dco[c];
                r->cond_ls[4 * i + c] += ddir * fabs(dir[c]);
            }
            r->cond_ls[4 * i + 3] += orders ? ddir : 0.0;
            for (int c = 0; c < 3; ++c) {
                co[c] += tco[c];
                r->co_mag[3 * i + c] += fabs(tco[c]);
                ls[c] += tdir * dir[c];
            }
            if (orders)
                ls[3] += tdir;
            r->ls_mag[i] += fabs(tdir);
        }
        if (orders) {
            /* The self-cell term: (1 - exp(-sigma D a)) of the point's own light. */
            double f = 1.0 - exp(-sigma * pd[3] * a), self[3];
            for (int c = 0; c < 3; ++c) {
                self[c] = f * sc->c[4 * i + c];
                co[c] += self[c];
                r->co_mag[3 * i + c] += self[c];
            }
            ls[3] += lum3d(self);
        }
        memcpy(r->co + 3 * i, co, sizeof co);
        memcpy(r->ls + 4 * i, ls, sizeof ls);
    }
}

/* Compares one kernel pass with the reference.
 *
 * Tolerances: Co and Lsum.w are sums of ~300 positive float terms; each term
 * carries a few ulps from exp/sqrt/acos/log2 and the table interpolation, and
 * float accumulation adds up to ~sqrt(m) ulps of the sum typically - 1e-4
 * relative is 100x that. The direction sums (Lsum.xyz) cancel, so their error
 * is relative to the sum of the magnitudes of their terms: 1e-5 of that
 * (again ~10-100x the expected float error). Pairs that a float rounding can
 * tip across the cutoff or eps add their own magnitude to the tolerance. */
static void compare_scatter(const char *label, const scatter_case *sc, const cls_pass_params *pp,
                            const scatter_ref *r, const float *co4, const float *ls4,
                            const uint32_t *pairs)
{
    chk c;
    chk_init(&c, label);
    static const char *const cn[3] = {"Co.r", "Co.g", "Co.b"};
    static const char *const ln[4] = {"Lsum.x", "Lsum.y", "Lsum.z", "Lsum.w"};
    const int orders = pp->mode == CLS_MODE_ORDERS;
    uint64_t total = 0;
    for (int i = 0; i < sc->n; ++i) {
        for (int ch = 0; ch < 3; ++ch)
            chk_near(&c, cn[ch], (size_t)i, co4[4 * i + ch], r->co[3 * i + ch],
                     1e-6 * r->co_mag[3 * i + ch] + r->slack_co[3 * i + ch] + r->cond_co[3 * i + ch] + 1e-30, 1e-4);
        for (int ch = 0; ch < 3; ++ch)
            chk_near(&c, ln[ch], (size_t)i, ls4[4 * i + ch], r->ls[4 * i + ch],
                     1e-5 * r->ls_mag[i] + r->slack_ls[4 * i + ch] + r->cond_ls[4 * i + ch] + 1e-30, 1e-4);
        if (orders)
            chk_near(&c, ln[3], (size_t)i, ls4[4 * i + 3], r->ls[4 * i + 3],
                     r->slack_ls[4 * i + 3] + r->cond_ls[4 * i + 3] + 1e-30, 1e-4);
        else if (ls4[4 * i + 3] != 0.0f)
            chk_fail(&c, "Lsum.w[%d]: got %.9g, expected exactly 0 (thesis mode has no weight sum)",
                     i, ls4[4 * i + 3]);
        c.checked++;
        if (pairs[i] < r->pairs_lo[i] || pairs[i] > r->pairs_hi[i])
            chk_fail(&c, "pairs[%d]: got %u, expected %u (%u with the borderline pairs)", i,
                     pairs[i], r->pairs_lo[i], r->pairs_hi[i]);
        total += pairs[i];
    }
    print_message("  %s: %.1f pairs a point, %zu borderline pair(s)\n", label,
                  (double)total / sc->n, r->borderline);
    chk_finish(&c);
}


static void run_scatter_mode(int mode)
{
    scatter_case sc;
    make_scatter_case(&sc);
    const int n = sc.n;
    float *co4 = xcalloc((size_t)n, 16), *ls4 = xcalloc((size_t)n, 16);
    uint32_t *pairs = xcalloc((size_t)n, 4);
    static const struct {
        int table, eval;
        const char *name;
    } tabs[3] = {{TAB_HG07, CLS_PHASE_EVAL_TABLE, "hg 0.7"},
                 {TAB_DEFAULT, CLS_PHASE_EVAL_TABLE, "hg+draine 20 um"},
                 {TAB_HG07, CLS_PHASE_EVAL_HG, "hg 0.7 formula"}};
    /* Cells of the cutoff (27 cells), of half and of a third of it: reach 3
     * also exercises the skip of cells whose nearest point is beyond r_c. */
    static const int reaches[3] = {1, 2, 3};
    for (int t = 0; t < 3; ++t) {
        const float *table = phase_table(tabs[t].table);
        for (int form = 0; form < 2; ++form) {
            cls_pass_params pp = sc.pp;
            pp.mode = mode;
            pp.phase_eval = tabs[t].eval;
            pp.hg_g = tabs[t].eval == CLS_PHASE_EVAL_HG ? 0.7f : 0.0f;
            pp.lsum_form = form == 0 ? CLS_LSUMF_ARRIVING : CLS_LSUMF_PRINTED;
            scatter_ref ref;
            ref_scatter(&sc, &pp, table, &ref);
            for (int k = 0; k < 3; ++k) {
                pp.reach = reaches[k];
                double cell = sc.rc / reaches[k];
                memset(co4, 0xff, (size_t)n * 16); /* NaN: every output must be written */
                memset(ls4, 0xff, (size_t)n * 16);
                memset(pairs, 0xff, (size_t)n * 4);
                double secs = 0;
                tu_assert_ok(cls__scatter_pass_host(g_ctx, n, sc.pos, sc.lr, sc.c, &pp, cell, table,
                                                    co4, ls4, pairs, &secs));
                char label[160];
                snprintf(label, sizeof label, "scatter %s, lsum %s, %s, cell r_c/%d (reach %d)",
                         mode == CLS_MODE_ORDERS ? "orders" : "thesis",
                         form == 0 ? "arriving" : "printed", tabs[t].name, reaches[k], reaches[k]);
                compare_scatter(label, &sc, &pp, &ref, co4, ls4, pairs);

            }
            free_scatter_ref(&ref);
        }
    }
    free(co4);
    free(ls4);
    free(pairs);
    free_scatter_case(&sc);
}

static void test_scatter_pass_matches_brute_force_thesis(void **state)
{
    (void)state;
    run_scatter_mode(CLS_MODE_THESIS);
}

static void test_scatter_pass_matches_brute_force_orders(void **state)
{
    (void)state;
    run_scatter_mode(CLS_MODE_ORDERS);
}

/* ---------------------------------------------------------------- 3. pass update */

typedef struct update_case {
    int n;
    float *ci, *co, *ls, *lr, *lacc;
} update_case;

enum { UPD_ZERO, UPD_ZERO_XYZ, UPD_HUGE, UPD_HUGER, UPD_HUGE_W, UPD_TINY, UPD_SPECIALS };

static void make_update_case(update_case *u, uint64_t seed)
{
    int n = 2000;
    u->n = n;
    u->ci = xcalloc((size_t)n, 16);
    u->co = xcalloc((size_t)n, 16);
    u->ls = xcalloc((size_t)n, 16);
    u->lr = xcalloc((size_t)n, 16);
    u->lacc = xcalloc((size_t)n, 16);
    lcg r = {seed};
    for (int i = 0; i < n; ++i) {
        double l[3];
        lcg_dir(&r, l);
        /* |Lsum| over several decades, so exp(-|Lsum|) is tested from ~1 to ~0 */
        double scale = pow(10.0, lcg_range(&r, -3.0, 1.5));
        for (int a = 0; a < 4; ++a) {
            u->ci[4 * i + a] = a < 3 ? (float)lcg_range(&r, 0.0, 5.0) : 0.0f;
            u->co[4 * i + a] = a < 3 ? (float)lcg_range(&r, 0.0, 2.0) : 0.0f;
            u->ls[4 * i + a] = a < 3 ? (float)(scale * lcg_range(&r, -1.0, 1.0))
                                     : (float)(scale * lcg_range(&r, 0.5, 3.0));
            u->lr[4 * i + a] = a < 3 ? (float)l[a] : (float)lcg_unit(&r);
            u->lacc[4 * i + a] = (float)lcg_range(&r, -2.0, 2.0);
        }
        u->lacc[4 * i + 3] = fabsf(u->lacc[4 * i + 3]);
    }
    /* Edge cases. */
    const float special[UPD_SPECIALS][4] = {
        [UPD_ZERO] = {0, 0, 0, 0},                     /* no light arrived */
        [UPD_ZERO_XYZ] = {0, 0, 0, 0.7f},              /* light from all sides: resultant 0 */
        [UPD_HUGE] = {1e18f, -2e18f, 5e17f, 1.0f},     /* |Lsum| >> 1 */
        [UPD_HUGER] = {3e30f, 1e30f, -2e30f, 1e30f},   /* squares overflow float */
        [UPD_HUGE_W] = {0.25f, -0.5f, 0.125f, 1e30f},  /* resultant ~ 0 */
        [UPD_TINY] = {3e-6f, -4e-6f, 1e-6f, 1e-5f},
    };
    for (int k = 0; k < UPD_SPECIALS; ++k)
        memcpy(u->ls + 4 * k, special[k], 16);
}

static void free_update_case(update_case *u)
{
    free(u->ci);
    free(u->co);
    free(u->ls);
    free(u->lr);
    free(u->lacc);
}

static void run_update_mode(int mode)
{
    update_case in, out;
    make_update_case(&in, mode == CLS_MODE_ORDERS ? 99 : 98);
    make_update_case(&out, mode == CLS_MODE_ORDERS ? 99 : 98);
    const int n = in.n;
    tu_assert_ok(cls__update_host(g_ctx, n, out.ci, out.co, out.ls, out.lr, out.lacc, mode));
    char label[96];
    snprintf(label, sizeof label, "pass update, %s", mode == CLS_MODE_ORDERS ? "orders" : "thesis");
    chk c;
    chk_init(&c, label);
    static const char *const ln[3] = {"L.x", "L.y", "L.z"};
    static const char *const cn[3] = {"Ci.r", "Ci.g", "Ci.b"};
    static const char *const an[4] = {"lacc.x", "lacc.y", "lacc.z", "lacc.w"};
    for (int i = 0; i < n; ++i) {
        const float *s = in.ls + 4 * i, *v = in.lr + 4 * i;
        double len = sqrt((double)s[0] * s[0] + (double)s[1] * s[1] + (double)s[2] * s[2]);
        double R = v[3], r;
        if (mode == CLS_MODE_ORDERS)
            r = s[3] > 0 ? fmin(len / s[3], 1.0) : R;
        else
            r = R - R * exp(-len); /* Eq 1 */
        /* float length/exp/divide: a few ulps; 1e-6 absolute on unit-scale values */
        chk_near(&c, "R", (size_t)i, out.lr[4 * i + 3], r, 1e-6, 1e-5);
        for (int a = 0; a < 3; ++a) {
            double l = len > 0 ? s[a] / len : v[a];
            chk_near(&c, ln[a], (size_t)i, out.lr[4 * i + a], l, 1e-6, 1e-5);
            /* one float addition, correctly rounded, saturating at CLS_LIGHT_MAX */
            chk_near(&c, cn[a], (size_t)i, out.ci[4 * i + a],
                     fmin((double)in.ci[4 * i + a] + in.co[4 * i + a], (double)CLS_LIGHT_MAX), 0.0,
                     1.2e-7);
        }
        c.checked++;
        if (out.ci[4 * i + 3] != 0.0f)
            chk_fail(&c, "Ci.w[%d]: got %.9g, expected 0", i, out.ci[4 * i + 3]);
        for (int a = 0; a < 4; ++a) {
            double want = mode == CLS_MODE_ORDERS ? (double)in.lacc[4 * i + a] + s[a]
                                                  : (double)in.lacc[4 * i + a];
            chk_near(&c, an[a], (size_t)i, out.lacc[4 * i + a], want, 0.0, 1.2e-7);
        }
        for (int a = 0; a < 4; ++a) {
            c.checked++;
            if (!isfinite(out.lr[4 * i + a]))
                chk_fail(&c, "lr[%d].%c: got %g, expected a finite value (Lsum = %g %g %g %g)", i,
                         "xyzw"[a], out.lr[4 * i + a], s[0], s[1], s[2], s[3]);
        }
    }
    /* The edge cases once more, by name. */
    for (int a = 0; a < 3; ++a) {
        c.checked += 2;
        if (out.lr[4 * UPD_ZERO + a] != in.lr[4 * UPD_ZERO + a])
            chk_fail(&c, "|Lsum| = 0: L.%c got %.9g, expected it unchanged (%.9g)", "xyz"[a],
                     out.lr[4 * UPD_ZERO + a], in.lr[4 * UPD_ZERO + a]);
        if (out.lr[4 * UPD_ZERO_XYZ + a] != in.lr[4 * UPD_ZERO_XYZ + a])
            chk_fail(&c, "Lsum.xyz = 0: L.%c got %.9g, expected it unchanged (%.9g)", "xyz"[a],
                     out.lr[4 * UPD_ZERO_XYZ + a], in.lr[4 * UPD_ZERO_XYZ + a]);
    }
    for (int k = UPD_HUGE; k <= UPD_HUGER; ++k) {
        double l2 = 0;
        for (int a = 0; a < 3; ++a)
            l2 += (double)out.lr[4 * k + a] * out.lr[4 * k + a];
        c.checked++;
        if (!(fabs(sqrt(l2) - 1.0) < 1e-5))
            chk_fail(&c, "huge Lsum (%g, %g, %g): |L'| got %.9g, expected 1", in.ls[4 * k],
                     in.ls[4 * k + 1], in.ls[4 * k + 2], sqrt(l2));
        if (mode == CLS_MODE_THESIS) {
            c.checked++;
            if (out.lr[4 * k + 3] != in.lr[4 * k + 3])
                chk_fail(&c, "huge Lsum: R got %.9g, expected it unchanged (%.9g): exp(-|Lsum|) = 0",
                         out.lr[4 * k + 3], in.lr[4 * k + 3]);
        }
    }
    chk_finish(&c);
    free_update_case(&in);
    free_update_case(&out);
}

static void test_update_thesis_eq1_direction_and_light(void **state)
{
    (void)state;
    run_update_mode(CLS_MODE_THESIS);
}

static void test_update_orders_resultant_and_accumulation(void **state)
{
    (void)state;
    run_update_mode(CLS_MODE_ORDERS);
}

/* ---------------------------------------------------------------- 4. direct light */

/* A sphere with a smooth fall-off and a gentle variation inside. */
static double blob_density(const double p[3], const double centre[3], double r0, double r1)
{
    double d[3] = {p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]};
    double r = sqrt(dot3(d, d));
    double s = r <= r0 ? 1.0 : r >= r1 ? 0.0 : (r1 - r) / (r1 - r0);
    s = s * s * (3.0 - 2.0 * s);
    return s * (0.8 + 0.2 * sin(3.0 * p[0] + 2.0 * p[1] - p[2]));
}

/* Transmittance to the box exit along dir with a given step count (or the
 * kernel's rule when steps_force = 0); *ratio = len / step. */
static double ref_direct(const cls_grid *g, const float *ga, const float *p4, const double dir[3],
                         double sigma, double step, int steps_force, double *ratio)
{
    const double p[3] = {p4[0], p4[1], p4[2]};
    const float lo[3] = {g->ox, g->oy, g->oz};
    const int nn[3] = {g->nx, g->ny, g->nz};
    double len = INFINITY;
    for (int a = 0; a < 3; ++a) {
        if (dir[a] == 0.0)
            continue;
        double hi = (float)(lo[a] + (float)(nn[a] - 1) * g->cell); /* as the kernel, in float */
        double t = ((dir[a] > 0 ? hi : lo[a]) - p[a]) / dir[a];
        len = fmin(len, t);
    }
    len = fmax(0.0, len);
    *ratio = len / step;
    /* full steps and a last, shorter one; steps_force overrides the count of
     * full steps (where len / step is at an integer and float can tip it) */
    int full = steps_force ? steps_force : (int)(len / step);
    double rest = len - step * full, tau = 0, v[4], q[3];
    ref_trilinear4(g, ga, p, v);
    double prev = v[0];
    for (int k = 1; k <= full; ++k) {
        for (int a = 0; a < 3; ++a)
            q[a] = p[a] + dir[a] * step * k;
        ref_trilinear4(g, ga, q, v);
        tau += 0.5 * (prev + v[0]) * step;
        prev = v[0];
    }
    if (rest > 0) {
        for (int a = 0; a < 3; ++a)
            q[a] = p[a] + dir[a] * len;
        ref_trilinear4(g, ga, q, v);
        tau += 0.5 * (prev + v[0]) * rest;
    }
    return exp(-sigma * tau);
}

static void test_direct_light_matches_trapezoid_march(void **state)
{
    (void)state;
    const cls_grid g = node_grid(-1.1, -0.9, -1.0, 0.1, 23, 20, 22);
    const double centre[3] = {0.05, 0.0, -0.05};
    float *ga = xcalloc((size_t)g.ncells, 16);
    for (int z = 0; z < g.nz; ++z)
        for (int y = 0; y < g.ny; ++y)
            for (int x = 0; x < g.nx; ++x) {
                double p[3] = {g.ox + x * (double)g.cell, g.oy + y * (double)g.cell,
                               g.oz + z * (double)g.cell};
                float *v = ga + 4 * (size_t)((z * g.ny + y) * g.nx + x);
                v[0] = (float)blob_density(p, centre, 0.45, 0.85);
                v[1] = v[2] = v[3] = 0.5f; /* ignored by the kernel */
            }
    const int n = 600;
    float *pos = xcalloc((size_t)n, 16);
    lcg r = {4242};
    const double hi[3] = {g.ox + (g.nx - 1) * (double)g.cell, g.oy + (g.ny - 1) * (double)g.cell,
                          g.oz + (g.nz - 1) * (double)g.cell};
    for (int i = 0; i < n; ++i) {
        double p[3];
        if (i < 400) { /* inside the sphere */
            double d[3];
            lcg_dir(&r, d);
            double rr = 0.85 * cbrt(lcg_unit(&r));
            for (int a = 0; a < 3; ++a)
                p[a] = centre[a] + rr * d[a];
        } else { /* anywhere in the box, some on node planes */
            p[0] = lcg_range(&r, g.ox, hi[0]);
            p[1] = i % 4 == 0 ? g.oy + 7 * (double)g.cell : lcg_range(&r, g.oy, hi[1]);
            p[2] = i % 5 == 0 ? g.oz + 11 * (double)g.cell : lcg_range(&r, g.oz, hi[2]);
        }
        for (int a = 0; a < 3; ++a)
            pos[4 * i + a] = (float)p[a];
        pos[4 * i + 3] = 1.0f;
    }
    /* Points on the box faces: towards some suns the path has length 0. */
    pos[4 * 400 + 1] = (float)hi[1];
    pos[4 * 401 + 0] = g.ox;
    pos[4 * 402 + 2] = (float)hi[2];

    double suns[][3] = {{0.8, -0.35, 0.35}, {0, -1, 0}, {1, 0, 0}, {0, 0, -1},
                        {0.6, 0, -0.8},     {-0.3, 0.5, -0.7}};
    float *cd = xcalloc((size_t)n, 4);
    for (size_t s = 0; s < sizeof suns / sizeof suns[0]; ++s) {
        normalize3(suns[s]);
        cls_direct_params dp = {(float)suns[s][0], (float)suns[s][1], (float)suns[s][2], 5.0f,
                                0.05f, n};
        memset(cd, 0xff, (size_t)n * 4);
        tu_assert_ok(cls__direct_host(g_ctx, n, pos, &dp, &g, ga, cd));
        char label[128];
        snprintf(label, sizeof label, "direct light, sun (%g, %g, %g)", dp.sx, dp.sy, dp.sz);
        chk c;
        chk_init(&c, label);
        /* the kernel marches towards the sun: -dir; -0.0 for zero components */
        const double to_sun[3] = {-(double)dp.sx, -(double)dp.sy, -(double)dp.sz};
        double min_cd = 1;
        for (int i = 0; i < n; ++i) {
            double ratio;
            double want = ref_direct(&g, ga, pos + 4 * i, to_sun, dp.sigma_e, dp.step, 0, &ratio);
            min_cd = fmin(min_cd, want);
            if (near_integer(ratio, 1e-4) && ratio > 0.5) {
                /* len / step at an integer: the float step count may be one off;
                 * compare with the nearer of the two. */
                int st = (int)nearbyint(ratio);
                for (int alt = st - 1; alt <= st; ++alt) {
                    double r2, v = ref_direct(&g, ga, pos + 4 * i, to_sun, dp.sigma_e, dp.step,
                                              alt, &r2);
                    if (fabs(v - cd[i]) < fabs(want - cd[i]))
                        want = v;
                }
            }
            /* tau is ~30 float trapezoid steps: a relative error of ~1e-6 in tau
             * and sigma tau < 10, so 1e-4 relative on Cd is ~10x the float error */
            chk_near(&c, "Cd", (size_t)i, cd[i], want, 1e-6, 1e-4);
        }
        assert_true(min_cd < 0.05); /* the field is thick enough to matter */
        chk_finish(&c);
    }
    free(cd);
    free(pos);
    free(ga);
}

/* ---------------------------------------------------------------- 5. ray march */

typedef struct march_case {
    cls_grid g;
    float *ga, *gb, *gc;
    cls_march_params mp;
    const float *table;
} march_case;

static void make_march_grid(march_case *m)
{
    m->g = node_grid(-0.55, -0.5, -0.6, 0.1, 12, 12, 12);
    const cls_grid *g = &m->g;
    m->ga = xcalloc((size_t)g->ncells, 16);
    m->gb = xcalloc((size_t)g->ncells, 16);
    m->gc = xcalloc((size_t)g->ncells, 16);
    for (int z = 0; z < g->nz; ++z)
        for (int y = 0; y < g->ny; ++y)
            for (int x = 0; x < g->nx; ++x) {
                size_t id = (size_t)((z * g->ny + y) * g->nx + x);
                double p[3] = {g->ox + x * (double)g->cell, g->oy + y * (double)g->cell,
                               g->oz + z * (double)g->cell};
                double r2 = (p[0] - 0.02) * (p[0] - 0.02) + (p[1] + 0.03) * (p[1] + 0.03) +
                            (p[2] - 0.01) * (p[2] - 0.01);
                double D = exp(-r2 / (2 * 0.25 * 0.25));
                double cd = exp(-2.0 * (p[0] + 0.55)) * (0.9 + 0.1 * cos(5 * p[1]));
                float *a = m->ga + 4 * id, *b = m->gb + 4 * id, *c = m->gc + 4 * id;
                /* R mostly in [0, 1], a few nodes slightly above (the kernel clamps) */
                double R = 0.55 + 0.52 * sin(3 * p[0] + 2 * p[2]);
                double co[3] = {0.3 + 0.2 * sin(4 * p[0]), 0.35 + 0.15 * cos(3 * p[1]),
                                0.4 + 0.1 * sin(2 * p[2] + 1)};
                double l[3] = {0.7 + p[1], -0.4 + p[2], 0.5 - p[0]};
                normalize3(l);
                if (x < 4 && y < 4) { /* no resampled direction: isotropic (and R = 0) */
                    l[0] = l[1] = l[2] = 0.0;
                    R = 0.0;
                }
                /* density-premultiplied, as resample.cl stores them */
                a[0] = (float)D;
                a[1] = (float)(D * cd);
                a[2] = (float)(D * R);
                a[3] = 0.0f;
                for (int ch = 0; ch < 3; ++ch) {
                    b[ch] = (float)(D * co[ch]);
                    c[ch] = (float)(D * l[ch]);
                }
                b[3] = c[3] = 0.0f;
            }
}

static void free_march_case(march_case *m)
{
    free(m->ga);
    free(m->gb);
    free(m->gc);
}

/* Camera parameters as host/render.c fills them. */
static void march_camera(cls_march_params *mp, const double eye[3], const double target[3],
                         double yfov_deg, int w, int h)
{
    double fwd[3] = {target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]};
    double upv[3] = {0, 1, 0}, right[3], up[3];
    normalize3(fwd);
    cross3(fwd, upv, right);
    normalize3(right);
    cross3(right, fwd, up);
    double th = tan(0.5 * yfov_deg * PI / 180.0), aspect = (double)w / h;
    mp->ex = (float)eye[0]; mp->ey = (float)eye[1]; mp->ez = (float)eye[2];
    mp->rx = (float)(right[0] * th * aspect); mp->ry = (float)(right[1] * th * aspect);
    mp->rz = (float)(right[2] * th * aspect);
    mp->ux = (float)(up[0] * th); mp->uy = (float)(up[1] * th); mp->uz = (float)(up[2] * th);
    mp->fx = (float)fwd[0]; mp->fy = (float)fwd[1]; mp->fz = (float)fwd[2];
    mp->width = w;
    mp->height = h;
}

typedef struct msample {
    double sigma, direct[3], mie[3], iso[3];
} msample;

static msample ref_march_sample(const march_case *m, const double p[3], const double to_eye[3],
                                const double am_sun[3])
{
    const cls_march_params *mp = &m->mp;
    double a[4], b[4], c[4];
    ref_trilinear4(&m->g, m->ga, p, a);
    ref_trilinear4(&m->g, m->gb, p, b);
    ref_trilinear4(&m->g, m->gc, p, c);
    /* premultiplied fields: A = (D, D Cd, D R), B = D Co, C = D L */
    msample s;
    s.sigma = mp->sigma_e * a[0];
    double k = mp->sigma_e / (4.0 * PI);
    double ll = sqrt(dot3(c, c));
    double r = a[0] > 0 && ll > 0 ? fmin(fmax(a[2] / a[0], 0.0), 1.0) : 0.0;
    double cone = mp->resultant_cone ? fmax(mp->scatter_cone, acos(r)) : mp->scatter_cone;
    double am[3] = {1, 1, 1};
    if (ll > 0) {
        double l[3] = {c[0] / ll, c[1] / ll, c[2] / ll};
        ref_phase_eval(m->table, mp->phase_eval, mp->hg_g, dot3(l, to_eye), cone, am);
    }
    const double sun[3] = {mp->sun_r, mp->sun_g, mp->sun_b};
    for (int ch = 0; ch < 3; ++ch) {
        s.direct[ch] = k * mp->mie_scale * am_sun[ch] * a[1] * sun[ch];
        s.mie[ch] = k * mp->mie_scale * am[ch] * r * b[ch] * sun[ch];
        s.iso[ch] = k * mp->iso_scale * (1.0 - r) * b[ch] * sun[ch];
    }
    return s;
}

/* One pixel of kernels/march.cl in double. steps_delta shifts the step count
 * and tau_stop is the early-stop depth (12): both for decisions a float
 * rounding can tip. Returns the number of steps taken (0 for a miss); *ratio is
 * the span over the step, *tau_end the final optical depth. */
static int ref_march_pixel(const march_case *m, int px, int py, int steps_delta, double tau_stop,
                           double out[16], double *ratio, double *max_tau)
{
    const cls_march_params *mp = &m->mp;
    const cls_grid *g = &m->g;
    double sx = 2.0 * (px + 0.5) / mp->width - 1.0, sy = 1.0 - 2.0 * (py + 0.5) / mp->height;
    double rd[3] = {mp->fx + sx * mp->rx + sy * mp->ux, mp->fy + sx * mp->ry + sy * mp->uy,
                    mp->fz + sx * mp->rz + sy * mp->uz};
    normalize3(rd);
    const double eye[3] = {mp->ex, mp->ey, mp->ez};
    const double to_eye[3] = {-rd[0], -rd[1], -rd[2]};
    const double sund[3] = {mp->sx, mp->sy, mp->sz};
    double am_sun[3];
    ref_phase_eval(m->table, mp->phase_eval, mp->hg_g, dot3(sund, to_eye), (double)CLS_PHASE_CONE0,
                   am_sun);
    const float lo[3] = {g->ox, g->oy, g->oz};
    const int nn[3] = {g->nx, g->ny, g->nz};
    double tmin = 0.0, tmax = INFINITY;
    for (int a = 0; a < 3; ++a) {
        double hi = (float)(lo[a] + (float)(nn[a] - 1) * g->cell); /* as the kernel, in float */
        double inv = 1.0 / rd[a];
        double t0 = (lo[a] - eye[a]) * inv, t1 = (hi - eye[a]) * inv;
        double tn = fmin(t0, t1), tf = fmax(t0, t1);
        if (isnan(tn)) tn = -INFINITY;
        if (isnan(tf)) tf = INFINITY;
        tmin = fmax(tmin, tn);
        tmax = fmin(tmax, tf);
    }
    double direct[3] = {0, 0, 0}, mie[3] = {0, 0, 0}, iso[3] = {0, 0, 0}, trans = 1.0;
    int taken = 0;
    *ratio = 0;
    *max_tau = 0;
    if (tmax > tmin) {
        *ratio = (tmax - tmin) / mp->step;
        /* full steps and a last, shorter one; steps_delta shifts the count of
         * full steps where the span is at an integer number of them */
        int full = (int)((tmax - tmin) / mp->step) + steps_delta;
        if (full < 0)
            full = 0;
        double rest = (tmax - tmin) - mp->step * full;
        int steps = full + (rest > 0);
        double tau = 0.0, p[3];
        for (int a = 0; a < 3; ++a)
            p[a] = eye[a] + rd[a] * tmin;
        msample prev = ref_march_sample(m, p, to_eye, am_sun);
        for (int k = 1; k <= steps; ++k) {
            double dt = k <= full ? mp->step : rest;
            for (int a = 0; a < 3; ++a)
                p[a] = eye[a] + rd[a] * (k <= full ? tmin + mp->step * k : tmax);
            msample cur = ref_march_sample(m, p, to_eye, am_sun);
            double tau1 = tau + 0.5 * (prev.sigma + cur.sigma) * dt;
            double T0 = exp(-tau), T1 = exp(-tau1);
            for (int ch = 0; ch < 3; ++ch) {
                direct[ch] += 0.5 * dt * (prev.direct[ch] * T0 + cur.direct[ch] * T1);
                mie[ch] += 0.5 * dt * (prev.mie[ch] * T0 + cur.mie[ch] * T1);
                iso[ch] += 0.5 * dt * (prev.iso[ch] * T0 + cur.iso[ch] * T1);
            }
            tau = tau1;
            prev = cur;
            taken = k;
            if (tau > tau_stop)
                break;
        }
        trans = exp(-tau);
        *max_tau = tau;
    }
    double alpha = 1.0 - trans;
    const double sky[3] = {mp->sky_r, mp->sky_g, mp->sky_b};
    for (int ch = 0; ch < 3; ++ch) {
        double amb = sky[ch] * alpha;
        out[ch] = direct[ch] + mie[ch] + iso[ch] + amb;
        out[4 + ch] = direct[ch];
        out[7 + ch] = mie[ch];
        out[10 + ch] = iso[ch];
        out[13 + ch] = amb;
    }
    out[3] = alpha;
    return taken;
}

/* Transmittance T = 1 - alpha: float alpha near 1 keeps T to ~6e-8, and the
 * early stop at tau = 12 shows only there (T ~ 6e-6 instead of smaller). */
#define MARCH_T_ABS 1e-7
#define MARCH_T_REL 0.05

static int march_pixel_near(const float *got, const double *want)
{
    for (int ch = 0; ch < 16; ++ch)
        if (!tu_near(got[ch], want[ch], 1e-6, 1e-3))
            return 0;
    return tu_near(1.0 - (double)got[3], 1.0 - want[3], MARCH_T_ABS, MARCH_T_REL);
}

static void run_march(const char *label, march_case *m, int expect_miss)
{
    const cls_march_params *mp = &m->mp;
    const int w = mp->width, h = mp->height;
    float *out = xcalloc((size_t)w * h, 16 * sizeof(float));
    memset(out, 0xff, (size_t)w * h * 16 * sizeof(float));
    tu_assert_ok(cls__march_host(g_ctx, &m->g, m->ga, m->gb, m->gc, m->table, mp, out));
    static const char *const names[16] = {"R",     "G",     "B",     "A",     "direct.R", "direct.G",
                                          "direct.B", "mie.R", "mie.G", "mie.B", "iso.R",  "iso.G",
                                          "iso.B", "ambient.R", "ambient.G", "ambient.B"};
    chk c;
    chk_init(&c, label);
    int misses = 0, stopped = 0;
    for (int py = 0; py < h; ++py)
        for (int px = 0; px < w; ++px) {
            const float *o = out + (size_t)(py * w + px) * 16;
            double want[16], ratio, tau;
            int taken = ref_march_pixel(m, px, py, 0, 12.0, want, &ratio, &tau);
            size_t idx = (size_t)(py * w + px);
            if (taken == 0) {
                misses++;
                for (int ch = 0; ch < 16; ++ch) {
                    c.checked++;
                    if (o[ch] != 0.0f)
                        chk_fail(&c, "pixel (%d, %d) misses the box: %s got %.9g, expected 0",
                                 px, py, names[ch], o[ch]);
                }
                continue;
            }
            stopped += tau > 12.0;
            if (!march_pixel_near(o, want)) {
                /* Decisions a float rounding can tip: the step count when the
                 * span is an integer number of steps, the early stop at tau = 12. */
                double alt[16], r2, t2;
                int found = 0;
                for (int sd = -1; sd <= 1 && !found; ++sd) {
                    if (sd != 0 && !near_integer(ratio, 1e-4))
                        continue;
                    for (int ts = -1; ts <= 1 && !found; ++ts) {
                        if (sd == 0 && ts == 0)
                            continue;
                        ref_march_pixel(m, px, py, sd, 12.0 * (1.0 + 1e-4 * ts), alt, &r2, &t2);
                        found = march_pixel_near(o, alt);
                    }
                }
                if (found)
                    continue;
            }
            /* float trilinear, phase lookup and exp over ~30-60 steps: ~1e-5
             * relative; 1e-3 relative + 1e-6 absolute leaves a wide margin */
            for (int ch = 0; ch < 16; ++ch) {
                char what[64];
                snprintf(what, sizeof what, "pixel (%d, %d) %s", px, py, names[ch]);
                chk_near(&c, what, idx, o[ch], want[ch], 1e-6, 1e-3);
            }
            char what[64];
            snprintf(what, sizeof what, "pixel (%d, %d) T = 1 - A", px, py);
            chk_near(&c, what, idx, 1.0 - (double)o[3], 1.0 - want[3], MARCH_T_ABS, MARCH_T_REL);
        }
    print_message("  %s: %d pixel(s) miss the box, %d stop early at tau > 12\n", label, misses,
                  stopped);
    if (expect_miss)
        assert_true(misses > 0);
    else
        assert_int_equal(misses, 0);
    chk_finish(&c);
    free(out);
}

static void march_common_params(march_case *m, int resultant)
{
    cls_march_params *mp = &m->mp;
    double sun[3] = {0.8, -0.35, 0.35};
    normalize3(sun);
    mp->sx = (float)sun[0]; mp->sy = (float)sun[1]; mp->sz = (float)sun[2];
    mp->sun_r = 1.0f; mp->sun_g = 0.95f; mp->sun_b = 0.9f;
    mp->sky_r = 0.1f; mp->sky_g = 0.13f; mp->sky_b = 0.18f;
    mp->sigma_e = 25.0f; /* central rays pass tau = 12 */
    mp->mie_scale = 1.2f;
    mp->iso_scale = 0.9f;
    /* as render.c: the point volume (radius a) seen from a mean free path */
    double h = m->g.cell;
    mp->scatter_cone = (float)atan2(cbrt(3.0 / (4.0 * PI)) * h, fmax(1.0 / mp->sigma_e, h));
    mp->resultant_cone = resultant;
}

static void test_march_matches_reference_outside_camera(void **state)
{
    (void)state;
    march_case m;
    make_march_grid(&m);
    m.table = phase_table(TAB_DEFAULT);
    for (int resultant = 0; resultant <= 1; ++resultant) {
        memset(&m.mp, 0, sizeof m.mp);
        const double eye[3] = {0.3, 0.4, 2.5}, target[3] = {0, 0, 0};
        march_camera(&m.mp, eye, target, 36.0, 16, 12); /* the corners miss the box */
        march_common_params(&m, resultant);
        m.mp.step = 0.05f;
        run_march(resultant ? "march, camera outside, resultant cone" : "march, camera outside",
                  &m, 1);
    }
    /* A view straight down the z axis on a 15 x 11 image: the centre column
     * and row have ray components of exactly 0 (the centre ray is (0, 0, -1)),
     * which the slab test turns into 1/0 = inf and must not turn into NaN. */
    memset(&m.mp, 0, sizeof m.mp);
    const double eye[3] = {0.0, 0.0, 3.0}, target[3] = {0.0, 0.0, 0.0};
    march_camera(&m.mp, eye, target, 30.0, 15, 11);
    march_common_params(&m, 0);
    m.mp.step = 0.04f;
    run_march("march, camera on the z axis", &m, 1);
    free_march_case(&m);
}

static void test_march_matches_reference_camera_inside_box(void **state)
{
    (void)state;
    march_case m;
    make_march_grid(&m);
    m.table = phase_table(TAB_HG07);
    memset(&m.mp, 0, sizeof m.mp);
    const double eye[3] = {0.1, -0.05, 0.2}, target[3] = {0.3, 0.2, -0.5};
    march_camera(&m.mp, eye, target, 70.0, 16, 12);
    march_common_params(&m, 1);
    m.mp.step = 0.037f;
    run_march("march, camera inside the box", &m, 0);
    /* the same with the HG formula instead of the table */
    m.mp.phase_eval = CLS_PHASE_EVAL_HG;
    m.mp.hg_g = 0.7f;
    run_march("march, camera inside the box, hg formula", &m, 0);
    free_march_case(&m);
}

/* ---------------------------------------------------------------- 6. phase tables */

/* (1/2) integral over [0, pi] of the kernels' interpolant times sin(theta)
 * d theta = (1/2) integral over c in [-1, 1] of it. Each half has c = +-(1 - x^2)
 * with the value linear in x = u / (H - 1) on every entry interval, so each
 * half is the integral of f(x) x dx over [0, 1], which Simpson's rule
 * integrates exactly interval by interval (f x is quadratic there). */
static double table_integral(const float *row, int ch)
{
    const int H = CLS_PHASE_N / 2;
    double sum = 0;
    for (int half = 0; half < 2; ++half) {
        const float *r = row + 4 * (size_t)(half * H);
        for (int i = 0; i < H - 1; ++i) {
            double x0 = (double)i / (H - 1), x1 = (double)(i + 1) / (H - 1), xm = 0.5 * (x0 + x1);
            double f0 = r[4 * i + ch], f1 = r[4 * (i + 1) + ch], fm = 0.5 * (f0 + f1);
            sum += (x1 - x0) / 6.0 * (f0 * x0 + 4.0 * fm * xm + f1 * x1);
        }
    }
    return sum;
}

/* theta_max_deg: level 0 is compared with the function below this angle only
 * (the Mie table's glory rings are narrower than some cones near 180). */
static void check_phase_table(const char *label, int which, const cls_phase *ph,
                              double theta_max_deg)
{
    const float *table = phase_table(which);
    chk c;
    chk_init(&c, label);
    for (int l = 0; l < CLS_PHASE_LEVELS; ++l) {
        const float *row = table + (size_t)4 * CLS_PHASE_N * l;
        for (int ch = 0; ch < 3; ++ch) {
            char what[64];
            snprintf(what, sizeof what, "normalisation of level %d channel %d", l, ch);
            chk_near(&c, what, (size_t)l, table_integral(row, ch), 1.0, 1e-3, 0.0);
        }
    }
    /* Level 0 (the sun's disc, 0.27 degrees) is the function itself away from
     * the forward peak. */
    const float *row0 = table;
    for (int i = 0; i < CLS_PHASE_N; ++i) {
        double theta = table_theta(i);
        if (theta <= 5.0 * PI / 180.0 || theta > theta_max_deg * PI / 180.0)
            continue;
        double v[3];
        tu_assert_ok(cls_phase_eval(ph, theta, v));
        for (int ch = 0; ch < 3; ++ch)
            chk_near(&c, "level 0 vs cls_phase_eval (theta > 5 deg)", (size_t)i, row0[4 * i + ch],
                     v[ch], 0.0, 0.02);
    }
    /* Each level at theta = 0 is the average of the function over its cone:
     * (integral of f sin over [0, alpha]) / (1 - cos alpha), here by the
     * midpoint rule in x with theta = alpha x^2 (dense where a forward peak is).
     * 10%: the host's 12 x 12 sample cone average is that good for a lobe as
     * wide as HG 0.85's (6% low at the widest cone, 34 degrees); it must not
     * be off by factors. */
    for (int l = 0; l < CLS_PHASE_LEVELS; ++l) {
        double alpha = (double)CLS_PHASE_CONE0 * ldexp(1.0, l), sum = 0;
        enum { M = 20000 };
        for (int k = 0; k < M; ++k) {
            double x = (k + 0.5) / M, th = alpha * x * x, v[3];
            tu_assert_ok(cls_phase_eval(ph, th, v));
            sum += v[0] * sin(th) * 2.0 * alpha * x / M;
        }
        double want = sum / (1.0 - cos(alpha));
        char what[96];
        snprintf(what, sizeof what, "level %d (cone %.3g deg) at theta = 0 vs the exact cone average",
                 l, alpha * 180.0 / PI);
        chk_near(&c, what, (size_t)l, table[(size_t)4 * CLS_PHASE_N * l], want, 0.0, 0.10);
    }
    /* Wider cones are smoother: the forward maximum falls level by level. */
    for (int l = 1; l < CLS_PHASE_LEVELS; ++l)
        for (int ch = 0; ch < 3; ++ch) {
            const float *prev = table + (size_t)4 * CLS_PHASE_N * (l - 1);
            const float *cur = table + (size_t)4 * CLS_PHASE_N * l;
            c.checked++;
            if (!(cur[ch] < prev[ch] && cur[ch] < row0[ch]))
                chk_fail(&c,
                         "level %d at theta = 0, channel %d: got %.9g, expected below level %d "
                         "(%.9g) and level 0 (%.9g)",
                         l, ch, cur[ch], l - 1, prev[ch], row0[ch]);
        }
    chk_finish(&c);
}

static void test_phase_table_hg_normalised_and_smoothed(void **state)
{
    (void)state;
    cls_phase ph;
    memset(&ph, 0, sizeof ph);
    ph.kind = CLS_PHASE_HG;
    ph.g = 0.85;
    check_phase_table("phase table hg 0.85", TAB_HG085, &ph, 180);
}

/* The analytic path's cone average (HG of g (1 + cos c) / 2, the exact first
 * moment) against the table's cone-averaged levels, which integrate HG over
 * each cap (host/phase.c), at every table angle: the largest relative error
 * and the fraction of the light the approximation puts in the wrong place
 * (half the integral of |approx - table| over the sphere, from
 * table_integral's rule). A single HG keeps the first moment but attenuates
 * the higher moments less than a cap does, so its forward peak is too high
 * for cones comparable to the lobe's width (1 - g radians). The bounds are the
 * measured values plus 10 %: a change of the formula or the table shows. */
static void check_hg_formula_levels(double g, int which, const double max_rel[CLS_PHASE_LEVELS],
                                    const double max_moved[CLS_PHASE_LEVELS])
{
    const float *table = phase_table(which);
    char label[64];
    snprintf(label, sizeof label, "hg %.2f formula vs table levels", g);
    chk c;
    chk_init(&c, label);
    float *diff = xcalloc((size_t)CLS_PHASE_N, 16);
    for (int l = 0; l < CLS_PHASE_LEVELS; ++l) {
        const float *row = table + (size_t)4 * CLS_PHASE_N * l;
        double cone = (double)CLS_PHASE_CONE0 * ldexp(1.0, l), worst = 0;
        int at = 0;
        for (int i = 0; i < CLS_PHASE_N; ++i) {
            double v[3];
            ref_phase_cone_hg(g, cos(table_theta(i)), cone, v);
            double rel = fabs(v[0] / row[4 * i] - 1.0);
            if (rel > worst) {
                worst = rel;
                at = i;
            }
            diff[4 * i] = (float)fabs(v[0] - row[4 * i]);
        }
        double moved = 0.5 * table_integral(diff, 0);
        print_message("  %s: level %d (cone %.2f deg): max relative %.3e at %.2f deg, "
                      "light moved %.3e\n",
                      label, l, cone * 180.0 / PI, worst, table_theta(at) * 180.0 / PI, moved);
        chk_near(&c, "max relative error", (size_t)l, worst, 0.0, max_rel[l], 0.0);
        chk_near(&c, "light moved", (size_t)l, moved, 0.0, max_moved[l], 0.0);
    }
    free(diff);
    chk_finish(&c);
}

static void test_hg_formula_cone_average_vs_table(void **state)
{
    (void)state;
    /* Measured (PoCL and host agree: this is double arithmetic on the float
     * table): the error grows as cone^2, about 6.3 cone^2 (g 0.7) and
     * 25 cone^2 (g 0.85) relative at the forward peak, so it is within 1 % for
     * cones up to 2.1 degrees (g 0.7) and 1.1 degrees (g 0.85); at the widest
     * cone (34 degrees) the formula's peak is 1.9 (g 0.7) and 3.9 (g 0.85)
     * times the cap average and moves 10 % and 24 % of the light. */
    const double rel07[CLS_PHASE_LEVELS] = {1.1e-4, 4.4e-4, 1.8e-3, 7.0e-3,
                                            2.8e-2, 0.106, 0.371, 0.959};
    const double mov07[CLS_PHASE_LEVELS] = {1.2e-5, 4.7e-5, 1.9e-4, 7.4e-4,
                                            2.9e-3, 1.13e-2, 3.96e-2, 0.106};
    const double rel085[CLS_PHASE_LEVELS] = {6.1e-4, 2.5e-3, 9.7e-3, 3.9e-2,
                                             0.150, 0.546, 1.66, 3.14};
    const double mov085[CLS_PHASE_LEVELS] = {5.9e-5, 2.4e-4, 9.5e-4, 3.8e-3,
                                             1.46e-2, 5.2e-2, 0.145, 0.260};
    check_hg_formula_levels(0.7, TAB_HG07, rel07, mov07);
    check_hg_formula_levels(0.85, TAB_HG085, rel085, mov085);
}

static void test_phase_table_default_draine_normalised_and_smoothed(void **state)
{
    (void)state;
    cls_phase ph;
    memset(&ph, 0, sizeof ph);
    ph.kind = CLS_PHASE_DRAINE;
    ph.diameter_um = 20;
    check_phase_table("phase table hg+draine 20 um", TAB_DEFAULT, &ph, 180);
}

/* The built-in Lorenz-Mie table: normalised at every level, level 0 the table
 * itself up to 170 degrees (beyond, the sun's 0.27 degree disc averages the
 * glory's rings, spaced about 1 degree, by a few percent). */
static void test_phase_table_builtin_mie_normalised_and_smoothed(void **state)
{
    (void)state;
    cls_phase ph;
    memset(&ph, 0, sizeof ph);
    ph.kind = CLS_PHASE_DEFAULT;
    check_phase_table("phase table built-in Mie", TAB_MIE, &ph, 170);
}

static void test_phase_table_isotropic_is_one(void **state)
{
    (void)state;
    const float *t = phase_table(TAB_ISO);
    for (size_t k = 0; k < (size_t)CLS_PHASE_LEVELS * CLS_PHASE_N; ++k)
        for (int ch = 0; ch < 3; ++ch)
            if (fabsf(t[4 * k + ch] - 1.0f) > 1e-6f)
                fail_msg("isotropic table[%zu].%d: got %.9g, expected 1", k, ch, t[4 * k + ch]);
}

/* ---------------------------------------------------------------- resampling and permutation */

/* kernels/resample.cl: every node gathers the points within one spacing with
 * a trilinear tent weight; D is the weighted sum (at most 1), light, ratio and
 * direction weighted means. The reference is a brute force over all points
 * for every node. */
static void test_resample_matches_tent_weights(void **state)
{
    (void)state;
    enum { NX = 14, NY = 12, NZ = 13 };
    const double h = 0.1;
    const int n = NX * NY * NZ;
    float *pos = xcalloc((size_t)n, 16), *ci = xcalloc((size_t)n, 16), *cd = xcalloc((size_t)n, 4),
          *lr = xcalloc((size_t)n, 16);
    lcg r = {31337};
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    int k = 0;
    for (int z = 0; z < NZ; ++z)
        for (int y = 0; y < NY; ++y)
            for (int x = 0; x < NX; ++x, ++k) {
                const int ijk[3] = {x, y, z};
                for (int a = 0; a < 3; ++a) {
                    pos[4 * k + a] = (float)((ijk[a] - 6) * h + lcg_range(&r, -0.3, 0.3) * h);
                    lo[a] = fmin(lo[a], pos[4 * k + a]);
                    hi[a] = fmax(hi[a], pos[4 * k + a]);
                }
                pos[4 * k + 3] = (float)lcg_range(&r, 0.2, 1.0);
                cd[k] = (float)lcg_range(&r, 0.1, 1.0);
                for (int a = 0; a < 3; ++a) /* a few points with Ci < Cd: Co is clamped at 0 */
                    ci[4 * k + a] = cd[k] + (float)lcg_range(&r, k % 17 == 0 ? -0.5 : 0.0, 1.0);
                double l[3];
                lcg_dir(&r, l);
                l[0] += 1.2; /* a coherent direction field: the means do not cancel */
                normalize3(l);
                for (int a = 0; a < 3; ++a)
                    lr[4 * k + a] = (float)l[a];
                lr[4 * k + 3] = (float)lcg_unit(&r);
            }
    cls__buf bpos = {0}, bci = {0}, bcd = {0}, blr = {0};
    cls__volume vol;
    memset(&vol, 0, sizeof vol);
    tu_assert_ok(cls__buf_create(g_ctx, &bpos, (size_t)n * 16, pos, "test positions"));
    tu_assert_ok(cls__buf_create(g_ctx, &bci, (size_t)n * 16, ci, "test Ci"));
    tu_assert_ok(cls__buf_create(g_ctx, &bcd, (size_t)n * 4, cd, "test Cd"));
    tu_assert_ok(cls__buf_create(g_ctx, &blr, (size_t)n * 16, lr, "test L, R"));
    tu_assert_ok(cls__resample(g_ctx, &bpos, &bci, &bcd, &blr, n, h, lo, hi, &vol));
    const cls_grid g = vol.nodes;
    size_t nn = (size_t)dense_cells(&g);
    float *ga = xcalloc(nn, 16), *gb = xcalloc(nn, 16), *gc = xcalloc(nn, 16);
    /* the sparse bricks expanded: nodes in absent bricks read 0 */
    tu_assert_ok(cls__volume_read_dense(g_ctx, &vol, ga, gb, gc));
    cls__volume_release(g_ctx, &vol);
    cls__buf_release(g_ctx, &bpos);
    cls__buf_release(g_ctx, &bci);
    cls__buf_release(g_ctx, &bcd);
    cls__buf_release(g_ctx, &blr);

    chk c;
    chk_init(&c, "resample");
    static const char *const an[4] = {"A.D", "A.D*Cd", "A.D*R", "A.w"};
    static const char *const bn[4] = {"B.D*Co.r", "B.D*Co.g", "B.D*Co.b", "B.w"};
    static const char *const cn[4] = {"C.D*L.x", "C.D*L.y", "C.D*L.z", "C.w"};
    size_t empty = 0;
    for (int iz = 0; iz < g.nz; ++iz)
        for (int iy = 0; iy < g.ny; ++iy)
            for (int ix = 0; ix < g.nx; ++ix) {
                size_t id = (size_t)((iz * g.ny + iy) * g.nx + ix);
                /* the node position in float, as the kernel computes it */
                const float xf[3] = {g.ox + (float)ix * g.cell, g.oy + (float)iy * g.cell,
                                     g.oz + (float)iz * g.cell};
                double ws = 0, ds = 0, cds = 0, rs = 0, cos_[3] = {0, 0, 0}, ls[3] = {0, 0, 0};
                double dws = 0; /* bound on the float error of the weights, summed */
                for (int i = 0; i < n; ++i) {
                    double t[3];
                    for (int a = 0; a < 3; ++a)
                        t[a] = 1.0 - fabs((double)pos[4 * i + a] - xf[a]) * (double)g.inv_cell;
                    if (!(t[0] > 0 && t[1] > 0 && t[2] > 0))
                        continue;
                    double w = t[0] * t[1] * t[2], wd = w * pos[4 * i + 3];
                    /* The kernel's node position and |p - x| carry an ulp or
                     * two of the coordinate (FMA contraction or not), which is
                     * ulp * inv_cell absolute on each tent factor: large
                     * relative to a tent near its edge. */
                    double dt = 4.0 * FLT_EPSILON * (fabs(xf[0]) + fabs(xf[1]) + fabs(xf[2]) + h) *
                                (double)g.inv_cell;
                    dws += dt * (t[1] * t[2] + t[0] * t[2] + t[0] * t[1]);
                    ws += w;
                    /* every field premultiplied by the density (resample.cl) */
                    ds += wd;
                    cds += wd * cd[i];
                    rs += wd * lr[4 * i + 3];
                    for (int a = 0; a < 3; ++a) {
                        cos_[a] += wd * fmax((double)ci[4 * i + a] - cd[i], 0.0);
                        ls[a] += wd * lr[4 * i + a];
                    }
                }
                empty += ws == 0;
                double sc = ds > 1.0 ? 1.0 / ds : 1.0;
                double wa[4] = {ds * sc, cds * sc, rs * sc, 0};
                double wb[4] = {cos_[0] * sc, cos_[1] * sc, cos_[2] * sc, 0};
                double wc[4] = {ls[0] * sc, ls[1] * sc, ls[2] * sc, 0};
                /* Sums of at most ~27 float terms: 1e-5 relative is ~10x their
                 * rounding. On top, the weight errors dws times the largest
                 * value a term carries (below 2). */
                double tol = 1e-6 + 2.0 * dws;
                for (int a = 0; a < 4; ++a) {
                    chk_near(&c, an[a], id, ga[4 * id + a], wa[a], tol, 1e-5);
                    chk_near(&c, bn[a], id, gb[4 * id + a], wb[a], tol, 1e-5);
                    chk_near(&c, cn[a], id, gc[4 * id + a], wc[a], tol, 1e-5);
                }
            }
    print_message("  resample: %d points onto %zu nodes (%zu without points)\n", n, nn, empty);
    assert_true(empty > 0 && empty < nn);
    chk_finish(&c);
    free(ga);
    free(gb);
    free(gc);
    free(pos);
    free(ci);
    free(cd);
    free(lr);
}

/* kernels/binning.cl permute4: dst[k] = src[order[k]], bit for bit. */
static void test_permute4_gathers_in_order(void **state)
{
    (void)state;
    const int n = 10007; /* not a multiple of the work-group size */
    float *src = xcalloc((size_t)n, 16), *dst = xcalloc((size_t)n, 16);
    uint32_t *order = xcalloc((size_t)n, 4);
    lcg r = {2718};
    for (int i = 0; i < n; ++i) {
        order[i] = (uint32_t)i;
        for (int a = 0; a < 4; ++a)
            src[4 * i + a] = (float)lcg_range(&r, -1e3, 1e3);
    }
    for (int i = n - 1; i > 0; --i) { /* Fisher-Yates */
        int j = (int)(lcg_next(&r) % (uint32_t)(i + 1));
        uint32_t t = order[i];
        order[i] = order[j];
        order[j] = t;
    }
    cls__buf bs = {0}, bo = {0}, bd = {0};
    tu_assert_ok(cls__buf_create(g_ctx, &bs, (size_t)n * 16, src, "test src"));
    tu_assert_ok(cls__buf_create(g_ctx, &bo, (size_t)n * 4, order, "test order"));
    tu_assert_ok(cls__buf_create(g_ctx, &bd, (size_t)n * 16, NULL, "test dst"));
    tu_assert_ok(cls__set_args(g_ctx, CLS_K_PERMUTE4, sizeof(cl_mem), &bs.mem, sizeof(cl_mem),
                               &bo.mem, sizeof(int), &n, sizeof(cl_mem), &bd.mem, (size_t)0));
    tu_assert_ok(cls__run1d(g_ctx, CLS_K_PERMUTE4, (size_t)n, 0));
    tu_assert_ok(cls__buf_read(g_ctx, &bd, dst, (size_t)n * 16));
    cls__buf_release(g_ctx, &bs);
    cls__buf_release(g_ctx, &bo);
    cls__buf_release(g_ctx, &bd);
    for (int k = 0; k < n; ++k)
        if (memcmp(dst + 4 * k, src + 4 * (size_t)order[k], 16) != 0)
            fail_msg("permute4: dst[%d] = (%g, %g, %g, %g), expected src[order[%d] = %u] = "
                     "(%g, %g, %g, %g)",
                     k, dst[4 * k], dst[4 * k + 1], dst[4 * k + 2], dst[4 * k + 3], k, order[k],
                     src[4 * order[k]], src[4 * order[k] + 1], src[4 * order[k] + 2],
                     src[4 * order[k] + 3]);
    free(src);
    free(dst);
    free(order);
}

/* ---------------------------------------------------------------- main */

static int group_setup(void **state)
{
    (void)state;
    g_ctx = tu_context();
    if (!g_ctx) {
        print_error("no OpenCL context (%s)\n", cls_last_error());
        return -1;
    }
    print_message("device: %s / %s\n", cls_context_platform_name(g_ctx),
                  cls_context_device_name(g_ctx));
    return 0;
}

static int group_teardown(void **state)
{
    (void)state;
    for (int i = 0; i < TAB_COUNT; ++i) {
        free(g_tables[i]);
        g_tables[i] = NULL;
    }
    tu_context_release();
    g_ctx = NULL;
    return 0;
}

/* ------------------------------------------- 7. sparse grid and empty space */

/* March a volume (cls__enqueue_march) into out; steps gets the per-pixel counts. */
static void march_volume(const cls__volume *vol, const float *table, const cls_march_params *mp,
                         float *out, uint32_t *steps)
{
    size_t npx = (size_t)mp->width * mp->height;
    cls__buf tab = {0}, fb = {0}, st = {0};
    tu_assert_ok(cls__buf_create(g_ctx, &tab, CLS_PHASE_TABLE_BYTES, table, "phase table"));
    tu_assert_ok(cls__buf_create(g_ctx, &fb, npx * CLS_CHANNELS * 4, NULL, "framebuffer"));
    tu_assert_ok(cls__buf_create(g_ctx, &st, npx * 4, NULL, "steps"));
    tu_assert_ok(cls__enqueue_march(g_ctx, vol, &tab, mp, &fb, &st));
    tu_assert_ok(cls__buf_read(g_ctx, &fb, out, npx * CLS_CHANNELS * 4));
    tu_assert_ok(cls__buf_read(g_ctx, &st, steps, npx * 4));
    cls__buf_release(g_ctx, &tab);
    cls__buf_release(g_ctx, &fb);
    cls__buf_release(g_ctx, &st);
}

/* Direct light through a volume (kernels/direct.cl) for n points. */
static void direct_volume(const cls__volume *vol, int n, const float *pos4,
                          const cls_direct_params *dp, float *cd)
{
    cls__buf pos = {0}, out = {0};
    tu_assert_ok(cls__buf_create(g_ctx, &pos, (size_t)n * 16, pos4, "positions"));
    tu_assert_ok(cls__buf_create(g_ctx, &out, (size_t)n * 4, NULL, "direct light"));
    tu_assert_ok(cls__set_args(g_ctx, CLS_K_DIRECT_LIGHT, sizeof(cl_mem), &pos.mem, sizeof *dp, dp,
                               sizeof(cls_grid), &vol->nodes, sizeof(cl_mem), &vol->bricks.mem,
                               sizeof(cl_mem), &vol->a.mem, sizeof(cl_mem), &out.mem, (size_t)0));
    tu_assert_ok(cls__run1d(g_ctx, CLS_K_DIRECT_LIGHT, (size_t)n, 0));
    tu_assert_ok(cls__buf_read(g_ctx, &out, cd, (size_t)n * 4));
    cls__buf_release(g_ctx, &pos);
    cls__buf_release(g_ctx, &out);
}

/* Two blobs of points 80 spacings apart, resampled: the sparse grid stores only
 * the bricks near them, and the march and the direct light that skip empty
 * regions give bit for bit what marching every step gives (the same volume
 * with every brick stored, where nothing can be skipped: the dense march). */
static void test_sparse_grid_skipping_is_exact(void **state)
{
    (void)state;
    const double h = 0.1;
    const int per = 700, n = 2 * per;
    float *pos = xcalloc((size_t)n, 16), *ci = xcalloc((size_t)n, 16), *cd = xcalloc((size_t)n, 4),
          *lr = xcalloc((size_t)n, 16);
    lcg r = {4242};
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (int i = 0; i < n; ++i) {
        /* blob 0 round (0, 0, 0), blob 1 round (8, 0.3, -0.2): radius 0.55 */
        const double c[3] = {i < per ? 0.0 : 8.0, i < per ? 0.0 : 0.3, i < per ? 0.0 : -0.2};
        double v[3];
        do {
            for (int a = 0; a < 3; ++a)
                v[a] = lcg_range(&r, -0.55, 0.55);
        } while (v[0] * v[0] + v[1] * v[1] + v[2] * v[2] > 0.55 * 0.55);
        for (int a = 0; a < 3; ++a) {
            pos[4 * i + a] = (float)(c[a] + v[a]);
            lo[a] = fmin(lo[a], pos[4 * i + a]);
            hi[a] = fmax(hi[a], pos[4 * i + a]);
        }
        pos[4 * i + 3] = (float)lcg_range(&r, 0.3, 1.0);
        cd[i] = (float)lcg_range(&r, 0.1, 1.0);
        double l[3];
        lcg_dir(&r, l);
        for (int a = 0; a < 3; ++a) {
            ci[4 * i + a] = cd[i] + (float)lcg_range(&r, 0.0, 0.5);
            lr[4 * i + a] = (float)l[a];
        }
        lr[4 * i + 3] = (float)lcg_unit(&r);
    }
    cls__buf bpos = {0}, bci = {0}, bcd = {0}, blr = {0};
    cls__volume vol, full;
    memset(&vol, 0, sizeof vol);
    tu_assert_ok(cls__buf_create(g_ctx, &bpos, (size_t)n * 16, pos, "test positions"));
    tu_assert_ok(cls__buf_create(g_ctx, &bci, (size_t)n * 16, ci, "test Ci"));
    tu_assert_ok(cls__buf_create(g_ctx, &bcd, (size_t)n * 4, cd, "test Cd"));
    tu_assert_ok(cls__buf_create(g_ctx, &blr, (size_t)n * 16, lr, "test L, R"));
    tu_assert_ok(cls__resample(g_ctx, &bpos, &bci, &bcd, &blr, n, h, lo, hi, &vol));
    const cls_grid g = vol.nodes;
    size_t nn = (size_t)dense_cells(&g);
    float *ga = xcalloc(nn, 16), *gb = xcalloc(nn, 16), *gc = xcalloc(nn, 16);
    tu_assert_ok(cls__volume_read_dense(g_ctx, &vol, ga, gb, gc));
    tu_assert_ok(cls__volume_from_dense(g_ctx, &g, ga, gb, gc, 1, &full));
    double bricks_box = ceil(g.nx / 8.0) * ceil(g.ny / 8.0) * ceil(g.nz / 8.0);
    print_message("  sparse: %d of %.0f bricks stored (dense: %d)\n", vol.nodes.ncells, bricks_box,
                  full.nodes.ncells);
    /* each blob (13 nodes across) touches at most 3^3 bricks */
    assert_true(vol.nodes.ncells <= 2 * 27);
    assert_true(full.nodes.ncells == (int)bricks_box && bricks_box >= 2.0 * vol.nodes.ncells);

    /* Views along the blobs' axis (rays through both and the gap), across it,
     * and from inside the box between them. */
    static const double eyes[3][3] = {{-3.0, 0.4, 0.3}, {4.0, 0.5, 6.0}, {4.0, 0.1, 0.05}};
    static const double targets[3][3] = {{8.0, 0.2, -0.2}, {4.0, 0.1, -0.1}, {8.0, 0.3, -0.2}};
    const float *table = phase_table(TAB_DEFAULT);
    for (int v = 0; v < 3; ++v) {
        march_case m;
        memset(&m, 0, sizeof m);
        m.g = g;
        march_camera(&m.mp, eyes[v], targets[v], v == 1 ? 60.0 : 30.0, 24, 16);
        march_common_params(&m, v & 1);
        m.mp.sigma_e = 4.0f;
        m.mp.step = (float)(0.5 * h);
        size_t npx = (size_t)m.mp.width * m.mp.height;
        float *o1 = xcalloc(npx, CLS_CHANNELS * 4), *o2 = xcalloc(npx, CLS_CHANNELS * 4);
        uint32_t *s1 = xcalloc(npx, 4), *s2 = xcalloc(npx, 4);
        march_volume(&vol, table, &m.mp, o1, s1);
        march_volume(&full, table, &m.mp, o2, s2);
        double st1 = 0, st2 = 0, alpha = 0;
        int met = 0;
        for (size_t i = 0; i < npx; ++i) {
            st1 += s1[i] & 0x7fffffffu;
            st2 += s2[i] & 0x7fffffffu;
            met += (int)(s1[i] >> 31);
            alpha += o1[i * CLS_CHANNELS + CLS_CH_A];
            /* the same rays meet the cloud */
            assert_int_equal(s1[i] >> 31, s2[i] >> 31);
        }
        print_message("  view %d: %.1f samples a pixel skipping, %.1f marching every step; "
                      "%d of %zu rays meet the cloud, mean alpha %.3f\n",
                      v, st1 / npx, st2 / npx, met, npx, alpha / npx);
        /* Bit for bit: only exactly-zero samples are dropped. */
        for (size_t i = 0; i < npx * CLS_CHANNELS; ++i)
            if (memcmp(&o1[i], &o2[i], 4) != 0)
                fail_msg("view %d pixel %zu channel %zu: %.9g skipping, %.9g marching every step",
                         v, i / CLS_CHANNELS, i % CLS_CHANNELS, o1[i], o2[i]);
        assert_true(met >= 8 && alpha / npx > 0.01);
        assert_true(st1 < 0.7 * st2);
        free(o1);
        free(o2);
        free(s1);
        free(s2);
    }
    /* The direct light from every point towards two suns, one along the blobs'
     * axis (from blob 0's points the ray crosses the gap and blob 1). */
    static const double suns[2][3] = {{-1.0, 0.0, 0.05}, {0.3, -0.8, 0.4}};
    float *d1 = xcalloc((size_t)n, 4), *d2 = xcalloc((size_t)n, 4);
    for (int k = 0; k < 2; ++k) {
        double sd[3] = {suns[k][0], suns[k][1], suns[k][2]};
        normalize3(sd);
        cls_direct_params dp = {(float)sd[0], (float)sd[1], (float)sd[2], 4.0f, (float)(0.5 * h), n};
        direct_volume(&vol, n, pos, &dp, d1);
        direct_volume(&full, n, pos, &dp, d2);
        double shadowed = 0;
        for (int i = 0; i < n; ++i) {
            if (memcmp(&d1[i], &d2[i], 4) != 0)
                fail_msg("sun %d point %d: Cd %.9g skipping, %.9g marching every step", k, i,
                         d1[i], d2[i]);
            shadowed += i < per && d1[i] < 0.5;
        }
        /* along the axis, blob 1 shadows much of blob 0 */
        if (k == 0)
            assert_true(shadowed > 0.2 * per);
    }
    free(d1);
    free(d2);
    cls__volume_release(g_ctx, &vol);
    cls__volume_release(g_ctx, &full);
    cls__buf *bl[] = {&bpos, &bci, &bcd, &blr};
    for (int i = 0; i < 4; ++i)
        cls__buf_release(g_ctx, bl[i]);
    free(ga);
    free(gb);
    free(gc);
    free(pos);
    free(ci);
    free(cd);
    free(lr);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_binning_random_points_match_c),
        cmocka_unit_test(test_binning_grid_beyond_one_block_of_block_sums),
        cmocka_unit_test(test_binning_every_point_in_one_cell),
        cmocka_unit_test(test_scatter_pass_matches_brute_force_thesis),
        cmocka_unit_test(test_scatter_pass_matches_brute_force_orders),
        cmocka_unit_test(test_update_thesis_eq1_direction_and_light),
        cmocka_unit_test(test_update_orders_resultant_and_accumulation),
        cmocka_unit_test(test_direct_light_matches_trapezoid_march),
        cmocka_unit_test(test_march_matches_reference_outside_camera),
        cmocka_unit_test(test_march_matches_reference_camera_inside_box),
        cmocka_unit_test(test_phase_table_hg_normalised_and_smoothed),
        cmocka_unit_test(test_phase_table_default_draine_normalised_and_smoothed),
        cmocka_unit_test(test_hg_formula_cone_average_vs_table),
        cmocka_unit_test(test_phase_table_builtin_mie_normalised_and_smoothed),
        cmocka_unit_test(test_phase_table_isotropic_is_one),
        cmocka_unit_test(test_resample_matches_tent_weights),
        cmocka_unit_test(test_permute4_gathers_in_order),
        cmocka_unit_test(test_sparse_grid_skipping_is_exact),
    };
    return cmocka_run_group_tests_name("kernels", tests, group_setup, group_teardown);
}
