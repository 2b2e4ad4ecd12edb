/* The sparse render grid and empty-space skipping (kernels/ray.cl
 * march_skip, used by kernels/march.cl and kernels/direct.cl): two blobs of
 * points far apart, resampled, store only the bricks near them; the march and
 * the direct light that skip the empty regions between them give bit for bit
 * what marching every step gives. */
#include "testutil_kernels.h"
#include "device/device.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* March a volume (cls__enqueue_march) into out; steps gets the per-pixel counts. */
static void march_volume(const cls__volume *vol, const float *table, const cls_march_params *mp,
                         float *out, uint32_t *steps)
{
    cls_context *ctx = tu_context();
    size_t npx = (size_t)mp->width * mp->height;
    cls__buf tab = {0}, fb = {0}, st = {0};
    tu_assert_ok(cls__buf_create(ctx, &tab, CLS_PHASE_TABLE_BYTES, table, "phase table"));
    tu_assert_ok(cls__buf_create(ctx, &fb, npx * CLS_CHANNELS * 4, NULL, "framebuffer"));
    tu_assert_ok(cls__buf_create(ctx, &st, npx * 4, NULL, "steps"));
    tu_assert_ok(cls__enqueue_march(ctx, vol, &tab, mp, &fb, &st));
    tu_assert_ok(cls__buf_read(ctx, &fb, out, npx * CLS_CHANNELS * 4));
    tu_assert_ok(cls__buf_read(ctx, &st, steps, npx * 4));
    cls__buf_release(ctx, &tab);
    cls__buf_release(ctx, &fb);
    cls__buf_release(ctx, &st);
}

/* Direct light through a volume (kernels/direct.cl) for n points. */
static void direct_volume(const cls__volume *vol, int n, const float *pos4,
                          const cls_direct_params *dp, float *cd)
{
    cls_context *ctx = tu_context();
    cls__buf pos = {0}, out = {0};
    tu_assert_ok(cls__buf_create(ctx, &pos, (size_t)n * 16, pos4, "positions"));
    tu_assert_ok(cls__buf_create(ctx, &out, (size_t)n * 4, NULL, "direct light"));
    tu_assert_ok(cls__set_args(ctx, CLS_K_DIRECT_LIGHT, sizeof(cl_mem), &pos.mem, sizeof *dp, dp,
                               sizeof(cls_grid), &vol->nodes, sizeof(cl_mem), &vol->bricks.mem,
                               sizeof(cl_mem), &vol->a.mem, sizeof vol->fp, &vol->fp,
                               sizeof(cl_mem), &out.mem, (size_t)0));
    tu_assert_ok(cls__run1d(ctx, CLS_K_DIRECT_LIGHT, (size_t)n, 0));
    tu_assert_ok(cls__buf_read(ctx, &out, cd, (size_t)n * 4));
    cls__buf_release(ctx, &pos);
    cls__buf_release(ctx, &out);
}

/* Two blobs of points 80 spacings apart, resampled: the sparse grid stores only
 * the bricks near them, and the march and the direct light that skip empty
 * regions give bit for bit what marching every step gives (the same volume
 * with every brick stored, where nothing can be skipped: the dense march). */
static void test_sparse_grid_skipping_is_exact(void **state)
{
    (void)state;
    cls_context *ctx = tu_context();
    const double h = 0.1;
    const int per = 700, n = 2 * per;
    tu_cloud pts;
    tu_cloud_alloc(&pts, n);
    const float *pos = pts.pos;
    float *ci = pts.ci, *cd = pts.cd, *lr = pts.lr;
    tu_lcg r = {4242};
    for (int i = 0; i < n; ++i) {
        /* blob 0 round (0, 0, 0), blob 1 round (8, 0.3, -0.2): radius 0.55 */
        const double c[3] = {i < per ? 0.0 : 8.0, i < per ? 0.0 : 0.3, i < per ? 0.0 : -0.2};
        double v[3];
        do {
            for (int a = 0; a < 3; ++a)
                v[a] = tu_lcg_range(&r, -0.55, 0.55);
        } while (v[0] * v[0] + v[1] * v[1] + v[2] * v[2] > 0.55 * 0.55);
        const double p[3] = {c[0] + v[0], c[1] + v[1], c[2] + v[2]};
        tu_cloud_place(&pts, i, p, tu_lcg_range(&r, 0.3, 1.0));
        cd[i] = (float)tu_lcg_range(&r, 0.1, 1.0);
        double l[3];
        tu_lcg_dir(&r, l);
        for (int a = 0; a < 3; ++a) {
            ci[4 * i + a] = cd[i] + (float)tu_lcg_range(&r, 0.0, 0.5);
            lr[4 * i + a] = (float)l[a];
        }
        lr[4 * i + 3] = (float)tu_lcg_unit(&r);
    }
    cls__volume vol, full;
    float *ga, *gb, *gc;
    tu_resample(&pts, h, &vol, &ga, &gb, &gc);
    const cls_grid g = vol.nodes;
    tu_assert_ok(cls__volume_from_dense(ctx, &g, ga, gb, gc, 1, &full));
    free(ga);
    free(gb);
    free(gc);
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
    const float *table = tu_phase_table(TU_TAB_DEFAULT);
    for (int v = 0; v < 3; ++v) {
        ref_march_case m;
        memset(&m, 0, sizeof m);
        m.g = g;
        ref_march_camera(&m.mp, eyes[v], targets[v], v == 1 ? 60.0 : 30.0, 24, 16);
        tu_march_params(&m.mp, m.g.cell, v & 1);
        m.mp.sigma_e = 4.0f;
        m.mp.step = (float)(0.5 * h);
        size_t npx = (size_t)m.mp.width * m.mp.height;
        float *o1 = tu_xcalloc(npx, CLS_CHANNELS * 4), *o2 = tu_xcalloc(npx, CLS_CHANNELS * 4);
        uint32_t *s1 = tu_xcalloc(npx, 4), *s2 = tu_xcalloc(npx, 4);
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
    float *d1 = tu_xcalloc((size_t)n, 4), *d2 = tu_xcalloc((size_t)n, 4);
    for (int k = 0; k < 2; ++k) {
        double sd[3] = {suns[k][0], suns[k][1], suns[k][2]};
        ref_normalize3(sd);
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
    cls__volume_release(ctx, &vol);
    cls__volume_release(ctx, &full);
    tu_cloud_free(&pts);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sparse_grid_skipping_is_exact),
    };
    return cmocka_run_group_tests_name("kernels: sparse grid", tests, tu_kernel_setup,
                                       tu_kernel_teardown);
}
