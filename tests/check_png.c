/* cls_check_png FILE.png MIN_LUMINANCE: whether a PNG that cls_image_write
 * made with the default options shows a bright cloud. Pixels that differ from
 * the default background (CLS_DEFAULT_BACKGROUND, sRGB-encoded) are the cloud;
 * it must cover at least 5 % of the image and their mean luminance (Rec. 709
 * weights of the 8-bit sRGB values, 0..1) must reach MIN_LUMINANCE. Prints the
 * figures; exit 0 when both hold, 1 otherwise. For tests/check_consumer.cmake:
 * the consumer builds against the installed library, which has no reader. */
#include "image_read.h"
#include "io/io.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

static double srgb(double x)
{
    return x <= 0.0031308 ? 12.92 * x : 1.055 * pow(x, 1.0 / 2.4) - 0.055;
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: cls_check_png FILE.png MIN_LUMINANCE\n");
        return 2;
    }
    const double min_lum = atof(argv[2]);
    int w, h, nch;
    char names[8][32];
    float *px;
    if (cls__image_read_oiio_for_test(argv[1], &w, &h, &nch, names, 8, &px) != CLS_OK) {
        fprintf(stderr, "cls_check_png: %s\n", cls_last_error());
        return 1;
    }
    if (nch < 3) {
        fprintf(stderr, "cls_check_png: %s: %d channels, expected RGB\n", argv[1], nch);
        free(px);
        return 1;
    }
    const double bg_lin[3] = {CLS_DEFAULT_BACKGROUND};
    double bg[3];
    for (int c = 0; c < 3; ++c)
        bg[c] = round(srgb(bg_lin[c]) * 255.0) / 255.0;
    size_t cloud = 0, n = (size_t)w * (size_t)h;
    double sum = 0;
    for (size_t i = 0; i < n; ++i) {
        const float *p = px + i * (size_t)nch;
        int differs = 0;
        for (int c = 0; c < 3; ++c)
            differs |= fabs(p[c] - bg[c]) > 2.5 / 255.0;
        if (!differs)
            continue;
        ++cloud;
        sum += 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
    }
    free(px);
    const double cover = (double)cloud / (double)n, mean = cloud ? sum / (double)cloud : 0;
    printf("%s: %dx%d, cloud %.1f %% of the pixels, mean luminance %.3f (needed %.3f)\n",
           argv[1], w, h, 100.0 * cover, mean, min_lum);
    if (cover < 0.05) {
        fprintf(stderr, "cls_check_png: %s: the cloud covers %.1f %%, fewer than 5 %%\n",
                argv[1], 100.0 * cover);
        return 1;
    }
    if (!(mean >= min_lum)) {
        fprintf(stderr, "cls_check_png: %s: the cloud is dark: mean luminance %.3f < %.3f\n",
                argv[1], mean, min_lum);
        return 1;
    }
    return 0;
}
