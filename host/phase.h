/* Internal phase-function helpers. */
#ifndef CLS_PHASE_H
#define CLS_PHASE_H
#include "clscatter.h"
#include "cls_shared.h"


typedef struct cls__phase_csv {
    size_t n;
    double *theta; /* radians, increasing 0..pi */
    double *val;   /* 3n, normalised relative-to-isotropic values */
} cls__phase_csv;

cls_status cls__phase_read_csv(const char *path, cls__phase_csv *t);
/* The same from text in memory (`name` for messages). */
cls_status cls__phase_parse_csv(const char *text, size_t len, const char *name, cls__phase_csv *t);
void cls__phase_free_csv(cls__phase_csv *t);
/* The angle of table entry i (the kernels' mapping). */
double cls__phase_theta(int i);
#define CLS_PHASE_TABLE_BYTES ((size_t)CLS_PHASE_LEVELS * CLS_PHASE_N * 16)
/* How the kernels evaluate ph (CLS_PHASE_EVAL_*), and the HG g for the
 * analytic path (0 otherwise). The table is not read in CLS_PHASE_EVAL_HG. */
int cls__phase_eval_mode(const cls_phase *ph, float *g);
/* Fills the CLS_PHASE_LEVELS x CLS_PHASE_N float4 entries (cls_shared.h). */
cls_status cls__phase_table(const cls_phase *ph, float *table4);
#endif
