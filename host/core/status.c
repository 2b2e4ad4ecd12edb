/* Error reporting: per-thread last message, status and OpenCL error names. */
#ifndef CL_TARGET_OPENCL_VERSION
#define CL_TARGET_OPENCL_VERSION 120
#endif
#include "core/core.h"
#include <CL/cl.h>
#include <stdio.h>

/* Per thread so that concurrent calls on different scenes/contexts do not
 * overwrite each other's message. */
static _Thread_local char g_error[1024];

cls_status cls__fail(cls_status s, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(g_error, sizeof g_error, fmt, ap);
    va_end(ap);
    return s;
}

void cls__clear_error(void) { g_error[0] = '\0'; }

const char *cls_last_error(void) { return g_error; }

/* The header this file was compiled with is the library's version. */
const char *cls_version(void) { return CLS_VERSION; }

const char *cls_status_string(cls_status s)
{
    switch (s) {
    case CLS_OK: return "ok";
    case CLS_ERROR_INVALID_ARGUMENT: return "invalid argument";
    case CLS_ERROR_OUT_OF_MEMORY: return "out of host memory";
    case CLS_ERROR_IO: return "file input/output error";
    case CLS_ERROR_GLTF: return "malformed glTF file";
    case CLS_ERROR_UNSUPPORTED: return "unsupported feature";
    case CLS_ERROR_EMPTY_SCENE: return "empty scene";
    case CLS_ERROR_NO_PLATFORM: return "no OpenCL platform";
    case CLS_ERROR_NO_DEVICE: return "no matching OpenCL device";
    case CLS_ERROR_OPENCL: return "OpenCL error";
    case CLS_ERROR_BUILD_PROGRAM: return "OpenCL program build failed";
    case CLS_ERROR_DEVICE_OUT_OF_MEMORY: return "out of device memory";
    case CLS_ERROR_IMAGE: return "image encoding failed";
    case CLS_STATUS_COUNT: break;
    }
    return "unknown status";
}

const char *cls_cl_error_name(int e)
{
#define E(x) case x: return #x;
    switch (e) {
    E(CL_SUCCESS) E(CL_DEVICE_NOT_FOUND) E(CL_DEVICE_NOT_AVAILABLE)
    E(CL_COMPILER_NOT_AVAILABLE) E(CL_MEM_OBJECT_ALLOCATION_FAILURE)
    E(CL_OUT_OF_RESOURCES) E(CL_OUT_OF_HOST_MEMORY) E(CL_PROFILING_INFO_NOT_AVAILABLE)
    E(CL_MEM_COPY_OVERLAP) E(CL_IMAGE_FORMAT_MISMATCH) E(CL_IMAGE_FORMAT_NOT_SUPPORTED)
    E(CL_BUILD_PROGRAM_FAILURE) E(CL_MAP_FAILURE) E(CL_MISALIGNED_SUB_BUFFER_OFFSET)
    E(CL_EXEC_STATUS_ERROR_FOR_EVENTS_IN_WAIT_LIST) E(CL_COMPILE_PROGRAM_FAILURE)
    E(CL_LINKER_NOT_AVAILABLE) E(CL_LINK_PROGRAM_FAILURE) E(CL_DEVICE_PARTITION_FAILED)
    E(CL_KERNEL_ARG_INFO_NOT_AVAILABLE)
    E(CL_INVALID_VALUE) E(CL_INVALID_DEVICE_TYPE) E(CL_INVALID_PLATFORM)
    E(CL_INVALID_DEVICE) E(CL_INVALID_CONTEXT) E(CL_INVALID_QUEUE_PROPERTIES)
    E(CL_INVALID_COMMAND_QUEUE) E(CL_INVALID_HOST_PTR) E(CL_INVALID_MEM_OBJECT)
    E(CL_INVALID_IMAGE_FORMAT_DESCRIPTOR) E(CL_INVALID_IMAGE_SIZE) E(CL_INVALID_SAMPLER)
    E(CL_INVALID_BINARY) E(CL_INVALID_BUILD_OPTIONS) E(CL_INVALID_PROGRAM)
    E(CL_INVALID_PROGRAM_EXECUTABLE) E(CL_INVALID_KERNEL_NAME)
    E(CL_INVALID_KERNEL_DEFINITION) E(CL_INVALID_KERNEL) E(CL_INVALID_ARG_INDEX)
    E(CL_INVALID_ARG_VALUE) E(CL_INVALID_ARG_SIZE) E(CL_INVALID_KERNEL_ARGS)
    E(CL_INVALID_WORK_DIMENSION) E(CL_INVALID_WORK_GROUP_SIZE) E(CL_INVALID_WORK_ITEM_SIZE)
    E(CL_INVALID_GLOBAL_OFFSET) E(CL_INVALID_EVENT_WAIT_LIST) E(CL_INVALID_EVENT)
    E(CL_INVALID_OPERATION) E(CL_INVALID_GL_OBJECT) E(CL_INVALID_BUFFER_SIZE)
    E(CL_INVALID_MIP_LEVEL) E(CL_INVALID_GLOBAL_WORK_SIZE) E(CL_INVALID_PROPERTY)
    E(CL_INVALID_IMAGE_DESCRIPTOR) E(CL_INVALID_COMPILER_OPTIONS)
    E(CL_INVALID_LINKER_OPTIONS) E(CL_INVALID_DEVICE_PARTITION_COUNT)
    /* Extension codes that ICD loaders and drivers return in practice
     * (values from cl_ext.h / cl_gl.h, spelled out to avoid those headers). */
    case -1000: return "CL_INVALID_GL_SHAREGROUP_REFERENCE_KHR";
    case -1001: return "CL_PLATFORM_NOT_FOUND_KHR";
    case -1057: return "CL_DEVICE_PARTITION_FAILED_EXT";
    case -1058: return "CL_INVALID_PARTITION_COUNT_EXT";
    case -1059: return "CL_INVALID_PARTITION_NAME_EXT";
    }
#undef E
    return "CL_UNKNOWN_ERROR";
}
