/* Host-array entry points to single kernels, for the kernel tests and the
 * benchmark: upload, one launch, download, in the caller's order. */
#include "device/device.h"

#include <math.h>

#include <stdlib.h>
#include <string.h>

/* Device copy of a host float4 array permuted into cell order. */
static cls_status upload_permuted(cls_context *ctx, int n, const float *src, const uint32_t *order,
                                  cls__buf *dst, const char *what)
{
    float *tmp = malloc((size_t)(n ? n : 1) * 16);
    if (!tmp)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of host memory", what);
    for (int k = 0; k < n; ++k)
        memcpy(tmp + 4 * k, src + 4 * (size_t)order[k], 16);
    cls_status s = cls__buf_create(ctx, dst, (size_t)n * 16, tmp, what);
    free(tmp);
    return s;
}

static cls_status download_unpermuted(cls_context *ctx, int n, const cls__buf *src,
                                      const uint32_t *order, size_t elem, void *dst)
{
    unsigned char *tmp = malloc((size_t)(n ? n : 1) * elem);
    if (!tmp)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "download: out of host memory");
    cls_status s = cls__buf_read(ctx, src, tmp, (size_t)n * elem);
    for (int k = 0; s == CLS_OK && k < n; ++k)
        memcpy((unsigned char *)dst + elem * order[k], tmp + elem * (size_t)k, elem);
    free(tmp);
    return s;
}

cls_status cls__scatter_pass_host(cls_context *ctx, int n, const float *pos4, const float *lr4,
                                  const float *c4, const cls_pass_params *pp, double cell,
                                  const float *table, float *co4, float *lsum4, uint32_t *pairs,
                                  double *seconds)
{
    double lo[3] = {1e30, 1e30, 1e30}, hi[3] = {-1e30, -1e30, -1e30};
    for (int i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) {
            if (pos4[4 * i + c] < lo[c]) lo[c] = pos4[4 * i + c];
            if (pos4[4 * i + c] > hi[c]) hi[c] = pos4[4 * i + c];
        }
    cls_grid g;
    cls__bins bins = {0};
    cls__buf pos = {0}, posq = {0}, lrq = {0}, cq = {0}, co = {0}, ls = {0}, pr = {0}, tab = {0},
             auxq = {0};
    uint32_t *order = malloc((size_t)(n ? n : 1) * 4);
    /* the self-cell fractions, with no surface known */
    float *aux4 = calloc((size_t)(n ? n : 1), 16);
    if (order && !aux4) {
        free(order);
        order = NULL;
    }
    for (int i = 0; aux4 && i < n; ++i)
        aux4[4 * i] = (float)CLS_SELF_TERM((double)pp->sigma_e * pos4[4 * i + 3] * pp->h);
    cls_status s = order ? cls__grid_make(lo, hi, cell, &g)
                         : cls__fail(CLS_ERROR_OUT_OF_MEMORY, "out of host memory");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &pos, (size_t)n * 16, pos4, "positions");
    if (s == CLS_OK)
        s = cls__bin(ctx, &pos, n, &g, &bins);
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &bins.order, order, (size_t)n * 4);
    if (s == CLS_OK)
        s = upload_permuted(ctx, n, pos4, order, &posq, "positions (cell order)");
    if (s == CLS_OK)
        s = upload_permuted(ctx, n, lr4, order, &lrq, "directions (cell order)");
    if (s == CLS_OK)
        s = upload_permuted(ctx, n, c4, order, &cq, "light (cell order)");
    if (s == CLS_OK)
        s = upload_permuted(ctx, n, aux4, order, &auxq, "self-cell fractions (cell order)");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &tab, CLS_PHASE_TABLE_BYTES, table, "phase table");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &co, (size_t)n * 16, NULL, "Co");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &ls, (size_t)n * 16, NULL, "Lsum");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &pr, (size_t)n * 4, NULL, "pairs");
    if (s == CLS_OK)
        s = cls__finish(ctx);
    double t0 = cls__now();
    if (s == CLS_OK)
        s = cls__enqueue_scatter(ctx, &posq, &lrq, &cq, &auxq, &bins, pp, &tab, &co, &ls, &pr);
    if (s == CLS_OK)
        s = cls__finish(ctx);
    if (seconds)
        *seconds = cls__now() - t0;
    if (s == CLS_OK && co4)
        s = download_unpermuted(ctx, n, &co, order, 16, co4);
    if (s == CLS_OK && lsum4)
        s = download_unpermuted(ctx, n, &ls, order, 16, lsum4);
    if (s == CLS_OK && pairs)
        s = download_unpermuted(ctx, n, &pr, order, 4, pairs);
    cls__buf *bl[] = {&pos, &posq, &lrq, &cq, &co, &ls, &pr, &tab, &auxq};
    for (size_t i = 0; i < sizeof bl / sizeof bl[0]; ++i)
        cls__buf_release(ctx, bl[i]);
    cls__bins_release(ctx, &bins);
    free(order);
    free(aux4);
    return s;
}

cls_status cls__update_host(cls_context *ctx, int n, float *ci4, const float *co4,
                            const float *lsum4, float *lr4, float *lacc4, int mode)
{
    cls__buf ci = {0}, co = {0}, ls = {0}, lr = {0}, la = {0}, sums = {0};
    size_t b = (size_t)n * 16;
    cls_status s = cls__buf_create(ctx, &ci, b, ci4, "Ci");
    if (s == CLS_OK) s = cls__buf_create(ctx, &co, b, co4, "Co");
    if (s == CLS_OK) s = cls__buf_create(ctx, &ls, b, lsum4, "Lsum");
    if (s == CLS_OK) s = cls__buf_create(ctx, &lr, b, lr4, "L, R");
    if (s == CLS_OK) s = cls__buf_create(ctx, &la, b, lacc4, "Lsum over orders");
    if (s == CLS_OK) s = cls__enqueue_update(ctx, &ci, &co, &ls, &lr, &la, n, mode, &sums);
    if (s == CLS_OK) s = cls__buf_read(ctx, &ci, ci4, b);
    if (s == CLS_OK) s = cls__buf_read(ctx, &lr, lr4, b);
    if (s == CLS_OK) s = cls__buf_read(ctx, &la, lacc4, b);
    cls__buf *bl[] = {&ci, &co, &ls, &lr, &la, &sums};
    for (size_t i = 0; i < 6; ++i)
        cls__buf_release(ctx, bl[i]);
    return s;
}

cls_status cls__bin_host(cls_context *ctx, int n, const float *pos4, const cls_grid *g,
                         uint32_t *cell, uint32_t *start, uint32_t *count, uint32_t *order)
{
    cls__buf pos = {0};
    cls__bins bins = {0};
    size_t dense = (size_t)g->nx * g->ny * g->nz;
    uint32_t *st = NULL, *ct = NULL;
    cls_status s = cls__buf_create(ctx, &pos, (size_t)n * 16, pos4, "positions");
    if (s == CLS_OK) s = cls__bin(ctx, &pos, n, g, &bins);
    size_t nc = s == CLS_OK ? (size_t)bins.grid.ncells : 0;
    if (s == CLS_OK) {
        st = malloc((nc ? nc : 1) * 4);
        ct = malloc((nc ? nc : 1) * 4);
        if (!st || !ct) s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "out of host memory");
    }
    if (s == CLS_OK) s = cls__buf_read(ctx, &bins.start, st, nc * 4);
    if (s == CLS_OK) s = cls__buf_read(ctx, &bins.count, ct, nc * 4);
    if (s == CLS_OK) s = cls__buf_read(ctx, &bins.order, order, (size_t)n * 4);
    if (s == CLS_OK) {
        /* The dense view of the sparse cells, for tests on small grids. */
        memset(count, 0, dense * 4);
        for (size_t c = 0; c < nc; ++c) {
            const int32_t *xyz = bins.coord_host + 4 * c;
            size_t id = ((size_t)xyz[2] * g->ny + xyz[1]) * g->nx + xyz[0];
            count[id] = ct[c];
            for (uint32_t j = st[c]; j < st[c] + ct[c]; ++j)
                cell[order[j]] = (uint32_t)id;
        }
        uint32_t acc = 0;
        for (size_t id = 0; id < dense; ++id) {
            start[id] = acc;
            acc += count[id];
        }
    }
    free(st);
    free(ct);
    cls__bins_release(ctx, &bins);
    cls__buf_release(ctx, &pos);
    return s;
}

cls_status cls__direct_host(cls_context *ctx, int n, const float *pos4,
                            const cls_direct_params *dp, const cls_grid *nodes, const float *ga,
                            float *cd)
{
    cls__buf pos = {0}, out = {0};
    cls__volume vol;
    cls_status s = cls__volume_from_dense(ctx, nodes, ga, NULL, NULL, 0, &vol);
    if (s == CLS_OK) s = cls__buf_create(ctx, &pos, (size_t)n * 16, pos4, "positions");
    if (s == CLS_OK) s = cls__buf_create(ctx, &out, (size_t)n * 4, NULL, "direct light");
    if (s == CLS_OK) s = cls__enqueue_direct(ctx, &pos, dp, &vol, &out);
    if (s == CLS_OK) s = cls__buf_read(ctx, &out, cd, (size_t)n * 4);
    cls__buf_release(ctx, &pos);
    cls__buf_release(ctx, &out);
    cls__volume_release(ctx, &vol);
    return s;
}

cls_status cls__march_host(cls_context *ctx, const cls_grid *nodes, const float *ga,
                           const float *gb, const float *gc, const float *table,
                           const cls_march_params *mp, float *out)
{
    cls__buf tab = {0}, fb = {0}, steps = {0};
    cls__volume vol;
    size_t npx = (size_t)mp->width * mp->height, fbb = npx * CLS_CHANNELS * 4;
    cls_status s = cls__volume_from_dense(ctx, nodes, ga, gb, gc, 0, &vol);
    if (s == CLS_OK) s = cls__buf_create(ctx, &tab, CLS_PHASE_TABLE_BYTES, table, "phase table");
    if (s == CLS_OK) s = cls__buf_create(ctx, &fb, fbb, NULL, "framebuffer");
    if (s == CLS_OK) s = cls__buf_create(ctx, &steps, npx * 4, NULL, "march steps");
    if (s == CLS_OK) s = cls__enqueue_march(ctx, &vol, &tab, mp, &fb, &steps);
    if (s == CLS_OK) s = cls__buf_read(ctx, &fb, out, fbb);
    cls__buf *bl[] = {&tab, &fb, &steps};
    for (size_t i = 0; i < 3; ++i)
        cls__buf_release(ctx, bl[i]);
    cls__volume_release(ctx, &vol);
    return s;
}

cls_status cls__struct_layout_device(cls_context *ctx, int *out, int cap, int *count)
{
    enum {
#define CLS_COUNT_ONE(...) +1
        N = 0 CLS_SHARED_STRUCTS(CLS_COUNT_ONE) CLS_SHARED_FIELDS(CLS_COUNT_ONE)
#undef CLS_COUNT_ONE
    };
    if (cap < N)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "struct layout: %d ints needed, %d given", N,
                         cap);
    cls__buf b = {0};
    cls_status s = cls__buf_create(ctx, &b, N * sizeof(int), NULL, "struct layout");
    if (s == CLS_OK)
        s = cls__set_args(ctx, CLS_K_STRUCT_LAYOUT, sizeof(cl_mem), &b.mem, (size_t)0);
    if (s == CLS_OK)
        s = cls__run1d(ctx, CLS_K_STRUCT_LAYOUT, 1, 1);
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &b, out, N * sizeof(int));
    cls__buf_release(ctx, &b);
    *count = s == CLS_OK ? N : 0;
    return s;
}
