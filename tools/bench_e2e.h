/* cls_bench --e2e (tools/bench_e2e.c): the clscatter program end to end on the
 * built-in cloud and the models under `assets`, beside the exact method. */
#ifndef CLS_BENCH_E2E_H
#define CLS_BENCH_E2E_H

/* self: cls_bench's argv[0] (clscatter is found beside it); assets: a
 * directory holding Box/, stanford-bunny/ and teapot/ as in the shared glTF
 * models, or NULL for the built-in cloud alone. Prints the table; returns 0,
 * or 1 when a run failed. */
int e2e_report(const char *self, const char *assets, int repeats, int with_exact);

#endif
