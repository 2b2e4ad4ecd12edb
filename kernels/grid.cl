/* Sparse grids, shared by every kernel that reads one: cell coordinates and
 * keys, the hash lookup of occupied cells and bricks, and trilinear sampling
 * of the render grid's bricks. */
#ifndef CLS_EMBEDDED
#include "cls_shared.h"
#endif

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
 * linear probing (host/device/sparse.c, cls__hash_new and cls__hash_put; the same hash on both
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
