/* OpenCL platform/device choice, program build, and checked wrappers. */
#include "core/cl.h"
#include "core/embedded.h"
#include "core/cache.h"

#include <ctype.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>


static const char *const kernel_names[CLS_K_COUNT] = {
#define CLS_KERNEL_NAME(id, name) #name,
    CLS_KERNELS(CLS_KERNEL_NAME)
#undef CLS_KERNEL_NAME
};

cls_status cls__cl_fail(cls_context *ctx, cl_int err, const char *what)
{
    ctx->last_cl_error = err;
    cls_status s = (err == CL_MEM_OBJECT_ALLOCATION_FAILURE || err == CL_OUT_OF_RESOURCES ||
                    err == CL_OUT_OF_HOST_MEMORY || err == CL_INVALID_BUFFER_SIZE)
                       ? CLS_ERROR_DEVICE_OUT_OF_MEMORY
                       : CLS_ERROR_OPENCL;
    return cls__fail(s, "%s failed on %s: %s (%d)", what, ctx->device_name,
                     cls_cl_error_name(err), (int)err);
}

static int contains_ci(const char *hay, const char *needle)
{
    size_t n = strlen(needle);
    for (; *hay; ++hay) {
        size_t i = 0;
        while (i < n && hay[i] && tolower((unsigned char)hay[i]) == tolower((unsigned char)needle[i]))
            ++i;
        if (i == n)
            return 1;
    }
    return n == 0;
}

/* PoCL, the CPU driver, offers no device when it cannot write its kernel
 * cache: POCL_CACHE_DIR, else $XDG_CACHE_HOME/pocl or $HOME/.cache/pocl. When
 * that folder (or the nearest one that exists above it) is not writable, say
 * so; why stays empty otherwise. */
static void pocl_cache_problem(char *why, size_t cap)
{
    const char *env = getenv("POCL_CACHE_DIR"), *xdg = getenv("XDG_CACHE_HOME"),
               *home = getenv("HOME");
    char dir[1024];
    if (env && *env)
        snprintf(dir, sizeof dir, "%s", env);
    else if (xdg && *xdg)
        snprintf(dir, sizeof dir, "%s/pocl", xdg);
    else if (home && *home)
        snprintf(dir, sizeof dir, "%s/.cache/pocl", home);
    else
        return;
    char probe[1024];
    snprintf(probe, sizeof probe, "%s", dir);
    struct stat st;
    while (stat(probe, &st) != 0) { /* the nearest existing folder decides */
        char *slash = strrchr(probe, '/');
        if (!slash || slash == probe) {
            snprintf(probe, sizeof probe, "%s", slash == probe ? "/" : ".");
            if (stat(probe, &st) != 0)
                return;
            break;
        }
        *slash = '\0';
    }
    if (!S_ISDIR(st.st_mode) || access(probe, W_OK | X_OK) != 0)
        snprintf(why, cap,
                 "; PoCL's kernel cache %s%s cannot be made (%s is %s): set POCL_CACHE_DIR "
                 "to a writable folder",
                 dir, env && *env ? " (POCL_CACHE_DIR)" : "", probe,
                 S_ISDIR(st.st_mode) ? "not writable" : "not a folder");
}

/* "3" -> index 3; anything else -> -1 (a name). */
static int parse_index(const char *s)
{
    if (!s || !*s)
        return -1;
    for (const char *p = s; *p; ++p)
        if (!isdigit((unsigned char)*p))
            return -1;
    return atoi(s);
}

static const char *choice(const char *given, const char *env)
{
    if (given && *given)
        return given;
    const char *e = getenv(env);
    return (e && *e) ? e : NULL;
}

static cls_status pick_device(cls_context *ctx, const char *want_platform, const char *want_device)
{
    cl_uint np = 0;
    cl_int err = clGetPlatformIDs(0, NULL, &np);
    if (err == CL_PLATFORM_NOT_FOUND_KHR || (err == CL_SUCCESS && np == 0)) {
        ctx->last_cl_error = err;
        return cls__fail(CLS_ERROR_NO_PLATFORM,
                         "no OpenCL platform found (%s); install an ICD such as "
                         "pocl-opencl-icd, or check OCL_ICD_VENDORS",
                         cls_cl_error_name(err));
    }
    if (err != CL_SUCCESS)
        return cls__cl_fail(ctx, err, "clGetPlatformIDs");
    cl_platform_id plats[32];
    if (np > 32)
        np = 32;
    CLS_CL_CHECK(ctx, clGetPlatformIDs(np, plats, NULL), "clGetPlatformIDs");

    int pidx = parse_index(want_platform), didx = parse_index(want_device);
    /* "cpu", "gpu" or "accelerator" ask for a kind of device */
    cl_device_type want_type = 0;
    if (want_device) {
        if (!strcasecmp(want_device, "cpu")) want_type = CL_DEVICE_TYPE_CPU;
        else if (!strcasecmp(want_device, "gpu")) want_type = CL_DEVICE_TYPE_GPU;
        else if (!strcasecmp(want_device, "accelerator")) want_type = CL_DEVICE_TYPE_ACCELERATOR;
    }
    int seen = 0, matched_platform = 0;
    char names[1024] = "";
    for (cl_uint p = 0; p < np; ++p) {
        char pname[256] = "";
        clGetPlatformInfo(plats[p], CL_PLATFORM_NAME, sizeof pname, pname, NULL);
        if (want_platform && (pidx >= 0 ? (int)p != pidx : !contains_ci(pname, want_platform)))
            continue;
        matched_platform = 1;
        cl_uint nd = 0;
        if (clGetDeviceIDs(plats[p], CL_DEVICE_TYPE_ALL, 0, NULL, &nd) != CL_SUCCESS || nd == 0)
            continue;
        cl_device_id devs[64];
        if (nd > 64)
            nd = 64;
        clGetDeviceIDs(plats[p], CL_DEVICE_TYPE_ALL, nd, devs, NULL);
        for (cl_uint d = 0; d < nd; ++d, ++seen) {
            char dname[256] = "";
            clGetDeviceInfo(devs[d], CL_DEVICE_NAME, sizeof dname, dname, NULL);
            size_t used = strlen(names);
            snprintf(names + used, sizeof names - used, "%s[%d] %s", used ? ", " : "", seen, dname);
            cl_device_type type = 0;
            clGetDeviceInfo(devs[d], CL_DEVICE_TYPE, sizeof type, &type, NULL);
            int ok = !want_device || (want_type ? (type & want_type) != 0
                                      : didx >= 0 ? seen == didx
                                                  : contains_ci(dname, want_device));
            if (ok && !ctx->device) {
                ctx->platform = plats[p];
                ctx->device = devs[d];
                snprintf(ctx->device_name, sizeof ctx->device_name, "%s", dname);
                snprintf(ctx->platform_name, sizeof ctx->platform_name, "%s", pname);
            }
        }
    }
    if (want_platform && !matched_platform)
        return cls__fail(CLS_ERROR_NO_PLATFORM, "no OpenCL platform matches \"%s\"", want_platform);
    if (!ctx->device) {
        char why[2400] = "";
        if (!seen)
            pocl_cache_problem(why, sizeof why);
        return cls__fail(CLS_ERROR_NO_DEVICE, "no OpenCL device matches \"%s\" (devices: %s)%s",
                         want_device ? want_device : "any", seen ? names : "none", why);
    }
    return CLS_OK;
}

static cls_status build_program(cls_context *ctx, const char *extra)
{
    cl_int err;
    ctx->program = clCreateProgramWithSource(ctx->cl, (cl_uint)cls_kernel_count,
                                             (const char **)cls_kernel_sources,
                                             cls_kernel_lengths, &err);
    CLS_CL_CHECK(ctx, err, "clCreateProgramWithSource");
    /* Strict IEEE maths on purpose: -cl-fast-relaxed-math would make the NaN and
     * division checks in the kernels undefined. */
    char opts[1024];
    snprintf(opts, sizeof opts, "-DCLS_EMBEDDED -cl-std=CL1.2 %s", extra ? extra : "");
    err = clBuildProgram(ctx->program, 1, &ctx->device, opts, NULL, NULL);
    size_t len = 0;
    clGetProgramBuildInfo(ctx->program, ctx->device, CL_PROGRAM_BUILD_LOG, 0, NULL, &len);
    free(ctx->build_log);
    ctx->build_log = calloc(len + 1, 1);
    if (ctx->build_log && len)
        clGetProgramBuildInfo(ctx->program, ctx->device, CL_PROGRAM_BUILD_LOG, len,
                              ctx->build_log, NULL);
    if (err != CL_SUCCESS) {
        ctx->last_cl_error = err;
        return cls__fail(CLS_ERROR_BUILD_PROGRAM,
                         "building the kernels for %s failed: %s (%d); see the build log",
                         ctx->device_name, cls_cl_error_name(err), (int)err);
    }
    for (int i = 0; i < CLS_K_COUNT; ++i) {
        ctx->k[i] = clCreateKernel(ctx->program, kernel_names[i], &err);
        if (err != CL_SUCCESS) {
            char what[96];
            snprintf(what, sizeof what, "clCreateKernel(%s)", kernel_names[i]);
            return cls__cl_fail(ctx, err, what);
        }
    }
    return CLS_OK;
}

cls_status cls_context_create(const cls_context_options *opt, cls_context **out)
{
    cls__clear_error();
    if (!out)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_context_create: out is NULL");
    *out = NULL;
    cls_context_options zero = {0};
    if (!opt)
        opt = &zero;
    cls_context *ctx = calloc(1, sizeof *ctx);
    if (!ctx)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "cls_context_create: out of host memory");
    cls__cache_dir(opt->cache_dir, ctx->cache_dir, sizeof ctx->cache_dir);
    cls_status s = pick_device(ctx, choice(opt->platform, "CLSCATTER_PLATFORM"),
                               choice(opt->device, "CLSCATTER_DEVICE"));
    if (s == CLS_OK) {
        clGetDeviceInfo(ctx->device, CL_DEVICE_MAX_MEM_ALLOC_SIZE, sizeof ctx->max_alloc,
                        &ctx->max_alloc, NULL);
        clGetDeviceInfo(ctx->device, CL_DEVICE_GLOBAL_MEM_SIZE, sizeof ctx->global_mem,
                        &ctx->global_mem, NULL);
        cl_int err;
        cl_context_properties props[] = {CL_CONTEXT_PLATFORM, (cl_context_properties)ctx->platform, 0};
        ctx->cl = clCreateContext(props, 1, &ctx->device, NULL, NULL, &err);
        if (err != CL_SUCCESS)
            s = cls__cl_fail(ctx, err, "clCreateContext");
    }
    if (s == CLS_OK) {
        cl_int err;
        ctx->queue = clCreateCommandQueue(ctx->cl, ctx->device, 0, &err);
        if (err != CL_SUCCESS)
            s = cls__cl_fail(ctx, err, "clCreateCommandQueue");
    }
    if (s == CLS_OK)
        s = build_program(ctx, opt->build_options);
    /* A failed build keeps the context so the caller can read the log. */
    if (s != CLS_OK && s != CLS_ERROR_BUILD_PROGRAM) {
        cls_context_destroy(ctx);
        return s;
    }
    *out = ctx;
    return s;
}

void cls_context_destroy(cls_context *ctx)
{
    if (!ctx)
        return;
    for (int i = 0; i < CLS_K_COUNT; ++i)
        if (ctx->k[i])
            clReleaseKernel(ctx->k[i]);
    if (ctx->program)
        clReleaseProgram(ctx->program);
    if (ctx->queue)
        clReleaseCommandQueue(ctx->queue);
    if (ctx->cl)
        clReleaseContext(ctx->cl);
    free(ctx->build_log);
    free(ctx->phase_table);
    free(ctx);
}



int cls_context_cl_error(const cls_context *ctx) { return ctx ? ctx->last_cl_error : 0; }
const char *cls_context_build_log(const cls_context *ctx)
{
    return ctx && ctx->build_log ? ctx->build_log : "";
}
const char *cls_context_phase_note(const cls_context *ctx)
{
    return ctx ? ctx->phase_note : "";
}
const char *cls_context_device_name(const cls_context *ctx) { return ctx ? ctx->device_name : ""; }
const char *cls_context_platform_name(const cls_context *ctx) { return ctx ? ctx->platform_name : ""; }

cls_status cls__buf_create(cls_context *ctx, cls__buf *b, size_t bytes, const void *host,
                           const char *what)
{
    b->mem = NULL;
    b->bytes = bytes;
    if (bytes == 0)
        bytes = 16; /* OpenCL refuses empty buffers; kernels never read past n */
    if ((ctx->max_alloc && bytes > ctx->max_alloc) ||
        (ctx->global_mem && ctx->bytes_live + bytes > ctx->global_mem))
        return cls__fail(CLS_ERROR_DEVICE_OUT_OF_MEMORY,
                         "%s: %zu bytes do not fit on %s (largest buffer %llu bytes, "
                         "%llu bytes in all, %zu in use)",
                         what, bytes, ctx->device_name, (unsigned long long)ctx->max_alloc,
                         (unsigned long long)ctx->global_mem, ctx->bytes_live);
    cl_int err;
    b->mem = clCreateBuffer(ctx->cl, CL_MEM_READ_WRITE | (host ? CL_MEM_COPY_HOST_PTR : 0), bytes,
                            (void *)host, &err);
    if (err != CL_SUCCESS) {
        b->mem = NULL;
        cls_status s = cls__cl_fail(ctx, err, what);
        if (s == CLS_ERROR_DEVICE_OUT_OF_MEMORY)
            cls__fail(s, "%s: allocating %zu bytes on %s failed: %s", what, bytes, ctx->device_name,
                      cls_cl_error_name(err));
        return s;
    }
    ctx->bytes_live += bytes;
    if (ctx->bytes_live > ctx->bytes_peak)
        ctx->bytes_peak = ctx->bytes_live;
    return CLS_OK;
}

void cls__buf_release(cls_context *ctx, cls__buf *b)
{
    if (b->mem) {
        clReleaseMemObject(b->mem);
        ctx->bytes_live -= b->bytes ? b->bytes : 16;
    }
    b->mem = NULL;
    b->bytes = 0;
}

cls_status cls__buf_read(cls_context *ctx, const cls__buf *b, void *host, size_t bytes)
{
    if (bytes == 0)
        return CLS_OK;
    CLS_CL_CHECK(ctx, clEnqueueReadBuffer(ctx->queue, b->mem, CL_TRUE, 0, bytes, host, 0, NULL, NULL),
                 "clEnqueueReadBuffer");
    return CLS_OK;
}

cls_status cls__buf_zero(cls_context *ctx, cls__buf *b)
{
    size_t bytes = b->bytes ? b->bytes : 16;
    cl_uint zero = 0;
    CLS_CL_CHECK(ctx, clEnqueueFillBuffer(ctx->queue, b->mem, &zero, sizeof zero, 0, bytes & ~(size_t)3,
                                          0, NULL, NULL),
                 "clEnqueueFillBuffer");
    return CLS_OK;
}

cls_status cls__buf_copy(cls_context *ctx, const cls__buf *src, cls__buf *dst, size_t bytes)
{
    CLS_CL_CHECK(ctx, clEnqueueCopyBuffer(ctx->queue, src->mem, dst->mem, 0, 0, bytes, 0, NULL, NULL),
                 "clEnqueueCopyBuffer");
    return CLS_OK;
}

cls_status cls__set_args(cls_context *ctx, int kernel, ...)
{
    va_list ap;
    va_start(ap, kernel);
    for (cl_uint i = 0;; ++i) {
        size_t size = va_arg(ap, size_t);
        if (size == 0)
            break;
        const void *ptr = va_arg(ap, const void *);
        cl_int err = clSetKernelArg(ctx->k[kernel], i, size, ptr);
        if (err != CL_SUCCESS) {
            va_end(ap);
            char what[96];
            snprintf(what, sizeof what, "clSetKernelArg(%s, %u)", kernel_names[kernel], i);
            return cls__cl_fail(ctx, err, what);
        }
    }
    va_end(ap);
    return CLS_OK;
}

cls_status cls__run1d(cls_context *ctx, int kernel, size_t n, size_t local)
{
    if (n == 0)
        return CLS_OK;
    if (local == 0) {
        size_t lim = 0;
        clGetKernelWorkGroupInfo(ctx->k[kernel], ctx->device, CL_KERNEL_WORK_GROUP_SIZE,
                                 sizeof lim, &lim, NULL);
        local = CLS_WG_1D;
        if (lim && lim < local)
            local = lim;
    }
    size_t global = (n + local - 1) / local * local;
    cl_int err = clEnqueueNDRangeKernel(ctx->queue, ctx->k[kernel], 1, NULL, &global, &local, 0,
                                        NULL, NULL);
    if (err != CL_SUCCESS) {
        char what[96];
        snprintf(what, sizeof what, "clEnqueueNDRangeKernel(%s)", kernel_names[kernel]);
        return cls__cl_fail(ctx, err, what);
    }
    return CLS_OK;
}

cls_status cls__finish(cls_context *ctx)
{
    CLS_CL_CHECK(ctx, clFinish(ctx->queue), "clFinish");
    return CLS_OK;
}
