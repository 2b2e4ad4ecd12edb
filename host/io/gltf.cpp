// glTF 2.0 adapter: reads the cloud geometry (plus the first camera and sun) of a
// .gltf/.glb file.
//
// The JSON is parsed with nlohmann/json, and everything the renderer uses is read from
// it directly and strictly: the default scene, its node tree, the meshes those nodes
// instance, their POSITION and index accessors, and the bufferViews and buffers behind
// them. Nothing else is decoded, so an invalid texture, animation or unused accessor
// does not stop a file from loading. tinygltf 2.7 is not used for loading: it parses
// every object eagerly (refusing files over parts we never read) and turns invalid
// optional values into defaults without a word (bufferView.byteOffset -12 becomes 0,
// node.mesh 4294967296 becomes 0), which renders wrong geometry.
//
// Errors (one line, naming the file) for anything wrong in what is read; warnings
// (kept in the scene, see cls_scene_warnings) for what is skipped on the way, and for
// a camera or sun that cannot be used (the renderer's default stands in). Before any
// geometry is decoded, a first walk of the node tree estimates from the JSON the
// memory the load will take, and refuses a file past cls_gltf_options.max_memory.
#include "io/io.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <memory>
#include <new>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <sys/stat.h>

// host/scene.c. Appends one warning line to the scene. (Belongs in internal.h.)

namespace {

using json = nlohmann::json;

// Limits that keep a small hostile file from allocating gigabytes.
const uint64_t kMaxElements = uint64_t(1) << 26;         // vertices or indices of one accessor
const uint64_t kMaxZeroElements = uint64_t(1) << 20;     // an accessor without a bufferView
const size_t kMaxTriangles = size_t(1) << 25;            // world triangles of one file
const size_t kMaxWarnings = 20;
const int kMaxDepth = 1000;                              // node tree

// Memory. A file is refused before any geometry is decoded when the estimate of what
// loading it holds at its peak (the file, the buffers read, the decoded accessors and
// mesh triangles, and every world triangle twice: the loader's copy and the scene's)
// is more than cls_gltf_options.max_memory, by default kDefaultMaxMemory: about a tenth of a
// 24 GB machine, leaving the rest to what follows the load (the points, the grids and,
// on a CPU OpenCL device, the device buffers), and ~14M world triangles, 200 times
// the largest mesh of the test assets.
const uint64_t kDefaultMaxMemory = uint64_t(2) << 30;
const double kSceneTriangleBytes = 9 * sizeof(double);  // a triangle of cls_scene (and of the loader)

// The scene's camera and sun, as the renderer takes them (host/stages/render.c).
const double kMaxFovDeg = 179;                           // yfov in (0, 179) degrees
// A directional light's intensity is an illuminance in lux (KHR_lights_punctual), read
// into the renderer's units: 1 = CLS_SUN_UNIT_LUX (the sun the default exposure shows
// as Blender shows a sun of CLS_SUN_UNIT_LUX / 683 W/m2 at its default exposure).
// Beyond a factor kSaneSun of that either way the image is black or white at the
// default exposure: the load says so, with the exposure that shows it.
constexpr double kSaneSun = 16;
// Colour x intensity, per channel, at most, in the renderer's units. It keeps every
// radiance the float kernels make finite (FLT_MAX is 3e38: phase-function peaks,
// scattering orders and --sun-intensity have 32 orders of magnitude left), and admits
// any physical sun (about 1.2e5 lux at noon is 22 units). It stays below what a render
// takes, so that --sun-intensity has room above a file's sun.
constexpr double kMaxSunRadiance = 1e6;
#ifdef CLS_MAX_RADIANCE
static_assert(kMaxSunRadiance <= CLS_MAX_RADIANCE, "a file's sun must be one a render takes");
#endif

// Thrown inside the adapter, turned into cls__fail at the C boundary.
struct Fail {
    cls_status status;
    std::string msg;
};

[[noreturn]] void fail(std::string msg, cls_status s = CLS_ERROR_GLTF) { throw Fail{s, std::move(msg)}; }

std::string str(uint64_t v) { return std::to_string(v); }

// A value read from the file, for messages: 6 significant digits.
std::string num(double v)
{
    char b[32];
    std::snprintf(b, sizeof b, "%g", v);
    return b;
}

// A value derived from the file's, for messages: 3 significant digits.
std::string approx(double v)
{
    char b[32];
    std::snprintf(b, sizeof b, "%.3g", v);
    return b;
}

std::string num3(const double v[3]) { return "(" + num(v[0]) + ", " + num(v[1]) + ", " + num(v[2]) + ")"; }

// A size in bytes for messages: "4.4 GiB", "64 KiB", "100 bytes".
std::string bytes_text(double b)
{
    static const char *const unit[] = {"KiB", "MiB", "GiB", "TiB", "PiB", "EiB"};
    if (b < 1024)
        return num(std::floor(b)) + " bytes";
    int u = 0;
    for (b /= 1024; b >= 1024 && u < 5; u++)
        b /= 1024;
    char t[48];
    std::snprintf(t, sizeof t, "%.*f %s", b < 10 && b != std::floor(b) ? 1 : 0, b, unit[u]);
    return t;
}

// A count for messages: "812", "32.8M".
std::string count_text(double n)
{
    char t[48];
    if (n < 1e4)
        std::snprintf(t, sizeof t, "%.0f", n);
    else if (n < 1e6)
        std::snprintf(t, sizeof t, "%.1fk", n / 1e3);
    else
        std::snprintf(t, sizeof t, "%.1fM", n / 1e6);
    return t;
}

// A name or value for a message: control characters replaced, long ones shortened.
std::string clip(const std::string &s, size_t max = 60)
{
    std::string r;
    for (size_t i = 0; i < s.size() && r.size() < max; i++)
        r += (unsigned char)s[i] < 0x20 || s[i] == 0x7f ? '?' : s[i];
    if (r.size() < s.size())
        r += "...";
    return r;
}

std::string brief(const json &v) { return clip(v.dump(), 40); }

const char *type_name(const json &v)
{
    switch (v.type()) {
    case json::value_t::null: return "null";
    case json::value_t::object: return "an object";
    case json::value_t::array: return "an array";
    case json::value_t::string: return "a string";
    case json::value_t::boolean: return "a boolean";
    case json::value_t::binary: return "binary";
    case json::value_t::discarded: return "discarded";
    default: return "a number";
    }
}

uint32_t u32(const unsigned char *p) { return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24; }

bool ok_add(uint64_t a, uint64_t b, uint64_t *r) { return !__builtin_add_overflow(a, b, r); }
bool ok_mul(uint64_t a, uint64_t b, uint64_t *r) { return !__builtin_mul_overflow(a, b, r); }

// ---------------------------------------------------------------- strict JSON access

// Property `key` of object o as a non-negative integer; false when absent.
bool get_uint(const json &o, const char *key, uint64_t *out, const std::string &what)
{
    auto it = o.find(key);
    if (it == o.end())
        return false;
    const json &v = *it;
    if (v.is_number_unsigned()) {
        *out = v.get<uint64_t>();
        return true;
    }
    if (v.is_number_integer())
        fail(what + ": " + key + " " + brief(v) + " is negative");
    if (v.is_number_float()) {
        double d = v.get<double>();
        if (d >= 0 && d < 9007199254740992.0 && d == std::floor(d)) {
            *out = uint64_t(d);
            return true;
        }
        fail(what + ": " + key + " " + brief(v) + " is not a non-negative integer");
    }
    fail(what + ": " + key + " is " + type_name(v) + ", not an integer");
}

uint64_t need_uint(const json &o, const char *key, const std::string &what)
{
    uint64_t v;
    if (!get_uint(o, key, &v, what))
        fail(what + ": " + key + " is missing");
    return v;
}

// An optional array property; nullptr when absent.
const json *get_array(const json &o, const char *key, const std::string &what)
{
    auto it = o.find(key);
    if (it == o.end())
        return nullptr;
    if (!it->is_array())
        fail(what + ": " + key + " is " + type_name(*it) + ", not an array");
    return &*it;
}

const json *get_object(const json &o, const char *key, const std::string &what)
{
    auto it = o.find(key);
    if (it == o.end())
        return nullptr;
    if (!it->is_object())
        fail(what + ": " + key + " is " + type_name(*it) + ", not an object");
    return &*it;
}

bool get_string(const json &o, const char *key, std::string *out, const std::string &what)
{
    auto it = o.find(key);
    if (it == o.end())
        return false;
    if (!it->is_string())
        fail(what + ": " + key + " is " + type_name(*it) + ", not a string");
    *out = it->get<std::string>();
    return true;
}

// What a message calls an element: its string "name", else its node's, else `where`.
std::string name_or(const json &o, const json &node, const std::string &where)
{
    for (const json *e : {&o, &node}) {
        auto it = e->find("name");
        if (it != e->end() && it->is_string() && !it->get<std::string>().empty())
            return it->get<std::string>();
    }
    return where;
}

// An optional number property of the object at JSON path `path`; false when absent.
bool get_number(const json &o, const char *key, double *out, const std::string &path)
{
    auto it = o.find(key);
    if (it == o.end())
        return false;
    if (!it->is_number())
        fail(path + "." + key + " is " + type_name(*it) + ", not a number");
    *out = it->get<double>();
    return true;
}

// An optional array of exactly n numbers; false when absent.
bool get_numbers(const json &o, const char *key, size_t n, double *out, const std::string &what)
{
    const json *a = get_array(o, key, what);
    if (!a)
        return false;
    if (a->size() != n)
        fail(what + ": " + key + " has " + str(a->size()) + " values, not " + str(n));
    for (size_t i = 0; i < n; i++) {
        if (!(*a)[i].is_number())
            fail(what + ": " + key + "[" + str(i) + "] is " + type_name((*a)[i]) + ", not a number");
        out[i] = (*a)[i].get<double>();
        if (!std::isfinite(out[i]))
            fail(what + ": " + key + "[" + str(i) + "] is not finite");
    }
    return true;
}

// The name of object o for messages: " 'name'" or "".
std::string label_name(const json &o)
{
    auto it = o.find("name");
    if (it == o.end() || !it->is_string() || it->get_ref<const std::string &>().empty())
        return "";
    return " '" + clip(it->get<std::string>()) + "'";
}

// ---------------------------------------------------------------- files and containers

// Reads at most `limit` bytes of a regular file.
enum class ReadResult { ok, not_found, not_regular, cannot_read, too_large };
ReadResult read_file(const std::string &path, uint64_t limit, std::vector<unsigned char> *out)
{
    struct stat sb;
    if (stat(path.c_str(), &sb) != 0)
        return ReadResult::not_found;
    if (!S_ISREG(sb.st_mode))
        return ReadResult::not_regular;
    if (uint64_t(sb.st_size) > 0xffffffffu && limit > 0xffffffffu)
        return ReadResult::too_large;
    // Never more than the file says it holds: pseudo-files (/proc) report size 0
    // and would otherwise be read up to byteLength (gigabytes).
    limit = std::min<uint64_t>(limit, uint64_t(sb.st_size));
    FILE *f = std::fopen(path.c_str(), "rb");
    if (!f)
        return ReadResult::cannot_read;
    out->clear();
    out->reserve(size_t(limit));  // grown by doubling, a 3 GB buffer would peak at twice that
    unsigned char buf[65536];
    size_t got;
    while (out->size() < limit && (got = std::fread(buf, 1, std::min<uint64_t>(sizeof buf, limit - out->size()), f)) > 0)
        out->insert(out->end(), buf, buf + got);
    bool bad = std::ferror(f);
    std::fclose(f);
    return bad ? ReadResult::cannot_read : ReadResult::ok;
}

struct Warnings {
    std::vector<std::string> list;
    size_t dropped = 0;
    void add(const std::string &w)
    {
        for (const std::string &s : list)
            if (s == w)
                return;
        if (list.size() < kMaxWarnings)
            list.push_back(w);
        else
            dropped++;
    }
};

// Where the JSON and the BIN chunk lie in the file's bytes.
struct Container {
    bool glb = false;
    size_t json_off = 0, json_len = 0;
    bool has_bin = false;
    size_t bin_off = 0, bin_len = 0;
};

const char *chunk_name(uint32_t type)
{
    return type == 0x4E4F534Au ? "JSON" : type == 0x004E4942u ? "BIN" : "unknown";
}

Container parse_container(const std::vector<unsigned char> &b, bool named_glb, Warnings &W)
{
    Container c;
    if (b.empty())
        fail("the file is empty");
    if (b.size() < 4 || std::memcmp(b.data(), "glTF", 4) != 0) {
        size_t i = 0;
        if (b.size() >= 3 && b[0] == 0xEF && b[1] == 0xBB && b[2] == 0xBF)
            i = 3;
        while (i < b.size() && (b[i] == ' ' || b[i] == '\t' || b[i] == '\r' || b[i] == '\n'))
            i++;
        bool text = i < b.size() && (b[i] == '{' || b[i] == '[');
        if (named_glb && !text) {
            char hex[32];
            std::snprintf(hex, sizeof hex, "%02x %02x %02x %02x", b[0], b.size() > 1 ? b[1] : 0,
                          b.size() > 2 ? b[2] : 0, b.size() > 3 ? b[3] : 0);
            fail(std::string("not a GLB file: it starts with ") + (b.size() < 4 ? "fewer than 4 bytes" : hex) +
                 ", not the magic \"glTF\"");
        }
        if (named_glb)
            W.add("the file is named .glb but holds glTF JSON text; read as .gltf");
        c.json_len = b.size();
        return c;
    }
    c.glb = true;
    if (b.size() < 12)
        fail("truncated GLB header (" + str(b.size()) + " bytes; the header has 12)");
    uint32_t version = u32(&b[4]), length = u32(&b[8]);
    if (version == 1)
        fail("GLB version 1 (glTF 1.0) is not supported", CLS_ERROR_UNSUPPORTED);
    if (version != 2)
        fail("invalid GLB version " + str(version) + " (glTF 2.0 uses GLB version 2)");
    if (length > b.size())
        fail("truncated GLB: the header declares " + str(length) + " bytes, the file has " + str(b.size()));
    const std::string hint = length < b.size() ? " (the header declares a total length of " + str(length) +
                                                     ", the file has " + str(b.size()) + " bytes)"
                                               : "";
    if (length < 12)
        fail("the GLB header declares a total length of " + str(length) + ", less than the header itself");
    if (length == 12)
        fail("the GLB has no JSON chunk (it is only a 12-byte header" + std::string(hint.empty() ? ")" : "; " + hint.substr(2)));
    if (length < b.size())
        W.add(str(b.size() - length) + " bytes after the end of the GLB (declared length " + str(length) + ") ignored");
    size_t off = 12;
    for (int k = 0; off < length; k++) {
        if (length - off < 8)
            fail("truncated GLB: chunk " + str(k) + " header at byte " + str(off) + " is cut off" + hint);
        uint32_t clen = u32(&b[off]), type = u32(&b[off + 4]);
        if (clen > length - off - 8)
            fail("GLB chunk " + str(k) + " (" + chunk_name(type) + ") declares " + str(clen) + " bytes, but only " +
                 str(length - off - 8) + " follow" + hint);
        if (k == 0) {
            if (type != 0x4E4F534Au) {
                char t[16];
                std::snprintf(t, sizeof t, "0x%08x", type);
                fail(std::string("the first GLB chunk is ") + chunk_name(type) + " (" + t + "), not JSON");
            }
            if (clen == 0)
                fail("the GLB's JSON chunk is empty");
            c.json_off = off + 8;
            c.json_len = clen;
        } else if (k == 1 && type == 0x004E4942u) {
            c.has_bin = true;
            c.bin_off = off + 8;
            c.bin_len = clen;
        }
        if (clen % 4)
            W.add("GLB chunk " + str(k) + " (" + chunk_name(type) + ") length " + str(clen) +
                  " is not a multiple of 4");
        off += 8 + size_t(clen);
    }
    return c;
}

json parse_json(const std::vector<unsigned char> &b, const Container &c, Warnings &W)
{
    const unsigned char *p = b.data() + c.json_off, *e = p + c.json_len;
    while (e > p && (e[-1] == 0 || e[-1] == ' ' || e[-1] == '\n' || e[-1] == '\r' || e[-1] == '\t'))
        e--;  // GLB padding (spaces; some writers use zeros)
    if (e - p >= 3 && p[0] == 0xEF && p[1] == 0xBB && p[2] == 0xBF) {
        W.add("UTF-8 byte-order mark before the JSON ignored (glTF forbids it)");
        p += 3;
    }
    if (p == e)
        fail("the JSON is empty");
    json j;
    try {
        j = json::parse(p, e);
    } catch (const json::exception &ex) {
        std::string m = ex.what();
        size_t close = m.find("] ");
        if (m.compare(0, 16, "[json.exception.") == 0 && close != std::string::npos)
            m = m.substr(close + 2);
        fail("invalid JSON: " + clip(m, 200));
    }
    if (!j.is_object())
        fail(std::string("the JSON root is ") + type_name(j) + ", not an object");
    return j;
}

// Extensions that change nothing about geometry, so requiring them is harmless.
bool extension_supported(const std::string &e)
{
    static const char *const ok[] = {"KHR_mesh_quantization", "KHR_lights_punctual",
                                     "KHR_texture_transform", "KHR_texture_basisu",
                                     "EXT_texture_webp",      "EXT_texture_avif"};
    for (const char *s : ok)
        if (e == s)
            return true;
    return e.compare(0, 14, "KHR_materials_") == 0;
}

void check_asset(const json &j, Warnings &W)
{
    const json *asset = get_object(j, "asset", "glTF");
    if (!asset)
        fail("no \"asset\" object (every glTF 2.0 file has one)");
    std::string ver;
    if (!get_string(*asset, "version", &ver, "asset"))
        fail("asset.version is missing");
    int major = 0, minor = 0, n = 0;
    if (ver.empty())
        W.add("asset.version is empty; read as 2.0");
    else if (std::sscanf(ver.c_str(), "%d.%d%n", &major, &minor, &n) < 1)
        fail("asset.version \"" + clip(ver) + "\" is not MAJOR.MINOR");
    else if (major != 2)
        fail("glTF " + clip(ver) + " is not supported (only 2.x)", CLS_ERROR_UNSUPPORTED);
    else if (size_t(n) != ver.size())
        W.add("asset.version \"" + clip(ver) + "\" is not of the form MAJOR.MINOR; read as 2.x");
    std::string minv;
    if (get_string(*asset, "minVersion", &minv, "asset") &&
        (std::sscanf(minv.c_str(), "%d.%d", &major, &minor) != 2 || major != 2 || minor != 0))
        fail("asset.minVersion \"" + clip(minv) + "\" is not supported (only 2.0)", CLS_ERROR_UNSUPPORTED);
    if (const json *req = get_array(j, "extensionsRequired", "glTF")) {
        for (const json &e : *req) {
            if (!e.is_string())
                fail("extensionsRequired holds " + std::string(type_name(e)) + ", not an extension name");
            if (!extension_supported(e.get<std::string>()))
                fail("required extension " + clip(e.get<std::string>()) + " is not supported",
                     CLS_ERROR_UNSUPPORTED);
        }
    }
}

int base64_value(unsigned char ch)
{
    if (ch >= 'A' && ch <= 'Z') return ch - 'A';
    if (ch >= 'a' && ch <= 'z') return ch - 'a' + 26;
    if (ch >= '0' && ch <= '9') return ch - '0' + 52;
    if (ch == '+' || ch == '-') return 62;
    if (ch == '/' || ch == '_') return 63;
    return -1;
}

// Decodes "data:[mediatype][;param=value]*;base64,DATA".
std::vector<unsigned char> decode_data_uri(const std::string &uri, const std::string &what)
{
    size_t comma = uri.find(',');
    const std::string shown = "\"" + clip(uri, 48) + "\"";
    if (comma == std::string::npos)
        fail(what + ": malformed data URI " + shown + " (no comma)");
    std::string header = uri.substr(5, comma - 5);
    std::vector<std::string> tok;
    for (size_t a = 0;;) {
        size_t s = header.find(';', a);
        tok.push_back(header.substr(a, s == std::string::npos ? std::string::npos : s - a));
        if (s == std::string::npos)
            break;
        a = s + 1;
    }
    if (tok.size() < 2 || tok.back() != "base64")
        fail(what + ": data URI " + shown + " is not base64-encoded");
    for (size_t i = 1; i + 1 < tok.size(); i++)
        if (tok[i].find('=') == std::string::npos || tok[i].front() == '=')
            fail(what + ": malformed data URI " + shown + " (bad parameter \"" + clip(tok[i], 20) + "\")");
    std::vector<unsigned char> out;
    out.reserve((uri.size() - comma) / 4 * 3);
    uint32_t acc = 0;
    int bits = 0;
    size_t i = comma + 1, end = uri.size();
    while (end > i && uri[end - 1] == '=')
        end--;
    if (uri.size() - end > 2)
        fail(what + ": data URI " + shown + " has too much '=' padding");
    for (; i < end; i++) {
        int v = base64_value((unsigned char)uri[i]);
        if (v < 0)
            fail(what + ": data URI " + shown + " has an invalid base64 character at position " + str(i));
        acc = acc << 6 | uint32_t(v);
        bits += 6;
        if (bits >= 8) {
            bits -= 8;
            out.push_back((unsigned char)(acc >> bits));
        }
    }
    if (bits >= 6)
        fail(what + ": data URI " + shown + " is truncated (a base64 length of 4n+1)");
    return out;
}

// Decodes %XX escapes of a relative URI into a file name.
std::string percent_decode(const std::string &uri, const std::string &what)
{
    std::string r;
    for (size_t i = 0; i < uri.size(); i++) {
        if (uri[i] != '%') {
            r += uri[i];
            continue;
        }
        auto hex = [](char ch) {
            return ch >= '0' && ch <= '9' ? ch - '0' : ch >= 'a' && ch <= 'f' ? ch - 'a' + 10
                                                     : ch >= 'A' && ch <= 'F' ? ch - 'A' + 10 : -1;
        };
        int h = i + 2 < uri.size() ? hex(uri[i + 1]) : -1, l = h >= 0 ? hex(uri[i + 2]) : -1;
        if (h < 0 || l < 0)
            fail(what + ": uri \"" + clip(uri) + "\" has an invalid %-escape");
        r += char(h * 16 + l);
        i += 2;
    }
    if (r.find('\0') != std::string::npos)
        fail(what + ": uri \"" + clip(uri) + "\" decodes to a name with a NUL byte");
    return r;
}

// ---------------------------------------------------------------- the loader

// A mesh instance ready to be added: name and world-space triangles.
struct Instance {
    std::string name;
    std::vector<double> tri;
};

// Column-major 4x4, as glTF stores node.matrix.
using Mat = std::array<double, 16>;
const Mat kIdentity = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

Mat mul(const Mat &a, const Mat &b)
{
    Mat r;
    cls__mat4_mul(a.data(), b.data(), r.data());
    return r;
}

// Linear part applied to a direction, normalised; false if degenerate.
bool direction(const Mat &m, double x, double y, double z, double out[3])
{
    for (int r = 0; r < 3; r++)
        out[r] = m[r] * x + m[4 + r] * y + m[8 + r] * z;
    double n = std::sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2]);
    if (!(n > 0) || !std::isfinite(n))
        return false;
    for (int r = 0; r < 3; r++)
        out[r] /= n;
    return true;
}

enum ComponentType { BYTE = 5120, UNSIGNED_BYTE = 5121, SHORT = 5122, UNSIGNED_SHORT = 5123, UNSIGNED_INT = 5125, FLOAT = 5126 };

int component_size(uint64_t ct)
{
    switch (ct) {
    case BYTE: case UNSIGNED_BYTE: return 1;
    case SHORT: case UNSIGNED_SHORT: return 2;
    case UNSIGNED_INT: case FLOAT: return 4;
    }
    return 0;
}

const char *component_name(uint64_t ct)
{
    switch (ct) {
    case BYTE: return "BYTE";
    case UNSIGNED_BYTE: return "UNSIGNED_BYTE";
    case SHORT: return "SHORT";
    case UNSIGNED_SHORT: return "UNSIGNED_SHORT";
    case 5124: return "INT";
    case UNSIGNED_INT: return "UNSIGNED_INT";
    case FLOAT: return "FLOAT";
    }
    return "unknown";
}

// One component; normalized integers map as the glTF spec says (KHR_mesh_quantization).
double component(const unsigned char *p, uint64_t ct, bool norm)
{
    switch (ct) {
    case BYTE: { int8_t v; std::memcpy(&v, p, 1); return norm ? std::fmax(v / 127.0, -1.0) : v; }
    case UNSIGNED_BYTE: { uint8_t v; std::memcpy(&v, p, 1); return norm ? v / 255.0 : v; }
    case SHORT: { int16_t v; std::memcpy(&v, p, 2); return norm ? std::fmax(v / 32767.0, -1.0) : v; }
    case UNSIGNED_SHORT: { uint16_t v; std::memcpy(&v, p, 2); return norm ? v / 65535.0 : v; }
    case UNSIGNED_INT: { uint32_t v; std::memcpy(&v, p, 4); return v; }
    default: { float v; std::memcpy(&v, p, 4); return v; }
    }
}

const char *mode_name(uint64_t mode)
{
    static const char *const n[] = {"POINTS", "LINES", "LINE_LOOP", "LINE_STRIP",
                                    "TRIANGLES", "TRIANGLE_STRIP", "TRIANGLE_FAN"};
    return mode < 7 ? n[mode] : "unknown";
}

// A decoded accessor: ncomp doubles an element.
struct Decoded {
    std::vector<double> v;
    uint64_t count = 0;
    bool zeros = false;  // no bufferView and no sparse part: every element is zero
};

struct Loader {
    const json &j;
    const std::vector<unsigned char> &bytes;
    const Container &box;
    const std::string &base;  // folder of the file ("" = current)
    Warnings &W;

    std::set<std::string> select;
    bool matched = false;
    // The default rule without --select (several meshes, some marked cloud):
    // marked = some node or mesh is named "*cloud*" or says extras
    // {"clscatter": {"cloud": true}}; then only those become cloud.
    bool marked = false;
    std::vector<std::pair<std::string, std::string>> left_out;  // name, why
    std::vector<char> state;  // per node: 0 unvisited, 1 on the current path, 2 done
    std::map<uint64_t, std::vector<double>> local;  // triangles by mesh index
    std::map<uint64_t, Decoded> positions, indices;  // decoded accessors by index
    struct Buf {
        bool loaded = false;
        std::vector<unsigned char> own;
        const unsigned char *p = nullptr;
        size_t n = 0;
    };
    std::map<uint64_t, Buf> buffers;
    std::vector<Instance> out;
    size_t total_tri = 0;
    size_t instances = 0;          // mesh instances reached (selected), with or without triangles
    std::string empty_reason;      // the first reason a selected mesh gave no triangles
    std::string zeros_note;        // a POSITION accessor without data, for the degenerate message
    int has_camera = 0, has_sun = 0;
    uint64_t camera_node = 0;      // the node of the camera used (has_camera)
    bool camera_decided = false, sun_decided = false;  // the first one reached decides
    cls_camera camera{};
    cls_sun sun{};
    std::string camera_name, sun_name;  // cls_scene_camera_name, cls_scene_sun_name

    // The memory estimate: a first walk of the node tree (estimating = true) that counts
    // what the second will decode, from the JSON alone.
    bool estimating = false;
    bool view_only = false;  // cls_gltf_options.view_only: the camera and the light only
    struct MeshCount {
        double tri = 0;       // triangles of one instance
        uint64_t instances = 0;
    };
    std::map<uint64_t, MeshCount> est_mesh;
    std::set<uint64_t> est_accessors, est_buffers;
    double est_world_tri = 0;
    double est_decoded = 0;   // decoded accessors and mesh-space triangles, bytes
    double est_buffer = 0;    // buffers read into memory besides the file, bytes

    Loader(const json &root, const std::vector<unsigned char> &b, const Container &c, const std::string &dir,
           Warnings &w)
        : j(root), bytes(b), box(c), base(dir), W(w)
    {
    }

    // Element i of top-level array `coll`, which must exist and hold an object there.
    const json &elem(const char *coll, const char *one, uint64_t i, const std::string &ref) const
    {
        const json *a = get_array(j, coll, "glTF");
        size_t n = a ? a->size() : 0;
        if (i >= n)
            fail(ref + ": " + one + " " + str(i) + " out of range (" + str(n) + " " + coll + ")");
        const json &o = (*a)[i];
        if (!o.is_object())
            fail(std::string(coll) + "[" + str(i) + "] is " + type_name(o) + ", not an object");
        return o;
    }

    void note_empty(const std::string &why)
    {
        W.add(why);
        if (empty_reason.empty())
            empty_reason = why;
    }

    // The bytes of buffer bi, loaded on first use.
    const Buf &buffer(uint64_t bi, const std::string &ref)
    {
        const json &b = elem("buffers", "buffer", bi, ref);
        Buf &buf = buffers[bi];
        if (buf.loaded)
            return buf;
        const std::string what = "buffer " + str(bi) + label_name(b);
        uint64_t len = need_uint(b, "byteLength", what);
        if (len == 0)
            fail(what + ": byteLength is 0");
        std::string uri;
        if (!get_string(b, "uri", &uri, what)) {
            if (!box.glb)
                fail(what + " has no uri (in a .gltf every buffer needs one)");
            if (bi != 0)
                fail(what + " has no uri (only buffer 0 of a .glb may use the BIN chunk)");
            if (!box.has_bin)
                fail(what + " refers to the GLB's BIN chunk, but the file has none");
            if (box.bin_len < len)
                fail(what + ": byteLength is " + str(len) + ", but the BIN chunk holds " + str(box.bin_len) + " bytes");
            buf.p = bytes.data() + box.bin_off;
        } else if (uri.compare(0, 5, "data:") == 0) {
            buf.own = decode_data_uri(uri, what);
            if (buf.own.size() < len)
                fail(what + ": the data URI holds " + str(buf.own.size()) + " bytes, but byteLength is " + str(len));
            buf.p = buf.own.data();
        } else {
            if (uri.empty())
                fail(what + ": uri is empty");
            if (uri.find("://") != std::string::npos || uri.compare(0, 2, "//") == 0)
                fail(what + ": uri \"" + clip(uri) + "\" is not a relative file name (nothing is downloaded)");
            std::string name = percent_decode(uri, what);
            // glTF buffer URIs are relative to the file: an absolute path would let a
            // scene read any local file (/proc/self/pagemap, /etc/shadow) as geometry.
            if (name[0] == '/')
                fail(what + ": uri \"" + clip(uri) + "\" is an absolute path (buffers must be relative to the file)");
            std::string file = base.empty() ? name : base + "/" + name;
            switch (read_file(file, len, &buf.own)) {
            case ReadResult::ok: break;
            case ReadResult::not_found: fail(what + ": file '" + clip(name, 120) + "' not found");
            case ReadResult::not_regular: fail(what + ": '" + clip(name, 120) + "' is not a regular file");
            case ReadResult::cannot_read: fail(what + ": cannot read '" + clip(name, 120) + "'");
            case ReadResult::too_large: fail(what + ": '" + clip(name, 120) + "' is larger than 4 GiB", CLS_ERROR_UNSUPPORTED);
            }
            if (buf.own.size() < len)
                fail(what + ": file '" + clip(name, 120) + "' has " + str(buf.own.size()) + " bytes, but byteLength is " +
                     str(len));
            buf.p = buf.own.data();
        }
        buf.n = size_t(len);
        buf.loaded = true;
        return buf;
    }

    struct View {
        const unsigned char *p;
        uint64_t len, stride;  // stride 0: none given
    };

    View view(uint64_t bv, const std::string &ref)
    {
        const json &v = elem("bufferViews", "bufferView", bv, ref);
        const std::string what = ref + ": bufferView " + str(bv);
        uint64_t bi = need_uint(v, "buffer", what), off = 0, len = need_uint(v, "byteLength", what), stride = 0, end;
        get_uint(v, "byteOffset", &off, what);
        if (get_uint(v, "byteStride", &stride, what) && (stride < 4 || stride > 252))
            fail(what + ": byteStride " + str(stride) + " is outside 4..252");
        if (len == 0)
            fail(what + ": byteLength is 0");
        const Buf &b = buffer(bi, what);
        if (!ok_add(off, len, &end) || end > b.n)
            fail(what + " (offset " + str(off) + ", length " + str(len) + ") exceeds buffer " + str(bi) + " (" +
                 str(b.n) + " bytes)");
        return View{b.p + off, len, stride};
    }

    // What every accessor states: componentType, count, type and normalized.
    void accessor_head(const json &a, const std::string &what, uint64_t *ct, uint64_t *n, std::string *type,
                       bool *norm)
    {
        *ct = need_uint(a, "componentType", what);
        *n = need_uint(a, "count", what);
        if (!get_string(a, "type", type, what))
            fail(what + ": type is missing");
        *norm = false;
        if (a.contains("normalized")) {
            if (!a["normalized"].is_boolean())
                fail(what + ": normalized is " + type_name(a["normalized"]) + ", not a boolean");
            *norm = a["normalized"].get<bool>();
        }
    }

    // Decodes accessor ai: POSITION (VEC3) or indices (SCALAR), sparse part applied.
    Decoded read(uint64_t ai, bool is_index, const std::string &ctx)
    {
        const std::string role = ctx + (is_index ? ": indices" : ": POSITION");
        const json &a = elem("accessors", "accessor", ai, role);
        const std::string what = role + " accessor " + str(ai);
        uint64_t ct, n;
        std::string type;
        bool norm;
        accessor_head(a, what, &ct, &n, &type, &norm);
        if (is_index) {
            if (type != "SCALAR" || (ct != UNSIGNED_BYTE && ct != UNSIGNED_SHORT && ct != UNSIGNED_INT))
                fail(what + ": indices must be SCALAR UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT, not " +
                     clip(type, 12) + " " + component_name(ct));
            if (norm)
                fail(what + ": indices must not be normalized");
        } else {
            if (type != "VEC3" || !component_size(ct) || ct == UNSIGNED_INT)
                fail(what + ": POSITION must be VEC3 FLOAT (or, with KHR_mesh_quantization, VEC3 [UNSIGNED_]BYTE/SHORT), not " +
                     clip(type, 12) + " " + component_name(ct));
            if (norm && ct == FLOAT)
                fail(what + ": a FLOAT accessor cannot be normalized");
        }
        const int ncomp = is_index ? 1 : 3;
        const uint64_t csize = uint64_t(component_size(ct)), elem_size = csize * uint64_t(ncomp);
        Decoded d;
        d.count = n;
        uint64_t bv, off = 0;
        const json *sparse = get_object(a, "sparse", what);
        const bool has_view = get_uint(a, "bufferView", &bv, what);
        get_uint(a, "byteOffset", &off, what);
        if (n == 0) {  // nothing to read, but what would be read must still be valid
            if (has_view)
                view(bv, what);
            return d;
        }
        if (n > kMaxElements)
            fail(what + ": count " + str(n) + " is more than " + str(kMaxElements) + " elements", CLS_ERROR_UNSUPPORTED);
        if (has_view) {
            uint64_t span;
            View v = view(bv, what);
            uint64_t stride = v.stride ? v.stride : elem_size;
            if (is_index && v.stride && v.stride != elem_size)
                fail(what + ": bufferView " + str(bv) + " has byteStride " + str(v.stride) +
                     " (index data must be tightly packed)");
            if (stride < elem_size)
                fail(what + ": byteStride " + str(stride) + " is smaller than an element (" + str(elem_size) + " bytes)");
            if (!ok_mul(n - 1, stride, &span) || !ok_add(span, elem_size, &span) || !ok_add(span, off, &span) ||
                span > v.len)
                fail(what + ": " + str(n) + " elements from offset " + str(off) + " need more than the " + str(v.len) +
                     " bytes of bufferView " + str(bv));
            const unsigned char *p = v.p + off;
            d.v.resize(size_t(n) * ncomp);
            for (size_t i = 0; i < n; i++)
                for (int k = 0; k < ncomp; k++)
                    d.v[i * ncomp + k] = component(p + i * stride + k * csize, ct, norm);
        } else {
            // No data: zeros (then sparse). Capped: nothing in the file bounds the count.
            if (a.contains("byteOffset"))
                W.add(what + ": byteOffset without a bufferView ignored");
            if (n > kMaxZeroElements)
                fail(what + ": count " + str(n) + " without a bufferView is more than " + str(kMaxZeroElements),
                     CLS_ERROR_UNSUPPORTED);
            d.v.assign(size_t(n) * ncomp, 0.0);
            d.zeros = !sparse;
        }
        if (sparse) {
            const std::string sw = what + ": sparse";
            uint64_t sc = need_uint(*sparse, "count", sw);
            if (sc > n)
                fail(sw + " count " + str(sc) + " is more than the accessor's count " + str(n));
            const json *si = get_object(*sparse, "indices", sw), *sv = get_object(*sparse, "values", sw);
            if (!si)
                fail(sw + ".indices is missing");
            if (!sv)
                fail(sw + ".values is missing");
            if (sc == 0) {
                W.add(sw + " count is 0 (nothing replaced)");
                return d;
            }
            uint64_t ict = need_uint(*si, "componentType", sw + ".indices");
            if (ict != UNSIGNED_BYTE && ict != UNSIGNED_SHORT && ict != UNSIGNED_INT)
                fail(sw + ".indices componentType " + str(ict) + " (" + component_name(ict) +
                     ") is not UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT");
            uint64_t isz = uint64_t(component_size(ict)), ioff = 0, voff = 0, iend, vend;
            get_uint(*si, "byteOffset", &ioff, sw + ".indices");
            get_uint(*sv, "byteOffset", &voff, sw + ".values");
            View iv = view(need_uint(*si, "bufferView", sw + ".indices"), sw + " indices");
            View vv = view(need_uint(*sv, "bufferView", sw + ".values"), sw + " values");
            if (iv.stride && iv.stride != isz)
                fail(sw + " indices: the bufferView has byteStride " + str(iv.stride) + " (sparse data must be tightly packed)");
            if (vv.stride && vv.stride != elem_size)
                fail(sw + " values: the bufferView has byteStride " + str(vv.stride) + " (sparse data must be tightly packed)");
            if (!ok_add(ioff, sc * isz, &iend) || iend > iv.len)
                fail(sw + " indices: " + str(sc) + " indices from offset " + str(ioff) + " need more than the " +
                     str(iv.len) + " bytes of the bufferView");
            if (!ok_add(voff, sc * elem_size, &vend) || vend > vv.len)
                fail(sw + " values: " + str(sc) + " values from offset " + str(voff) + " need more than the " +
                     str(vv.len) + " bytes of the bufferView");
            for (size_t k = 0; k < sc; k++) {
                double idx = component(iv.p + ioff + k * isz, ict, false);
                if (idx >= double(n))
                    fail(sw + " index " + str(uint64_t(idx)) + " out of range (count " + str(n) + ")");
                for (int c = 0; c < ncomp; c++)
                    d.v[size_t(idx) * ncomp + c] = component(vv.p + voff + k * elem_size + c * csize, ct, norm);
            }
        }
        return d;
    }

    std::string mesh_label(uint64_t mi) const
    {
        const json *a = j.find("meshes") != j.end() && j["meshes"].is_array() ? &j["meshes"] : nullptr;
        return "mesh " + str(mi) + (a && mi < a->size() && (*a)[mi].is_object() ? label_name((*a)[mi]) : "");
    }

    // Triangles of mesh mi in its own space (9 doubles each), decoded once per mesh.
    const std::vector<double> &mesh_triangles(uint64_t mi, const std::string &ref)
    {
        auto it = local.find(mi);
        if (it != local.end())
            return it->second;
        const json &mesh = elem("meshes", "mesh", mi, ref);
        const std::string label = mesh_label(mi);
        std::vector<double> tri;
        const json *prims = get_array(mesh, "primitives", label);
        if (!prims || prims->empty())
            note_empty(label + " has no primitives");
        for (size_t pi = 0; prims && pi < prims->size(); pi++) {
            const std::string ctx = label + " primitive " + str(pi);
            const json &p = (*prims)[pi];
            if (!p.is_object())
                fail(ctx + " is " + type_name(p) + ", not an object");
            uint64_t mode = 4, pos_ai, idx_ai;
            get_uint(p, "mode", &mode, ctx);
            if (mode > 6)
                fail(ctx + ": unknown mode " + str(mode));
            const json *attr = get_object(p, "attributes", ctx);
            if (mode < 4) {
                note_empty(ctx + " is " + mode_name(mode) + " (points and lines enclose no volume): skipped");
                continue;
            }
            if (!attr || !get_uint(*attr, "POSITION", &pos_ai, ctx + ": attributes")) {
                note_empty(ctx + " has no POSITION attribute: skipped");
                continue;
            }
            const json *ext = get_object(p, "extensions", ctx);
            if (ext && ext->contains("KHR_draco_mesh_compression")) {
                const json &acc = elem("accessors", "accessor", pos_ai, ctx + ": POSITION");
                if (!acc.contains("bufferView"))
                    fail(ctx + " is Draco-compressed (KHR_draco_mesh_compression is not supported)",
                         CLS_ERROR_UNSUPPORTED);
                W.add(ctx + ": KHR_draco_mesh_compression ignored; its uncompressed data is read");
            }
            auto pit = positions.find(pos_ai);
            if (pit == positions.end()) {
                Decoded d = read(pos_ai, false, ctx);
                for (size_t i = 0; i < d.v.size(); i++)
                    if (!std::isfinite(d.v[i]))
                        fail(ctx + ": non-finite POSITION at vertex " + str(i / 3) + " (accessor " + str(pos_ai) + ")");
                pit = positions.emplace(pos_ai, std::move(d)).first;
            }
            const Decoded &pos = pit->second;
            const uint64_t nv = pos.count;
            if (nv == 0) {
                note_empty(ctx + ": POSITION accessor " + str(pos_ai) + " has count 0: skipped");
                continue;
            }
            if (pos.zeros && zeros_note.empty())
                zeros_note = ctx + ": POSITION accessor " + str(pos_ai) + " has no bufferView, so every vertex is (0,0,0)";
            // Other attributes are not read; a count that differs from POSITION's is a defect worth a word.
            for (auto at = attr->begin(); at != attr->end(); ++at) {
                const json *accs = get_array(j, "accessors", "glTF");
                if (at.key() == "POSITION" || !at->is_number_unsigned() || !accs || at->get<uint64_t>() >= accs->size())
                    continue;
                const json &o = (*accs)[at->get<uint64_t>()];
                if (o.is_object() && o.contains("count") && o["count"].is_number_unsigned() &&
                    o["count"].get<uint64_t>() != nv)
                    W.add(ctx + ": attribute " + clip(at.key(), 30) + " has " + str(o["count"].get<uint64_t>()) +
                          " elements, POSITION has " + str(nv) + " (only POSITION is read)");
            }
            const std::vector<double> *idx = nullptr;
            std::vector<double> seq;
            uint64_t ni = nv;
            if (get_uint(p, "indices", &idx_ai, ctx)) {
                auto iit = indices.find(idx_ai);
                if (iit == indices.end())
                    iit = indices.emplace(idx_ai, read(idx_ai, true, ctx)).first;
                const Decoded &id = iit->second;
                const json &acc = elem("accessors", "accessor", idx_ai, ctx);
                uint64_t ct = need_uint(acc, "componentType", ctx);
                const double restart = ct == UNSIGNED_BYTE ? 255.0 : ct == UNSIGNED_SHORT ? 65535.0 : 4294967295.0;
                for (size_t i = 0; i < id.v.size(); i++) {
                    if (id.v[i] >= double(nv))
                        fail(ctx + ": index " + str(uint64_t(id.v[i])) + " out of range (" + str(nv) +
                             " vertices) at position " + str(i) + " of accessor " + str(idx_ai));
                    if (id.v[i] == restart)
                        fail(ctx + ": index " + str(uint64_t(restart)) + " at position " + str(i) +
                             " is the primitive-restart value, which glTF forbids");
                }
                if (id.count == 0) {
                    note_empty(ctx + ": indices accessor " + str(idx_ai) + " has count 0: skipped");
                    continue;
                }
                idx = &id.v;
                ni = id.count;
            } else {
                seq.resize(size_t(nv));
                for (size_t i = 0; i < nv; i++)
                    seq[i] = double(i);
                idx = &seq;
            }
            uint64_t nt = mode == 4 ? ni / 3 : ni >= 3 ? ni - 2 : 0;
            if (mode == 4 && ni % 3)
                W.add(ctx + ": " + str(ni) + " vertices do not make whole triangles; the last " + str(ni % 3) + " ignored");
            if (nt == 0) {
                note_empty(ctx + ": " + str(ni) + " vertices make no " + mode_name(mode) + " triangle: skipped");
                continue;
            }
            if (nt > kMaxTriangles - tri.size() / 9)
                fail(label + ": more than " + str(kMaxTriangles) + " triangles", CLS_ERROR_UNSUPPORTED);
            const std::vector<double> &P = pos.v, &I = *idx;
            auto emit = [&](size_t a, size_t b, size_t c) {
                for (size_t k : {a, b, c})
                    for (int d = 0; d < 3; d++)
                        tri.push_back(P[size_t(I[k]) * 3 + d]);
            };
            if (mode == 4)
                for (size_t i = 0; i + 2 < ni; i += 3)
                    emit(i, i + 1, i + 2);
            else if (mode == 5)
                for (size_t i = 0; i + 2 < ni; i++)  // odd triangles swap to keep the winding
                    emit(i, i + 1 + i % 2, i + 2 - i % 2);
            else
                for (size_t i = 1; i + 1 < ni; i++)
                    emit(0, i, i + 1);
        }
        return local[mi] = std::move(tri);
    }

    Mat node_matrix(const json &n, const std::string &what) const
    {
        Mat r;
        double m[16];
        if (get_numbers(n, "matrix", 16, m, what)) {
            if (n.contains("translation") || n.contains("rotation") || n.contains("scale"))
                W.add(what + " has both matrix and translation/rotation/scale; the matrix is used");
            for (int i = 0; i < 16; i++)
                r[i] = m[i];
            return r;
        }
        double t[3] = {0, 0, 0}, s[3] = {1, 1, 1}, q[4] = {0, 0, 0, 1};
        get_numbers(n, "translation", 3, t, what);
        get_numbers(n, "scale", 3, s, what);
        if (get_numbers(n, "rotation", 4, q, what)) {
            double len = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
            if (!(len > 0) || !std::isfinite(len))
                fail(what + ": rotation is not a unit quaternion (length " + std::to_string(len) + ")");
            for (int i = 0; i < 4; i++)  // exporters round; renormalise so rotation never scales
                q[i] /= len;
        }
        const double x = q[0], y = q[1], z = q[2], w = q[3];
        const double R[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)},
                                {2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)},
                                {2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)}};
        r = kIdentity;  // T * R * S
        for (int c = 0; c < 3; c++)
            for (int row = 0; row < 3; row++)
                r[c * 4 + row] = R[row][c] * s[c];
        for (int row = 0; row < 3; row++)
            r[12 + row] = t[row];
        return r;
    }

    // extras.clscatter.cloud of o: 1 true, 0 false, -1 absent (a non-boolean warns).
    int cloud_mark(const json &o, const std::string &what) const
    {
        auto e = o.is_object() ? o.find("extras") : o.end();
        if (e == o.end() || !e->is_object())
            return -1;
        auto c = e->find("clscatter");
        if (c == e->end() || !c->is_object())
            return -1;
        auto v = c->find("cloud");
        if (v == c->end())
            return -1;
        if (!v->is_boolean()) {
            W.add(what + ": extras.clscatter.cloud is " + type_name(*v) + ", not a boolean; ignored");
            return -1;
        }
        return v->get<bool>() ? 1 : 0;
    }

    static bool named_cloud(const std::string &name)
    {
        std::string l = name;
        for (char &ch : l)
            ch = (char)std::tolower((unsigned char)ch);
        return l.find("cloud") != std::string::npos;
    }

    // The mark of a mesh instance: node extras, else mesh extras, else its
    // primitives' materials' extras (any true wins over false); -1 none.
    int instance_mark(const json *node, const json &mesh, uint64_t mi) const
    {
        int m = node ? cloud_mark(*node, "node") : -1;
        if (m < 0)
            m = cloud_mark(mesh, mesh_label(mi));
        if (m >= 0)
            return m;
        auto prims = mesh.find("primitives");
        const json *mats = get_array(j, "materials", "glTF");
        if (prims == mesh.end() || !prims->is_array() || !mats)
            return -1;
        for (const json &p : *prims) {
            auto mat = p.is_object() ? p.find("material") : p.end();
            if (mat == p.end() || !mat->is_number_unsigned() || mat->get<uint64_t>() >= mats->size())
                continue;
            int v = cloud_mark((*mats)[mat->get<uint64_t>()], "material " + str(mat->get<uint64_t>()));
            if (v > m)
                m = v;
        }
        return m;
    }

    // Whether any mesh of the file is marked as cloud (by name or extras; a
    // name does not count where extras say false).
    void find_marks()
    {
        const json *meshes = get_array(j, "meshes", "glTF"), *nodes = get_array(j, "nodes", "glTF");
        auto name_of = [](const json &o) {
            auto nm = o.find("name");
            return nm != o.end() && nm->is_string() ? nm->get<std::string>() : std::string();
        };
        for (size_t mi = 0; meshes && mi < meshes->size() && !marked; mi++) {
            const json &m = (*meshes)[mi];
            if (!m.is_object())
                continue;
            int mark = instance_mark(nullptr, m, mi);
            marked = mark == 1 || (mark < 0 && named_cloud(name_of(m)));
        }
        for (size_t ni = 0; nodes && ni < nodes->size() && !marked; ni++) {
            const json &n = (*nodes)[ni];
            auto mi = n.is_object() ? n.find("mesh") : n.end();
            if (mi == n.end() || !mi->is_number_unsigned() || !meshes || mi->get<uint64_t>() >= meshes->size() ||
                !(*meshes)[mi->get<uint64_t>()].is_object())
                continue;
            int mark = instance_mark(&n, (*meshes)[mi->get<uint64_t>()], mi->get<uint64_t>());
            marked = mark == 1 || (mark < 0 && named_cloud(name_of(n)));
        }
    }

    // ---- the estimate: lenient, since what is malformed is decoded by nobody (the
    // decoding pass says why), so it counts nothing

    const json *at(const char *coll, uint64_t i) const
    {
        auto a = j.find(coll);
        if (a == j.end() || !a->is_array() || i >= a->size() || !(*a)[i].is_object())
            return nullptr;
        return &(*a)[i];
    }

    static bool loose_uint(const json &o, const char *key, uint64_t *out)
    {
        try {
            return get_uint(o, key, out, "");
        } catch (const Fail &) {
            return false;
        }
    }

    // The bytes buffer bi takes when it is read (the GLB's BIN chunk: none, it is part of the file).
    double est_buffer_bytes(uint64_t bi) const
    {
        const json *b = at("buffers", bi);
        uint64_t len;
        if (!b || !loose_uint(*b, "byteLength", &len))
            return 0;
        auto u = b->find("uri");
        if (u == b->end() || !u->is_string())
            return 0;
        const std::string &uri = u->get_ref<const std::string &>();
        if (uri.compare(0, 5, "data:") == 0) {
            size_t comma = uri.find(',');
            return comma == std::string::npos ? 0 : double(uri.size() - comma - 1) * 3 / 4;
        }
        try {
            std::string name = percent_decode(uri, "");
            struct stat sb;
            if (name.empty() || name[0] == '/' || uri.find("://") != std::string::npos ||
                stat((base.empty() ? name : base + "/" + name).c_str(), &sb) != 0 || !S_ISREG(sb.st_mode))
                return 0;
            return double(std::min<uint64_t>(len, uint64_t(sb.st_size)));
        } catch (const Fail &) {
            return 0;
        }
    }

    // Whether bufferView bv holds n elements of esize bytes from byte off (at its
    // byteStride, else packed) inside its buffer, which counts as read.
    bool est_view(uint64_t bv, uint64_t off, uint64_t n, uint64_t esize)
    {
        const json *v = at("bufferViews", bv);
        uint64_t bi, len, voff = 0, stride = 0, blen, end, span;
        if (!v || !loose_uint(*v, "buffer", &bi) || !loose_uint(*v, "byteLength", &len) || !at("buffers", bi))
            return false;
        if (est_buffers.insert(bi).second)
            est_buffer += est_buffer_bytes(bi);
        loose_uint(*v, "byteOffset", &voff);
        loose_uint(*v, "byteStride", &stride);
        if (!loose_uint(*at("buffers", bi), "byteLength", &blen) || !ok_add(voff, len, &end) || end > blen)
            return false;
        if (!stride)
            stride = esize;
        return n == 0 || (ok_mul(n - 1, stride, &span) && ok_add(span, esize, &span) && ok_add(span, off, &span) &&
                          span <= len);
    }

    // The elements decoding will hold of accessor ai (0 where it would refuse it);
    // its decoded doubles count once.
    uint64_t est_accessor(uint64_t ai, bool is_index)
    {
        const json *a = at("accessors", ai);
        uint64_t n, ct, bv, off = 0;
        if (!a || !loose_uint(*a, "count", &n) || !loose_uint(*a, "componentType", &ct) || !component_size(ct) ||
            n > kMaxElements)
            return 0;
        const int ncomp = is_index ? 1 : 3;
        const uint64_t esize = uint64_t(component_size(ct)) * uint64_t(ncomp);
        loose_uint(*a, "byteOffset", &off);
        bool ok = loose_uint(*a, "bufferView", &bv) ? est_view(bv, off, n, esize) : n <= kMaxZeroElements;
        auto sp = a->find("sparse");
        if (sp != a->end() && sp->is_object()) {  // only the buffers it reads
            uint64_t sbv;
            for (const char *part : {"indices", "values"}) {
                auto p = sp->find(part);
                if (p != sp->end() && p->is_object() && loose_uint(*p, "bufferView", &sbv))
                    est_view(sbv, 0, 0, 1);
            }
        }
        if (!ok)
            return 0;
        if (est_accessors.insert(ai * 2 + is_index).second)
            est_decoded += double(n) * ncomp * sizeof(double);
        return n;
    }

    // Triangles of one instance of mesh mi, as mesh_triangles will make them.
    double est_mesh_triangles(uint64_t mi)
    {
        const json *m = at("meshes", mi);
        auto prims = m ? m->find("primitives") : j.end();
        double tri = 0;
        for (size_t pi = 0; m && prims != m->end() && prims->is_array() && pi < prims->size(); pi++) {
            const json &p = (*prims)[pi];
            uint64_t mode = 4, pos, idx;
            if (!p.is_object())
                break;
            loose_uint(p, "mode", &mode);
            auto attr = p.find("attributes");
            if (mode < 4 || mode > 6 || attr == p.end() || !attr->is_object() || !loose_uint(*attr, "POSITION", &pos))
                continue;
            uint64_t ni = est_accessor(pos, false);
            if (ni && loose_uint(p, "indices", &idx))
                ni = est_accessor(idx, true);
            tri += mode == 4 ? double(ni / 3) : ni >= 3 ? double(ni - 2) : 0;
        }
        est_decoded += tri * kSceneTriangleBytes;  // the mesh-space triangles, kept per mesh
        return tri;
    }

    // The memory the estimate comes to: file and buffers, decoded data, and each world
    // triangle twice (the loader's copy and the scene's).
    double est_total(double file_bytes) const
    {
        return file_bytes + est_buffer + est_decoded + est_world_tri * 2 * kSceneTriangleBytes;
    }

    // What the memory goes to, for the message: "32.8M triangles from 1600 instances of mesh 0".
    std::string est_what(double file_bytes) const
    {
        const std::pair<const uint64_t, MeshCount> *top = nullptr;
        for (const auto &m : est_mesh)
            if (!top || m.second.tri * double(m.second.instances) > top->second.tri * double(top->second.instances))
                top = &m;
        std::string r;
        if (top && est_world_tri > 0) {
            const double top_tri = top->second.tri * double(top->second.instances);
            const std::string from = str(top->second.instances) +
                                     (top->second.instances == 1 ? " instance of " : " instances of ") +
                                     mesh_label(top->first);
            r = count_text(est_world_tri) + " triangles" +
                (top_tri >= est_world_tri ? " from " + from : ", " + count_text(top_tri) + " of them from " + from);
        }
        const double data = file_bytes + est_buffer;
        if (data >= 0.1 * est_total(file_bytes) || r.empty())
            r += (r.empty() ? "" : ", and ") + bytes_text(data) + " of file and buffer data";
        return r;
    }

    // Adds mesh mi placed by world matrix w (from node `what`) when the selection takes it.
    void instance(uint64_t mi, const Mat &w, const std::string &node_name, bool selected, const std::string &what,
                  const json *node = nullptr)
    {
        const json &mesh = elem("meshes", "mesh", mi, what);
        std::string mname;
        get_string(mesh, "name", &mname, mesh_label(mi));
        const std::string shown = !mname.empty() ? mname : !node_name.empty() ? node_name : "mesh" + str(mi);
        if (!select.empty() && !selected && !select.count(mname)) {
            left_out.emplace_back(shown, "not in the selection (select)");
            return;
        }
        if (select.empty()) {  // the default rule: only what is cloud (nothing decoded otherwise)
            int mark = instance_mark(node, mesh, mi);
            if (mark == 0) {
                left_out.emplace_back(shown, "extras clscatter.cloud is false");
                return;
            }
            if (mark < 0 && marked && !named_cloud(mname) && !named_cloud(node_name)) {
                left_out.emplace_back(shown, "not named cloud (other meshes of the file are marked cloud)");
                return;
            }
        }
        matched = true;
        instances++;
        if (estimating) {
            auto it = est_mesh.find(mi);
            if (it == est_mesh.end()) {
                MeshCount c;
                c.tri = est_mesh_triangles(mi);
                it = est_mesh.emplace(mi, c).first;
            }
            it->second.instances++;
            est_world_tri += it->second.tri;
            return;
        }
        const std::vector<double> &t = mesh_triangles(mi, what);
        if (t.size() / 9 > kMaxTriangles - total_tri)
            fail("more than " + str(kMaxTriangles) + " triangles (mesh instances included)", CLS_ERROR_UNSUPPORTED);
        Instance inst;
        inst.name = !mname.empty() ? mname : !node_name.empty() ? node_name : "mesh" + str(mi);
        inst.tri.resize(t.size());
        for (size_t i = 0; i < t.size(); i += 3)
            for (int r = 0; r < 3; r++) {
                double v = w[r] * t[i] + w[4 + r] * t[i + 1] + w[8 + r] * t[i + 2] + w[12 + r];
                if (!std::isfinite(v))
                    fail(mesh_label(mi) + ": non-finite world position (transform of " + what + ")");
                inst.tri[i + r] = v;
            }
        total_tri += t.size() / 9;
        if (!inst.tri.empty())
            out.push_back(std::move(inst));
    }

    // ---- the camera's animation (cls_scene_camera_at): the channels of the first
    // animation that moves the camera's node or one of its ancestors. Read after the
    // scene's walk, strictly; a fault in it drops the animation with a warning
    // (the still camera stays), so that a shot is refused, never rendered still.

    struct AnimChannel {
        size_t node;  // index in the path
        int path, interp;
        std::vector<double> time, value;
    };
    struct CameraAnim {
        bool has = false;
        std::vector<cls__anim_node> nodes;
        std::vector<AnimChannel> chans;
        double t_start = 0, t_end = 0;
        std::string source;
    };

    // An animation accessor: ncomp FLOAT components an element (rotations may be
    // normalized [UNSIGNED_]BYTE/SHORT, as the glTF specification allows), no sparse part.
    std::vector<double> anim_accessor(uint64_t ai, const std::string &role, int ncomp, bool rotation, uint64_t *count)
    {
        const json &a = elem("accessors", "accessor", ai, role);
        const std::string what = role + " accessor " + str(ai);
        const char *want = ncomp == 1 ? "SCALAR" : ncomp == 3 ? "VEC3" : "VEC4";
        uint64_t ct, n, bv, off = 0;
        std::string type;
        bool norm;
        accessor_head(a, what, &ct, &n, &type, &norm);
        const bool int_ok = rotation && norm && ct != FLOAT && ct != UNSIGNED_INT && component_size(ct);
        if (type != want || (ct != FLOAT && !int_ok) || (ct == FLOAT && norm))
            fail(what + " must be " + want + " FLOAT" + (rotation ? " (or normalized [UNSIGNED_]BYTE/SHORT)" : "") +
                 ", not " + clip(type, 12) + " " + component_name(ct) + (norm ? " normalized" : ""));
        if (a.contains("sparse"))
            fail(what + " is sparse (not supported for animation data)", CLS_ERROR_UNSUPPORTED);
        if (!get_uint(a, "bufferView", &bv, what))
            fail(what + " has no bufferView (no keyframe data)");
        get_uint(a, "byteOffset", &off, what);
        if (n == 0)
            fail(what + ": count is 0");
        if (n > kMaxElements)
            fail(what + ": count " + str(n) + " is more than " + str(kMaxElements) + " elements", CLS_ERROR_UNSUPPORTED);
        const uint64_t csize = uint64_t(component_size(ct)), esize = csize * uint64_t(ncomp);
        View v = view(bv, what);
        uint64_t stride = v.stride ? v.stride : esize, span;
        if (stride < esize)
            fail(what + ": byteStride " + str(stride) + " is smaller than an element (" + str(esize) + " bytes)");
        if (!ok_mul(n - 1, stride, &span) || !ok_add(span, esize, &span) || !ok_add(span, off, &span) || span > v.len)
            fail(what + ": " + str(n) + " elements from offset " + str(off) + " need more than the " + str(v.len) +
                 " bytes of bufferView " + str(bv));
        std::vector<double> out(size_t(n) * ncomp);
        for (size_t i = 0; i < n; i++)
            for (int k = 0; k < ncomp; k++) {
                out[i * ncomp + k] = component(v.p + off + i * stride + k * csize, ct, norm);
                if (!std::isfinite(out[i * ncomp + k]))
                    fail(what + ": element " + str(i) + " is not finite");
            }
        *count = n;
        return out;
    }

    // Whether animation o has a channel on a node of the camera's path (loosely: a
    // malformed channel is looked at only in the animation that is read).
    static bool moves_path(const json &o, const std::map<uint64_t, size_t> &on_path)
    {
        auto ch = o.is_object() ? o.find("channels") : o.end();
        if (ch == o.end() || !ch->is_array())
            return false;
        for (const json &c : *ch) {
            auto t = c.is_object() ? c.find("target") : c.end();
            if (t == c.end() || !t->is_object())
                continue;
            auto nd = t->find("node"), p = t->find("path");
            if (nd != t->end() && nd->is_number_unsigned() && on_path.count(nd->get<uint64_t>()) &&
                !(p != t->end() && p->is_string() && p->get<std::string>() == "weights"))
                return true;  // morph weights move no node
        }
        return false;
    }

    void read_channels(const json &an, const std::string &what, const std::vector<uint64_t> &path,
                       const std::map<uint64_t, size_t> &on_path, CameraAnim &A)
    {
        const json *channels = get_array(an, "channels", what), *samplers = get_array(an, "samplers", what);
        if (!channels || channels->empty())
            fail(what + " has no channels");
        const size_t nsamp = samplers ? samplers->size() : 0;
        const json *nodes = get_array(j, "nodes", "glTF");
        std::set<std::pair<size_t, int>> seen;
        for (size_t ci = 0; ci < channels->size(); ci++) {
            const std::string cw = what + ": channels[" + str(ci) + "]";
            const json &ch = (*channels)[ci];
            if (!ch.is_object())
                fail(cw + " is " + type_name(ch) + ", not an object");
            uint64_t si = need_uint(ch, "sampler", cw), ni;
            if (si >= nsamp)
                fail(cw + ": sampler " + str(si) + " out of range (" + str(nsamp) + " samplers)");
            const json *target = get_object(ch, "target", cw);
            if (!target)
                fail(cw + ": target is missing");
            std::string p;
            if (!get_string(*target, "path", &p, cw + ".target"))
                fail(cw + ".target.path is missing");
            if (!get_uint(*target, "node", &ni, cw + ".target"))
                continue;  // a target an extension defines: not a node
            if (ni >= (nodes ? nodes->size() : 0))
                fail(cw + ": target.node " + str(ni) + " out of range (" + str(nodes ? nodes->size() : 0) + " nodes)");
            auto at = on_path.find(ni);
            if (at == on_path.end())
                continue;  // moves another node
            if (p == "weights") {
                W.add(cw + ": morph target weights of node " + str(ni) + " ignored (they do not move the camera)");
                continue;
            }
            const int kind = p == "translation" ? CLS__ANIM_TRANSLATION : p == "rotation" ? CLS__ANIM_ROTATION
                           : p == "scale" ? CLS__ANIM_SCALE : -1;
            if (kind < 0)
                fail(cw + ": target.path \"" + clip(p, 30) + "\" is not translation, rotation, scale or weights",
                     CLS_ERROR_UNSUPPORTED);
            if (A.nodes[at->second].has_matrix)
                fail(cw + ": node " + str(ni) + " has a matrix, and glTF animates only nodes given by "
                     "translation, rotation and scale");
            if (!seen.insert({at->second, kind}).second)
                fail(cw + ": a second channel for the " + p + " of node " + str(ni));
            const json &s = (*samplers)[si];
            const std::string sw = what + ": samplers[" + str(si) + "]";
            if (!s.is_object())
                fail(sw + " is " + type_name(s) + ", not an object");
            std::string ip = "LINEAR";
            get_string(s, "interpolation", &ip, sw);
            const int interp = ip == "LINEAR" ? CLS__ANIM_LINEAR : ip == "STEP" ? CLS__ANIM_STEP
                             : ip == "CUBICSPLINE" ? CLS__ANIM_CUBICSPLINE : -1;
            if (interp < 0)
                fail(sw + ": interpolation \"" + clip(ip, 30) + "\" is not LINEAR, STEP or CUBICSPLINE");
            AnimChannel c;
            c.node = at->second;
            c.path = kind;
            c.interp = interp;
            uint64_t nt, nv;
            c.time = anim_accessor(need_uint(s, "input", sw), sw + ": input", 1, false, &nt);
            for (size_t k = 1; k < nt; k++)
                if (!(c.time[k] > c.time[k - 1]))
                    fail(sw + ": input times are not strictly increasing (key " + str(k) + " at " + num(c.time[k]) +
                         " s follows " + num(c.time[k - 1]) + " s)");
            const int nc = kind == CLS__ANIM_ROTATION ? 4 : 3;
            c.value = anim_accessor(need_uint(s, "output", sw), sw + ": output (" + p + ")", nc,
                                    kind == CLS__ANIM_ROTATION, &nv);
            const uint64_t per = interp == CLS__ANIM_CUBICSPLINE ? 3 : 1;
            if (nv != nt * per)
                fail(sw + ": " + str(nv) + " output values for " + str(nt) + " input times" +
                     (per == 3 ? " (CUBICSPLINE needs 3 a key: in-tangent, value, out-tangent)" : " (one a key)"));
            if (interp == CLS__ANIM_CUBICSPLINE && nt < 2)
                fail(sw + ": CUBICSPLINE needs at least 2 keys");
            if (kind == CLS__ANIM_ROTATION)
                for (size_t k = 0; k < nt; k++) {  // the keys' values (not the tangents) are unit quaternions
                    double *q = &c.value[(k * per + (per == 3 ? 1 : 0)) * 4];
                    double len = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
                    if (!(len > 1e-6))
                        fail(sw + ": rotation key " + str(k) + " is not a unit quaternion (length " + num(len) + ")");
                    for (int i = 0; i < 4; i++)
                        q[i] /= len;
                }
            A.t_start = A.chans.empty() ? c.time.front() : std::fmin(A.t_start, c.time.front());
            A.t_end = A.chans.empty() ? c.time.back() : std::fmax(A.t_end, c.time.back());
            A.chans.push_back(std::move(c));
        }
        if (A.chans.empty())
            fail(what + " moves the camera's path only by weights");
        (void)path;
    }

    // The camera's animation, when the camera the scene reached is animated.
    CameraAnim camera_animation(const std::string &file)
    {
        CameraAnim A;
        auto it = j.find("animations");
        if (!has_camera || it == j.end())
            return A;
        try {
            const json *anims = get_array(j, "animations", "glTF");
            const json *nodes = get_array(j, "nodes", "glTF");
            if (!anims || anims->empty() || !nodes)
                return A;
            // The path from a root to the camera's node (the walk checked the tree).
            std::vector<int64_t> parent(nodes->size(), -1);
            for (size_t i = 0; i < nodes->size(); i++) {
                const json &n = (*nodes)[i];
                auto c = n.is_object() ? n.find("children") : n.end();
                if (c != n.end() && c->is_array())
                    for (const json &k : *c)
                        if (k.is_number_unsigned() && k.get<uint64_t>() < parent.size())
                            parent[k.get<uint64_t>()] = int64_t(i);
            }
            std::vector<uint64_t> path;
            for (int64_t n = int64_t(camera_node); n >= 0 && path.size() <= size_t(kMaxDepth) + 1; n = parent[size_t(n)])
                path.push_back(uint64_t(n));
            std::reverse(path.begin(), path.end());
            std::map<uint64_t, size_t> on_path;
            for (size_t i = 0; i < path.size(); i++)
                on_path[path[i]] = i;
            size_t chosen = anims->size();
            for (size_t ai = 0; ai < anims->size(); ai++) {
                if (!moves_path((*anims)[ai], on_path))
                    continue;
                if (chosen < anims->size()) {
                    W.add("animation " + str(ai) + label_name((*anims)[ai]) + " also moves the camera; only animation " +
                          str(chosen) + label_name((*anims)[chosen]) + " is used");
                    continue;
                }
                chosen = ai;
            }
            if (chosen == anims->size())
                return A;
            const json &an = (*anims)[chosen];
            const std::string what = "animation " + str(chosen) + label_name(an);
            A.source = file + ": " + what;
            for (uint64_t ni : path) {
                const json &n = (*nodes)[ni];
                const std::string nw = "node " + str(ni) + label_name(n);
                cls__anim_node nd{};
                nd.has_matrix = get_numbers(n, "matrix", 16, nd.matrix, nw);
                double q[4] = {0, 0, 0, 1};
                nd.s[0] = nd.s[1] = nd.s[2] = 1;
                get_numbers(n, "translation", 3, nd.t, nw);
                get_numbers(n, "scale", 3, nd.s, nw);
                if (get_numbers(n, "rotation", 4, q, nw)) {
                    double len = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
                    for (int i = 0; i < 4; i++)
                        q[i] /= len;  // the walk refused a zero length
                }
                std::memcpy(nd.r, q, sizeof q);
                A.nodes.push_back(nd);
            }
            read_channels(an, what, path, on_path, A);
            A.has = true;
        } catch (const Fail &e) {
            W.add(e.msg + ": the camera animation is ignored");
            A = CameraAnim();
        }
        return A;
    }

    // The camera of node ni (world matrix w), when it is the first perspective camera
    // the scene reaches. That one decides: unusable (a value the renderer cannot take,
    // or one glTF forbids), it is dropped with a warning naming the element, and the
    // renderer's default camera stays.
    void camera_of(const json &n, const Mat &w, const std::string &what, uint64_t ni)
    {
        uint64_t ci;
        if (camera_decided)
            return;
        try {
            if (!get_uint(n, "camera", &ci, what))
                return;
            const json &c = elem("cameras", "camera", ci, what);
            const std::string cw = "cameras[" + str(ci) + "]", pw = cw + ".perspective";
            std::string type;
            get_string(c, "type", &type, cw);
            if (type != "perspective")
                return;
            camera_decided = true;
            const json *p = get_object(c, "perspective", cw);
            if (!p)
                fail(pw + " is missing");
            double yfov, aspect, znear = 0, zfar;
            if (!get_number(*p, "yfov", &yfov, pw))
                fail(pw + ".yfov is missing");
            const double deg = yfov * 180.0 / M_PI;
            if (!(deg > 0 && deg < kMaxFovDeg))
                fail(pw + ".yfov = " + num(yfov) + " (" + num(deg) + " degrees) is not in (0, " + num(kMaxFovDeg) +
                     ") degrees");
            if (get_number(*p, "aspectRatio", &aspect, pw) && !(aspect > 0))
                fail(pw + ".aspectRatio = " + num(aspect) + " is not positive");
            const bool has_near = get_number(*p, "znear", &znear, pw);
            if (has_near && !(znear > 0))
                fail(pw + ".znear = " + num(znear) + " is not positive");
            if (get_number(*p, "zfar", &zfar, pw) && !(zfar > znear))
                fail(pw + ".zfar = " + num(zfar) + (has_near ? " is not more than znear = " + num(znear) : " is not positive"));
            const std::string nw = "nodes[" + str(ni) + "]";
            const double eye[3] = {w[12], w[13], w[14]};
            double f[3], up[3], aim[3];
            if (!std::isfinite(eye[0]) || !std::isfinite(eye[1]) || !std::isfinite(eye[2]))
                fail(nw + ": the world transform puts " + cw + " at a non-finite position");
            if (!direction(w, 0, 0, -1, f))
                fail(nw + ": the world transform gives " + cw + " no forward direction (its -Z)");
            if (!direction(w, 0, 1, 0, up) || std::fabs(f[0] * up[0] + f[1] * up[1] + f[2] * up[2]) > 1 - 1e-9)
                fail(nw + ": the world transform gives " + cw + " no up direction (its +Y) apart from forward");
            // The renderer aims along target - eye: far from the origin, eye + forward rounds.
            double dot = 0, len = 0;
            for (int k = 0; k < 3; k++) {
                aim[k] = (eye[k] + f[k]) - eye[k];
                dot += aim[k] * f[k];
                len += aim[k] * aim[k];
            }
            if (!(dot > (1 - 1e-9) * std::sqrt(len)))
                fail(nw + ": " + cw + " at " + num3(eye) + " is too far from the origin to aim from");
            has_camera = 1;
            camera_node = ni;
            camera_name = name_or(c, n, cw);
            for (int k = 0; k < 3; k++) {
                camera.eye[k] = eye[k];
                camera.target[k] = eye[k] + f[k];
                camera.up[k] = up[k];
            }
            camera.yfov_deg = deg;
        } catch (const Fail &e) {  // the cloud is fine without the file's camera
            camera_decided = true;
            W.add(e.msg + ": the default camera is used");
        }
    }

    // The sun of node ni (world matrix w), when it holds the first directional
    // KHR_lights_punctual light the scene reaches. That one decides, as the camera.
    void light_of(const json &n, const Mat &w, const std::string &what, uint64_t ni)
    {
        if (sun_decided)
            return;
        try {
            const json *ext = get_object(n, "extensions", what), *lp;
            if (!ext || !(lp = get_object(*ext, "KHR_lights_punctual", what + ": extensions")))
                return;
            uint64_t li;
            if (!get_uint(*lp, "light", &li, what + ": KHR_lights_punctual"))
                fail(what + ": KHR_lights_punctual has no light");
            const json *rext = get_object(j, "extensions", "glTF"), *rl;
            const json *lights = rext && (rl = get_object(*rext, "KHR_lights_punctual", "extensions"))
                                     ? get_array(*rl, "lights", "KHR_lights_punctual") : nullptr;
            if (!lights || li >= lights->size() || !(*lights)[li].is_object())
                fail(what + ": KHR_lights_punctual light " + str(li) + " out of range (" +
                     str(lights ? lights->size() : 0) + " lights)");
            const json &l = (*lights)[li];
            const std::string lw = "extensions.KHR_lights_punctual.lights[" + str(li) + "]";
            std::string type;
            get_string(l, "type", &type, lw);
            if (type != "directional")
                return;
            sun_decided = true;
            double d[3], color[3] = {1, 1, 1}, intensity = 1;
            get_numbers(l, "color", 3, color, lw);
            if (!(color[0] >= 0 && color[1] >= 0 && color[2] >= 0))
                fail(lw + ".color = " + num3(color) + " is negative");
            if (get_number(l, "intensity", &intensity, lw) && !(intensity >= 0))
                fail(lw + ".intensity = " + num(intensity) + " is negative");
            const bool given = l.contains("intensity");  // else the spec's 1 lux
            const double lux = intensity;
            intensity = lux / CLS_SUN_UNIT_LUX;
            std::string lname;
            get_string(l, "name", &lname, lw);
            const std::string lwn = lw + (lname.empty() ? "" : " '" + clip(lname) + "'");
            for (int k = 0; k < 3; k++)
                if (!(color[k] * intensity <= kMaxSunRadiance))
                    fail(lwn + ": intensity " + num(lux) + " lux x color " + num3(color) + " is more than " +
                         approx(kMaxSunRadiance * CLS_SUN_UNIT_LUX) + " lux, the brightest sun the renderer takes");
            const double bright = intensity * std::max(color[0], std::max(color[1], color[2]));
            if (bright > 0 && (bright > kSaneSun || bright < 1 / kSaneSun))
                W.add(lwn + ": " + num(lux) + " lux (" + approx(lux / CLS_LUMENS_PER_WATT) + " W/m2 in Blender's units" +
                      (given ? "" : "; glTF's default: no intensity given") + ") is " +
                      approx(bright) + " x the renderer's sun of " + num(CLS_SUN_UNIT_LUX) +
                      " lux: the image is " + (bright > 1 ? "white" : "black") +
                      " at the default exposure " + num(CLS_DEFAULT_EXPOSURE) + "; an exposure of about " +
                      approx(CLS_DEFAULT_EXPOSURE / bright) + " shows it");
            if (!direction(w, 0, 0, -1, d))
                fail("nodes[" + str(ni) + "]: the world transform gives directional " + lw + " no direction (its -Z)");
            has_sun = 1;
            sun_name = name_or(l, n, lw);
            for (int k = 0; k < 3; k++) {
                sun.direction[k] = d[k];
                sun.color[k] = color[k];
            }
            sun.intensity = intensity;
            if (intensity == 0) {  // a sun switched off: cls_sun reads intensity 0 as 1
                sun.color[0] = sun.color[1] = sun.color[2] = 0;
                sun.intensity = 1;
            }
        } catch (const Fail &e) {  // the default sun will do
            sun_decided = true;
            W.add(e.msg + ": the default sun is used");
        }
    }

    void visit(uint64_t ni, const Mat &parent, int depth, bool selected, const std::string &from)
    {
        const json &n = elem("nodes", "node", ni, from);
        if (state[ni] == 1)
            fail("node hierarchy has a cycle (node " + str(ni) + " is its own ancestor)");
        if (state[ni] == 2)
            fail("node " + str(ni) + " is reached twice (a node may have only one parent, and a scene lists only roots)");
        if (depth > kMaxDepth)
            fail("node hierarchy is deeper than " + std::to_string(kMaxDepth) + " levels (at node " + str(ni) + ")");
        state[ni] = 1;
        const std::string what = "node " + str(ni) + label_name(n);
        std::string name;
        get_string(n, "name", &name, what);
        const Mat w = mul(parent, node_matrix(n, what));
        selected = selected || select.count(name);
        if (!estimating) {
            camera_of(n, w, what, ni);
            light_of(n, w, what, ni);
        }
        uint64_t mi;
        if (!view_only && get_uint(n, "mesh", &mi, what))
            instance(mi, w, name, selected, what, &n);
        if (const json *ch = get_array(n, "children", what))
            for (size_t k = 0; k < ch->size(); k++) {
                if (!(*ch)[k].is_number_unsigned())
                    fail(what + ": children[" + str(k) + "] is " + brief((*ch)[k]) + ", not a node index");
                visit((*ch)[k].get<uint64_t>(), w, depth + 1, selected, what);
            }
        state[ni] = 2;
    }

    void run()
    {
        const json *nodes = get_array(j, "nodes", "glTF"), *scenes = get_array(j, "scenes", "glTF");
        state.assign(nodes ? nodes->size() : 0, 0);
        std::vector<uint64_t> roots;
        std::string from = "root nodes";
        uint64_t si = 0;
        bool has_default = get_uint(j, "scene", &si, "glTF");
        if ((scenes && !scenes->empty()) || has_default) {
            const json &s = elem("scenes", "scene", si, "default scene");
            from = "scene " + str(si);
            if (const json *r = get_array(s, "nodes", "scene " + str(si)))
                for (size_t k = 0; k < r->size(); k++) {
                    if (!(*r)[k].is_number_unsigned())
                        fail("scene " + str(si) + ": nodes[" + str(k) + "] is " + brief((*r)[k]) + ", not a node index");
                    roots.push_back((*r)[k].get<uint64_t>());
                }
        } else if (!nodes || nodes->empty()) {
            // Neither scenes nor nodes (common in generated test files): each mesh once, untransformed.
            const json *meshes = get_array(j, "meshes", "glTF");
            for (size_t mi = 0; !view_only && meshes && mi < meshes->size(); mi++)
                instance(mi, kIdentity, "", false, "mesh " + str(mi));
        } else {
            // No scenes: every node that is nobody's child is a root.
            std::vector<char> child(nodes->size(), 0);
            for (const json &n : *nodes) {
                auto c = n.is_object() ? n.find("children") : n.end();
                if (n.is_object() && c != n.end() && c->is_array())
                    for (const json &k : *c)
                        if (k.is_number_unsigned() && k.get<uint64_t>() < child.size())
                            child[k.get<uint64_t>()] = 1;
            }
            for (size_t i = 0; i < nodes->size(); i++)
                if (!child[i])
                    roots.push_back(i);
            if (roots.empty())
                fail("node hierarchy has a cycle (no node is a root)");
        }
        for (uint64_t r : roots)
            visit(r, kIdentity, 0, false, from);
    }

    // Why no triangle came out: one clause for the message.
    std::string why_empty() const
    {
        const json *meshes = j.find("meshes") != j.end() ? &j["meshes"] : nullptr;
        if (!meshes || !meshes->is_array() || meshes->empty())
            return "the file has no meshes";
        if (instances == 0 && !left_out.empty())
            return "every mesh is left out (" + clip(left_out[0].first) + ": " + left_out[0].second + ")";
        if (instances == 0)
            return "no node of the scene has a mesh";
        return empty_reason.empty() ? "" : empty_reason;
    }

    std::string available_names() const
    {
        std::set<std::string> names;
        for (const char *coll : {"meshes", "nodes"}) {
            auto it = j.find(coll);
            if (it == j.end() || !it->is_array())
                continue;
            for (const json &o : *it)
                if (o.is_object() && o.contains("name") && o["name"].is_string() && !o["name"].get<std::string>().empty())
                    names.insert(clip(o["name"].get<std::string>()));
        }
        std::string s;
        for (const auto &n : names) {
            if (s.size() > 300) {
                s += ", ...";
                break;
            }
            s += (s.empty() ? "" : ", ") + n;
        }
        return s.empty() ? "(none: no mesh or node has a name)" : s;
    }
};

// Refuses geometry that has no inside: every triangle of zero area, or all in one plane.
void check_volume(const std::vector<Instance> &out, size_t ntri, const std::string &where, const std::string &zeros_note)
{
    double lo[3], hi[3];
    for (int k = 0; k < 3; k++) {
        lo[k] = HUGE_VAL;
        hi[k] = -HUGE_VAL;
    }
    for (const Instance &in : out)
        for (size_t i = 0; i < in.tri.size(); i++) {
            lo[i % 3] = std::fmin(lo[i % 3], in.tri[i]);
            hi[i % 3] = std::fmax(hi[i % 3], in.tri[i]);
        }
    double size = std::fmax(hi[0] - lo[0], std::fmax(hi[1] - lo[1], hi[2] - lo[2]));
    // The triangle with the largest area defines the plane the others are tested against.
    double best = 0, nrm[3] = {0, 0, 0}, p0[3] = {0, 0, 0};
    for (const Instance &in : out)
        for (size_t t = 0; t + 9 <= in.tri.size(); t += 9) {
            const double *a = &in.tri[t], *b = a + 3, *c = a + 6;
            double u[3], v[3], n[3];
            for (int k = 0; k < 3; k++) {
                u[k] = (b[k] - a[k]) / size;
                v[k] = (c[k] - a[k]) / size;
            }
            n[0] = u[1] * v[2] - u[2] * v[1];
            n[1] = u[2] * v[0] - u[0] * v[2];
            n[2] = u[0] * v[1] - u[1] * v[0];
            double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
            if (len > best) {
                best = len;
                for (int k = 0; k < 3; k++) {
                    nrm[k] = n[k] / len;
                    p0[k] = a[k];
                }
            }
        }
    const std::string note = zeros_note.empty() ? "" : " (" + zeros_note + ")";
    if (!(size > 0) || !(best > 1e-12))
        fail((ntri == 1 ? "the only triangle" + where + " has" : "all " + str(ntri) + " triangles" + where + " have") +
                 " zero area" + note + ", so there is no volume to fill",
             CLS_ERROR_EMPTY_SCENE);
    double dmax = 0;
    for (const Instance &in : out)
        for (size_t i = 0; i + 3 <= in.tri.size(); i += 3) {
            double d = std::fabs(nrm[0] * (in.tri[i] - p0[0]) + nrm[1] * (in.tri[i + 1] - p0[1]) +
                                 nrm[2] * (in.tri[i + 2] - p0[2]));
            dmax = std::fmax(dmax, d);
        }
    if (dmax <= 1e-6 * size)
        fail("the geometry is flat: " +
                 (ntri == 1 ? "a single triangle" + where : "all " + str(ntri) + " triangles" + where + " lie in one plane") +
                 ", so there is no volume to fill",
             CLS_ERROR_EMPTY_SCENE);
}

std::string one_line(const std::string &s)
{
    std::string r;
    for (char c : s)
        r += (unsigned char)c < 0x20 ? ' ' : c;
    return r.size() > 600 ? r.substr(0, 600) + "..." : r;
}

// The C form of the camera's animation for the scene (NULL: none); throws bad_alloc.
cls__camera_anim *camera_anim_of(const Loader::CameraAnim &A, const cls_camera &cam)
{
    if (!A.has)
        return nullptr;
    cls__camera_anim *a = static_cast<cls__camera_anim *>(std::calloc(1, sizeof *a));
    if (!a)
        throw std::bad_alloc();
    a->node = static_cast<cls__anim_node *>(std::calloc(A.nodes.size(), sizeof *a->node));
    a->chan = static_cast<cls__anim_channel *>(std::calloc(A.chans.size(), sizeof *a->chan));
    if (!a->node || !a->chan) {
        cls__camera_anim_free(a);
        throw std::bad_alloc();
    }
    a->nnode = A.nodes.size();
    std::copy(A.nodes.begin(), A.nodes.end(), a->node);
    for (const Loader::AnimChannel &c : A.chans) {
        cls__anim_channel &o = a->chan[a->nchan++];
        o.node = c.node;
        o.path = c.path;
        o.interp = c.interp;
        o.n = c.time.size();
        o.time = static_cast<double *>(std::malloc(c.time.size() * sizeof(double)));
        o.value = static_cast<double *>(std::malloc(c.value.size() * sizeof(double)));
        if (!o.time || !o.value) {
            cls__camera_anim_free(a);
            throw std::bad_alloc();
        }
        std::copy(c.time.begin(), c.time.end(), o.time);
        std::copy(c.value.begin(), c.value.end(), o.value);
    }
    a->t_start = A.t_start;
    a->t_end = A.t_end;
    a->yfov_deg = cam.yfov_deg;
    std::snprintf(a->source, sizeof a->source, "%s", one_line(clip(A.source, 400)).c_str());
    return a;
}

cls_status load(cls_scene *scene, const std::string &path, const char *select, size_t max_memory, bool view_only)
{
    const double limit = max_memory ? double(max_memory) : double(kDefaultMaxMemory);
    const std::string over = ", over the limit of " + bytes_text(limit) + " (max_memory)";
    struct stat sb;
    if (stat(path.c_str(), &sb) == 0 && S_ISREG(sb.st_mode) && double(sb.st_size) > limit)
        fail("the file alone is " + bytes_text(double(sb.st_size)) + over, CLS_ERROR_OUT_OF_MEMORY);
    std::vector<unsigned char> bytes;
    switch (read_file(path, uint64_t(1) << 32, &bytes)) {
    case ReadResult::ok: break;
    case ReadResult::not_found: fail("cannot open: no such file", CLS_ERROR_IO);
    case ReadResult::not_regular: fail("cannot open: not a regular file", CLS_ERROR_IO);
    case ReadResult::cannot_read: fail("cannot read", CLS_ERROR_IO);
    case ReadResult::too_large: fail("file larger than 4 GiB", CLS_ERROR_UNSUPPORTED);
    }
    Warnings W;
    Container box = parse_container(bytes, cls__ends_with_ci(path.c_str(), ".glb"), W);
    const json j = parse_json(bytes, box, W);
    check_asset(j, W);

    size_t slash = path.find_last_of('/');
    const std::string base = slash == std::string::npos ? "" : slash == 0 ? "/" : path.substr(0, slash);
    Loader L(j, bytes, box, base, W);
    L.view_only = view_only;
    if (select) {
        const char *p = select;
        while (*p) {
            const char *q = std::strchr(p, ',');
            if (!q)
                q = p + std::strlen(p);
            std::string name(p, q);
            size_t a = name.find_first_not_of(" \t"), b = name.find_last_not_of(" \t");
            if (a != std::string::npos)
                L.select.insert(name.substr(a, b - a + 1));
            p = *q ? q + 1 : q;
        }
    }
    if (L.select.empty())
        L.find_marks();
    // The estimate first, from the JSON: refused files decode nothing. A walk that
    // fails stops where the decoding walk would fail, which reports it.
    {
        const Warnings before = W;
        L.estimating = true;
        try {
            L.run();
        } catch (const Fail &) {
        }
        L.estimating = false;
        W = before;
        L.matched = false;
        L.instances = 0;
        L.left_out.clear();
    }
    for (const auto &m : L.est_mesh)
        if (m.second.tri > double(kMaxTriangles))
            fail(L.mesh_label(m.first) + ": more than " + str(kMaxTriangles) + " triangles", CLS_ERROR_UNSUPPORTED);
    if (L.est_world_tri > double(kMaxTriangles))
        fail("more than " + str(kMaxTriangles) + " triangles (mesh instances included)", CLS_ERROR_UNSUPPORTED);
    const double need = L.est_total(double(bytes.size()));
    if (need > limit)
        fail("needs about " + bytes_text(need) + " to load (" + L.est_what(double(bytes.size())) + ")" + over,
             CLS_ERROR_OUT_OF_MEMORY);
    L.run();
    if (L.view_only) {
        if (!L.has_camera && !L.has_sun)
            fail("no usable perspective camera and no usable directional light: nothing to view from" +
                     (W.list.empty() ? std::string() : " (" + W.list.front() + ")"),
                 CLS_ERROR_EMPTY_SCENE);
    } else {
        if (!L.select.empty() && !L.matched)
            fail(std::string("selection \"") + select + "\" matches no mesh or node with a mesh; available: " +
                     L.available_names(), CLS_ERROR_EMPTY_SCENE);
        const std::string where = L.select.empty() ? "" : " of the selection";
        if (L.out.empty()) {
            std::string why = L.why_empty();
            fail("no triangle geometry" + where + (why.empty() ? "" : ": " + why), CLS_ERROR_EMPTY_SCENE);
        }
        check_volume(L.out, L.total_tri, where, L.zeros_note);
    }
    std::unique_ptr<cls__camera_anim, void (*)(cls__camera_anim *)> anim(camera_anim_of(L.camera_animation(path), L.camera),
                                                                         cls__camera_anim_free);

    // Add everything or nothing: roll back on a failure half-way.
    const size_t ntri0 = scene->ntri, nmesh0 = scene->nmesh;
    for (const Instance &inst : L.out) {
        cls_status s = cls__scene_add_mesh_d(scene, clip(inst.name, 200).c_str(), inst.tri.data(), inst.tri.size() / 9);
        if (s != CLS_OK) {
            std::string msg = cls_last_error();
            for (size_t i = nmesh0; i < scene->nmesh; i++)
                std::free(scene->mesh[i].name);
            scene->nmesh = nmesh0;
            scene->ntri = ntri0;
            fail(msg, s);
        }
    }
    if (L.has_camera) {
        scene->has_camera = 1;
        scene->camera = L.camera;
        cls__camera_anim_free(scene->anim);  // the animation goes with its camera
        scene->anim = anim.release();
    }
    if (L.has_sun) {
        scene->has_sun = 1;
        scene->sun = L.sun;
    }
    cls__scene_set_names(scene, L.has_camera ? L.camera_name.c_str() : nullptr,
                         L.has_sun ? L.sun_name.c_str() : nullptr);
    for (const auto &lo : L.left_out)
        cls__scene_add_left_out(scene, one_line(clip(lo.first, 200)).c_str(), lo.second.c_str());
    for (const std::string &w : W.list)
        cls__scene_add_warning(scene, one_line(path + ": " + w).c_str());
    if (W.dropped)
        cls__scene_add_warning(scene, one_line(path + ": " + str(W.dropped) + " more warnings").c_str());
    return CLS_OK;
}

cls_status load_guarded(cls_scene *scene, const char *path, const char *select, size_t max_memory, bool view_only)
{
    if (!scene || !path)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_scene_load_gltf: scene or path is NULL");
    try {
        return load(scene, path, select, max_memory, view_only);
    } catch (const Fail &f) {
        return cls__fail(f.status, "%s", one_line(std::string(path) + ": " + f.msg).c_str());
    } catch (const std::bad_alloc &) {
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s", one_line(std::string(path) + ": out of memory").c_str());
    } catch (const std::exception &e) {
        return cls__fail(CLS_ERROR_GLTF, "%s", one_line(std::string(path) + ": " + e.what()).c_str());
    } catch (...) {
        return cls__fail(CLS_ERROR_GLTF, "%s", one_line(std::string(path) + ": unexpected error while loading").c_str());
    }
}

}  // namespace

extern "C" cls_status cls_scene_load_gltf(cls_scene *scene, const char *path, const cls_gltf_options *opt)
{
    return load_guarded(scene, path, opt ? opt->select : NULL, opt ? opt->max_memory : 0, opt && opt->view_only);
}
