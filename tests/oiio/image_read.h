/* The tests' and the benchmark's image reader: OpenImageIO, independent of
 * the library's own writers (libpng, OpenEXR), so a round trip checks them.
 * Not part of the library: only the tests and tools link it. */
#ifndef CLS_IMAGE_READ_H
#define CLS_IMAGE_READ_H

#include "clscatter.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Reads every channel of an image as float, the stored values unchanged (no
 * alpha association), with up to max_names channel names. *pixels is
 * malloc'd: free() it. */
cls_status cls__image_read_oiio_for_test(const char *path, int *w, int *h, int *nch,
                                         char names[][32], int max_names, float **pixels);

#ifdef __cplusplus
}
#endif

#endif
