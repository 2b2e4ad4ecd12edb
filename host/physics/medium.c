/* The medium a solve or a render works in, from the options and the points:
 * extinction, the sun's direction, the cutoff and the pass parameters, with
 * the defaults written once, here. */
#include "physics/medium.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

cls_status cls__extinction(double sigma_e, double sigma_e_rel, double size, double *out)
{
    *out = CLS__DEFAULT_OPTICAL_THICKNESS / size;
    if (sigma_e_rel != 0.0) {
        if (!(sigma_e_rel > 0) || !isfinite(sigma_e_rel))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "sigma_e_rel: %g must be a positive, finite optical thickness",
                             sigma_e_rel);
        *out = sigma_e_rel / size;
    } else if (sigma_e != 0.0) {
        if (!(sigma_e > 0) || !isfinite(sigma_e))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "sigma_e: %g must be a positive, finite extinction", sigma_e);
        *out = sigma_e;
    }
    return CLS_OK;
}

static int cmp_f(const void *a, const void *b)
{
    float x = *(const float *)a, y = *(const float *)b;
    return (x > y) - (x < y);
}

/* The median of v (sorted in place); 0 when n is 0. */
static double median_f(float *v, size_t n)
{
    if (n == 0)
        return 0;
    qsort(v, n, sizeof *v, cmp_f);
    return v[n / 2];
}

/* given, normalised; refuses zero length and non-finite values. */
static cls_status sun_direction(const double given[3], double out[3])
{
    double v[3] = {given[0], given[1], given[2]};
    double len = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (!cls__finite3(v) || !(len > 1e-12))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "sun_dir: (%g, %g, %g) is not a direction (zero length or not finite)",
                         v[0], v[1], v[2]);
    for (int c = 0; c < 3; ++c)
        out[c] = v[c] / len;
    return CLS_OK;
}

void cls__pass_geometry(cls_pass_params *pp, double h, double sigma_e, double eps, double cutoff)
{
    double a = cbrt(3.0 / (4.0 * M_PI)) * h;
    memset(pp, 0, sizeof *pp);
    pp->sigma_e = (float)sigma_e;
    pp->eps = (float)eps;
    pp->cutoff2 = (float)(cutoff * cutoff);
    pp->volume = (float)(h * h * h);
    pp->a = (float)a;
    pp->a2 = (float)(a * a);
    pp->cell_k = (float)(h * h / 12.0);
    pp->h = (float)h;
}

cls_status cls__solve_settings_why(const cls_points *pts, const cls_solve_options *o,
                                   cls_pass_params *pp, double *cutoff, double *d_min,
                                   char *why, size_t why_cap)
{
    /* the scene's extent the spacing was planned with, not the lattice's
     * (which shrinks and grows with the spacing) */
    const double size = cls__points_extent(pts);
    double sigma;
    cls_status s = cls__extinction(o->sigma_e, o->sigma_e_rel, size, &sigma);
    if (s != CLS_OK)
        return s;
    double eps = o->eps == 0.0 ? 0.05 : o->eps;
    if (!(eps > 0.0 && eps < 1.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "eps: %g must lie in (0, 1)", eps);
    double dmin = o->d_min;
    const char *dwhy = "given (d_min)";
    if (dmin == 0.0) {
        dwhy = "the median density";
        /* The median density: soft edges and noise make the smallest density
         * tiny, and a cutoff sized for it would reach across the cloud while
         * the thin points it serves carry little light (sigma_s = sigma_e D). */
        float *tmp = malloc(pts->n * sizeof *tmp);
        if (!tmp)
            return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "solve: out of host memory");
        memcpy(tmp, pts->d, pts->n * sizeof *tmp);
        dmin = median_f(tmp, pts->n);
        free(tmp);
        /* Mostly empty: size the cutoff for the densest points instead; an
         * all-zero cloud scatters nothing and any cutoff will do. */
        if (!(dmin > 0)) {
            dmin = 0;
            for (size_t i = 0; i < pts->n; ++i)
                dmin = fmax(dmin, pts->d[i]);
            if (!(dmin > 0))
                dmin = 1;
            dwhy = "the largest density (the median is 0)";
        }
    }
    if (!(dmin > 0.0 && dmin <= 1.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "d_min: %g must lie in (0, 1]", dmin);
    double rc = -log(eps) / (sigma * dmin);
    /* The cutoff never needs to reach beyond the cloud's diagonal. */
    double diag = size * 1.7321 + pts->spacing;
    if (why)
        snprintf(why, why_cap, "r_c = -ln(eps %g) / (sigma_e %.4g x D_min %.3g, %s)%s", eps,
                 sigma, dmin, dwhy, rc > diag ? ", capped at the cloud's diagonal" : "");
    rc = fmin(rc, diag);
    if (d_min)
        *d_min = dmin;
    cls__pass_geometry(pp, pts->spacing, sigma, eps, rc);
    pp->mode = o->iteration == CLS_ITER_THESIS ? CLS_MODE_THESIS : CLS_MODE_ORDERS;
    pp->lsum_form = o->lsum == CLS_LSUM_PRINTED ? CLS_LSUMF_PRINTED : CLS_LSUMF_ARRIVING;
    pp->n = (cls_int)pts->n;
    *cutoff = rc;
    return CLS_OK;
}

/* Derived solve settings; shared with the benchmark's reference loop. The _why
 * form also gives the density that sized the cutoff and the rule in words. */
cls_status cls__solve_settings(const cls_points *pts, const cls_solve_options *o,
                               cls_pass_params *pp, double *cutoff)
{
    return cls__solve_settings_why(pts, o, pp, cutoff, NULL, NULL, 0);
}

cls_status cls__solve_sun(const cls_solve_options *o, double out[3])
{
    /* all zeros means the default; anything else, NaN included, is checked */
    static const double sun_default[3] = {CLS_DEFAULT_SUN_DIR};
    const double *given = o->sun_dir;
    if (given[0] == 0 && given[1] == 0 && given[2] == 0)
        given = sun_default;
    return sun_direction(given, out);
}

cls_status cls__medium(const cls_points *pts, const cls_solve_options *medium, double *sigma_e,
                       double sun_dir[3])
{
    cls_solve_options zero = {0};
    const cls_solve_options *m = medium ? medium : &zero;
    cls_pass_params pp;
    double rc;
    cls_status s = cls__solve_settings(pts, m, &pp, &rc);
    if (s != CLS_OK)
        return s;
    *sigma_e = pp.sigma_e; /* the float the solve would store */
    return cls__solve_sun(m, sun_dir);
}

/* The light of a point's own cell (a cube of side h, the point at its
 * centre) that scatters again within it, seen from the point:
 * 1 - <exp(-sigma R(w))> over directions w, R(w) the distance to the cube's
 * face along w; CLS_SELF_TERM (cls_shared.h) writes it as two balls of radii
 * x_k h, the 2-point Gauss rule for R. Near the surface only the part of the
 * cell inside the cloud scatters: a plane at distance depth from the centre
 * cuts each ball of radius r > depth, and directions at cos c > depth / r to
 * its normal end at the plane, at depth / c:
 *     B(r) = (1 + depth / r) / 2 (1 - e^(-sigma r))
 *            + 1/2 int_{depth/r}^1 (1 - e^(-sigma depth / c)) dc,
 * integrated by 8-point Gauss-Legendre. Without the cut, a point close to the
 * surface counts light scattered outside the cloud: in a uniform sphere of
 * optical radius 2 at 12 points across, the transfer's intercepted light at
 * the points within 0.15 radii of the surface came out 4 % high against the
 * exact integral, 1 % low with the cut. */
double cls__self_fraction(double sigma_h, double depth_h)
{
    static const double gx[8] = {-0.9602898564975363, -0.7966664774136267, -0.5255324099163290,
                                 -0.1834346424956498, 0.1834346424956498,  0.5255324099163290,
                                 0.7966664774136267,  0.9602898564975363};
    static const double gw[8] = {0.1012285362903763, 0.2223810344533745, 0.3137066458778873,
                                 0.3626837833783620, 0.3626837833783620, 0.3137066458778873,
                                 0.2223810344533745, 0.1012285362903763};
    const double xs[2] = {CLS_SELF_X1, CLS_SELF_X2}, ws[2] = {CLS_SELF_W1, CLS_SELF_W2};
    double dep = depth_h > 0.0 ? depth_h : 0.0, out = 0.0;
    for (int k = 0; k < 2; ++k) {
        const double r = xs[k], full = 1.0 - exp(-sigma_h * r);
        if (!(dep < r)) {
            out += ws[k] * full;
            continue;
        }
        const double c0 = dep / r;
        double in = 0.0;
        for (int q = 0; q < 8; ++q) {
            const double c = c0 + 0.5 * (1.0 - c0) * (gx[q] + 1.0);
            in += gw[q] * (1.0 - exp(-sigma_h * dep / c));
        }
        in *= 0.5 * (1.0 - c0);
        out += ws[k] * (0.5 * (1.0 + c0) * full + 0.5 * in);
    }
    return out;
}
