// The tests' image reader on OpenImageIO (image_read.h).
#include "image_read.h"

#include "core/core.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace {

std::string one_line(std::string s)
{
    for (char &c : s)
        if (c == '\n' || c == '\r')
            c = ' ';
    return s.empty() ? std::string("unknown OpenImageIO error") : s;
}

cls_status fail(cls_status s, const char *path, const char *what, const std::string &err)
{
    return cls__fail(s, "%s: %s: %s", path, what, one_line(err).c_str());
}

} // namespace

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
