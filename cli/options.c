/* The option table of clscatter and what comes from it: the parsing of argv,
 * the --help text, and the flag that stands for a library field in an error
 * message. Range checks are the library's: the parser checks only that a
 * value has the right form (a number, an integer, three numbers, ...), plus
 * one rule the option structs force on it: where a field's 0 means "the
 * default", a typed 0 cannot be passed on, and is refused here. */
#include "options.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef enum value_type {
    V_FLAG,   /* no value: sets an int to 1 */
    V_HELP,   /* no value: prints the help */
    V_VERSION, /* no value: prints the library's version */
    V_STR,
    V_INT,
    V_COUNT,  /* an integer >= 0 */
    V_U32,    /* an integer in 0..2^32-1 */
    V_DOUBLE,
    V_NONNEG, /* a number >= 0 (the field gives negative values a meaning of its own) */
    V_LEN,    /* a number, or relative to the cloud's size with a trailing 'r' */
    V_VEC3,   /* X,Y,Z */
    V_RES,    /* WxH */
    V_CAMERA, /* EYE:TARGET:FOV */
    V_ENUM,
    V_PHASE   /* a phase specification (cls_phase_parse) */
} value_type;

/* Where a typed 0 would read as the field's default (see the top). */
enum {
    Z_NONE = 0,
    Z_ZERO, /* the value, all of X,Y,Z, or W or H is 0 */
    Z_ANY   /* any of X,Y,Z is 0 */
};

enum { G_SCENE, G_SCATTER, G_RENDER, G_MIE, G_GENERAL, G_COUNT };

/* When an option can have an effect (option.needs, a mask): given where it
 * cannot, it is refused as a usage error naming both flags, rather than
 * ignored (see k_needs for the rule each bit stands for). */
enum {
    N_PATHTRACE = 1, /* only with --method pathtrace */
    N_MARCH = 2,     /* not with --method pathtrace: the points method's march */
    N_SOLVE = 4,     /* not with --method pathtrace or --points: nothing is solved */
    N_SCENE = 8,     /* not with --points: the saved points keep their scene */
    N_PNG = 16,      /* only with a .png output */
    N_EXR = 32,      /* only with a .exr output */
    N_AUTO = 64,     /* not with --passes: the passes are counted, not stopped */
    N_FILE = 128,    /* only with a SCENE file: the built-in cloud loads none */
    N_SKY = 256      /* not with --no-sky */
};

typedef struct choice {
    const char *name;
    int value;
} choice;

typedef struct value {
    double d, v[3];
    int i, rel, w, h;
    uint32_t u;
    const char *s;
    cls_camera cam;
    cls_phase phase;
} value;

typedef struct option {
    const char *flag, *alias, *metavar;
    value_type type;
    unsigned cmds;            /* the commands that take it */
    int group;                /* its heading in --help */
    size_t off, off_rel;      /* where the value goes in cli_args (V_LEN: relative in off_rel) */
    void (*set)(cli_args *a, const value *v); /* instead of off, where one value sets more */
    const choice *choices;    /* V_ENUM, ended by a NULL name */
    int zero;                 /* Z_*: a typed 0 would mean the default */
    unsigned needs;           /* N_*: where it can have an effect */
    const char *fields;       /* the library fields it sets, comma-separated, for messages */
    const char *help;         /* lines separated by '\n'; {width} {height} {tolerance}
                                 {exposure} {sky} {sun_dir} stand for the library's
                                 defaults, {noise} {edge_rel} {seed} for the tool's */
} option;

#define AT(member) offsetof(cli_args, member)
#define RS (CLI_RENDER | CLI_SOLVE)

_Static_assert(sizeof(cls_iteration) == sizeof(int) && sizeof(cls_lsum_form) == sizeof(int),
               "V_ENUM stores an int");

static void set_sigma_e(cli_args *a, const value *v)
{
    a->sopt.sigma_e = v->rel ? 0 : v->d;
    a->sopt.sigma_e_rel = v->rel ? v->d : 0;
    /* the points' spacing follows the mean free path */
    a->popt.sigma_e = a->sopt.sigma_e;
    a->popt.sigma_e_rel = a->sopt.sigma_e_rel;
}

static void set_seed(cli_args *a, const value *v) { a->popt.seed = (uint32_t)v->i; }

static void set_max_memory(cli_args *a, const value *v)
{
    /* bytes, rounded up; more than size_t holds is no limit */
    a->max_memory = v->d >= (double)SIZE_MAX ? SIZE_MAX : (size_t)ceil(v->d);
}

static void set_passes(cli_args *a, const value *v)
{
    a->sopt.passes = v->i == 0 ? CLS_PASSES_NONE : v->i; /* 0: direct light only */
}

static void set_phase(cli_args *a, const value *v)
{
    a->sopt.phase = v->phase;
    a->ropt.phase = v->phase;
}

static void set_res(cli_args *a, const value *v)
{
    a->ropt.width = v->w;
    a->ropt.height = v->h;
}

static void set_camera(cli_args *a, const value *v)
{
    a->ropt.camera = v->cam;
    a->ropt.camera_set = 1;
}

static void set_sun_color(cli_args *a, const value *v)
{
    memcpy(a->ropt.sun.color, v->v, sizeof v->v);
    a->have_sun_color = 1;
}

static void set_sky(cli_args *a, const value *v)
{
    memcpy(a->ropt.sky, v->v, sizeof v->v);
    if (v->v[0] == 0 && v->v[1] == 0 && v->v[2] == 0)
        a->ropt.no_sky = 1;
}

static const choice k_iteration[] = {
    {"orders", CLS_ITER_ORDERS}, {"thesis", CLS_ITER_THESIS}, {NULL, 0}};
static const choice k_lsum[] = {
    {"arriving", CLS_LSUM_ARRIVING}, {"printed", CLS_LSUM_PRINTED}, {NULL, 0}};
static const choice k_far_field[] = {
    {"on", 0}, {"off", CLS_FAR_FIELD_OFF}, {NULL, 0}};
static const choice k_density_field[] = {{"on", 0}, {"off", 1}, {NULL, 0}};
static const choice k_tail[] = {{"on", CLS_TAIL_GLOBAL}, {"off", CLS_TAIL_OFF}, {NULL, 0}};
static const choice k_lobes[] = {{"1", 1}, {"2", 2}, {NULL, 0}};
static const choice k_method[] = {
    {"points", CLS_METHOD_POINTS}, {"pathtrace", CLS_METHOD_PATHTRACE}, {NULL, 0}};

static const char *const k_heading[G_COUNT] = {
    "scene and points:", "scattering:", "render:",
    "mie (droplet phase tables for --phase table:FILE):", "general:"};

static const char k_usage[] =
    "usage: clscatter render [SCENE.gltf|SCENE.glb|CLOUD.vdb] -o OUT.exr|OUT.png [options]\n"
    "       clscatter render --points POINTS.ply -o OUT.exr|OUT.png [render options]\n"
    "       clscatter solve [SCENE] -o POINTS.ply [options]\n"
    "       clscatter mie [--reff UM --veff V | --radius UM] [--wavelengths R,G,B]\n"
    "                     [--mie-step X] -o TABLE.csv\n"
    "       clscatter devices\n"
    "\n"
    "Without SCENE the built-in cumulus is used. Lengths may be given relative to the\n"
    "cloud's largest extent with a trailing 'r' (--spacing 0.02r = 2% of its size;\n"
    "--sigma-e 12r = optical thickness 12 across the cloud at density 1).\n"
    "\n";

/* The options, in the order of --help. */
static const option k_options[] = {
    /* scene and points */
    {.flag = "--select", .metavar = "NAMES", .type = V_STR, .cmds = RS, .group = G_SCENE,
     .off = AT(select), .fields = "select",
     .needs = N_SCENE | N_FILE,
     .help = "comma-separated mesh or node names that are cloud (default: the\n"
             "meshes named *cloud* or with extras clscatter.cloud, else all)"},
    {.flag = "--grid", .metavar = "NAME", .type = V_STR, .cmds = RS, .group = G_SCENE,
     .off = AT(grid), .fields = "grid", .needs = N_SCENE,
     .help = "a .vdb scene: the float grid that is the cloud's density\n"
             "(default density); its transform places it in the world"},
    {.flag = "--max-memory", .metavar = "BYTES", .type = V_NONNEG, .cmds = RS, .group = G_SCENE,
     .set = set_max_memory, .zero = Z_ZERO, .fields = "max_memory",
     .needs = N_SCENE | N_FILE,
     .help = "most memory the scene file may take to load (default 2 GiB =\n"
             "2147483648; e.g. 8e9): estimated from its JSON, before any\n"
             "geometry is decoded"},
    {.flag = "--spacing", .metavar = "H", .type = V_LEN, .cmds = RS, .group = G_SCENE,
     .off = AT(popt.spacing), .off_rel = AT(popt.spacing_rel), .zero = Z_ZERO,
     .fields = "spacing,spacing_rel",
     .needs = N_SCENE,
     .help = "lattice spacing (default from the scene: the finest of 0.3 mean\n"
             "free paths and each mesh's thinnest part / 3.5, / quality)"},
    {.flag = "--quality", .metavar = "Q", .type = V_DOUBLE, .cmds = RS, .group = G_SCENE,
     .off = AT(popt.quality), .zero = Z_ZERO, .fields = "quality",
     .needs = N_SCENE,
     .help = "scales the automatic spacing as 1/Q and the finest noise\n"
             "octave the render adds (default 1; higher = finer)"},
    {.flag = "--pair-budget", .metavar = "P", .type = V_DOUBLE, .cmds = RS, .group = G_SCENE,
     .off = AT(popt.pair_budget), .zero = Z_ZERO, .fields = "pair_budget",
     .needs = N_SCENE,
     .help = "automatic spacing: at most P point pairs a pass (default 1e8;\n"
             "a thin part it leaves under 2.5 points across is warned about)"},
    {.flag = "--keep-thin", .type = V_FLAG, .cmds = RS, .group = G_SCENE,
     .off = AT(popt.keep_thin), .fields = "keep_thin", .needs = N_SCENE,
     .help = "automatic spacing: the thinnest part keeps >= 2.5 points across,\n"
             "over the pair budget (the warning says what it costs)"},
    {.flag = "--density", .metavar = "D", .type = V_DOUBLE, .cmds = RS, .group = G_SCENE,
     .off = AT(popt.density), .zero = Z_ZERO, .fields = "density",
     .needs = N_SCENE,
     .help = "base density in (0,1] (default 1)"},
    {.flag = "--noise", .metavar = "A", .type = V_NONNEG, .cmds = RS, .group = G_SCENE,
     .off = AT(popt.noise), .fields = "noise",
     .needs = N_SCENE,
     .help = "fBm noise amplitude in [0,1] (default {noise})"},
    {.flag = "--noise-scale", .metavar = "S", .type = V_LEN, .cmds = RS, .group = G_SCENE,
     .off = AT(popt.noise_scale), .off_rel = AT(noise_scale_rel), .zero = Z_ZERO,
     .fields = "noise_scale", .needs = N_SCENE,
     .help = "fBm base wavelength (default 0.33r)"},
    {.flag = "--edge", .metavar = "W", .type = V_LEN, .cmds = RS, .group = G_SCENE,
     .off = AT(popt.edge), .off_rel = AT(popt.edge_rel), .fields = "edge,edge_rel",
     .needs = N_SCENE,
     .help = "soft-edge width (default {edge_rel}r; 0 = hard)"},
    {.flag = "--seed", .metavar = "N", .type = V_INT, .cmds = RS, .group = G_SCENE,
     .set = set_seed, .fields = "seed", .needs = N_SCENE, .help = "noise seed (default {seed})"},
    /* scattering */
    {.flag = "--sigma-e", .metavar = "S", .type = V_LEN, .cmds = RS, .group = G_SCATTER,
     .set = set_sigma_e, .zero = Z_ZERO, .fields = "sigma_e,sigma_e_rel",
     .help = "extinction at density 1, per scene unit (default 12r)"},
    {.flag = "--eps", .metavar = "E", .type = V_DOUBLE, .cmds = RS, .group = G_SCATTER,
     .off = AT(sopt.eps), .zero = Z_ZERO, .fields = "eps",
     .needs = N_SOLVE,
     .help = "Ad threshold eps_Ad; sets the cutoff radius (default 0.05)"},
    {.flag = "--passes", .metavar = "N", .type = V_COUNT, .cmds = RS, .group = G_SCATTER,
     .set = set_passes, .fields = "passes",
     .needs = N_SOLVE,
     .help = "exactly N scattering passes (default: orders runs passes until\n"
             "one adds less than --tolerance of the light, at most 64;\n"
             "thesis runs 8)"},
    {.flag = "--tolerance", .metavar = "T", .type = V_DOUBLE, .cmds = RS, .group = G_SCATTER,
     .off = AT(sopt.tolerance), .zero = Z_ZERO, .fields = "tolerance",
     .needs = N_SOLVE | N_AUTO,
     .help = "orders: stop when a pass adds less than this fraction of the\n"
             "summed luminance (default {tolerance})"},
    {.flag = "--tail", .metavar = "on|off", .type = V_ENUM, .cmds = RS, .group = G_SCATTER,
     .off = AT(sopt.tail), .choices = k_tail, .fields = "tail",
     .needs = N_SOLVE | N_AUTO,
     .help = "orders: on (default) sums the rest of the series once the\n"
             "ratio between orders is steady; off runs every order as a pass"},
    {.flag = "--iteration", .metavar = "MODEL", .type = V_ENUM, .cmds = RS, .group = G_SCATTER,
     .off = AT(sopt.iteration), .choices = k_iteration, .fields = "iteration",
     .needs = N_SOLVE,
     .help = "orders (default: each pass scatters the previous order) or\n"
             "thesis (each pass re-scatters all light, as printed)"},
    {.flag = "--lsum", .metavar = "FORM", .type = V_ENUM, .cmds = RS, .group = G_SCATTER,
     .off = AT(sopt.lsum), .choices = k_lsum, .fields = "lsum",
     .needs = N_SOLVE,
     .help = "arriving (default: Eq 5 with the src->dst direction) or\n"
             "printed (Eq 5 as printed, with L_src)"},
    {.flag = "--cells-per-cutoff", .metavar = "K", .type = V_INT, .cmds = RS, .group = G_SCATTER,
     .off = AT(sopt.cells_per_cutoff), .zero = Z_ZERO, .fields = "cells_per_cutoff",
     .needs = N_SOLVE,
     .help = "binning cells across the cutoff radius, 1..8 (default 2)"},
    {.flag = "--far-field", .metavar = "on|off", .type = V_ENUM, .cmds = RS, .group = G_SCATTER,
     .off = AT(sopt.far_field), .choices = k_far_field, .fields = "far_field",
     .needs = N_SOLVE,
     .help = "orders: exact pairs near each point, grouped sources beyond\n"
             "(default on); off gathers every pair within the cutoff exactly"},
    {.flag = "--far-theta", .metavar = "T", .type = V_DOUBLE, .cmds = RS, .group = G_SCATTER,
     .off = AT(sopt.far_theta), .zero = Z_ZERO, .fields = "far_theta",
     .needs = N_SOLVE,
     .help = "largest opening angle of a far group, 0.25..1; the near block\n"
             "is ceil(1/T) cells each way (default 0.5 for the first 2\n"
             "passes, 1 after them; a T given holds for every pass)"},
    {.flag = "--lobes", .metavar = "1|2", .type = V_ENUM, .cmds = RS, .group = G_SCATTER,
     .off = AT(sopt.lobes), .choices = k_lobes, .fields = "lobes",
     .needs = N_SOLVE,
     .help = "orders: 1 (default) shades all orders with one direction and R;\n"
             "2 keeps the light of the first 3 orders and of the later ones\n"
             "apart, each with its own (README, \"Two lobes at the eye\")"},
    {.flag = "--phase", .metavar = "SPEC", .type = V_PHASE, .cmds = RS, .group = G_SCATTER,
     .set = set_phase, .fields = "phase",
     .help = "mie | hg:G | hg-table:G | draine:D_UM | table:FILE | isotropic\n"
             "(default mie: the built-in Lorenz-Mie table, r_eff 10 um,\n"
             "v_eff 0.1); hg:G evaluates the HG formula in the march and\n"
             "the path tracer (cone average: HG of g (1 + cos c) / 2); the\n"
             "orders passes read it from the table (exact cone averages);\n"
             "hg-table:G reads the table everywhere like the others"},
    {.flag = "--sun-dir", .metavar = "X,Y,Z", .type = V_VEC3, .cmds = RS, .group = G_SCATTER,
     .off = AT(sopt.sun_dir), .zero = Z_ZERO, .fields = "sun_dir",
     .needs = N_SCENE,
     .help = "direction the sunlight travels (default scene light or {sun_dir})"},
    /* render */
    {.flag = "--res", .metavar = "WxH", .type = V_RES, .cmds = CLI_RENDER, .group = G_RENDER,
     .set = set_res, .zero = Z_ZERO, .fields = "width x height,width,height",
     .help = "image size (default {width}x{height})"},
    {.flag = "--camera", .metavar = "E:T:FOV[:UP]", .type = V_CAMERA, .cmds = CLI_RENDER,
     .group = G_RENDER, .set = set_camera, .fields = "camera,camera.up",
     .help = "eye E, target T, vertical fov in degrees, e.g. 0,1,5:0,0.5,0:40;\n"
             "UP (default +Y), e.g. 1,0,0, turns the image (default --view's\n"
             "or the scene's camera, or a front view)"},
    {.flag = "--view", .metavar = "SCENE", .type = V_STR, .cmds = CLI_RENDER, .group = G_RENDER,
     .off = AT(view),
     .help = "take the camera and the sun (colour, intensity; its direction for\n"
             "a new solve) from this glTF file, e.g. with --points; what\n"
             "--camera and --sun-* give still wins"},
    {.flag = "--sun-color", .metavar = "R,G,B", .type = V_VEC3, .cmds = CLI_RENDER,
     .group = G_RENDER, .set = set_sun_color, .fields = "sun.color",
     .help = "linear sun colour (default scene light or 1,1,1)"},
    /* the library checks colour x intensity, as sun.color */
    {.flag = "--sun-intensity", .metavar = "I", .type = V_DOUBLE, .cmds = CLI_RENDER,
     .group = G_RENDER, .off = AT(sun_intensity), .zero = Z_ZERO,
     .fields = "sun.intensity,sun.color", .help = "multiplies the sun colour, > 0 (default 1)"},
    {.flag = "--sky", .metavar = "R,G,B", .type = V_VEC3, .cmds = CLI_RENDER, .group = G_RENDER,
     .set = set_sky, .fields = "sky",
     .needs = N_SKY,
     .help = "ambient sky radiance (default {sky}; 0,0,0 = none)"},
    {.flag = "--no-sky", .type = V_FLAG, .cmds = CLI_RENDER, .group = G_RENDER,
     .off = AT(ropt.no_sky), .fields = "no_sky", .help = "no ambient sky light"},
    {.flag = "--density-field", .metavar = "on|off", .type = V_ENUM, .cmds = CLI_RENDER,
     .group = G_RENDER, .off = AT(ropt.coarse_density), .choices = k_density_field,
     .fields = "coarse_density",
     .help = "on (default): the march and the path tracer sample the cloud's own\n"
             "density (the meshes' surface, noise and edge) at every step, with\n"
             "the sun's light through it; off: the density and direct light\n"
             "resampled from the points (a lattice spacing's blur)"},
    {.flag = "--step", .metavar = "S", .type = V_DOUBLE, .cmds = CLI_RENDER, .group = G_RENDER,
     .off = AT(ropt.step), .zero = Z_ZERO, .fields = "step",
     .needs = N_MARCH,
     .help = "march step in spacings (default 0.75)"},
    {.flag = "--mie-scale", .metavar = "M", .type = V_DOUBLE, .cmds = CLI_RENDER,
     .group = G_RENDER, .off = AT(ropt.mie_scale), .zero = Z_ZERO, .fields = "mie_scale",
     .needs = N_MARCH,
     .help = "scale of the Mie terms, > 0 (default 1; the EXR keeps each term's layer)"},
    {.flag = "--iso-scale", .metavar = "A", .type = V_DOUBLE, .cmds = CLI_RENDER,
     .group = G_RENDER, .off = AT(ropt.iso_scale), .zero = Z_ZERO, .fields = "iso_scale",
     .needs = N_MARCH,
     .help = "A_iso, scale of the isotropic term, > 0 (default 1)"},
    {.flag = "--exposure", .metavar = "E", .type = V_DOUBLE, .cmds = CLI_RENDER,
     .group = G_RENDER, .off = AT(wopt.exposure), .zero = Z_ZERO, .fields = "exposure",
     .needs = N_PNG,
     .help = "PNG tone map 1 - exp(-E x) (default {exposure})"},
    {.flag = "--half", .type = V_FLAG, .cmds = CLI_RENDER, .group = G_RENDER,
     .off = AT(wopt.half), .fields = "half", .needs = N_EXR,
     .help = "EXR in half floats (default float)"},
    {.flag = "--transparent", .type = V_FLAG, .cmds = CLI_RENDER, .group = G_RENDER,
     .off = AT(wopt.transparent), .fields = "transparent",
     .needs = N_PNG,
     .help = "PNG with alpha instead of the sky background"},
    {.flag = "--method", .metavar = "M", .type = V_ENUM, .cmds = CLI_RENDER, .group = G_RENDER,
     .off = AT(ropt.method), .choices = k_method, .fields = "method",
     .help = "points (default: solve, then march the points) or pathtrace\n"
             "(the Monte Carlo reference on the same density grid; no solve)"},
    {.flag = "--spp", .metavar = "N", .type = V_INT, .cmds = CLI_RENDER, .group = G_RENDER,
     .off = AT(ropt.spp), .zero = Z_ZERO, .fields = "spp",
     .needs = N_PATHTRACE,
     .help = "pathtrace: samples per pixel, >= 1 (default 64)"},
    {.flag = "--pt-seed", .metavar = "S", .type = V_U32, .cmds = CLI_RENDER, .group = G_RENDER,
     .off = AT(ropt.seed), .fields = "seed",
     .needs = N_PATHTRACE,
     .help = "pathtrace: random sequence (default 0; --seed is the noise's)"},
    {.flag = "--albedo", .metavar = "A", .type = V_DOUBLE, .cmds = CLI_RENDER, .group = G_RENDER,
     .off = AT(ropt.albedo), .zero = Z_ZERO, .fields = "albedo",
     .needs = N_PATHTRACE,
     .help = "pathtrace: single-scattering albedo in (0, 1] (default 1)"},
    {.flag = "--max-depth", .metavar = "N", .type = V_INT, .cmds = CLI_RENDER, .group = G_RENDER,
     .off = AT(ropt.max_depth), .fields = "max_depth",
     .needs = N_PATHTRACE,
     .help = "pathtrace: at most N scatterings a path (1: single scattering;\n"
             "default 0: unlimited)"},
    {.flag = "--export-density", .metavar = "FILE", .type = V_STR, .cmds = CLI_RENDER,
     .group = G_RENDER, .off = AT(export_density), .fields = "export_density",
     .help = "also write the density grid the renderer samples: raw\n"
             "little-endian float32 D per node, x fastest, and FILE.json\n"
             "(dims, world bounds, spacing, sigma_e, sun, sky, camera); FILE.vdb:\n"
             "OpenVDB grids density, and when solved direct and scattered"},
    /* a shot: frames from one solve (cli/main.c) */
    {.flag = "--frames", .metavar = "A-B", .type = V_STR, .cmds = CLI_RENDER, .group = G_RENDER,
     .off = AT(frames),
     .help = "frames A..B (0 <= A <= B) of the scene camera's glTF\n"
             "animation, frame f at time f / fps (Blender's frame f,\n"
             "exported without \"slide to zero\"), or of --orbit; -o\n"
             "names them with one %d or %0Nd: out.%04d.exr"},
    {.flag = "--orbit", .metavar = "N", .type = V_INT, .cmds = CLI_RENDER, .group = G_RENDER,
     .off = AT(orbit),
     .help = "a turntable of N frames (0..N-1, or --frames among them):\n"
             "the camera (--camera, the scene's or the default) turns\n"
             "about the vertical through the cloud's centre, keeping\n"
             "its distance and height"},
    {.flag = "--fps", .metavar = "F", .type = V_DOUBLE, .cmds = CLI_RENDER, .group = G_RENDER,
     .off = AT(fps), .zero = Z_ZERO,
     .help = "frames a second of the animation's timeline (default 24)"},
    {.flag = "--resume", .type = V_FLAG, .cmds = CLI_RENDER, .group = G_RENDER,
     .off = AT(resume),
     .help = "skip the frames whose file exists (each is written whole,\n"
             "under a temporary name first): a re-run renders only\n"
             "what was lost"},
    /* mie */
    {.flag = "--reff", .metavar = "UM", .type = V_DOUBLE, .cmds = CLI_MIE, .group = G_MIE,
     .off = AT(mie.r_eff_um), .zero = Z_ZERO, .fields = "r_eff_um",
     .help = "gamma size distribution: effective radius (default 10 um)"},
    {.flag = "--veff", .metavar = "V", .type = V_DOUBLE, .cmds = CLI_MIE, .group = G_MIE,
     .off = AT(mie.v_eff), .zero = Z_ZERO, .fields = "v_eff",
     .help = "gamma size distribution: effective variance (default 0.1)"},
    {.flag = "--radius", .metavar = "UM", .type = V_DOUBLE, .cmds = CLI_MIE, .group = G_MIE,
     .off = AT(mie.radius_um), .zero = Z_ZERO, .fields = "radius_um",
     .help = "one droplet radius instead"},
    {.flag = "--wavelengths", .metavar = "R,G,B", .type = V_VEC3, .cmds = CLI_MIE, .group = G_MIE,
     .off = AT(mie.wavelength_nm), .zero = Z_ANY, .fields = "wavelength_nm",
     .help = "nm, 400..700 (default 680,550,440)"},
    {.flag = "--mie-step", .metavar = "X", .type = V_DOUBLE, .cmds = CLI_MIE, .group = G_MIE,
     .off = AT(mie.step_x), .zero = Z_ZERO, .fields = "step_x",
     .help = "radius step in size parameter at the distribution's peak\n"
             "(default 0.015625 = 1/64: 1e-4..3e-3 from the converged\n"
             "phase function at 30-180 deg; 0.00048828125 = 1/2048 for\n"
             "1e-4 at every angle, about 30x the time)"},
    /* general */
    {.flag = "--output", .alias = "-o", .metavar = "FILE", .type = V_STR,
     .cmds = RS | CLI_MIE, .group = G_GENERAL, .off = AT(out),
     .help = "output image (.exr, .png), points (.ply) or phase table (.csv)"},
    {.flag = "--points", .metavar = "FILE", .type = V_STR, .cmds = CLI_RENDER, .group = G_GENERAL,
     .off = AT(points), .help = "render saved points instead of solving"},
    {.flag = "--device", .metavar = "N|NAME|gpu", .type = V_STR, .cmds = RS, .group = G_GENERAL,
     .off = AT(device), .fields = "device",
     .help = "OpenCL device: index, name part or kind (env CLSCATTER_DEVICE)"},
    {.flag = "--platform", .metavar = "N|NAME", .type = V_STR, .cmds = RS | CLI_DEVICES,
     .group = G_GENERAL, .off = AT(platform), .fields = "platform",
     .help = "OpenCL platform (env CLSCATTER_PLATFORM)"},
    {.flag = "--build-options", .metavar = "OPTS", .type = V_STR, .cmds = RS, .group = G_GENERAL,
     .off = AT(build_options), .fields = "build_options",
     .help = "extra OpenCL kernel build options (for driver trouble)"},
    {.flag = "--no-cache", .type = V_FLAG, .cmds = RS, .group = G_GENERAL, .off = AT(no_cache),
     .help = "compute the phase table: neither read nor write the cache\n"
             "(env CLSCATTER_CACHE_DIR, else ~/.cache/clscatter; see README)"},
    {.flag = "--stats", .metavar = "FILE.json", .type = V_STR, .cmds = RS, .group = G_GENERAL,
     .off = AT(stats), .help = "counts and per-stage times"},
    {.flag = "--quiet", .type = V_FLAG, .cmds = RS | CLI_MIE | CLI_DEVICES, .group = G_GENERAL,
     .off = AT(quiet), .help = "no progress on stderr"},
    {.flag = "--help", .alias = "-h", .type = V_HELP, .cmds = RS | CLI_MIE | CLI_DEVICES,
     .group = G_GENERAL, .help = "this text"},
    {.flag = "--version", .type = V_VERSION, .cmds = RS | CLI_MIE | CLI_DEVICES,
     .group = G_GENERAL, .help = "print the library's version and exit"},
};

#define N_OPTIONS (sizeof k_options / sizeof k_options[0])
_Static_assert(sizeof k_options / sizeof k_options[0] <= CLI_MAX_OPTIONS, "raise CLI_MAX_OPTIONS");

int cli_usage_error(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("clscatter: error: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputs(" (see clscatter --help)\n", stderr);
    va_end(ap);
    return 2;
}

/* ---------------------------------------------------------------- where options apply */

/* The --help words of each N_* bit (check_needs says why, per bit). */
static const struct need {
    unsigned bit;
    const char *help;
} k_needs[] = {
    {N_PATHTRACE, "only with --method pathtrace"},
    {N_MARCH, "not with --method pathtrace"},
    {N_SOLVE, "not with --method pathtrace or --points"},
    {N_SCENE, "not with --points"},
    {N_PNG, "only for a .png output"},
    {N_EXR, "only for a .exr output"},
    {N_AUTO, "not with --passes"},
    {N_FILE, "only with a SCENE file"},
    {N_SKY, "not with --no-sky"},
};

/* "only with --method pathtrace; not with --passes" */
static const char *needs_text(unsigned needs, char *buf, size_t cap)
{
    buf[0] = '\0';
    for (size_t k = 0; k < sizeof k_needs / sizeof k_needs[0]; ++k)
        if (needs & k_needs[k].bit) {
            size_t len = strlen(buf);
            snprintf(buf + len, cap - len, "%s%s", len ? "; " : "", k_needs[k].help);
        }
    return buf;
}

/* ---------------------------------------------------------------- help */

/* One line of help text, with the library's defaults put in. */
static void put_help_line(FILE *f, const char *s, size_t len)
{
    static const struct { const char *name; int kind; } k_vars[] = {
        {"{width}", 0}, {"{height}", 1}, {"{tolerance}", 2}, {"{exposure}", 3},
        {"{sky}", 4}, {"{sun_dir}", 5}, {"{noise}", 6}, {"{edge_rel}", 7}, {"{seed}", 8}};
    static const double sky[3] = {CLS_DEFAULT_SKY}, sun[3] = {CLS_DEFAULT_SUN_DIR};
    while (len > 0) {
        size_t k = 0, n = sizeof k_vars / sizeof k_vars[0];
        if (*s == '{')
            while (k < n && strncmp(s, k_vars[k].name, strlen(k_vars[k].name)))
                ++k;
        if (*s != '{' || k == n) {
            fputc(*s++, f);
            --len;
            continue;
        }
        switch (k_vars[k].kind) {
        case 0: fprintf(f, "%d", CLS_DEFAULT_WIDTH); break;
        case 1: fprintf(f, "%d", CLS_DEFAULT_HEIGHT); break;
        case 2: fprintf(f, "%g", CLS_DEFAULT_TOLERANCE); break;
        case 3: fprintf(f, "%g", CLS_DEFAULT_EXPOSURE); break;
        case 4: fprintf(f, "%g,%g,%g", sky[0], sky[1], sky[2]); break;
        case 5: fprintf(f, "%g,%g,%g", sun[0], sun[1], sun[2]); break;
        case 6: fprintf(f, "%g", CLS_TOOL_NOISE); break;
        case 7: fprintf(f, "%g", CLS_TOOL_EDGE_REL); break;
        default: fprintf(f, "%u", CLS_TOOL_SEED); break;
        }
        size_t skip = strlen(k_vars[k].name);
        s += skip;
        len -= skip;
    }
    fputc('\n', f);
}

static void print_help(FILE *f)
{
    fputs(k_usage, f);
    for (int g = 0; g < G_COUNT; ++g) {
        fprintf(f, "%s\n", k_heading[g]);
        for (size_t i = 0; i < N_OPTIONS; ++i) {
            const option *o = &k_options[i];
            if (o->group != g)
                continue;
            char left[64];
            snprintf(left, sizeof left, "%s%s%s%s%s", o->alias ? o->alias : "",
                     o->alias ? ", " : "", o->flag, o->metavar ? " " : "",
                     o->metavar ? o->metavar : "");
            fprintf(f, "  %-21s  ", left);
            const char *line = o->help;
            for (int first = 1;; first = 0) {
                const char *e = strchr(line, '\n');
                if (!first)
                    fprintf(f, "%25s", "");
                put_help_line(f, line, e ? (size_t)(e - line) : strlen(line));
                if (!e)
                    break;
                line = e + 1;
            }
            if (o->needs) {
                char where[256];
                fprintf(f, "%25s[%s]\n", "", needs_text(o->needs, where, sizeof where));
            }
        }
    }
}

/* ---------------------------------------------------------------- values */

static int parse_double(const char *flag, const char *s, double *out, int *relative)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (relative) {
        *relative = 0;
        if (*end == 'r' && end != s) {
            *relative = 1;
            ++end;
        }
    }
    if (errno || end == s || *end || !isfinite(v))
        return cli_usage_error("%s: \"%s\" is not a number", flag, s);
    *out = v;
    return 0;
}

static int parse_vec3(const char *flag, const char *s, double v[3])
{
    char *end;
    const char *p = s;
    for (int i = 0; i < 3; ++i) {
        errno = 0;
        v[i] = strtod(p, &end);
        if (errno || end == p || !isfinite(v[i]) || (i < 2 ? *end != ',' : *end != '\0'))
            return cli_usage_error("%s: \"%s\" is not three comma-separated numbers", flag, s);
        p = end + 1;
    }
    return 0;
}

/* An integer of at most 1e9 in size, ending at *end (or the string's end). */
static int read_int(const char *s, char **end, int *out)
{
    errno = 0;
    long v = strtol(s, end, 10);
    if (errno || *end == s || v < -1000000000L || v > 1000000000L)
        return 1;
    *out = (int)v;
    return 0;
}

static int parse_int(const char *flag, const char *s, int *out)
{
    char *end;
    if (read_int(s, &end, out) || *end)
        return cli_usage_error("%s: \"%s\" is not an integer", flag, s);
    return 0;
}

static int parse_u32(const char *flag, const char *s, uint32_t *out)
{
    char *end;
    errno = 0;
    unsigned long v = strtoul(s, &end, 10);
    if (errno || end == s || *end || s[strspn(s, " \t")] == '-' || v > 0xffffffffUL)
        return cli_usage_error("%s: \"%s\" is not an integer in 0..4294967295", flag, s);
    *out = (uint32_t)v;
    return 0;
}

static int parse_res(const char *flag, const char *s, int *w, int *h)
{
    char *end;
    if (read_int(s, &end, w) || *end != 'x' || read_int(end + 1, &end, h) || *end)
        return cli_usage_error("%s: \"%s\" is not WxH (two integers, e.g. 640x480)", flag, s);
    return 0;
}

static int parse_camera(const char *flag, const char *s, cls_camera *cam)
{
    char buf[512];
    if (strlen(s) >= sizeof buf)
        return cli_usage_error("%s: too long", flag);
    strcpy(buf, s);
    char *eye = buf, *target = strchr(eye, ':');
    char *fov = target ? strchr(target + 1, ':') : NULL;
    char *up = fov ? strchr(fov + 1, ':') : NULL;
    if (!target || !fov || (up && strchr(up + 1, ':')))
        return cli_usage_error("%s: \"%s\" is not EYE:TARGET:FOV or EYE:TARGET:FOV:UP "
                               "(e.g. 0,1,5:0,0.5,0:40 or 0,1,5:0,0.5,0:40:0,1,0)", flag, s);
    *target++ = '\0';
    *fov++ = '\0';
    if (up)
        *up++ = '\0';
    char what[64];
    memset(cam, 0, sizeof *cam);
    snprintf(what, sizeof what, "%s eye", flag);
    if (parse_vec3(what, eye, cam->eye))
        return 2;
    snprintf(what, sizeof what, "%s target", flag);
    if (parse_vec3(what, target, cam->target))
        return 2;
    snprintf(what, sizeof what, "%s fov", flag);
    if (parse_double(what, fov, &cam->yfov_deg, NULL))
        return 2;
    snprintf(what, sizeof what, "%s up", flag);
    if (up && parse_vec3(what, up, cam->up))  /* else zero: the library's default up */
        return 2;
    if (up && !(cam->up[0] || cam->up[1] || cam->up[2]))
        return cli_usage_error("%s up: 0,0,0 has no direction (leave it out for the default, +Y)", flag);
    if (up) { /* typed along the view, it cannot be what was meant (the library turns it to +X) */
        double f[3], c[3], nf = 0, nu = 0, nc = 0;
        for (int k = 0; k < 3; ++k)
            f[k] = cam->target[k] - cam->eye[k];
        c[0] = f[1] * cam->up[2] - f[2] * cam->up[1];
        c[1] = f[2] * cam->up[0] - f[0] * cam->up[2];
        c[2] = f[0] * cam->up[1] - f[1] * cam->up[0];
        for (int k = 0; k < 3; ++k) {
            nf += f[k] * f[k];
            nu += cam->up[k] * cam->up[k];
            nc += c[k] * c[k];
        }
        if (nf > 0 && !(nc > 1e-12 * nf * nu))
            return cli_usage_error("%s up: %g,%g,%g lies along the view direction (target - eye): "
                                   "the image would have no up",
                                   flag, cam->up[0], cam->up[1], cam->up[2]);
    }
    return 0;
}

static int parse_enum(const char *flag, const char *s, const choice *c, int *out)
{
    for (const choice *k = c; k->name; ++k)
        if (!strcmp(s, k->name)) {
            *out = k->value;
            return 0;
        }
    char names[256] = "";
    for (const choice *k = c; k->name; ++k)
        snprintf(names + strlen(names), sizeof names - strlen(names), "%s%s",
                 k == c ? "" : (k + 1)->name ? ", " : " or ", k->name);
    return cli_usage_error("%s: \"%s\" is not %s", flag, s, names);
}

static int parse_value(const cli_args *a, const option *o, const char *flag, const char *s,
                       value *v)
{
    char buf[1024];
    switch (o->type) {
    case V_STR: v->s = s; return 0;
    case V_INT: return parse_int(flag, s, &v->i);
    case V_COUNT:
        if (parse_int(flag, s, &v->i))
            return 2;
        if (v->i < 0)
            return cli_usage_error("%s: \"%s\" is not an integer >= 0", flag, s);
        return 0;
    case V_U32: return parse_u32(flag, s, &v->u);
    case V_DOUBLE: return parse_double(flag, s, &v->d, NULL);
    case V_NONNEG:
        if (parse_double(flag, s, &v->d, NULL))
            return 2;
        if (v->d < 0)
            return cli_usage_error("%s: \"%s\" is not a number >= 0", flag, s);
        return 0;
    case V_LEN: return parse_double(flag, s, &v->d, &v->rel);
    case V_VEC3: return parse_vec3(flag, s, v->v);
    case V_RES: return parse_res(flag, s, &v->w, &v->h);
    case V_CAMERA: return parse_camera(flag, s, &v->cam);
    case V_ENUM: return parse_enum(flag, s, o->choices, &v->i);
    case V_PHASE:
        if (cls_phase_parse(s, &v->phase) != CLS_OK)
            return cli_usage_error("%s", cli_error_text(a, "bad phase", buf, sizeof buf));
        return 0;
    case V_FLAG:
    case V_HELP:
    case V_VERSION: break;
    }
    return 0;
}

/* A typed value that the option structs would read as "the default". */
static int reads_as_default(const option *o, const value *v)
{
    if (o->zero == Z_NONE)
        return 0;
    switch (o->type) {
    case V_INT: return v->i == 0;
    case V_DOUBLE:
    case V_NONNEG:
    case V_LEN: return v->d == 0;
    case V_VEC3:
        if (o->zero == Z_ANY)
            return v->v[0] == 0 || v->v[1] == 0 || v->v[2] == 0;
        return v->v[0] == 0 && v->v[1] == 0 && v->v[2] == 0;
    case V_RES: return v->w == 0 || v->h == 0;
    default: return 0;
    }
}

static void store(cli_args *a, const option *o, const value *v)
{
    if (o->set) {
        o->set(a, v);
        return;
    }
    char *at = (char *)a + o->off;
    switch (o->type) {
    case V_FLAG: *(int *)at = 1; break;
    case V_STR: *(const char **)at = v->s; break;
    case V_INT:
    case V_COUNT:
    case V_ENUM: *(int *)at = v->i; break;
    case V_U32: *(uint32_t *)at = v->u; break;
    case V_DOUBLE:
    case V_NONNEG: *(double *)at = v->d; break;
    case V_LEN: {
        char *rel = (char *)a + o->off_rel;
        *(double *)(v->rel ? rel : at) = v->d;
        *(double *)(v->rel ? at : rel) = 0;
        break;
    }
    case V_VEC3: memcpy(at, v->v, sizeof v->v); break;
    case V_RES:
    case V_CAMERA:
    case V_PHASE:
    case V_HELP:
    case V_VERSION: break; /* through setters, or no value */
    }
}

/* ---------------------------------------------------------------- parsing */

/* The option spelled by the first len characters of s. */
static const option *find_option_n(const char *s, size_t len)
{
    for (size_t i = 0; i < N_OPTIONS; ++i) {
        const char *f = k_options[i].flag, *al = k_options[i].alias;
        if ((strlen(f) == len && !strncmp(s, f, len)) ||
            (al && strlen(al) == len && !strncmp(s, al, len)))
            return &k_options[i];
    }
    return NULL;
}

static const option *find_option(const char *s) { return find_option_n(s, strlen(s)); }

/* The optimal-string-alignment (restricted Damerau-Levenshtein) distance of
 * a[0..n) and b[0..m): insertions, deletions, substitutions and swaps of two
 * neighbours ("--spcaing") cost 1. Flags are short: longer strings are far. */
static int edit_distance(const char *a, size_t n, const char *b, size_t m)
{
    enum { MAXLEN = 48 };
    if (n >= MAXLEN || m >= MAXLEN)
        return MAXLEN;
    int d[MAXLEN + 1][MAXLEN + 1];
    for (size_t i = 0; i <= n; ++i)
        d[i][0] = (int)i;
    for (size_t j = 0; j <= m; ++j)
        d[0][j] = (int)j;
    for (size_t i = 1; i <= n; ++i)
        for (size_t j = 1; j <= m; ++j) {
            int cost = a[i - 1] != b[j - 1];
            int v = d[i - 1][j] + 1;
            if (d[i][j - 1] + 1 < v)
                v = d[i][j - 1] + 1;
            if (d[i - 1][j - 1] + cost < v)
                v = d[i - 1][j - 1] + cost;
            if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] &&
                d[i - 2][j - 2] + 1 < v)
                v = d[i - 2][j - 2] + 1;
            d[i][j] = v;
        }
    return d[n][m];
}

/* The known flag nearest to s[0..len) among the options of the commands in
 * cmds, when near enough to be a typo of it (a third of its letters, at most
 * 3, at least 1), else NULL. Dashes are not letters: "-spacing" is 0 away. */
static const option *nearest_option(const char *s, size_t len, unsigned cmds)
{
    while (len > 0 && *s == '-')
        ++s, --len;
    const option *best = NULL;
    int best_d = 0;
    for (size_t i = 0; i < N_OPTIONS; ++i) {
        const option *o = &k_options[i];
        if (!(o->cmds & cmds))
            continue;
        const char *f = o->flag + strspn(o->flag, "-");
        size_t fl = strlen(f);
        int d = edit_distance(s, len, f, fl);
        int limit = (int)(fl / 3);
        limit = limit < 1 ? 1 : limit > 3 ? 3 : limit;
        if (d <= limit && (!best || d < best_d)) {
            best = o;
            best_d = d;
        }
    }
    return best;
}

/* "`render`", "`render` or `solve`", ... */
static const char *command_names(unsigned cmds, char *buf, size_t cap)
{
    static const char *const names[] = {"render", "solve", "mie", "devices"};
    int n = 0, total = 0;
    for (int k = 0; k < 4; ++k)
        total += (cmds >> k) & 1;
    buf[0] = '\0';
    for (int k = 0; k < 4; ++k)
        if ((cmds >> k) & 1) {
            size_t len = strlen(buf);
            snprintf(buf + len, cap - len, "%s`%s`", n == 0 ? "" : n == total - 1 ? " or " : ", ",
                     names[k]);
            ++n;
        }
    return buf;
}

int cli_given(const cli_args *a, const char *flag)
{
    const option *o = find_option(flag);
    return o && a->typed[o - k_options] != NULL;
}

static void set_defaults(cli_args *a)
{
    /* the library's zero defaults, but for the look of the points */
    memset(a, 0, sizeof *a);
    a->popt.noise = CLS_TOOL_NOISE;
    a->popt.edge_rel = CLS_TOOL_EDGE_REL;
    a->popt.seed = CLS_TOOL_SEED;
    a->sun_intensity = 1.0;
}

/* --help and --version, wherever they stand. */
static void print_and_exit(const option *o)
{
    if (o->type == V_HELP)
        print_help(stdout);
    else
        printf("clscatter %s\n", cls_version());
    exit(0);
}

/* The output's image kind: 'p' for .png, 'e' for .exr, 0 otherwise. */
static int image_kind(const char *path)
{
    const char *ext = path ? strrchr(path, '.') : NULL;
    if (!ext)
        return 0;
    if (!strcmp(ext, ".png") || !strcmp(ext, ".PNG"))
        return 'p';
    if (!strcmp(ext, ".exr") || !strcmp(ext, ".EXR"))
        return 'e';
    return 0;
}

/* Options given where they cannot have an effect (their table's `needs`):
 * refused, naming the option and the one that takes its effect away, since
 * an ignored option is a silently different image. */
static int check_needs(const cli_args *a)
{
    int pathtrace = a->ropt.method == CLS_METHOD_PATHTRACE;
    int kind = image_kind(a->out);
    const char *method = a->typed[find_option("--method") - k_options];
    for (size_t i = 0; i < N_OPTIONS; ++i) {
        const option *o = &k_options[i];
        const char *f = a->typed[i];
        if (!f || !o->needs)
            continue;
        if ((o->needs & N_PATHTRACE) && !pathtrace)
            return cli_usage_error("%s has no effect without --method pathtrace (the default "
                                   "method, points, takes no samples): add --method pathtrace "
                                   "or leave %s out",
                                   f, f);
        if ((o->needs & (N_MARCH | N_SOLVE)) && pathtrace)
            return cli_usage_error("%s has no effect with %s pathtrace (%s): leave %s out", f,
                                   method, (o->needs & N_SOLVE)
                                               ? "the path tracer solves nothing"
                                               : "it sets the points method's march",
                                   f);
        if ((o->needs & N_SOLVE) && a->points)
            return cli_usage_error("%s has no effect with --points (saved points are not "
                                   "solved again): leave %s out, or solve again with it",
                                   f, f);
        if ((o->needs & N_SCENE) && a->points)
            return cli_usage_error("%s has no effect with --points (saved points keep the "
                                   "scene and the light they were solved with): solve again "
                                   "with %s instead of rendering --points",
                                   f, f);
        if (((o->needs & N_PNG) && kind == 'e') || ((o->needs & N_EXR) && kind == 'p'))
            return cli_usage_error("%s has no effect on -o %s (it applies to %s images only): "
                                   "leave %s out",
                                   f, a->out, kind == 'e' ? ".png" : ".exr", f);
        if ((o->needs & N_FILE) && !a->scene)
            return cli_usage_error("%s has no effect without a SCENE file (the built-in cumulus "
                                   "is one mesh, made in code): leave %s out or give a scene",
                                   f, f);
        if ((o->needs & N_SKY) && cli_given(a, "--no-sky"))
            return cli_usage_error("%s has no effect with --no-sky: leave one of them out", f);
        if ((o->needs & N_AUTO) && cli_given(a, "--passes"))
            return cli_usage_error("%s has no effect with --passes (exactly that many passes "
                                   "run; %s only stops the automatic ones): leave one of them out",
                                   f, f);
    }
    return 0;
}

/* Combinations of options that do not go together. */
static int check_combinations(const cli_args *a)
{
    if (a->cmd != CLI_DEVICES && !a->out)
        return cli_usage_error("%s needs an output file: -o FILE", a->cmd_name);
    if (cli_given(a, "--radius") && (cli_given(a, "--reff") || cli_given(a, "--veff")))
        return cli_usage_error(
            "--radius (one droplet size) excludes --reff and --veff (a distribution)");
    if (a->points && a->scene)
        return cli_usage_error(
            "--points renders saved points: give no scene, and use it with render");
    return check_needs(a);
}

/* A command-line word that is an option, not a value: "--anything", or a
 * short spelling of the table ("-o", "-h"). */
static int looks_like_option(const char *s)
{
    return (s[0] == '-' && s[1] == '-') || (s[0] == '-' && find_option(s) != NULL);
}

/* "unknown option --specing; did you mean --spacing?", or the option of
 * another command it is near. Returns 2. */
static int unknown_option(const cli_args *a, const char *arg, size_t len)
{
    const option *near = nearest_option(arg, len, (unsigned)a->cmd);
    if (near)
        return cli_usage_error("unknown option %.*s; did you mean %s?", (int)len, arg, near->flag);
    near = nearest_option(arg, len, ~(unsigned)a->cmd);
    if (near) {
        char names[64];
        return cli_usage_error("unknown option %.*s; did you mean %s (an option of %s, not `%s`)?",
                               (int)len, arg, near->flag,
                               command_names(near->cmds, names, sizeof names), a->cmd_name);
    }
    return cli_usage_error("unknown option %.*s", (int)len, arg);
}

int cli_parse(int argc, char **argv, cli_args *a)
{
    static const struct { const char *name; int cmd; } k_cmds[] = {
        {"render", CLI_RENDER}, {"solve", CLI_SOLVE}, {"mie", CLI_MIE}, {"devices", CLI_DEVICES}};
    set_defaults(a);
    if (argc < 2)
        return cli_usage_error("no command given");
    a->cmd_name = argv[1];
    for (size_t k = 0; k < sizeof k_cmds / sizeof k_cmds[0]; ++k)
        if (!strcmp(argv[1], k_cmds[k].name))
            a->cmd = k_cmds[k].cmd;
    if (!a->cmd) {
        const option *o = find_option(argv[1]);
        if (o && (o->type == V_HELP || o->type == V_VERSION))
            print_and_exit(o);
        return cli_usage_error("unknown command \"%s\" (render, solve, mie or devices)", argv[1]);
    }
    for (int i = 2; i < argc; ++i) {
        const char *arg = argv[i];
        if (arg[0] != '-' || !arg[1]) {
            if (a->scene)
                return cli_usage_error("more than one scene given (\"%s\" and \"%s\")", a->scene,
                                       arg);
            a->scene = arg;
            continue;
        }
        /* --flag=value: the value may then be anything, even "--quiet" */
        const char *eq = arg[1] == '-' ? strchr(arg, '=') : NULL;
        size_t name_len = eq ? (size_t)(eq - arg) : strlen(arg);
        const option *o = find_option_n(arg, name_len);
        if (!o)
            return unknown_option(a, arg, name_len);
        if ((o->type == V_HELP || o->type == V_VERSION) && !eq)
            print_and_exit(o);
        if (!(o->cmds & (unsigned)a->cmd)) {
            char names[64];
            return cli_usage_error("%.*s is an option of %s, not `%s`", (int)name_len, arg,
                                   command_names(o->cmds, names, sizeof names), a->cmd_name);
        }
        /* as typed, for messages: the long flag when typed with its value */
        const char *flag = eq ? o->flag : arg;
        a->typed[o - k_options] = flag;
        value v;
        memset(&v, 0, sizeof v);
        if ((o->type == V_FLAG || o->type == V_HELP) && eq)
            return cli_usage_error("%s takes no value (got %s)", o->flag, arg);
        if (o->type != V_FLAG) {
            const char *s;
            if (eq) {
                s = eq + 1;
                if (!*s)
                    return cli_usage_error("%s needs a value after the '='", o->flag);
            } else {
                if (i + 1 >= argc)
                    return cli_usage_error("%s needs a value", arg);
                s = argv[++i];
                /* "--stats --quiet": the next option is not the value; a negative
                 * number ("--sun-dir -1,0,0") or "-" is */
                if (looks_like_option(s))
                    return cli_usage_error("%s needs a value: got %s, an option; write %s=%s "
                                           "for %s",
                                           arg, s, o->flag, s,
                                           o->metavar && strstr(o->metavar, "FILE")
                                               ? "a file of that name"
                                               : "that value");
            }
            int rc = parse_value(a, o, flag, s, &v);
            if (rc)
                return rc;
            if (reads_as_default(o, &v))
                return cli_usage_error("%s %s: the library reads a 0 here as \"the default\"; "
                                       "leave %s out for the default",
                                       flag, s, flag);
        }
        store(a, o, &v);
    }
    return check_combinations(a);
}

/* ---------------------------------------------------------------- messages */

const char *cli_fields_text(const char *msg, char *buf, size_t cap)
{
    size_t len = 0;
    if (cap == 0)
        return buf;
    buf[0] = '\0';
    while (*msg && len + 1 < cap) {
        const char *end = *msg == '`' ? strchr(msg + 1, '`') : NULL;
        const char *flag = NULL;
        for (size_t i = 0; end && !flag && i < N_OPTIONS; ++i) {
            const char *f = k_options[i].fields;
            for (; f && *f && !flag; f += strcspn(f, ",") + (f[strcspn(f, ",")] == ','))
                if (strcspn(f, ",") == (size_t)(end - msg - 1) &&
                    !strncmp(f, msg + 1, (size_t)(end - msg - 1)))
                    flag = k_options[i].flag;
        }
        if (end) { /* `field`: its flag, or the bare name */
            int n = flag ? snprintf(buf + len, cap - len, "%s", flag)
                         : snprintf(buf + len, cap - len, "%.*s", (int)(end - msg - 1), msg + 1);
            len = n > 0 && (size_t)n < cap - len ? len + (size_t)n : cap - 1;
            msg = end + 1;
        } else {
            buf[len++] = *msg++;
            buf[len] = '\0';
        }
    }
    return buf;
}

const char *cli_error_text(const cli_args *a, const char *fallback, char *buf, size_t cap)
{
    const char *msg = cls_last_error();
    if (!msg[0])
        msg = fallback;
    size_t best = 0;
    const char *flag = NULL;
    for (size_t i = 0; i < N_OPTIONS; ++i) {
        const char *f = k_options[i].fields;
        if (!a->typed[i] || !f)
            continue;
        while (*f) { /* the longest field name wins: "width x height" before "width" */
            size_t len = strcspn(f, ",");
            if (len > best && !strncmp(msg, f, len) && (msg[len] == ':' || msg[len] == ' ')) {
                best = len;
                flag = a->typed[i];
            }
            f += len + (f[len] == ',');
        }
    }
    if (flag)
        snprintf(buf, cap, "%s%s", flag, msg + best);
    else
        snprintf(buf, cap, "%s", msg);
    /* a field named in parentheses later in the message ("... (max_memory)") */
    for (size_t i = 0; i < N_OPTIONS; ++i) {
        const char *f = k_options[i].fields;
        if (!f)
            continue;
        for (; *f; f += strcspn(f, ",") + (f[strcspn(f, ",")] == ',')) {
            char pat[80];
            snprintf(pat, sizeof pat, "(%.*s)", (int)strcspn(f, ","), f);
            char *at = strstr(buf, pat);
            if (!at || strlen(buf) - strlen(pat) + strlen(k_options[i].flag) + 2 >= cap)
                continue;
            char tail[4096];
            snprintf(tail, sizeof tail, "%s", at + strlen(pat));
            snprintf(at, cap - (size_t)(at - buf), "(%s)%s", k_options[i].flag, tail);
        }
    }
    return buf;
}
