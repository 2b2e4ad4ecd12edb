/* The stages between the public API and the layers below: the point fill
 * (stages/points.c), the solve (stages/solve.c), the render (stages/render.c)
 * and what the render may call instead of the march: the reference path
 * tracer (stages/pathtrace.c) and the density export (stages/export.c).
 * Calls go down from here: to the medium and phase functions (physics/), the
 * kernel launches and sparse grids (device/), files (io/) and the core.
 * Private: never installed. */
#ifndef CLS_STAGES_H
#define CLS_STAGES_H

#include "device/device.h"
#include "io/io.h"
#include "physics/medium.h"
#include "physics/phase.h"

/* What a render resolved from its options (world-space camera, unit sun
 * travel direction, sun colour times intensity, sky). */
typedef struct cls__render_setup {
    const cls_points *pts;
    cls_camera cam;
    double sun_dir[3], sun_rgb[3], sky[3];
    double sigma_e;
    int width, height;
    const cls_phase *phase;
} cls__render_setup;

/* ---- the render's default view (stages/render.c) */
/* The camera cls_points_default_camera gives points whose bounding box is
 * lo..hi about origin (world = origin + local) and spacing pad: a front view
 * slightly from above that frames the box's bounding sphere grown by pad (the
 * fill plans with it before the points exist). */
void cls__default_camera_box(const double origin[3], const double lo[3], const double hi[3],
                             double pad, cls_camera *cam);

/* ---- the reference path tracer (stages/pathtrace.c) */
/* Validates the PATHTRACE options (spp, spp_offset, albedo). */
cls_status cls__pathtrace_check(const cls_render_options *o);
/* Path traces into px (CLS_CHANNELS floats a pixel, the mean of the samples). */
cls_status cls__pathtrace(cls_context *ctx, const cls__volume *vol, const cls__buf *table,
                          const float *table_host, const cls__render_setup *su,
                          const cls_march_params *mp, const cls_render_options *o, float *px,
                          cls_render_stats *rs);

/* ---- the density export (stages/export.c) */
/* Writes the density of vol densely to path (raw float32) and path.json. */
cls_status cls__export_density_write(cls_context *ctx, const cls__volume *vol,
                                     const cls__render_setup *su, const char *path);
#endif
