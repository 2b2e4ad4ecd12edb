/* Rays through the render grid: the camera ray of a pixel, the clip to the
 * grid's box, and empty-space skipping over regions with no stored brick. */
#ifndef CLS_EMBEDDED
#include "cls_shared.h"
#include "grid.cl"
#endif

/* The camera ray through the centre of pixel (px, py): the one both the
 * march and the path tracer trace, so that they render the same view. */
static float3 camera_ray(const cls_march_params mp, int px, int py)
{
    float sx = (2.0f * ((float)px + 0.5f) / (float)mp.width - 1.0f);
    float sy = (1.0f - 2.0f * ((float)py + 0.5f) / (float)mp.height);
    return normalize((float3)(mp.fx, mp.fy, mp.fz) + sx * (float3)(mp.rx, mp.ry, mp.rz) +
                     sy * (float3)(mp.ux, mp.uy, mp.uz));
}

/* The ray's span [t0, t1] (t0 >= 0) inside a node grid's box: the slab test
 * the march and the path tracer share. Empty when t1 <= t0. */
static float2 grid_clip(const cls_grid g, float3 o, float3 d)
{
    float3 lo = (float3)(g.ox, g.oy, g.oz);
    float3 hi = lo + (float3)(g.nx - 1, g.ny - 1, g.nz - 1) * g.cell;
    float3 inv = 1.0f / d;
    float3 t0 = (lo - o) * inv, t1 = (hi - o) * inv;
    float3 tn = fmin(t0, t1), tf = fmax(t0, t1);
    tn = select(tn, (float3)(-INFINITY), isnan(tn));
    tf = select(tf, (float3)(INFINITY), isnan(tf));
    return (float2)(fmax(fmax(fmax(tn.x, tn.y), tn.z), 0.0f), fmin(fmin(tf.x, tf.y), tf.z));
}

/* Empty-space skipping. A "region" is the CLS_BRICK^3 cells whose lower node
 * lies in one brick; a sample in region R reads nodes of bricks R + {0,1}^3
 * only, so when none of those is stored every sample in R is exactly 0. The
 * host stores one reach key (CLS_KEY_REACH_BIT set) for every region that
 * some stored brick touches. region_of gives the region of p as trilinear
 * computes it (the same float arithmetic), so two samples in one region see
 * the same answer. */
static int3 region_of(const cls_grid g, float3 p)
{
    float3 u = (p - (float3)(g.ox, g.oy, g.oz)) * g.inv_cell;
    return convert_int3(floor(u)) >> 3;
}

static int region_empty(const cls_grid g, __global const uint4 *bricks, int3 r)
{
    if (any(r < (int3)(-1)) || r.x * CLS_BRICK >= g.nx || r.y * CLS_BRICK >= g.ny ||
        r.z * CLS_BRICK >= g.nz)
        return 1; /* no brick at or above it (region -1 touches brick 0) */
    int3 q = r + 1; /* keys are non-negative: reach keys are stored shifted by one */
    ulong k = grid_key(q);
    return hash_find(bricks, g.hash_mask, (uint)k, (uint)(k >> 32) | CLS_KEY_REACH_BIT) < 0;
}

/* The ray parameter where the ray o + d t leaves region r (inv_d = 1 / d,
 * infinite components allowed). */
static float region_exit(const cls_grid g, int3 r, float3 o, float3 inv_d)
{
    float3 lo = (float3)(g.ox, g.oy, g.oz) + convert_float3(r * CLS_BRICK) * g.cell;
    float3 hi = lo + (float3)(CLS_BRICK * g.cell);
    float3 t0 = (lo - o) * inv_d, t1 = (hi - o) * inv_d;
    float3 tf = fmax(t0, t1);
    tf = select(tf, (float3)(INFINITY), isnan(tf));
    return fmin(fmin(tf.x, tf.y), tf.z);
}

/* Samples of a march at t_k = t0 + step * k (k <= kmax): when the sample at k
 * lies in an empty region, the last index k' <= kmax whose sample lies in the
 * same region, so that samples k..k' are all exactly 0 and can be skipped
 * (positions are monotone in k, so every sample between two samples of a box
 * lies in it); k itself otherwise. The march keeps its global parameterisation
 * and drops only zero samples: the sum is the dense march's, bit for bit. */
static int march_skip(const cls_grid g, __global const uint4 *bricks, float3 o, float3 d,
                      float3 inv_d, float t0, float step, int k, int kmax)
{
    float3 p = o + d * (t0 + step * (float)k);
    int3 r = region_of(g, p);
    if (!region_empty(g, bricks, r))
        return k;
    float te = region_exit(g, r, o, inv_d);
    float kf = floor((te - t0) / step);
    int kk = kf >= (float)kmax ? kmax : (int)kf;
    /* rounding at the exit face: step back until the sample is inside */
    for (int tries = 0; kk > k && tries < 4; ++tries, --kk) {
        int3 rr = region_of(g, o + d * (t0 + step * (float)kk));
        if (all(rr == r))
            return kk;
    }
    return k;
}
