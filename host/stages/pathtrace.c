/* The reference path tracer (kernels/pathtrace.cl) and the density export:
 * both read the node grid that cls__resample builds for the march, so the
 * point renderer, the path tracer and an external renderer see one medium. */
#include "stages/stages.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>


/* Samples a pixel per launch: a launch stays short (GPU watchdogs, PoCL). */
#define PT_BATCH_MAX 4
#define PT_LAUNCH_PATHS 262144
#define PT_GROUP_MAX 16           /* launches queued before waiting */
#define PT_GROUP_SECONDS 0.25     /* the time a group of launches aims at */
/* Safety bound on scattering events a path; see pathtrace.cl. */
#define PT_MAX_EVENTS CLS_PT_MAX_DEPTH

cls_status cls__pathtrace_check(const cls_render_options *o)
{
    if (o->spp < 0 || o->spp > (1 << 24))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "spp: %d samples per pixel must lie in 1..%d (0: the default, 64)", o->spp,
                         1 << 24);
    if (o->spp_offset < 0 || o->spp_offset > (1 << 30))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "spp_offset: %d must lie in 0..%d",
                         o->spp_offset, 1 << 30);
    if (o->albedo != 0.0 && !(o->albedo > 0.0 && o->albedo <= 1.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "albedo: %g must lie in (0, 1] (single-scattering albedo)", o->albedo);
    if (o->max_depth < 0 || o->max_depth > CLS_PT_MAX_DEPTH)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "max_depth: %d scatterings a path must lie in 0..%d (0: unlimited, 1: "
                         "single scattering)",
                         o->max_depth, CLS_PT_MAX_DEPTH);
    return CLS_OK;
}



/* The density channel (D) of the resampled grid's stored nodes (occupied
 * bricks), read back; *dmax its maximum. */
static cls_status read_density(cls_context *ctx, const cls__volume *vol, float **out, float *dmax)
{
    size_t n = (size_t)vol->nodes.ncells * CLS_BRICK_NODES;
    float *a = malloc(n * 16), *d = malloc(n * sizeof *d);
    cls_status s = (a && d) ? CLS_OK : cls__fail(CLS_ERROR_OUT_OF_MEMORY, "density grid: out of host memory");
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &vol->a, a, n * 16);
    float m = 0.0f;
    if (s == CLS_OK)
        for (size_t i = 0; i < n; ++i) {
            d[i] = a[4 * i];
            if (d[i] > m)
                m = d[i];
        }
    free(a);
    if (s != CLS_OK) {
        free(d);
        d = NULL;
    }
    *out = d;
    if (dmax)
        *dmax = m;
    return s;
}

/* The inverse-CDF table over cos(theta) for the channel mean of the level-0
 * phase table: n = CLS_PHASE_N - 1 nodes in increasing cos(theta) (the
 * kernels' two half-tables joined at 90 degrees), float4 (c, P, 1 - c, 1 + c)
 * with P the probability below c of the piecewise-constant density whose
 * segment masses are trapezoids of the node values. */
static float *phase_cdf(const float *table, int *count)
{
    const int H = CLS_PHASE_N / 2, n = 2 * H - 1;
    double *c = malloc(n * sizeof *c), *f = malloc(n * sizeof *f), *P = malloc(n * sizeof *P);
    float *out = malloc((size_t)n * 16);
    if (!c || !f || !P || !out) {
        free(c); free(f); free(P); free(out);
        return NULL;
    }
    for (int j = 0; j < n; ++j) {
        int idx; /* table entry */
        double x;
        if (j < H) { /* backward half, k = j: c = -1 + (k/(H-1))^2 */
            idx = H + j;
            x = (double)j / (H - 1);
            c[j] = -1.0 + x * x;
        } else { /* forward half, k = 2H-2-j: c = 1 - (k/(H-1))^2 */
            int k = 2 * H - 2 - j;
            idx = k;
            x = (double)k / (H - 1);
            c[j] = 1.0 - x * x;
        }
        const float *v = table + 4 * (size_t)idx; /* level 0 */
        f[j] = (fmax(v[0], 0) + fmax(v[1], 0) + fmax(v[2], 0)) / 3.0;
    }
    P[0] = 0;
    for (int j = 1; j < n; ++j)
        P[j] = P[j - 1] + 0.5 * (f[j - 1] + f[j]) * (c[j] - c[j - 1]);
    double total = P[n - 1];
    for (int j = 0; j < n; ++j) {
        double p = total > 0 ? P[j] / total : (c[j] + 1.0) * 0.5;
        out[4 * j] = (float)c[j];
        out[4 * j + 1] = j == n - 1 ? 1.0f : (float)p;
        out[4 * j + 2] = (float)(j < H ? 1.0 - c[j] : (double)((2 * H - 2 - j) * (2 * H - 2 - j)) /
                                                           ((double)(H - 1) * (H - 1)));
        out[4 * j + 3] = (float)(j < H ? (double)j * j / ((double)(H - 1) * (H - 1)) : 1.0 + c[j]);
    }
    free(c); free(f); free(P);
    *count = n;
    return out;
}

cls_status cls__pathtrace(cls_context *ctx, const cls__volume *vol, const cls__buf *table,
                          const float *table_host, const cls__render_setup *su,
                          const cls_march_params *mp, const cls_render_options *o, float *px,
                          cls_render_stats *rs)
{
    if (!ctx->k[CLS_K_PATHTRACE])
        return cls__fail(CLS_ERROR_BUILD_PROGRAM, "pathtrace: the kernel did not build");
    const int spp = o->spp == 0 ? 64 : o->spp;
    const size_t pixels = (size_t)mp->width * mp->height;
    double t0 = cls__now();

    cls_pt_params pp;
    memset(&pp, 0, sizeof pp);
    pp.albedo = (float)(o->albedo == 0.0 ? 1.0 : o->albedo);
    pp.seed = o->seed;
    pp.max_events = o->max_depth > 0 ? o->max_depth : PT_MAX_EVENTS;
    const cls_phase *ph = su->phase;
    pp.phase_mode = ph->kind == CLS_PHASE_HG           ? CLS_PHASE_EVAL_HG
                    : ph->kind == CLS_PHASE_ISOTROPIC ? CLS_PHASE_EVAL_ISO
                                                      : CLS_PHASE_EVAL_TABLE;
    pp.hg_g = (float)ph->g;

    float *dens = NULL, *cdf = NULL, *sum = NULL;
    cl_uint *ev = NULL;
    float dmax = 0;
    cls__buf bd = {0}, bc = {0}, bs = {0}, be = {0};
    cls_status s = read_density(ctx, vol, &dens, &dmax);
    /* The field's density never exceeds its base density (noise and edge
     * are fractions). */
    if (vol->fp.on)
        dmax = vol->fp.dens;
    /* A bound on sigma_e D anywhere: trilinear weights sum to 1, so the
     * interpolated density never exceeds the largest node (the margin covers
     * float rounding). */
    pp.majorant = (float)((double)mp->sigma_e * dmax * 1.0001);
    pp.inv_majorant = pp.majorant > 0 ? 1.0f / pp.majorant : 0.0f;
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &bd, (size_t)vol->nodes.ncells * CLS_BRICK_NODES * sizeof(float), dens,
                            "pathtrace: density grid");
    int ncdf = 1;
    float dummy[4] = {0, 0, 0, 0};
    if (s == CLS_OK && pp.phase_mode == CLS_PHASE_EVAL_TABLE) {
        cdf = phase_cdf(table_host, &ncdf);
        if (!cdf)
            s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "pathtrace: out of host memory");
    }
    pp.cdf_n = ncdf;
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &bc, (size_t)ncdf * 16, cdf ? cdf : dummy, "pathtrace: phase CDF");
    size_t sum_bytes = pixels * CLS_CHANNELS * sizeof(float);
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &bs, sum_bytes, NULL, "pathtrace: sample sums");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &be, pixels * sizeof(cl_uint), NULL, "pathtrace: event counts");
    if (s == CLS_OK)
        s = cls__buf_zero(ctx, &bs);
    if (s == CLS_OK)
        s = cls__buf_zero(ctx, &be);

    size_t batch = PT_LAUNCH_PATHS / (pixels ? pixels : 1);
    batch = batch < 1 ? 1 : batch > PT_BATCH_MAX ? PT_BATCH_MAX : batch;
    /* Launches are queued in groups and waited for after each (never more than
     * PT_GROUP_MAX queued); the group is sized to take about PT_GROUP_SECONDS,
     * so that progress comes a few times a second on a CPU as on a GPU. */
    int launches = 0, group = 1;
    double t_group = cls__now();
    if (o->progress)
        o->progress(o->progress_user, "path tracing", 0, spp);
    for (int done = 0; s == CLS_OK && done < spp; done += (int)pp.samples) {
        pp.sample0 = (cls_uint)(o->spp_offset + done);
        pp.samples = (cls_uint)((size_t)(spp - done) < batch ? (size_t)(spp - done) : batch);
        s = cls__enqueue_pathtrace(ctx, vol, &bd, table, &bc, mp, &pp, &bs, &be);
        if (s == CLS_OK && ++launches == group && done + (int)pp.samples < spp) {
            s = cls__finish(ctx);
            double t = cls__now(), dt = t - t_group;
            t_group = t;
            group = dt > 0 ? (int)fmin(fmax(group * PT_GROUP_SECONDS / dt, 1.0), PT_GROUP_MAX)
                           : PT_GROUP_MAX;
            launches = 0;
            if (s == CLS_OK && o->progress)
                o->progress(o->progress_user, "path tracing", done + (int)pp.samples, spp);
        }
    }
    if (s == CLS_OK)
        s = cls__finish(ctx);
    if (s == CLS_OK && o->progress)
        o->progress(o->progress_user, "path tracing", spp, spp);
    rs->seconds_march = cls__now() - t0;
    t0 = cls__now();
    sum = malloc(sum_bytes);
    ev = malloc(pixels * sizeof *ev);
    if (s == CLS_OK && (!sum || !ev))
        s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "pathtrace: out of host memory");
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &bs, sum, sum_bytes);
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &be, ev, pixels * sizeof *ev);
    if (s == CLS_OK) {
        double events = 0;
        for (size_t i = 0; i < pixels; ++i)
            events += ev[i];
        for (size_t i = 0; i < pixels * CLS_CHANNELS; ++i)
            px[i] = (float)((double)sum[i] / spp);
        rs->paths = (double)pixels * spp;
        rs->scatter_events = events;
    }
    rs->seconds_download = cls__now() - t0;
    cls__buf *bl[] = {&bd, &bc, &bs, &be};
    for (size_t i = 0; i < sizeof bl / sizeof bl[0]; ++i)
        cls__buf_release(ctx, bl[i]);
    free(dens);
    free(cdf);
    free(sum);
    free(ev);
    return s;
}

