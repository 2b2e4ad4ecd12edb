/* kernels/scatter.cl: one scattering pass (cls__scatter_pass_host, the cells
 * of the binning grid) against the O(n^2) brute force over every ordered pair
 * (ref_scatter_point), in both modes and Lsum forms, with the table and the HG
 * formula, and for cells of the cutoff, half and a third of it.
 *
 * The reference recomputes the kernel's maths in double from the same float
 * inputs and the same float phase table, so the only differences are float
 * rounding in the kernel; tolerances are absolute plus relative and say why
 * they have the size they have. A pair exactly at the cutoff or at eps may go
 * either way in float: the reference finds those and accepts either outcome
 * there - only there. `orders` runs scatter_orders (explicit SIMD), `thesis`
 * scatter_pass; a last test checks scatter_orders' lane counts against each
 * other and a rerun, bit for bit. */
#include "testutil_kernels.h"
#include "device/device.h"
#include "physics/phase.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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
    sc->pos = tu_xcalloc((size_t)n, 16);
    sc->lr = tu_xcalloc((size_t)n, 16);
    sc->c = tu_xcalloc((size_t)n, 16);
    tu_lcg r = {0x5eed2024};
    int k = 0;
    for (int z = 0; z < NZ; ++z)
        for (int y = 0; y < NY; ++y)
            for (int x = 0; x < NX; ++x, ++k) {
                const int ijk[3] = {x, y, z}, dims[3] = {NX, NY, NZ};
                for (int a = 0; a < 3; ++a)
                    sc->pos[4 * k + a] = (float)((ijk[a] - 0.5 * (dims[a] - 1)) * h +
                                                 tu_lcg_range(&r, -0.3, 0.3) * h);
            }
    for (int a = 0; a < 3; ++a) {
        sc->pos[4 * k + a] = sc->pos[4 * 100 + a];
        sc->pos[4 * (k + 1) + a] = sc->pos[4 * 1500 + a];
    }
    for (int i = 0; i < n; ++i) {
        sc->pos[4 * i + 3] = (float)tu_lcg_range(&r, 0.3, 1.0);
        double l[3];
        tu_lcg_dir(&r, l);
        for (int a = 0; a < 3; ++a)
            sc->lr[4 * i + a] = (float)l[a];
        sc->lr[4 * i + 3] = (float)tu_lcg_unit(&r);
        for (int a = 0; a < 3; ++a)
            sc->c[4 * i + a] = (float)tu_lcg_range(&r, 0.0, 2.0);
        sc->c[4 * i + 3] = 0.0f;
    }
    sc->lr[4 * 7 + 3] = 1.0f; /* pure Mie */
    sc->lr[4 * 8 + 3] = 0.0f; /* pure isotropic */
    /* The cutoff is 4 spacings (~270 neighbours); sigma_e makes Ad < eps cut
     * dense pairs before the cutoff, so both rules matter. */
    sc->rc = 4.0 * h;
    tu_orders_params(&sc->pp, h, 12.0, 0.05, sc->rc, n);
}

static void free_scatter_case(scatter_case *sc)
{
    free(sc->pos);
    free(sc->lr);
    free(sc->c);
}

/* The reference of every destination: Co (3n), Lsum (4n), pair counts and the
 * bounds of the float error (n). */
typedef struct scatter_ref {
    double *co, *ls;
    ref_scatter_bounds *b;
    size_t borderline;
} scatter_ref;

static void ref_scatter(const scatter_case *sc, const cls_pass_params *pp, const float *table,
                        scatter_ref *r)
{
    const int n = sc->n;
    const ref_pass in = {n, sc->pos, sc->lr, sc->c, table, pp};
    r->co = tu_xcalloc((size_t)n * 3, sizeof(double));
    r->ls = tu_xcalloc((size_t)n * 4, sizeof(double));
    r->b = tu_xcalloc((size_t)n, sizeof *r->b);
    r->borderline = 0;
    for (int i = 0; i < n; ++i) {
        ref_scatter_point(&in, i, r->co + 3 * i, r->ls + 4 * i, &r->b[i]);
        r->borderline += r->b[i].borderline;
    }
}

static void free_scatter_ref(scatter_ref *r)
{
    free(r->co);
    free(r->ls);
    free(r->b);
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
    tu_chk c;
    tu_chk_init(&c, label);
    static const char *const cn[3] = {"Co.r", "Co.g", "Co.b"};
    static const char *const ln[4] = {"Lsum.x", "Lsum.y", "Lsum.z", "Lsum.w"};
    const int orders = pp->mode == CLS_MODE_ORDERS;
    uint64_t total = 0;
    for (int i = 0; i < sc->n; ++i) {
        const ref_scatter_bounds *b = &r->b[i];
        for (int ch = 0; ch < 3; ++ch)
            tu_chk_near(&c, cn[ch], (size_t)i, co4[4 * i + ch], r->co[3 * i + ch],
                        1e-6 * b->co_mag[ch] + b->slack_co[ch] + b->cond_co[ch] + 1e-30, 1e-4);
        for (int ch = 0; ch < 3; ++ch)
            tu_chk_near(&c, ln[ch], (size_t)i, ls4[4 * i + ch], r->ls[4 * i + ch],
                        1e-5 * b->ls_mag + b->slack_ls[ch] + b->cond_ls[ch] + 1e-30, 1e-4);
        if (orders)
            tu_chk_near(&c, ln[3], (size_t)i, ls4[4 * i + 3], r->ls[4 * i + 3],
                        b->slack_ls[3] + b->cond_ls[3] + 1e-30, 1e-4);
        else if (ls4[4 * i + 3] != 0.0f)
            tu_chk_fail(&c,
                        "Lsum.w[%d]: got %.9g, expected exactly 0 (thesis mode has no weight sum)",
                        i, ls4[4 * i + 3]);
        c.checked++;
        if (pairs[i] < b->pairs_lo || pairs[i] > b->pairs_hi)
            tu_chk_fail(&c, "pairs[%d]: got %u, expected %u (%u with the borderline pairs)", i,
                        pairs[i], b->pairs_lo, b->pairs_hi);
        total += pairs[i];
    }
    print_message("  %s: %.1f pairs a point, %zu borderline pair(s)\n", label,
                  (double)total / sc->n, r->borderline);
    tu_chk_finish(&c);
}

static void run_scatter_mode(int mode)
{
    scatter_case sc;
    make_scatter_case(&sc);
    const int n = sc.n;
    float *co4 = tu_xcalloc((size_t)n, 16), *ls4 = tu_xcalloc((size_t)n, 16);
    uint32_t *pairs = tu_xcalloc((size_t)n, 4);
    static const struct {
        int table, eval;
        const char *name;
    } tabs[3] = {{TU_TAB_HG07, CLS_PHASE_EVAL_TABLE, "hg 0.7"},
                 {TU_TAB_DEFAULT, CLS_PHASE_EVAL_TABLE, "hg+draine 20 um"},
                 {TU_TAB_HG07, CLS_PHASE_EVAL_HG, "hg 0.7 formula"}};
    /* Cells of the cutoff (27 cells), of half and of a third of it: reach 3
     * also exercises the skip of cells whose nearest point is beyond r_c. */
    static const int reaches[3] = {1, 2, 3};
    for (int t = 0; t < 3; ++t) {
        const float *table = tu_phase_table(tabs[t].table);
        for (int form = 0; form < 2; ++form) {
            cls_pass_params pp = sc.pp;
            pp.mode = mode;
            pp.phase_eval = tabs[t].eval;
            pp.hg_g = tabs[t].eval == CLS_PHASE_EVAL_HG ? 0.7f : 0.0f;
            /* the self-cell term's direction needs the phase's first moment */
            float g1[3];
            cls__phase_first_moment(table, pp.phase_eval, 0.7f, g1);
            pp.g1_r = g1[0];
            pp.g1_g = g1[1];
            pp.g1_b = g1[2];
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
                tu_assert_ok(cls__scatter_pass_host(tu_context(), n, sc.pos, sc.lr, sc.c, &pp, cell,
                                                    table, co4, ls4, pairs, &secs));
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

/* scatter_orders is written for SCATTER_LANES destinations a work-item (8 on
 * an AVX CPU, 1 on a GPU, where it must run unchanged): each lane does the
 * same arithmetic in the same order, so every lane count gives bit-identical
 * sums, and a second run the same again (determinism). The default build
 * is checked against the reference above; this builds the program for 1
 * and 4 lanes and compares them bit for bit with it, table and HG formula. */
static void test_scatter_orders_lanes_and_reruns_identical(void **state)
{
    (void)state;
    scatter_case sc;
    make_scatter_case(&sc);
    const int n = sc.n;
    const float *table = tu_phase_table(TU_TAB_DEFAULT);
    static const char *const opts[3] = {NULL, "-DSCATTER_LANES=1", "-DSCATTER_LANES=4"};
    float *co[3][2], *ls[3][2];
    uint32_t *pr[3][2];
    for (int v = 0; v < 3; ++v) {
        cls_context *ctx = tu_context();
        if (opts[v]) {
            cls_context_options o = {0};
            o.build_options = opts[v];
            tu_assert_ok(cls_context_create(&o, &ctx));
        }
        for (int e = 0; e < 2; ++e) {
            cls_pass_params pp = sc.pp;
            pp.mode = CLS_MODE_ORDERS;
            pp.phase_eval = e ? CLS_PHASE_EVAL_HG : CLS_PHASE_EVAL_TABLE;
            pp.hg_g = e ? 0.7f : 0.0f;
            pp.reach = 2;
            co[v][e] = tu_xcalloc((size_t)n, 16);
            ls[v][e] = tu_xcalloc((size_t)n, 16);
            pr[v][e] = tu_xcalloc((size_t)n, 4);
            double secs;
            tu_assert_ok(cls__scatter_pass_host(ctx, n, sc.pos, sc.lr, sc.c, &pp, sc.rc / 2, table,
                                                co[v][e], ls[v][e], pr[v][e], &secs));
            if (v == 0) { /* a rerun on the same context */
                float *co2 = tu_xcalloc((size_t)n, 16), *ls2 = tu_xcalloc((size_t)n, 16);
                uint32_t *pr2 = tu_xcalloc((size_t)n, 4);
                tu_assert_ok(cls__scatter_pass_host(ctx, n, sc.pos, sc.lr, sc.c, &pp, sc.rc / 2,
                                                    table, co2, ls2, pr2, &secs));
                assert_memory_equal(co2, co[0][e], (size_t)n * 16);
                assert_memory_equal(ls2, ls[0][e], (size_t)n * 16);
                assert_memory_equal(pr2, pr[0][e], (size_t)n * 4);
                free(co2);
                free(ls2);
                free(pr2);
            } else {
                if (memcmp(co[v][e], co[0][e], (size_t)n * 16) != 0 ||
                    memcmp(ls[v][e], ls[0][e], (size_t)n * 16) != 0 ||
                    memcmp(pr[v][e], pr[0][e], (size_t)n * 4) != 0) {
                    for (int i = 0; i < 4 * n; ++i)
                        if (co[v][e][i] != co[0][e][i] || ls[v][e][i] != ls[0][e][i]) {
                            fail_msg("%s, %s: point %d component %d: Co %.9g vs %.9g, Lsum %.9g "
                                     "vs %.9g (default lanes)", opts[v], e ? "HG" : "table",
                                     i / 4, i % 4, co[v][e][i], co[0][e][i], ls[v][e][i],
                                     ls[0][e][i]);
                        }
                    fail_msg("%s, %s: pair counts differ from the default lanes", opts[v],
                             e ? "HG" : "table");
                }
            }
        }
        if (opts[v])
            cls_context_destroy(ctx);
    }
    for (int v = 0; v < 3; ++v)
        for (int e = 0; e < 2; ++e) {
            free(co[v][e]);
            free(ls[v][e]);
            free(pr[v][e]);
        }
    free_scatter_case(&sc);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_scatter_pass_matches_brute_force_thesis),
        cmocka_unit_test(test_scatter_pass_matches_brute_force_orders),
        cmocka_unit_test(test_scatter_orders_lanes_and_reruns_identical),
    };
    return cmocka_run_group_tests_name("kernels: scattering pass", tests, tu_kernel_setup,
                                       tu_kernel_teardown);
}
