/* Kernel launches: each sets one kernel's arguments and enqueues it. The stages
 * launch kernels only through these. */
#include "device/device.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

cls_status cls__enqueue_scatter(cls_context *ctx, const cls__buf *pos, const cls__buf *lr,
                                const cls__buf *src, const cls__buf *aux, const cls__bins *bins,
                                const cls_pass_params *pp, const cls__buf *table, cls__buf *co,
                                cls__buf *lsum, cls__buf *pairs)
{
    /* `orders` has kernels shaped for vectorising compilers, one a phase
     * evaluation, each with and without source tiles: without where the
     * occupied cells hold at most CLS_SCATTER_DIRECT_POINTS points on average
     * (kernels/scatter.cl, scatter_orders_body); `thesis` keeps the plain one. */
    const int direct = (double)bins->grid.ncells * CLS_SCATTER_DIRECT_POINTS >= (double)bins->n;
    const int hg = pp->phase_eval == CLS_PHASE_EVAL_HG;
    const int k = pp->mode != CLS_MODE_ORDERS ? CLS_K_SCATTER_PASS
                  : hg ? (direct ? CLS_K_SCATTER_ORDERS_HG_DIRECT : CLS_K_SCATTER_ORDERS_HG)
                       : (direct ? CLS_K_SCATTER_ORDERS_DIRECT : CLS_K_SCATTER_ORDERS);
    cls_status s = cls__set_args(ctx, k, sizeof(cl_mem), &pos->mem,
                                 sizeof(cl_mem), &lr->mem, sizeof(cl_mem), &src->mem,
                                 sizeof(cl_mem), &aux->mem,
                                 sizeof(cl_mem), &bins->start.mem, sizeof(cl_mem),
                                 &bins->count.mem, sizeof(cl_mem), &bins->coord.mem,
                                 sizeof(cl_mem), &bins->hash.mem, sizeof(cls_grid), &bins->grid,
                                 sizeof *pp, pp,
                                 sizeof(cl_mem), &table->mem, sizeof(cl_mem), &co->mem,
                                 sizeof(cl_mem), &lsum->mem, sizeof(cl_mem), &pairs->mem, (size_t)0);
    if (s != CLS_OK)
        return s;
    /* One work-group an occupied cell: the group shares the cell's neighbour tiles. */
    size_t local = CLS_WG_SCATTER, global = (size_t)bins->grid.ncells * CLS_WG_SCATTER;
    cl_int err = clEnqueueNDRangeKernel(ctx->queue, ctx->k[k], 1, NULL, &global,
                                        &local, 0, NULL, NULL);
    return err == CL_SUCCESS ? CLS_OK : cls__cl_fail(ctx, err,
                                                       k == CLS_K_SCATTER_PASS
                                                           ? "clEnqueueNDRangeKernel(scatter_pass)"
                                                           : "clEnqueueNDRangeKernel(scatter_orders)");
}

/* The update's work-group size and count for n points (the same for the
 * tail's kernels, whose partial sums cls__update_sums also reads), and the
 * buffer of those sums, made on first use. */
static cls_status update_groups(cls_context *ctx, int n, cls__buf *sums, size_t *local,
                                size_t *groups)
{
    *local = CLS_WG_1D;
    const int kernels[] = {CLS_K_PASS_UPDATE, CLS_K_TAIL_UPDATE, CLS_K_TAIL_CHECK};
    for (int k = 0; k < 3; ++k) {
        size_t lim = 0;
        clGetKernelWorkGroupInfo(ctx->k[kernels[k]], ctx->device, CL_KERNEL_WORK_GROUP_SIZE,
                                 sizeof lim, &lim, NULL);
        if (lim && lim < *local)
            *local = lim;
    }
    *groups = ((size_t)n + *local - 1) / *local;
    if (sums->mem)
        return CLS_OK;
    return cls__buf_create(ctx, sums, (*groups ? *groups : 1) * 8, NULL, "pass light sums");
}

/* The groups' partial sums (x, y) read back: the sums of x and of y, and
 * the largest y. */
static cls_status read_sums(cls_context *ctx, const cls__buf *sums, size_t groups, double *x,
                            double *y, double *y_max)
{
    *x = *y = *y_max = 0;
    float *h = malloc((groups ? groups : 1) * 8);
    if (!h)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "pass light sums: out of host memory");
    cls_status s = cls__buf_read(ctx, sums, h, groups * 8);
    for (size_t g = 0; s == CLS_OK && g < groups; ++g) {
        *x += h[2 * g];
        *y += h[2 * g + 1];
        *y_max = fmax(*y_max, h[2 * g + 1]);
    }
    free(h);
    return s;
}

cls_status cls__enqueue_update(cls_context *ctx, cls__buf *ci, const cls__buf *co,
                               const cls__buf *lsum, cls__buf *lr, cls__buf *lacc, int n, int mode,
                               cls__buf *sums)
{
    size_t local, groups;
    cls_status s = update_groups(ctx, n, sums, &local, &groups);
    if (s == CLS_OK)
        s = cls__set_args(ctx, CLS_K_PASS_UPDATE, sizeof(cl_mem), &ci->mem, sizeof(cl_mem),
                          &co->mem, sizeof(cl_mem), &lsum->mem, sizeof(cl_mem), &lr->mem,
                          sizeof(cl_mem), &lacc->mem, sizeof(int), &n, sizeof(int), &mode,
                          sizeof(cl_mem), &sums->mem, local * 8, (const void *)NULL, (size_t)0);
    return s == CLS_OK ? cls__run1d(ctx, CLS_K_PASS_UPDATE, (size_t)n, local) : s;
}

cls_status cls__update_sums(cls_context *ctx, int n, cls__buf *sums, double *added, double *total)
{
    size_t local, groups;
    double largest;
    *added = *total = 0;
    cls_status s = update_groups(ctx, n, sums, &local, &groups);
    return s == CLS_OK ? read_sums(ctx, sums, groups, added, total, &largest) : s;
}

cls_status cls__enqueue_tail(cls_context *ctx, cls__buf *ci, const cls__buf *co,
                             const cls__buf *prev, const cls__buf *lsum, cls__buf *lacc, int n,
                             float q_global, int per_point, float q_max, cls__buf *sums)
{
    size_t local, groups;
    /* the same groups: cls__update_sums reads them */
    cls_status s = update_groups(ctx, n, sums, &local, &groups);
    if (s == CLS_OK)
        s = cls__set_args(ctx, CLS_K_TAIL_UPDATE, sizeof(cl_mem), &ci->mem, sizeof(cl_mem),
                          &co->mem, sizeof(cl_mem), &prev->mem, sizeof(cl_mem), &lsum->mem,
                          sizeof(cl_mem), &lacc->mem, sizeof(int), &n, sizeof(float), &q_global,
                          sizeof(int), &per_point, sizeof(float), &q_max, sizeof(cl_mem),
                          &sums->mem, local * 8, (const void *)NULL, (size_t)0);
    return s == CLS_OK ? cls__run1d(ctx, CLS_K_TAIL_UPDATE, (size_t)n, local) : s;
}

cls_status cls__tail_check(cls_context *ctx, const cls__buf *ci, const cls__buf *co,
                           const cls__buf *prev, int n, float q, cls__buf *sums, double *rms,
                           double *max)
{
    size_t local, groups;
    *rms = *max = 0;
    cls_status s = update_groups(ctx, n, sums, &local, &groups);
    if (s == CLS_OK)
        s = cls__set_args(ctx, CLS_K_TAIL_CHECK, sizeof(cl_mem), &ci->mem, sizeof(cl_mem),
                          &co->mem, sizeof(cl_mem), &prev->mem, sizeof(int), &n, sizeof(float),
                          &q, sizeof(cl_mem), &sums->mem, local * 8, (const void *)NULL,
                          (size_t)0);
    if (s == CLS_OK)
        s = cls__run1d(ctx, CLS_K_TAIL_CHECK, (size_t)n, local);
    double sq = 0, ysum;
    if (s == CLS_OK)
        s = read_sums(ctx, sums, groups, &sq, &ysum, max);
    *rms = n > 0 ? sqrt(sq / n) : 0;
    return s;
}

cls_status cls__enqueue_permute(cls_context *ctx, const cls__buf *src, const cls__buf *order, int n,
                          cls__buf *dst, const char *what)
{
    cls_status s = cls__buf_create(ctx, dst, (size_t)n * 16, NULL, what);
    if (s == CLS_OK)
        s = cls__set_args(ctx, CLS_K_PERMUTE4, sizeof(cl_mem), &src->mem, sizeof(cl_mem),
                          &order->mem, sizeof(int), &n, sizeof(cl_mem), &dst->mem, (size_t)0);
    if (s == CLS_OK)
        s = cls__run1d(ctx, CLS_K_PERMUTE4, (size_t)n, 0);
    return s;
}

cls_status cls__enqueue_direct(cls_context *ctx, const cls__buf *pos, const cls_direct_params *dp,
                               const cls__volume *vol, cls__buf *cd)
{
    cls_status s = cls__set_args(ctx, CLS_K_DIRECT_LIGHT, sizeof(cl_mem), &pos->mem, sizeof *dp,
                                 dp, sizeof(cls_grid), &vol->nodes, sizeof(cl_mem),
                                 &vol->bricks.mem, sizeof(cl_mem), &vol->a.mem, sizeof vol->fp,
                                 &vol->fp, sizeof(cl_mem), &cd->mem, (size_t)0);
    return s == CLS_OK ? cls__run1d(ctx, CLS_K_DIRECT_LIGHT, (size_t)dp->n, 0) : s;
}

cls_status cls__enqueue_march(cls_context *ctx, const cls__volume *vol, const cls__buf *table,
                              const cls_march_params *mp, cls__buf *fb, cls__buf *steps)
{
    return cls__enqueue_march_rows(ctx, vol, table, mp, fb, steps, 0, (int)mp->height);
}

cls_status cls__enqueue_march_rows(cls_context *ctx, const cls__volume *vol, const cls__buf *table,
                                   const cls_march_params *mp, cls__buf *fb, cls__buf *steps,
                                   int y0, int rows)
{
    /* the grid says whether it holds two lobes; with one, D and E are never
     * read (A stands in) */
    cls_march_params m = *mp;
    m.lobes = vol->lobes == 2 ? 2 : 1;
    const cls__buf *gd = m.lobes == 2 ? &vol->d : &vol->a, *ge = m.lobes == 2 ? &vol->e : &vol->a;
    cls_status s = cls__set_args(ctx, CLS_K_MARCH, sizeof(cls_grid), &vol->nodes, sizeof(cl_mem),
                                 &vol->bricks.mem, sizeof(cl_mem), &vol->a.mem, sizeof(cl_mem),
                                 &vol->b.mem, sizeof(cl_mem), &vol->c.mem, sizeof(cl_mem),
                                 &gd->mem, sizeof(cl_mem), &ge->mem, sizeof(cl_mem),
                                 &table->mem, sizeof m, &m, sizeof vol->fp, &vol->fp,
                                 sizeof(cl_mem), &vol->tau.mem, sizeof(cl_mem), &fb->mem,
                                 sizeof(cl_mem), &steps->mem, (size_t)0);
    if (s != CLS_OK)
        return s;
    /* 8x8 tiles: neighbouring rays read neighbouring grid nodes. */
    size_t local[2] = {8, 8};
    size_t global[2] = {((size_t)mp->width + 7) / 8 * 8, ((size_t)rows + 7) / 8 * 8};
    size_t offset[2] = {0, (size_t)y0};
    cl_int err = clEnqueueNDRangeKernel(ctx->queue, ctx->k[CLS_K_MARCH], 2, offset, global, local,
                                        0, NULL, NULL);
    return err == CL_SUCCESS ? CLS_OK : cls__cl_fail(ctx, err, "clEnqueueNDRangeKernel(march)");
}

cls_status cls__enqueue_pathtrace(cls_context *ctx, const cls__volume *vol, const cls__buf *dens,
                                  const cls__buf *table, const cls__buf *cdf,
                                  const cls_march_params *mp, const cls_pt_params *pp,
                                  cls__buf *sum, cls__buf *events)
{
    /* 8 x 8 tiles of pixels: neighbouring paths walk the same bricks. */
    size_t local[2] = {8, 8};
    size_t global[2] = {((size_t)mp->width + 7) / 8 * 8, ((size_t)mp->height + 7) / 8 * 8};
    cls_status s = cls__set_args(ctx, CLS_K_PATHTRACE, sizeof(cls_grid), &vol->nodes,
                                 sizeof(cl_mem), &vol->bricks.mem, sizeof(cl_mem), &dens->mem,
                                 sizeof(cl_mem), &vol->a.mem, sizeof vol->fp, &vol->fp,
                                 sizeof(cl_mem), &table->mem, sizeof(cl_mem), &cdf->mem,
                                 sizeof *mp, mp, sizeof *pp, pp, sizeof(cl_mem), &sum->mem,
                                 sizeof(cl_mem), &events->mem, (size_t)0);
    if (s != CLS_OK)
        return s;
    cl_int err = clEnqueueNDRangeKernel(ctx->queue, ctx->k[CLS_K_PATHTRACE], 2, NULL, global,
                                        local, 0, NULL, NULL);
    return err == CL_SUCCESS ? CLS_OK : cls__cl_fail(ctx, err, "clEnqueueNDRangeKernel(pathtrace)");
}
