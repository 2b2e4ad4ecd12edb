/* Device-side stages shared by the solve and the render. */
#ifndef CLS_DEVICE_H
#define CLS_DEVICE_H
#include "cl_util.h"

/* Result of binning n points into a uniform grid: start/count per cell and the
 * point indices in cell order, ascending within each cell. */
typedef struct cls__bins {
    cls_grid grid;
    cls__buf cell, start, count, order;
} cls__bins;

/* A grid of `cell`-sized cells covering [lo, hi] (local frame). Refuses grids
 * of more than max_cells. */
cls_status cls__grid_make(const double lo[3], const double hi[3], double cell, double max_cells,
                          cls_grid *out);
/* Bins the float4 positions of `pos` (n of them). */
cls_status cls__bin(cls_context *ctx, const cls__buf *pos, int n, const cls_grid *g,
                    cls__bins *b);
void cls__bins_release(cls_context *ctx, cls__bins *b);

/* The resampled render grid (nodes of spacing h over the points' bounds,
 * with a margin): A = (D, Cd), B = (Co, R), C = (L, 0). */
typedef struct cls__volume {
    cls_grid nodes;
    cls__buf a, b, c;
} cls__volume;
cls_status cls__resample(cls_context *ctx, const cls__buf *pos, const cls__buf *ci,
                         const cls__buf *cd, const cls__buf *lr, int n, double spacing,
                         const double lo[3], const double hi[3], cls__volume *vol);
void cls__volume_release(cls_context *ctx, cls__volume *v);

/* Local-frame bounds of the points (lo/hi over positions). */
void cls__points_bounds(const cls_points *pts, double lo[3], double hi[3]);
/* Uploads point positions with density as float4 (x, y, z, D). */
cls_status cls__upload_pos(cls_context *ctx, const cls_points *pts, cls__buf *pos);
#endif

/* Enqueues one scattering pass over points in cell order (kernels/scatter.cl). */
cls_status cls__enqueue_scatter(cls_context *ctx, const cls__buf *pos, const cls__buf *lr,
                                const cls__buf *src, const cls__bins *bins,
                                const cls_pass_params *pp, const cls__buf *table, cls__buf *co,
                                cls__buf *lsum, cls__buf *pairs);
/* Enqueues the pass update (kernels/update.cl). It also writes per work-group
 * luminance sums of co (the light the pass adds) and of the new Ci into
 * `sums`, created here on first use (sums->mem NULL). */
cls_status cls__enqueue_update(cls_context *ctx, cls__buf *ci, const cls__buf *co,
                               const cls__buf *lsum, cls__buf *lr, cls__buf *lacc, int n, int mode,
                               cls__buf *sums);
/* The update's work-group size and count for n points. */
cls_status cls__update_groups(cls_context *ctx, int n, size_t *local, size_t *groups);
/* Reads and adds the partial sums: the luminance the pass added and the
 * total after it, over all points. */
cls_status cls__update_sums(cls_context *ctx, int n, cls__buf *sums, double *added, double *total);

/* Enqueues the ray march into fb (CLS_CHANNELS floats a pixel). */
cls_status cls__enqueue_march(cls_context *ctx, const cls_grid *nodes, const cls__buf *a,
                              const cls__buf *b, const cls__buf *c, const cls__buf *table,
                              const cls_march_params *mp, cls__buf *fb);

/* ---- Host-array entry points to single kernels, for the kernel tests and the
 * benchmark. Arrays are float4 a point (or a node), in any order; outputs come
 * back in the same order. */
cls_status cls__scatter_pass_host(cls_context *ctx, int n, const float *pos4, const float *lr4,
                                  const float *c4, const cls_pass_params *pp, double cell,
                                  const float *table, float *co4, float *lsum4, uint32_t *pairs,
                                  double *seconds);
cls_status cls__update_host(cls_context *ctx, int n, float *ci4, const float *co4,
                            const float *lsum4, float *lr4, float *lacc4, int mode);
cls_status cls__bin_host(cls_context *ctx, int n, const float *pos4, const cls_grid *g,
                         uint32_t *cell, uint32_t *start, uint32_t *count, uint32_t *order);
cls_status cls__direct_host(cls_context *ctx, int n, const float *pos4,
                            const cls_direct_params *dp, const cls_grid *nodes, const float *ga,
                            float *cd);
cls_status cls__march_host(cls_context *ctx, const cls_grid *nodes, const float *ga,
                           const float *gb, const float *gc, const float *table,
                           const cls_march_params *mp, float *out);
