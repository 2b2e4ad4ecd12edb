/* The image object: allocation and accessors (written by io/image_write.c). */
#include "model/model.h"

#include <stdint.h>
#include <stdlib.h>

/* Far beyond any sensible render; keeps a typo (width 100000) from eating the machine. */
#define CLS_IMAGE_MAX_BYTES ((uint64_t)4 << 30)

cls_status cls_image_create(int width, int height, cls_image **out)
{
    if (!out)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_image_create: out is NULL");
    *out = NULL;
    if (width < 1 || height < 1)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "image size %d x %d: width and height must be >= 1", width, height);
    /* w*h < 2^62 fits; compare before multiplying by the pixel size. */
    const uint64_t px_bytes = CLS_CHANNELS * sizeof(float);
    uint64_t npx = (uint64_t)width * (uint64_t)height;
    if (npx > CLS_IMAGE_MAX_BYTES / px_bytes || npx * px_bytes > SIZE_MAX)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "image size %d x %d needs %.1f GiB (%d channels of float; limit 4 GiB)",
                         width, height, (double)npx * (double)px_bytes / 1073741824.0,
                         (int)CLS_CHANNELS);
    cls_image *img = calloc(1, sizeof *img);
    float *px = calloc((size_t)npx, (size_t)px_bytes);
    if (!img || !px) {
        free(img);
        free(px);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "image %d x %d: cannot allocate %.1f MiB",
                         width, height, (double)(npx * px_bytes) / 1048576.0);
    }
    img->width = width;
    img->height = height;
    img->px = px;
    *out = img;
    return CLS_OK;
}

void cls_image_destroy(cls_image *img)
{
    if (!img)
        return;
    free(img->px);
    free(img);
}

int cls_image_width(const cls_image *img) { return img ? img->width : 0; }
int cls_image_height(const cls_image *img) { return img ? img->height : 0; }
float *cls_image_pixels(cls_image *img) { return img ? img->px : NULL; }
const float *cls_image_pixels_const(const cls_image *img) { return img ? img->px : NULL; }
