/* Lorenz-Mie solver and droplet phase tables (physics/mie.c). Internal header. */
#ifndef CLS_MIE_H
#define CLS_MIE_H
#include "core/core.h"
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The public part (cls_mie_options, cls_mie_table_write) is in clscatter.h. */

/* ---- one sphere */

/* Number of terms summed for size parameter x (Wiscombe 1980, piecewise in x). */
size_t cls__mie_nstop(double x);

/* One homogeneous sphere of size parameter x = 2 pi r / lambda and refractive
 * index m = m_re + i m_im (m_im >= 0 absorbs; relative to the medium). Any of the
 * outputs may be NULL. s11[j] = (|S1|^2 + |S2|^2) / 2 at mu[j] = cos(theta_j), so
 * that the normalised phase function is p = s11 / (pi x^2 Q_sca) per steradian.
 * 0 < x <= 20000. */
cls_status cls__mie_sphere(double x, double m_re, double m_im, size_t nmu, const double *mu,
                           double *qext, double *qsca, double *g, double *s11);

/* As cls__mie_sphere with the complex amplitudes (Bohren & Huffman's convention,
 * time factor exp(-i omega t): Im m >= 0 absorbs); s1 and s2 hold 2 nmu doubles
 * (re, im). Also Q_back = |sum (2n+1)(-1)^n (a_n - b_n)|^2 / x^2. */
cls_status cls__mie_amplitudes(double x, double m_re, double m_im, size_t nmu, const double *mu,
                               double *qext, double *qsca, double *g, double *qback, double *s1,
                               double *s2);

/* ---- water */

/* Complex refractive index of liquid water at 25 C (Hale & Querry 1973) for
 * 400 <= wavelength_nm <= 700: n linear, k log-linear between the tabulated
 * wavelengths (every 25 nm). */
cls_status cls__water_index(double wavelength_nm, double *n, double *k);

/* ---- size distributions */

typedef struct cls__mie_dist {
    double r_eff_um, v_eff;   /* gamma distribution (0 = 10 um, 0.1)                    */
    double radius_um;         /* > 0: monodisperse                                      */
    double wavelength_nm;     /* sets the size parameter                                */
    double m_re, m_im;        /* refractive index                                       */
    double step_x;            /* radius step in size parameter at the peak; 0 = 1/64    */
    int threads;              /* 0 = the online CPUs                                    */
} cls__mie_dist;

typedef struct cls__mie_dist_out {
    double g, q_ext, q_sca, albedo;
    double r_min_um, r_max_um;
    size_t radii;
    double seconds;
} cls__mie_dist_out;

#define CLS_MIE_DEFAULT_STEP_X 0.015625
#define CLS_MIE_DEFAULT_REFF_UM 10.0
#define CLS_MIE_DEFAULT_VEFF 0.1

/* The distribution's phase function 4 pi p(theta) (relative to isotropic) at
 * nmu values mu = cos(theta), and at -mu as well when phase_minus is not NULL
 * (the two cost the same as one). p = int n(r) C_sca(r) p(r,theta) dr /
 * int n(r) C_sca(r) dr. */
cls_status cls__mie_dist_phase(const cls__mie_dist *d, size_t nmu, const double *mu,
                               double *phase, double *phase_minus, cls__mie_dist_out *out);

/* The table's angle grid in degrees (malloc'd, increasing from 0 to 180):
 * 0-2 step 0.01, 2-6 step 0.02, 6-10 step 0.05, 10-60 step 0.1, 60-120 step
 * 0.25, and the mirror image to 180 (symmetric about 90, so that each
 * cos(theta) serves two angles). */
cls_status cls__mie_grid(double **theta_deg, size_t *n);

/* The table in memory: n angles (degrees) and 3 n values (r, g, b interleaved). */
typedef struct cls__mie_table {
    size_t n;
    double *theta_deg;
    double *val;
} cls__mie_table;
cls_status cls__mie_table_compute(const cls_mie_options *opt, cls__mie_table *t,
                                  cls_mie_result *out);
void cls__mie_table_free(cls__mie_table *t);

#ifdef __cplusplus
}
#endif
#endif
