/* The OpenCL side of the core: the context object, the list of kernels, device
 * buffers and small checked wrappers. Every layer above launches kernels
 * through these. Private: never installed. */
#ifndef CLS_CORE_CL_H
#define CLS_CORE_CL_H

#include "core/core.h"
#include "cls_shared.h"
#ifndef CL_TARGET_OPENCL_VERSION
#define CL_TARGET_OPENCL_VERSION 120 /* the kernels are OpenCL C 1.2 */
#endif
#include <CL/cl.h>
#ifndef CL_PLATFORM_NOT_FOUND_KHR
#define CL_PLATFORM_NOT_FOUND_KHR -1001 /* cl_khr_icd: the loader found no platform */
#endif

/* The one list of kernels: X(ID, function name in kernels/). It makes the
 * CLS_K_* indices and the names the context looks up after the build. */
#define CLS_KERNELS(X)                                                  \
    X(DIRECT_LIGHT, direct_light)     /* direct.cl    */                \
    X(BIN_CELL_KEYS, bin_cell_keys)   /* binning.cl   */                \
    X(PERMUTE4, permute4)             /* binning.cl   */                \
    X(SCATTER_PASS, scatter_pass)     /* scatter.cl   */                \
    X(FAR_LEAF, far_leaf)             /* farfield.cl  */                \
    X(FAR_UP, far_up)                 /* farfield.cl  */                \
    X(FAR_GATHER, far_gather)         /* farfield.cl  */                \
    X(SCATTER_ORDERS, scatter_orders) /* scatter.cl   */                \
    X(SCATTER_ORDERS_HG, scatter_orders_hg) /* scatter.cl */            \
    X(SCATTER_ORDERS_DIRECT, scatter_orders_direct) /* scatter.cl */    \
    X(SCATTER_ORDERS_HG_DIRECT, scatter_orders_hg_direct) /* scatter.cl */ \
    X(PASS_UPDATE, pass_update)       /* update.cl    */                \
    X(TAIL_UPDATE, tail_update)       /* update.cl    */                \
    X(TAIL_CHECK, tail_check)         /* update.cl    */                \
    X(RESAMPLE_GRID, resample_grid)   /* resample.cl  */                \
    X(FIELD_WRITE, field_write)       /* field.cl     */                \
    X(FIELD_TAU, field_tau)           /* field.cl     */                \
    X(FIELD_SAMPLE, field_sample)     /* field.cl     */                \
    X(MARCH, march)                   /* march.cl     */                \
    X(PATHTRACE, pathtrace)           /* pathtrace.cl */                \
    X(STRUCT_LAYOUT, struct_layout)   /* probe.cl     */

enum {
#define CLS_KERNEL_ENUM(id, name) CLS_K_##id,
    CLS_KERNELS(CLS_KERNEL_ENUM)
#undef CLS_KERNEL_ENUM
    CLS_K_COUNT
};

struct cls_context {
    cl_platform_id platform;
    cl_device_id device;
    cl_context cl;
    cl_command_queue queue;
    cl_program program;
    cl_kernel k[CLS_K_COUNT];
    cl_int last_cl_error;
    char *build_log;
    char device_name[256], platform_name[256];
    cl_ulong max_alloc, global_mem;
    size_t bytes_live, bytes_peak;   /* device bytes allocated through cls__buf */
    /* The phase table last built (physics/phase.c fills these; the context
     * only frees them). */
    char phase_key[1100];            /* the phase spec of the cached table */
    float *phase_table;              /* CLS_PHASE_TABLE_BYTES, built once a spec */
    char phase_note[1400];           /* where it came from (cache or computed, why) */
    /* The cache folder (core/cache.h), chosen at creation; "" = none. */
    char cache_dir[1024];
    /* Tests only: a deliberate fault in the far field's grouping
     * (CLS__FAR_FAULT_*, device/device.h), 0 = none. */
    int far_fault;
};

/* Records a failed OpenCL call (raw code kept in ctx) and returns CLS_ERROR_OPENCL
 * (or CLS_ERROR_DEVICE_OUT_OF_MEMORY for allocation failures). */
cls_status cls__cl_fail(cls_context *ctx, cl_int err, const char *what);
#define CLS_CL_CHECK(ctx, call, what)                                   \
    do {                                                                \
        cl_int _e = (call);                                             \
        if (_e != CL_SUCCESS)                                           \
            return cls__cl_fail((ctx), _e, (what));                     \
    } while (0)

/* A device buffer of `bytes` (refused up front when above the device's limits,
 * with the size in the message); `host` (may be NULL) is copied in. */
typedef struct cls__buf { cl_mem mem; size_t bytes; } cls__buf;
cls_status cls__buf_create(cls_context *ctx, cls__buf *b, size_t bytes, const void *host,
                           const char *what);
void cls__buf_release(cls_context *ctx, cls__buf *b);
cls_status cls__buf_read(cls_context *ctx, const cls__buf *b, void *host, size_t bytes);
cls_status cls__buf_zero(cls_context *ctx, cls__buf *b);
/* Enqueues a copy of the first `bytes` of src into dst. */
cls_status cls__buf_copy(cls_context *ctx, const cls__buf *src, cls__buf *dst, size_t bytes);

/* Sets kernel arguments from (size, pointer) pairs terminated by size 0. */
cls_status cls__set_args(cls_context *ctx, int kernel, ...);
/* Enqueues a 1-D range of n work-items (rounded up to the local size, which is
 * `local` or, when 0, CLS_WG_1D clipped to the kernel's limit). */
cls_status cls__run1d(cls_context *ctx, int kernel, size_t n, size_t local);
cls_status cls__finish(cls_context *ctx);

#endif
