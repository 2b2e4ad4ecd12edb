/*
 * clscatter - cloud rendering by point-to-point Mie/isotropic scattering (OpenCL).
 *
 * Usage guide (tests/consumer/consumer.c is this example as a program that
 * builds against the installed library and runs in the tests)
 * -----------
 *   cls_context *ctx;  cls_context_options copt = {0};        // zero = defaults
 *   if (cls_context_create(&copt, &ctx) != CLS_OK) puts(cls_last_error());
 *
 *   cls_scene *scene;  cls_scene_create(&scene);
 *   cls_scene_add_default_cloud(scene);       // or cls_scene_load_gltf(scene, "cloud.glb", NULL)
 *
 *   cls_points *pts;   cls_points_options popt = {0};
 *   cls_points_create(scene, &popt, &pts);                     // stage 1: fill the meshes
 *
 *   cls_solve_options sopt = {0};
 *   cls_solve(ctx, pts, &sopt, NULL);                          // stage 2: scattering passes
 *
 *   cls_render_options ropt = {0};  cls_image *img;
 *   cls_render(ctx, pts, &ropt, &img, NULL);                   // stage 3: ray march
 *   cls_image_write(img, "cloud.png", NULL);                   // exposure CLS_DEFAULT_EXPOSURE
 *
 *   cls_image_destroy(img); cls_points_destroy(pts);
 *   cls_scene_destroy(scene); cls_context_destroy(ctx);
 *
 * The zero defaults are the clscatter tool's, except for the look of the
 * points: the tool adds fBm noise and a soft edge (CLS_TOOL_NOISE,
 * CLS_TOOL_EDGE_REL, CLS_TOOL_SEED), where the library's zero means none.
 *
 * Conventions
 *  - Every call returns a cls_status; cls_status_string() names it and
 *    cls_last_error() (per thread) says what went wrong, naming the file, or the
 *    option by its struct field ("spp: 0 must lie in 1..16777216").
 *  - Option structs are zero-initialised for defaults; a zero field means "default".
 *  - Every destroy accepts NULL. The library never prints and never exits.
 *  - Solved point data is stored per unit white sun: a render may change the sun
 *    colour and the camera without solving again (light is linear in the sun colour).
 */
#ifndef CLSCATTER_H
#define CLSCATTER_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The version, which CMake checks against project(VERSION) at configure time
 * (cmake/CheckVersion.cmake), so the two cannot disagree. */
#define CLS_VERSION_MAJOR 0
#define CLS_VERSION_MINOR 1
#define CLS_VERSION_PATCH 0
#define CLS__STR(x) #x
#define CLS__XSTR(x) CLS__STR(x)
/* "0.1.0" */
#define CLS_VERSION                                                                   \
    CLS__XSTR(CLS_VERSION_MAJOR) "." CLS__XSTR(CLS_VERSION_MINOR) "." CLS__XSTR(CLS_VERSION_PATCH)

/* The version of the library linked in (CLS_VERSION when it was built): a
 * program can compare it with the CLS_VERSION of the header it was compiled
 * against. */
const char *cls_version(void);

typedef enum cls_status {
    CLS_OK = 0,
    CLS_ERROR_INVALID_ARGUMENT,  /* an impossible parameter: see cls_last_error()      */
    CLS_ERROR_OUT_OF_MEMORY,     /* host allocation failed                             */
    CLS_ERROR_IO,                /* a file could not be read or written                */
    CLS_ERROR_GLTF,              /* a glTF file is malformed                           */
    CLS_ERROR_UNSUPPORTED,       /* valid input using something we do not implement    */
    CLS_ERROR_EMPTY_SCENE,       /* no cloud geometry, or no point inside it           */
    CLS_ERROR_NO_PLATFORM,       /* no OpenCL platform (ICD loader found none)         */
    CLS_ERROR_NO_DEVICE,         /* no OpenCL device matching the request              */
    CLS_ERROR_OPENCL,            /* an OpenCL call failed: cls_context_cl_error()      */
    CLS_ERROR_BUILD_PROGRAM,     /* kernel build failed: cls_context_build_log()       */
    CLS_ERROR_DEVICE_OUT_OF_MEMORY, /* a device buffer does not fit: size in the message */
    CLS_ERROR_IMAGE,             /* image encoding failed                              */
    CLS_STATUS_COUNT
} cls_status;

const char *cls_status_string(cls_status s);
/* The message of the last failing call on this thread ("" if none). */
const char *cls_last_error(void);
/* The CL_* name of a raw OpenCL error code ("CL_UNKNOWN_ERROR" if unknown). */
const char *cls_cl_error_name(int cl_error);

/* ---------------------------------------------------------------- context */
typedef struct cls_context cls_context;

typedef struct cls_context_options {
    /* Platform and device: NULL = the CLSCATTER_PLATFORM / CLSCATTER_DEVICE
     * environment variable, else the first. A decimal string is an index; "cpu",
     * "gpu" and "accelerator" (devices only) ask for a kind; anything else is a
     * case-insensitive substring of the name. */
    const char *platform;
    const char *device;
    /* Extra OpenCL build options appended to the library's own (NULL = none). */
    const char *build_options;
    /* The folder of the cache of results that do not change between runs
     * (the cone-averaged phase tables, keyed by all their inputs): NULL = the
     * environment: CLSCATTER_CACHE_DIR (set and empty = no cache), else
     * $XDG_CACHE_HOME/clscatter, else $HOME/.cache/clscatter; "" = no cache.
     * A folder that cannot be made or written only means computing again. */
    const char *cache_dir;
} cls_context_options;

/* On CLS_ERROR_BUILD_PROGRAM *out is still set, so that the build log can be
 * read; destroy it. On any other error *out is NULL. */
cls_status cls_context_create(const cls_context_options *opt, cls_context **out);
void cls_context_destroy(cls_context *ctx);
/* The raw cl_int of the last failing OpenCL call (0 if none). */
int cls_context_cl_error(const cls_context *ctx);
/* The program build log of the last build ("" if none). */
const char *cls_context_build_log(const cls_context *ctx);
/* Where the phase table last made ready came from: "read from the cache
 * PATH", or "computed in S s (WHY NOT READ), cached in PATH" (or "not
 * cached: WHY"), or "computed in S s (no cache)"; "" before any. */
const char *cls_context_phase_note(const cls_context *ctx);
const char *cls_context_device_name(const cls_context *ctx);
const char *cls_context_platform_name(const cls_context *ctx);

/* ---------------------------------------------------------------- scene */
typedef struct cls_scene cls_scene;

typedef struct cls_camera {
    double eye[3], target[3];
    double up[3];             /* the image's up, projected square to the view; zero =
                                 +Y; one along target - eye turns to +X             */
    double yfov_deg;          /* vertical field of view */
} cls_camera;

typedef struct cls_sun {
    double direction[3];      /* direction the light travels (from the sun towards the scene) */
    double color[3];          /* linear RGB */
    double intensity;         /* multiplies color; 0 reads as 1 ("not given"), so a
                                 front end refuses a typed 0, as clscatter does; from
                                 a glTF file: its lux / CLS_SUN_UNIT_LUX            */
} cls_sun;

/* Light units. A glTF directional light's intensity is an illuminance in lux
 * (KHR_lights_punctual). Blender writes a sun of strength S W/m2 as
 * CLS_LUMENS_PER_WATT x S lux, and reads it back the same way. The renderer's
 * images are radiance per unit sun intensity, and a PNG is tone-mapped with
 * 1 - exp(-exposure x radiance), exposure CLS_DEFAULT_EXPOSURE by default: a sun
 * of intensity 1 at that exposure is the image of CLS_DEFAULT_EXPOSURE W/m2 at
 * exposure 1, Blender's default (0 EV). So intensity 1 stands for
 * CLS_SUN_UNIT_LUX = 683 x CLS_DEFAULT_EXPOSURE lux, and a Blender scene's sun
 * is exposed as Blender shows it. */
#define CLS_DEFAULT_EXPOSURE 8.0
#define CLS_LUMENS_PER_WATT 683.0
#define CLS_SUN_UNIT_LUX (CLS_LUMENS_PER_WATT * CLS_DEFAULT_EXPOSURE)

typedef struct cls_gltf_options {
    /* Comma-separated mesh or node names whose geometry is cloud. NULL = the
     * default rule: a mesh instance is cloud when its node or mesh name contains
     * "cloud" (any case) or its node, mesh or material says in extras
     * {"clscatter": {"cloud": true}}; "cloud": false always excludes it; when no
     * mesh of the file is marked either way, every mesh is cloud. Meshes left
     * out are not decoded (no triangles kept): cls_scene_left_out() lists them. */
    const char *select;
    /* Bytes the load may take, 0 = 2 GiB. Estimated from the JSON before any
     * geometry is decoded (the file, the buffers read, the decoded accessors,
     * and 144 bytes a world triangle, instances counted); a file past it is
     * refused with CLS_ERROR_OUT_OF_MEMORY and the estimate in the message. */
    size_t max_memory;
    /* 1: read only the view, the camera and the light: no mesh is decoded and a
     * file without cloud geometry loads (for rendering saved points from a
     * scene's camera). */
    int view_only;
} cls_gltf_options;

cls_status cls_scene_create(cls_scene **out);
void cls_scene_destroy(cls_scene *scene);
/* Adds every triangle of every selected mesh instance of a .gltf/.glb file, world
 * transforms applied; reads the first perspective camera and the first
 * KHR_lights_punctual directional light when present. Reads only the default
 * scene's node tree, its meshes' POSITION/indices and what they reference, and
 * strictly; a file whose triangles have no inside (none, all zero-area, or all
 * in one plane) is refused with CLS_ERROR_EMPTY_SCENE. */
cls_status cls_scene_load_gltf(cls_scene *scene, const char *path, const cls_gltf_options *opt);
typedef struct cls_vdb_options {
    const char *grid;         /* the float grid to read; NULL = "density" */
} cls_vdb_options;
/* Reads one float grid of an OpenVDB file as the scene's cloud: a density
 * volume beside (instead of) triangle meshes; a scene holds one. The grid's
 * transform, any linear (affine) map, places it in the world; a frustum map
 * is refused. Values are densities: a voxel value of 1 is the renderer's
 * D = 1 (extinction sigma_e); a grid that peaks above 1 is divided by its peak
 * (a warning says so and by what: multiply sigma_e by it for the file's
 * optical depth). Refused, with the file in the message: not a VDB file or a
 * truncated one (CLS_ERROR_IO), no grid of that name (CLS_ERROR_INVALID_ARGUMENT,
 * listing the grids), a grid of another type, a level set or a non-zero
 * background (CLS_ERROR_UNSUPPORTED), a value that is NaN, infinite, negative
 * or above 1e6 (CLS_ERROR_INVALID_ARGUMENT), no active voxel or only zeros
 * (CLS_ERROR_EMPTY_SCENE), an active box of more than 2^28 voxels
 * (CLS_ERROR_OUT_OF_MEMORY). cls_points_create fills the volume: lattice
 * points over its world bounds where the grid, sampled trilinearly, is > 0. */
cls_status cls_scene_load_vdb(cls_scene *scene, const char *path, const cls_vdb_options *opt);
/* Warnings of the files loaded so far, one line each ("FILE: what was skipped
 * or ignored", e.g. a POINTS primitive, an unusable camera), separated by '\n';
 * "" if none or scene is NULL. Valid until the next load or the destruction. */
const char *cls_scene_warnings(const cls_scene *scene);
/* The meshes the loads left out, one a line "NAME<TAB>WHY" ("" if none). Valid
 * until the next load or the destruction. */
const char *cls_scene_left_out(const cls_scene *scene);
/* Adds the built-in cumulus (a union of overlapping spheres, about 2 units wide). */
cls_status cls_scene_add_default_cloud(cls_scene *scene);
/* Adds triangles (xyz triples, world space). Mesh name is used by stats. */
cls_status cls_scene_add_triangles(cls_scene *scene, const char *name, const float *xyz,
                                   size_t vertex_count, const uint32_t *indices,
                                   size_t index_count);
size_t cls_scene_triangle_count(const cls_scene *scene);
void cls_scene_bounds(const cls_scene *scene, double lo[3], double hi[3]);
/* 1 and the value when the scene file gave one, else 0. */
int cls_scene_camera(const cls_scene *scene, cls_camera *out);
int cls_scene_sun(const cls_scene *scene, cls_sun *out);
/* The scene camera's animation: the glTF animation whose channels move the
 * camera's node or one of its ancestors (translation, rotation, scale;
 * LINEAR, STEP, CUBICSPLINE). 1 and the times of its first and last
 * keyframes in seconds (either pointer may be NULL) when the file gave one,
 * else 0. An animation the loader could not use left a warning
 * (cls_scene_warnings) saying why, and no animation. */
int cls_scene_camera_animation(const cls_scene *scene, double *t_start, double *t_end);
/* The animated camera at time_s seconds of the file's timeline (before the
 * first keyframe and after the last, the nearest pose holds). The field of
 * view is the camera's, which glTF does not animate. */
cls_status cls_scene_camera_at(const cls_scene *scene, double time_s, cls_camera *out);
/* What the file calls that camera and sun, for messages: the glTF camera's or
 * light's name, else its node's, else its element ("cameras[0]",
 * "extensions.KHR_lights_punctual.lights[1]"); "" when cls_scene_camera / cls_scene_sun
 * gives none. Valid until the next load or the destruction. */
const char *cls_scene_camera_name(const cls_scene *scene);
const char *cls_scene_sun_name(const cls_scene *scene);

/* ---------------------------------------------------------------- points (stage 1) */
typedef struct cls_points cls_points;

struct cls_render_options; /* below: the render a fill is for */
typedef struct cls_points_options {
    /* Lattice spacing h in scene units; 0 = chosen from the scene: the finest of
     * 0.3 mean free paths 1/(sigma_e D) and, per mesh, its thinnest part / 3.5
     * (so thin parts get >= 3 points across), each divided by `quality`, at most
     * the extent / 32 (a shape even when optically thin), and coarsened to stay within `pair_budget` and
     * `point_budget`.
     * cls_points_get_stats says which rule set it. One lattice serves the scene:
     * where meshes need different spacings the finest is used. */
    double spacing;
    double spacing_rel;       /* if > 0: spacing = spacing_rel * largest extent      */
    double density;           /* base density D in (0,1]; 0 = 1                      */
    double noise;             /* fBm amplitude in [0,1]; 0 = none; < 0 = none        */
    double noise_scale;       /* fBm base wavelength in scene units; 0 = size / 3    */
    double edge;              /* soft-edge width in scene units; 0 = none            */
    double edge_rel;          /* if > 0: edge = edge_rel * largest extent            */
    uint32_t seed;            /* noise seed                                          */
    size_t max_points;        /* refuse above this many; 0 = 16 M                    */
    double quality;           /* automatic spacing: h scales as 1/quality; 0 = 1      */
    double sigma_e;           /* the solve's extinction (for the mean-free-path rule);
                                 0 = 12 / size, the solve's default                   */
    double sigma_e_rel;       /* if > 0: sigma_e = sigma_e_rel / largest extent       */
    size_t point_budget;      /* automatic spacing plans at most this many points
                                 (from the meshes' volume); 0 = 1 M (2^20)           */
    double pair_budget;       /* automatic spacing: at most this many point pairs a
                                 pass (estimated at eps 0.05, from a sample of the
                                 cloud) by coarsening; a thin part it leaves under 2.5
                                 points across gets a warning (cls_points_warnings),
                                 unless keep_thin; 0 = 1e8                             */
    /* The render these points are for (NULL = none: the rules above alone). Its
     * camera (camera_set, else the default view framing the cloud) and image height
     * give the pixel footprint at the cloud's nearest point, distance x 2 tan(yfov/2)
     * / height: the automatic spacing is at least CLS_FOOTPRINT_SPACING footprints /
     * quality (a lattice finer than a pixel adds no detail the image can show), but
     * never leaves a thin part under 2.5 points across. Checked as
     * cls_render_check_options checks it. */
    const struct cls_render_options *view;
    int keep_thin;            /* 1: the thinnest part keeps >= 2.5 points across, over
                                 the pair budget (its cost is the user's)             */
    /* Called as the meshes are measured and filled (may be NULL): stage, done, total. */
    void (*progress)(void *user, const char *stage, int done, int total);
    void *progress_user;
} cls_points_options;

/* Pixel footprints a lattice spacing may be at least (cls_points_options.view):
 * one, the Nyquist match of a lattice to the image's pixels. */
#define CLS_FOOTPRINT_SPACING 1.0

/* The fBm noise amplitude, soft-edge width (relative to the cloud's largest
 * extent) and noise seed the clscatter tool gives points it is not told about.
 * The library's zero means no noise and a hard edge (the body the analytic
 * tests need), so a program that wants the tool's look sets these. */
#define CLS_TOOL_NOISE 0.35
#define CLS_TOOL_EDGE_REL 0.03
#define CLS_TOOL_SEED 1u

cls_status cls_points_create(const cls_scene *scene, const cls_points_options *opt,
                             cls_points **out);
/* A point set from arrays: n positions (xyz, world space), densities in [0, 1]
 * (NULL = 1), and the spacing h each point stands for (the volume h^3). For
 * particle systems and other generators. */
cls_status cls_points_from_arrays(size_t n, const double *xyz, const float *density,
                                  double spacing, cls_points **out);
void cls_points_destroy(cls_points *pts);
size_t cls_points_count(const cls_points *pts);
double cls_points_spacing(const cls_points *pts);

/* How cls_points_create chose the spacing, and what each mesh got. */
typedef struct cls_points_stats {
    double spacing;
    const char *rule;         /* the rule that set it, e.g. "thinnest part of mesh 'ear':
                                 ..."; "" for points read from PLY or arrays         */
    double quality;           /* 0 when not created from a scene                      */
    double sigma_e;           /* the extinction the spacing was planned for           */
    double planned_points;    /* meshes' volume / h^3                                 */
    size_t meshes;            /* entries for cls_points_mesh_stats (one per name)     */
    /* The rule that set the spacing, in short: "given", "mean free path", "thinnest
     * part", "extent", "camera", "pair budget" or "point budget"; "" as rule. */
    const char *rule_name;
    double planned_pairs;     /* pairs a pass estimated at eps 0.05 (0 when unknown)  */
    double footprint;         /* the view's pixel footprint at the cloud; 0 = no view */
} cls_points_stats;
typedef struct cls_points_mesh_stats {
    const char *name;
    size_t triangles, points; /* a point inside several meshes counts for the first   */
    double thickness;         /* estimated thinnest part; 0 = unknown (an open mesh,
                                 or the spacing was given: not estimated)           */
    double volume;            /* enclosed volume                                      */
    double spacing_needed;    /* the spacing this mesh alone would get (before the
                                 extent cap and the budget)                          */
    const char *rule;         /* "mean free path" or "thinnest part"                  */
} cls_points_mesh_stats;
/* Views valid while pts lives. */
cls_status cls_points_get_stats(const cls_points *pts, cls_points_stats *out);
cls_status cls_points_get_mesh_stats(const cls_points *pts, size_t i, cls_points_mesh_stats *out);
/* What the spacing could not give, one warning a line ("" when none), e.g. a
 * thin part the pair budget leaves under 2.5 points across, naming the mesh, its
 * thickness, the points across it, and the cost of resolving it; option fields
 * are named in backquotes (`keep_thin`). Valid while pts lives. */
const char *cls_points_warnings(const cls_points *pts);
/* Read/write the point set as binary little-endian PLY (P, L, Ci, Co, R, D and
 * the direct light Cd), with spacing, sigma_e and sun in header comments. */
cls_status cls_points_write_ply(const cls_points *pts, const char *path);
cls_status cls_points_read_ply(const char *path, cls_points **out);

/* Host-side views of the point arrays (SoA, n entries; xyz = 3 floats a point,
 * relative to cls_points_origin()). Valid until the next call on pts. */
typedef struct cls_points_view {
    size_t n;
    double origin[3];         /* world position of local (0,0,0)                     */
    double spacing;
    const float *p;           /* 3n: position                                        */
    const float *d;           /* n : density                                         */
    const float *cd;          /* 3n: direct light (unit white sun)                   */
    const float *ci;          /* 3n: all light at the point (direct + scattered)     */
    const float *co;          /* 3n: scattered light only (after a solve)            */
    const float *l;           /* 3n: prominent light direction (travel direction)    */
    const float *r;           /* n : Mie/isotropic ratio                             */
    int solved;
    /* The scattered light in two lobes (cls_solve_options.lobes): co1, l1, r1
     * the first CLS_LOBE_ORDERS orders' light, direction and mean resultant
     * length, co2, l2, r2 the later orders'; co1 + co2 = co. NULL when the
     * points keep one lobe (co, l, r). */
    const float *co1, *l1, *r1, *co2, *l2, *r2;
} cls_points_view;
void cls_points_get_view(const cls_points *pts, cls_points_view *out);

/* ---------------------------------------------------------------- phase function */
typedef enum cls_phase_kind {
    CLS_PHASE_DEFAULT = 0,    /* the built-in Lorenz-Mie table: cumulus droplets, gamma
                                 distribution r_eff 10 um, v_eff 0.1, 680/550/440 nm    */
    CLS_PHASE_HG,             /* Henyey-Greenstein, parameter g; the kernels evaluate the
                                 formula (cone average: HG of g (1 + cos c) / 2) unless
                                 tabulate is set                                        */
    CLS_PHASE_DRAINE,         /* Jendersie & d'Eon 2023 HG + Draine fit, diameter_um  */
    CLS_PHASE_TABLE,          /* tabulated from a CSV file (theta_deg, r, g, b)       */
    CLS_PHASE_ISOTROPIC
} cls_phase_kind;

typedef struct cls_phase {
    cls_phase_kind kind;
    double g;                 /* HG */
    double diameter_um;       /* DRAINE, 5..50 */
    const char *path;         /* TABLE */
    int tabulate;             /* HG: 1 = read the tabulated, cone-averaged table like the
                                 other kinds instead of the formula; 0 = the formula in
                                 the march and the path tracer (an `orders` solve reads
                                 the table either way: its exact cone averages)         */
} cls_phase;

/* Parse "mie" (the built-in table), "hg:G" (HG formula in the kernels),
 * "hg-table:G" (the same HG through the kernels' table), "draine:D_UM",
 * "table:FILE" or "isotropic". */
cls_status cls_phase_parse(const char *spec, cls_phase *out);
/* The phase value relative to isotropic (4*pi*p) at angle theta for channel c,
 * evaluated exactly (no table); for TABLE kinds, the table's interpolation. */
cls_status cls_phase_eval(const cls_phase *ph, double theta_rad, double out_rgb[3]);

/* ---------------------------------------------------------------- Lorenz-Mie tables */
typedef struct cls_mie_options {
    double r_eff_um;          /* gamma distribution: effective radius in um; 0 = 10        */
    double v_eff;             /* effective variance, 0 < v_eff < 0.5; 0 = 0.1               */
    double radius_um;         /* > 0: monodisperse spheres of this radius instead           */
    double wavelength_nm[3];  /* R, G, B, each 400..700 nm; a zero = 680 / 550 / 440        */
    double step_x;            /* radius step, in size parameter 2 pi r / lambda, at the
                                 distribution's peak (16x that in its tails); 0 = 1/64   */
    int threads;              /* worker threads; 0 = the online CPUs (at most 16)           */
} cls_mie_options;

typedef struct cls_mie_result {
    double wavelength_nm[3];  /* per channel R, G, B                                         */
    double m_re[3], m_im[3];  /* refractive index of water used (Hale & Querry 1973)         */
    double g[3];              /* asymmetry parameter <cos theta>                             */
    double q_ext[3];          /* extinction efficiency <C_ext> / <pi r^2>                    */
    double q_sca[3];          /* scattering efficiency <C_sca> / <pi r^2>                    */
    double albedo[3];         /* single-scattering albedo <C_sca> / <C_ext>                  */
    double forward[3];        /* table value at 0 degrees (4 pi p(0))                        */
    size_t radii[3];          /* radii summed per channel (1 when monodisperse)              */
    double r_min_um, r_max_um;/* radius range integrated                                     */
    size_t angles;            /* rows of the table                                           */
    double seconds;           /* wall time of the solver, all channels                       */
} cls_mie_result;

/* Computes the Lorenz-Mie phase function of water droplets (a gamma size
 * distribution, or one radius) at three wavelengths and writes it as a phase
 * table CSV readable by --phase table:FILE: theta_deg,r,g,b with values
 * 4 pi p(theta) (relative to isotropic; the integral of p over the sphere is 1)
 * and '#' lines naming the parameters and per-channel g, Q_ext and albedo.
 * Writes to a temporary name and renames. opt may be NULL (defaults); out may be
 * NULL. */
cls_status cls_mie_table_write(const cls_mie_options *opt, const char *path,
                               cls_mie_result *out);

/* ---------------------------------------------------------------- solve (stage 2) */
typedef enum cls_iteration { CLS_ITER_DEFAULT = 0, CLS_ITER_ORDERS, CLS_ITER_THESIS } cls_iteration;
typedef enum cls_lsum_form { CLS_LSUM_DEFAULT = 0, CLS_LSUM_ARRIVING, CLS_LSUM_PRINTED } cls_lsum_form;

#define CLS_PASSES_NONE (-1)

struct cls_solve_stats;
typedef struct cls_solve_options {
    double sigma_e;           /* extinction per scene unit at D = 1; 0 = 12 / size   */
    double sigma_e_rel;       /* if > 0: sigma_e = sigma_e_rel / largest extent       */
                              /* (size and extent: of the scene the points were filled
                                 from, its meshes' or volume's bounds, the same the
                                 spacing plan uses; for points from arrays or another
                                 tool's PLY, the points' own bounds)                  */
    double eps;               /* Ad threshold eps_Ad; 0 = 0.05                        */
    double d_min;             /* density that sizes the cutoff r_c; 0 = median D      */
    /* 0 = automatic: `orders` runs passes until one adds less than `tolerance`
     * of the light so far (at most max_passes), `thesis` runs 8; N > 0 runs
     * exactly N; CLS_PASSES_NONE = direct light only; < -1 error */
    int passes;
    cls_iteration iteration;  /* default: orders                                      */
    cls_lsum_form lsum;       /* default: arriving direction (w_dir)                  */
    cls_phase phase;
    int cells_per_cutoff;     /* binning cells across r_c (1..8); 0 = 2              */
    double sun_dir[3];        /* travel direction; zero = CLS_DEFAULT_SUN_DIR           */
    /* Called after each stage and pass (may be NULL): stage name, done, total. */
    void (*progress)(void *user, const char *stage, int done, int total);
    void *progress_user;
    double tolerance;         /* orders, automatic passes: stop when the luminance a pass
                                 adds, summed over the points, is below this fraction
                                 of the summed Ci; 0 = CLS_DEFAULT_TOLERANCE            */
    int max_passes;           /* cap of the automatic passes; 0 = 64                  */
    /* The far field (`orders`): exact pairs in a near block of cells, grouped
     * sources (summed light, light-weighted centroid, spread and direction)
     * beyond it, O(N log N) a pass. 0 = on; CLS_FAR_FIELD_OFF = every pair
     * within r_c exactly. `thesis` always gathers exactly. */
    int far_field;
    /* Largest opening angle of a source group (cell edge / distance from the
     * destination's cell) in [0.25, 1]; the near block is ceil(1 / far_theta)
     * cells each way. 0 = CLS_DEFAULT_FAR_THETA. */
    double far_theta;
    /* orders, automatic passes: 0 = the series' tail summed (CLS_TAIL_GLOBAL);
     * CLS_TAIL_OFF = every order a pass, as before; CLS_TAIL_PER_POINT = the
     * tail with each point's own ratio. The orders left after pass k are about
     * C_k (q + q^2 + ...) = C_k q / (1 - q), q the ratio of the summed
     * luminance of order k to that of order k - 1. A point whose own ratio q_i
     * differs gets that wrong by about C_k (q_i - q) / (1 - q)^2: the passes
     * stop at the first k >= 2 where the RMS over the points of that, relative
     * to each point's light, is below `tolerance`, or where the plain rule or
     * the cap stops them (the tail then summed too). A pass count given runs
     * exactly those orders, no tail. */
    int tail;
    /* Called (may be NULL, with progress_user) with the cost of the passes as
     * far as known: before the first pass (pairs a pass from the binning,
     * passes expected), and after each pass (the rate it measured, the passes
     * now expected). Reads the estimate fields of the stats. */
    void (*estimate)(void *user, const struct cls_solve_stats *so_far);
    /* `orders`: the lobes the scattered light is kept in for the render. 0 or
     * 1: one L and R for the sum of all orders; 2: the first CLS_LOBE_ORDERS
     * orders (the forward lobe from the sun) and the later ones, each with its
     * own direction L and mean resultant length R (cls_points_view co1..r2),
     * which the render shades apart (README, "Two lobes at the eye": it
     * lowers the per-pixel error at the default spacing, but the later
     * orders' lobe sends too much light to the eye where their direction
     * turns outwards). A solve of at most CLS_LOBE_ORDERS orders keeps one. */
    int lobes;
} cls_solve_options;
/* The orders in the first lobe of lobes = 2. */
#define CLS_LOBE_ORDERS 3
enum { CLS_TAIL_GLOBAL = 0, CLS_TAIL_OFF = 1, CLS_TAIL_PER_POINT = 2 };

#define CLS_FAR_FIELD_OFF 1
#define CLS_DEFAULT_FAR_THETA 1.0
/* With far_theta = 0, the first CLS_FAR_EARLY_PASSES orders group at
 * CLS_DEFAULT_FAR_THETA_EARLY: they carry the phase's sharp forward lobe
 * from the sun, which a wide group smears per point (tests/test_farfield.c);
 * the later orders are smooth, and cost a third as much at theta 1. A
 * far_theta given holds for every pass. */
#define CLS_DEFAULT_FAR_THETA_EARLY 0.5
#define CLS_FAR_EARLY_PASSES 2

/* Measured on the default cloud (200x150, PoCL): the pass that stops at 2e-3
 * (pass 15, added 1.5e-3) leaves the image 0.29 % (mean relative RGB) from 40
 * passes; pass 12 (added 4.6e-3) leaves 0.85 %, the old fixed 8 passes 3.7 %. */
#define CLS_DEFAULT_TOLERANCE 2e-3
/* The direction sunlight travels when neither the options nor the scene give one
 * (a comma list: double d[3] = {CLS_DEFAULT_SUN_DIR}). */
#define CLS_DEFAULT_SUN_DIR 0.8, -0.35, 0.35
#define CLS_PASS_STATS 64         /* passes whose added fraction the stats keep  */

typedef struct cls_solve_stats {
    size_t points;
    size_t cells;             /* binning cells over the bounding box (not stored)     */
    size_t cells_occupied;    /* cells stored: binning keeps only occupied ones       */
    double cutoff_radius, cell_size, sigma_e;
    double interactions_per_pass;  /* pairs within the cutoff with Ad >= eps      */
    int passes_run;
    double seconds_upload, seconds_direct, seconds_binning, seconds_passes, seconds_download;
    double seconds_per_pass;
    size_t device_bytes;
    /* Why the passes stopped, e.g. "tolerance 0.002 reached: added 0.0013",
     * "forced by --passes", "cap of 64 passes (added 0.01 > tolerance 0.002)". */
    char stop_reason[160];
    double tolerance;              /* 0 when the count was fixed                  */
    /* Pass k's added luminance / the summed Ci after it (k < CLS_PASS_STATS). */
    double added_fraction[CLS_PASS_STATS];
    double d_min;                  /* the density that sized the cutoff            */
    char cutoff_rule[256];         /* how r_c and the cell size followed           */
    int far_field_used;            /* 1 when grouped far sources were gathered     */
    int far_levels;                /* levels of grouped sources (0: none needed)   */
    double far_theta;              /* the opening angle used (1 / near block)      */
    double far_interactions_per_pass; /* point-group interactions, last pass      */
    size_t far_device_bytes;       /* device bytes of the pyramid and its lookups  */
    int lobes;                     /* lobes the light was kept in (1 or 2)         */
    /* The tail (cls_solve_options.tail): summed or not, the ratio q it used
     * (the global one, also with CLS_TAIL_PER_POINT), its share of the summed
     * luminance of Ci, and the estimated relative error of a point's light
     * (RMS over the points, and the largest). */
    int tail_used;
    double tail_ratio, tail_fraction, tail_error, tail_error_max;
    /* The cost, estimated before the passes: the candidate pairs a pass tests
     * (each occupied cell's points times those of the neighbour cells the
     * pass visits; the passes after the first CLS_FAR_EARLY_PASSES, and
     * those first ones, whose near block is wider), the passes expected
     * (0 = unknown), and once pass 1 ran its seconds and the estimated
     * seconds of all passes. */
    double estimated_pairs_per_pass, estimated_pairs_first_passes;
    int estimated_passes;
    double seconds_first_pass, estimated_seconds;
} cls_solve_stats;

cls_status cls_solve(cls_context *ctx, cls_points *pts, const cls_solve_options *opt,
                     cls_solve_stats *stats);

/* ---------------------------------------------------------------- render (stage 3) */
typedef struct cls_image cls_image;

/* Channels of a rendered image, all linear, per pixel in this order. */
enum {
    CLS_CH_R = 0, CLS_CH_G, CLS_CH_B, CLS_CH_A,     /* premultiplied, alpha = 1 - T  */
    CLS_CH_DIRECT_R, CLS_CH_DIRECT_G, CLS_CH_DIRECT_B,   /* single-scattered sun (Mie) */
    CLS_CH_MIE_R, CLS_CH_MIE_G, CLS_CH_MIE_B,            /* scattered light, Mie part  */
    CLS_CH_ISO_R, CLS_CH_ISO_G, CLS_CH_ISO_B,            /* scattered light, isotropic */
    CLS_CH_AMBIENT_R, CLS_CH_AMBIENT_G, CLS_CH_AMBIENT_B,/* sky light                  */
    CLS_CHANNELS
};

/* Render methods. POINTS ray-marches the solved points (§5). PATHTRACE is the
 * reference: a Monte Carlo path tracer (delta tracking, next-event estimation
 * of the sun with ratio tracking, phase sampling, Russian roulette, unlimited
 * depth unless max_depth says otherwise) through exactly the density field
 * the march samples (the points resampled to the node grid, sigma =
 * sigma_e D), with the same camera rays,
 * sun, sky and channels. Its DIRECT layer is the sun after one scattering,
 * MIE the sun after two or more, ISO is 0, AMBIENT the sky after one or more,
 * RGB their sum and A the fraction of primary rays that scatter (1 - T). It
 * needs no solve. Against POINTS: DIRECT is the same quantity (one scattering
 * of the sun), MIE is what POINTS splits into MIE + ISO, and AMBIENT matches
 * POINTS' sky * (1 - T) only at unlimited depth and albedo 1. */
enum { CLS_METHOD_POINTS = 0, CLS_METHOD_PATHTRACE = 1 };

/* The most samples a ray may take across the cloud's grid (cls_render_options.step). */
#define CLS_MAX_RAY_SAMPLES 100000
/* The largest sun colour x intensity and sky radiance a render takes: light per
 * unit sun reaches 1e20 in `thesis` (CLS_LIGHT_MAX), phase values 1e5, and
 * their product with the sun must stay inside float range (3.4e38). */
#define CLS_MAX_RADIANCE 1e12
/* The largest cls_render_options.max_depth (the path tracer's safety bound). */
#define CLS_PT_MAX_DEPTH 100000
/* The most scattering passes a solve may be asked for (cls_solve_options.passes). */
#define CLS_MAX_PASSES 100000

/* The image size a render gets when cls_render_options leaves it 0. */
#define CLS_DEFAULT_WIDTH 640
#define CLS_DEFAULT_HEIGHT 480
/* The ambient sky radiance a render gets when cls_render_options.sky is all
 * zero (a comma list: double sky[3] = {CLS_DEFAULT_SKY}). */
#define CLS_DEFAULT_SKY 0.035, 0.05, 0.08
/* The march's step in spacings (cls_render_options.step). What the march
 * samples varies on the scale of a spacing (the points' light and the sun's
 * optical depth interpolated between nodes; the field's finest octaves are
 * finer than any step and average out along the ray). Measured at 640x480
 * against the path tracer: 0.75 scores as 0.5 on the built-in cloud (FLIP
 * 0.0231 both, per-pixel relative RMS 0.202 against 0.203) and the bunny
 * (FLIP 0.0203 against 0.0202, RMS 0.147 both), 1.0 loses on the bunny's
 * thin ears (0.0204, 0.152); on the silver-lining shot 0.75 is 0.26 % RMS
 * from 0.5. A third fewer samples than 0.5. */
#define CLS_DEFAULT_MARCH_STEP 0.75

typedef struct cls_render_options {
    int width, height;        /* 0 = CLS_DEFAULT_WIDTH x CLS_DEFAULT_HEIGHT            */
    int camera_set;           /* 1: use camera; 0: scene camera, else a default view */
    cls_camera camera;
    int sun_set;              /* 1: use sun colour/intensity; 0: scene sun, else white */
    cls_sun sun;
    double sky[3];            /* ambient sky radiance; all zero = CLS_DEFAULT_SKY     */
    int no_sky;               /* 1: no ambient term                                   */
    double step;              /* march step in units of the point spacing; 0 =
                                 CLS_DEFAULT_MARCH_STEP; a
                                 ray takes at most CLS_MAX_RAY_SAMPLES of them across
                                 the cloud (a smaller step is refused)               */
    double mie_scale;         /* 0 = 1; >= 0 (the EXR keeps each term in its layer) */
    double iso_scale;         /* A_iso; 0 = 1; >= 0                                   */
    cls_phase phase;          /* must match the solve's for a consistent image        */
    int method;               /* CLS_METHOD_POINTS (default) or CLS_METHOD_PATHTRACE  */
    /* PATHTRACE: the image is the mean of samples spp_offset .. spp_offset+spp-1
     * of each pixel, deterministic for a seed; samples are independent, so
     * images of consecutive ranges average to the image of their union. */
    int spp;                  /* samples per pixel, >= 1; 0 = 64                       */
    int spp_offset;           /* index of the first sample, >= 0                       */
    uint32_t seed;            /* random sequence                                      */
    double albedo;            /* single-scattering albedo in (0, 1]; 0 = 1            */
    int max_depth;            /* PATHTRACE: at most this many scatterings a path (sun and
                                 sky light scattered more often is left out; 1 = single
                                 scattering only), 0..CLS_PT_MAX_DEPTH; 0 = unlimited  */
    /* PATHTRACE and cls_export_density on points that were never solved: the
     * medium's sigma_e (sigma_e / sigma_e_rel), sun direction and phase
     * function (when `phase` above is the default) come from these solve
     * options as cls_solve would use them (NULL = its defaults). Solved points
     * use their solve's sigma_e and sun direction. */
    const cls_solve_options *medium;
    /* Called as the image is made (may be NULL): stage name, done, total: the
     * march's image rows, PATHTRACE's samples per pixel. */
    void (*progress)(void *user, const char *stage, int done, int total);
    void *progress_user;
    /* The density the march, the path tracer and the export read. Points
     * filled from meshes carry their cloud's own field (the surface's signed
     * distance on the lattice, the noise, the soft edge): by default the
     * image evaluates it at every sample, with the sun's light through it,
     * and only the multiply-scattered light comes from the points. 1 reads
     * the density and direct light resampled from the points instead (the
     * former render; always so for points without a field: volumes, arrays,
     * PLY files without one). */
    int coarse_density;
} cls_render_options;

typedef struct cls_render_stats {
    int width, height;
    size_t grid_cells;        /* render-grid nodes stored (occupied bricks x 8^3)     */
    double seconds_resample, seconds_march, seconds_download;  /* march: or the path tracing */
    size_t device_bytes;
    /* The render grid is sparse: only bricks of 8^3 nodes near points exist. */
    size_t bricks_occupied;   /* bricks stored                                        */
    double bricks_total;      /* bricks a dense grid over the bounding box would need */
    size_t rays_marched;      /* pixels whose ray met the cloud (a sample with density) */
    double steps_per_pixel;   /* grid samples taken a pixel, mean over the image: empty
                                 space and rays that miss the cloud cost next to nothing */
    double paths;             /* PATHTRACE: paths traced (pixels x spp)               */
    double scatter_events;    /* PATHTRACE: real collisions of all paths             */
    double sigma_e;           /* the medium's extinction at D = 1 the image was made with */
    /* The density field (cls_render_options.coarse_density): whether the
     * image read it, the seconds its distances and sun optical depths took,
     * and its device memory (a distance a node, and for the march an optical
     * depth), and
     * the fBm octaves it evaluated (the points' 5 and those finer that the
     * view's pixels resolve). */
    int field, field_octaves;
    double seconds_field;
    size_t field_bytes;
} cls_render_stats;

cls_status cls_render(cls_context *ctx, const cls_points *pts, const cls_render_options *opt,
                      cls_image **out, cls_render_stats *stats);
/* The checks cls_render makes of opt (size, method, step, scales, sun colour,
 * sky, a given camera, the path tracer's settings) and, when pts is not NULL,
 * of opt for these points (the march's samples a ray), so that a caller can
 * refuse a bad request before a long solve: pts need not be solved yet. */
cls_status cls_render_check_options(const cls_points *pts, const cls_render_options *opt);
/* The camera cls_render takes when cls_render_options.camera_set is 0: a
 * front view slightly from above, aimed at the centre of the points'
 * bounding box, that frames their bounding sphere. */
cls_status cls_points_default_camera(const cls_points *pts, cls_camera *out);
/* The camera and the sun's travel direction a cls_render of pts with opt
 * uses: opt's camera or the default view framing the points, the solve's sun
 * (or, for unsolved points, opt->medium's); either out may be NULL. */
cls_status cls_render_view(const cls_points *pts, const cls_render_options *opt,
                           cls_camera *camera, double sun_dir[3]);

/* Writes the node grid that cls_render samples (the same options) as raw
 * little-endian float32, one value a node, x fastest then y then z: the
 * density D (0..1); the extinction is sigma_e * D, interpolated trilinearly
 * between nodes and 0 outside the lattice. Beside it, path + ".json" holds
 * dims, the world position of node (0,0,0) (origin), the node spacing, the
 * world bounds of the lattice, sigma_e, the value's meaning, the sun (travel
 * direction, colour), the sky, the camera (eye, target, up, yfov_deg) and
 * the resolution. Both are written through temporary names and renamed.
 * A path ending in .vdb gets one OpenVDB file instead: a float grid "density"
 * (D; voxel (i, j, k) is node (i, j, k), the transform the node spacing
 * translated to node (0,0,0) in world space) and, when the points were solved,
 * a float grid "direct" (Cd, grey, per unit white sun) and a vec3s grid
 * "scattered" (Co, linear RGB per unit white sun); file metadata sigma_e and
 * sun_direction. */
cls_status cls_export_density(cls_context *ctx, const cls_points *pts,
                              const cls_render_options *opt, const char *path);

cls_status cls_image_create(int width, int height, cls_image **out);
void cls_image_destroy(cls_image *img);
int cls_image_width(const cls_image *img);
int cls_image_height(const cls_image *img);
/* CLS_CHANNELS floats a pixel, rows top to bottom. */
float *cls_image_pixels(cls_image *img);
const float *cls_image_pixels_const(const cls_image *img);

/* CLS_DEFAULT_EXPOSURE (above, with the light units) is the PNG tone map's
 * exposure when cls_image_write_options.exposure is 0, the clscatter tool's: at 1
 * the default cloud under a unit sun comes out dark grey. */
/* The linear colour a PNG composites behind the cloud when
 * cls_image_write_options.background is all zero: a blue sky. */
#define CLS_DEFAULT_BACKGROUND 0.08, 0.18, 0.45

typedef struct cls_image_write_options {
    int half;                 /* EXR: 1 = half floats, 0 = float                      */
    double exposure;          /* PNG tone map 1 - exp(-exposure x): 0 = CLS_DEFAULT_EXPOSURE */
    double background[3];     /* PNG: composited behind; all zero = CLS_DEFAULT_BACKGROUND */
    int transparent;          /* PNG: keep alpha instead of a background              */
} cls_image_write_options;

/* Chooses the format by extension: .exr (all channels, layers direct/mie/iso/ambient)
 * or .png (tone-mapped sRGB). Writes to a temporary name and renames. */
cls_status cls_image_write(const cls_image *img, const char *path,
                           const cls_image_write_options *opt);
/* The checks cls_image_write makes of path and opt before it has an image
 * (extension, exposure, background); writes nothing. */
cls_status cls_image_write_check(const char *path, const cls_image_write_options *opt);

/* Every file the library writes goes to a temporary name in the same folder,
 * ".cls-<pid>-<name>" (a long name is shortened to fit 255 bytes), and is
 * renamed over its path when complete, so a failed run leaves no half-written
 * file. cls_temp_path gives that name for path (malloc'd; free it), so that a
 * program can remove it on a signal; cls_temp_remove_stale removes the
 * temporary files (and ".cls-<pid>-..." folders of such files) of processes
 * that no longer exist from path's folder (a run killed by SIGKILL) and
 * returns how many it removed. */
char *cls_temp_path(const char *path);
int cls_temp_remove_stale(const char *path);

#ifdef __cplusplus
}
#endif
#endif /* CLSCATTER_H */
