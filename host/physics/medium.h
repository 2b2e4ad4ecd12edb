/* The medium: extinction, the sun's direction and the derived pass parameters
 * (cutoff, volume element, mode), with their defaults written once here. The
 * solve, the render, the path tracer and the point generator all ask this
 * file, so they agree on the cloud they simulate. Private: never installed. */
#ifndef CLS_PHYSICS_MEDIUM_H
#define CLS_PHYSICS_MEDIUM_H

#include "model/model.h"
#include "cls_shared.h"

/* sigma_e at density 1 when none is given: optical thickness 12 across the
 * cloud's largest extent. */
#define CLS__DEFAULT_OPTICAL_THICKNESS 12.0
/* The direction sunlight travels when neither the options nor the scene give
 * one: CLS_DEFAULT_SUN_DIR of the public header. */

/* Extinction at density 1 from the option pair (sigma_e_rel, relative to the
 * cloud's size, wins over sigma_e; both 0: the default), checked. */
cls_status cls__extinction(double sigma_e, double sigma_e_rel, double size, double *out);
/* The solve's sun travel direction: o->sun_dir, or the default when all zero. */
cls_status cls__solve_sun(const cls_solve_options *o, double out[3]);

/* The pass parameters that follow from the spacing h, extinction, eps and
 * cutoff radius (the volume element, its sphere's radius, the cell average's
 * h^2 / 12); the rest zeroed. */
void cls__pass_geometry(cls_pass_params *pp, double h, double sigma_e, double eps, double cutoff);
/* The pass parameters and cutoff radius of a solve of pts with options o;
 * shared with the benchmark's reference loop. The _why form also gives the
 * density that sized the cutoff and the rule in words. */
cls_status cls__solve_settings(const cls_points *pts, const cls_solve_options *o,
                               cls_pass_params *pp, double *cutoff);
cls_status cls__solve_settings_why(const cls_points *pts, const cls_solve_options *o,
                                   cls_pass_params *pp, double *cutoff, double *d_min,
                                   char *why, size_t why_cap);
/* The self-cell term of `orders` (kernels/scatter.cl): the fraction of a
 * point's light scattered in its own cell that scatters again there, seen
 * from the point, for a cell of optical size sigma_h = sigma_e D h whose
 * centre lies depth_h spacings inside the cloud's surface (INFINITY: none
 * near, or no surface known). */
double cls__self_fraction(double sigma_h, double depth_h);
/* sigma_e and the sun direction of unsolved points, from solve options (NULL = defaults). */
cls_status cls__medium(const cls_points *pts, const cls_solve_options *medium, double *sigma_e,
                       double sun_dir[3]);
#endif
