/* Helpers used by several kernels: phase-table lookup and grid addressing. */
#ifndef CLS_EMBEDDED
#include "cls_shared.h"
#endif

/* The phase value relative to isotropic at cos(theta) = c, per channel.
 * Index space u = sqrt(theta / pi) * (N - 1) is the inverse of the table's
 * angle mapping, so linear interpolation in u follows the forward peak. */
static float3 phase_level(__global const float4 *table, int level, float c)
{
    const int H = CLS_PHASE_N / 2;
    c = clamp(c, -1.0f, 1.0f);
    int back = c < 0.0f; /* ("half" is a type in OpenCL C) */
    float u = sqrt(back ? 1.0f + c : 1.0f - c) * (float)(H - 1);
    int i = min((int)u, H - 2);
    float t = u - (float)i;
    __global const float4 *row = table + level * CLS_PHASE_N + back * H;
    return mix(row[i].xyz, row[i + 1].xyz, t);
}

/* Lookup for light arriving from a volume element seen under a cone of
 * half-angle `cone` (radians): blends the two nearest cone levels. A cone of
 * CLS_PHASE_CONE0 is level 0, the sun's disc. */
static float3 phase_cone(__global const float4 *table, float c, float cone)
{
    float lf = clamp(log2(cone * (1.0f / CLS_PHASE_CONE0)), 0.0f,
                     (float)(CLS_PHASE_LEVELS - 1) - 1e-4f);
    int l = (int)lf;
    float t = lf - (float)l;
    float3 a = phase_level(table, l, c);
    if (l + 1 >= CLS_PHASE_LEVELS || t == 0.0f)
        return a;
    return mix(a, phase_level(table, l + 1, c), t);
}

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

/* Henyey-Greenstein relative to isotropic: 4 pi p_HG(cos theta = c). */
static float hg_rel(float g, float c)
{
    float d = fmax(1.0f + g * g - 2.0f * g * c, 1e-12f);
    return (1.0f - g * g) / (d * sqrt(d));
}

/* HG averaged over a cone of half-angle `cone`, approximated by HG with the
 * cone-averaged first moment: averaging over a cap of half-angle c multiplies
 * the first Legendre moment g by (1 + cos c) / 2, and HG keeps normalisation.
 * The cone is clamped to the table's level range so that both paths widen the
 * lobe alike. Higher moments are attenuated less than by the true average, so
 * for strong forward scattering and wide cones the peak is too high: within 1 %
 * of the cap average up to cones of 1.1 degrees for g = 0.85, 3.9 times it at
 * 34 degrees (test_hg_formula_cone_average_vs_table in tests/test_kernels.c). */
static float3 phase_cone_hg(float g, float c, float cone)
{
    cone = clamp(cone, CLS_PHASE_CONE0, CLS_PHASE_CONE0 * (float)(1 << (CLS_PHASE_LEVELS - 1)));
    return (float3)(hg_rel(g * 0.5f * (1.0f + cos(cone)), clamp(c, -1.0f, 1.0f)));
}

/* The phase function for light spread over `cone`, by the evaluation mode. */
static float3 phase_eval_cone(__global const float4 *table, int eval, float g, float c,
                              float cone)
{
    return eval == CLS_PHASE_EVAL_HG ? phase_cone_hg(g, c, cone) : phase_cone(table, c, cone);
}

static float lum3(float3 v)
{
    return CLS_LUM_R * v.x + CLS_LUM_G * v.y + CLS_LUM_B * v.z;
}

static int3 grid_cell3(const cls_grid g, float3 p)
{
    int3 c = convert_int3_rtn((p - (float3)(g.ox, g.oy, g.oz)) * g.inv_cell);
    return clamp(c, (int3)(0), (int3)(g.nx - 1, g.ny - 1, g.nz - 1));
}

static int grid_index(const cls_grid g, int3 c)
{
    return (c.z * g.ny + c.y) * g.nx + c.x;
}

/* ---- Sparse grids (cls_shared.h, cls_grid). A cell (or brick) with
 * coordinates c, 0 <= c < CLS_KEY_AXIS, has the key x + y 2^20 + z 2^40; the
 * host lists the occupied ones in ascending key order (z, then y, then x: the
 * order of the former dense index) and fills an open-addressing table with
 * linear probing (host/binning.c, hash_new and hash_put; the same hash on both
 * sides). The table is at most half full: a lookup reads about 1.5 slots. */
static ulong grid_key(int3 c)
{
    return (ulong)(uint)c.x | ((ulong)(uint)c.y << CLS_KEY_BITS) |
           ((ulong)(uint)c.z << (2 * CLS_KEY_BITS));
}

/* The value stored under key (split in 32-bit words), or -1 when absent. */
static int hash_find(__global const uint4 *tab, uint mask, uint klo, uint khi)
{
    ulong key = ((ulong)khi << 32) | (ulong)klo;
    uint s = (uint)((key * 0x9E3779B97F4A7C15UL) >> 32) & mask;
    for (uint probe = 0; probe <= mask; ++probe) {
        uint4 e = tab[s];
        if (e.x == klo && e.y == khi)
            return (int)e.z;
        if (e.x == CLS_HASH_EMPTY && e.y == CLS_HASH_EMPTY)
            return -1;
        s = (s + 1) & mask;
    }
    return -1;
}

/* Index of cell c in a binning grid's list of occupied cells (its start and
 * count), or -1 when the cell is empty or outside the grid. */
static int grid_find(const cls_grid g, __global const uint4 *tab, int3 c)
{
    if (any(c < (int3)(0)) || c.x >= g.nx || c.y >= g.ny || c.z >= g.nz)
        return -1;
    ulong k = grid_key(c);
    return hash_find(tab, g.hash_mask, (uint)k, (uint)(k >> 32));
}

/* Brick b of a node grid: its index in the stored brick list (its nodes are
 * CLS_BRICK_NODES entries from index * CLS_BRICK_NODES of every channel
 * buffer), or -1 when absent (every node in it is 0). */
static int brick_find(const cls_grid g, __global const uint4 *bricks, int3 b)
{
    if (any(b < (int3)(0)) || b.x * CLS_BRICK >= g.nx || b.y * CLS_BRICK >= g.ny ||
        b.z * CLS_BRICK >= g.nz)
        return -1;
    ulong k = grid_key(b);
    return hash_find(bricks, g.hash_mask, (uint)k, (uint)(k >> 32));
}

/* Trilinear interpolation on a sparse node grid (nodes at origin + i * cell,
 * stored in bricks): the 8 node indices around p into the grid's channel
 * buffers and their weights. Nodes outside the grid or in an absent brick get
 * index -1 (weight kept, value 0). This is the one way every kernel reads the
 * render grid:
 *     trilinear_t t = trilinear(g, bricks, p);
 *     for (k = 0; k < 8; ++k) if (t.id[k] >= 0) v += t.w[k] * channel[t.id[k]];
 * or grid_sample4 / grid_density below. */
typedef struct trilinear_t {
    int id[8];
    float w[8];
} trilinear_t;

static trilinear_t trilinear(const cls_grid g, __global const uint4 *bricks, float3 p)
{
    float3 u = (p - (float3)(g.ox, g.oy, g.oz)) * g.inv_cell;
    float3 f = floor(u);
    int3 i = convert_int3(f);
    float3 t = u - f;
    /* the 8 nodes lie in at most 2 x 2 x 2 bricks; one lookup each */
    int3 b0 = i >> 3; /* arithmetic shift: floor(i / 8), also for i < 0 */
    int3 l0 = i & (CLS_BRICK - 1);
    trilinear_t r;
    for (int k = 0; k < 8; ++k)
        r.w[k] = ((k & 1) ? t.x : 1.0f - t.x) * ((k & 2) ? t.y : 1.0f - t.y) *
                 ((k & 4) ? t.z : 1.0f - t.z);
    if (all(l0 < (int3)(CLS_BRICK - 1)) && all(i >= (int3)(0)) &&
        all(i + 1 < (int3)(g.nx, g.ny, g.nz))) {
        /* all 8 inside the grid and in one brick (343 of 512 cells): one lookup */
        int bi = brick_find(g, bricks, b0);
        int base = bi * CLS_BRICK_NODES + (l0.z * CLS_BRICK + l0.y) * CLS_BRICK + l0.x;
        for (int k = 0; k < 8; ++k)
            r.id[k] = bi < 0 ? -1
                             : base + (k & 1) + ((k >> 1) & 1) * CLS_BRICK +
                                   ((k >> 2) & 1) * CLS_BRICK * CLS_BRICK;
        return r;
    }
    int bid[8];
    for (int k = 0; k < 8; ++k)
        bid[k] = -2;
    for (int k = 0; k < 8; ++k) {
        int3 o = (int3)(k & 1, (k >> 1) & 1, (k >> 2) & 1);
        int3 j = i + o;
        int out = any(j < (int3)(0)) || j.x >= g.nx || j.y >= g.ny || j.z >= g.nz;
        /* which neighbouring brick: +1 on an axis where the node crosses over */
        int3 cross = select((int3)(0), o, l0 + o >= (int3)(CLS_BRICK));
        int slot = cross.x | (cross.y << 1) | (cross.z << 2);
        int id = -1;
        if (!out) {
            if (bid[slot] == -2)
                bid[slot] = brick_find(g, bricks, b0 + cross);
            if (bid[slot] >= 0) {
                int3 l = (l0 + o) & (CLS_BRICK - 1);
                id = bid[slot] * CLS_BRICK_NODES + (l.z * CLS_BRICK + l.y) * CLS_BRICK + l.x;
            }
        }
        r.id[k] = id;
    }
    return r;
}

/* One channel of the sparse render grid, trilinearly interpolated at p. */
static float4 grid_sample4(const cls_grid g, __global const uint4 *bricks,
                           __global const float4 *channel, float3 p)
{
    trilinear_t t = trilinear(g, bricks, p);
    float4 acc = (float4)(0.0f);
    for (int k = 0; k < 8; ++k)
        if (t.id[k] >= 0)
            acc += t.w[k] * channel[t.id[k]];
    return acc;
}

/* The density (channel A's x) at p; 0 outside the cloud. */
static float grid_density(const cls_grid g, __global const uint4 *bricks,
                          __global const float4 *ga, float3 p)
{
    trilinear_t t = trilinear(g, bricks, p);
    float acc = 0.0f;
    for (int k = 0; k < 8; ++k)
        if (t.id[k] >= 0)
            acc += t.w[k] * ga[t.id[k]].x;
    return acc;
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
