/* Phase functions in the kernels: the cone-averaged table lookup, the analytic
 * Henyey-Greenstein path, the light's closure of `orders` (cls_shared.h) and
 * luminance. Values are relative to isotropic. */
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
 * 34 degrees (test_hg_formula_cone_average_vs_table in tests/test_k_phase.c). */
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

/* The level coordinate of the table's blocks (cls_shared.h) for light of
 * mean resultant length R: block r at eps = 1 - R = eps_r, linear in eps up
 * to eps_1, in log eps up to the last series block, then linear to eps = 1. */
static float phase_rlevel(float r)
{
    const float e = 1.0f - clamp(r, 0.0f, 1.0f);
    const float top = (float)(CLS_PHASE_RLEVELS - 2);
    const float emax = CLS_PHASE_EPS_LAST;
    float lv = e <= CLS_PHASE_EPS1 ? e * (1.0f / CLS_PHASE_EPS1)
               : e <= emax        ? 1.0f + log(e * (1.0f / CLS_PHASE_EPS1)) * CLS_PHASE_INV_LN_EPSX
                                  : top + (e - emax) / (1.0f - emax);
    return clamp(lv, 0.0f, (float)(CLS_PHASE_RLEVELS - 1) - 1e-4f);
}

/* The light scattered from light of mean resultant length R about L, at
 * cos(theta) = c from L, for a source seen under `cone` (cls_shared.h): the
 * two nearest cone levels of the two nearest blocks. */
static float3 phase_closure(__global const float4 *table, float c, float cone, float r)
{
    const float rl = phase_rlevel(r);
    const int b = (int)rl;
    const float tb = rl - (float)b;
    float3 lo = phase_cone(table + b * CLS_PHASE_LEVELS * CLS_PHASE_N, c, cone);
    if (tb == 0.0f)
        return lo;
    return mix(lo, phase_cone(table + (b + 1) * CLS_PHASE_LEVELS * CLS_PHASE_N, c, cone), tb);
}

/* The same for Henyey-Greenstein: HG(g) convolved with HG(R) is HG(g R), and
 * the cone's cap multiplies the first moment by (1 + cos cone) / 2
 * (phase_cone_hg). */
static float3 phase_closure_hg(float g, float c, float cone, float r)
{
    cone = clamp(cone, CLS_PHASE_CONE0, CLS_PHASE_CONE0 * (float)(1 << (CLS_PHASE_LEVELS - 1)));
    return (float3)(hg_rel(g * clamp(r, 0.0f, 1.0f) * 0.5f * (1.0f + cos(cone)), clamp(c, -1.0f, 1.0f)));
}

static float3 phase_eval_closure(__global const float4 *table, int eval, float g, float c,
                                 float cone, float r)
{
    return eval == CLS_PHASE_EVAL_HG ? phase_closure_hg(g, c, cone, r)
                                     : phase_closure(table, c, cone, r);
}

static float lum3(float3 v)
{
    return CLS_LUM_R * v.x + CLS_LUM_G * v.y + CLS_LUM_B * v.z;
}
