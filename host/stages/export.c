/* The density export: the density the march and the path tracer read,
 * written densely as raw little-endian float32 with a JSON description, for an
 * external renderer: the points' density field sampled at half the node
 * spacing where they carry one, else the resampled node grid. The OpenVDB
 * export writes the resampled nodes with their light. */
#include "stages/stages.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Writes f (fopen'ed on the temporary name tmp) and commits it over path. */
static cls_status finish_file(FILE *f, int ok, char *tmp, const char *path)
{
    char what[4200];
    snprintf(what, sizeof what, "the density export %.4096s", path);
    return cls__finish_temp(f, ok, tmp, path, what);
}

static FILE *open_temp(const char *path, char **tmp, cls_status *s)
{
    *tmp = cls__temp_path(path);
    if (!*tmp) {
        *s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
        return NULL;
    }
    FILE *f = fopen(*tmp, "wb");
    if (!f) {
        *s = cls__fail(CLS_ERROR_IO, "%s: cannot create %s: %s", path, *tmp,
                       strerror(errno));
        free(*tmp);
        *tmp = NULL;
    }
    return f;
}

/* The export as OpenVDB (path ends in .vdb): a float grid `density` (D), and
 * for solved points the light per unit white sun: a float grid `direct` (Cd,
 * the sun's grey transmittance) and a vec3s grid `scattered` (Co, linear RGB),
 * both un-premultiplied (the node grid stores D Cd and D Co), 0 where D is 0.
 * Node (i, j, k) is voxel (i, j, k); the transform (node spacing, translated
 * to node (0,0,0)) puts each voxel centre on its node in world space. */
static cls_status write_vdb(cls_context *ctx, const cls__volume *vol, const cls__render_setup *su,
                            const char *path)
{
    const cls_grid *g = &vol->nodes;
    size_t n = (size_t)g->nx * g->ny * g->nz;
    int solved = su->pts->solved;
    float *ga = malloc(n * 16), *gb = solved ? malloc(n * 16) : NULL;
    float *dens = malloc(n * sizeof *dens);
    float *cd = solved ? malloc(n * sizeof *cd) : NULL, *co = solved ? malloc(n * 12) : NULL;
    cls_status s = ga && dens && (!solved || (gb && cd && co))
                       ? CLS_OK
                       : cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
    if (s == CLS_OK)
        s = cls__volume_read_dense(ctx, vol, ga, gb, NULL);
    for (size_t i = 0; s == CLS_OK && i < n; ++i) {
        float d = ga[4 * i];
        dens[i] = d;
        if (!solved)
            continue;
        float inv = d > 0 ? 1.0f / d : 0.0f;
        cd[i] = ga[4 * i + 1] * inv;
        for (int c = 0; c < 3; ++c)
            co[3 * i + c] = gb[4 * i + c] * inv;
    }
    free(ga);
    free(gb);
    if (s == CLS_OK) {
        const double *o = su->pts->origin;
        double w0[3] = {o[0] + g->ox, o[1] + g->oy, o[2] + g->oz};
        int dims[3] = {g->nx, g->ny, g->nz};
        const double h = g->cell;
        double xf[12] = {h, 0, 0, w0[0], 0, h, 0, w0[1], 0, 0, h, w0[2]};
        cls__vdb_out grids[3] = {
            {"density", 1, dens, "density D in [0, 1]: extinction sigma_e x D"},
            {"direct", 1, cd, "direct sunlight Cd at the node per unit white sun (grey)"},
            {"scattered", 3, co, "scattered light Co at the node per unit white sun, linear RGB"}};
        cls__vdb_meta meta = {su->sigma_e, {su->sun_dir[0], su->sun_dir[1], su->sun_dir[2]}};
        char *tmp = cls__temp_path(path);
        if (!tmp)
            s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
        else {
            s = cls__vdb_write(tmp, path, grids, solved ? 3 : 1, dims, xf, &meta);
            if (s == CLS_OK)
                s = cls__commit_temp(tmp, path);
            else {
                remove(tmp);
                free(tmp);
            }
        }
    }
    free(dens);
    free(cd);
    free(co);
    return s;
}

/* The density field (vol->fp.on) at nodes CLS_EXPORT_FINE times finer than
 * the grid's over its box: dims and the values (malloc'd) into *out. */
#define CLS_EXPORT_FINE 2
static cls_status sample_field(cls_context *ctx, const cls__volume *vol, int dims[3], float **out,
                               const char *path)
{
    const cls_grid *g = &vol->nodes;
    dims[0] = (g->nx - 1) * CLS_EXPORT_FINE + 1;
    dims[1] = (g->ny - 1) * CLS_EXPORT_FINE + 1;
    dims[2] = (g->nz - 1) * CLS_EXPORT_FINE + 1;
    double total = (double)dims[0] * dims[1] * dims[2];
    if (total > (double)(1u << 28))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "%s: the dense grid of the density field would have %dx%dx%d nodes "
                         "(more than 2^28, %.1f GB); export a coarser spacing, one cloud at a "
                         "time, or the resampled density (--density-field off)",
                         path, dims[0], dims[1], dims[2], 4.0 * total / 1e9);
    size_t n = (size_t)total;
    cls__buf b = {0};
    cls_status s = cls__buf_create(ctx, &b, n * 4, NULL, "density export: the field");
    cl_int4 d4 = {{dims[0], dims[1], dims[2], 0}};
    float fine = g->cell / CLS_EXPORT_FINE;
    if (s == CLS_OK)
        s = cls__set_args(ctx, CLS_K_FIELD_SAMPLE, sizeof(cls_grid), g, sizeof(cl_mem),
                          &vol->bricks.mem, sizeof(cl_mem), &vol->a.mem, sizeof vol->fp, &vol->fp,
                          sizeof d4, &d4, sizeof fine, &fine, sizeof(cl_mem), &b.mem, (size_t)0);
    if (s == CLS_OK)
        s = cls__run1d(ctx, CLS_K_FIELD_SAMPLE, n, 0);
    *out = s == CLS_OK ? malloc(n * 4) : NULL;
    if (s == CLS_OK && !*out)
        s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &b, *out, n * 4);
    cls__buf_release(ctx, &b);
    if (s != CLS_OK) {
        free(*out);
        *out = NULL;
    }
    return s;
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
                         "%s: the dense grid would have %dx%dx%d nodes (more "
                         "than 2^28, %.1f GB); export a coarser spacing or one cloud at a time",
                         path, g->nx, g->ny, g->nz, 4.0 * g->nx * g->ny * g->nz / 1e9);
    if (cls__ends_with_ci(path, ".vdb"))
        return write_vdb(ctx, vol, su, path);
    /* The grid written: the density field where the points carry one (what
     * the march and the path tracer sample), CLS_EXPORT_FINE times finer than
     * the nodes; else the resampled nodes. */
    int dims[3] = {g->nx, g->ny, g->nz};
    double h = g->cell;
    float *dens = NULL, dmax = 0;
    cls_status s = CLS_OK;
    if (vol->fp.on) {
        s = sample_field(ctx, vol, dims, &dens, path);
        n = (size_t)dims[0] * dims[1] * dims[2];
        h = g->cell / CLS_EXPORT_FINE;
    } else {
        float *ga = malloc(n * 16);
        dens = malloc(n * sizeof *dens);
        s = ga && dens ? CLS_OK : cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
        if (s == CLS_OK)
            s = cls__volume_read_dense(ctx, vol, ga, NULL, NULL);
        for (size_t i = 0; s == CLS_OK && i < n; ++i)
            dens[i] = ga[4 * i];
        free(ga);
    }
    for (size_t i = 0; s == CLS_OK && i < n; ++i)
        dmax = fmaxf(dmax, dens[i]);
    if (s != CLS_OK) {
        free(dens);
        return s;
    }
    size_t jlen = strlen(path) + 6;
    char *jpath = malloc(jlen);
    unsigned char *buf = malloc(n * 4);
    if (!jpath || !buf) {
        free(jpath); free(buf); free(dens);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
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
            fprintf(f, "  \"dims\": [%d, %d, %d],\n", dims[0], dims[1], dims[2]);
            fprintf(f, "  \"value\": \"density D in [0, 1] at the nodes; extinction sigma = sigma_e * D, "
                       "interpolated trilinearly between nodes, 0 outside the lattice\",\n");
            fprintf(f, "  \"max_value\": %.9g,\n", dmax);
            fprintf(f, "  \"origin\": [%.17g, %.17g, %.17g],\n", w0[0], w0[1], w0[2]);
            fprintf(f, "  \"spacing\": %.17g,\n", h);
            fprintf(f, "  \"bounds_min\": [%.17g, %.17g, %.17g],\n", w0[0], w0[1], w0[2]);
            fprintf(f, "  \"bounds_max\": [%.17g, %.17g, %.17g],\n", w0[0] + (dims[0] - 1) * h,
                    w0[1] + (dims[1] - 1) * h, w0[2] + (dims[2] - 1) * h);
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
