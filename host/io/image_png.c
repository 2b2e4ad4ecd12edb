/* PNG out through libpng: the image tone-mapped (1 - exp(-exposure x)), sRGB
 * encoded, composited over the background or kept with its alpha. libpng
 * rather than OpenImageIO: OIIO's 260 shared libraries took 0.27-0.31 s to
 * load at every start, a quarter of a new view's budget (README, "Layout"). */
#include "io/io.h"

#include <errno.h>
#include <math.h>
#include <png.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The exact piecewise sRGB OETF (IEC 61966-2-1), not a 2.2 gamma. */
static double srgb_encode(double c)
{
    return c <= 0.0031308 ? 12.92 * c : 1.055 * pow(c, 1.0 / 2.4) - 0.055;
}

static double clamp01(double v) { return v < 0 ? 0 : v > 1 ? 1 : v; }
static unsigned char to_u8(double v) { return (unsigned char)floor(clamp01(v) * 255.0 + 0.5); }

/* The 8-bit pixels, nc = 3 (over the background) or 4 (un-premultiplied, with
 * alpha): the premultiplied colour is tone-mapped, so compositing stays "over". */
static void tone_map(const cls_image *img, const cls_image_write_options *opt, int nc,
                     unsigned char *out)
{
    const double exposure = opt->exposure > 0 ? opt->exposure : CLS_DEFAULT_EXPOSURE;
    static const double bg_default[3] = {CLS_DEFAULT_BACKGROUND};
    const double *bg = opt->background;
    if (bg[0] == 0 && bg[1] == 0 && bg[2] == 0)
        bg = bg_default;
    const size_t npx = (size_t)img->width * (size_t)img->height;
    for (size_t i = 0; i < npx; i++) {
        const float *p = img->px + i * CLS_CHANNELS;
        const double a = clamp01(p[CLS_CH_A]);
        unsigned char *o = out + i * (size_t)nc;
        for (int c = 0; c < 3; c++) {
            double y = 1.0 - exp(-exposure * (double)p[CLS_CH_R + c]);
            double v = opt->transparent ? (a > 0 ? y / a : 0.0) : y + (1.0 - a) * bg[c];
            o[c] = to_u8(srgb_encode(clamp01(v)));
        }
        if (opt->transparent)
            o[3] = to_u8(a);
    }
}

typedef struct png_failure {
    jmp_buf jump;
    char msg[256];
} png_failure;

static void on_png_error(png_structp png, png_const_charp msg)
{
    png_failure *f = png_get_error_ptr(png);
    snprintf(f->msg, sizeof f->msg, "%s", msg ? msg : "unknown libpng error");
    longjmp(f->jump, 1);
}

static void on_png_warning(png_structp png, png_const_charp msg) { (void)png, (void)msg; }

/* Everything the longjmp may skip lives in this struct, outside the setjmp's
 * frame, so no local is clobbered. */
typedef struct png_job {
    png_structp png;
    png_infop info;
    FILE *f;
    unsigned char *px;
    png_bytep *rows;
} png_job;

static void png_job_free(png_job *j)
{
    if (j->png)
        png_destroy_write_struct(&j->png, j->info ? &j->info : NULL);
    if (j->f)
        fclose(j->f);
    free(j->rows);
    free(j->px);
}

static cls_status png_encode(png_job *j, png_failure *fail, const cls_image *img, int nc,
                             const char *path)
{
    if (setjmp(fail->jump))
        return cls__fail(CLS_ERROR_IMAGE, "%s: encoding failed: %s", path, fail->msg);
    png_init_io(j->png, j->f);
    png_set_IHDR(j->png, j->info, (png_uint_32)img->width, (png_uint_32)img->height, 8,
                 nc == 4 ? PNG_COLOR_TYPE_RGB_ALPHA : PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    /* sRGB with its gAMA and cHRM fallbacks: what the encoding above is. */
    png_set_sRGB_gAMA_and_cHRM(j->png, j->info, PNG_sRGB_INTENT_PERCEPTUAL);
    png_write_info(j->png, j->info);
    png_write_image(j->png, j->rows);
    png_write_end(j->png, j->info);
    return CLS_OK;
}

cls_status cls__png_write(const cls_image *img, const char *path,
                          const cls_image_write_options *opt)
{
    const int nc = opt->transparent ? 4 : 3;
    const size_t stride = (size_t)img->width * (size_t)nc;
    png_job j = {0};
    png_failure fail;
    j.px = malloc(stride * (size_t)img->height);
    j.rows = malloc((size_t)img->height * sizeof *j.rows);
    if (!j.px || !j.rows) {
        png_job_free(&j);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory while encoding", path);
    }
    tone_map(img, opt, nc, j.px);
    for (int y = 0; y < img->height; y++)
        j.rows[y] = j.px + (size_t)y * stride;

    j.png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &fail, on_png_error, on_png_warning);
    if (j.png)
        j.info = png_create_info_struct(j.png);
    if (!j.png || !j.info) {
        png_job_free(&j);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory while encoding", path);
    }
    j.f = fopen(path, "wb");
    if (!j.f) {
        int e = errno;
        png_job_free(&j);
        return cls__fail(CLS_ERROR_IO, "%s: cannot open for writing: %s", path, strerror(e));
    }
    cls_status s = png_encode(&j, &fail, img, nc, path);
    FILE *f = j.f;
    j.f = NULL;
    png_job_free(&j);
    /* A full disk shows at the last write or at the close. */
    int bad = ferror(f);
    int e = errno;
    if (fclose(f) != 0 && !bad) {
        bad = 1;
        e = errno;
    }
    if (s == CLS_OK && bad)
        s = cls__fail(CLS_ERROR_IO, "%s: writing failed: %s", path, strerror(e));
    return s;
}
