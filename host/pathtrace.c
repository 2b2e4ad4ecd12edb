/* The reference path tracer (kernels/pathtrace.cl) and the density export:
 * both read the node grid that cls__resample builds for the march, so the
 * point renderer, the path tracer and an external renderer see one medium. */
#include "device.h"
#include "phase.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

cls_status cls__solve_settings(const cls_points *pts, const cls_solve_options *o,
                               cls_pass_params *pp, double *cutoff);
cls_status cls__sun_direction(const double given[3], double out[3]);

/* Samples a pixel per launch: a launch stays short (GPU watchdogs, PoCL). */
#define PT_BATCH_MAX 4
#define PT_LAUNCH_PATHS 262144
/* Safety bound on scattering events a path; see pathtrace.cl. */
#define PT_MAX_EVENTS 100000

cls_status cls__pathtrace_check(const cls_render_options *o)
{
    if (o->spp < 0 || o->spp > (1 << 24))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "--spp: %d samples per pixel must lie in 1..%d", o->spp, 1 << 24);
    if (o->spp_offset < 0 || o->spp_offset > (1 << 30))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "spp_offset: %d must lie in 0..%d",
                         o->spp_offset, 1 << 30);
    if (o->albedo != 0.0 && !(o->albedo > 0.0 && o->albedo <= 1.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "--albedo: %g must lie in (0, 1] (single-scattering albedo)", o->albedo);
    return CLS_OK;
}

cls_status cls__medium(const cls_points *pts, const cls_solve_options *medium, double *sigma_e,
                       double sun_dir[3])
{
    cls_solve_options zero = {0};
    const cls_solve_options *m = medium ? medium : &zero;
    cls_pass_params pp;
    double rc;
    cls_status s = cls__solve_settings(pts, m, &pp, &rc);
    if (s != CLS_OK)
        return s;
    *sigma_e = pp.sigma_e; /* the float the solve would store */
    double sun[3] = {0.8, -0.35, 0.35};
    if (m->sun_dir[0] != 0 || m->sun_dir[1] != 0 || m->sun_dir[2] != 0 ||
        !isfinite(m->sun_dir[0] + m->sun_dir[1] + m->sun_dir[2]))
        memcpy(sun, m->sun_dir, sizeof sun);
    return cls__sun_direction(sun, sun_dir);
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
    pp.max_events = PT_MAX_EVENTS;
    const cls_phase *ph = su->phase;
    pp.phase_mode = ph->kind == CLS_PHASE_HG           ? CLS_PT_PHASE_HG
                    : ph->kind == CLS_PHASE_ISOTROPIC ? CLS_PT_PHASE_ISO
                                                      : CLS_PT_PHASE_TABLE;
    pp.hg_g = (float)ph->g;

    float *dens = NULL, *cdf = NULL, *sum = NULL;
    cl_uint *ev = NULL;
    float dmax = 0;
    cls__buf bd = {0}, bc = {0}, bs = {0}, be = {0};
    cls_status s = read_density(ctx, vol, &dens, &dmax);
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
    if (s == CLS_OK && pp.phase_mode == CLS_PT_PHASE_TABLE) {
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
    size_t local[2] = {8, 8};
    size_t global[2] = {((size_t)mp->width + 7) / 8 * 8, ((size_t)mp->height + 7) / 8 * 8};
    int launches = 0;
    for (int done = 0; s == CLS_OK && done < spp; done += (int)pp.samples) {
        pp.sample0 = (cls_uint)(o->spp_offset + done);
        pp.samples = (cls_uint)((size_t)(spp - done) < batch ? (size_t)(spp - done) : batch);
        s = cls__set_args(ctx, CLS_K_PATHTRACE, sizeof(cls_grid), &vol->nodes, sizeof(cl_mem),
                          &vol->bricks.mem, sizeof(cl_mem), &bd.mem, sizeof(cl_mem), &table->mem, sizeof(cl_mem), &bc.mem,
                          sizeof *mp, mp, sizeof pp, &pp, sizeof(cl_mem), &bs.mem,
                          sizeof(cl_mem), &be.mem, (size_t)0);
        if (s != CLS_OK)
            break;
        cl_int err = clEnqueueNDRangeKernel(ctx->queue, ctx->k[CLS_K_PATHTRACE], 2, NULL, global,
                                            local, 0, NULL, NULL);
        if (err != CL_SUCCESS)
            s = cls__cl_fail(ctx, err, "clEnqueueNDRangeKernel(pathtrace)");
        else if (++launches % 16 == 0)
            s = cls__finish(ctx); /* do not queue without bound */
    }
    if (s == CLS_OK)
        s = cls__finish(ctx);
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

/* Writes f (fopen'ed on the temporary name tmp) and commits it over path. */
static cls_status finish_file(FILE *f, int ok, char *tmp, const char *path)
{
    char what[4200];
    snprintf(what, sizeof what, "--export-density %.4096s", path);
    return cls__finish_temp(f, ok, tmp, path, what);
}

static FILE *open_temp(const char *path, char **tmp, cls_status *s)
{
    *tmp = cls__temp_path(path);
    if (!*tmp) {
        *s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "--export-density %s: out of memory", path);
        return NULL;
    }
    FILE *f = fopen(*tmp, "wb");
    if (!f) {
        *s = cls__fail(CLS_ERROR_IO, "--export-density %s: cannot create %s: %s", path, *tmp,
                       strerror(errno));
        free(*tmp);
        *tmp = NULL;
    }
    return f;
}

cls_status cls__export_density_write(cls_context *ctx, const cls__volume *vol,
                                     const cls__render_setup *su, const char *path)
{
    /* The file is the dense lattice over the cloud's box (absent bricks are
     * zero), which any reader can index; refuse what would not fit in memory
     * as one array rather than write gigabytes of zeros. */
    const cls_grid *g = &vol->nodes;
    size_t n = (size_t)g->nx * g->ny * g->nz;
    if ((double)g->nx * g->ny * g->nz > (double)(1u << 28))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "--export-density %s: the dense grid would have %dx%dx%d nodes (more "
                         "than 2^28, %.1f GB); export a coarser --spacing or one cloud at a time",
                         path, g->nx, g->ny, g->nz, 4.0 * g->nx * g->ny * g->nz / 1e9);
    float *ga = malloc(n * 16), *dens = malloc(n * sizeof *dens), dmax = 0;
    cls_status s = ga && dens ? CLS_OK
                              : cls__fail(CLS_ERROR_OUT_OF_MEMORY, "--export-density %s: out of memory", path);
    if (s == CLS_OK)
        s = cls__volume_read_dense(ctx, vol, ga, NULL, NULL);
    for (size_t i = 0; s == CLS_OK && i < n; ++i) {
        dens[i] = ga[4 * i];
        dmax = fmaxf(dmax, dens[i]);
    }
    free(ga);
    if (s != CLS_OK) {
        free(dens);
        return s;
    }
    size_t jlen = strlen(path) + 6;
    char *jpath = malloc(jlen);
    unsigned char *buf = malloc(n * 4);
    if (!jpath || !buf) {
        free(jpath); free(buf); free(dens);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "--export-density %s: out of memory", path);
    }
    snprintf(jpath, jlen, "%s.json", path);
    for (size_t i = 0; i < n; ++i) { /* little-endian whatever the host */
        uint32_t u;
        memcpy(&u, &dens[i], 4);
        for (int b = 0; b < 4; ++b)
            buf[4 * i + b] = (unsigned char)(u >> (8 * b));
    }
    free(dens);
    char *tmp = NULL;
    FILE *f = open_temp(path, &tmp, &s);
    if (f)
        s = finish_file(f, fwrite(buf, 4, n, f) == n, tmp, path);
    free(buf);
    if (s == CLS_OK) {
        f = open_temp(jpath, &tmp, &s);
        if (f) {
            const double *o = su->pts->origin;
            double w0[3] = {o[0] + g->ox, o[1] + g->oy, o[2] + g->oz};
            double h = g->cell;
            const cls_camera *c = &su->cam;
            /* the file's base name: the JSON refers to the raw file beside it */
            const char *base = strrchr(path, '/');
            base = base ? base + 1 : path;
            fprintf(f, "{\n  \"format\": \"clscatter density grid 1\",\n  \"file\": \"");
            for (const char *p = base; *p; ++p) {
                if (*p == '"' || *p == '\\')
                    fputc('\\', f);
                if ((unsigned char)*p >= 0x20)
                    fputc(*p, f);
            }
            fprintf(f, "\",\n  \"dtype\": \"float32\",\n  \"endianness\": \"little\",\n"
                       "  \"order\": \"x fastest, then y, then z: index = (z * ny + y) * nx + x\",\n");
            fprintf(f, "  \"dims\": [%d, %d, %d],\n", g->nx, g->ny, g->nz);
            fprintf(f, "  \"value\": \"density D in [0, 1] at the nodes; extinction sigma = sigma_e * D, "
                       "interpolated trilinearly between nodes, 0 outside the lattice\",\n");
            fprintf(f, "  \"max_value\": %.9g,\n", dmax);
            fprintf(f, "  \"origin\": [%.17g, %.17g, %.17g],\n", w0[0], w0[1], w0[2]);
            fprintf(f, "  \"spacing\": %.17g,\n", h);
            fprintf(f, "  \"bounds_min\": [%.17g, %.17g, %.17g],\n", w0[0], w0[1], w0[2]);
            fprintf(f, "  \"bounds_max\": [%.17g, %.17g, %.17g],\n", w0[0] + (g->nx - 1) * h,
                    w0[1] + (g->ny - 1) * h, w0[2] + (g->nz - 1) * h);
            fprintf(f, "  \"local_origin\": [%.17g, %.17g, %.17g],\n", o[0], o[1], o[2]);
            fprintf(f, "  \"sigma_e\": %.9g,\n", su->sigma_e);
            fprintf(f, "  \"sun_direction\": [%.17g, %.17g, %.17g],\n", su->sun_dir[0],
                    su->sun_dir[1], su->sun_dir[2]);
            fprintf(f, "  \"sun_direction_meaning\": \"direction the light travels\",\n");
            fprintf(f, "  \"sun_color\": [%.9g, %.9g, %.9g],\n", su->sun_rgb[0], su->sun_rgb[1],
                    su->sun_rgb[2]);
            fprintf(f, "  \"sky\": [%.9g, %.9g, %.9g],\n", su->sky[0], su->sky[1], su->sky[2]);
            char phase[1100];
            cls__phase_format(su->phase, phase, sizeof phase);
            fprintf(f, "  \"phase\": \"");
            for (const char *p = phase; *p; ++p) {
                if (*p == '"' || *p == '\\')
                    fputc('\\', f);
                if ((unsigned char)*p >= 0x20)
                    fputc(*p, f);
            }
            fprintf(f, "\",\n");
            fprintf(f,
                    "  \"camera\": {\"eye\": [%.17g, %.17g, %.17g], \"target\": [%.17g, %.17g, "
                    "%.17g], \"up\": [%.17g, %.17g, %.17g], \"yfov_deg\": %.17g},\n",
                    c->eye[0], c->eye[1], c->eye[2], c->target[0], c->target[1], c->target[2],
                    c->up[0], c->up[1], c->up[2], c->yfov_deg);
            fprintf(f, "  \"resolution\": [%d, %d]\n}\n", su->width, su->height);
            s = finish_file(f, 1, tmp, jpath);
        }
    }
    free(jpath);
    return s;
}
