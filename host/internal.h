/* Internal declarations shared by the host sources. Not installed. */
#ifndef CLS_INTERNAL_H
#define CLS_INTERNAL_H

#include "clscatter.h"
#include <stdarg.h>
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Records a formatted message for cls_last_error() and returns s. */
cls_status cls__fail(cls_status s, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
void cls__clear_error(void);

/* ---- scene: triangle soup in double precision, world space */
typedef struct cls__mesh_info {
    char *name;               /* mesh name (or node name when the mesh has none) */
    size_t first_tri, tri_count;
} cls__mesh_info;

struct cls_scene {
    size_t ntri, cap_tri;
    double *tri;              /* 9 doubles a triangle */
    size_t nmesh, cap_mesh;
    cls__mesh_info *mesh;
    int has_camera;
    cls_camera camera;
    int has_sun;
    cls_sun sun;
};

/* Appends a mesh (world-space triangles, 9 doubles each). Rejects non-finite values. */
cls_status cls__scene_add_mesh_d(cls_scene *scene, const char *name, const double *tri,
                                 size_t ntri);

/* Records a mesh the loader left out and why, for cls_scene_left_out(). */
cls_status cls__scene_add_left_out(cls_scene *scene, const char *name, const char *why);

/* Records a warning line for cls_scene_warnings(). */
cls_status cls__scene_add_warning(cls_scene *scene, const char *line);

/* glTF adapter (C++ inside, host/gltf_adapter.cpp). Errors name the file. */
cls_status cls__gltf_load(cls_scene *scene, const char *path, const char *select);

/* ---- points */
typedef struct cls__points_mesh {   /* what one named mesh got (cls_points_mesh_stats) */
    char name[128];
    size_t triangles, points;
    double thickness, volume, spacing_needed;
    const char *rule;               /* static string */
} cls__points_mesh;

struct cls_points {
    size_t n;
    double origin[3];         /* world position of local (0,0,0): the cloud's bbox centre */
    double spacing;
    float *p, *d, *cd, *ci, *co, *l, *r;   /* SoA; xyz arrays are 3n */
    int solved;
    double sigma_e;           /* of the last solve (0 before) */
    int iteration;            /* cls_iteration of the last solve */
    double sun_dir[3];        /* travel direction used for Cd */
    cls_phase phase;          /* of the last solve; path points into phase_path */
    char phase_path[1024];
    /* how the spacing was chosen (cls_points_get_stats); empty for PLY and arrays */
    char spacing_rule[320];
    double quality, plan_sigma_e, planned_points;
    size_t nmesh;
    cls__points_mesh *mesh;
};
/* Records the solve's phase in pts (copying a table path). */
void cls__points_set_phase(cls_points *pts, const cls_phase *ph);
/* "hg:0.7", "draine:20", "table:FILE", "isotropic" or "default". */
void cls__phase_format(const cls_phase *ph, char *buf, size_t cap);
cls_status cls__points_alloc(size_t n, cls_points **out);

/* ---- images: OpenImageIO adapter (C++ inside, host/image_io.cpp) */
struct cls_image {
    int width, height;
    float *px;                /* CLS_CHANNELS floats a pixel */
};
/* Writes exactly `path` (the caller handles the temporary name and rename).
 * `format` is "exr" or "png". */
cls_status cls__image_write_oiio(const cls_image *img, const char *path, const char *format,
                                 const cls_image_write_options *opt);

/* "dir/name.ext" -> "dir/.name.tmp<pid>.ext" (malloc'd; NULL when out of memory):
 * outputs are written there and renamed, so a failure leaves no half file. */
char *cls__temp_path(const char *path);
/* Renames the finished temporary file tmp (from cls__temp_path) over path, or
 * removes it when that fails; frees tmp either way. */
cls_status cls__commit_temp(char *tmp, const char *path);
cls_status cls__finish_temp(FILE *f, int ok, char *tmp, const char *path, const char *what);

/* ---- small helpers */
double cls__now(void);                 /* monotonic seconds */
int cls__ends_with_ci(const char *s, const char *suffix);

#ifdef __cplusplus
}
#endif
#endif
