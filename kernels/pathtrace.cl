/* Reference path tracer: the same density field, camera, sun and sky as the
 * point renderer (march.cl), solved by Monte Carlo instead of by points.
 *
 * The medium is sigma(x) = sigma_e D(x), D the density channel of the
 * resampled node grid (resample.cl) interpolated with trilinear() exactly as
 * march_sample does, zero outside the node lattice's box. Each sample of a
 * pixel is one path from the pixel centre (the march's ray):
 *  - free flights by delta tracking (Woodcock) against a global majorant, an
 *    unbiased sampler of the collision density T(t) sigma(t) (per-brick
 *    majorants walked with a 3D DDA were tried: on the default cloud, which
 *    fills its box, they were 5-10% slower on PoCL);
 *  - at every real collision the path's weight is multiplied by the albedo
 *    (sigma_s / sigma_t) and the sun is added by next-event estimation:
 *    weight * sun * p(theta) * T_sun, with p the table's level 0 (the sun's
 *    disc, as the march uses) and T_sun estimated by ratio tracking to the
 *    grid's exit (unbiased; with Russian roulette once it falls below 0.1);
 *  - the next direction is sampled from the phase function: HG analytically,
 *    isotropic uniformly, tabulated functions (Mie, Draine, CSV) by inverting
 *    a piecewise-constant CDF over cos(theta) built on the host from the
 *    channel mean of the level-0 table, each channel weighted by
 *    p_c / pdf (exact for the table's own values, so unbiased);
 *  - unlimited depth: from the 4th event on, Russian roulette with survival
 *    min(1, max channel weight); a path is cut at its max_events-th event:
 *    it still gathers the sky if it leaves the box, but a further collision
 *    ends it (the host's max_depth, light scattered at most that often; by
 *    default a safety bound for the watchdog, never reached by a cloud that
 *    a grid of this size can hold at albedo < 1 or in practice at albedo 1);
 *  - a path that leaves the box after >= 1 collision gathers the uniform sky.
 * Channels: DIRECT = first-collision sun, MIE = sun after >= 2 collisions,
 * ISO = 0 (a path tracer has no Mie/isotropic split), AMBIENT = sky after
 * >= 1 collision, RGB = their sum (premultiplied: a ray that leaves without a
 * collision adds nothing), A = the fraction of primary rays that collide, an
 * unbiased estimate of 1 - T.
 *
 * Random numbers are a counter-based hash of (pixel, sample index, seed,
 * dimension): every sample is independent of how the samples are split into
 * launches, so an image is deterministic for a seed and progressive (the
 * first N samples of a 2N-sample image are the N-sample image). Each launch
 * adds `samples` samples a pixel into the running sums `sum`. */
#ifndef CLS_EMBEDDED
#include "cls_shared.h"
#include "grid.cl"
#include "phase.cl"
#include "ray.cl"
#include "field.cl"
#endif

/* 32-bit integer finaliser (lowbias32, Chris Wellons): full avalanche. */
static uint pt_hash(uint x)
{
    x ^= x >> 16;
    x *= 0x7feb352dU;
    x ^= x >> 15;
    x *= 0x846ca68bU;
    x ^= x >> 16;
    return x;
}

typedef struct pt_rng {
    uint key, dim;
} pt_rng;

/* Uniform in [0, 1): 24 random bits. */
static float pt_rand(pt_rng *r)
{
    uint h = pt_hash(r->key ^ pt_hash(r->dim * 0x9e3779b9U + 0x632be5abU));
    r->dim += 1;
    return (float)(h >> 8) * (1.0f / 16777216.0f);
}

/* The density at p: the cloud's own field where the points carry one
 * (field.cl, as the march reads it), else the resampled grid's. */
static float pt_density(const cls_grid g, __global const uint4 *bricks,
                        __global const float *dens, __global const float4 *ga,
                        const cls_field_params fp, float3 p)
{
    if (fp.on)
        return field_density(g, bricks, ga, fp, p);
    trilinear_t t = trilinear(g, bricks, p);
    float d = 0.0f;
    for (int k = 0; k < 8; ++k)
        if (t.id[k] >= 0)
            d += t.w[k] * dens[t.id[k]];
    return d;
}

/* Empty-space skipping for the flights. A region with no stored brick near it
 * (region_empty, ray.cl) has density exactly 0, so a flight standing in
 * one may start again at the region's exit: the exponential flight is
 * memoryless, and this is unbiased. It makes the gap between far-apart clouds
 * cost one hash lookup per 8^3-cell region instead of sigma_max x length null
 * collisions. Called only where the sampled density is 0; where rounding
 * leaves t in the same region it stops, and tracking goes on from t. */
static float pt_skip(const cls_grid g, __global const uint4 *bricks, float3 o, float3 d,
                     float3 inv_d, float t, float tmax)
{
    for (int i = 0; i < 4096 && t < tmax; ++i) {
        int3 rg = region_of(g, o + t * d);
        if (!region_empty(g, bricks, rg))
            return t;
        float te = region_exit(g, rg, o, inv_d);
        if (!(te > t))
            return t;
        t = te;
    }
    return t;
}

/* Delta tracking from o along d up to tmax: 1 and the collision distance *tc
 * when a real collision happens before tmax. */
static int pt_track(const cls_grid g, __global const uint4 *bricks, __global const float *dens,
                    __global const float4 *ga, const cls_field_params fp, const cls_pt_params pp,
                    float sigma_e, float3 o, float3 d, float tmax, pt_rng *r, float *tc)
{
    float t = 0.0f;
    float3 inv_d = 1.0f / d;
    for (;;) {
        t -= log(1.0f - pt_rand(r)) * pp.inv_majorant;
        if (!(t < tmax))
            return 0;
        float s = sigma_e * pt_density(g, bricks, dens, ga, fp, o + t * d);
        if (s == 0.0f) { /* no collision here; jump over empty space */
            t = pt_skip(g, bricks, o, d, inv_d, t, tmax);
            continue;
        }
        if (pt_rand(r) * pp.majorant < s) {
            *tc = t;
            return 1;
        }
    }
}

/* Ratio tracking: an unbiased estimate of the transmittance from o along d
 * over [0, tmax]. */
static float pt_transmit(const cls_grid g, __global const uint4 *bricks,
                         __global const float *dens, __global const float4 *ga,
                         const cls_field_params fp, const cls_pt_params pp,
                         float sigma_e, float3 o, float3 d, float tmax, pt_rng *r)
{
    float T = 1.0f, t = 0.0f;
    float3 inv_d = 1.0f / d;
    for (;;) {
        t -= log(1.0f - pt_rand(r)) * pp.inv_majorant;
        if (!(t < tmax))
            return T;
        float s = sigma_e * pt_density(g, bricks, dens, ga, fp, o + t * d);
        if (s == 0.0f) { /* nothing to attenuate; jump over empty space */
            t = pt_skip(g, bricks, o, d, inv_d, t, tmax);
            continue;
        }
        T *= fmax(1.0f - s * pp.inv_majorant, 0.0f);
        if (T < 0.1f) { /* roulette: keeps the estimate unbiased, ends dark paths */
            if (pt_rand(r) < 0.5f)
                return 0.0f;
            T *= 2.0f;
        }
    }
}

/* A unit vector at cos(theta) = c (sin(theta) = s) from d, azimuth 2 pi u. */
static float3 pt_turn(float3 d, float c, float s, float u)
{
    /* Orthonormal basis around d (Duff et al. 2017). */
    float sg = d.z >= 0.0f ? 1.0f : -1.0f;
    float a = -1.0f / (sg + d.z);
    float b = d.x * d.y * a;
    float3 t1 = (float3)(1.0f + sg * d.x * d.x * a, sg * b, -sg * d.x);
    float3 t2 = (float3)(b, sg + d.y * d.y * a, -d.y);
    float phi = 2.0f * CLS_PI * u;
    return normalize(c * d + s * (cos(phi) * t1 + sin(phi) * t2));
}

/* Samples the next direction from d and multiplies w by p / pdf per channel. */
static float3 pt_scatter(__global const float4 *table, __global const float4 *cdf,
                         const cls_pt_params pp, float3 d, float3 *w, pt_rng *r)
{
    float u = pt_rand(r), v = pt_rand(r);
    float c, s2;
    if (pp.phase_mode == CLS_PHASE_EVAL_HG && fabs(pp.hg_g) > 1e-3f) {
        float g = pp.hg_g;
        float q = (1.0f - g * g) / (1.0f - g + 2.0f * g * u);
        c = clamp((1.0f + g * g - q * q) / (2.0f * g), -1.0f, 1.0f);
        s2 = (1.0f - c) * (1.0f + c);
    } else if (pp.phase_mode != CLS_PHASE_EVAL_TABLE) {
        c = 1.0f - 2.0f * u;
        s2 = (1.0f - c) * (1.0f + c);
    } else {
        /* cdf[i] = (cos theta_i, P_i, 1 - cos, 1 + cos), P_0 = 0, P_{n-1} = 1;
         * find P_lo <= u < P_hi (so the segment has P_hi > P_lo). */
        int lo = 0, hi = pp.cdf_n - 1;
        while (hi - lo > 1) {
            int mid = (lo + hi) >> 1;
            if (cdf[mid].y <= u)
                lo = mid;
            else
                hi = mid;
        }
        float4 a = cdf[lo], b = cdf[hi];
        float f = clamp((u - a.y) / (b.y - a.y), 0.0f, 1.0f);
        c = mix(a.x, b.x, f);
        /* 1 - c and 1 + c interpolated separately keep sin(theta) accurate
         * in the forward peak, where c rounds to 1 in float. */
        s2 = mix(a.z, b.z, f) * mix(a.w, b.w, f);
        /* per unit cos(theta); the width from 1 -+ c, which float keeps exact */
        float pdf = (b.y - a.y) / (a.x >= 0.0f ? a.z - b.z : b.w - a.w);
        /* p_c / pdf over solid angle = (f_c / 4 pi) / (pdf / 2 pi). */
        *w *= phase_level(table, 0, c) * (0.5f / pdf);
    }
    return pt_turn(d, c, sqrt(fmax(s2, 0.0f)), v);
}

__kernel void pathtrace(const cls_grid g, __global const uint4 *bricks,
                        __global const float *dens, __global const float4 *ga,
                        const cls_field_params fp,
                        __global const float4 *table, __global const float4 *cdf,
                        const cls_march_params mp, const cls_pt_params pp,
                        __global float *sum, __global uint *events)
{
    int px = get_global_id(0), py = get_global_id(1);
    if (px >= mp.width || py >= mp.height)
        return;
    float3 eye = (float3)(mp.ex, mp.ey, mp.ez);
    float3 rd = camera_ray(mp, px, py);
    float3 sun_dir = (float3)(mp.sx, mp.sy, mp.sz);
    float3 sun = (float3)(mp.sun_r, mp.sun_g, mp.sun_b);
    float3 sky = (float3)(mp.sky_r, mp.sky_g, mp.sky_b);
    int use_sun = sun.x > 0.0f || sun.y > 0.0f || sun.z > 0.0f;
    float2 span = grid_clip(g, eye, rd);
    uint pixel = (uint)(py * mp.width + px);

    float3 direct = (float3)(0.0f), multi = (float3)(0.0f), ambient = (float3)(0.0f);
    float alpha = 0.0f;
    uint nev = 0;
    int medium = span.y > span.x && pp.majorant > 0.0f;
    for (uint k = 0; medium && k < pp.samples; ++k) {
        pt_rng r;
        /* hashed in turn, so that no two (pixel, sample) pairs share their
         * numbers in a pattern */
        r.key = pt_hash(pt_hash(pt_hash(pp.seed + 0x2545f491U) ^ pixel) +
                        (pp.sample0 + k) * 0x9e3779b9U);
        r.dim = 0;
        float3 x = eye + rd * span.x;
        float tc;
        if (!pt_track(g, bricks, dens, ga, fp, pp, mp.sigma_e, x, rd, span.y - span.x, &r, &tc))
            continue;
        alpha += 1.0f;
        x += rd * tc;
        float3 d = rd, w = (float3)(1.0f);
        for (int depth = 1;; ++depth) {
            ++nev;
            w *= pp.albedo;
            if (use_sun) {
                float3 f = phase_level(table, 0, dot(sun_dir, -d));
                float T = pt_transmit(g, bricks, dens, ga, fp, pp, mp.sigma_e, x, -sun_dir,
                                      grid_clip(g, x, -sun_dir).y, &r);
                float3 l = w * f * (CLS_INV_4PI * T) * sun;
                if (depth == 1)
                    direct += l;
                else
                    multi += l;
            }
            d = pt_scatter(table, cdf, pp, d, &w, &r);
            if (depth >= 4) {
                float q = fmin(fmax(fmax(w.x, w.y), w.z), 1.0f);
                if (!(pt_rand(&r) < q))
                    break;
                w /= q;
            }
            if (!pt_track(g, bricks, dens, ga, fp, pp, mp.sigma_e, x, d, grid_clip(g, x, d).y, &r, &tc)) {
                ambient += w * sky;
                break;
            }
            if (depth >= pp.max_events)
                break; /* the next scattering would exceed the depth */
            x += d * tc;
        }
    }
    float3 rgb = direct + multi + ambient;
    __global float *o = sum + (size_t)pixel * 16;
    o[0] += rgb.x; o[1] += rgb.y; o[2] += rgb.z; o[3] += alpha;
    o[4] += direct.x; o[5] += direct.y; o[6] += direct.z;
    o[7] += multi.x; o[8] += multi.y; o[9] += multi.z;
    /* o[10..12]: ISO stays 0 */
    o[13] += ambient.x; o[14] += ambient.y; o[15] += ambient.z;
    events[pixel] += nev;
}
