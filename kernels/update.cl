/* The pass update (§4, after each pass): the ratio R (Eq 1 for `thesis`, the
 * mean resultant length for `orders`), the new prominent direction, Ci += Co. Each work-item touches only its own point, so the
 * update is in place; the scattered light of `orders` ping-pongs by pass
 * parity in the host (the next pass's source is this pass's Co). */
#ifndef CLS_EMBEDDED
#include "cls_shared.h"
#endif

/* The work-group's sum of each work-item's `mine` into sums[group] (the host
 * adds the few partial sums); every work-item of the group must call it. */
static void group_sum(float2 mine, __local float2 *scratch, __global float2 *sums)
{
    const int lid = get_local_id(0), ls = get_local_size(0);
    scratch[lid] = mine;
    barrier(CLK_LOCAL_MEM_FENCE);
    for (int st = 1; st < ls; st <<= 1) {
        if ((lid & (2 * st - 1)) == 0 && lid + st < ls)
            scratch[lid] += scratch[lid + st];
        barrier(CLK_LOCAL_MEM_FENCE);
    }
    if (lid == 0)
        sums[get_group_id(0)] = scratch[0];
}

/* Also sums, per work-group, the luminance of this pass's light co and of the
 * new Ci into sums[group] (x: added, y: total), so that `orders` can stop
 * when a pass adds little (the host adds the few partial sums). */
__kernel void pass_update(__global float4 *ci, __global const float4 *co,
                          __global const float4 *lsum, __global float4 *lr,
                          __global float4 *lacc, const int n, const int mode,
                          __global float2 *sums, __local float2 *scratch)
{
    int i = get_global_id(0);
    float2 mine = (float2)(0.0f);
    if (i < n) {
        float4 s = lsum[i];
        /* Scaled by the largest component first: the sums of faint light reach
         * 1e-30, whose squares would underflow and spoil the unit vector. */
        float m = fmax(fmax(fabs(s.x), fabs(s.y)), fabs(s.z));
        float3 u = m > 0.0f ? s.xyz / m : (float3)(0.0f);
        float ul = length(u);
        float len = ul * m;
        float4 v = lr[i];
        float3 l = m > 0.0f ? u / ul : v.xyz;
        float r;
        if (mode == CLS_MODE_ORDERS) {
            /* The next pass scatters this pass's light: its direction and
             * coherence are this pass's. The sums over all orders describe the
             * total scattered light that the render shades. */
            r = s.w > 0.0f ? fmin(len / s.w, 1.0f) : v.w;
            lacc[i] += s;
        } else {
            r = v.w - v.w * exp(-len); /* Eq 1 */
        }
        lr[i] = (float4)(l, r);
        float3 add = co[i].xyz;
        float3 c = fmin(ci[i].xyz + add, (float3)(CLS_LIGHT_MAX));
        ci[i] = (float4)(c, 0.0f);
        const float3 w = (float3)(0.2126f, 0.7152f, 0.0722f); /* Rec. 709 luminance */
        mine = (float2)(dot(add, w), dot(c, w));
    }
    group_sum(mine, scratch, sums);
}

/* The tail of `orders` (solve.c, sum_tail): once the ratio q between
 * successive orders is steady, the orders after the last pass's co add about
 * co (q + q^2 + ...) = co q / (1 - q). Ci and the direction sums over all
 * orders get that multiple of the last order and of its direction sum. q is
 * q_global for every point, or, with per_point, the point's own ratio of the
 * luminance of co to that of the order before it (prev), kept to [0, q_max].
 * Sums, per work-group, the luminance added and that of the new Ci into
 * sums[group] as pass_update does. */
__kernel void tail_update(__global float4 *ci, __global const float4 *co,
                          __global const float4 *prev, __global const float4 *lsum,
                          __global float4 *lacc, const int n, const float q_global,
                          const int per_point, const float q_max, __global float2 *sums,
                          __local float2 *scratch)
{
    int i = get_global_id(0);
    const float3 w = (float3)(0.2126f, 0.7152f, 0.0722f); /* Rec. 709 luminance */
    float2 mine = (float2)(0.0f);
    if (i < n) {
        float3 last = co[i].xyz;
        float q = q_global;
        if (per_point) {
            float lp = dot(prev[i].xyz, w), ll = dot(last, w);
            q = lp > 0.0f ? clamp(ll / lp, 0.0f, q_max) : 0.0f;
        }
        float f = q / (1.0f - q);
        float3 add = f * last;
        float3 c = fmin(ci[i].xyz + add, (float3)(CLS_LIGHT_MAX));
        ci[i] = (float4)(c, 0.0f);
        lacc[i] += f * lsum[i];
        mine = (float2)(dot(add, w), dot(c, w));
    }
    group_sum(mine, scratch, sums);
}

/* The tail's error estimate (solve.c, series_after_pass), after pass_update
 * of pass k: each point's own ratio q_i (the luminance of its order k, co,
 * over that of its order k - 1, prev, kept to [0, 1]) against the global q
 * the tail uses. The tail C_k q / (1 - q) is off by about
 * C_k (q_i - q) / (1 - q)^2 where the point's orders fall at q_i instead: e_i,
 * that relative to the point's light with the tail (ci + C_k q / (1 - q)).
 * Sums, per work-group, e_i^2 and the largest e_i into sums[group]. */
__kernel void tail_check(__global const float4 *ci, __global const float4 *co,
                         __global const float4 *prev, const int n, const float q,
                         __global float2 *sums, __local float2 *scratch)
{
    int i = get_global_id(0);
    int lid = get_local_id(0), ls = get_local_size(0);
    const float3 w = (float3)(0.2126f, 0.7152f, 0.0722f); /* Rec. 709 luminance */
    float2 mine = (float2)(0.0f);
    if (i < n) {
        float lp = dot(prev[i].xyz, w), ll = dot(co[i].xyz, w);
        float lt = dot(ci[i].xyz, w) + ll * q / (1.0f - q);
        float qi = lp > 0.0f ? fmin(ll / lp, 1.0f) : (ll > 0.0f ? 1.0f : q);
        float e = lt > 0.0f ? fabs(ll * (qi - q)) / ((1.0f - q) * (1.0f - q) * lt) : 0.0f;
        mine = (float2)(e * e, e);
    }
    scratch[lid] = mine;
    barrier(CLK_LOCAL_MEM_FENCE);
    for (int st = 1; st < ls; st <<= 1) {
        if ((lid & (2 * st - 1)) == 0 && lid + st < ls)
            scratch[lid] = (float2)(scratch[lid].x + scratch[lid + st].x,
                                    fmax(scratch[lid].y, scratch[lid + st].y));
        barrier(CLK_LOCAL_MEM_FENCE);
    }
    if (lid == 0)
        sums[get_group_id(0)] = scratch[0];
}
