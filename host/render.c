/* Stage 3 (§5): resample the solved points and ray-march the camera rays. */
#include "device.h"
#include "phase.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

cls_status cls__sun_direction(const double given[3], double out[3]);

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void cross3(const double a[3], const double b[3], double o[3])
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

static int finite3_ok(const double v[3])
{
    return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]);
}

static int normalize3(double v[3])
{
    double l = sqrt(dot3(v, v));
    if (!(l > 1e-300) || !isfinite(l))
        return 0;
    v[0] /= l; v[1] /= l; v[2] /= l;
    return 1;
}

void cls__default_camera(const cls_points *pts, cls_camera *cam)
{
    double lo[3], hi[3], r = 0;
    cls__points_bounds(pts, lo, hi);
    for (int c = 0; c < 3; ++c) {
        double e = 0.5 * (hi[c] - lo[c]);
        r += e * e;
        cam->target[c] = pts->origin[c] + 0.5 * (lo[c] + hi[c]);
    }
    r = sqrt(r) + pts->spacing;
    cam->yfov_deg = 40.0;
    double dist = r / sin(0.5 * cam->yfov_deg * M_PI / 180.0) * 1.05;
    double dir[3] = {0.0, 0.18, 1.0};
    normalize3(dir);
    for (int c = 0; c < 3; ++c)
        cam->eye[c] = cam->target[c] + dist * dir[c];
    cam->up[0] = 0; cam->up[1] = 1; cam->up[2] = 0;
}

cls_status cls__enqueue_march(cls_context *ctx, const cls__volume *vol, const cls__buf *table,
                              const cls_march_params *mp, cls__buf *fb, cls__buf *steps)
{
    cls_status s = cls__set_args(ctx, CLS_K_MARCH, sizeof(cls_grid), &vol->nodes, sizeof(cl_mem),
                                 &vol->bricks.mem, sizeof(cl_mem), &vol->a.mem, sizeof(cl_mem),
                                 &vol->b.mem, sizeof(cl_mem), &vol->c.mem, sizeof(cl_mem),
                                 &table->mem, sizeof *mp, mp, sizeof(cl_mem), &fb->mem,
                                 sizeof(cl_mem), &steps->mem, (size_t)0);
    if (s != CLS_OK)
        return s;
    /* 8x8 tiles: neighbouring rays read neighbouring grid nodes. */
    size_t local[2] = {8, 8};
    size_t global[2] = {((size_t)mp->width + 7) / 8 * 8, ((size_t)mp->height + 7) / 8 * 8};
    cl_int err = clEnqueueNDRangeKernel(ctx->queue, ctx->k[CLS_K_MARCH], 2, NULL, global, local, 0,
                                        NULL, NULL);
    return err == CL_SUCCESS ? CLS_OK : cls__cl_fail(ctx, err, "clEnqueueNDRangeKernel(march)");
}

/* cls_render, and cls_export_density when export_path is set (out unused). */
static cls_status render_impl(cls_context *ctx, const cls_points *pts, const cls_render_options *opt,
                              cls_image **out, cls_render_stats *stats, const char *export_path)
{
    cls__clear_error();
    if (!ctx || !pts || (!out && !export_path))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_render: NULL argument");
    if (out)
        *out = NULL;
    if (!ctx->k[CLS_K_MARCH])
        return cls__fail(CLS_ERROR_BUILD_PROGRAM, "cls_render: the context's kernels did not build");
    cls_render_options zero = {0};
    const cls_render_options *o = opt ? opt : &zero;
    int w = o->width ? o->width : 640, hgt = o->height ? o->height : 480;
    if (w <= 0 || hgt <= 0 || w > 16384 || hgt > 16384)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "--res: %dx%d is not a resolution between 1x1 and 16384x16384", w, hgt);
    if (o->method != CLS_METHOD_POINTS && o->method != CLS_METHOD_PATHTRACE)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "--method: %d is not points (%d) or pathtrace (%d)",
                         o->method, CLS_METHOD_POINTS, CLS_METHOD_PATHTRACE);
    /* The path tracer and the export need only the positions and densities. */
    if (!pts->solved && o->method == CLS_METHOD_POINTS && !export_path)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_render: the points have not been solved");
    if (pts->n == 0)
        return cls__fail(CLS_ERROR_EMPTY_SCENE, "cls_render: the point set is empty");
    if (o->method == CLS_METHOD_PATHTRACE && !export_path) {
        cls_status sp = cls__pathtrace_check(o);
        if (sp != CLS_OK)
            return sp;
    }
    double sigma_e = pts->sigma_e, sun_dir[3] = {pts->sun_dir[0], pts->sun_dir[1], pts->sun_dir[2]};
    if (!pts->solved) {
        cls_status sm = cls__medium(pts, o->medium, &sigma_e, sun_dir);
        if (sm != CLS_OK)
            return sm;
    }
    double step = o->step == 0.0 ? 0.5 : o->step;
    if (!(step > 0.0 && step <= 100.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "--step: %g must lie in (0, 100]", step);
    double mie_scale = o->mie_scale == 0.0 ? 1.0 : o->mie_scale;
    double iso_scale = o->iso_scale == 0.0 ? 1.0 : o->iso_scale;
    if (!(mie_scale >= 0 && isfinite(mie_scale)) || !(iso_scale >= 0 && isfinite(iso_scale)))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "--mie-scale/--iso-scale must be finite and >= 0");

    cls_camera cam;
    if (o->camera_set)
        cam = o->camera;
    else
        cls__default_camera(pts, &cam);
    double fwd[3], right[3], up[3];
    for (int c = 0; c < 3; ++c)
        fwd[c] = cam.target[c] - cam.eye[c];
    double upv[3] = {cam.up[0], cam.up[1], cam.up[2]};
    if (!normalize3(upv)) {
        upv[0] = 0; upv[1] = 1; upv[2] = 0;
    }
    if (!normalize3(fwd) || !(cam.yfov_deg > 0 && cam.yfov_deg < 179) ||
        !isfinite(cam.eye[0] + cam.eye[1] + cam.eye[2]))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "--camera: eye and target must differ and the field of view lie in "
                         "(0, 179) degrees");
    cross3(fwd, upv, right);
    if (!normalize3(right)) { /* looking along up: pick another up */
        double alt[3] = {1, 0, 0};
        cross3(fwd, alt, right);
        normalize3(right);
    }
    cross3(right, fwd, up);
    double th = tan(0.5 * cam.yfov_deg * M_PI / 180.0), aspect = (double)w / hgt;

    double sun_rgb[3] = {1, 1, 1};
    if (o->sun_set) {
        for (int c = 0; c < 3; ++c)
            sun_rgb[c] = o->sun.color[c] * (o->sun.intensity == 0 ? 1.0 : o->sun.intensity);
        if (!(sun_rgb[0] >= 0 && sun_rgb[1] >= 0 && sun_rgb[2] >= 0) || !finite3_ok(sun_rgb))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "--sun-color: (%g, %g, %g) must be finite and non-negative",
                             sun_rgb[0], sun_rgb[1], sun_rgb[2]);
    }
    double sky[3] = {0.035, 0.05, 0.08};
    if (o->no_sky)
        sky[0] = sky[1] = sky[2] = 0;
    else if (o->sky[0] != 0 || o->sky[1] != 0 || o->sky[2] != 0)
        memcpy(sky, o->sky, sizeof sky);
    if (!(sky[0] >= 0 && sky[1] >= 0 && sky[2] >= 0) || !finite3_ok(sky))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "--sky: must be finite and non-negative");

    cls_march_params mp;
    memset(&mp, 0, sizeof mp);
    /* The camera in the cloud's local frame: positions are relative to the
     * cloud's centre, which keeps float precision for far-away clouds. */
    mp.ex = (float)(cam.eye[0] - pts->origin[0]);
    mp.ey = (float)(cam.eye[1] - pts->origin[1]);
    mp.ez = (float)(cam.eye[2] - pts->origin[2]);
    mp.rx = (float)(right[0] * th * aspect); mp.ry = (float)(right[1] * th * aspect);
    mp.rz = (float)(right[2] * th * aspect);
    mp.ux = (float)(up[0] * th); mp.uy = (float)(up[1] * th); mp.uz = (float)(up[2] * th);
    mp.fx = (float)fwd[0]; mp.fy = (float)fwd[1]; mp.fz = (float)fwd[2];
    mp.sx = (float)sun_dir[0]; mp.sy = (float)sun_dir[1]; mp.sz = (float)sun_dir[2];
    mp.sun_r = (float)sun_rgb[0]; mp.sun_g = (float)sun_rgb[1]; mp.sun_b = (float)sun_rgb[2];
    mp.sky_r = (float)sky[0]; mp.sky_g = (float)sky[1]; mp.sky_b = (float)sky[2];
    mp.sigma_e = (float)sigma_e;
    mp.step = (float)(step * pts->spacing);
    mp.mie_scale = (float)mie_scale;
    /* Most gathered light comes from within a mean free path: the point
     * volume (radius a) seen from there sets the spread of its direction. */
    mp.scatter_cone = (float)atan2(cbrt(3.0 / (4.0 * M_PI)) * pts->spacing,
                                   fmax(1.0 / sigma_e, pts->spacing));
    mp.iso_scale = (float)iso_scale;
    mp.resultant_cone = pts->iteration != CLS_ITER_THESIS;
    mp.width = w;
    mp.height = hgt;

    cls_image *img = NULL;
    cls_status s = export_path ? CLS_OK : cls_image_create(w, hgt, &img);
    if (s != CLS_OK)
        return s;
    /* The solve's phase function unless the caller asks for another. */
    const cls_phase *phase = &o->phase;
    if (o->phase.kind == CLS_PHASE_DEFAULT)
        phase = pts->solved ? &pts->phase : o->medium ? &o->medium->phase : &o->phase;
    const float *table = NULL;
    int eval = CLS_PHASE_EVAL_TABLE;
    float hg_g = 0.0f;
    if (o->method == CLS_METHOD_PATHTRACE) { /* it reads the table: NEE and the CDF */
        s = cls__context_phase_setup(ctx, phase, &table, &eval, &hg_g); /* checks g */
        if (s == CLS_OK && !table)
            s = cls__context_phase_table(ctx, phase, &table);
    } else {
        s = cls__context_phase_setup(ctx, phase, &table, &eval, &hg_g);
    }
    mp.phase_eval = eval;
    mp.hg_g = hg_g;

    const int n = (int)pts->n;
    cls_render_stats rs;
    memset(&rs, 0, sizeof rs);
    rs.width = w;
    rs.height = hgt;
    ctx->bytes_peak = ctx->bytes_live;
    double lo[3], hi[3];
    cls__points_bounds(pts, lo, hi);
    cls__buf pos = {0}, ci = {0}, cd = {0}, lr = {0}, tab = {0}, fb = {0}, steps = {0};
    uint32_t *steps_host = NULL;
    cls__volume vol = {0};
    float *tmp = NULL;
    double t0 = cls__now();
    if (s == CLS_OK) {
        tmp = malloc((size_t)n * 16);
        if (!tmp)
            s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "render: out of host memory");
    }
    if (s == CLS_OK)
        s = cls__upload_pos(ctx, pts, &pos);
    if (s == CLS_OK) {
        for (int i = 0; i < n; ++i) {
            for (int c = 0; c < 3; ++c)
                tmp[4 * i + c] = pts->ci[3 * i + c];
            tmp[4 * i + 3] = 0;
        }
        s = cls__buf_create(ctx, &ci, (size_t)n * 16, tmp, "render: light Ci");
    }
    if (s == CLS_OK) {
        for (int i = 0; i < n; ++i)
            tmp[i] = pts->cd[3 * i + 1]; /* Cd is grey per unit white sun */
        s = cls__buf_create(ctx, &cd, (size_t)n * 4, tmp, "render: direct light");
    }
    if (s == CLS_OK) {
        for (int i = 0; i < n; ++i) {
            for (int c = 0; c < 3; ++c)
                tmp[4 * i + c] = pts->l[3 * i + c];
            tmp[4 * i + 3] = pts->r[i];
        }
        s = cls__buf_create(ctx, &lr, (size_t)n * 16, tmp, "render: directions");
    }
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &tab, CLS__PHASE_BUF_BYTES(table), table, "phase table");
    if (s == CLS_OK)
        s = cls__resample(ctx, &pos, &ci, &cd, &lr, n, pts->spacing, lo, hi, &vol);
    rs.seconds_resample = cls__now() - t0;
    if (s == CLS_OK) {
        const cls_grid *g = &vol.nodes;
        rs.grid_cells = (size_t)g->ncells * CLS_BRICK_NODES;
        rs.bricks_occupied = (size_t)g->ncells;
        rs.bricks_total = ceil(g->nx / (double)CLS_BRICK) * ceil(g->ny / (double)CLS_BRICK) *
                          ceil(g->nz / (double)CLS_BRICK);
    }

    t0 = cls__now();
    size_t fb_bytes = (size_t)w * hgt * CLS_CHANNELS * sizeof(float);
    cls__render_setup rsu = {pts, cam, {sun_dir[0], sun_dir[1], sun_dir[2]},
                             {sun_rgb[0], sun_rgb[1], sun_rgb[2]}, {sky[0], sky[1], sky[2]},
                             sigma_e, w, hgt, phase};
    if (export_path) {
        if (s == CLS_OK)
            s = cls__export_density_write(ctx, &vol, &rsu, export_path);
    } else if (o->method == CLS_METHOD_PATHTRACE) {
        if (s == CLS_OK)
            s = cls__pathtrace(ctx, &vol, &tab, table, &rsu, &mp, o, img->px, &rs);
    } else {
        if (s == CLS_OK)
            s = cls__buf_create(ctx, &fb, fb_bytes, NULL, "framebuffer");
        if (s == CLS_OK)
            s = cls__buf_create(ctx, &steps, (size_t)w * hgt * 4, NULL, "march steps");
        if (s == CLS_OK)
            s = cls__enqueue_march(ctx, &vol, &tab, &mp, &fb, &steps);
        if (s == CLS_OK)
            s = cls__finish(ctx);
        rs.seconds_march = cls__now() - t0;
        if (s == CLS_OK) {
            steps_host = malloc((size_t)w * hgt * 4);
            if (!steps_host)
                s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "render: out of host memory");
        }
        if (s == CLS_OK)
            s = cls__buf_read(ctx, &steps, steps_host, (size_t)w * hgt * 4);
        if (s == CLS_OK) {
            double total = 0;
            for (size_t i = 0; i < (size_t)w * hgt; ++i) {
                total += steps_host[i] & 0x7fffffffu;
                rs.rays_marched += steps_host[i] >> 31;
            }
            rs.steps_per_pixel = total / ((double)w * hgt);
        }
        t0 = cls__now();
        if (s == CLS_OK)
            s = cls__buf_read(ctx, &fb, img->px, fb_bytes);
        rs.seconds_download = cls__now() - t0;
    }
    rs.device_bytes = ctx->bytes_peak;
    cls__buf *bl[] = {&pos, &ci, &cd, &lr, &tab, &fb, &steps};
    for (size_t i = 0; i < sizeof bl / sizeof bl[0]; ++i)
        cls__buf_release(ctx, bl[i]);
    cls__volume_release(ctx, &vol);
    free(tmp);
    free(steps_host);
    if (s != CLS_OK) {
        cls_image_destroy(img);
        return s;
    }
    if (stats)
        *stats = rs;
    if (out)
        *out = img;
    return CLS_OK;
}

cls_status cls_render(cls_context *ctx, const cls_points *pts, const cls_render_options *opt,
                      cls_image **out, cls_render_stats *stats)
{
    return render_impl(ctx, pts, opt, out, stats, NULL);
}

cls_status cls_export_density(cls_context *ctx, const cls_points *pts,
                              const cls_render_options *opt, const char *path)
{
    if (!path || !*path) {
        cls__clear_error();
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "--export-density: no file name given");
    }
    return render_impl(ctx, pts, opt, NULL, NULL, path);
}
