/* The --stats JSON of clscatter render and solve. */
#ifndef CLSCATTER_CLI_STATS_H
#define CLSCATTER_CLI_STATS_H

#include "clscatter.h"

/* Writes the stats JSON to path through a temporary file; ss, rs, pts and
 * scene may be NULL (what did not run). Returns 0, or 1 after printing why. */
int cli_write_stats(const char *path, const cls_solve_stats *ss, const cls_render_stats *rs,
                    const char *device, double seconds_points, double seconds_write,
                    const cls_points *pts, const cls_scene *scene, const char *phase_note);

#endif
