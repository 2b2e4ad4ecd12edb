/* Host side of grid binning and resampling (kernels/binning.cl, resample.cl). */
#include "device.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

cls_status cls__grid_make(const double lo[3], const double hi[3], double cell, cls_grid *g)
{
    double n[3];
    for (int c = 0; c < 3; ++c)
        n[c] = floor((hi[c] - lo[c]) / cell) + 1;
    for (int c = 0; c < 3; ++c)
        if (!(cell > 0) || !(n[c] < CLS_KEY_AXIS))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "a grid of cell size %g over the cloud would need %.3g cells along "
                             "one axis (limit %d): use a coarser --spacing or a smaller "
                             "--cells-per-cutoff, or render far-apart clouds one at a time",
                             cell, n[c], CLS_KEY_AXIS - 1);
    memset(g, 0, sizeof *g);
    g->ox = (float)lo[0];
    g->oy = (float)lo[1];
    g->oz = (float)lo[2];
    g->cell = (float)cell;
    g->inv_cell = (float)(1.0 / cell);
    g->nx = (cls_int)n[0];
    g->ny = (cls_int)n[1];
    g->nz = (cls_int)n[2];
    return CLS_OK;
}

static uint64_t key3(int64_t x, int64_t y, int64_t z)
{
    return (uint64_t)x | ((uint64_t)y << CLS_KEY_BITS) | ((uint64_t)z << (2 * CLS_KEY_BITS));
}

static void unkey3(uint64_t k, int32_t c[3])
{
    const uint64_t m = CLS_KEY_AXIS - 1;
    c[0] = (int32_t)(k & m);
    c[1] = (int32_t)((k >> CLS_KEY_BITS) & m);
    c[2] = (int32_t)((k >> (2 * CLS_KEY_BITS)) & m);
}

/* Stable LSD radix sort of idx[0..n) by key[idx[i]] (keys below 2^60),
 * 16 bits a pass; passes whose digit is the same for all keys are skipped.
 * Stable, so equal keys keep ascending indices: deterministic. */
static cls_status radix_sort(const uint64_t *key, uint32_t *idx, size_t n)
{
    uint32_t *tmp = malloc((n ? n : 1) * sizeof *tmp);
    size_t *hist = malloc(65536 * sizeof *hist);
    if (!tmp || !hist) {
        free(tmp);
        free(hist);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "binning: out of host memory");
    }
    for (int shift = 0; shift < 64; shift += 16) {
        memset(hist, 0, 65536 * sizeof *hist);
        for (size_t i = 0; i < n; ++i)
            hist[(key[idx[i]] >> shift) & 0xffff]++;
        if (n == 0 || hist[(key[idx[0]] >> shift) & 0xffff] == n)
            continue;
        size_t acc = 0;
        for (size_t d = 0; d < 65536; ++d) {
            size_t v = hist[d];
            hist[d] = acc;
            acc += v;
        }
        for (size_t i = 0; i < n; ++i)
            tmp[hist[(key[idx[i]] >> shift) & 0xffff]++] = idx[i];
        memcpy(idx, tmp, n * sizeof *idx);
    }
    free(tmp);
    free(hist);
    return CLS_OK;
}

/* The multiplicative hash of kernels/cls_phase.cl (hash_find). */
static uint32_t hash_slot(uint64_t key, uint32_t mask)
{
    return (uint32_t)((key * 0x9E3779B97F4A7C15ull) >> 32) & mask;
}

/* Inserts key -> value unless the key is there already (linear probing). */
static void hash_put(uint32_t *tab, uint32_t mask, uint64_t key, uint32_t value)
{
    uint32_t lo = (uint32_t)key, hi = (uint32_t)(key >> 32);
    for (uint32_t s = hash_slot(key, mask);; s = (s + 1) & mask) {
        uint32_t *e = tab + 4 * (size_t)s;
        if (e[0] == lo && e[1] == hi)
            return;
        if (e[0] == CLS_HASH_EMPTY && e[1] == CLS_HASH_EMPTY) {
            e[0] = lo;
            e[1] = hi;
            e[2] = value;
            e[3] = 0;
            return;
        }
    }
}

/* An empty table of at least 2 * entries slots (a power of two, at most
 * half full, so a lookup reads about 1.5 slots); *mask = slots - 1. */
static uint32_t *hash_new(size_t entries, uint32_t *mask)
{
    size_t slots = 16;
    while (slots < 2 * entries)
        slots *= 2;
    if (slots > ((size_t)1 << 31))
        return NULL;
    uint32_t *tab = malloc(slots * 16);
    if (tab)
        memset(tab, 0xff, slots * 16);
    *mask = (uint32_t)(slots - 1);
    return tab;
}

void cls__bins_release(cls_context *ctx, cls__bins *b)
{
    cls__buf_release(ctx, &b->start);
    cls__buf_release(ctx, &b->count);
    cls__buf_release(ctx, &b->coord);
    cls__buf_release(ctx, &b->hash);
    cls__buf_release(ctx, &b->order);
    free(b->coord_host);
    b->coord_host = NULL;
}

cls_status cls__bin(cls_context *ctx, const cls__buf *pos, int n, const cls_grid *g, cls__bins *b)
{
    b->grid = *g;
    b->coord_host = NULL;
    size_t nn = (size_t)(n > 0 ? n : 0);
    cls__buf keys = {0};
    uint32_t *kw = malloc((nn ? nn : 1) * 8), *order = malloc((nn ? nn : 1) * 4);
    uint64_t *key = malloc((nn ? nn : 1) * 8);
    uint32_t *start = NULL, *count = NULL, *tab = NULL;
    cls_status s = kw && order && key ? CLS_OK
                                      : cls__fail(CLS_ERROR_OUT_OF_MEMORY,
                                                  "binning: out of host memory");
    /* Cell keys on the device (the float arithmetic every kernel uses). */
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &keys, nn * 8, NULL, "binning: cell keys");
    if (s == CLS_OK)
        s = cls__set_args(ctx, CLS_K_BIN_CELL_KEYS, sizeof(cl_mem), &pos->mem, sizeof(int), &n,
                          sizeof(cls_grid), g, sizeof(cl_mem), &keys.mem, (size_t)0);
    if (s == CLS_OK)
        s = cls__run1d(ctx, CLS_K_BIN_CELL_KEYS, nn, 0);
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &keys, kw, nn * 8);
    cls__buf_release(ctx, &keys);
    /* Sort by (key, index) and list the occupied cells: O(n), whatever the
     * bounding box. */
    size_t ncell = 0;
    if (s == CLS_OK) {
        for (size_t i = 0; i < nn; ++i) {
            key[i] = (uint64_t)kw[2 * i] | ((uint64_t)kw[2 * i + 1] << 32);
            order[i] = (uint32_t)i;
        }
        s = radix_sort(key, order, nn);
    }
    if (s == CLS_OK) {
        for (size_t j = 0; j < nn; ++j)
            ncell += j == 0 || key[order[j]] != key[order[j - 1]];
        start = malloc((ncell ? ncell : 1) * 4);
        count = malloc((ncell ? ncell : 1) * 4);
        b->coord_host = malloc((ncell ? ncell : 1) * 16);
        tab = hash_new(ncell, &b->grid.hash_mask);
        if (!start || !count || !b->coord_host || !tab)
            s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "binning: out of host memory for %zu cells",
                          ncell);
    }
    if (s == CLS_OK) {
        size_t c = 0;
        for (size_t j = 0; j < nn; ++j) {
            uint64_t k = key[order[j]];
            if (j > 0 && k == key[order[j - 1]]) {
                count[c - 1]++;
                continue;
            }
            start[c] = (uint32_t)j;
            count[c] = 1;
            unkey3(k, b->coord_host + 4 * c);
            b->coord_host[4 * c + 3] = 0;
            hash_put(tab, b->grid.hash_mask, k, (uint32_t)c);
            ++c;
        }
        b->grid.ncells = (cls_int)ncell;
        s = cls__buf_create(ctx, &b->order, nn * 4, order, "binning: order");
    }
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b->start, ncell * 4, start, "binning: cell starts");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b->count, ncell * 4, count, "binning: cell counts");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b->coord, ncell * 16, b->coord_host, "binning: cell coordinates");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b->hash, ((size_t)b->grid.hash_mask + 1) * 16, tab,
                            "binning: cell hash");
    free(kw);
    free(order);
    free(key);
    free(start);
    free(count);
    free(tab);
    if (s != CLS_OK)
        cls__bins_release(ctx, b);
    return s;
}

void cls__volume_release(cls_context *ctx, cls__volume *v)
{
    cls__buf_release(ctx, &v->a);
    cls__buf_release(ctx, &v->b);
    cls__buf_release(ctx, &v->c);
    cls__buf_release(ctx, &v->bricks);
    cls__buf_release(ctx, &v->brick_coord);
}

/* Brick list and hash of a node grid from the sorted, unique brick keys:
 * bricks -> their index, and the reach keys of the regions they touch. */
static cls_status volume_index(cls_context *ctx, const uint64_t *bkey, size_t nb, cls__volume *v)
{
    int32_t *coord = malloc((nb ? nb : 1) * 16);
    uint32_t *tab = hash_new(9 * nb, &v->nodes.hash_mask);
    cls_status s = coord && tab ? CLS_OK
                                : cls__fail(CLS_ERROR_OUT_OF_MEMORY,
                                            "render grid: out of host memory for %zu bricks", nb);
    for (size_t i = 0; s == CLS_OK && i < nb; ++i) {
        unkey3(bkey[i], coord + 4 * i);
        coord[4 * i + 3] = 0;
        hash_put(tab, v->nodes.hash_mask, bkey[i], (uint32_t)i);
    }
    /* A sample in region r reads bricks r + {0,1}^3, so brick b is reached
     * from regions b - {0,1}^3, stored shifted by one (cls_phase.cl). */
    for (size_t i = 0; s == CLS_OK && i < nb; ++i)
        for (int o = 0; o < 8; ++o) {
            uint64_t k = key3(coord[4 * i] + (o & 1), coord[4 * i + 1] + ((o >> 1) & 1),
                              coord[4 * i + 2] + ((o >> 2) & 1));
            hash_put(tab, v->nodes.hash_mask, k | ((uint64_t)CLS_KEY_REACH_BIT << 32), 0);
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
        s = radix_sort(k, idx, n);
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
                         const cls__buf *cd, const cls__buf *lr, int n, double h,
                         const double lo[3], const double hi[3], cls__volume *vol)
{
    /* Nodes one spacing beyond the points on every side, so that the density
     * falls to zero inside the grid and the march sees the cloud's edge. */
    double glo[3], ghi[3];
    for (int c = 0; c < 3; ++c) {
        glo[c] = lo[c] - h;
        ghi[c] = hi[c] + h * 1.0001;
    }
    cls__bins bins = {0};
    cls_grid bg;
    cls_status s = cls__grid_make(glo, ghi, h, &vol->nodes);
    if (s == CLS_OK)
        s = cls__grid_make(glo, ghi, h, &bg);
    if (s == CLS_OK)
        s = cls__bin(ctx, pos, n, &bg, &bins);
    /* A point in cell c reaches nodes c + {0,1}^3 (tent of one spacing,
     * binning cells of one spacing on the node lattice): their bricks are the
     * occupied ones. */
    size_t nb = 0, nc = s == CLS_OK ? (size_t)bins.grid.ncells : 0;
    uint64_t *bkey = NULL;
    if (s == CLS_OK) {
        bkey = malloc((nc ? nc : 1) * 8 * 8);
        if (!bkey)
            s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "render grid: out of host memory");
    }
    if (s == CLS_OK) {
        for (size_t i = 0; i < nc; ++i)
            for (int o = 0; o < 8; ++o) {
                const int32_t *c = bins.coord_host + 4 * i;
                bkey[8 * i + o] = key3((c[0] + (o & 1)) / CLS_BRICK,
                                       (c[1] + ((o >> 1) & 1)) / CLS_BRICK,
                                       (c[2] + ((o >> 2) & 1)) / CLS_BRICK);
            }
        s = unique_keys(bkey, 8 * nc, &nb);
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
    if (s == CLS_OK)
        s = cls__set_args(ctx, CLS_K_RESAMPLE_GRID, sizeof(cl_mem), &pos->mem, sizeof(cl_mem),
                          &ci->mem, sizeof(cl_mem), &cd->mem, sizeof(cl_mem), &lr->mem,
                          sizeof(cl_mem), &bins.order.mem, sizeof(cl_mem), &bins.start.mem,
                          sizeof(cl_mem), &bins.count.mem, sizeof(cl_mem), &bins.hash.mem,
                          sizeof(cls_grid), &bins.grid, sizeof(cls_grid), &vol->nodes,
                          sizeof(cl_mem), &vol->brick_coord.mem, sizeof(cl_mem), &vol->a.mem,
                          sizeof(cl_mem), &vol->b.mem, sizeof(cl_mem), &vol->c.mem, (size_t)0);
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
                    bkey[nb++] = key3(x, y, z);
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
            unkey3(bkey[i], c);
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
    float *dst[3] = {ga, gb, gc};
    const cls__buf *src[3] = {&vol->a, &vol->b, &vol->c};
    for (int ch = 0; ch < 3 && s == CLS_OK; ++ch) {
        if (!dst[ch])
            continue;
        memset(dst[ch], 0, dense * 16);
        s = cls__buf_read(ctx, src[ch], tmp, nn * 16);
        for (size_t i = 0; s == CLS_OK && i < nb; ++i)
            for (int k = 0; k < CLS_BRICK_NODES; ++k) {
                int ix = coord[4 * i] * CLS_BRICK + k % CLS_BRICK,
                    iy = coord[4 * i + 1] * CLS_BRICK + (k / CLS_BRICK) % CLS_BRICK,
                    iz = coord[4 * i + 2] * CLS_BRICK + k / (CLS_BRICK * CLS_BRICK);
                if (ix >= g->nx || iy >= g->ny || iz >= g->nz)
                    continue;
                memcpy(dst[ch] + 4 * (((size_t)iz * g->ny + iy) * g->nx + ix),
                       tmp + 4 * (i * CLS_BRICK_NODES + (size_t)k), 16);
            }
    }
    free(tmp);
    free(coord);
    return s;
}

void cls__points_bounds(const cls_points *pts, double lo[3], double hi[3])
{
    for (int c = 0; c < 3; ++c) {
        lo[c] = INFINITY;
        hi[c] = -INFINITY;
    }
    for (size_t i = 0; i < pts->n; ++i)
        for (int c = 0; c < 3; ++c) {
            double v = pts->p[3 * i + c];
            if (v < lo[c]) lo[c] = v;
            if (v > hi[c]) hi[c] = v;
        }
    if (pts->n == 0)
        for (int c = 0; c < 3; ++c)
            lo[c] = hi[c] = 0;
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
