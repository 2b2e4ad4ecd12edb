/* Stage 1 direct light: the transmittance towards the sun (§3),
 * Cd = exp(-sigma_e * integral of D ds), per unit white sun, through the
 * cloud's density field where the points carry one (fp.on, field.cl: the
 * density the render draws), else the density resampled from the points. */
#ifndef CLS_EMBEDDED
#include "cls_shared.h"
#include "grid.cl"
#include "ray.cl"
#include "field.cl"
#endif

static float direct_density(const cls_grid g, __global const uint4 *bricks,
                            __global const float4 *ga, const cls_field_params fp, float3 p)
{
    return fp.on ? field_density(g, bricks, ga, fp, p) : grid_density(g, bricks, ga, p);
}

/* Ray/box exit distance along dir from p inside or on the box [lo, hi]. */
static float box_exit(float3 p, float3 dir, float3 lo, float3 hi)
{
    float3 inv = 1.0f / dir;  /* +-inf for zero components: handled by fmax below */
    float3 t0 = (lo - p) * inv, t1 = (hi - p) * inv;
    float3 tmax = fmax(t0, t1);
    tmax = select(tmax, (float3)(INFINITY), isnan(tmax));
    return fmax(0.0f, fmin(fmin(tmax.x, tmax.y), tmax.z));
}

__kernel void direct_light(__global const float4 *pos, const cls_direct_params dp,
                           const cls_grid g, __global const uint4 *bricks,
                           __global const float4 *gridA, const cls_field_params fp,
                           __global float *cd)
{
    int i = get_global_id(0);
    if (i >= dp.n)
        return;
    float3 p = pos[i].xyz;
    float3 to_sun = -(float3)(dp.sx, dp.sy, dp.sz);
    float3 lo = (float3)(g.ox, g.oy, g.oz);
    float3 hi = lo + (float3)(g.nx - 1, g.ny - 1, g.nz - 1) * g.cell;
    float len = box_exit(p, to_sun, lo, hi);
    /* Trapezoidal rule in steps of dp.step and a last, shorter one to the
     * exit: tau is continuous in the path length (dividing the path evenly
     * would jump whenever the step count changes). */
    int full = (int)(len / dp.step);
    float3 inv = 1.0f / to_sun;
    float prev = direct_density(g, bricks, gridA, fp, p), tau = 0.0f;
    for (int k = 1; k <= full; ++k) {
        /* Empty space: skip the samples that are exactly 0 (ray.cl). */
        if (prev == 0.0f) {
            int kk = march_skip(g, bricks, p, to_sun, inv, 0.0f, dp.step, k, full);
            if (kk > k) {
                k = kk; /* the sample at kk is 0: prev stays 0 */
                continue;
            }
        }
        float cur = direct_density(g, bricks, gridA, fp, p + to_sun * (dp.step * (float)k));
        tau += 0.5f * (prev + cur) * dp.step;
        prev = cur;
    }
    float rest = len - dp.step * (float)full;
    if (rest > 0.0f)
        tau += 0.5f * (prev + direct_density(g, bricks, gridA, fp, p + to_sun * len)) * rest;
    cd[i] = exp(-dp.sigma_e * tau);
}
