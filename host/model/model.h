/* The objects the public API hands out: the scene (triangles and what came with
 * them), the point set, and the image, with the helpers that build them. Every
 * layer above reads these structs; nothing here launches a kernel or reads a
 * file. Private: never installed. */
#ifndef CLS_MODEL_H
#define CLS_MODEL_H

#include "core/core.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- the generalised winding number of a triangle soup (model/winding.c):
 * cls__winding_exact sums every triangle's solid angle; a tree built once
 * answers cls__winding_at with clusters beyond beta radii as dipoles
 * (beta <= 0: exact, through the tree). tri: 9 doubles a triangle, kept by
 * the caller while the tree lives. */
typedef struct cls__winding cls__winding;
double cls__winding_exact(const double *tri, size_t ntri, const double p[3]);
cls_status cls__winding_build(const double *tri, size_t ntri, cls__winding **out);
double cls__winding_at(const cls__winding *w, const double p[3], double beta);
void cls__winding_free(cls__winding *w);
/* The tree's opening distance for inside tests (radii of a cluster), and
 * the margin about 1/2 within which a node's answer is recomputed exactly:
 * the dipoles' error at beta 3 stays below a quarter of it (0.0098 measured
 * on a sphere with holes; 0.031 at beta 2, 0.0042 at 4; tests/test_pipeline.c,
 * test_winding_tree_matches_exact), so the tree decides as the exact sum does. */
#define CLS_WINDING_BETA 3.0
#define CLS_WINDING_MARGIN 0.1

/* ---- scene: triangle soup in double precision, world space (model/scene.c) */
typedef struct cls__mesh_info {
    char *name;               /* mesh name (or node name when the mesh has none) */
    size_t first_tri, tri_count;
} cls__mesh_info;

/* ---- a density volume (a VDB float grid, io/vdb.cpp), held densely over the
 * index box of its active voxels; sampled by model/volume.c */
typedef struct cls__volume_grid {
    int lo[3], n[3];          /* index box: voxels lo .. lo + n - 1 */
    float *v;                 /* n[0] n[1] n[2] values, x fastest; 0 outside the box */
    double m[12];             /* index -> world, row-major 3x4: w = M (i j k)^T + t */
    double inv[12];           /* world -> index, the same layout */
    double vmax;              /* the largest value (before `scale`) */
    double scale;             /* D = value x scale: 1, or 1 / vmax when vmax > 1 */
    double volume;            /* world volume of the voxels with a value > 0 */
    size_t active;            /* active voxels of the grid */
    char grid[128];           /* the grid's name */
    char path[1024];          /* the file */
} cls__volume_grid;

struct cls_scene {
    size_t ntri, cap_tri;
    double *tri;              /* 9 doubles a triangle */
    size_t nmesh, cap_mesh;
    cls__mesh_info *mesh;
    int has_camera;
    cls_camera camera;
    int has_sun;
    cls_sun sun;
    struct cls__camera_anim *anim; /* the camera's animation (model/camera_anim.c), NULL = none */
    cls__volume_grid *volume; /* NULL unless a VDB was loaded (cls_scene_load_vdb) */
};

/* The volume's world bounds: where its trilinear field can be non-zero, the
 * active voxels' index box grown by one voxel (voxel centres +- 1) through
 * the transform, the axis box of its eight corners. */
void cls__volume_grid_bounds(const cls__volume_grid *g, double lo[3], double hi[3]);
/* The value D at world position w: trilinear in index space between voxel
 * centres, 0 beyond the box, times g->scale. */
double cls__volume_grid_sample(const cls__volume_grid *g, const double w[3]);
void cls__volume_grid_free(cls__volume_grid *g);

/* Appends a mesh (world-space triangles, 9 doubles each). Rejects non-finite values. */
cls_status cls__scene_add_mesh_d(cls_scene *scene, const char *name, const double *tri,
                                 size_t ntri);
/* Records a mesh the loader left out and why, for cls_scene_left_out(). */
cls_status cls__scene_add_left_out(cls_scene *scene, const char *name, const char *why);
/* Records a warning line for cls_scene_warnings(). */
cls_status cls__scene_add_warning(cls_scene *scene, const char *line);
/* Records the file's names of the camera and the sun, for cls_scene_camera_name()
 * and cls_scene_sun_name(); NULL leaves one as it is. */
void cls__scene_set_names(cls_scene *scene, const char *camera, const char *sun);

/* out = a b, 4x4 column-major as glTF stores node.matrix (out may be a or b). */
void cls__mat4_mul(const double a[16], const double b[16], double out[16]);

/* ---- the camera's animation (model/camera_anim.c): the glTF animation
 * channels that move the camera's node or one of its ancestors, evaluated
 * at a time. The reader (io/gltf.cpp) checks the data; this only samples. */
enum { CLS__ANIM_TRANSLATION = 0, CLS__ANIM_ROTATION, CLS__ANIM_SCALE };
enum { CLS__ANIM_LINEAR = 0, CLS__ANIM_STEP, CLS__ANIM_CUBICSPLINE };

typedef struct cls__anim_channel {
    size_t node;              /* index into cls__camera_anim.node */
    int path;                 /* CLS__ANIM_TRANSLATION, ... */
    int interp;               /* CLS__ANIM_LINEAR, ... */
    size_t n;                 /* keyframes */
    double *time;             /* n seconds, strictly increasing */
    double *value;            /* n x (3 or 4) values; CUBICSPLINE: n x 3 x (3 or 4),
                                 in-tangent, value, out-tangent of each key */
} cls__anim_channel;

typedef struct cls__anim_node {
    int has_matrix;           /* node.matrix given (such a node is never animated) */
    double matrix[16];        /* column-major */
    double t[3], r[4], s[3];  /* the rest pose otherwise; r is a unit quaternion xyzw */
} cls__anim_node;

typedef struct cls__camera_anim {
    size_t nnode;
    cls__anim_node *node;     /* the path from a root (first) to the camera's node (last) */
    size_t nchan;
    cls__anim_channel *chan;
    double t_start, t_end;    /* first and last keyframe over the channels */
    double yfov_deg;
    char source[512];         /* "FILE: animation 0 'name'", for messages */
} cls__camera_anim;

void cls__camera_anim_free(struct cls__camera_anim *a);
/* The camera at time t (clamped to the keyframes): CLS_ERROR_GLTF when the
 * pose there gives no direction (a zero scale). */
cls_status cls__camera_anim_eval(const cls__camera_anim *a, double t, cls_camera *out);

/* ---- points (model/points.c) */
typedef struct cls__points_mesh {   /* what one named mesh got (cls_points_mesh_stats) */
    char name[128];
    size_t triangles, points;
    double thickness, volume, spacing_needed;
    const char *rule;               /* static string */
} cls__points_mesh;

/* What the density field is made of besides the distance (cls_points.field). */
/* An optically thin cloud still needs a shape: at least this many points
 * across its largest extent (a blob of 4 points renders as a blurred box);
 * the quality below which that leaves fewer than 2 (points.c, ply.c). */
#define CLS_EXTENT_POINTS 32.0
#define CLS_QUALITY_MIN (2.0 / CLS_EXTENT_POINTS)

typedef struct cls__field_spec {
    double dens;              /* base density */
    double noise;             /* fBm amplitude in [0, 1]; 0 = none */
    double nscale;            /* fBm base wavelength, local units */
    double edge;              /* soft-edge width, local units; 0 = hard */
    uint32_t seed;
    double quality;           /* the fill's quality: the render's finest octave follows
                                 it (render.c view_octaves); 0 = 1 */
} cls__field_spec;

struct cls_points {
    size_t n;
    double origin[3];         /* world position of local (0,0,0): the cloud's bbox centre */
    double spacing;
    float *p, *d, *cd, *ci, *co, *l, *r;   /* SoA; xyz arrays are 3n */
    /* The two lobes of the scattered light (cls_points_view): co1 l1 co2 l2
     * 3n, r1 r2 n; all NULL for one lobe (cls__points_set_lobes). */
    float *co1, *l1, *r1, *co2, *l2, *r2;
    int solved;
    double sigma_e;           /* of the last solve (0 before) */
    int iteration;            /* cls_iteration of the last solve */
    double sun_dir[3];        /* travel direction used for Cd */
    cls_phase phase;          /* of the last solve; path points into phase_path */
    char phase_path[1024];
    /* how the spacing was chosen (cls_points_get_stats); empty for PLY and arrays */
    char spacing_rule[320];
    char source[1024];        /* the PLY file the points were read from; empty otherwise */
    double quality, plan_sigma_e, planned_points;
    /* The largest extent of the scene the points were filled from (its meshes'
     * or volume's bounds, the size the user gave sigma_e_rel against and the
     * spacing plan used); 0 = unknown (arrays, a foreign PLY): the points' own
     * bounds stand in (cls__points_extent). */
    double extent;
    size_t nmesh;
    cls__points_mesh *mesh;
    const char *rule_name;    /* static string; NULL = "" */
    double planned_pairs, footprint;
    char warnings[2048];      /* cls_points_warnings: one a line */
    /* The cloud's own density field, which the render evaluates at the
     * pixels' resolution (kernels/field.cl): the signed distance to the
     * meshes' surface on the lattice, and the noise and edge the points'
     * densities were made with, D = dens x noise x edge(sdf). sdf is NULL
     * where there is none (a volume, arrays, a foreign PLY): the render then
     * reads the density resampled from the points. */
    float *sdf;               /* n distances in local units, < 0 inside */
    size_t nshell;
    float *shell;             /* nshell x 4: x y z sdf of the outside nodes next to the cloud */
    cls__field_spec field;
};
cls_status cls__points_alloc(size_t n, cls_points **out);
/* on: allocates the two lobes' arrays (zeroed; kept when there); off: frees
 * them. */
cls_status cls__points_set_lobes(cls_points *pts, int on);
/* Local-frame bounds of the points (lo/hi over positions; zeros when empty). */
void cls__points_bounds(const cls_points *pts, double lo[3], double hi[3]);
/* The cloud's largest extent, the one size that sigma_e_rel and the default
 * extinction are relative to (the spacing plan, the solve, the path tracer):
 * pts->extent, else the largest side of the points' bounds, at least the
 * spacing. */
double cls__points_extent(const cls_points *pts);

/* ---- the surface as a signed distance on the lattice (model/surface.c) */
/* Each triangle's bounding ball (world space, 9 doubles a triangle, less
 * shift; shift may be NULL): out gets 4 doubles a triangle, the centre (the
 * vertices' mean) and a radius grown past its rounding, so that a point or
 * ray beyond the ball is certainly beyond the triangle (model/surface.c). */
void cls__triangle_balls(const double *tri, size_t ntri, const double shift[3], double *out);

/* sdf (n[0] n[1] n[2] nodes, x fastest, node (i,j,k) at x0 + (i,j,k) h in the
 * local frame, world = local + ctr) from the triangles (world space, 9 doubles
 * each) and the inside flags: exact distances at the nodes next to the
 * surface (and, given the chamfer depth in spacings, down to a spacing below
 * a soft edge's ramp), the chamfer estimate deeper, +infinity for outside
 * nodes away from it. Negative inside. */
cls_status cls__surface_sdf(const double *tri, size_t ntri, const double ctr[3], const int n[3],
                            const double x0[3], double h, const unsigned char *inside,
                            const float *depth, double ramp, float *sdf);

/* ---- the phase function as a value (model/phase_spec.c) */
/* Records the solve's phase in pts (copying a table path). */
void cls__points_set_phase(cls_points *pts, const cls_phase *ph);
/* "hg:0.7", "draine:20", "table:FILE", "isotropic" or "default". */
void cls__phase_format(const cls_phase *ph, char *buf, size_t cap);

/* ---- images (model/image.c; written by io/image_write.c) */
struct cls_image {
    int width, height;
    float *px;                /* CLS_CHANNELS floats a pixel */
};

#ifdef __cplusplus
}
#endif
#endif
