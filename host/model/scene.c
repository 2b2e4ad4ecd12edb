/* Scene: a world-space triangle soup in double precision, grouped into named
 * meshes, plus the optional camera and sun a glTF file may carry. */
#include "model/model.h"
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Every scene is allocated as a scene_box, whose first member is the struct of
 * internal.h: the loader's warnings live beside it, in this file only.
 * (If struct cls_scene gains `char *warnings; size_t warnings_len;`, this box goes.) */
typedef struct scene_box {
    struct cls_scene s;
    char *warnings;           /* newline-separated lines, NULL = none */
    size_t warnings_len;
    char *left_out;           /* "NAME\tWHY" lines, NULL = none */
    size_t left_out_len;
    char camera_name[128], sun_name[128]; /* the file's names for has_camera, has_sun */
} scene_box;

static scene_box *box_of(const cls_scene *scene) { return (scene_box *)(void *)(uintptr_t)scene; }

cls_status cls_scene_create(cls_scene **out)
{
    if (!out)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_scene_create: out is NULL");
    scene_box *b = calloc(1, sizeof *b);
    *out = b ? &b->s : NULL;
    if (!*out)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "cls_scene_create: out of memory");
    return CLS_OK;
}

void cls_scene_destroy(cls_scene *scene)
{
    if (!scene)
        return;
    for (size_t i = 0; i < scene->nmesh; i++)
        free(scene->mesh[i].name);
    free(scene->mesh);
    free(scene->tri);
    cls__camera_anim_free(scene->anim);
    cls__volume_grid_free(scene->volume);
    free(box_of(scene)->warnings);
    free(box_of(scene)->left_out);
    free(box_of(scene));
}

/* Appends one line (declared for the glTF adapter in host/gltf_adapter.cpp). */
cls_status cls__scene_add_warning(cls_scene *scene, const char *line)
{
    if (!scene || !line)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls__scene_add_warning: NULL argument");
    scene_box *b = box_of(scene);
    size_t n = strlen(line), need = b->warnings_len + (b->warnings_len ? 1 : 0) + n + 1;
    char *w = realloc(b->warnings, need);
    if (!w)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "scene warnings: out of memory");
    if (b->warnings_len)
        w[b->warnings_len++] = '\n';
    memcpy(w + b->warnings_len, line, n + 1);
    b->warnings = w;
    b->warnings_len += n;
    return CLS_OK;
}

/* Appends "NAME\tWHY" to the left-out lines (declared in internal.h). */
cls_status cls__scene_add_left_out(cls_scene *scene, const char *name, const char *why)
{
    if (!scene || !name || !why)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls__scene_add_left_out: NULL argument");
    scene_box *b = box_of(scene);
    size_t n1 = strlen(name), n2 = strlen(why);
    size_t need = b->left_out_len + (b->left_out_len ? 1 : 0) + n1 + 1 + n2 + 1;
    char *w = realloc(b->left_out, need);
    if (!w)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "scene: out of memory");
    if (b->left_out_len)
        w[b->left_out_len++] = '\n';
    memcpy(w + b->left_out_len, name, n1);
    for (size_t i = 0; i < n1; ++i) /* a name with a tab or newline stays one field */
        if (w[b->left_out_len + i] == '\t' || w[b->left_out_len + i] == '\n')
            w[b->left_out_len + i] = ' ';
    w[b->left_out_len + n1] = '\t';
    memcpy(w + b->left_out_len + n1 + 1, why, n2 + 1);
    b->left_out = w;
    b->left_out_len += n1 + 1 + n2;
    return CLS_OK;
}

const char *cls_scene_left_out(const cls_scene *scene)
{
    return scene && box_of(scene)->left_out ? box_of(scene)->left_out : "";
}

/* The warnings of the files loaded into the scene, one a line ("" if none). */
const char *cls_scene_warnings(const cls_scene *scene)
{
    return scene && box_of(scene)->warnings ? box_of(scene)->warnings : "";
}

/* Grows *p (elem bytes each, capacity *cap) to hold at least need entries. */
static int grow(void **p, size_t *cap, size_t need, size_t elem)
{
    if (need <= *cap)
        return 1;
    size_t c = *cap ? *cap : 16;
    while (c < need) {
        if (c > SIZE_MAX / 2)
            return 0;
        c *= 2;
    }
    if (c > SIZE_MAX / elem)
        return 0;
    void *q = realloc(*p, c * elem);
    if (!q)
        return 0;
    *p = q;
    *cap = c;
    return 1;
}

cls_status cls__scene_add_mesh_d(cls_scene *scene, const char *name, const double *tri,
                                 size_t ntri)
{
    if (!name)
        name = "mesh";
    if (!scene || (ntri && !tri))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "mesh '%s': scene or triangles NULL", name);
    if (ntri == 0)
        return CLS_OK;
    for (size_t i = 0; i < 9 * ntri; i++)
        if (!isfinite(tri[i]))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "mesh '%s': non-finite coordinate in triangle %zu", name, i / 9);
    if (ntri > SIZE_MAX / 9 - scene->ntri)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "mesh '%s': too many triangles", name);
    size_t len = strlen(name) + 1;
    char *copy = malloc(len);
    if (copy)
        memcpy(copy, name, len);
    if (!copy || !grow((void **)&scene->tri, &scene->cap_tri, scene->ntri + ntri, 9 * sizeof(double)) ||
        !grow((void **)&scene->mesh, &scene->cap_mesh, scene->nmesh + 1, sizeof *scene->mesh)) {
        free(copy);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "mesh '%s': out of memory for %zu triangles",
                         name, ntri);
    }
    memcpy(scene->tri + 9 * scene->ntri, tri, 9 * ntri * sizeof(double));
    scene->mesh[scene->nmesh++] = (cls__mesh_info){copy, scene->ntri, ntri};
    scene->ntri += ntri;
    return CLS_OK;
}

cls_status cls_scene_add_triangles(cls_scene *scene, const char *name, const float *xyz,
                                   size_t vertex_count, const uint32_t *indices,
                                   size_t index_count)
{
    if (!name)
        name = "triangles";
    if (!scene)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_scene_add_triangles: scene is NULL");
    if ((vertex_count && !xyz) || (index_count && !indices))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "cls_scene_add_triangles '%s': xyz or indices is NULL", name);
    if (index_count % 3)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "cls_scene_add_triangles '%s': index_count %zu is not a multiple of 3",
                         name, index_count);
    for (size_t i = 0; i < index_count; i++)
        if (indices[i] >= vertex_count)
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "cls_scene_add_triangles '%s': index %u at position %zu out of "
                             "range (%zu vertices)", name, (unsigned)indices[i], i, vertex_count);
    if (index_count == 0)
        return CLS_OK;
    double *tri = index_count <= SIZE_MAX / (3 * sizeof(double))
                      ? malloc(index_count * 3 * sizeof(double)) : NULL;
    if (!tri)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "cls_scene_add_triangles '%s': out of memory",
                         name);
    for (size_t i = 0; i < index_count; i++)
        for (int k = 0; k < 3; k++)
            tri[3 * i + k] = xyz[3 * (size_t)indices[i] + k];
    cls_status s = cls__scene_add_mesh_d(scene, name, tri, index_count / 3);
    free(tri);
    return s;
}

size_t cls_scene_triangle_count(const cls_scene *scene) { return scene ? scene->ntri : 0; }

void cls_scene_bounds(const cls_scene *scene, double lo[3], double hi[3])
{
    for (int k = 0; k < 3; k++)
        lo[k] = hi[k] = 0.0;
    if (scene && scene->volume) /* a scene holds meshes or one volume (stages/points.c) */
        cls__volume_grid_bounds(scene->volume, lo, hi);
    if (!scene || !scene->ntri)
        return;
    for (int k = 0; k < 3; k++)
        lo[k] = hi[k] = scene->tri[k];
    for (size_t i = 0; i < 3 * scene->ntri; i++)
        for (int k = 0; k < 3; k++) {
            double v = scene->tri[3 * i + k];
            lo[k] = v < lo[k] ? v : lo[k];
            hi[k] = v > hi[k] ? v : hi[k];
        }
}

int cls_scene_camera(const cls_scene *scene, cls_camera *out)
{
    if (!scene || !scene->has_camera)
        return 0;
    if (out)
        *out = scene->camera;
    return 1;
}

int cls_scene_sun(const cls_scene *scene, cls_sun *out)
{
    if (!scene || !scene->has_sun)
        return 0;
    if (out)
        *out = scene->sun;
    return 1;
}

/* Keeps the file's names of the camera and the sun (NULL: unchanged), cut to
 * what the box holds (declared in model/model.h). */
void cls__scene_set_names(cls_scene *scene, const char *camera, const char *sun)
{
    if (!scene)
        return;
    scene_box *b = box_of(scene);
    if (camera)
        snprintf(b->camera_name, sizeof b->camera_name, "%s", camera);
    if (sun)
        snprintf(b->sun_name, sizeof b->sun_name, "%s", sun);
}

const char *cls_scene_camera_name(const cls_scene *scene)
{
    return scene && scene->has_camera ? box_of(scene)->camera_name : "";
}

const char *cls_scene_sun_name(const cls_scene *scene)
{
    return scene && scene->has_sun ? box_of(scene)->sun_name : "";
}
