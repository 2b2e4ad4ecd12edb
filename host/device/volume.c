/* The render grid (kernels/resample.cl): the points resampled onto nodes
 * stored in bricks of CLS_BRICK^3, only near points. */
#include "device/device.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

void cls__volume_release(cls_context *ctx, cls__volume *v)
{
    cls__buf_release(ctx, &v->a);
    cls__buf_release(ctx, &v->b);
    cls__buf_release(ctx, &v->c);
    cls__buf_release(ctx, &v->d);
    cls__buf_release(ctx, &v->e);
    v->lobes = 0;
    cls__buf_release(ctx, &v->bricks);
    cls__buf_release(ctx, &v->brick_coord);
    cls__buf_release(ctx, &v->tau);
}

/* Brick list and hash of a node grid from the sorted, unique brick keys:
 * bricks -> their index, and the reach keys of the regions they touch. */
static cls_status volume_index(cls_context *ctx, const uint64_t *bkey, size_t nb, cls__volume *v)
{
    int32_t *coord = malloc((nb ? nb : 1) * 16);
    uint32_t *tab = cls__hash_new(9 * nb, &v->nodes.hash_mask);
    cls_status s = coord && tab ? CLS_OK
                                : cls__fail(CLS_ERROR_OUT_OF_MEMORY,
                                            "render grid: out of host memory for %zu bricks", nb);
    for (size_t i = 0; s == CLS_OK && i < nb; ++i) {
        cls__unkey3(bkey[i], coord + 4 * i);
        coord[4 * i + 3] = 0;
        cls__hash_put(tab, v->nodes.hash_mask, bkey[i], (uint32_t)i);
    }
    /* A sample in region r reads bricks r + {0,1}^3, so brick b is reached
     * from regions b - {0,1}^3, stored shifted by one (cls_phase.cl). */
    for (size_t i = 0; s == CLS_OK && i < nb; ++i)
        for (int o = 0; o < 8; ++o) {
            uint64_t k = cls__key3(coord[4 * i] + (o & 1), coord[4 * i + 1] + ((o >> 1) & 1),
                              coord[4 * i + 2] + ((o >> 2) & 1));
            cls__hash_put(tab, v->nodes.hash_mask, k | ((uint64_t)CLS_KEY_REACH_BIT << 32), 0);
        }
    v->nodes.ncells = (cls_int)nb;
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &v->brick_coord, nb * 16, coord, "render grid: brick coordinates");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &v->bricks, ((size_t)v->nodes.hash_mask + 1) * 16, tab,
                            "render grid: brick hash");
    free(coord);
    free(tab);
    return s;
}

/* Sorts keys and drops repeats; returns the count left. */
static cls_status unique_keys(uint64_t *k, size_t n, size_t *out)
{
    uint32_t *idx = malloc((n ? n : 1) * 4);
    uint64_t *tmp = malloc((n ? n : 1) * 8);
    cls_status s = idx && tmp ? CLS_OK
                              : cls__fail(CLS_ERROR_OUT_OF_MEMORY, "render grid: out of host memory");
    for (size_t i = 0; s == CLS_OK && i < n; ++i)
        idx[i] = (uint32_t)i;
    if (s == CLS_OK)
        s = cls__radix_sort(k, idx, n);
    size_t m = 0;
    for (size_t i = 0; s == CLS_OK && i < n; ++i)
        if (m == 0 || k[idx[i]] != tmp[m - 1])
            tmp[m++] = k[idx[i]];
    if (s == CLS_OK)
        memcpy(k, tmp, m * 8);
    *out = m;
    free(idx);
    free(tmp);
    return s;
}

cls_status cls__resample(cls_context *ctx, const cls__buf *pos, const cls__buf *ci,
                         const cls__buf *cd, const cls__buf *lr, const cls__buf *co2,
                         const cls__buf *lr2, int n, double h, const double lo[3],
                         const double hi[3], int reach, cls__volume *vol)
{
    const int lobes = co2 && lr2 ? 2 : 1;
    /* Nodes one spacing beyond the points on every side, so that the density
     * falls to zero inside the grid and the march sees the cloud's edge. */
    double glo[3], ghi[3];
    for (int c = 0; c < 3; ++c) {
        glo[c] = lo[c] - reach * h;
        ghi[c] = hi[c] + reach * h * 1.0001;
    }
    cls__bins bins = {0};
    cls_grid bg;
    memset(&vol->fp, 0, sizeof vol->fp); /* no field until cls__field_build */
    cls_status s = cls__grid_make(glo, ghi, h, &vol->nodes);
    if (s == CLS_OK)
        s = cls__grid_make(glo, ghi, h, &bg);
    if (s == CLS_OK)
        s = cls__bin(ctx, pos, n, &bg, &bins);
    /* A point in cell c reaches nodes c + {1 - reach .. reach}^3 (tents of
     * reach spacings, binning cells of one spacing on the node lattice): their
     * bricks are the occupied ones. */
    size_t nb = 0, nc = s == CLS_OK ? (size_t)bins.grid.ncells : 0;
    uint64_t *bkey = NULL;
    if (s == CLS_OK) {
        bkey = malloc((nc ? nc : 1) * 8 * (size_t)(8 * reach * reach * reach));
        if (!bkey)
            s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "render grid: out of host memory");
    }
    if (s == CLS_OK) {
        const int span = 2 * reach, per = span * span * span;
        for (size_t i = 0; i < nc; ++i)
            for (int o = 0; o < per; ++o) {
                const int32_t *c = bins.coord_host + 4 * i;
                int ox = o % span + 1 - reach, oy = (o / span) % span + 1 - reach,
                    oz = o / (span * span) + 1 - reach;
                bkey[(size_t)per * i + o] = cls__key3((c[0] + ox) / CLS_BRICK,
                                                 (c[1] + oy) / CLS_BRICK,
                                                 (c[2] + oz) / CLS_BRICK);
            }
        s = unique_keys(bkey, (size_t)per * nc, &nb);
    }
    if (s == CLS_OK)
        s = volume_index(ctx, bkey, nb, vol);
    free(bkey);
    size_t nn = nb * CLS_BRICK_NODES * 16;
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &vol->a, nn, NULL, "render grid (density, direct light)");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &vol->b, nn, NULL, "render grid (scattered light, ratio)");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &vol->c, nn, NULL, "render grid (light direction)");
    if (s == CLS_OK && lobes == 2)
        s = cls__buf_create(ctx, &vol->d, nn, NULL, "render grid (later orders' light, ratio)");
    if (s == CLS_OK && lobes == 2)
        s = cls__buf_create(ctx, &vol->e, nn, NULL, "render grid (later orders' direction)");
    vol->lobes = lobes;
    /* one lobe: the later orders' inputs and outputs are never touched (the
     * positions and A stand in) */
    const cls__buf *in2 = lobes == 2 ? co2 : pos, *inl2 = lobes == 2 ? lr2 : pos,
                   *out_d = lobes == 2 ? &vol->d : &vol->a, *out_e = lobes == 2 ? &vol->e : &vol->a;
    if (s == CLS_OK)
        s = cls__set_args(ctx, CLS_K_RESAMPLE_GRID, sizeof(cl_mem), &pos->mem, sizeof(cl_mem),
                          &ci->mem, sizeof(cl_mem), &cd->mem, sizeof(cl_mem), &lr->mem,
                          sizeof(cl_mem), &in2->mem, sizeof(cl_mem), &inl2->mem, sizeof(int),
                          &lobes, sizeof(cl_mem), &bins.order.mem, sizeof(cl_mem), &bins.start.mem,
                          sizeof(cl_mem), &bins.count.mem, sizeof(cl_mem), &bins.hash.mem,
                          sizeof(cls_grid), &bins.grid, sizeof(cls_grid), &vol->nodes,
                          sizeof(int), &reach, sizeof(cl_mem), &vol->brick_coord.mem, sizeof(cl_mem), &vol->a.mem,
                          sizeof(cl_mem), &vol->b.mem, sizeof(cl_mem), &vol->c.mem, sizeof(cl_mem),
                          &out_d->mem, sizeof(cl_mem), &out_e->mem, (size_t)0);
    if (s == CLS_OK)
        s = cls__run1d(ctx, CLS_K_RESAMPLE_GRID, nb * CLS_BRICK_NODES, 0);
    if (s == CLS_OK)
        s = cls__finish(ctx);
    cls__bins_release(ctx, &bins);
    if (s != CLS_OK)
        cls__volume_release(ctx, vol);
    return s;
}

cls_status cls__volume_from_dense(cls_context *ctx, const cls_grid *dense, const float *ga,
                                  const float *gb, const float *gc, int all_bricks,
                                  cls__volume *vol)
{
    memset(vol, 0, sizeof *vol);
    vol->nodes = *dense;
    const int nx = dense->nx, ny = dense->ny, nz = dense->nz;
    const int bx = (nx + CLS_BRICK - 1) / CLS_BRICK, by = (ny + CLS_BRICK - 1) / CLS_BRICK,
              bz = (nz + CLS_BRICK - 1) / CLS_BRICK;
    size_t total = (size_t)bx * by * bz, nb = 0;
    uint64_t *bkey = calloc(total ? total : 1, 8);
    if (!bkey)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "render grid: out of host memory");
    /* Keys in ascending order: z, then y, then x. */
    for (int z = 0; z < bz; ++z)
        for (int y = 0; y < by; ++y)
            for (int x = 0; x < bx; ++x) {
                int any = all_bricks;
                for (int k = 0; k < CLS_BRICK_NODES && !any; ++k) {
                    int ix = x * CLS_BRICK + k % CLS_BRICK, iy = y * CLS_BRICK + (k / CLS_BRICK) % CLS_BRICK,
                        iz = z * CLS_BRICK + k / (CLS_BRICK * CLS_BRICK);
                    if (ix >= nx || iy >= ny || iz >= nz)
                        continue;
                    size_t id = ((size_t)iz * ny + iy) * nx + ix;
                    for (int c = 0; c < 4; ++c)
                        any |= ga[4 * id + c] != 0 || (gb && gb[4 * id + c] != 0) ||
                               (gc && gc[4 * id + c] != 0);
                }
                if (any)
                    bkey[nb++] = cls__key3(x, y, z);
            }
    cls_status s = volume_index(ctx, bkey, nb, vol);
    size_t nn = nb * CLS_BRICK_NODES;
    float *tmp = malloc((nn ? nn : 1) * 16);
    if (s == CLS_OK && !tmp)
        s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "render grid: out of host memory");
    const float *src[3] = {ga, gb, gc};
    cls__buf *dst[3] = {&vol->a, &vol->b, &vol->c};
    for (int ch = 0; ch < 3 && s == CLS_OK; ++ch) {
        memset(tmp, 0, (nn ? nn : 1) * 16);
        for (size_t i = 0; src[ch] && i < nb; ++i) {
            int32_t c[3];
            cls__unkey3(bkey[i], c);
            for (int k = 0; k < CLS_BRICK_NODES; ++k) {
                int ix = c[0] * CLS_BRICK + k % CLS_BRICK, iy = c[1] * CLS_BRICK + (k / CLS_BRICK) % CLS_BRICK,
                    iz = c[2] * CLS_BRICK + k / (CLS_BRICK * CLS_BRICK);
                if (ix >= nx || iy >= ny || iz >= nz)
                    continue;
                memcpy(tmp + 4 * (i * CLS_BRICK_NODES + (size_t)k),
                       src[ch] + 4 * (((size_t)iz * ny + iy) * nx + ix), 16);
            }
        }
        s = cls__buf_create(ctx, dst[ch], nn * 16, tmp, "render grid");
    }
    free(tmp);
    free(bkey);
    if (s != CLS_OK)
        cls__volume_release(ctx, vol);
    return s;
}

cls_status cls__volume_read_dense(cls_context *ctx, const cls__volume *vol, float *ga, float *gb,
                                  float *gc)
{
    const cls_grid *g = &vol->nodes;
    size_t nb = (size_t)g->ncells, nn = nb * CLS_BRICK_NODES;
    size_t dense = (size_t)g->nx * g->ny * g->nz;
    float *tmp = malloc((nn ? nn : 1) * 16);
    int32_t *coord = malloc((nb ? nb : 1) * 16);
    cls_status s = tmp && coord ? CLS_OK
                                : cls__fail(CLS_ERROR_OUT_OF_MEMORY, "render grid: out of host memory");
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &vol->brick_coord, coord, nb * 16);
    /* two lobes: B's light is the first lobe's, D's the later orders' (their
     * sum, the scattered light, goes to gb) */
    float *dst[4] = {ga, gb, gc, vol->lobes == 2 ? gb : NULL};
    const cls__buf *src[4] = {&vol->a, &vol->b, &vol->c, &vol->d};
    for (int ch = 0; ch < 4 && s == CLS_OK; ++ch) {
        if (!dst[ch])
            continue;
        if (ch < 3)
            memset(dst[ch], 0, dense * 16);
        s = cls__buf_read(ctx, src[ch], tmp, nn * 16);
        for (size_t i = 0; s == CLS_OK && i < nb; ++i)
            for (int k = 0; k < CLS_BRICK_NODES; ++k) {
                int ix = coord[4 * i] * CLS_BRICK + k % CLS_BRICK,
                    iy = coord[4 * i + 1] * CLS_BRICK + (k / CLS_BRICK) % CLS_BRICK,
                    iz = coord[4 * i + 2] * CLS_BRICK + k / (CLS_BRICK * CLS_BRICK);
                if (ix >= g->nx || iy >= g->ny || iz >= g->nz)
                    continue;
                float *to = dst[ch] + 4 * (((size_t)iz * g->ny + iy) * g->nx + ix);
                const float *from = tmp + 4 * (i * CLS_BRICK_NODES + (size_t)k);
                if (ch < 3)
                    memcpy(to, from, 16);
                else
                    for (int c = 0; c < 3; ++c)
                        to[c] += from[c];
            }
    }
    free(tmp);
    free(coord);
    return s;
}


cls_status cls__upload_pos(cls_context *ctx, const cls_points *pts, cls__buf *pos)
{
    float *tmp = malloc((pts->n ? pts->n : 1) * 4 * sizeof(float));
    if (!tmp)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "upload: out of host memory");
    for (size_t i = 0; i < pts->n; ++i) {
        tmp[4 * i] = pts->p[3 * i];
        tmp[4 * i + 1] = pts->p[3 * i + 1];
        tmp[4 * i + 2] = pts->p[3 * i + 2];
        tmp[4 * i + 3] = pts->d[i];
    }
    cls_status s = cls__buf_create(ctx, pos, pts->n * 16, tmp, "point positions");
    free(tmp);
    return s;
}

cls_status cls__field_build(cls_context *ctx, const cls_points *pts, float sigma_e,
                            const double sun_dir[3], int octaves, float last_weight,
                            int with_tau, cls__volume *vol)
{
    memset(&vol->fp, 0, sizeof vol->fp);
    const cls_grid *g = &vol->nodes;
    if (!pts || !pts->sdf) /* no field: a placeholder the kernels never read */
        return cls__buf_create(ctx, &vol->tau, 4, NULL, "density field: optical depths");
    const cls__field_spec *f = &pts->field;
    cls_field_params *fp = &vol->fp;
    fp->dens = (float)f->dens;
    fp->noise = (float)f->noise;
    fp->inv_nscale = f->nscale > 0 ? (float)(1.0 / f->nscale) : 0.0f;
    fp->inv_edge = f->edge > 0 ? (float)(1.0 / f->edge) : 0.0f;
    fp->far = g->cell; /* as the resample leaves A.w */
    fp->seed = f->seed;
    fp->octaves = octaves;
    fp->on = 1;
    fp->last_weight = last_weight;
    size_t m = pts->n + pts->nshell;
    float *tmp = malloc((m ? m : 1) * 16);
    if (!tmp)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "density field: out of host memory");
    for (size_t i = 0; i < pts->n; ++i) {
        memcpy(tmp + 4 * i, pts->p + 3 * i, 12);
        tmp[4 * i + 3] = pts->sdf[i];
    }
    memcpy(tmp + 4 * pts->n, pts->shell, pts->nshell * 16);
    cls__buf nodes = {0};
    cls_status s = cls__buf_create(ctx, &nodes, m * 16, tmp, "density field: distances");
    free(tmp);
    int mi = (int)m;
    if (s == CLS_OK)
        s = cls__set_args(ctx, CLS_K_FIELD_WRITE, sizeof(cl_mem), &nodes.mem, sizeof(int), &mi,
                          sizeof(cls_grid), g, sizeof(cl_mem), &vol->bricks.mem, sizeof(cl_mem),
                          &vol->a.mem, (size_t)0);
    if (s == CLS_OK)
        s = cls__run1d(ctx, CLS_K_FIELD_WRITE, m, 0);
    if (s == CLS_OK)
        s = cls__finish(ctx);
    cls__buf_release(ctx, &nodes);
    size_t nn = with_tau ? (size_t)g->ncells * CLS_BRICK_NODES : 0;
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &vol->tau, (nn ? nn : 1) * 4, NULL,
                            "density field: optical depths");
    /* A third of a spacing a step: the noise's finest octave of the points'
     * five is about 0.7 spacings long at the default scale. */
    cls_direct_params dp = {(float)sun_dir[0], (float)sun_dir[1], (float)sun_dir[2], sigma_e,
                            g->cell / 3.0f, (cls_int)nn};
    if (s == CLS_OK)
        s = cls__set_args(ctx, CLS_K_FIELD_TAU, sizeof(cls_grid), g, sizeof(cl_mem),
                          &vol->bricks.mem, sizeof(cl_mem), &vol->brick_coord.mem, sizeof(cl_mem),
                          &vol->a.mem, sizeof *fp, fp, sizeof dp, &dp, sizeof(cl_mem),
                          &vol->tau.mem, (size_t)0);
    if (s == CLS_OK && nn)
        s = cls__run1d(ctx, CLS_K_FIELD_TAU, nn, 0);
    if (s == CLS_OK)
        s = cls__finish(ctx);
    return s;
}
