/* kernels/update.cl: the pass update (cls__update_host) against
 * ref_update_point - Eq 1 (thesis) or the mean resultant length (orders) for
 * R, the new direction, Ci += Co saturating at CLS_LIGHT_MAX, the accumulated
 * Lsum - and its edge cases by name: no light, light from all sides, sums
 * whose squares overflow float, tiny sums. */
#include "testutil_kernels.h"
#include "device/device.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct update_case {
    int n;
    float *ci, *co, *ls, *lr, *lacc;
} update_case;

enum { UPD_ZERO, UPD_ZERO_XYZ, UPD_HUGE, UPD_HUGER, UPD_HUGE_W, UPD_TINY, UPD_SPECIALS };

static void make_update_case(update_case *u, uint64_t seed)
{
    int n = 2000;
    u->n = n;
    u->ci = tu_xcalloc((size_t)n, 16);
    u->co = tu_xcalloc((size_t)n, 16);
    u->ls = tu_xcalloc((size_t)n, 16);
    u->lr = tu_xcalloc((size_t)n, 16);
    u->lacc = tu_xcalloc((size_t)n, 16);
    tu_lcg r = {seed};
    for (int i = 0; i < n; ++i) {
        double l[3];
        tu_lcg_dir(&r, l);
        /* |Lsum| over several decades, so exp(-|Lsum|) is tested from ~1 to ~0 */
        double scale = pow(10.0, tu_lcg_range(&r, -3.0, 1.5));
        for (int a = 0; a < 4; ++a) {
            u->ci[4 * i + a] = a < 3 ? (float)tu_lcg_range(&r, 0.0, 5.0) : 0.0f;
            u->co[4 * i + a] = a < 3 ? (float)tu_lcg_range(&r, 0.0, 2.0) : 0.0f;
            u->ls[4 * i + a] = a < 3 ? (float)(scale * tu_lcg_range(&r, -1.0, 1.0))
                                     : (float)(scale * tu_lcg_range(&r, 0.5, 3.0));
            u->lr[4 * i + a] = a < 3 ? (float)l[a] : (float)tu_lcg_unit(&r);
            u->lacc[4 * i + a] = (float)tu_lcg_range(&r, -2.0, 2.0);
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
    tu_assert_ok(cls__update_host(tu_context(), n, out.ci, out.co, out.ls, out.lr, out.lacc, mode));
    char label[96];
    snprintf(label, sizeof label, "pass update, %s", mode == CLS_MODE_ORDERS ? "orders" : "thesis");
    tu_chk c;
    tu_chk_init(&c, label);
    static const char *const ln[3] = {"L.x", "L.y", "L.z"};
    static const char *const cn[3] = {"Ci.r", "Ci.g", "Ci.b"};
    static const char *const an[4] = {"lacc.x", "lacc.y", "lacc.z", "lacc.w"};
    for (int i = 0; i < n; ++i) {
        const float *s = in.ls + 4 * i;
        double ci[3], lr[4], lacc[4];
        ref_update_point(mode, in.ci + 4 * i, in.co + 4 * i, s, in.lr + 4 * i, in.lacc + 4 * i, ci,
                         lr, lacc);
        /* float length/exp/divide: a few ulps; 1e-6 absolute on unit-scale values */
        tu_chk_near(&c, "R", (size_t)i, out.lr[4 * i + 3], lr[3], 1e-6, 1e-5);
        for (int a = 0; a < 3; ++a) {
            tu_chk_near(&c, ln[a], (size_t)i, out.lr[4 * i + a], lr[a], 1e-6, 1e-5);
            /* one float addition, correctly rounded, saturating at CLS_LIGHT_MAX */
            tu_chk_near(&c, cn[a], (size_t)i, out.ci[4 * i + a], ci[a], 0.0, 1.2e-7);
        }
        c.checked++;
        if (out.ci[4 * i + 3] != 0.0f)
            tu_chk_fail(&c, "Ci.w[%d]: got %.9g, expected 0", i, out.ci[4 * i + 3]);
        for (int a = 0; a < 4; ++a)
            tu_chk_near(&c, an[a], (size_t)i, out.lacc[4 * i + a], lacc[a], 0.0, 1.2e-7);
        for (int a = 0; a < 4; ++a) {
            c.checked++;
            if (!isfinite(out.lr[4 * i + a]))
                tu_chk_fail(&c, "lr[%d].%c: got %g, expected a finite value (Lsum = %g %g %g %g)",
                            i, "xyzw"[a], out.lr[4 * i + a], s[0], s[1], s[2], s[3]);
        }
    }
    /* The edge cases once more, by name. */
    for (int a = 0; a < 3; ++a) {
        c.checked += 2;
        if (out.lr[4 * UPD_ZERO + a] != in.lr[4 * UPD_ZERO + a])
            tu_chk_fail(&c, "|Lsum| = 0: L.%c got %.9g, expected it unchanged (%.9g)", "xyz"[a],
                        out.lr[4 * UPD_ZERO + a], in.lr[4 * UPD_ZERO + a]);
        if (out.lr[4 * UPD_ZERO_XYZ + a] != in.lr[4 * UPD_ZERO_XYZ + a])
            tu_chk_fail(&c, "Lsum.xyz = 0: L.%c got %.9g, expected it unchanged (%.9g)", "xyz"[a],
                        out.lr[4 * UPD_ZERO_XYZ + a], in.lr[4 * UPD_ZERO_XYZ + a]);
    }
    for (int k = UPD_HUGE; k <= UPD_HUGER; ++k) {
        double l2 = 0;
        for (int a = 0; a < 3; ++a)
            l2 += (double)out.lr[4 * k + a] * out.lr[4 * k + a];
        c.checked++;
        if (!(fabs(sqrt(l2) - 1.0) < 1e-5))
            tu_chk_fail(&c, "huge Lsum (%g, %g, %g): |L'| got %.9g, expected 1", in.ls[4 * k],
                        in.ls[4 * k + 1], in.ls[4 * k + 2], sqrt(l2));
        if (mode == CLS_MODE_THESIS) {
            c.checked++;
            if (out.lr[4 * k + 3] != in.lr[4 * k + 3])
                tu_chk_fail(&c,
                            "huge Lsum: R got %.9g, expected it unchanged (%.9g): exp(-|Lsum|) = 0",
                            out.lr[4 * k + 3], in.lr[4 * k + 3]);
        }
    }
    tu_chk_finish(&c);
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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_update_thesis_eq1_direction_and_light),
        cmocka_unit_test(test_update_orders_resultant_and_accumulation),
    };
    return cmocka_run_group_tests_name("kernels: pass update", tests, tu_kernel_setup,
                                       tu_kernel_teardown);
}
