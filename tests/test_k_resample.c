/* kernels/resample.cl: the points resampled onto the render grid's nodes
 * (cls__resample, expanded from its sparse bricks) against ref_resample_node,
 * a brute force over all points for every node: every node gathers the
 * points within one spacing with a trilinear tent weight, every field
 * premultiplied by the density. */
#include "testutil_kernels.h"
#include "device/device.h"

#include <stdlib.h>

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
    tu_cloud pts;
    tu_cloud_alloc(&pts, n);
    const float *pos = pts.pos;
    float *ci = pts.ci, *cd = pts.cd, *lr = pts.lr;
    tu_lcg r = {31337};
    int k = 0;
    for (int z = 0; z < NZ; ++z)
        for (int y = 0; y < NY; ++y)
            for (int x = 0; x < NX; ++x, ++k) {
                const int ijk[3] = {x, y, z};
                double p[3];
                for (int a = 0; a < 3; ++a)
                    p[a] = (ijk[a] - 6) * h + tu_lcg_range(&r, -0.3, 0.3) * h;
                tu_cloud_place(&pts, k, p, tu_lcg_range(&r, 0.2, 1.0));
                cd[k] = (float)tu_lcg_range(&r, 0.1, 1.0);
                for (int a = 0; a < 3; ++a) /* a few points with Ci < Cd: Co is clamped at 0 */
                    ci[4 * k + a] = cd[k] + (float)tu_lcg_range(&r, k % 17 == 0 ? -0.5 : 0.0, 1.0);
                double l[3];
                tu_lcg_dir(&r, l);
                l[0] += 1.2; /* a coherent direction field: the means do not cancel */
                ref_normalize3(l);
                for (int a = 0; a < 3; ++a)
                    lr[4 * k + a] = (float)l[a];
                lr[4 * k + 3] = (float)tu_lcg_unit(&r);
            }
    cls__volume vol;
    float *ga, *gb, *gc;
    tu_resample(&pts, h, &vol, &ga, &gb, &gc);
    const cls_grid g = vol.nodes;
    size_t nn = (size_t)tu_dense_cells(&g);
    cls__volume_release(tu_context(), &vol);

    tu_chk c;
    tu_chk_init(&c, "resample");
    static const char *const an[4] = {"A.D", "A.D*Cd", "A.D*R", "A.w"};
    static const char *const bn[4] = {"B.D*Co.r", "B.D*Co.g", "B.D*Co.b", "B.w"};
    static const char *const cn[4] = {"C.D*L.x", "C.D*L.y", "C.D*L.z", "C.w"};
    size_t empty = 0;
    for (int iz = 0; iz < g.nz; ++iz)
        for (int iy = 0; iy < g.ny; ++iy)
            for (int ix = 0; ix < g.nx; ++ix) {
                size_t id = (size_t)((iz * g.ny + iy) * g.nx + ix);
                double wa[4], wb[4], wc[4], dws;
                double ws = ref_resample_node(&g, ix, iy, iz, n, pos, ci, cd, lr, wa, wb, wc, &dws);
                empty += ws == 0;
                /* Sums of at most ~27 float terms: 1e-5 relative is ~10x their
                 * rounding. On top, the weight errors dws times the largest
                 * value a term carries (below 2). */
                double tol = 1e-6 + 2.0 * dws;
                for (int a = 0; a < 4; ++a) {
                    tu_chk_near(&c, an[a], id, ga[4 * id + a], wa[a], tol, 1e-5);
                    tu_chk_near(&c, bn[a], id, gb[4 * id + a], wb[a], tol, 1e-5);
                    tu_chk_near(&c, cn[a], id, gc[4 * id + a], wc[a], tol, 1e-5);
                }
            }
    print_message("  resample: %d points onto %zu nodes (%zu without points)\n", n, nn, empty);
    assert_true(empty > 0 && empty < nn);
    tu_chk_finish(&c);
    free(ga);
    free(gb);
    free(gc);
    tu_cloud_free(&pts);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_resample_matches_tent_weights),
    };
    return cmocka_run_group_tests_name("kernels: resampling", tests, tu_kernel_setup,
                                       tu_kernel_teardown);
}
