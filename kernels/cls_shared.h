/* Types and constants shared by the host (C11) and the kernels (OpenCL C 1.2).
 * Structs passed by value hold only 4-byte scalars, so host and device agree on
 * their layout without vector alignment rules; the host checks every size. */
#ifndef CLS_SHARED_H
#define CLS_SHARED_H

#ifdef __OPENCL_C_VERSION__
typedef int cls_int;
typedef uint cls_uint;
typedef float cls_float;
#else
#include <stdint.h>
typedef int32_t cls_int;
typedef uint32_t cls_uint;
typedef float cls_float;
#endif

/* Phase tables: CLS_PHASE_N samples per channel in two halves of H = N/2.
 * The forward half holds cos(theta) = 1 - (k/(H-1))^2, the backward half
 * cos(theta) = -1 + (k/(H-1))^2, k = 0..H-1: the index is a square root of
 * 1 -+ cos(theta), found without acos, and the samples are nearly uniform in
 * angle and densest at the two ends, where Mie changes fastest (forward peak,
 * glory): steps of 0.04 degrees at 0 and 180, 0.056 at 90. Values are
 * relative to isotropic (4 pi p(theta)), stored as float4 (r, g, b, m): m is
 * the first moment of the luminance over the entry's cone across its centre
 * (the mean sine of the directions' tilt towards L, phase.c cone_average),
 * which the scattering pass adds to the light's direction sum. */
#define CLS_PHASE_N 4096

/* The table has CLS_PHASE_LEVELS copies, level l averaged over a cone of
 * half-angle CLS_PHASE_CONE0 * 2^l radians (0.27 to 34 degrees). A point
 * stands for a volume element, which a neighbour at distance d sees under a
 * cone of half-angle about a/d; point-to-point transfer must use the phase
 * function averaged over that cone, or the forward peak (up to ~10^4 times
 * isotropic) lands on whichever lattice neighbour happens to lie within a
 * tenth of a degree of L and makes a firefly. Level 0 is the sun's disc
 * (0.53 degrees across) and is used for the sun and the camera. */
#define CLS_PHASE_LEVELS 8
#define CLS_PHASE_CONE0 0.004651f
#define CLS_CONE_MAX (CLS_PHASE_CONE0 * (float)(1 << (CLS_PHASE_LEVELS - 1))) /* the widest */
/* The mean cosine over a cap of half-angle x, (1 + cos x) / 2, by its series
 * in x2 = x^2 to x^6 (error below 2e-7 up to CLS_CONE_MAX), in the type T of
 * x2: a pair's (scatter.cl) and a far group's (farfield.cl) cap. */
#define CLS_CAP_MEAN_COS(T, x2)                                                               \
    fma((x2), fma((x2), fma((x2), (T)(-1.0f / 1440.0f), (T)(1.0f / 48.0f)), (T)(-0.25f)),     \
        (T)(1.0f))

/* The light a point scatters in `orders` is not a beam: its directions
 * spread about L with mean resultant length R (the mean cosine of the
 * arriving light about L). The table models that light as light scattered n
 * times from a beam by the phase function itself: Legendre moments
 * (chi_l / chi_0)^n, chi_l the phase function's, with n = ln R / ln(chi_1 /
 * chi_0) so that the first moment is R. The light it scatters has the moments
 * chi_l (chi_l / chi_0)^n: for R = 1 the phase itself (a beam), for R = 0
 * isotropic, for HG(g) the family HG(g R) exactly (the analytic path,
 * phase_closure_hg), and for Mie it keeps a share of the forward peak that a
 * Henyey-Greenstein lobe of mean cosine R would smear (the built-in cloud's Mie
 * multiple scattering at 160x120 came out 1.32 of the path tracer's with
 * HG(R) light and 1.18 with this family, both on 9 blocks; 1.13 on 17). Either keeps the first moment g R, which
 * the closure R x phase + (1 - R) x isotropic of the thesis does not (0.81
 * of the path tracer's for HG 0.85). The table holds CLS_PHASE_RLEVELS such
 * families of the CLS_PHASE_LEVELS cone levels: block r (rows r LEVELS to
 * r LEVELS + LEVELS - 1) for 1 - R = eps_r, with eps_0 = 0 (the cone
 * averages alone), eps_r = CLS_PHASE_EPS1 CLS_PHASE_EPSX^(r - 1) for
 * r = 1 .. RLEVELS - 2 (0.005 to 0.567) and eps = 1 for the last (R = 0,
 * isotropic). Kernels interpolate between blocks linearly in the level
 * coordinate phase_rlevel (phase.cl); with 9 blocks instead of 17 the
 * built-in cloud's HG read through the table came out 2 % brighter. */
#define CLS_PHASE_RLEVELS 17
#define CLS_PHASE_EPS1 0.005f
#define CLS_PHASE_EPSX 1.40204f
/* eps of the last series block, CLS_PHASE_EPS1 CLS_PHASE_EPSX^(RLEVELS - 3),
 * and 1 / ln CLS_PHASE_EPSX, as literals (tests/test_k_phase.c checks them
 * against the formulas): PoCL evaluates pown and log of constants at run
 * time, on every call of phase_rlevel, which was a fifth of a pass. */
#define CLS_PHASE_EPS_LAST 0.56704259f
#define CLS_PHASE_INV_LN_EPSX 2.9592075f
#ifndef __OPENCL_C_VERSION__
#define CLS_PHASE_TABLE_BYTES ((size_t)CLS_PHASE_RLEVELS * CLS_PHASE_LEVELS * CLS_PHASE_N * 16)
#endif

/* How the kernels evaluate the phase function: from the table above, or, for
 * Henyey-Greenstein (--phase hg:G), from the HG formula with parameter hg_g.
 * The analytic path replaces the cone average by HG with g (1 + cos c) / 2,
 * the exact cone-averaged first moment (phase.cl). The path tracer also
 * samples directions by this mode, and draws isotropic ones for ISO; the
 * scattering pass and the march read the (flat) table for ISO. */
enum { CLS_PHASE_EVAL_TABLE = 0, CLS_PHASE_EVAL_HG = 1, CLS_PHASE_EVAL_ISO = 2 };

/* Work-group sizes. The scattering pass and the scan use local memory sized by
 * these, so they are compile-time constants of the program. */
#define CLS_WG_SCATTER 64
#define CLS_WG_SCAN 256
#define CLS_WG_1D 64

#define CLS_PI 3.14159265358979323846f
#define CLS_INV_4PI 0.07957747154594767f

/* Light per unit sun saturates here. `thesis` re-scatters all light every
 * pass and grows without bound; 1e20 keeps every later sum (a neighbourhood
 * of up to 10^6 points times a phase peak of 10^5) inside float range. */
#define CLS_LIGHT_MAX 1e20f

/* Luminance weights (Rec. 709) for the scalar weight of the direction sum (Eq 5). */
#define CLS_LUM_R 0.2126f
#define CLS_LUM_G 0.7152f
#define CLS_LUM_B 0.0722f

/* A uniform grid over the local (cloud-centred) frame, stored sparsely: only
 * occupied cells (binning) or occupied bricks of CLS_BRICK^3 nodes (the render
 * grid) exist, listed in ascending key order and found through an
 * open-addressing hash table of hash_mask + 1 slots (grid.cl,
 * hash_find). nx, ny, nz bound the cell coordinates (the bounding box); they
 * cost nothing, and each is below CLS_KEY_AXIS so that a cell's coordinates
 * pack into one 64-bit key x + y 2^20 + z 2^40. */
typedef struct cls_grid {
    cls_float ox, oy, oz;     /* world-local position of cell (0,0,0)'s lower corner */
    cls_float cell;           /* cell edge length (node spacing for a node grid)      */
    cls_float inv_cell;
    cls_int nx, ny, nz;
    cls_int ncells;           /* occupied cells (binning) or bricks (node grid) stored */
    cls_uint hash_mask;       /* hash slots - 1 (a power of two minus one)            */
} cls_grid;

/* Cell coordinates are below 2^20 on every axis. */
#define CLS_KEY_BITS 20
#define CLS_KEY_AXIS (1 << CLS_KEY_BITS)
/* The render grid's bricks: CLS_BRICK^3 nodes each, node (i, j, k) of a brick
 * at offset i + j B + k B^2 of the brick's block of B^3 nodes. */
#define CLS_BRICK 8
#define CLS_BRICK_NODES (CLS_BRICK * CLS_BRICK * CLS_BRICK)
/* A hash slot is a uint4 (key low, key high, value, 0); an empty slot has
 * both key words all ones, which no packed key reaches. Keys with this bit of
 * the high word set mark the render grid's "reach" entries (march.cl): cell
 * regions some of whose nodes lie in an occupied brick. */
#define CLS_HASH_EMPTY 0xffffffffu
#define CLS_KEY_REACH_BIT 0x80000000u

enum { CLS_MODE_THESIS = 0, CLS_MODE_ORDERS = 1 };

/* The transfer of `orders` (scatter.cl) as a quadrature over the lattice's
 * cells: a point stands for the cube of side h around it, and the light a
 * destination receives from a source is the transfer kernel
 * f(r) = exp(-sigma r) / r^2 averaged over the source's cube, not its value
 * at the centre. For a cube of side h, <f> = f + (h^2 / 24) Laplacian f + ...,
 * and for this f the Laplacian is f (sigma^2 + 2 sigma / r + 2 / r^2), so
 *     <f> / f = 1 + (h^2 / 12) (1 / r^2 + sigma / r + sigma^2 / 2),
 * CLS_CELL_K(h^2 / 12, 1 / r, sigma) with sigma = sigma_e (D_src + D_dst) / 2.
 * Both f and its cell average are convex, so the centre value alone, the
 * midpoint rule, loses light: in an infinite uniform medium at h = 0.3 mean
 * free paths, one order keeps 0.974 of the light scattered where it must keep
 * all of it, and with this factor 1.003 (0.953 and 1.005 at 0.6).
 * The factor is geometry, derived, not fitted. */
#define CLS_CELL_K(k12, inv_r, sig) \
    (1.0f + (k12) * ((inv_r) * (inv_r) + (sig) * (inv_r) + 0.5f * (sig) * (sig)))

/* The self-cell term of `orders`: the light scattered in a point's own cube
 * that scatters again there, seen from its centre, 1 - <exp(-sigma R(w))>
 * over directions w, R(w) the distance from the centre to the cube's face
 * along w. The average is a 2-point Gauss rule for the distribution of
 * R / h over the sphere (nodes and weights from its moments; relative error
 * below 3e-5 at every sigma h, checked in tests/test_k_scatter.c). */
#define CLS_SELF_X1 0.55213831f
#define CLS_SELF_X2 0.71080649f
#define CLS_SELF_W1 0.63099909f
#define CLS_SELF_W2 0.36900091f
/* (host/physics/medium.c, cls__self_fraction, also cuts the cell at the
 * cloud's surface; the kernels read its value per point.) */
#define CLS_SELF_TERM(sigma_h) \
    (1.0f - (CLS_SELF_W1 * exp(-(sigma_h) * CLS_SELF_X1) + CLS_SELF_W2 * exp(-(sigma_h) * CLS_SELF_X2)))
enum { CLS_LSUMF_ARRIVING = 0, CLS_LSUMF_PRINTED = 1 };

typedef struct cls_pass_params {
    cls_float sigma_e;
    cls_float eps;            /* skip pairs with Ad < eps                            */
    cls_float cutoff2;        /* r_c squared                                         */
    cls_float volume;         /* h^3: the volume one point stands for (orders)        */
    cls_float a2;             /* radius^2 of the sphere of volume h^3: the closest
                                 distance the 1/d^2 fall-off is allowed to use       */
    cls_float a;              /* that radius                                         */
    cls_float cell_k;         /* h^2 / 12: the cell average of the transfer (CLS_CELL_K) */
    cls_float h;              /* the lattice spacing                                 */
    cls_float g1_r, g1_g, g1_b; /* the phase function's first moment chi_1 (mean cosine) */
    cls_int mode;             /* CLS_MODE_*                                          */
    cls_int lsum_form;        /* CLS_LSUMF_*                                         */
    cls_int reach;            /* neighbour cells visited in each direction           */
    cls_int n;                /* number of points                                    */
    cls_float hg_g;           /* HG anisotropy when phase_eval is CLS_PHASE_EVAL_HG  */
    cls_int phase_eval;       /* CLS_PHASE_EVAL_*                                    */
} cls_pass_params;

typedef struct cls_march_params {
    cls_float ex, ey, ez;     /* eye (local frame)                                   */
    cls_float rx, ry, rz;     /* camera right * tan(fov/2) * aspect                  */
    cls_float ux, uy, uz;     /* camera up * tan(fov/2)                              */
    cls_float fx, fy, fz;     /* camera forward (unit)                               */
    cls_float sx, sy, sz;     /* sun travel direction (unit)                          */
    cls_float sun_r, sun_g, sun_b;
    cls_float sky_r, sky_g, sky_b;
    cls_float sigma_e;
    cls_float step;           /* march step, local units                             */
    cls_float mie_scale, iso_scale;
    cls_float scatter_cone;   /* cone half-angle of the gathered light's direction */
    cls_int resultant_cone;   /* 1: R is a mean resultant length (orders): widen by acos R */
    cls_int width, height;
    cls_float hg_g;           /* HG anisotropy when phase_eval is CLS_PHASE_EVAL_HG  */
    cls_int phase_eval;       /* CLS_PHASE_EVAL_*                                    */
    cls_int lobes;            /* 2: the grid's D and E hold the later orders' lobe   */
    cls_float g1_r, g1_g, g1_b; /* the phase's first moment (the later orders' closure) */
} cls_march_params;

typedef struct cls_direct_params {
    cls_float sx, sy, sz;     /* sun travel direction (unit)                          */
    cls_float sigma_e;
    cls_float step;           /* march step towards the sun                          */
    cls_int n;
} cls_direct_params;

/* The cloud's own density field (field.cl), evaluated where a kernel
 * samples it: D = dens x [(1 - noise) + noise fbm(p / nscale)] x edge(sdf),
 * sdf the signed distance to the surface interpolated from the render
 * grid's channel A.w, edge a smoothstep over `edge` (a step when hard). */
/* The fBm octaves of the points' density (host/stages/points.c) and of the
 * field before a view adds finer ones. */
#define CLS_FIELD_BASE_OCTAVES 5

typedef struct cls_field_params {
    cls_float dens;           /* base density                                       */
    cls_float noise;          /* fBm amplitude in [0, 1]                             */
    cls_float inv_nscale;     /* 1 / the fBm's base wavelength                       */
    cls_float inv_edge;       /* 1 / the soft edge's width; 0 = a hard edge          */
    cls_float far;            /* sdf of a node with no distance (outside the cloud)  */
    cls_uint seed;
    cls_int octaves;          /* fBm octaves (the points' 5, more for finer pixels)  */
    cls_int on;               /* 0: no field, the density resampled from the points  */
    cls_float last_weight;    /* weight in (0, 1] of an octave beyond the points' 5
                                 that is the last: detail fades in as a camera nears */
} cls_field_params;

/* Reference path tracer (pathtrace.cl). */

typedef struct cls_pt_params {
    cls_float majorant;       /* sigma_e times the largest node density: >= sigma anywhere */
    cls_float inv_majorant;
    cls_float albedo;         /* single-scattering albedo (grey)                     */
    cls_float hg_g;           /* CLS_PHASE_EVAL_HG                                   */
    cls_int phase_mode;       /* CLS_PHASE_EVAL_*: how new directions are sampled   */
    cls_int cdf_n;            /* entries of the phase CDF (CLS_PHASE_EVAL_TABLE)     */
    cls_uint seed;
    cls_uint sample0;         /* index of this launch's first sample per pixel       */
    cls_uint samples;         /* samples per pixel in this launch                    */
    cls_int max_events;       /* safety bound on scattering events a path            */
} cls_pt_params;

/* Every struct above that a kernel takes by value, and its fields: X(struct)
 * and X(struct, field). kernels/probe.cl reports the device's sizeof and
 * offsets of each, which tests/test_layout.c compares with the host's. */
#define CLS_SHARED_STRUCTS(X) X(cls_grid) X(cls_pass_params) X(cls_march_params) X(cls_direct_params) X(cls_field_params) X(cls_pt_params)
#define CLS_SHARED_FIELDS(X) \
    X(cls_grid, ox) \
    X(cls_grid, oy) \
    X(cls_grid, oz) \
    X(cls_grid, cell) \
    X(cls_grid, inv_cell) \
    X(cls_grid, nx) \
    X(cls_grid, ny) \
    X(cls_grid, nz) \
    X(cls_grid, ncells) \
    X(cls_grid, hash_mask) \
    X(cls_pass_params, sigma_e) \
    X(cls_pass_params, eps) \
    X(cls_pass_params, cutoff2) \
    X(cls_pass_params, volume) \
    X(cls_pass_params, a2) \
    X(cls_pass_params, a) \
    X(cls_pass_params, cell_k) \
    X(cls_pass_params, h) \
    X(cls_pass_params, g1_r) \
    X(cls_pass_params, g1_g) \
    X(cls_pass_params, g1_b) \
    X(cls_pass_params, mode) \
    X(cls_pass_params, lsum_form) \
    X(cls_pass_params, reach) \
    X(cls_pass_params, n) \
    X(cls_pass_params, hg_g) \
    X(cls_pass_params, phase_eval) \
    X(cls_march_params, ex) \
    X(cls_march_params, ey) \
    X(cls_march_params, ez) \
    X(cls_march_params, rx) \
    X(cls_march_params, ry) \
    X(cls_march_params, rz) \
    X(cls_march_params, ux) \
    X(cls_march_params, uy) \
    X(cls_march_params, uz) \
    X(cls_march_params, fx) \
    X(cls_march_params, fy) \
    X(cls_march_params, fz) \
    X(cls_march_params, sx) \
    X(cls_march_params, sy) \
    X(cls_march_params, sz) \
    X(cls_march_params, sun_r) \
    X(cls_march_params, sun_g) \
    X(cls_march_params, sun_b) \
    X(cls_march_params, sky_r) \
    X(cls_march_params, sky_g) \
    X(cls_march_params, sky_b) \
    X(cls_march_params, sigma_e) \
    X(cls_march_params, step) \
    X(cls_march_params, mie_scale) \
    X(cls_march_params, iso_scale) \
    X(cls_march_params, scatter_cone) \
    X(cls_march_params, resultant_cone) \
    X(cls_march_params, width) \
    X(cls_march_params, height) \
    X(cls_march_params, hg_g) \
    X(cls_march_params, phase_eval) \
    X(cls_march_params, lobes) \
    X(cls_march_params, g1_r) \
    X(cls_march_params, g1_g) \
    X(cls_march_params, g1_b) \
    X(cls_direct_params, sx) \
    X(cls_direct_params, sy) \
    X(cls_direct_params, sz) \
    X(cls_direct_params, sigma_e) \
    X(cls_direct_params, step) \
    X(cls_direct_params, n) \
    X(cls_field_params, dens) \
    X(cls_field_params, noise) \
    X(cls_field_params, inv_nscale) \
    X(cls_field_params, inv_edge) \
    X(cls_field_params, far) \
    X(cls_field_params, seed) \
    X(cls_field_params, octaves) \
    X(cls_field_params, on) \
    X(cls_field_params, last_weight) \
    X(cls_pt_params, majorant) \
    X(cls_pt_params, inv_majorant) \
    X(cls_pt_params, albedo) \
    X(cls_pt_params, hg_g) \
    X(cls_pt_params, phase_mode) \
    X(cls_pt_params, cdf_n) \
    X(cls_pt_params, seed) \
    X(cls_pt_params, sample0) \
    X(cls_pt_params, samples) \
    X(cls_pt_params, max_events)

#ifndef __OPENCL_C_VERSION__
_Static_assert(sizeof(cls_pt_params) == 40, "cls_pt_params layout");
_Static_assert(sizeof(cls_grid) == 40, "cls_grid layout");
_Static_assert(sizeof(cls_pass_params) == 68, "cls_pass_params layout");
_Static_assert(sizeof(cls_march_params) == 140, "cls_march_params layout");
_Static_assert(sizeof(cls_direct_params) == 24, "cls_direct_params layout");
_Static_assert(sizeof(cls_field_params) == 36, "cls_field_params layout");
#endif

#endif /* CLS_SHARED_H */
