/* Binning (kernels/binning.cl): the occupied cells of a grid with their
 * points in cell order. */
#include "device/device.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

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
    b->n = n;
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
        s = cls__radix_sort(key, order, nn);
    }
    if (s == CLS_OK) {
        for (size_t j = 0; j < nn; ++j)
            ncell += j == 0 || key[order[j]] != key[order[j - 1]];
        start = malloc((ncell ? ncell : 1) * 4);
        count = malloc((ncell ? ncell : 1) * 4);
        b->coord_host = malloc((ncell ? ncell : 1) * 16);
        tab = cls__hash_new(ncell, &b->grid.hash_mask);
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
            cls__unkey3(k, b->coord_host + 4 * c);
            b->coord_host[4 * c + 3] = 0;
            cls__hash_put(tab, b->grid.hash_mask, k, (uint32_t)c);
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

