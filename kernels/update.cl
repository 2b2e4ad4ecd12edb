/* The pass update (§4, after each pass): the ratio R (Eq 1 for `thesis`, the
 * mean resultant length for `orders`), the new prominent direction, Ci += Co. Each work-item touches only its own point, so the
 * update is in place; the scattered light of `orders` ping-pongs by pass
 * parity in the host (the next pass's source is this pass's Co). */
#ifndef CLS_EMBEDDED
#include "cls_shared.h"
#endif

/* Also sums, per work-group, the luminance of this pass's light co and of the
 * new Ci into sums[group] (x: added, y: total), so that `orders` can stop
 * when a pass adds little (the host adds the few partial sums). */
__kernel void pass_update(__global float4 *ci, __global const float4 *co,
                          __global const float4 *lsum, __global float4 *lr,
                          __global float4 *lacc, const int n, const int mode,
                          __global float2 *sums, __local float2 *scratch)
{
    int i = get_global_id(0);
    int lid = get_local_id(0), ls = get_local_size(0);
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
