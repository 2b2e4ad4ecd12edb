// OpenImageIO adapter: encodes a cls_image as multi-channel EXR or tone-mapped PNG.
// C++ stays inside this file; nothing may throw past the extern "C" boundary.
#include "io/io.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <new>
#include <string>
#include <vector>

namespace {

// Layer.channel names that Nuke, Blender and OIIO tools group into layers;
// order matches the CLS_CH_* enum.
const char *const k_channel_names[CLS_CHANNELS] = {
    "R",         "G",         "B",         "A",
    "direct.R",  "direct.G",  "direct.B",  "mie.R",     "mie.G",     "mie.B",
    "iso.R",     "iso.G",     "iso.B",     "ambient.R", "ambient.G", "ambient.B"};

// OIIO error text can span lines; cls_last_error() is one line.
std::string one_line(std::string s)
{
    for (char &c : s)
        if (c == '\n' || c == '\r')
            c = ' ';
    while (!s.empty() && s.back() == ' ')
        s.pop_back();
    return s.empty() ? std::string("unknown OpenImageIO error") : s;
}

cls_status fail(cls_status s, const char *path, const char *what, const std::string &err)
{
    return cls__fail(s, "%s: %s: %s", path, what, one_line(err).c_str());
}

// The exact piecewise sRGB OETF (IEC 61966-2-1), not a 2.2 gamma.
double srgb_encode(double c)
{
    return c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
}

unsigned char to_u8(double v)
{
    v = std::min(std::max(v, 0.0), 1.0);
    return (unsigned char)std::floor(v * 255.0 + 0.5);
}

cls_status encode(const char *path, const char *format, const OIIO::ImageSpec &spec,
                  OIIO::TypeDesc data_type, const void *data)
{
    auto out = OIIO::ImageOutput::create(format);
    if (!out)
        return fail(CLS_ERROR_IMAGE, path, "no OpenImageIO writer", OIIO::geterror());
    if (!out->open(path, spec))
        return fail(CLS_ERROR_IO, path, "cannot open for writing", out->geterror());
    if (!out->write_image(data_type, data)) {
        std::string err = out->geterror();
        out->close();
        return fail(CLS_ERROR_IMAGE, path, "encoding failed", err);
    }
    if (!out->close())
        return fail(CLS_ERROR_IMAGE, path, "finishing the file failed", out->geterror());
    return CLS_OK;
}

cls_status write_exr(const cls_image *img, const char *path, const cls_image_write_options *opt)
{
    OIIO::ImageSpec spec(img->width, img->height, CLS_CHANNELS,
                         opt->half ? OIIO::TypeDesc::HALF : OIIO::TypeDesc::FLOAT);
    spec.channelnames.assign(k_channel_names, k_channel_names + CLS_CHANNELS);
    spec.alpha_channel = CLS_CH_A;
    spec.attribute("compression", "zip");
    spec.attribute("oiio:ColorSpace", "Linear");
    // OIIO converts float -> half while writing.
    return encode(path, "exr", spec, OIIO::TypeDesc::FLOAT, img->px);
}

cls_status write_png(const cls_image *img, const char *path, const cls_image_write_options *opt)
{
    const double exposure = opt->exposure > 0 ? opt->exposure : CLS_DEFAULT_EXPOSURE;
    static const double bg_default[3] = {CLS_DEFAULT_BACKGROUND};
    const double *bg = opt->background;
    if (bg[0] == 0 && bg[1] == 0 && bg[2] == 0)
        bg = bg_default;
    const int nc = opt->transparent ? 4 : 3;
    const size_t npx = (size_t)img->width * (size_t)img->height;
    std::vector<unsigned char> buf(npx * (size_t)nc);
    for (size_t i = 0; i < npx; i++) {
        const float *p = img->px + i * CLS_CHANNELS;
        const double a = std::min(std::max((double)p[CLS_CH_A], 0.0), 1.0);
        unsigned char *o = &buf[i * (size_t)nc];
        for (int c = 0; c < 3; c++) {
            // Tone map the premultiplied colour, so that compositing stays "over".
            double y = 1.0 - std::exp(-exposure * (double)p[CLS_CH_R + c]);
            double v = opt->transparent ? (a > 0 ? y / a : 0.0) : y + (1.0 - a) * bg[c];
            o[c] = to_u8(srgb_encode(std::min(std::max(v, 0.0), 1.0)));
        }
        if (opt->transparent)
            o[3] = to_u8(a);
    }
    OIIO::ImageSpec spec(img->width, img->height, nc, OIIO::TypeDesc::UINT8);
    spec.attribute("oiio:ColorSpace", "sRGB");
    if (nc == 4) {
        spec.alpha_channel = 3;
        // Already un-premultiplied: stop OIIO from dividing by alpha a second time.
        spec.attribute("oiio:UnassociatedAlpha", 1);
    }
    return encode(path, "png", spec, OIIO::TypeDesc::UINT8, buf.data());
}

} // namespace

extern "C" cls_status cls__image_write_oiio(const cls_image *img, const char *path,
                                            const char *format,
                                            const cls_image_write_options *opt)
{
    static const cls_image_write_options defaults{};
    if (!img || !img->px || !path || !format)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls__image_write_oiio: NULL argument");
    if (!opt)
        opt = &defaults;
    try {
        if (std::strcmp(format, "exr") == 0)
            return write_exr(img, path, opt);
        if (std::strcmp(format, "png") == 0)
            return write_png(img, path, opt);
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "%s: unknown image format '%s'", path,
                         format);
    } catch (const std::bad_alloc &) {
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory while encoding", path);
    } catch (const std::exception &e) {
        return fail(CLS_ERROR_IMAGE, path, "OpenImageIO exception", e.what());
    } catch (...) {
        return cls__fail(CLS_ERROR_IMAGE, "%s: unknown exception while encoding", path);
    }
}

// For tests only (prototype in tests/test_io.c): reads every channel as float, the
// stored values unchanged (no alpha association). *pixels is malloc'd: free() it.
extern "C" cls_status cls__image_read_oiio_for_test(const char *path, int *w, int *h, int *nch,
                                                    char names[][32], int max_names,
                                                    float **pixels)
{
    *pixels = nullptr;
    try {
        OIIO::ImageSpec config;
        config.attribute("oiio:UnassociatedAlpha", 1);
        auto in = OIIO::ImageInput::open(path, &config);
        if (!in)
            return fail(CLS_ERROR_IO, path, "cannot open", OIIO::geterror());
        const OIIO::ImageSpec &spec = in->spec();
        *w = spec.width;
        *h = spec.height;
        *nch = spec.nchannels;
        for (int c = 0; c < spec.nchannels && c < max_names; c++)
            std::snprintf(names[c], 32, "%s", spec.channel_name(c).c_str());
        size_t n = (size_t)spec.width * (size_t)spec.height * (size_t)spec.nchannels;
        float *p = (float *)std::malloc(std::max<size_t>(n, 1) * sizeof(float));
        if (!p)
            return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
        if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, p)) {
            std::free(p);
            return fail(CLS_ERROR_IMAGE, path, "cannot decode", in->geterror());
        }
        in->close();
        *pixels = p;
        return CLS_OK;
    } catch (...) {
        return cls__fail(CLS_ERROR_IMAGE, "%s: exception while reading", path);
    }
}
