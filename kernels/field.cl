/* The cloud's own density field at the resolution a kernel samples it
 * (cls_field_params): the surface's signed distance interpolated from the
 * render grid's A.w, the points' fBm noise (the same hash, seed and octaves
 * as host/stages/points.c, in float) and their soft edge. The march, the
 * sun's optical depth (field_tau) and the path tracer read this one field,
 * so the reference sees the cloud the point renderer draws; the points are
 * samples of it on their lattice.
 *
 * field_write stores the distances: each point's and each shell node's
 * (cls_points.sdf, .shell) into A.w of its node, the others keeping the
 * resample's `far`. field_tau gives every stored node the optical depth
 * towards the sun through the field, integral of D ds (the march takes
 * exp(-sigma_e tau) of its trilinear interpolation: tau is close to linear
 * along the sun's rays, the transmittance is not). */
#ifndef CLS_EMBEDDED
#include "cls_shared.h"
#include "grid.cl"
#include "ray.cl"
#endif

/* The hash of host/stages/points.c (hash3), for the 8 corners of a noise
 * cell at once: lane k is corner (k & 1, (k >> 1) & 1, k >> 2), so that the
 * integer work runs in 8 lanes (AVX2 on PoCL) instead of 8 scalar calls; the
 * same bits a corner as the scalar form. */
static float8 field_hash3_corners(int3 i, uint seed)
{
    const int8 dx = (int8)(0, 1, 0, 1, 0, 1, 0, 1), dy = (int8)(0, 0, 1, 1, 0, 0, 1, 1),
               dz = (int8)(0, 0, 0, 0, 1, 1, 1, 1);
    uint8 h = (uint8)(seed ^ 0x9e3779b9u);
    h ^= as_uint8((int8)(i.x) + dx) * 0x85ebca6bu;
    h = rotate(h, (uint8)(13u));
    h ^= as_uint8((int8)(i.y) + dy) * 0xc2b2ae35u;
    h = rotate(h, (uint8)(13u));
    h ^= as_uint8((int8)(i.z) + dz) * 0x27d4eb2fu;
    h ^= h >> 16;
    h *= 0x7feb352du;
    h ^= h >> 15;
    h *= 0x846ca68bu;
    h ^= h >> 16;
    return convert_float8(h) * (1.0f / 4294967295.0f);
}

/* Trilinear value noise with the smoothstep fade: the corners' weights in the
 * hash's lane order, summed as a tree. */
static float field_value_noise(float3 p, uint seed)
{
    float3 f = floor(p);
    int3 i = convert_int3(f);
    float3 t = p - f;
    t = t * t * (3.0f - 2.0f * t);
    float4 wxy = (float4)(1.0f - t.x, t.x, 1.0f - t.x, t.x) *
                 (float4)(1.0f - t.y, 1.0f - t.y, t.y, t.y);
    float8 w = (float8)(wxy * (1.0f - t.z), wxy * t.z);
    float8 v = w * field_hash3_corners(i, seed);
    float4 q = v.lo + v.hi;
    float2 r = q.lo + q.hi;
    return r.x + r.y;
}

/* fBm with gain 1/2 and lacunarity 2.03: the points' CLS_FIELD_BASE_OCTAVES
 * normalised to [0, 1] (host/stages/points.c, fbm01), and the finer octaves a
 * view's pixels resolve added about zero (v - 1/2), so that the detail they
 * add keeps the density the points were solved with in the mean, the last
 * of them weighted by last_weight (so that detail fades in continuously as a
 * camera nears, without popping between frames); clamped to [0, 1]. */
static float field_fbm01(float3 p, uint seed, int octaves, float last_weight)
{
    float sum = 0.0f, amp = 0.5f, norm = 0.0f;
    for (int o = 0; o < octaves; ++o) {
        float v = field_value_noise(p, seed + (uint)o * 101u);
        if (o < CLS_FIELD_BASE_OCTAVES) {
            sum += amp * v;
            norm += amp;
        } else {
            sum += (o == octaves - 1 ? last_weight : 1.0f) * amp * (v - 0.5f);
        }
        p *= 2.03f;
        amp *= 0.5f;
    }
    return clamp(sum / norm, 0.0f, 1.0f);
}

/* D at p, whose interpolated signed distance is sdf. */
static float field_value(const cls_field_params fp, float3 p, float sdf)
{
    float e;
    if (fp.inv_edge > 0.0f) {
        float t = clamp(-sdf * fp.inv_edge, 0.0f, 1.0f);
        e = t * t * (3.0f - 2.0f * t);
    } else {
        e = sdf < 0.0f ? 1.0f : 0.0f;
    }
    if (e == 0.0f)
        return 0.0f;
    float d = fp.dens * e;
    if (fp.noise > 0.0f)
        d *= (1.0f - fp.noise) + fp.noise * field_fbm01(p * fp.inv_nscale, fp.seed, fp.octaves, fp.last_weight);
    return d;
}

/* The signed distance at p: A.w trilinearly, a node with no stored brick
 * counting as `far` (outside). */
static float field_sdf(const cls_grid g, __global const uint4 *bricks, __global const float4 *ga,
                       const cls_field_params fp, float3 p)
{
    trilinear_t t = trilinear(g, bricks, p);
    float s = 0.0f;
    for (int k = 0; k < 8; ++k)
        s += t.w[k] * (t.id[k] >= 0 ? ga[t.id[k]].w : fp.far);
    return s;
}

static float field_density(const cls_grid g, __global const uint4 *bricks,
                           __global const float4 *ga, const cls_field_params fp, float3 p)
{
    return field_value(fp, p, field_sdf(g, bricks, ga, fp, p));
}

/* The stored index of the node nearest p, or -1 when its brick is absent. */
static int field_node(const cls_grid g, __global const uint4 *bricks, float3 p)
{
    int3 i = convert_int3_rte((p - (float3)(g.ox, g.oy, g.oz)) * g.inv_cell);
    if (any(i < (int3)(0)) || i.x >= g.nx || i.y >= g.ny || i.z >= g.nz)
        return -1;
    int b = brick_find(g, bricks, i >> 3);
    if (b < 0)
        return -1;
    int3 l = i & (CLS_BRICK - 1);
    return b * CLS_BRICK_NODES + (l.z * CLS_BRICK + l.y) * CLS_BRICK + l.x;
}

/* nodes: n entries of (x, y, z, sdf), on the grid's nodes. */
__kernel void field_write(__global const float4 *nodes, const int n, const cls_grid g,
                          __global const uint4 *bricks, __global float4 *ga)
{
    int i = get_global_id(0);
    if (i >= n)
        return;
    float4 e = nodes[i];
    int id = field_node(g, bricks, e.xyz);
    if (id >= 0)
        ga[id].w = e.w;
}

/* The field densely on a lattice m times finer than the grid's nodes over
 * its box (dims the fine lattice's), x fastest: the density export. */
__kernel void field_sample(const cls_grid g, __global const uint4 *bricks,
                           __global const float4 *ga, const cls_field_params fp, const int4 dims,
                           const float fine, __global float *out)
{
    long id = get_global_id(0);
    if (id >= (long)dims.x * dims.y * dims.z)
        return;
    int x = (int)(id % dims.x), y = (int)((id / dims.x) % dims.y), z = (int)(id / ((long)dims.x * dims.y));
    float3 p = (float3)(g.ox, g.oy, g.oz) + (float3)(x, y, z) * fine;
    out[id] = field_density(g, bricks, ga, fp, p);
}

/* Optical depth towards the sun from every stored node, by the trapezoidal
 * rule in steps of dp.step to the grid's exit, stopped once sigma_e tau
 * passes 12 (a transmittance below 6e-6). */
__kernel void field_tau(const cls_grid g, __global const uint4 *bricks,
                        __global const int4 *brick_coord, __global const float4 *ga,
                        const cls_field_params fp, const cls_direct_params dp,
                        __global float *tau_out)
{
    int id = get_global_id(0);
    if (id >= g.ncells * CLS_BRICK_NODES)
        return;
    int4 bc = brick_coord[id / CLS_BRICK_NODES];
    int l = id % CLS_BRICK_NODES;
    int3 c = (int3)(bc.x * CLS_BRICK + l % CLS_BRICK, bc.y * CLS_BRICK + (l / CLS_BRICK) % CLS_BRICK,
                    bc.z * CLS_BRICK + l / (CLS_BRICK * CLS_BRICK));
    float3 p = (float3)(g.ox, g.oy, g.oz) + convert_float3(c) * g.cell;
    float3 to_sun = -(float3)(dp.sx, dp.sy, dp.sz);
    float2 span = grid_clip(g, p, to_sun);
    float len = fmax(span.y, 0.0f);
    int full = (int)(len / dp.step);
    float3 inv = 1.0f / to_sun;
    float prev = field_density(g, bricks, ga, fp, p), tau = 0.0f;
    float tau_max = 12.0f / fmax(dp.sigma_e, 1e-30f);
    for (int k = 1; k <= full && tau < tau_max; ++k) {
        if (prev == 0.0f) {
            int kk = march_skip(g, bricks, p, to_sun, inv, 0.0f, dp.step, k, full);
            if (kk > k) {
                k = kk;
                continue;
            }
        }
        float cur = field_density(g, bricks, ga, fp, p + to_sun * (dp.step * (float)k));
        tau += 0.5f * (prev + cur) * dp.step;
        prev = cur;
    }
    float rest = len - dp.step * (float)full;
    if (rest > 0.0f && tau < tau_max)
        tau += 0.5f * (prev + field_density(g, bricks, ga, fp, p + to_sun * len)) * rest;
    tau_out[id] = tau;
}
