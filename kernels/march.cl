/* Final render (§5, Eq 6-8): camera rays marched through the resampled grid.
 * At each step the in-scattered radiance is
 *   sigma_e D / (4 pi) * (Am_sun Cd + [Am R mie_scale + A_iso (1 - R)] Co) * T,
 * with Am relative to isotropic (so Am / 4 pi is the normalised phase
 * function), T the transmittance accumulated by the march (Eq 7), and both
 * the radiance and the optical depth integrated with the trapezoidal rule.
 * The sky adds sky * (1 - T): a white cloud in a uniform sky radiates the sky.
 * With two lobes (mp.lobes 2, resample.cl) the scattered light is the sum of
 * two such terms, the first orders' Co, R, L and the later orders'. */
#ifndef CLS_EMBEDDED
#include "cls_shared.h"
#include "grid.cl"
#include "phase.cl"
#include "ray.cl"
#include "field.cl"
#endif

typedef struct sample_t {
    float sigma;              /* sigma_e D                      */
    float3 direct, mie, iso;  /* radiance per unit length at T=1 */
    float sdf;                /* the field's signed distance (fp.on) */
} sample_t;

/* With the density field (fp.on) the sample's density is the field's at p,
 * the sun's light exp(-sigma_e tau) from the nodes' optical depths, and the
 * scattered light, its ratio R and direction the points' density-weighted
 * means (B / A.x, and over tents of two spacings A.z / A.y and C), which the
 * field's density multiplies: the
 * silhouette and the single scattering are as sharp as the field, the
 * multiple scattering as smooth as the points, and thin edges keep their
 * light. Without it, the resampled products as they are. */
/* The scattered light of one lobe: light b (density-weighted, times
 * co_scale) of ratio r about the direction c (unnormalised), seen from
 * to_eye, added to s's layers. later: the later orders' lobe, whose closure
 * is Henyey-Greenstein of the phase's first moment times R (phase_closure_hg
 * per channel): the table's family models light of mean resultant R as
 * sunlight scattered ln R / ln g1 times, which at the R that the later
 * orders reach by their geometry near a surface (0.6-0.9) keeps half of
 * Mie's diffraction spike, where light scattered four times or more keeps a
 * few percent of it; with that family their lobe drew pinpoint glints
 * wherever its direction met the eye (the built-in cloud and the bunny, Mie,
 * 640x480). The first moment, g1 R, is the same either way. */
static void march_lobe(sample_t *s, __global const float4 *table, const cls_march_params mp,
                       float3 b, float co_scale, float3 c, float r, float3 to_eye, float k,
                       int later)
{
    float ll = length(c);
    if (!(ll > 0.0f))
        r = 0.0f; /* no direction resampled: treat the scattered light as isotropic */
    /* `orders`: the scattered light is light of mean resultant R about L
     * (cls_shared.h), seen from a point (the sun's level), and the layers part
     * it by R, the share that arrived coherent (mie) and the rest (iso).
     * `thesis` (Eq 8): the gathered light arrives from neighbours spread over
     * a cone, so its Mie lobe is the phase function averaged over that cone,
     * and the rest is isotropic. */
    float3 am = (float3)(1.0f);
    const float cs = ll > 0.0f ? dot(c / ll, to_eye) : 0.0f;
    if (ll > 0.0f)
        am = !mp.resultant_cone ? phase_eval_cone(table, mp.phase_eval, mp.hg_g, cs, mp.scatter_cone)
             : later ? (float3)(phase_closure_hg(mp.g1_r, cs, CLS_PHASE_CONE0, r).x,
                                phase_closure_hg(mp.g1_g, cs, CLS_PHASE_CONE0, r).x,
                                phase_closure_hg(mp.g1_b, cs, CLS_PHASE_CONE0, r).x)
                     : phase_eval_closure(table, mp.phase_eval, mp.hg_g, cs, CLS_PHASE_CONE0, r);
    const float3 ai = mp.resultant_cone ? am : (float3)(1.0f);
    const float3 sun = (float3)(mp.sun_r, mp.sun_g, mp.sun_b);
    s->mie += k * mp.mie_scale * am * r * co_scale * b * sun;
    s->iso += k * mp.iso_scale * ai * (1.0f - r) * co_scale * b * sun;
}

static sample_t march_sample(const cls_grid g, __global const uint4 *bricks,
                             __global const float4 *ga, __global const float4 *gb,
                             __global const float4 *gc, __global const float4 *gd,
                             __global const float4 *ge, __global const float4 *table,
                             const cls_march_params mp, const cls_field_params fp,
                             __global const float *sun_tau, float3 p, float3 to_eye, float3 am_sun)
{
    trilinear_t t = trilinear(g, bricks, p);
    float4 a = (float4)(0.0f), b = (float4)(0.0f), c = (float4)(0.0f), d = (float4)(0.0f),
           e = (float4)(0.0f);
    float absent = 0.0f, ta = 0.0f;
    const int two = mp.lobes == 2;
    for (int k = 0; k < 8; ++k) {
        if (t.id[k] < 0) {
            absent += t.w[k];
            continue;
        }
        a += t.w[k] * ga[t.id[k]];
        b += t.w[k] * gb[t.id[k]];
        c += t.w[k] * gc[t.id[k]];
        if (two) {
            d += t.w[k] * gd[t.id[k]];
            e += t.w[k] * ge[t.id[k]];
        }
        if (fp.on)
            ta += t.w[k] * sun_tau[t.id[k]];
    }
    sample_t s;
    float dens = a.x, cd = 1.0f, co_scale = 1.0f;
    s.sdf = 0.0f;
    if (fp.on) {
        s.sdf = a.w + absent * fp.far;
        dens = field_value(fp, p, s.sdf);
        /* The nodes' optical depths to the sun (field_tau), absent nodes
         * (outside, beyond the cloud's bricks) left out. Measured on the
         * default cloud (96x72, direct layer over alpha > 0.05): 0.995 of
         * the path tracer's single scattering on the same field, where
         * marching the field itself to the sun in steps of h/6 gives 0.996
         * (and two spacings marched, the rest interpolated, 0.989 at 5x the
         * cost). */
        if (dens > 0.0f && absent < 1.0f)
            cd = exp(-mp.sigma_e * ta / (1.0f - absent));
        co_scale = a.x > 0.0f ? dens / a.x : 0.0f;
    }
    s.sigma = mp.sigma_e * dens;
    float k = mp.sigma_e * CLS_INV_4PI;
    /* R: through the wide tents (A.y) with the field (resample.cl) */
    float rden = fp.on ? a.y : a.x;
    float3 sun = (float3)(mp.sun_r, mp.sun_g, mp.sun_b);
    /* D Cd: equal channels */
    s.direct = k * mp.mie_scale * am_sun * (fp.on ? dens * cd : a.y) * sun;
    s.mie = s.iso = (float3)(0.0f);
    march_lobe(&s, table, mp, b.xyz, co_scale, c.xyz,
               rden > 0.0f ? clamp(a.z / rden, 0.0f, 1.0f) : 0.0f, to_eye, k, 0);
    if (two) /* the later orders' lobe (resample.cl) */
        march_lobe(&s, table, mp, d.xyz, co_scale, e.xyz,
                   rden > 0.0f ? clamp(d.w / rden, 0.0f, 1.0f) : 0.0f, to_eye, k, 1);
    return s;
}

static int sample_zero(const sample_t s)
{
    return s.sigma == 0.0f && all(s.direct == (float3)(0.0f)) && all(s.mie == (float3)(0.0f)) &&
           all(s.iso == (float3)(0.0f));
}

/* steps_out: per pixel, the grid samples taken, with bit 31 set when the ray
 * met the cloud (a sample with density). */
__kernel void march(const cls_grid g, __global const uint4 *bricks, __global const float4 *ga,
                    __global const float4 *gb, __global const float4 *gc,
                    __global const float4 *gd, __global const float4 *ge,
                    __global const float4 *table, const cls_march_params mp,
                    const cls_field_params fp, __global const float *sun_tau,
                    __global float *out, __global uint *steps_out)
{
    int px = get_global_id(0), py = get_global_id(1);
    if (px >= mp.width || py >= mp.height)
        return;
    float3 eye = (float3)(mp.ex, mp.ey, mp.ez);
    float3 rd = camera_ray(mp, px, py);
    float3 to_eye = -rd;
    float3 am_sun = phase_eval_cone(table, mp.phase_eval, mp.hg_g,
                                    dot((float3)(mp.sx, mp.sy, mp.sz), to_eye), CLS_PHASE_CONE0);

    float2 span = grid_clip(g, eye, rd); /* the grid's box */
    float tmin = span.x, tmax = span.y;
    float3 inv = 1.0f / rd;

    float3 direct = (float3)(0.0f), mie = (float3)(0.0f), iso = (float3)(0.0f);
    float trans = 1.0f;
    uint samples = 0, met = 0;
    if (tmax > tmin) {
        /* Steps of mp.step and a last, shorter one to the exit, so that the
         * result is continuous in the ray's span through the box. Samples
         * stay at t = tmin + k step, and runs of them in empty regions are
         * skipped (march_skip): only zero samples are dropped, so the sum is
         * that of marching every step. */
        int full = (int)((tmax - tmin) / mp.step);
        float rest = (tmax - tmin) - mp.step * (float)full;
        int steps = full + (rest > 0.0f);
        float tau = 0.0f, T0 = 1.0f; /* T0 = exp(-tau), carried from step to step */
        sample_t zero;
        zero.sigma = 0.0f;
        zero.direct = zero.mie = zero.iso = (float3)(0.0f);
        zero.sdf = fp.far;
        sample_t prev = zero;
        int prev_zero = 1, k0 = march_skip(g, bricks, eye, rd, inv, tmin, mp.step, 0, full);
        if (k0 == 0) {
            prev = march_sample(g, bricks, ga, gb, gc, gd, ge, table, mp, fp, sun_tau, eye + rd * tmin, to_eye, am_sun);
            prev_zero = sample_zero(prev);
            met = prev.sigma > 0.0f;
            samples++;
        }
        for (int k = k0 + 1; k <= steps; ++k) {
            if (prev_zero && k <= full) {
                int kk = march_skip(g, bricks, eye, rd, inv, tmin, mp.step, k, full);
                if (kk > k) {
                    k = kk; /* samples k..kk are 0; prev stays the zero sample */
                    continue;
                }
            }
            float dt = k <= full ? mp.step : rest;
            float t = k <= full ? tmin + mp.step * (float)k : tmax;
            sample_t cur = march_sample(g, bricks, ga, gb, gc, gd, ge, table, mp, fp, sun_tau, eye + rd * t, to_eye,
                                        am_sun);
            samples++;
            /* A hard surface between the two samples (the field's distance
             * changes sign): the step counts only its inside part, up to
             * where the interpolated distance crosses zero, at the inside
             * sample's values. */
            sample_t s0 = prev, s1 = cur;
            if (fp.on && fp.inv_edge == 0.0f && (prev.sdf < 0.0f) != (cur.sdf < 0.0f)) {
                float f = prev.sdf / (prev.sdf - cur.sdf);
                if (prev.sdf < 0.0f) {
                    dt *= f;
                    s1 = prev;
                } else {
                    dt *= 1.0f - f;
                    s0 = cur;
                }
            }
            float tau1 = tau + 0.5f * (s0.sigma + s1.sigma) * dt;
            float T1 = exp(-tau1);
            direct += 0.5f * dt * (s0.direct * T0 + s1.direct * T1);
            mie += 0.5f * dt * (s0.mie * T0 + s1.mie * T1);
            iso += 0.5f * dt * (s0.iso * T0 + s1.iso * T1);
            tau = tau1;
            T0 = T1;
            prev = cur;
            prev_zero = sample_zero(cur);
            met |= cur.sigma > 0.0f;
            /* Past optical depth 12 (T < 6e-6) nothing further is visible in a
             * float image; stopping there bounds the cost of opaque clouds. */
            if (tau > 12.0f)
                break;
        }
        trans = T0;
    }
    steps_out[py * mp.width + px] = samples | (met ? 0x80000000u : 0u);
    float alpha = 1.0f - trans;
    float3 ambient = (float3)(mp.sky_r, mp.sky_g, mp.sky_b) * alpha;
    float3 rgb = direct + mie + iso + ambient;
    __global float *o = out + (size_t)(py * mp.width + px) * 16;
    o[0] = rgb.x; o[1] = rgb.y; o[2] = rgb.z; o[3] = alpha;
    o[4] = direct.x; o[5] = direct.y; o[6] = direct.z;
    o[7] = mie.x; o[8] = mie.y; o[9] = mie.z;
    o[10] = iso.x; o[11] = iso.y; o[12] = iso.z;
    o[13] = ambient.x; o[14] = ambient.y; o[15] = ambient.z;
}
