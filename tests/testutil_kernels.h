/* Helpers shared by the kernel tests (test_k_*.c), which check every kernel
 * against its plain-C reference (reference/reference.h): a fixed-seed random
 * generator, a checker that collects failures, the phase tables, the common
 * march parameters and the group setup. Part of cls_testutil. */
#ifndef CLS_TESTUTIL_KERNELS_H
#define CLS_TESTUTIL_KERNELS_H

#include "testutil.h"
#include "reference.h"
#include "device/device.h"

/* ---- a fixed-seed 64-bit LCG (Knuth's MMIX constants); the high bits are used */
typedef struct tu_lcg {
    uint64_t s;
} tu_lcg;

uint32_t tu_lcg_next(tu_lcg *r);
/* Uniform in [0, 1). */
double tu_lcg_unit(tu_lcg *r);
/* Uniform in [a, b). */
double tu_lcg_range(tu_lcg *r, double a, double b);
/* Uniform on the unit sphere. */
void tu_lcg_dir(tu_lcg *r, double v[3]);

/* calloc that fails the test when out of memory (n may be 0). */
void *tu_xcalloc(size_t n, size_t size);

/* ---- a checker that collects failures (the first few printed with index, got
 * and expected), tracks the worst error relative to its tolerance, and fails
 * the test at the end with the count */
typedef struct tu_chk {
    char label[192];
    size_t checked, fails;
    double worst;              /* max |got - expected| / tolerance */
    char worst_msg[256];
} tu_chk;

void tu_chk_init(tu_chk *c, const char *label);
/* Counts a failure, printing the first 24. */
void tu_chk_fail(tu_chk *c, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* Checks |got - expected| <= abs_tol + rel_tol |expected| (tu_near); 1 when it holds. */
int tu_chk_near(tu_chk *c, const char *what, size_t idx, double got, double expected,
                double abs_tol, double rel_tol);
/* Prints the count and the worst value; fails the test when any check failed. */
void tu_chk_finish(tu_chk *c);

/* Is x within tol of an integer? */
int tu_near_integer(double x, double tol);
/* Cells of a dense grid over g's box (a binning grid stores only occupied ones). */
int tu_dense_cells(const cls_grid *g);

/* ---- phase tables, built once a program (a fraction of a second each) */
enum {
    TU_TAB_HG07,       /* HG g = 0.7 */
    TU_TAB_HG085,      /* HG g = 0.85 */
    TU_TAB_DEFAULT,    /* HG + Draine, droplets of 20 um */
    TU_TAB_ISO,        /* isotropic */
    TU_TAB_MIE,        /* the built-in Lorenz-Mie table */
    TU_TAB_COUNT
};
/* The phase function of table `which`. */
cls_phase tu_phase_of(int which);
/* Its table (cls__phase_table), freed by tu_kernel_teardown. The first call
 * checks that the host's table mapping is the references' (ref_table_theta). */
const float *tu_phase_table(int which);

/* ---- the march */
/* The march parameters the march tests share, set in mp (the camera fields
 * untouched): sun, sky, sigma_e 25 (central rays pass tau = 12), the scales,
 * and the scatter cone as stages/render.c sets it for spacing h; resultant
 * sets resultant_cone. */
void tu_march_params(cls_march_params *mp, double h, int resultant);
/* Pass parameters of `orders` for points of spacing h, from the solve's own
 * cls__pass_geometry (physics/medium.h); reach 1, no phase's first moment. */
void tu_orders_params(cls_pass_params *pp, double h, double sigma_e, double eps, double cutoff,
                      int n);

/* ---- resampling */
/* n points with what the resampling reads: the float4 position and density D,
 * Ci (float4), Cd, the float4 L and R; lo and hi bound the positions. */
typedef struct tu_cloud {
    int n;
    float *pos, *ci, *cd, *lr;
    double lo[3], hi[3];
} tu_cloud;
/* n zeroed points, empty bounds. */
void tu_cloud_alloc(tu_cloud *c, int n);
/* Point i at p (stored in float, the bounds extended) with density d. */
void tu_cloud_place(tu_cloud *c, int i, const double p[3], double d);
void tu_cloud_free(tu_cloud *c);
/* Resamples the points with spacing h into vol (cls__resample; release it) and
 * expands its sparse bricks into three dense float4 grids over vol->nodes
 * (nodes in absent bricks read 0; free() them). */
void tu_resample(const tu_cloud *c, double h, cls__volume *vol, float **ga, float **gb,
                 float **gc);

/* ---- the group of a kernel test */
/* Creates the context (tu_context) and prints the device; -1 when none. */
int tu_kernel_setup(void **state);
/* Frees the phase tables and releases the context. */
int tu_kernel_teardown(void **state);
#endif
