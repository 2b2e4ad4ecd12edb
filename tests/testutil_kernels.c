#include "testutil_kernels.h"
#include "physics/phase.h"
#include "physics/medium.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---------------------------------------------------------------- random numbers */

uint32_t tu_lcg_next(tu_lcg *r)
{
    r->s = r->s * 6364136223846793005ULL + 1442695040888963407ULL;
    return (uint32_t)(r->s >> 32);
}

double tu_lcg_unit(tu_lcg *r)
{
    return tu_lcg_next(r) * (1.0 / 4294967296.0);
}

double tu_lcg_range(tu_lcg *r, double a, double b)
{
    return a + (b - a) * tu_lcg_unit(r);
}

void tu_lcg_dir(tu_lcg *r, double v[3])
{
    double z = tu_lcg_range(r, -1.0, 1.0), phi = tu_lcg_range(r, 0.0, 2.0 * REF_PI);
    double s = sqrt(fmax(0.0, 1.0 - z * z));
    v[0] = s * cos(phi);
    v[1] = s * sin(phi);
    v[2] = z;
}

void *tu_xcalloc(size_t n, size_t size)
{
    void *p = calloc(n ? n : 1, size);
    assert_non_null(p);
    return p;
}

/* ---------------------------------------------------------------- the checker */

void tu_chk_init(tu_chk *c, const char *label)
{
    memset(c, 0, sizeof *c);
    snprintf(c->label, sizeof c->label, "%s", label);
}

void tu_chk_fail(tu_chk *c, const char *fmt, ...)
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

int tu_chk_near(tu_chk *c, const char *what, size_t idx, double got, double expected,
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
        tu_chk_fail(c, "%s[%zu]: got %.9g, expected %.9g (tolerance abs %.3g + rel %.3g)", what,
                    idx, got, expected, abs_tol, rel_tol);
        return 0;
    }
    return 1;
}

void tu_chk_finish(tu_chk *c)
{
    print_message("  %s: %zu values, worst error/tolerance %.3g (%s)\n", c->label, c->checked,
                  c->worst, c->worst_msg[0] ? c->worst_msg : "-");
    if (c->fails)
        fail_msg("%s: %zu of %zu checks failed (the first are listed above)", c->label, c->fails,
                 c->checked);
}

int tu_near_integer(double x, double tol)
{
    return fabs(x - nearbyint(x)) <= tol;
}

int tu_dense_cells(const cls_grid *g)
{
    return g->nx * g->ny * g->nz;
}

/* ---------------------------------------------------------------- phase tables */

static float *g_tables[TU_TAB_COUNT];

/* The references read the table with ref_table_theta's mapping: the host's
 * cls__phase_theta() must agree, or the references need updating. */
static void check_table_mapping(void)
{
    for (int i = 0; i < CLS_PHASE_N; i += 97)
        if (fabs(cls__phase_theta(i) - ref_table_theta(i)) > 1e-9)
            fail_msg("cls__phase_theta(%d): got %.12g, expected %.12g (two halves in sqrt(1 -+ "
                     "cos theta)): the phase table mapping changed; update ref_table_theta(), "
                     "ref_phase_level() and ref_table_integral()",
                     i, cls__phase_theta(i), ref_table_theta(i));
}

cls_phase tu_phase_of(int which)
{
    cls_phase ph;
    memset(&ph, 0, sizeof ph);
    switch (which) {
    case TU_TAB_HG07: ph.kind = CLS_PHASE_HG; ph.g = 0.7; break;
    case TU_TAB_HG085: ph.kind = CLS_PHASE_HG; ph.g = 0.85; break;
    case TU_TAB_ISO: ph.kind = CLS_PHASE_ISOTROPIC; break;
    case TU_TAB_MIE: ph.kind = CLS_PHASE_DEFAULT; break; /* the built-in Mie table */
    default: ph.kind = CLS_PHASE_DRAINE; ph.diameter_um = 20; break;
    }
    return ph;
}

const float *tu_phase_table(int which)
{
    if (!g_tables[which]) {
        check_table_mapping();
        cls_phase ph = tu_phase_of(which);
        float *t = malloc(CLS_PHASE_TABLE_BYTES);
        assert_non_null(t);
        tu_assert_ok(cls__phase_table(&ph, t));
        g_tables[which] = t;
    }
    return g_tables[which];
}

/* ---------------------------------------------------------------- the march */

void tu_march_params(cls_march_params *mp, double h, int resultant)
{
    double sun[3] = {0.8, -0.35, 0.35};
    ref_normalize3(sun);
    mp->sx = (float)sun[0]; mp->sy = (float)sun[1]; mp->sz = (float)sun[2];
    mp->sun_r = 1.0f; mp->sun_g = 0.95f; mp->sun_b = 0.9f;
    mp->sky_r = 0.1f; mp->sky_g = 0.13f; mp->sky_b = 0.18f;
    mp->sigma_e = 25.0f; /* central rays pass tau = 12 */
    mp->mie_scale = 1.2f;
    mp->iso_scale = 0.9f;
    /* as stages/render.c: the point volume (radius a) seen from a mean free path */
    mp->scatter_cone = (float)atan2(cbrt(3.0 / (4.0 * REF_PI)) * h, fmax(1.0 / mp->sigma_e, h));
    mp->resultant_cone = resultant;
}

/* ---------------------------------------------------------------- resampling */

void tu_cloud_alloc(tu_cloud *c, int n)
{
    c->n = n;
    c->pos = tu_xcalloc((size_t)n, 16);
    c->ci = tu_xcalloc((size_t)n, 16);
    c->cd = tu_xcalloc((size_t)n, 4);
    c->lr = tu_xcalloc((size_t)n, 16);
    for (int a = 0; a < 3; ++a) {
        c->lo[a] = INFINITY;
        c->hi[a] = -INFINITY;
    }
}

void tu_cloud_place(tu_cloud *c, int i, const double p[3], double d)
{
    for (int a = 0; a < 3; ++a) {
        c->pos[4 * i + a] = (float)p[a];
        c->lo[a] = fmin(c->lo[a], c->pos[4 * i + a]);
        c->hi[a] = fmax(c->hi[a], c->pos[4 * i + a]);
    }
    c->pos[4 * i + 3] = (float)d;
}

void tu_cloud_free(tu_cloud *c)
{
    free(c->pos);
    free(c->ci);
    free(c->cd);
    free(c->lr);
}

void tu_resample(const tu_cloud *c, double h, cls__volume *vol, float **ga, float **gb,
                 float **gc)
{
    cls_context *ctx = tu_context();
    const int n = c->n;
    cls__buf bpos = {0}, bci = {0}, bcd = {0}, blr = {0};
    memset(vol, 0, sizeof *vol);
    tu_assert_ok(cls__buf_create(ctx, &bpos, (size_t)n * 16, c->pos, "test positions"));
    tu_assert_ok(cls__buf_create(ctx, &bci, (size_t)n * 16, c->ci, "test Ci"));
    tu_assert_ok(cls__buf_create(ctx, &bcd, (size_t)n * 4, c->cd, "test Cd"));
    tu_assert_ok(cls__buf_create(ctx, &blr, (size_t)n * 16, c->lr, "test L, R"));
    tu_assert_ok(cls__resample(ctx, &bpos, &bci, &bcd, &blr, NULL, NULL, n, h, c->lo, c->hi, 1, vol));
    cls__buf_release(ctx, &bpos);
    cls__buf_release(ctx, &bci);
    cls__buf_release(ctx, &bcd);
    cls__buf_release(ctx, &blr);
    size_t nn = (size_t)tu_dense_cells(&vol->nodes);
    *ga = tu_xcalloc(nn, 16);
    *gb = tu_xcalloc(nn, 16);
    *gc = tu_xcalloc(nn, 16);
    tu_assert_ok(cls__volume_read_dense(ctx, vol, *ga, *gb, *gc));
}

/* ---------------------------------------------------------------- the group */

int tu_kernel_setup(void **state)
{
    (void)state;
    cls_context *ctx = tu_context();
    if (!ctx) {
        print_error("no OpenCL context (%s)\n", cls_last_error());
        return -1;
    }
    print_message("device: %s / %s\n", cls_context_platform_name(ctx),
                  cls_context_device_name(ctx));
    return 0;
}

int tu_kernel_teardown(void **state)
{
    for (int i = 0; i < TU_TAB_COUNT; ++i) {
        free(g_tables[i]);
        g_tables[i] = NULL;
    }
    return tu_teardown(state);
}

void tu_orders_params(cls_pass_params *pp, double h, double sigma_e, double eps, double cutoff,
                      int n)
{
    cls__pass_geometry(pp, h, sigma_e, eps, cutoff);
    pp->mode = CLS_MODE_ORDERS;
    pp->reach = 1;
    pp->n = n;
}
