/* The device layer: the sparse grids the kernels read (binning cells, the
 * render grid's bricks) and one launch function a kernel. The stages call
 * these and never set kernel arguments themselves. Private: never installed. */
#ifndef CLS_DEVICE_H
#define CLS_DEVICE_H

#include "core/cl.h"
#include "model/model.h"

/* ---- sparse grids (device/sparse.c) */
/* A grid of `cell`-sized cells covering [lo, hi] (local frame), nothing
 * stored yet. Refuses grids of CLS_KEY_AXIS cells or more along an axis. */
cls_status cls__grid_make(const double lo[3], const double hi[3], double cell, cls_grid *out);
/* The 64-bit key of cell (x, y, z) (cls_shared.h) and back. */
uint64_t cls__key3(int64_t x, int64_t y, int64_t z);
void cls__unkey3(uint64_t k, int32_t c[3]);
/* Stable LSD radix sort of idx[0..n) by key[idx[i]] (keys below 2^60). */
cls_status cls__radix_sort(const uint64_t *key, uint32_t *idx, size_t n);
/* An empty hash of at least 2 * entries uint4 slots (*mask = slots - 1; NULL
 * when out of memory or over 2^31 slots), and insertion by linear probing:
 * the layout kernels/grid.cl's hash_find reads. */
uint32_t *cls__hash_new(size_t entries, uint32_t *mask);
void cls__hash_put(uint32_t *tab, uint32_t mask, uint64_t key, uint32_t value);

/* ---- binning (device/bins.c) */
/* Result of binning n points into a sparse grid: the occupied cells in
 * ascending key order (cls_shared.h) with start/count, int4 coordinates and a
 * hash of their keys (grid.ncells of them, grid.hash_mask + 1 slots), and the
 * point indices in cell order, ascending within each cell. Memory is O(n). */
typedef struct cls__bins {
    cls_grid grid;
    cls__buf start, count, coord, hash, order;
    int32_t *coord_host;      /* host copy of coord (4 ints a cell) */
    int n;                    /* the points binned */
} cls__bins;
/* `orders` passes read their sources without tiles where the occupied cells
 * hold at most this many points on average (kernels/scatter.cl,
 * scatter_orders_body): one round of a work-group's destinations. */
#define CLS_SCATTER_DIRECT_POINTS CLS_WG_SCATTER
/* Bins the float4 positions of `pos` (n of them). */
cls_status cls__bin(cls_context *ctx, const cls__buf *pos, int n, const cls_grid *g,
                    cls__bins *b);
void cls__bins_release(cls_context *ctx, cls__bins *b);

/* ---- the far field (device/farfield.c, kernels/farfield.cl) */
#define CLS__FAR_MAX_LEVELS 16
/* Deliberate faults of the grouping, for the tests (cls_context.far_fault):
 * the cell centre instead of the light's centroid, the finest level
 * dropped, no widening of the lobe by the group's spread. */
enum { CLS__FAR_FAULT_NONE = 0, CLS__FAR_FAULT_CENTRE = 1, CLS__FAR_FAULT_DROP_LEVEL = 2,
       CLS__FAR_FAULT_NO_SPREAD = 3, CLS__FAR_FAULT_NO_SPREAD_K = 4 };
/* The pyramid: `levels` levels over the binning grid (level 0 its cells),
 * each level's occupied cells in one concatenated coordinate and sum array
 * (3 float4 a cell), the hashes of levels >= 1 concatenated, and a table of
 * 8 ints a level (offsets, hash mask, cells, bounds). levels 0: no far field. */
typedef struct cls__far {
    int levels, reach;
    size_t cells, level_cells[CLS__FAR_MAX_LEVELS], bytes;
    int lv_host[CLS__FAR_MAX_LEVELS * 8];
    cls__buf coord, hash, lv, agg, count;
} cls__far;
/* The near block's half-width in cells for an opening angle theta. */
int cls__far_reach(double theta);
/* Levels whose groups cover the cutoff rc beyond a near block of `reach`
 * cells of `cell` (0 when the near block already does). */
int cls__far_levels(double rc, double cell, int reach);
cls_status cls__far_build(cls_context *ctx, const cls__bins *bins, int levels, int reach,
                          cls__far *f);
void cls__far_release(cls_context *ctx, cls__far *f);
/* Sums the pyramid from the light src (cell order) and adds the far groups
 * into co and lsum, which scatter_pass wrote. Nothing when f->levels is 0. */
cls_status cls__enqueue_far(cls_context *ctx, const cls__buf *pos, const cls__buf *lr,
                            const cls__buf *src, const cls__bins *bins, const cls_pass_params *pp,
                            const cls__buf *table, cls__far *f, cls__buf *co, cls__buf *lsum);
/* Point-group interactions of the last far gather, over all destinations. */
cls_status cls__far_interactions(cls_context *ctx, const cls__bins *bins, const cls__far *f,
                                 double *total);

/* ---- the render grid (device/volume.c) */
/* The resampled render grid (nodes of spacing h over the points' bounds,
 * with a margin): A = (D, Cd, R), B = (Co), C = (L), all premultiplied by D,
 * stored in bricks of CLS_BRICK^3 nodes: only the bricks with a node within
 * one spacing of a point (nodes.ncells of them). bricks is the hash of brick
 * keys and reach keys (kernels/grid.cl, trilinear; kernels/ray.cl,
 * region_empty); brick_coord lists the bricks' int4 coordinates. Bound: a
 * brick is 8^3 x 48 bytes of nodes; the hash holds it and at most 8 reach keys
 * in a table at most half full, at most 36 slots of 16 bytes (576 bytes, 2.4%
 * of the brick). Nothing is sized by the bounding box: two clouds 1000 units
 * apart cost the bricks of two clouds. */
typedef struct cls__volume {
    cls_grid nodes;
    cls__buf a, b, c, bricks, brick_coord;
    /* lobes 2: the later orders' lobe of the scattered light (resample.cl),
     * D = (D Co, D2 R), E = (D2 L, 0); 0 or 1: one lobe, d and e unused */
    cls__buf d, e;
    int lobes;
    /* The density field (kernels/field.cl): its parameters (fp.on = 0: none)
     * and each node's optical depth towards the sun through it. */
    cls_field_params fp;
    cls__buf tau;
} cls__volume;
/* The points resampled onto the node grid of their spacing over lo..hi, grown
 * by reach spacings: tents of reach spacings (1: the points' own values at
 * the nodes; 2: a smoothing average, kernels/resample.cl). co2 and lr2 (float4
 * a point, or both NULL for one lobe): the later orders' light and (L, R),
 * the first lobe then being Ci - Cd - co2 about lr. */
cls_status cls__resample(cls_context *ctx, const cls__buf *pos, const cls__buf *ci,
                         const cls__buf *cd, const cls__buf *lr, const cls__buf *co2,
                         const cls__buf *lr2, int n, double spacing, const double lo[3],
                         const double hi[3], int reach, cls__volume *vol);
void cls__volume_release(cls_context *ctx, cls__volume *v);
/* The density field of the points (cls_points.sdf; kernels/field.cl) on the
 * resampled grid: the distances into A.w, vol->fp, and with_tau, every stored
 * node's optical depth towards the sun (travel direction sun_dir) in
 * vol->tau (the march's). No field (pts or pts->sdf NULL) or no with_tau:
 * fp.on = 0 or a placeholder tau. */
cls_status cls__field_build(cls_context *ctx, const cls_points *pts, float sigma_e,
                            const double sun_dir[3], int octaves, float last_weight,
                            int with_tau, cls__volume *vol);
/* For tests: a sparse volume from dense host grids over `dense` (nx*ny*nz
 * float4 nodes, x fastest; gb, gc may be NULL), storing the bricks with a
 * nonzero node (all_bricks: every brick, so nothing can be skipped: the dense
 * march); and the dense grids back from a volume (NULL skips one; with two
 * lobes gb's light is the sum of both, B + D). */
cls_status cls__volume_from_dense(cls_context *ctx, const cls_grid *dense, const float *ga,
                                  const float *gb, const float *gc, int all_bricks,
                                  cls__volume *vol);
cls_status cls__volume_read_dense(cls_context *ctx, const cls__volume *vol, float *ga, float *gb,
                                  float *gc);
/* Uploads point positions with density as float4 (x, y, z, D). */
cls_status cls__upload_pos(cls_context *ctx, const cls_points *pts, cls__buf *pos);

/* ---- kernel launches (device/launch.c); each only enqueues */
/* dst[k] = src[order[k]] for float4 arrays (kernels/binning.cl); dst created here. */
cls_status cls__enqueue_permute(cls_context *ctx, const cls__buf *src, const cls__buf *order,
                                int n, cls__buf *dst, const char *what);
/* The direct light of dp->n points towards the sun through vol (kernels/direct.cl). */
cls_status cls__enqueue_direct(cls_context *ctx, const cls__buf *pos, const cls_direct_params *dp,
                               const cls__volume *vol, cls__buf *cd);
/* One scattering pass over points in cell order (kernels/scatter.cl):
 * scatter_pass for `thesis`, scatter_orders(_hg) for `orders`. aux: a float4
 * a point, x the self-cell fraction (physics/medium.h, cls__self_fraction). */
cls_status cls__enqueue_scatter(cls_context *ctx, const cls__buf *pos, const cls__buf *lr,
                                const cls__buf *src, const cls__buf *aux, const cls__bins *bins,
                                const cls_pass_params *pp, const cls__buf *table, cls__buf *co,
                                cls__buf *lsum, cls__buf *pairs);
/* The pass update (kernels/update.cl). It also writes per work-group
 * luminance sums of co (the light the pass adds) and of the new Ci into
 * `sums`, created here on first use (sums->mem NULL). */
cls_status cls__enqueue_update(cls_context *ctx, cls__buf *ci, const cls__buf *co,
                               const cls__buf *lsum, cls__buf *lr, cls__buf *lacc, int n, int mode,
                               cls__buf *sums);
/* Reads and adds the partial sums: the luminance the pass added and the
 * total after it, over all points. Waits for the queue. */
cls_status cls__update_sums(cls_context *ctx, int n, cls__buf *sums, double *added, double *total);
/* The tail of `orders` (kernels/update.cl, tail_update): Ci and lacc get
 * q / (1 - q) times the last order co and its direction sums lsum, q being
 * q_global, or with per_point each point's ratio of co to prev (at most
 * q_max). Writes the partial sums as cls__enqueue_update does (read them
 * with cls__update_sums; sums created on first use). */
cls_status cls__enqueue_tail(cls_context *ctx, cls__buf *ci, const cls__buf *co,
                             const cls__buf *prev, const cls__buf *lsum, cls__buf *lacc, int n,
                             float q_global, int per_point, float q_max, cls__buf *sums);
/* The tail's error estimate (kernels/update.cl, tail_check) for the ratio q
 * after pass_update: *rms and *max of the points' estimated relative errors
 * (sums: as above). Waits for the queue. */
cls_status cls__tail_check(cls_context *ctx, const cls__buf *ci, const cls__buf *co,
                           const cls__buf *prev, int n, float q, cls__buf *sums, double *rms,
                           double *max);
/* The ray march into fb (CLS_CHANNELS floats a pixel); steps gets a uint a
 * pixel: grid samples taken, bit 31 set when the ray met the cloud. */
cls_status cls__enqueue_march(cls_context *ctx, const cls__volume *vol, const cls__buf *table,
                              const cls_march_params *mp, cls__buf *fb, cls__buf *steps);
/* The same for image rows y0 .. y0 + rows - 1 only (y0 a multiple of 8): a
 * long march in bands, with progress between them. */
cls_status cls__enqueue_march_rows(cls_context *ctx, const cls__volume *vol, const cls__buf *table,
                                   const cls_march_params *mp, cls__buf *fb, cls__buf *steps,
                                   int y0, int rows);
/* One launch of the path tracer (kernels/pathtrace.cl): pp->samples samples a
 * pixel added into sum, scattering events into events. */
cls_status cls__enqueue_pathtrace(cls_context *ctx, const cls__volume *vol, const cls__buf *dens,
                                  const cls__buf *table, const cls__buf *cdf,
                                  const cls_march_params *mp, const cls_pt_params *pp,
                                  cls__buf *sum, cls__buf *events);

/* ---- host-array entry points to single kernels, for the kernel tests and the
 * benchmark (device/host_calls.c). Arrays are float4 a point (or a node), in
 * any order; outputs come back in the same order. */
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
/* The device's sizeof and field offsets of the shared structs (kernels/probe.cl):
 * *count ints into out (cap of them). */
cls_status cls__struct_layout_device(cls_context *ctx, int *out, int cap, int *count);
#endif
