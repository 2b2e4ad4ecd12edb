/* Files in and out: the strict glTF reader (C++ inside, io/gltf.cpp), PLY point
 * sets, images (EXR through OpenEXR, PNG through libpng) and phase tables as CSV.
 * Readers name the file in every error. Private: never installed. */
#ifndef CLS_IO_H
#define CLS_IO_H

#include "model/model.h"

#ifdef __cplusplus
extern "C" {
#endif

/* glTF (io/gltf.cpp) is read by the public cls_scene_load_gltf alone; a VDB
 * density grid (io/vdb.cpp) by cls_scene_load_vdb. */

/* VDB out (io/vdb.cpp): grids over one dense node lattice of dims nodes, node
 * (i, j, k) at world xf (i j k 1)^T (xf: row-major 3x4, index to world; any
 * affine map), values x fastest; zeros stay inactive; the first grid is
 * marked a fog volume. Writes exactly `path` (the caller handles the
 * temporary name and rename); `shown` (NULL = path) names it in messages. */
typedef struct cls__vdb_out {
    const char *name;         /* grid name */
    int channels;             /* 1: a float grid; 3: a vec3s grid */
    const float *v;           /* channels floats a node */
    const char *description;  /* grid metadata "description" (NULL = none) */
} cls__vdb_out;
typedef struct cls__vdb_meta {
    double sigma_e;
    double sun_dir[3];
} cls__vdb_meta;
cls_status cls__vdb_write(const char *path, const char *shown, const cls__vdb_out *grids,
                          int ngrids, const int dims[3], const double xf[12],
                          const cls__vdb_meta *meta);

/* Images: each writes exactly `path` (the caller handles the temporary name
 * and rename); opt is not NULL. EXR through OpenEXR (io/image_exr.cpp), PNG
 * through libpng (io/image_png.c). */
cls_status cls__exr_write(const cls_image *img, const char *path,
                          const cls_image_write_options *opt);
cls_status cls__png_write(const cls_image *img, const char *path,
                          const cls_image_write_options *opt);

/* " (a FIFO)", " (a directory)", " (a device)", " (a socket)" for a stat mode
 * that is not a regular file ("" otherwise), for messages (io/files.c). */
const char *cls__file_kind(unsigned mode);

/* Opens path for reading, refusing anything but a regular file before a byte
 * is read (a FIFO's open does not wait, /dev/zero is never read); `what`
 * ("phase table", may be NULL) names the input in messages. *fd is a plain
 * blocking descriptor, *size the file's size then. */
cls_status cls__open_regular(const char *path, const char *what, int *fd, long long *size);

/* Phase tables (io/phase_csv.c): theta_deg, r, g, b rows. */
typedef struct cls__phase_csv {
    size_t n;
    double *theta; /* radians, increasing 0..pi */
    double *val;   /* 3n, normalised relative-to-isotropic values */
} cls__phase_csv;
cls_status cls__phase_read_csv(const char *path, cls__phase_csv *t);
/* The same from text in memory (`name` for messages). */
cls_status cls__phase_parse_csv(const char *text, size_t len, const char *name, cls__phase_csv *t);
void cls__phase_free_csv(cls__phase_csv *t);

#ifdef __cplusplus
}
#endif
#endif
