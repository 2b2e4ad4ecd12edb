/* Sparse grids: the grid over the cloud, 64-bit cell keys, the stable radix
 * sort and the open-addressing hash that binning and the render grid share. */
#include "device/device.h"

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
                             "one axis (limit %d): use a coarser spacing or a smaller "
                             "cells_per_cutoff, or render far-apart clouds one at a time",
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

uint64_t cls__key3(int64_t x, int64_t y, int64_t z)
{
    return (uint64_t)x | ((uint64_t)y << CLS_KEY_BITS) | ((uint64_t)z << (2 * CLS_KEY_BITS));
}

void cls__unkey3(uint64_t k, int32_t c[3])
{
    const uint64_t m = CLS_KEY_AXIS - 1;
    c[0] = (int32_t)(k & m);
    c[1] = (int32_t)((k >> CLS_KEY_BITS) & m);
    c[2] = (int32_t)((k >> (2 * CLS_KEY_BITS)) & m);
}

/* Stable LSD radix sort of idx[0..n) by key[idx[i]] (keys below 2^60),
 * 16 bits a pass; passes whose digit is the same for all keys are skipped.
 * Stable, so equal keys keep ascending indices: deterministic. */
cls_status cls__radix_sort(const uint64_t *key, uint32_t *idx, size_t n)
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

/* The multiplicative hash of kernels/grid.cl (hash_find). */
static uint32_t hash_slot(uint64_t key, uint32_t mask)
{
    return (uint32_t)((key * 0x9E3779B97F4A7C15ull) >> 32) & mask;
}

/* Inserts key -> value unless the key is there already (linear probing). */
void cls__hash_put(uint32_t *tab, uint32_t mask, uint64_t key, uint32_t value)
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
uint32_t *cls__hash_new(size_t entries, uint32_t *mask)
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

