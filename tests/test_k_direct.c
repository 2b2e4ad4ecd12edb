/* kernels/direct.cl: the direct light (cls__direct_host) of points inside and
 * on the faces of a dense grid against ref_direct, the trapezoid march towards
 * the sun in double, for suns along and between the axes. Where len / step is
 * at an integer the float step count may be one off; the reference is then
 * compared with the nearer of the two counts - only there. */
#include "testutil_kernels.h"
#include "device/device.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A sphere with a smooth fall-off and a gentle variation inside. */
static double blob_density(const double p[3], const double centre[3], double r0, double r1)
{
    double d[3] = {p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]};
    double r = sqrt(ref_dot3(d, d));
    double s = r <= r0 ? 1.0 : r >= r1 ? 0.0 : (r1 - r) / (r1 - r0);
    s = s * s * (3.0 - 2.0 * s);
    return s * (0.8 + 0.2 * sin(3.0 * p[0] + 2.0 * p[1] - p[2]));
}

static void test_direct_light_matches_trapezoid_march(void **state)
{
    (void)state;
    const cls_grid g = ref_node_grid(-1.1, -0.9, -1.0, 0.1, 23, 20, 22);
    const double centre[3] = {0.05, 0.0, -0.05};
    float *ga = tu_xcalloc((size_t)g.ncells, 16);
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
    float *pos = tu_xcalloc((size_t)n, 16);
    tu_lcg r = {4242};
    const double hi[3] = {g.ox + (g.nx - 1) * (double)g.cell, g.oy + (g.ny - 1) * (double)g.cell,
                          g.oz + (g.nz - 1) * (double)g.cell};
    for (int i = 0; i < n; ++i) {
        double p[3];
        if (i < 400) { /* inside the sphere */
            double d[3];
            tu_lcg_dir(&r, d);
            double rr = 0.85 * cbrt(tu_lcg_unit(&r));
            for (int a = 0; a < 3; ++a)
                p[a] = centre[a] + rr * d[a];
        } else { /* anywhere in the box, some on node planes */
            p[0] = tu_lcg_range(&r, g.ox, hi[0]);
            p[1] = i % 4 == 0 ? g.oy + 7 * (double)g.cell : tu_lcg_range(&r, g.oy, hi[1]);
            p[2] = i % 5 == 0 ? g.oz + 11 * (double)g.cell : tu_lcg_range(&r, g.oz, hi[2]);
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
    float *cd = tu_xcalloc((size_t)n, 4);
    for (size_t s = 0; s < sizeof suns / sizeof suns[0]; ++s) {
        ref_normalize3(suns[s]);
        cls_direct_params dp = {(float)suns[s][0], (float)suns[s][1], (float)suns[s][2], 5.0f,
                                0.05f, n};
        memset(cd, 0xff, (size_t)n * 4);
        tu_assert_ok(cls__direct_host(tu_context(), n, pos, &dp, &g, ga, cd));
        char label[128];
        snprintf(label, sizeof label, "direct light, sun (%g, %g, %g)", dp.sx, dp.sy, dp.sz);
        tu_chk c;
        tu_chk_init(&c, label);
        /* the kernel marches towards the sun: -dir; -0.0 for zero components */
        const double to_sun[3] = {-(double)dp.sx, -(double)dp.sy, -(double)dp.sz};
        double min_cd = 1;
        for (int i = 0; i < n; ++i) {
            double ratio;
            double want = ref_direct(&g, ga, pos + 4 * i, to_sun, dp.sigma_e, dp.step, 0, &ratio);
            min_cd = fmin(min_cd, want);
            if (tu_near_integer(ratio, 1e-4) && ratio > 0.5) {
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
            tu_chk_near(&c, "Cd", (size_t)i, cd[i], want, 1e-6, 1e-4);
        }
        assert_true(min_cd < 0.05); /* the field is thick enough to matter */
        tu_chk_finish(&c);
    }
    free(cd);
    free(pos);
    free(ga);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_direct_light_matches_trapezoid_march),
    };
    return cmocka_run_group_tests_name("kernels: direct light", tests, tu_kernel_setup,
                                       tu_kernel_teardown);
}
