/* The OpenCL side of the host: the context object and small checked wrappers. */
#ifndef CLS_CL_UTIL_H
#define CLS_CL_UTIL_H

#include "internal.h"
#include "cls_shared.h"
#ifndef CL_TARGET_OPENCL_VERSION
#define CL_TARGET_OPENCL_VERSION 120 /* the kernels are OpenCL C 1.2 */
#endif
#include <CL/cl.h>
#ifndef CL_PLATFORM_NOT_FOUND_KHR
#define CL_PLATFORM_NOT_FOUND_KHR -1001 /* cl_khr_icd: the loader found no platform */
#endif

enum {
    CLS_K_DIRECT_LIGHT, CLS_K_BIN_CELL_KEYS,
    CLS_K_PERMUTE4,
    CLS_K_SCATTER_PASS, CLS_K_PASS_UPDATE, CLS_K_RESAMPLE_GRID, CLS_K_MARCH, CLS_K_PATHTRACE, CLS_K_COUNT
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
    char phase_key[1100];            /* the phase spec of the cached table */
    float *phase_table;              /* CLS_PHASE_TABLE_BYTES, built once a spec */
};

/* The phase table for ph, built on first use and cached in the context (a
 * table file is read again when its path changes, not when its contents do). */
cls_status cls__context_phase_table(cls_context *ctx, const cls_phase *ph, const float **out);
/* Checks ph and says how the kernels evaluate it (CLS_PHASE_EVAL_*, HG g); the
 * table (cached per context) only when they read it, else *table = NULL. */
cls_status cls__context_phase_setup(cls_context *ctx, const cls_phase *ph, const float **table,
                                     int *eval, float *g);
/* Bytes of the phase-table buffer for a table from cls__context_phase_setup
 * (a small unread one for the analytic path). */
#define CLS__PHASE_BUF_BYTES(table) ((table) ? CLS_PHASE_TABLE_BYTES : (size_t)16)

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

/* Sets kernel arguments from (size, pointer) pairs terminated by size 0. */
cls_status cls__set_args(cls_context *ctx, int kernel, ...);
/* Enqueues a 1-D range of n work-items (rounded up to the local size, which is
 * `local` or, when 0, CLS_WG_1D clipped to the kernel's limit). */
cls_status cls__run1d(cls_context *ctx, int kernel, size_t n, size_t local);
cls_status cls__finish(cls_context *ctx);

#endif
