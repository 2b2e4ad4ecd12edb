/* kernels/binning.cl against plain C: the cell ids, the counting sort, the
 * two-level scan and the per-cell sort of cls__bin_host (ref_bin_cell, a C
 * histogram and prefix sum), and permute4, the gather into cell order.
 * A point within 1e-5 of a cell face may land on either side in float; the
 * reference finds those and accepts either cell there - only there. */
#include "testutil_kernels.h"
#include "core/core.h"
#include "device/device.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Checks a binning result against the C computation. pos4: n float4 points. */
static void check_binning(const char *label, int n, const float *pos4, const cls_grid *g,
                          const uint32_t *cell, const uint32_t *start, const uint32_t *count,
                          const uint32_t *order)
{
    tu_chk c;
    tu_chk_init(&c, label);
    const size_t nc = (size_t)tu_dense_cells(g);
    uint32_t *hist = tu_xcalloc(nc, 4);
    /* A point within 1e-5 (world units) of a cell face may land on either side:
     * the kernel computes (p - origin) * inv_cell in float. */
    const double face_tol = 1e-5 * (double)g->inv_cell;
    size_t borderline = 0;
    for (int i = 0; i < n; ++i) {
        c.checked++;
        uint32_t id = cell[i];
        if (id >= nc) {
            tu_chk_fail(&c, "cell[%d]: got %u, expected an id below ncells = %zu", i, id, nc);
            continue;
        }
        int got[3] = {(int)(id % (uint32_t)g->nx), (int)((id / (uint32_t)g->nx) % (uint32_t)g->ny),
                      (int)(id / ((uint32_t)g->nx * (uint32_t)g->ny))};
        int want[3], lo[3], hi[3], ok = 1;
        int border = ref_bin_cell(g, pos4 + 4 * i, face_tol, want, lo, hi);
        for (int a = 0; a < 3; ++a)
            ok &= got[a] >= lo[a] && got[a] <= hi[a];
        borderline += border;
        if (!ok)
            tu_chk_fail(&c,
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
            tu_chk_fail(&c, "count[%zu]: got %u, expected %u (C histogram)", k, count[k], hist[k]);
        if (start[k] != acc)
            tu_chk_fail(&c, "start[%zu]: got %u, expected %llu (exclusive prefix sum of counts)", k,
                        start[k], (unsigned long long)acc);
        acc += hist[k];
    }
    /* order is a permutation ... */
    unsigned char *seen = tu_xcalloc((size_t)n, 1);
    for (int k = 0; k < n; ++k) {
        c.checked++;
        if (order[k] >= (uint32_t)n)
            tu_chk_fail(&c, "order[%d]: got %u, expected a point index below n = %d", k,
                        order[k], n);
        else if (seen[order[k]]++)
            tu_chk_fail(&c, "order[%d]: point %u appears a second time", k, order[k]);
    }
    for (int i = 0; i < n; ++i)
        if (!seen[i])
            tu_chk_fail(&c, "order: point %d never appears (expected exactly once)", i);
    /* ... whose ranges hold their cell's points in ascending index order. */
    for (size_t k = 0; k < nc && acc == (uint64_t)n; ++k) {
        for (uint32_t j = start[k]; j < start[k] + count[k] && j < (uint32_t)n; ++j) {
            c.checked++;
            uint32_t p = order[j];
            if (p < (uint32_t)n && cell[p] != k)
                tu_chk_fail(&c,
                            "order[%u] = point %u lies in cell %u, expected cell %zu (its range)",
                            j, p, cell[p], k);
            if (j > start[k] && !(order[j] > order[j - 1]))
                tu_chk_fail(&c,
                            "order[%u] = %u after order[%u] = %u in cell %zu: expected strictly "
                            "ascending indices within a cell",
                            j, order[j], j - 1, order[j - 1], k);
        }
    }
    if (borderline)
        print_message("  %s: %zu point(s) within 1e-5 of a cell face\n", label, borderline);
    free(seen);
    free(hist);
    tu_chk_finish(&c);
}

typedef struct bin_result {
    uint32_t *cell, *start, *count, *order;
    double seconds;
} bin_result;

static void run_binning(int n, const float *pos4, const cls_grid *g, bin_result *r)
{
    r->cell = tu_xcalloc((size_t)n, 4);
    r->order = tu_xcalloc((size_t)n, 4);
    r->start = tu_xcalloc((size_t)tu_dense_cells(g), 4);
    r->count = tu_xcalloc((size_t)tu_dense_cells(g), 4);
    double t0 = cls__now();
    tu_assert_ok(cls__bin_host(tu_context(), n, pos4, g, r->cell, r->start, r->count, r->order));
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
    /* a few hundred: 12 x 7 x 5 */
    assert_true(tu_dense_cells(&g) >= 200 && tu_dense_cells(&g) <= 1000);
    const int n = 5000;
    float *pos = tu_xcalloc((size_t)n, 16);
    tu_lcg r = {12345};
    for (int i = 0; i < n; ++i) {
        /* 2% of the points lie up to half a cell outside the box: clamped. */
        double m = i % 50 == 0 ? 0.1 : 0.0;
        for (int a = 0; a < 3; ++a)
            pos[4 * i + a] = (float)tu_lcg_range(&r, lo[a] - m, hi[a] + m);
        pos[4 * i + 3] = (float)tu_lcg_unit(&r);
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
    assert_int_equal(tu_dense_cells(&g), 67 * 67 * 67);
    const int n = 200000;
    float *pos = tu_xcalloc((size_t)n, 16);
    tu_lcg r = {777};
    for (int i = 0; i < n; ++i) {
        if (i % 2 == 0) { /* uniform */
            for (int a = 0; a < 3; ++a)
                pos[4 * i + a] = (float)tu_lcg_range(&r, lo[a], hi[a]);
        } else { /* clustered: counts of tens in some cells, runs of empty ones elsewhere */
            double c[3] = {1.0 + (i % 3) * 2.0, 3.3, 5.0 - (i % 5) * 0.7};
            for (int a = 0; a < 3; ++a)
                pos[4 * i + a] = (float)(c[a] + 0.35 * (tu_lcg_unit(&r) + tu_lcg_unit(&r) - 1.0));
        }
        pos[4 * i + 3] = 1.0f;
    }
    bin_result br;
    run_binning(n, pos, &g, &br);
    check_binning("binning 200000 points, 300763 cells", n, pos, &g, br.cell, br.start, br.count,
                  br.order);
    print_message("  binning %d points into %d cells: %.3f s\n", n, tu_dense_cells(&g), br.seconds);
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
        float *pos = tu_xcalloc((size_t)n, 16);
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

/* kernels/binning.cl permute4: dst[k] = src[order[k]], bit for bit. */
static void test_permute4_gathers_in_order(void **state)
{
    (void)state;
    cls_context *ctx = tu_context();
    const int n = 10007; /* not a multiple of the work-group size */
    float *src = tu_xcalloc((size_t)n, 16), *dst = tu_xcalloc((size_t)n, 16);
    uint32_t *order = tu_xcalloc((size_t)n, 4);
    tu_lcg r = {2718};
    for (int i = 0; i < n; ++i) {
        order[i] = (uint32_t)i;
        for (int a = 0; a < 4; ++a)
            src[4 * i + a] = (float)tu_lcg_range(&r, -1e3, 1e3);
    }
    for (int i = n - 1; i > 0; --i) { /* Fisher-Yates */
        int j = (int)(tu_lcg_next(&r) % (uint32_t)(i + 1));
        uint32_t t = order[i];
        order[i] = order[j];
        order[j] = t;
    }
    cls__buf bs = {0}, bo = {0}, bd = {0};
    tu_assert_ok(cls__buf_create(ctx, &bs, (size_t)n * 16, src, "test src"));
    tu_assert_ok(cls__buf_create(ctx, &bo, (size_t)n * 4, order, "test order"));
    tu_assert_ok(cls__buf_create(ctx, &bd, (size_t)n * 16, NULL, "test dst"));
    tu_assert_ok(cls__set_args(ctx, CLS_K_PERMUTE4, sizeof(cl_mem), &bs.mem, sizeof(cl_mem),
                               &bo.mem, sizeof(int), &n, sizeof(cl_mem), &bd.mem, (size_t)0));
    tu_assert_ok(cls__run1d(ctx, CLS_K_PERMUTE4, (size_t)n, 0));
    tu_assert_ok(cls__buf_read(ctx, &bd, dst, (size_t)n * 16));
    cls__buf_release(ctx, &bs);
    cls__buf_release(ctx, &bo);
    cls__buf_release(ctx, &bd);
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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_binning_random_points_match_c),
        cmocka_unit_test(test_binning_grid_beyond_one_block_of_block_sums),
        cmocka_unit_test(test_binning_every_point_in_one_cell),
        cmocka_unit_test(test_permute4_gathers_in_order),
    };
    return cmocka_run_group_tests_name("kernels: binning", tests, tu_kernel_setup,
                                       tu_kernel_teardown);
}
