/* Rendered images: allocation, accessors and the safe-write wrapper around the
 * OpenImageIO adapter (host/image_io.cpp). */
#define _POSIX_C_SOURCE 200809L
#include "internal.h"
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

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

/* "dir/name.ext" -> "dir/.name.tmp<pid>.ext": the same folder so that rename() is
 * atomic, hidden so a half-written file is not mistaken for output, and the real
 * extension last so that tools choosing a format by extension still do.
 * Also used by host/ply.c. Returns NULL when out of memory. */
char *cls__temp_path(const char *path)
{
    const char *slash = strrchr(path, '/');
    size_t dir_len = slash ? (size_t)(slash - path + 1) : 0;
    const char *base = path + dir_len;
    const char *dot = strrchr(base, '.');
    if (!dot || dot == base)
        dot = base + strlen(base);
    size_t n = strlen(path) + 40;
    char *t = malloc(n);
    if (t)
        snprintf(t, n, "%.*s.%.*s.tmp%ld%s", (int)dir_len, path, (int)(dot - base), base,
                 (long)getpid(), dot);
    return t;
}

static const char *format_of(const char *path)
{
    if (cls__ends_with_ci(path, ".exr"))
        return "exr";
    if (cls__ends_with_ci(path, ".png"))
        return "png";
    return NULL;
}

cls_status cls_image_write(const cls_image *img, const char *path,
                           const cls_image_write_options *opt)
{
    static const cls_image_write_options defaults;
    if (!img || !img->px || !path || !*path)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_image_write: %s is NULL or empty",
                         !img || !img->px ? "image" : "path");
    const char *format = format_of(path);
    if (!format)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "%s: unknown image extension (use .exr or .png)", path);
    if (!opt)
        opt = &defaults;
    if (!isfinite(opt->exposure) || opt->exposure < 0)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "%s: exposure %g must be >= 0", path,
                         opt->exposure);
    for (int c = 0; c < 3; c++)
        if (!isfinite(opt->background[c]) || opt->background[c] < 0)
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "%s: background[%d] = %g must be finite and >= 0", path, c,
                             opt->background[c]);

    /* The renderer must never produce NaN/Inf; this is the last guard before it
     * silently spreads through a compositor. Checked before touching the disk. */
    const size_t nval = (size_t)img->width * (size_t)img->height * CLS_CHANNELS;
    for (size_t i = 0; i < nval; i++)
        if (!isfinite(img->px[i])) {
            size_t px = i / CLS_CHANNELS;
            return cls__fail(CLS_ERROR_IMAGE, "%s: non-finite pixel at (%zu,%zu) channel %d",
                             path, px % (size_t)img->width, px / (size_t)img->width,
                             (int)(i % CLS_CHANNELS));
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

    cls_status s = cls__image_write_oiio(img, tmp, format, opt);
    if (s != CLS_OK) {
        char msg[1024];
        snprintf(msg, sizeof msg, "%s", cls_last_error());
        remove(tmp);
        free(tmp);
        return cls__fail(s, "%s: %s", path, msg);
    }
    return cls__commit_temp(tmp, path);
}

/* Closes f (fopen'ed on the temporary name tmp, ok = every write succeeded)
 * and commits it over path, or removes it and fails naming `what`. */
cls_status cls__finish_temp(FILE *f, int ok, char *tmp, const char *path, const char *what)
{
    int e = errno;
    if (ferror(f))
        ok = 0;
    if (fclose(f) != 0) {
        e = errno;
        ok = 0;
    }
    if (ok)
        return cls__commit_temp(tmp, path);
    remove(tmp);
    cls_status s = cls__fail(CLS_ERROR_IO, "%s: writing %s failed: %s", what, tmp, strerror(e));
    free(tmp);
    return s;
}

cls_status cls__commit_temp(char *tmp, const char *path)
{
    cls_status s = CLS_OK;
    if (rename(tmp, path) != 0) {
        int e = errno;
        remove(tmp);
        s = cls__fail(CLS_ERROR_IO, "%s: cannot rename %s over it: %s", path, tmp, strerror(e));
    }
    free(tmp);
    return s;
}
