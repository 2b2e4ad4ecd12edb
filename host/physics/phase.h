/* Phase functions: evaluation of every model and the cone-averaged tables the
 * kernels read (kernels/phase.cl), cached in the context. Private. */
#ifndef CLS_PHYSICS_PHASE_H
#define CLS_PHYSICS_PHASE_H

#include "core/cl.h"
#include "model/model.h"

/* The angle of table entry i (the kernels' mapping). */
double cls__phase_theta(int i);
/* 1 - R of the table's block r (cls_shared.h). */
double cls__phase_block_eps(int r);
/* Fills the CLS_PHASE_RLEVELS x CLS_PHASE_LEVELS x CLS_PHASE_N float4 entries
 * (cls_shared.h). */
cls_status cls__phase_table(const cls_phase *ph, float *table4);

/* The phase table for ph, kept in the context (a table file is read again
 * when its path changes, not when its contents do); on first use read from
 * the cache folder (core/cache.h, ctx->cache_dir) when it holds the entry of
 * exactly these inputs, else computed and written there. ctx->phase_note
 * says which. */
cls_status cls__context_phase_table(cls_context *ctx, const cls_phase *ph, const float **out);
/* Checks ph and says how the kernels evaluate it (CLS_PHASE_EVAL_*, HG g); the
 * table (cached per context) only when they read it, else *table = NULL. */
cls_status cls__context_phase_setup(cls_context *ctx, const cls_phase *ph, const float **table,
                                     int *eval, float *g);
/* The phase function's first moment chi_1 (its mean cosine) per channel, from
 * the table's sun level, or g for the analytic HG path. */
void cls__phase_first_moment(const float *table4, int eval, float hg_g, float g1[3]);
/* Bytes of the phase-table buffer for a table from cls__context_phase_setup
 * (a small unread one for the analytic path). */
#define CLS__PHASE_BUF_BYTES(table) ((table) ? CLS_PHASE_TABLE_BYTES : (size_t)16)
#endif
