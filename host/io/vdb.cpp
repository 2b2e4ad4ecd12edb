// OpenVDB adapter: reads one float grid of a .vdb file as the scene's density
// volume (cls_scene_load_vdb) and writes the density export's grids
// (cls__vdb_write). The C++ stays in this file; every OpenVDB exception is caught
// here and becomes a cls_status with a one-line message naming the file.
//
// Reading: the file is opened without delayed loading (a delayed load maps the
// file and would read a truncated one past its end later, outside this file's
// try blocks). The grid's transform must be linear (an affine map: any
// rotation, scale, shear and translation); a frustum map is refused. The values
// of the active voxels' index box are copied into a dense array, which the point
// fill samples trilinearly (model/volume.c).
#include "io/io.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>

#include <unistd.h>

#include <cerrno>
#include <cstdint>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <new>
#include <string>
#include <vector>

namespace {

// The dense copy of a grid's active box: 2^28 voxels = 1 GiB of floats.
const double kMaxVoxels = double(1u << 28);
// A density above this is no density (a level set's or a temperature's scale):
// the renderer's D lies in (0, 1] and sigma_e carries the units.
const double kMaxValue = 1e6;

struct Fail {
    cls_status status;
    std::string msg;
};
[[noreturn]] void fail(cls_status s, std::string msg) { throw Fail{s, std::move(msg)}; }

std::string one_line(std::string s)
{
    for (char &c : s)
        if (c == '\n' || c == '\r')
            c = ' ';
    return s;
}

void init_once()
{
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

std::string fmt(const char *f, double v)
{
    char b[64];
    snprintf(b, sizeof b, f, v);
    return b;
}

// The index-to-world map as a row-major 3x4 (w = M ijk + t), and its inverse.
// OpenVDB's matrices act on row vectors: w = ijk * A, translation in row 3.
void affine_of(const openvdb::math::Transform &xf, double m[12], double inv[12])
{
    openvdb::math::AffineMap::Ptr am = xf.baseMap()->getAffineMap();
    openvdb::Mat4d A = am->getMat4();
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c)
            m[4 * r + c] = A(c, r);
        m[4 * r + 3] = A(3, r);
    }
    const double *a = m;
    double det = a[0] * (a[5] * a[10] - a[6] * a[9]) - a[1] * (a[4] * a[10] - a[6] * a[8]) +
                 a[2] * (a[4] * a[9] - a[5] * a[8]);
    if (!std::isfinite(det) || std::fabs(det) < 1e-300)
        fail(CLS_ERROR_UNSUPPORTED, "the transform is singular (determinant " + fmt("%g", det) +
                                        "): its voxels have no volume");
    double c3[9] = {a[5] * a[10] - a[6] * a[9], a[2] * a[9] - a[1] * a[10], a[1] * a[6] - a[2] * a[5],
                    a[6] * a[8] - a[4] * a[10], a[0] * a[10] - a[2] * a[8], a[2] * a[4] - a[0] * a[6],
                    a[4] * a[9] - a[5] * a[8], a[1] * a[8] - a[0] * a[9], a[0] * a[5] - a[1] * a[4]};
    for (int r = 0; r < 3; ++r) {
        double t = 0;
        for (int c = 0; c < 3; ++c) {
            inv[4 * r + c] = c3[3 * r + c] / det;
            t -= inv[4 * r + c] * m[4 * c + 3];
        }
        inv[4 * r + 3] = t;
    }
}

std::string grid_list(const openvdb::GridPtrVecPtr &all)
{
    std::string s;
    for (const auto &g : *all) {
        if (!s.empty())
            s += ", ";
        s += "'" + g->getName() + "' (" + g->valueType() + ")";
    }
    return s.empty() ? "none" : s;
}

// OpenVDB reads a string or a metadata value by allocating the length the file
// states before reading a byte: a corrupt length of 3 GB is a 3 GB memset (a
// fuzzed file took minutes). So the parts it reads that way before any grid
// data (the header, the file's metadata, the grid descriptors and each grid's
// metadata, file format 222 and later: OpenVDB 3 onwards) are walked here first,
// every length checked against the bytes the file has left.
struct Scan {
    int fd;
    long long size, pos;
    void need(long long n, const char *what)
    {
        if (n < 0 || n > size - pos)
            fail(CLS_ERROR_IO, std::string("corrupt VDB file: ") + what + " at byte " +
                                   std::to_string(pos) + " runs past its end (" +
                                   std::to_string(size) + " bytes)");
    }
    void bytes(void *out, long long n, const char *what)
    {
        need(n, what);
        if (pread(fd, out, (size_t)n, (off_t)pos) != (ssize_t)n)
            fail(CLS_ERROR_IO, std::string("cannot read ") + what + ": " + strerror(errno));
        pos += n;
    }
    uint32_t u32(const char *what)
    {
        unsigned char b[4];
        bytes(b, 4, what);
        return uint32_t(b[0]) | uint32_t(b[1]) << 8 | uint32_t(b[2]) << 16 | uint32_t(b[3]) << 24;
    }
    long long i64(const char *what)
    {
        unsigned char b[8];
        bytes(b, 8, what);
        uint64_t v = 0;
        for (int k = 7; k >= 0; --k)
            v = v << 8 | b[k];
        return (long long)v;
    }
    void skip(long long n, const char *what)
    {
        need(n, what);
        pos += n;
    }
    void string(const char *what) { skip(u32(what), what); }
    void meta_map(const char *what)
    {
        uint32_t n = u32(what);
        need((long long)n * 12, what);  // a name, a type and a size: 4 bytes each at least
        for (uint32_t i = 0; i < n; ++i) {
            string(what);
            string(what);
            skip(u32(what), what);
        }
    }
};

void scan_structure(int fd, long long size)
{
    Scan sc{fd, size, 0};
    sc.skip(8, "the magic number");
    uint32_t version = sc.u32("the file version");
    sc.skip(8, "the library version");
    unsigned char offsets = 0;
    sc.bytes(&offsets, 1, "the header");
    if (version < 222)  // older layouts differ: left to OpenVDB
        return;
    sc.skip(36, "the file's UUID");
    sc.meta_map("the file's metadata");
    uint32_t grids = sc.u32("the grid count");
    sc.need((long long)grids * 36, "the grid descriptors");
    std::vector<long long> starts;
    for (uint32_t g = 0; g < grids; ++g) {
        sc.string("a grid name");
        sc.string("a grid type");
        sc.string("a grid's instance parent");
        long long grid = sc.i64("a grid offset"), block = sc.i64("a grid offset"),
                  end = sc.i64("a grid offset");
        if (!offsets)
            return;  // grids follow one another: no offsets to check
        if (grid < sc.pos || grid > block || block > end || end > size)
            fail(CLS_ERROR_IO, "corrupt VDB file: grid " + std::to_string(g) + "'s offsets (" +
                                   std::to_string(grid) + ", " + std::to_string(block) + ", " +
                                   std::to_string(end) + ") lie outside its " +
                                   std::to_string(size) + " bytes");
        starts.push_back(grid);
        sc.pos = end;
    }
    for (long long start : starts) {
        sc.pos = start;
        sc.skip(4, "a grid's compression flags");
        sc.meta_map("a grid's metadata");
    }
}

void read_grid(const char *path, const char *name, cls__volume_grid *out, std::string &warning)
{
    // FIFOs, directories and devices are refused before OpenVDB opens the path.
    int fd = -1;
    long long size = 0;
    if (cls__open_regular(path, "VDB file", &fd, &size) != CLS_OK)
        throw Fail{CLS_ERROR_IO, ""};  // the message is recorded already
    unsigned char magic[4] = {0};
    ssize_t got = read(fd, magic, 4);
    // The file starts with the int32 magic 0x56444220 ("VDB ", little-endian).
    if (got != 4 || magic[0] != 0x20 || magic[1] != 0x42 || magic[2] != 0x44 || magic[3] != 0x56) {
        close(fd);
        fail(CLS_ERROR_IO, "not a VDB file (no VDB magic number at its start; " +
                               std::to_string(size) + " bytes)");
    }
    try {
        scan_structure(fd, size);
    } catch (...) {
        close(fd);
        throw;
    }
    close(fd);
    init_once();
    openvdb::io::File file(path);
    file.open(false);
    openvdb::GridPtrVecPtr meta = file.readAllGridMetadata();
    // A file cut inside its header or grid table reads as one without grids.
    if (meta->empty())
        fail(CLS_ERROR_IO, "a VDB file without grids (truncated, or written empty; " +
                               std::to_string(size) + " bytes)");
    openvdb::GridBase::Ptr base;
    for (const auto &g : *meta)
        if (g->getName() == name)
            base = g;
    if (!base)
        fail(CLS_ERROR_INVALID_ARGUMENT, std::string("no grid named '") + name +
                                             "' (grid); the file's grids: " + grid_list(meta));
    if (!base->isType<openvdb::FloatGrid>())
        fail(CLS_ERROR_UNSUPPORTED, std::string("grid '") + name + "' holds " + base->valueType() +
                                        " values; a density grid holds float");
    if (base->getGridClass() == openvdb::GRID_LEVEL_SET)
        fail(CLS_ERROR_UNSUPPORTED, std::string("grid '") + name +
                                        "' is a level set (signed distances), not a density: "
                                        "convert it to a fog volume");
    if (!base->transform().isLinear())
        fail(CLS_ERROR_UNSUPPORTED, std::string("grid '") + name + "' has a " +
                                        base->transform().mapType() +
                                        " transform: only linear (affine) transforms are read");
    base = file.readGrid(name);
    file.close();
    openvdb::FloatGrid::Ptr grid = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
    if (!grid)
        fail(CLS_ERROR_UNSUPPORTED, std::string("grid '") + name + "' is not a float grid");
    float bg = grid->background();
    if (bg != 0.0f)
        fail(CLS_ERROR_UNSUPPORTED, std::string("grid '") + name + "' has the background value " +
                                        fmt("%g", bg) + ": a density's is 0 (a fog volume)");
    affine_of(grid->transform(), out->m, out->inv);
    out->active = (size_t)grid->activeVoxelCount();
    if (out->active == 0)
        fail(CLS_ERROR_EMPTY_SCENE, std::string("grid '") + name + "' has no active voxels");
    openvdb::CoordBBox bb = grid->evalActiveVoxelBoundingBox();
    openvdb::Coord d = bb.dim();
    double voxels = double(d.x()) * d.y() * d.z();
    if (voxels > kMaxVoxels)
        fail(CLS_ERROR_OUT_OF_MEMORY,
             std::string("grid '") + name + "': the active voxels span " + std::to_string(d.x()) +
                 "x" + std::to_string(d.y()) + "x" + std::to_string(d.z()) +
                 " voxels, more than 2^28 (" + fmt("%.1f", 4.0 * voxels / 1e9) +
                 " GB as one array); resample the grid coarser");
    for (int c = 0; c < 3; ++c) {
        out->lo[c] = bb.min()[c];
        out->n[c] = d[c];
    }
    size_t n = (size_t)voxels;
    out->v = (float *)calloc(n, sizeof(float));
    if (!out->v)
        fail(CLS_ERROR_OUT_OF_MEMORY, std::string("grid '") + name + "': out of memory for " +
                                          std::to_string(n) + " voxels");
    openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(bb, out->v);
    openvdb::tools::copyToDense(*grid, dense);
    double vmax = 0, det = std::fabs(out->m[0] * (out->m[5] * out->m[10] - out->m[6] * out->m[9]) -
                                     out->m[1] * (out->m[4] * out->m[10] - out->m[6] * out->m[8]) +
                                     out->m[2] * (out->m[4] * out->m[9] - out->m[5] * out->m[8]));
    size_t filled = 0;
    for (size_t i = 0; i < n; ++i) {
        float v = out->v[i];
        if (!std::isfinite(v) || v < 0.0f || v > kMaxValue) {
            size_t x = i % d.x(), y = i / d.x() % d.y(), z = i / ((size_t)d.x() * d.y());
            fail(CLS_ERROR_INVALID_ARGUMENT,
                 std::string("grid '") + name + "': voxel (" + std::to_string(bb.min().x() + x) +
                     ", " + std::to_string(bb.min().y() + y) + ", " +
                     std::to_string(bb.min().z() + z) + ") holds " + fmt("%g", v) +
                     ": a density lies in [0, " + fmt("%g", kMaxValue) + "]");
        }
        vmax = std::fmax(vmax, v);
        filled += v > 0.0f;
    }
    if (!(vmax > 0))
        fail(CLS_ERROR_EMPTY_SCENE, std::string("grid '") + name + "': every value is 0");
    out->vmax = vmax;
    out->scale = 1.0;
    // The renderer's D lies in (0, 1]: a grid that peaks higher is divided by
    // its peak, which keeps its shape; the optical depth then needs sigma_e x vmax.
    if (vmax > 1.0) {
        out->scale = 1.0 / vmax;
        warning = std::string("grid '") + name + "' peaks at " + fmt("%g", vmax) +
                  ": densities are divided by it (D = value / " + fmt("%g", vmax) +
                  "); multiply sigma_e by " + fmt("%g", vmax) + " for the file's optical depth";
    }
    out->volume = (double)filled * det;
    snprintf(out->grid, sizeof out->grid, "%s", name);
    snprintf(out->path, sizeof out->path, "%s", path);
}

// Node i of a dense lattice (x fastest) as a voxel coordinate.
openvdb::Coord node_coord(size_t i, const int dims[3])
{
    return openvdb::Coord(int(i % dims[0]), int(i / dims[0] % dims[1]),
                          int(i / ((size_t)dims[0] * dims[1])));
}

}  // namespace

extern "C" cls_status cls_scene_load_vdb(cls_scene *scene, const char *path,
                                         const cls_vdb_options *opt)
{
    cls__clear_error();
    if (!scene || !path)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_scene_load_vdb: scene or path is NULL");
    const char *name = opt && opt->grid ? opt->grid : "density";
    if (!*name)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "grid: an empty grid name");
    if (scene->volume)
        return cls__fail(CLS_ERROR_UNSUPPORTED, "%s: the scene holds a volume already (%s): one "
                                                "volume a scene", path, scene->volume->path);
    cls__volume_grid *g = (cls__volume_grid *)calloc(1, sizeof *g);
    if (!g)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
    std::string p(path), warning;
    try {
        read_grid(path, name, g, warning);
    } catch (const Fail &f) {
        cls__volume_grid_free(g);
        if (f.msg.empty())
            return f.status;
        return cls__fail(f.status, "%s", one_line(p + ": " + f.msg).c_str());
    } catch (const std::bad_alloc &) {
        // Our own allocations fail with a Fail: this is OpenVDB sizing
        // something from a length in the file that the file does not hold.
        cls__volume_grid_free(g);
        return cls__fail(CLS_ERROR_IO, "%s",
                         one_line(p + ": not a readable VDB file (a length in it is past any "
                                      "memory: truncated or corrupt)").c_str());
    } catch (const openvdb::Exception &e) {  // IoError, KeyError, ValueError, ...
        cls__volume_grid_free(g);
        return cls__fail(CLS_ERROR_IO, "%s",
                         one_line(p + ": not a readable VDB file (" + e.what() + ")").c_str());
    } catch (const std::exception &e) {
        cls__volume_grid_free(g);
        return cls__fail(CLS_ERROR_IO, "%s",
                         one_line(p + ": not a readable VDB file (" + e.what() + ")").c_str());
    } catch (...) {
        cls__volume_grid_free(g);
        return cls__fail(CLS_ERROR_IO, "%s",
                         one_line(p + ": unexpected error while reading the VDB file").c_str());
    }
    scene->volume = g;
    if (!warning.empty())
        cls__scene_add_warning(scene, one_line(p + ": " + warning).c_str());
    return CLS_OK;
}

extern "C" cls_status cls__vdb_write(const char *path, const char *shown, const cls__vdb_out *grids,
                                     int ngrids, const int dims[3], const double xf_m[12],
                                     const cls__vdb_meta *meta)
{
    std::string p(shown ? shown : path);
    try {
        init_once();
        // Index (i, j, k) is node (i, j, k); OpenVDB's matrix acts on row vectors.
        openvdb::Mat4d A = openvdb::Mat4d::identity();
        for (int r = 0; r < 3; ++r) {
            for (int c = 0; c < 3; ++c)
                A(c, r) = xf_m[4 * r + c];
            A(3, r) = xf_m[4 * r + 3];
        }
        openvdb::math::Transform::Ptr xf = openvdb::math::Transform::createLinearTransform(A);
        size_t n = (size_t)dims[0] * dims[1] * dims[2];
        openvdb::GridPtrVec out;
        for (int q = 0; q < ngrids; ++q) {
            const cls__vdb_out &g = grids[q];
            // Voxel by voxel, not tools::copyFromDense: that would drop a NaN
            // as if it were the background, and the file must hold what was given.
            openvdb::GridBase::Ptr made;
            if (g.channels == 1) {
                openvdb::FloatGrid::Ptr fg = openvdb::FloatGrid::create(0.0f);
                openvdb::FloatGrid::Accessor acc = fg->getAccessor();
                for (size_t i = 0; i < n; ++i)
                    if (g.v[i] != 0.0f)  // NaN too
                        acc.setValue(node_coord(i, dims), g.v[i]);
                made = fg;
            } else {
                openvdb::Vec3SGrid::Ptr vg = openvdb::Vec3SGrid::create(openvdb::Vec3f(0.0f));
                openvdb::Vec3SGrid::Accessor acc = vg->getAccessor();
                for (size_t i = 0; i < n; ++i) {
                    const float *c = g.v + 3 * i;
                    if (c[0] != 0.0f || c[1] != 0.0f || c[2] != 0.0f)
                        acc.setValue(node_coord(i, dims), openvdb::Vec3f(c[0], c[1], c[2]));
                }
                made = vg;
            }
            made->setName(g.name);
            made->setTransform(xf->copy());
            made->setGridClass(q == 0 ? openvdb::GRID_FOG_VOLUME : openvdb::GRID_UNKNOWN);
            if (g.description)
                made->insertMeta("description", openvdb::StringMetadata(g.description));
            out.push_back(made);
        }
        openvdb::MetaMap file_meta;
        file_meta.insertMeta("creator", openvdb::StringMetadata("clscatter"));
        if (meta) {
            file_meta.insertMeta("sigma_e", openvdb::DoubleMetadata(meta->sigma_e));
            file_meta.insertMeta("sun_direction",
                                 openvdb::Vec3DMetadata(openvdb::Vec3d(meta->sun_dir[0],
                                                                       meta->sun_dir[1],
                                                                       meta->sun_dir[2])));
            file_meta.insertMeta("light_units", openvdb::StringMetadata(
                                                    "per unit white sun (linear RGB)"));
        }
        openvdb::io::File file(path);
        file.write(out, file_meta);
        file.close();
    } catch (const std::bad_alloc &) {
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s", one_line(p + ": out of memory").c_str());
    } catch (const std::exception &e) {
        return cls__fail(CLS_ERROR_IO, "%s",
                         one_line(p + ": cannot write the VDB file (" + e.what() + ")").c_str());
    } catch (...) {
        return cls__fail(CLS_ERROR_IO, "%s", one_line(p + ": cannot write the VDB file").c_str());
    }
    return CLS_OK;
}
