/* cls_scene_bench: time and device memory of a solve and a render on scenes
 * whose bounding box is much larger than their cloud (issue 6, sparse grids):
 *
 *   cls_scene_bench CASE [--passes N] [--res WxH] [--bunny PATH.glb]
 *
 * CASE is one of
 *   default  the built-in cumulus (spacing 1/40 of its size)
 *   pair     two copies of it, 1000 units apart along x, seen as the lone
 *            cloud is (the second copy is out of view)
 *   field    twenty copies of a coarser one (spacing 1/20) scattered over a
 *            30 x 20 cloud-size field, a few cloud sizes apart
 *   bunny    the mesh given with --bunny, default settings
 * Copies share one absolute extinction (12 across one cloud at density 1), so
 * each looks as the lone cloud does. Prints one JSON line; never asserts. Run
 * it under /usr/bin/time -v for the peak resident memory. */
#include "clscatter.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int fail(const char *what)
{
    fprintf(stderr, "cls_scene_bench: %s: %s\n", what, cls_last_error());
    return 1;
}

/* n copies of pts, copy k moved by off[3k..3k+2] (world units). */
static cls_status copies(const cls_points *pts, int n, const double *off, cls_points **out)
{
    cls_points_view v;
    cls_points_get_view(pts, &v);
    double *xyz = malloc((size_t)n * v.n * 3 * sizeof *xyz);
    float *d = malloc((size_t)n * v.n * sizeof *d);
    if (!xyz || !d) {
        free(xyz);
        free(d);
        return CLS_ERROR_OUT_OF_MEMORY;
    }
    for (int k = 0; k < n; ++k)
        for (size_t i = 0; i < v.n; ++i) {
            size_t j = (size_t)k * v.n + i;
            for (int c = 0; c < 3; ++c)
                xyz[3 * j + c] = v.p[3 * i + c] + v.origin[c] + off[3 * k + c];
            d[j] = v.d[i];
        }
    cls_status s = cls_points_from_arrays((size_t)n * v.n, xyz, d, v.spacing, out);
    free(xyz);
    free(d);
    return s;
}

int main(int argc, char **argv)
{
    const char *which = argc > 1 ? argv[1] : "";
    const char *bunny = NULL;
    int passes = 8, w = 640, h = 480;
    for (int i = 2; i < argc; ++i) {
        if (!strcmp(argv[i], "--passes") && i + 1 < argc)
            passes = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--res") && i + 1 < argc && sscanf(argv[i + 1], "%dx%d", &w, &h) == 2)
            ++i;
        else if (!strcmp(argv[i], "--bunny") && i + 1 < argc)
            bunny = argv[++i];
        else {
            fprintf(stderr, "cls_scene_bench: unknown option %s\n", argv[i]);
            return 2;
        }
    }
    int pair = !strcmp(which, "pair"), field = !strcmp(which, "field");
    if (!pair && !field && strcmp(which, "default") && !(strcmp(which, "bunny") == 0 && bunny)) {
        fprintf(stderr, "usage: cls_scene_bench default|pair|field|bunny [--passes N] [--res WxH] "
                        "[--bunny PATH.glb]\n");
        return 2;
    }
    cls_context *ctx;
    if (cls_context_create(NULL, &ctx) != CLS_OK)
        return fail("context");
    cls_scene *sc;
    if (cls_scene_create(&sc) != CLS_OK)
        return fail("scene");
    cls_status s = !strcmp(which, "bunny") ? cls_scene_load_gltf(sc, bunny, NULL)
                                           : cls_scene_add_default_cloud(sc);
    if (s != CLS_OK)
        return fail("scene");
    cls_points_options po = {0};
    po.spacing_rel = field ? 1.0 / 20 : 1.0 / 40;
    cls_points *pts;
    if (cls_points_create(sc, &po, &pts) != CLS_OK)
        return fail("points");
    cls_scene_destroy(sc);
    /* one cloud's size: the extinction every copy gets */
    cls_points_view v;
    cls_points_get_view(pts, &v);
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t i = 0; i < v.n; ++i)
        for (int c = 0; c < 3; ++c) {
            lo[c] = fmin(lo[c], v.p[3 * i + c]);
            hi[c] = fmax(hi[c], v.p[3 * i + c]);
        }
    double size = fmax(fmax(hi[0] - lo[0], hi[1] - lo[1]), hi[2] - lo[2]);
    if (pair || field) {
        double off[3 * 20] = {0};
        int n = pair ? 2 : 20;
        /* whole spacings, so that every copy sits on the grid alike */
        double hsp = v.spacing;
        if (pair)
            off[3] = round(1000.0 / hsp) * hsp;
        unsigned r = 12345;
        for (int k = 0; field && k < n; ++k) {
            double j[3];
            for (int c = 0; c < 3; ++c) {
                r = r * 1103515245u + 12345u;
                j[c] = ((r >> 8) & 0xffff) / 65536.0 - 0.5;
            }
            off[3 * k] = round(((k % 5) * 6.0 + 2.0 * j[0]) * size / hsp) * hsp;
            off[3 * k + 1] = round(0.5 * j[1] * size / hsp) * hsp;
            off[3 * k + 2] = round(((k / 5) * 5.0 + 2.0 * j[2]) * size / hsp) * hsp;
        }
        cls_points *many;
        if (copies(pts, n, off, &many) != CLS_OK)
            return fail("copies");
        cls_points_destroy(pts);
        pts = many;
    }
    cls_solve_options so = {0};
    so.passes = passes;
    so.sigma_e = 12.0 / size;
    cls_solve_stats ss;
    if (cls_solve(ctx, pts, &so, &ss) != CLS_OK)
        return fail("solve");
    cls_render_options ro = {0};
    ro.width = w;
    ro.height = h;
    if (pair) { /* the first copy, framed from the front */
        ro.camera_set = 1;
        for (int c = 0; c < 3; ++c)
            ro.camera.eye[c] = ro.camera.target[c] = v.origin[c] + 0.5 * (lo[c] + hi[c]);
        ro.camera.eye[1] += 0.45 * size;
        ro.camera.eye[2] += 2.5 * size;
        ro.camera.up[1] = 1;
        ro.camera.yfov_deg = 40;
    }
    cls_image *img;
    cls_render_stats rs;
    if (cls_render(ctx, pts, &ro, &img, &rs) != CLS_OK)
        return fail("render");
    double alpha = 0;
    const float *px = cls_image_pixels_const(img);
    for (size_t i = 0; i < (size_t)w * h; ++i)
        alpha += px[i * CLS_CHANNELS + CLS_CH_A];
    printf("{\"case\": \"%s\", \"points\": %zu, \"cells\": %zu, \"cells_occupied\": %zu, "
           "\"solve_seconds\": %.3f, \"solve_device_bytes\": %zu, \"seconds_direct\": %.3f, "
           "\"seconds_binning\": %.3f, \"seconds_passes\": %.3f, "
           "\"render_seconds_resample\": %.3f, \"render_seconds_march\": %.3f, "
           "\"render_device_bytes\": %zu, \"grid_nodes\": %zu, \"mean_alpha\": %.5f, "
           "\"bricks_occupied\": %zu, \"bricks_total\": %.0f, \"rays_marched\": %zu, "
           "\"steps_per_pixel\": %.2f}\n",
           which, ss.points, ss.cells, ss.cells_occupied,
           ss.seconds_upload + ss.seconds_direct + ss.seconds_binning + ss.seconds_passes +
               ss.seconds_download,
           ss.device_bytes, ss.seconds_direct, ss.seconds_binning, ss.seconds_passes,
           rs.seconds_resample, rs.seconds_march, rs.device_bytes, rs.grid_cells,
           alpha / ((double)w * h), rs.bricks_occupied, rs.bricks_total, rs.rays_marched,
           rs.steps_per_pixel);
    cls_image_destroy(img);
    cls_points_destroy(pts);
    cls_context_destroy(ctx);
    return 0;
}
