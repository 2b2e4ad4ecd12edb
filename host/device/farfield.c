/* The far field's pyramid (kernels/farfield.cl): the occupied cells of each
 * level over the binning grid, built once a solve from the binning's cells,
 * and summed from the light every pass. */
#include "device/device.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define FAR_LV 8 /* ints a level in the level table (farfield.cl) */
/* A cell's sums (3 float4) and, after all the cells' sums, its prepared
 * group (4 float4), farfield.cl */
#define FAR_AGG_BYTES (7 * 16)

void cls__far_release(cls_context *ctx, cls__far *f)
{
    cls__buf_release(ctx, &f->coord);
    cls__buf_release(ctx, &f->hash);
    cls__buf_release(ctx, &f->lv);
    cls__buf_release(ctx, &f->agg);
    cls__buf_release(ctx, &f->count);
    f->levels = 0;
}

int cls__far_reach(double theta)
{
    int r = (int)ceil(1.0 / theta - 1e-9);
    return r < 1 ? 1 : r;
}

int cls__far_levels(double rc, double cell, int reach)
{
    /* Level l's list reaches R c0 2^l beyond the destination's ancestor cell,
     * and a group's light reaches s_g beyond r_c (the ramp at the cutoff,
     * farfield.cl; s_g = half a cell for a full one): levels 0..L-1 cover
     * r_c once c0 2^(L-1) (2R - 1/2) >= r_c. */
    if (reach * cell >= rc)
        return 0;
    int l = 1;
    while (l < CLS__FAR_MAX_LEVELS && cell * ldexp(1.0, l - 1) * (2 * reach - 0.5) < rc)
        ++l;
    return l;
}

cls_status cls__far_build(cls_context *ctx, const cls__bins *bins, int levels, int reach,
                          cls__far *f)
{
    memset(f, 0, sizeof *f);
    f->levels = levels;
    f->reach = reach;
    if (levels <= 0)
        return CLS_OK;
    const size_t n0 = (size_t)bins->grid.ncells;
    size_t total = 0, hash_slots = 0;
    int lv[CLS__FAR_MAX_LEVELS * FAR_LV];
    memset(lv, 0, sizeof lv);
    /* Level coordinates: level 0 is the binning's (ascending keys); level l
     * the distinct coordinates of level l - 1 shifted right by one, again in
     * ascending key order (a sort of the shifted keys). */
    int32_t *coords[CLS__FAR_MAX_LEVELS] = {0};
    uint32_t *tabs[CLS__FAR_MAX_LEVELS] = {0};
    uint32_t masks[CLS__FAR_MAX_LEVELS] = {0};
    size_t count[CLS__FAR_MAX_LEVELS] = {0};
    cls_status s = CLS_OK;
    coords[0] = malloc((n0 ? n0 : 1) * 16);
    if (!coords[0])
        s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "far field: out of host memory");
    else
        memcpy(coords[0], bins->coord_host, n0 * 16);
    count[0] = n0;
    for (int l = 1; l < levels && s == CLS_OK; ++l) {
        size_t m = count[l - 1];
        uint64_t *key = malloc((m ? m : 1) * 8);
        uint32_t *idx = malloc((m ? m : 1) * 4);
        coords[l] = malloc((m ? m : 1) * 16);
        if (!key || !idx || !coords[l])
            s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "far field: out of host memory");
        for (size_t i = 0; s == CLS_OK && i < m; ++i) {
            const int32_t *c = coords[l - 1] + 4 * i;
            key[i] = cls__key3(c[0] >> 1, c[1] >> 1, c[2] >> 1);
            idx[i] = (uint32_t)i;
        }
        if (s == CLS_OK)
            s = cls__radix_sort(key, idx, m);
        size_t k = 0;
        for (size_t j = 0; s == CLS_OK && j < m; ++j) {
            if (j > 0 && key[idx[j]] == key[idx[j - 1]])
                continue;
            cls__unkey3(key[idx[j]], coords[l] + 4 * k);
            coords[l][4 * k + 3] = 0;
            ++k;
        }
        count[l] = k;
        free(key);
        free(idx);
    }
    /* Hashes of levels >= 1 (level 0 uses the binning's). */
    for (int l = 1; l < levels && s == CLS_OK; ++l) {
        tabs[l] = cls__hash_new(count[l], &masks[l]);
        if (!tabs[l]) {
            s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "far field: out of host memory for a hash");
            break;
        }
        for (size_t i = 0; i < count[l]; ++i) {
            const int32_t *c = coords[l] + 4 * i;
            cls__hash_put(tabs[l], masks[l], cls__key3(c[0], c[1], c[2]), (uint32_t)i);
        }
    }
    for (int l = 0; l < levels && s == CLS_OK; ++l) {
        int *e = lv + FAR_LV * l;
        e[0] = (int)total;
        e[1] = (int)hash_slots;
        e[2] = l == 0 ? (int)bins->grid.hash_mask : (int)masks[l];
        e[3] = (int)count[l];
        e[4] = ((bins->grid.nx - 1) >> l) + 1;
        e[5] = ((bins->grid.ny - 1) >> l) + 1;
        e[6] = ((bins->grid.nz - 1) >> l) + 1;
        total += count[l];
        if (l > 0)
            hash_slots += (size_t)masks[l] + 1;
    }
    int32_t *call = NULL;
    uint32_t *hall = NULL;
    if (s == CLS_OK) {
        call = malloc(total * 16);
        hall = malloc((hash_slots ? hash_slots : 1) * 16);
        if (!call || !hall)
            s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "far field: out of host memory");
    }
    if (s == CLS_OK) {
        memset(hall, 0xff, 16); /* a valid empty table when no level has one */
        for (int l = 0; l < levels; ++l) {
            memcpy(call + 4 * (size_t)lv[FAR_LV * l], coords[l], count[l] * 16);
            if (l > 0)
                memcpy(hall + 4 * (size_t)lv[FAR_LV * l + 1], tabs[l],
                       ((size_t)masks[l] + 1) * 16);
        }
        s = cls__buf_create(ctx, &f->coord, total * 16, call, "far field: cell coordinates");
    }
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &f->hash, (hash_slots ? hash_slots : 1) * 16, hall,
                            "far field: cell hashes");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &f->lv, sizeof lv, lv, "far field: levels");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &f->agg, total * FAR_AGG_BYTES, NULL,
                            "far field: cell sums");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &f->count, (n0 ? n0 : 1) * 4, NULL, "far field: group counts");
    f->cells = total;
    f->bytes = f->coord.bytes + f->hash.bytes + f->lv.bytes + f->agg.bytes + f->count.bytes;
    for (int l = 0; l < levels; ++l) {
        f->level_cells[l] = count[l];
        free(coords[l]);
        free(tabs[l]);
    }
    memcpy(f->lv_host, lv, sizeof lv);
    free(call);
    free(hall);
    if (s != CLS_OK)
        cls__far_release(ctx, f);
    return s;
}

cls_status cls__enqueue_far(cls_context *ctx, const cls__buf *pos, const cls__buf *lr,
                            const cls__buf *src, const cls__bins *bins, const cls_pass_params *pp,
                            const cls__buf *table, cls__far *f, cls__buf *co, cls__buf *lsum)
{
    if (f->levels <= 0)
        return CLS_OK;
    const cls_grid *g = &bins->grid;
    int fault = ctx->far_fault, pofs = (int)(3 * f->cells); /* prepared groups, in float4 */
    cls_status s = cls__set_args(ctx, CLS_K_FAR_LEAF, sizeof(cl_mem), &pos->mem, sizeof(cl_mem),
                                 &lr->mem, sizeof(cl_mem), &src->mem, sizeof(cl_mem),
                                 &bins->start.mem, sizeof(cl_mem), &bins->count.mem,
                                 sizeof(cl_mem), &bins->coord.mem, sizeof(cls_grid), g,
                                 sizeof *pp, pp, sizeof(int), &pofs, sizeof(int), &fault,
                                 sizeof(cl_mem), &f->agg.mem, (size_t)0);
    if (s == CLS_OK)
        s = cls__run1d(ctx, CLS_K_FAR_LEAF, (size_t)g->ncells, 0);
    for (int l = 1; l < f->levels && s == CLS_OK; ++l) {
        s = cls__set_args(ctx, CLS_K_FAR_UP, sizeof(cl_mem), &f->coord.mem, sizeof(cl_mem),
                          &f->lv.mem, sizeof(cl_mem), &bins->hash.mem, sizeof(cl_mem),
                          &f->hash.mem, sizeof(cls_grid), g, sizeof *pp, pp, sizeof(int), &l,
                          sizeof(int), &pofs, sizeof(int), &fault, sizeof(cl_mem), &f->agg.mem,
                          (size_t)0);
        if (s == CLS_OK)
            s = cls__run1d(ctx, CLS_K_FAR_UP, f->level_cells[l], 0);
    }
    if (s == CLS_OK)
        s = cls__set_args(ctx, CLS_K_FAR_GATHER, sizeof(cl_mem), &pos->mem, sizeof(cl_mem),
                          &bins->start.mem, sizeof(cl_mem), &bins->count.mem, sizeof(cl_mem),
                          &bins->coord.mem, sizeof(cl_mem), &bins->hash.mem, sizeof(cl_mem),
                          &f->hash.mem, sizeof(cl_mem), &f->lv.mem, sizeof(cl_mem), &f->agg.mem,
                          sizeof(int), &pofs, sizeof(cls_grid), g, sizeof *pp, pp, sizeof(int), &f->levels,
                          sizeof(int), &f->reach, sizeof(int), &fault, sizeof(cl_mem),
                          &table->mem, sizeof(cl_mem), &co->mem, sizeof(cl_mem), &lsum->mem,
                          sizeof(cl_mem), &f->count.mem, (size_t)0);
    if (s != CLS_OK)
        return s;
    size_t local = CLS_WG_SCATTER, global = (size_t)g->ncells * CLS_WG_SCATTER;
    cl_int err = clEnqueueNDRangeKernel(ctx->queue, ctx->k[CLS_K_FAR_GATHER], 1, NULL, &global,
                                        &local, 0, NULL, NULL);
    return err == CL_SUCCESS ? CLS_OK : cls__cl_fail(ctx, err, "clEnqueueNDRangeKernel(far_gather)");
}

cls_status cls__far_interactions(cls_context *ctx, const cls__bins *bins, const cls__far *f,
                                 double *total)
{
    *total = 0;
    if (f->levels <= 0)
        return CLS_OK;
    size_t n0 = (size_t)bins->grid.ncells;
    uint32_t *cnt = malloc((n0 ? n0 : 1) * 4), *pts = malloc((n0 ? n0 : 1) * 4);
    cls_status s = cnt && pts ? CLS_OK
                              : cls__fail(CLS_ERROR_OUT_OF_MEMORY, "far field: out of host memory");
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &f->count, cnt, n0 * 4);
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &bins->count, pts, n0 * 4);
    for (size_t c = 0; s == CLS_OK && c < n0; ++c)
        *total += (double)cnt[c] * pts[c];
    free(cnt);
    free(pts);
    return s;
}
