/* The files the build embeds as C arrays (cmake/EmbedKernels.cmake writes
 * them into the build tree): the kernels, in the order they are compiled, and
 * the default phase table from assets/. */
#ifndef CLS_CORE_EMBEDDED_H
#define CLS_CORE_EMBEDDED_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

extern const char *const cls_kernel_sources[];
extern const size_t cls_kernel_lengths[];
extern const char *const cls_kernel_files[];
extern const int cls_kernel_count;

extern const char *const cls_asset_sources[];
extern const size_t cls_asset_lengths[];

#ifdef __cplusplus
}
#endif
#endif
