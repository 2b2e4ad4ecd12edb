/* kernels/march.cl and kernels/ray.cl: the ray march (cls__march_host) of a
 * dense render grid against ref_march_pixel, the same trapezoid march in
 * double, every pixel and every channel (rgba, direct, mie, iso, ambient):
 * a camera outside the box (corner rays miss it), one on the z axis (ray
 * components of exactly 0 in the slab test) and one inside the box, with the
 * table and the HG formula. Where the span is an integer number of steps or
 * the optical depth reaches the early stop (12), a float rounding can tip the
 * step count; the reference tries the neighbouring counts - only there. */
#include "testutil_kernels.h"
#include "device/device.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void make_march_grid(ref_march_case *m)
{
    m->g = ref_node_grid(-0.55, -0.5, -0.6, 0.1, 12, 12, 12);
    const cls_grid *g = &m->g;
    m->ga = tu_xcalloc((size_t)g->ncells, 16);
    m->gb = tu_xcalloc((size_t)g->ncells, 16);
    m->gc = tu_xcalloc((size_t)g->ncells, 16);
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
                ref_normalize3(l);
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

static void free_march_case(ref_march_case *m)
{
    free(m->ga);
    free(m->gb);
    free(m->gc);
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

static void run_march(const char *label, ref_march_case *m, int expect_miss)
{
    const cls_march_params *mp = &m->mp;
    const int w = mp->width, h = mp->height;
    float *out = tu_xcalloc((size_t)w * h, 16 * sizeof(float));
    memset(out, 0xff, (size_t)w * h * 16 * sizeof(float));
    tu_assert_ok(cls__march_host(tu_context(), &m->g, m->ga, m->gb, m->gc, m->table, mp, out));
    static const char *const names[16] = {"R",     "G",     "B",     "A",     "direct.R", "direct.G",
                                          "direct.B", "mie.R", "mie.G", "mie.B", "iso.R",  "iso.G",
                                          "iso.B", "ambient.R", "ambient.G", "ambient.B"};
    tu_chk c;
    tu_chk_init(&c, label);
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
                        tu_chk_fail(&c, "pixel (%d, %d) misses the box: %s got %.9g, expected 0",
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
                    if (sd != 0 && !tu_near_integer(ratio, 1e-4))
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
                tu_chk_near(&c, what, idx, o[ch], want[ch], 1e-6, 1e-3);
            }
            char what[64];
            snprintf(what, sizeof what, "pixel (%d, %d) T = 1 - A", px, py);
            tu_chk_near(&c, what, idx, 1.0 - (double)o[3], 1.0 - want[3], MARCH_T_ABS, MARCH_T_REL);
        }
    print_message("  %s: %d pixel(s) miss the box, %d stop early at tau > 12\n", label, misses,
                  stopped);
    if (expect_miss)
        assert_true(misses > 0);
    else
        assert_int_equal(misses, 0);
    tu_chk_finish(&c);
    free(out);
}

static void test_march_matches_reference_outside_camera(void **state)
{
    (void)state;
    ref_march_case m;
    make_march_grid(&m);
    m.table = tu_phase_table(TU_TAB_DEFAULT);
    for (int resultant = 0; resultant <= 1; ++resultant) {
        memset(&m.mp, 0, sizeof m.mp);
        const double eye[3] = {0.3, 0.4, 2.5}, target[3] = {0, 0, 0};
        ref_march_camera(&m.mp, eye, target, 36.0, 16, 12); /* the corners miss the box */
        tu_march_params(&m.mp, m.g.cell, resultant);
        m.mp.step = 0.05f;
        run_march(resultant ? "march, camera outside, resultant cone" : "march, camera outside",
                  &m, 1);
    }
    /* A view straight down the z axis on a 15 x 11 image: the centre column
     * and row have ray components of exactly 0 (the centre ray is (0, 0, -1)),
     * which the slab test turns into 1/0 = inf and must not turn into NaN. */
    memset(&m.mp, 0, sizeof m.mp);
    const double eye[3] = {0.0, 0.0, 3.0}, target[3] = {0.0, 0.0, 0.0};
    ref_march_camera(&m.mp, eye, target, 30.0, 15, 11);
    tu_march_params(&m.mp, m.g.cell, 0);
    m.mp.step = 0.04f;
    run_march("march, camera on the z axis", &m, 1);
    free_march_case(&m);
}

static void test_march_matches_reference_camera_inside_box(void **state)
{
    (void)state;
    ref_march_case m;
    make_march_grid(&m);
    m.table = tu_phase_table(TU_TAB_HG07);
    memset(&m.mp, 0, sizeof m.mp);
    const double eye[3] = {0.1, -0.05, 0.2}, target[3] = {0.3, 0.2, -0.5};
    ref_march_camera(&m.mp, eye, target, 70.0, 16, 12);
    tu_march_params(&m.mp, m.g.cell, 1);
    m.mp.step = 0.037f;
    run_march("march, camera inside the box", &m, 0);
    /* the same with the HG formula instead of the table */
    m.mp.phase_eval = CLS_PHASE_EVAL_HG;
    m.mp.hg_g = 0.7f;
    run_march("march, camera inside the box, hg formula", &m, 0);
    free_march_case(&m);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_march_matches_reference_outside_camera),
        cmocka_unit_test(test_march_matches_reference_camera_inside_box),
    };
    return cmocka_run_group_tests_name("kernels: march", tests, tu_kernel_setup,
                                       tu_kernel_teardown);
}
