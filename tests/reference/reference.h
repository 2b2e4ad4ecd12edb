/* Plain-C references of the kernels (kernels/, the .cl files): their documented maths in
 * double, from the same float inputs and the same float phase table, so that a
 * kernel and its reference differ by float rounding only. The kernel tests
 * (tests/test_k_*.c) compare the kernels with them; cls_bench (tools/bench.c)
 * times the scattering pass's reference against the kernel.
 *
 * Needs kernels/cls_shared.h and libm only: no CMocka and no library, so that
 * cls_bench builds without the tests and a reference never calls the code it
 * checks. */
#ifndef CLS_REFERENCE_H
#define CLS_REFERENCE_H

#include <stddef.h>
#include <stdint.h>
#include "cls_shared.h"

#define REF_PI 3.14159265358979323846

/* ---- vectors */

/* a . b */
double ref_dot3(const double a[3], const double b[3]);
/* v scaled to unit length, in place. */
void ref_normalize3(double v[3]);
/* o = a x b */
void ref_cross3(const double a[3], const double b[3], double o[3]);
/* The luminance of an rgb triple with the kernels' weights (CLS_LUM_*, lum3). */
double ref_lum(const double v[3]);

/* ---- phase tables (kernels/phase.cl) */

/* The angle of table entry i, by the mapping documented in kernels/cls_shared.h:
 * two halves of H = N/2 entries, the forward half at cos(theta) = 1 - (k/(H-1))^2,
 * the backward half at -1 + (k/(H-1))^2. The host's cls__phase_theta() must
 * agree (tests/testutil_kernels.c checks it). */
double ref_table_theta(int i);
/* The table's cap moment (channel w) as `orders` reads it for light of mean
 * resultant r: two blocks, two cone levels. */
double ref_phase_cap_moment(const float *table, double c, double cone, double r);
/* phase_level: level `level` of the table at cos(theta) = c (clamped to
 * [-1, 1]), linear in u = sqrt(1 -+ c) (H - 1) within the forward (c >= 0) or
 * backward half; rgb into out. */
void ref_phase_level(const float *table, int level, double c, double out[3]);
/* phase_cone: the table for light spread over a cone of half-angle `cone`
 * (radians): the two levels nearest log2(cone / CLS_PHASE_CONE0), blended. */
void ref_phase_cone(const float *table, double c, double cone, double out[3]);
/* phase_cone_hg: the analytic path (CLS_PHASE_EVAL_HG), HG relative to
 * isotropic with g (1 + cos cone) / 2, the cone clamped to the table's level
 * range. */
void ref_phase_cone_hg(double g, double c, double cone, double out[3]);
/* phase_rlevel: the table's block coordinate for mean resultant length r. */
double ref_phase_rlevel(double r);
/* phase_eval_closure: light of mean resultant length r scattered (cls_shared.h). */
void ref_phase_closure(const float *table, int eval, double g, double c, double cone, double r,
                       double out[3]);
/* phase_eval_cone: ref_phase_cone_hg when eval is CLS_PHASE_EVAL_HG, else
 * ref_phase_cone. */
void ref_phase_eval(const float *table, int eval, double g, double c, double cone,
                    double out[3]);
/* (1/2) the integral over [0, pi] of the kernels' interpolant of one table
 * row (CLS_PHASE_N float4 entries), channel ch, times sin(theta) d theta: 1
 * for a normalised row. Exact for the piecewise-linear interpolant (Simpson's
 * rule on each entry interval). */
double ref_table_integral(const float *row, int ch);

/* ---- grids (kernels/grid.cl) */

/* A dense node grid: nx * ny * nz nodes from (ox, oy, oz) at spacing cell,
 * stored x fastest (no hash: hash_mask 0). */
cls_grid ref_node_grid(double ox, double oy, double oz, double cell, int nx, int ny, int nz);
/* trilinear / grid_sample4: the float4 node grid grid4 (dense, on g's nodes)
 * interpolated at p; nodes outside the grid read 0. */
void ref_trilinear4(const cls_grid *g, const float *grid4, const double p[3], double out[4]);

/* ---- binning (kernels/binning.cl) */

/* The cell of point p (float4, xyz) on axis a in [0, 3): floor((p - origin) *
 * inv_cell) clamped to the grid, into want[a]; lo[a] and hi[a] are the same
 * for p moved by -+face_tol (in cells), the cells a float rounding may give
 * instead. Returns 1 when lo and hi differ on some axis (p on a cell face). */
int ref_bin_cell(const cls_grid *g, const float *p, double face_tol, int want[3], int lo[3],
                 int hi[3]);

/* ---- the scattering pass (kernels/scatter.cl) */

/* One pass's inputs: n points of float4s and the pass parameters. */
typedef struct ref_pass {
    int n;
    const float *pos4;            /* position, density D */
    const float *lr4;             /* prominent light direction L (unit), ratio R */
    const float *c4;              /* the light each point scatters (rgb) */
    const float *table;           /* the phase table; unread for CLS_PHASE_EVAL_HG */
    const cls_pass_params *pp;
} ref_pass;

/* What bounds the float error of one destination's sums, for a tolerance. */
typedef struct ref_scatter_bounds {
    double co_mag[3];             /* sum of |term| of Co */
    double ls_mag;                /* sum of |weight| of the direction sum Lsum.xyz */
    double slack_co[3];           /* |contribution| of borderline pairs */
    double slack_ls[4];
    double cond_co[3];            /* change of the phase values under COS_ULPS of cos(theta) */
    double cond_ls[4];
    uint32_t pairs_lo, pairs_hi;  /* pair count without and with the borderline pairs */
    size_t borderline;            /* pairs at the cutoff or at eps within 1e-5 */
} ref_scatter_bounds;

/* scatter_pass for destination i: every other point as a source (O(n), no
 * cells), Co (rgb) into co and Lsum (xyz; w the weight sum in CLS_MODE_ORDERS,
 * else 0) into ls, with the self-cell term in CLS_MODE_ORDERS. Returns the
 * number of pairs within the cutoff with Ad >= eps. b (may be NULL) gets the
 * bounds; they cost two more phase lookups a pair. */
uint32_t ref_scatter_point(const ref_pass *p, int i, double co[3], double ls[4],
                           ref_scatter_bounds *b);

/* ---- the pass update (kernels/update.cl) */

/* pass_update for one point from its float4 inputs: Ci + Co saturated at
 * CLS_LIGHT_MAX (rgb) into ci_out; the new L and R into lr_out (R by Eq 1 in
 * CLS_MODE_THESIS, the mean resultant length |Lsum.xyz| / Lsum.w in
 * CLS_MODE_ORDERS; L unchanged where Lsum.xyz is 0); lacc (+ Lsum in
 * CLS_MODE_ORDERS) into lacc_out. */
void ref_update_point(int mode, const float ci[4], const float co[4], const float ls[4],
                      const float lr[4], const float lacc[4], double ci_out[3],
                      double lr_out[4], double lacc_out[4]);

/* ---- direct light (kernels/direct.cl) */

/* The transmittance exp(-sigma tau) from p4 (float4, xyz) to the exit of g's
 * box along dir, tau by the trapezoid rule on the density ga[4 k] (dense float4
 * nodes) with full steps of `step` and a last, shorter one; steps_force, when
 * not 0, replaces the count of full steps (where len / step is at an integer
 * and float can tip it). *ratio = len / step. */
double ref_direct(const cls_grid *g, const float *ga, const float *p4, const double dir[3],
                  double sigma, double step, int steps_force, double *ratio);

/* ---- resampling (kernels/resample.cl) */

/* resample_grid for node (ix, iy, iz) of g by brute force over all n points:
 * the tent-weighted, density-premultiplied sums A = (D, D Cd, D R, h), B =
 * (D max(Ci - Cd, 0), 0) and C = (D L, 0), all scaled by 1 / sum(D w) where that
 * is above 1. *weight_err bounds the float error of the tent weights, summed
 * (the node position and |p - x| in float). Returns the sum of the weights. */
double ref_resample_node(const cls_grid *g, int ix, int iy, int iz, int n, const float *pos4,
                         const float *ci4, const float *cd, const float *lr4, double a[4],
                         double b[4], double c[4], double *weight_err);

/* ---- the ray march (kernels/march.cl, kernels/ray.cl) */

/* A dense render grid and the march's parameters. */
typedef struct ref_march_case {
    cls_grid g;
    float *ga, *gb, *gc;          /* A = (D, D Cd, D R, 0), B = (D Co, 0), C = (D L, 0) */
    cls_march_params mp;
    const float *table;
} ref_march_case;

/* The camera fields of mp as stages/render.c fills them: eye, forward, right
 * and up scaled by tan(yfov / 2) (right also by the aspect), image size. */
void ref_march_camera(cls_march_params *mp, const double eye[3], const double target[3],
                      double yfov_deg, int w, int h);
/* march for pixel (px, py): out gets the 16 floats (rgba, direct, mie, iso,
 * ambient rgb). steps_delta shifts the count of full steps and tau_stop is the
 * early-stop depth (12 in the kernel): both for decisions a float rounding can
 * tip. Returns the steps taken (0 for a ray that misses the box); *ratio is the
 * span over the step, *max_tau the final optical depth. */
int ref_march_pixel(const ref_march_case *m, int px, int py, int steps_delta, double tau_stop,
                    double out[16], double *ratio, double *max_tau);

#endif
