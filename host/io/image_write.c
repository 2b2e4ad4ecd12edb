/* cls_image_write: checks, then the EXR (io/image_exr.cpp) or PNG
 * (io/image_png.c) encoder on a temporary name that is renamed over the output when complete. */
#define _POSIX_C_SOURCE 200809L
#include "io/io.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static const char *format_of(const char *path)
{
    if (cls__ends_with_ci(path, ".exr"))
        return "exr";
    if (cls__ends_with_ci(path, ".png"))
        return "png";
    return NULL;
}

cls_status cls_image_write_check(const char *path, const cls_image_write_options *opt)
{
    static const cls_image_write_options defaults;
    cls__clear_error();
    if (!path || !*path)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_image_write: path is NULL or empty");
    if (!format_of(path))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "%s: unknown image extension (use .exr or .png)", path);
    if (!opt)
        opt = &defaults;
    if (!isfinite(opt->exposure) || opt->exposure < 0)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "exposure: %g must be finite and >= 0 (%s)",
                         opt->exposure, path);
    for (int c = 0; c < 3; c++)
        if (!isfinite(opt->background[c]) || opt->background[c] < 0)
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "background[%d]: %g must be finite and >= 0 (%s)", c,
                             opt->background[c], path);
    return CLS_OK;
}

cls_status cls_image_write(const cls_image *img, const char *path,
                           const cls_image_write_options *opt)
{
    static const cls_image_write_options defaults;
    if (!img || !img->px)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_image_write: image is NULL or empty");
    cls_status s = cls_image_write_check(path, opt);
    if (s != CLS_OK)
        return s;
    const char *format = format_of(path);
    if (!opt)
        opt = &defaults;

    /* The renderer must never produce NaN/Inf; this is the last guard before it
     * silently spreads through a compositor. Half floats end at 65504: a
     * brighter value would be written as infinity. Checked before touching the
     * disk, in one pass. */
    const size_t nval = (size_t)img->width * (size_t)img->height * CLS_CHANNELS;
    const float limit = opt->half && !strcmp(format, "exr") ? 65504.0f : INFINITY;
    for (size_t i = 0; i < nval; i++) {
        if (isfinite(img->px[i]) && fabsf(img->px[i]) <= limit)
            continue;
        size_t px = i / CLS_CHANNELS;
        if (!isfinite(img->px[i]))
            return cls__fail(CLS_ERROR_IMAGE, "%s: non-finite pixel at (%zu,%zu) channel %d",
                             path, px % (size_t)img->width, px / (size_t)img->width,
                             (int)(i % CLS_CHANNELS));
        return cls__fail(CLS_ERROR_IMAGE,
                         "%s: pixel (%zu,%zu) channel %d is %g, past the largest half float "
                         "(65504): write a float EXR (half = 0) or a dimmer sun",
                         path, px % (size_t)img->width, px / (size_t)img->width,
                         (int)(i % CLS_CHANNELS), img->px[i]);
    }

    char *tmp = cls__temp_path(path);
    if (!tmp)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
    /* Creating the file ourselves tells a missing or read-only folder (an I/O
     * problem, with errno) apart from an encoder failure. */
    int fd = open(tmp, O_WRONLY | O_CREAT | O_TRUNC, 0666);
    if (fd < 0) {
        int e = errno;
        cls_status s = cls__fail(CLS_ERROR_IO, "%s: cannot create %s: %s", path, tmp,
                                 strerror(e));
        free(tmp);
        return s;
    }
    close(fd);

    s = strcmp(format, "exr") == 0 ? cls__exr_write(img, tmp, opt) : cls__png_write(img, tmp, opt);
    if (s != CLS_OK) {
        char msg[1024];
        snprintf(msg, sizeof msg, "%s", cls_last_error());
        remove(tmp);
        free(tmp);
        return cls__fail(s, "%s: %s", path, msg);
    }
    return cls__commit_temp(tmp, path);
}
