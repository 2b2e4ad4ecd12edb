/* Stage 3 (§5): resample the solved points onto the render grid and ray-march
 * the camera rays, or hand the grid to the path tracer or the density export.
 * cls_render reads as its steps: check the options, resolve the view (camera,
 * sun, sky, medium, phase), build the render grid, then march. */
#include "stages/stages.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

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

static int normalize3(double v[3])
{
    double l = sqrt(dot3(v, v));
    if (!(l > 1e-300) || !isfinite(l))
        return 0;
    v[0] /= l; v[1] /= l; v[2] /= l;
    return 1;
}

/* A front view slightly from above that frames the points' bounding sphere. */
static void default_camera(const cls_points *pts, cls_camera *cam)
{
    double lo[3], hi[3];
    cls__points_bounds(pts, lo, hi);
    cls__default_camera_box(pts->origin, lo, hi, pts->spacing, cam);
}

void cls__default_camera_box(const double origin[3], const double lo[3], const double hi[3],
                             double pad, cls_camera *cam)
{
    double r = 0;
    for (int c = 0; c < 3; ++c) {
        double e = 0.5 * (hi[c] - lo[c]);
        r += e * e;
        cam->target[c] = origin[c] + 0.5 * (lo[c] + hi[c]);
    }
    r = sqrt(r) + pad;
    cam->yfov_deg = 40.0;
    double dist = r / sin(0.5 * cam->yfov_deg * M_PI / 180.0) * 1.05;
    double dir[3] = {0.0, 0.18, 1.0};
    normalize3(dir);
    for (int c = 0; c < 3; ++c)
        cam->eye[c] = cam->target[c] + dist * dir[c];
    cam->up[0] = 0; cam->up[1] = 1; cam->up[2] = 0;
}

cls_status cls_points_default_camera(const cls_points *pts, cls_camera *out)
{
    if (!pts || !out)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_points_default_camera: pts or out is NULL");
    default_camera(pts, out);
    return CLS_OK;
}

/* Everything a render resolved before it touches the device. */
typedef struct render_plan {
    cls__render_setup su;     /* camera, sun, sky, medium, size, phase */
    cls_march_params mp;      /* the same in the kernels' local frame */
    const float *table;       /* phase table (NULL: the analytic HG path) */
    int coarse;               /* read the points' density, not their field */
} render_plan;

/* With the density field, the march's grid holds the light's ratio R and
 * direction L through tents of two spacings (kernels/resample.cl): averaged
 * over a node's neighbours, they lose the lattice-scale noise that the
 * forward peak of the phase function turns into a pattern
 * (tests/test_field.c); the scattered light keeps the tents of one. */
#define CLS_FIELD_REACH 2
/* At most this many fBm octaves finer than the points' CLS_FIELD_BASE_OCTAVES
 * that a view's pixels resolve (kernels/field.cl). */
#define CLS_FIELD_EXTRA_OCTAVES 4

/* The fBm octaves a view resolves: the points' five, and one more for each
 * halving (by 2.03) of the wavelength while it stays above two pixel
 * footprints at the cloud's nearest part, the last weighted by how far it
 * is (*last_weight, in (0, 1]): the count varies continuously with the
 * camera's distance. */
static int view_octaves(const cls_points *pts, const render_plan *p, float *last_weight)
{
    *last_weight = 1.0f;
    if (!pts->sdf || !(pts->field.noise > 0))
        return CLS_FIELD_BASE_OCTAVES;
    double lo[3], hi[3], r = 0, d = 0;
    cls__points_bounds(pts, lo, hi);
    for (int c = 0; c < 3; ++c) {
        double e = 0.5 * (hi[c] - lo[c]), m = pts->origin[c] + 0.5 * (lo[c] + hi[c]);
        r += e * e;
        d += (p->su.cam.eye[c] - m) * (p->su.cam.eye[c] - m);
    }
    double near = fmax(sqrt(d) - sqrt(r), pts->spacing);
    double foot = 2.0 * tan(0.5 * p->su.cam.yfov_deg * M_PI / 180.0) / p->su.height * near;
    double finest = pts->field.nscale / pow(2.03, CLS_FIELD_BASE_OCTAVES - 1);
    /* octaves past the points' that stay above 2 / quality footprints (the
     * fill's --quality), continuously */
    double q = pts->field.quality > 0 ? pts->field.quality : 1.0;
    double e = fmin(log(q * finest / (2.0 * foot)) / log(2.03), CLS_FIELD_EXTRA_OCTAVES);
    if (!(e > 0))
        return CLS_FIELD_BASE_OCTAVES;
    int extra = (int)ceil(e);
    *last_weight = (float)(e - (extra - 1));
    return CLS_FIELD_BASE_OCTAVES + extra;
}

/* The device side of a render: inputs, the grid, and the march's outputs. */
typedef struct render_bufs {
    cls__buf pos, ci, cd, lr, co2, lr2, tab, fb, steps;
    cls__volume vol;
} render_bufs;

static void release_bufs(cls_context *ctx, render_bufs *b)
{
    cls__buf *bl[] = {&b->pos, &b->ci, &b->cd, &b->lr, &b->co2, &b->lr2, &b->tab, &b->fb, &b->steps};
    for (size_t i = 0; i < sizeof bl / sizeof bl[0]; ++i)
        cls__buf_release(ctx, bl[i]);
    cls__volume_release(ctx, &b->vol);
}

/* A given camera: eye and target apart, finite, and a field of view in (0, 179). */
static cls_status check_camera(const cls_camera *cam)
{
    double fwd[3];
    for (int c = 0; c < 3; ++c)
        fwd[c] = cam->target[c] - cam->eye[c];
    if (!normalize3(fwd) || !(cam->yfov_deg > 0 && cam->yfov_deg < 179) ||
        !isfinite(cam->eye[0] + cam->eye[1] + cam->eye[2]))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "camera: eye and target must differ and the field of view lie in "
                         "(0, 179) degrees");
    /* an up along the view direction turns to +X (view_camera), as +Y does */
    if (!isfinite(cam->up[0] + cam->up[1] + cam->up[2]))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "camera.up: up (%g, %g, %g) is not finite",
                         cam->up[0], cam->up[1], cam->up[2]);
    return CLS_OK;
}

/* The sun's colour times its intensity (white without sun_set) and the sky
 * (its default, or none), checked. */
static cls_status light_of(const cls_render_options *o, double sun_rgb[3], double sky[3])
{
    sun_rgb[0] = sun_rgb[1] = sun_rgb[2] = 1;
    if (o->sun_set) {
        for (int c = 0; c < 3; ++c)
            sun_rgb[c] = o->sun.color[c] * (o->sun.intensity == 0 ? 1.0 : o->sun.intensity);
        if (!(sun_rgb[0] >= 0 && sun_rgb[1] >= 0 && sun_rgb[2] >= 0) || !cls__finite3(sun_rgb))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "sun.color: (%g, %g, %g) times the intensity must be finite and "
                             "non-negative",
                             sun_rgb[0], sun_rgb[1], sun_rgb[2]);
        if (!(fmax(sun_rgb[0], fmax(sun_rgb[1], sun_rgb[2])) <= CLS_MAX_RADIANCE))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "sun.color: (%g, %g, %g) times the intensity exceeds %g, past "
                             "which the image overflows",
                             sun_rgb[0], sun_rgb[1], sun_rgb[2], CLS_MAX_RADIANCE);
    }
    const double sky_default[3] = {CLS_DEFAULT_SKY};
    memcpy(sky, sky_default, sizeof sky_default);
    if (o->no_sky)
        sky[0] = sky[1] = sky[2] = 0;
    else if (o->sky[0] != 0 || o->sky[1] != 0 || o->sky[2] != 0)
        memcpy(sky, o->sky, sizeof o->sky);
    if (!(sky[0] >= 0 && sky[1] >= 0 && sky[2] >= 0) || !cls__finite3(sky))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "sky: must be finite and non-negative");
    if (!(fmax(sky[0], fmax(sky[1], sky[2])) <= CLS_MAX_RADIANCE))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "sky: (%g, %g, %g) exceeds %g, past which the image overflows", sky[0],
                         sky[1], sky[2], CLS_MAX_RADIANCE);
    return CLS_OK;
}

/* The march's step in spacings: the option's, or the default. */
static double march_step(const cls_render_options *o)
{
    return o->step == 0.0 ? CLS_DEFAULT_MARCH_STEP : o->step;
}

/* The march's work a ray: the grid's diagonal over the step. */
static cls_status check_ray_samples(const cls_points *pts, const cls_render_options *o)
{
    double lo[3], hi[3], diag2 = 0;
    cls__points_bounds(pts, lo, hi);
    for (int c = 0; c < 3; ++c)
        diag2 += (hi[c] - lo[c] + 2 * pts->spacing) * (hi[c] - lo[c] + 2 * pts->spacing);
    double step = march_step(o) * pts->spacing;
    double samples = sqrt(diag2) / step;
    if (o->method == CLS_METHOD_POINTS && !(samples <= CLS_MAX_RAY_SAMPLES))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "step: %g spacings makes %.3g samples a ray across the cloud (at most "
                         "%d): use a step of at least %.3g",
                         o->step, samples, CLS_MAX_RAY_SAMPLES,
                         sqrt(diag2) / CLS_MAX_RAY_SAMPLES / pts->spacing);
    return CLS_OK;
}

cls_status cls_render_view(const cls_points *pts, const cls_render_options *opt,
                           cls_camera *camera, double sun_dir[3])
{
    static const cls_render_options defaults;
    const cls_render_options *o = opt ? opt : &defaults;
    if (!pts)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_render_view: pts is NULL");
    if (camera) {
        if (o->camera_set)
            *camera = o->camera;
        else
            default_camera(pts, camera);
    }
    if (!sun_dir)
        return CLS_OK;
    /* as view_light: the solve's sun, or for unsolved points the medium's */
    memcpy(sun_dir, pts->sun_dir, 3 * sizeof *sun_dir);
    if (pts->solved)
        return CLS_OK;
    double sigma_e;
    return cls__medium(pts, o->medium, &sigma_e, sun_dir);
}

cls_status cls_render_check_options(const cls_points *pts, const cls_render_options *opt)
{
    static const cls_render_options defaults;
    const cls_render_options *o = opt ? opt : &defaults;
    int w = o->width ? o->width : CLS_DEFAULT_WIDTH;
    int h = o->height ? o->height : CLS_DEFAULT_HEIGHT;
    if (w <= 0 || h <= 0 || w > 16384 || h > 16384)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "width x height: %dx%d is not a resolution between 1x1 and 16384x16384",
                         w, h);
    if (o->method != CLS_METHOD_POINTS && o->method != CLS_METHOD_PATHTRACE)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "method: %d is not points (%d) or pathtrace (%d)",
                         o->method, CLS_METHOD_POINTS, CLS_METHOD_PATHTRACE);
    if (o->method == CLS_METHOD_PATHTRACE) {
        cls_status s = cls__pathtrace_check(o);
        if (s != CLS_OK)
            return s;
    }
    double step = march_step(o);
    if (!(step > 0.0 && step <= 100.0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "step: %g must lie in (0, 100]", step);
    double mie_scale = o->mie_scale == 0.0 ? 1.0 : o->mie_scale;
    double iso_scale = o->iso_scale == 0.0 ? 1.0 : o->iso_scale;
    if (!(mie_scale >= 0 && isfinite(mie_scale)))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "mie_scale: %g must be finite and >= 0",
                         mie_scale);
    if (!(iso_scale >= 0 && isfinite(iso_scale)))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "iso_scale: %g must be finite and >= 0",
                         iso_scale);
    double sun_rgb[3], sky[3];
    cls_status s = light_of(o, sun_rgb, sky);
    if (s == CLS_OK && o->camera_set)
        s = check_camera(&o->camera);
    if (s == CLS_OK && pts && pts->n > 0)
        s = check_ray_samples(pts, o);
    return s;
}

/* The arguments, the options, and points fit for the request. */
static cls_status check_request(const cls_context *ctx, const cls_points *pts,
                                const cls_render_options *o, int export, int *w, int *h)
{
    if (!ctx->k[CLS_K_MARCH])
        return cls__fail(CLS_ERROR_BUILD_PROGRAM, "cls_render: the context's kernels did not build");
    /* The path tracer's settings do not matter to the export. */
    cls_render_options checked = *o;
    if (export)
        checked.method = CLS_METHOD_POINTS;
    cls_status s = cls_render_check_options(pts, &checked);
    if (s != CLS_OK)
        return s;
    *w = o->width ? o->width : CLS_DEFAULT_WIDTH;
    *h = o->height ? o->height : CLS_DEFAULT_HEIGHT;
    /* The path tracer and the export need only the positions and densities. */
    if (!pts->solved && o->method == CLS_METHOD_POINTS && !export && pts->source[0])
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "cls_render: %s: the points have not been solved (the file holds no "
                         "solved light): render them with --method pathtrace "
                         "(CLS_METHOD_PATHTRACE), or write solved points with "
                         "`clscatter solve SCENE -o POINTS.ply` (cls_solve)",
                         pts->source);
    if (!pts->solved && o->method == CLS_METHOD_POINTS && !export)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_render: the points have not been solved");
    if (pts->n == 0)
        return cls__fail(CLS_ERROR_EMPTY_SCENE, "cls_render: the point set is empty");
    return CLS_OK;
}

/* The camera's frame in the cloud's local frame: positions are relative to
 * the cloud's centre, which keeps float precision for far-away clouds. */
static cls_status view_camera(const cls_points *pts, const cls_render_options *o,
                              render_plan *p)
{
    cls_camera cam;
    if (o->camera_set)
        cam = o->camera;
    else
        default_camera(pts, &cam);
    cls_status s = check_camera(&cam);
    if (s != CLS_OK)
        return s;
    double fwd[3], right[3], up[3];
    for (int c = 0; c < 3; ++c)
        fwd[c] = cam.target[c] - cam.eye[c];
    normalize3(fwd);
    double upv[3] = {cam.up[0], cam.up[1], cam.up[2]};
    if (!normalize3(upv)) {
        upv[0] = 0; upv[1] = 1; upv[2] = 0;
    }
    cross3(fwd, upv, right);
    if (!normalize3(right)) { /* looking along up: pick another up */
        double alt[3] = {1, 0, 0};
        cross3(fwd, alt, right);
        normalize3(right);
    }
    cross3(right, fwd, up);
    int w = p->su.width, hgt = p->su.height;
    double th = tan(0.5 * cam.yfov_deg * M_PI / 180.0), aspect = (double)w / hgt;
    cls_march_params *mp = &p->mp;
    mp->ex = (float)(cam.eye[0] - pts->origin[0]);
    mp->ey = (float)(cam.eye[1] - pts->origin[1]);
    mp->ez = (float)(cam.eye[2] - pts->origin[2]);
    mp->rx = (float)(right[0] * th * aspect); mp->ry = (float)(right[1] * th * aspect);
    mp->rz = (float)(right[2] * th * aspect);
    mp->ux = (float)(up[0] * th); mp->uy = (float)(up[1] * th); mp->uz = (float)(up[2] * th);
    mp->fx = (float)fwd[0]; mp->fy = (float)fwd[1]; mp->fz = (float)fwd[2];
    mp->width = w;
    mp->height = hgt;
    p->su.cam = cam;
    return CLS_OK;
}

/* The medium (the solve's, or for unsolved points the options'), the sun's
 * colour and the sky. */
static cls_status view_light(const cls_points *pts, const cls_render_options *o, render_plan *p)
{
    cls__render_setup *su = &p->su;
    su->sigma_e = pts->sigma_e;
    memcpy(su->sun_dir, pts->sun_dir, sizeof su->sun_dir);
    if (!pts->solved) {
        cls_status s = cls__medium(pts, o->medium, &su->sigma_e, su->sun_dir);
        if (s != CLS_OK)
            return s;
    }
    double *sun_rgb = su->sun_rgb, *sky = su->sky;
    cls_status s = light_of(o, sun_rgb, sky);
    if (s != CLS_OK)
        return s;

    cls_march_params *mp = &p->mp;
    mp->sx = (float)su->sun_dir[0]; mp->sy = (float)su->sun_dir[1]; mp->sz = (float)su->sun_dir[2];
    mp->sun_r = (float)sun_rgb[0]; mp->sun_g = (float)sun_rgb[1]; mp->sun_b = (float)sun_rgb[2];
    mp->sky_r = (float)sky[0]; mp->sky_g = (float)sky[1]; mp->sky_b = (float)sky[2];
    mp->sigma_e = (float)su->sigma_e;
    mp->step = (float)(march_step(o) * pts->spacing);
    mp->mie_scale = (float)(o->mie_scale == 0.0 ? 1.0 : o->mie_scale);
    /* Most gathered light comes from within a mean free path: the point
     * volume (radius a) seen from there sets the spread of its direction. */
    mp->scatter_cone = (float)atan2(cbrt(3.0 / (4.0 * M_PI)) * pts->spacing,
                                    fmax(1.0 / su->sigma_e, pts->spacing));
    mp->iso_scale = (float)(o->iso_scale == 0.0 ? 1.0 : o->iso_scale);
    mp->resultant_cone = pts->iteration != CLS_ITER_THESIS;
    return CLS_OK;
}

/* The solve's phase function unless the caller asks for another; the table
 * when the kernels read it (the path tracer always does: NEE and the CDF). */
static cls_status view_phase(cls_context *ctx, const cls_points *pts, const cls_render_options *o,
                             render_plan *p)
{
    const cls_phase *phase = &o->phase;
    if (o->phase.kind == CLS_PHASE_DEFAULT)
        phase = pts->solved ? &pts->phase : o->medium ? &o->medium->phase : &o->phase;
    p->su.phase = phase;
    int eval = CLS_PHASE_EVAL_TABLE;
    float hg_g = 0.0f;
    p->table = NULL;
    cls_status s = cls__context_phase_setup(ctx, phase, &p->table, &eval, &hg_g); /* checks g */
    if (s == CLS_OK && o->method == CLS_METHOD_PATHTRACE && !p->table)
        s = cls__context_phase_table(ctx, phase, &p->table);
    p->mp.phase_eval = eval;
    p->mp.hg_g = hg_g;
    if (s == CLS_OK) { /* the later orders' closure (kernels/march.cl, march_lobe) */
        float g1[3];
        cls__phase_first_moment(p->table, eval, hg_g, g1);
        p->mp.g1_r = g1[0];
        p->mp.g1_g = g1[1];
        p->mp.g1_b = g1[2];
    }
    return s;
}

/* Uploads the points and resamples them onto the render grid (for the march:
 * tents of CLS_FIELD_REACH spacings where the field gives the density). */
static cls_status build_grid(cls_context *ctx, const cls_points *pts, const render_plan *p,
                             int march, render_bufs *b, cls_render_stats *rs)
{
    const int n = (int)pts->n;
    double lo[3], hi[3];
    cls__points_bounds(pts, lo, hi);
    double t0 = cls__now();
    float *tmp = malloc((size_t)n * 16);
    cls_status s = tmp ? CLS_OK : cls__fail(CLS_ERROR_OUT_OF_MEMORY, "render: out of host memory");
    if (s == CLS_OK)
        s = cls__upload_pos(ctx, pts, &b->pos);
    if (s == CLS_OK) {
        for (int i = 0; i < n; ++i) {
            for (int c = 0; c < 3; ++c)
                tmp[4 * i + c] = pts->ci[3 * i + c];
            tmp[4 * i + 3] = 0;
        }
        s = cls__buf_create(ctx, &b->ci, (size_t)n * 16, tmp, "render: light Ci");
    }
    if (s == CLS_OK) {
        for (int i = 0; i < n; ++i)
            tmp[i] = pts->cd[3 * i + 1]; /* Cd is grey per unit white sun */
        s = cls__buf_create(ctx, &b->cd, (size_t)n * 4, tmp, "render: direct light");
    }
    /* two lobes (cls_points_view): the first one's direction and ratio, and
     * the later orders' light, direction and ratio */
    const int two = pts->co1 && pts->co2 && pts->l1 && pts->l2 && pts->r1 && pts->r2;
    const float *l = two ? pts->l1 : pts->l, *r = two ? pts->r1 : pts->r;
    if (s == CLS_OK) {
        for (int i = 0; i < n; ++i) {
            for (int c = 0; c < 3; ++c)
                tmp[4 * i + c] = l[3 * i + c];
            tmp[4 * i + 3] = r[i];
        }
        s = cls__buf_create(ctx, &b->lr, (size_t)n * 16, tmp, "render: directions");
    }
    if (s == CLS_OK && two) {
        for (int i = 0; i < n; ++i) {
            for (int c = 0; c < 3; ++c)
                tmp[4 * i + c] = pts->co2[3 * i + c];
            tmp[4 * i + 3] = 0;
        }
        s = cls__buf_create(ctx, &b->co2, (size_t)n * 16, tmp, "render: later orders' light");
    }
    if (s == CLS_OK && two) {
        for (int i = 0; i < n; ++i) {
            for (int c = 0; c < 3; ++c)
                tmp[4 * i + c] = pts->l2[3 * i + c];
            tmp[4 * i + 3] = pts->r2[i];
        }
        s = cls__buf_create(ctx, &b->lr2, (size_t)n * 16, tmp, "render: later orders' directions");
    }
    free(tmp);
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b->tab, CLS__PHASE_BUF_BYTES(p->table), p->table, "phase table");
    const int field = pts->sdf && !p->coarse;
    if (s == CLS_OK)
        s = cls__resample(ctx, &b->pos, &b->ci, &b->cd, &b->lr, two ? &b->co2 : NULL,
                          two ? &b->lr2 : NULL, n, pts->spacing, lo, hi,
                          march && field ? CLS_FIELD_REACH : 1, &b->vol);
    rs->seconds_resample = cls__now() - t0;
    /* The cloud's own density field on the grid, with the sun's optical
     * depths through it (kernels/field.cl). */
    t0 = cls__now();
    float last_weight = 1.0f;
    int octaves = view_octaves(pts, p, &last_weight);
    if (s == CLS_OK)
        s = cls__field_build(ctx, field ? pts : NULL, p->mp.sigma_e, p->su.sun_dir, octaves,
                             last_weight, march, &b->vol);
    rs->seconds_field = cls__now() - t0;
    rs->field = b->vol.fp.on;
    rs->field_octaves = b->vol.fp.on ? b->vol.fp.octaves : 0;
    if (b->vol.fp.on)
        rs->field_bytes = (size_t)b->vol.nodes.ncells * CLS_BRICK_NODES * (march ? 8 : 4);
    if (s == CLS_OK) {
        const cls_grid *g = &b->vol.nodes;
        rs->grid_cells = (size_t)g->ncells * CLS_BRICK_NODES;
        rs->bricks_occupied = (size_t)g->ncells;
        rs->bricks_total = ceil(g->nx / (double)CLS_BRICK) * ceil(g->ny / (double)CLS_BRICK) *
                           ceil(g->nz / (double)CLS_BRICK);
    }
    return s;
}

/* The march into img, with its per-pixel sample counts in the stats. It runs
 * in bands of rows, each sized from the last to take about a quarter of a
 * second, with progress (rows done) between them. */
static cls_status march(cls_context *ctx, const render_plan *p, render_bufs *b, cls_image *img,
                        const cls_render_options *o, cls_render_stats *rs)
{
    const size_t npx = (size_t)p->su.width * p->su.height;
    const size_t fb_bytes = npx * CLS_CHANNELS * sizeof(float);
    const int height = p->su.height;
    double t0 = cls__now();
    cls_status s = cls__buf_create(ctx, &b->fb, fb_bytes, NULL, "framebuffer");
    if (s == CLS_OK)
        s = cls__buf_create(ctx, &b->steps, npx * 4, NULL, "march steps");
    if (o->progress)
        o->progress(o->progress_user, "rendering rows", 0, height);
    for (int y = 0, band = 8; s == CLS_OK && y < height;) {
        int rows = band < height - y ? band : height - y;
        double tb = cls__now();
        s = cls__enqueue_march_rows(ctx, &b->vol, &b->tab, &p->mp, &b->fb, &b->steps, y, rows);
        if (s == CLS_OK)
            s = cls__finish(ctx);
        y += rows;
        /* the next band: ~0.25 s, in whole tiles of 8 rows, at most twice this one
         * (rows of empty sky are quick, the cloud's are not) */
        double dt = cls__now() - tb;
        band = (int)fmin(fmax(dt > 0 ? band * 0.25 / dt / 8 : 2 * band, 1), band / 4) * 8;
        if (s == CLS_OK && o->progress)
            o->progress(o->progress_user, "rendering rows", y, height);
    }
    rs->seconds_march = cls__now() - t0;
    uint32_t *steps = NULL;
    if (s == CLS_OK && !(steps = malloc(npx * 4)))
        s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "render: out of host memory");
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &b->steps, steps, npx * 4);
    if (s == CLS_OK) {
        double total = 0;
        for (size_t i = 0; i < npx; ++i) {
            total += steps[i] & 0x7fffffffu;
            rs->rays_marched += steps[i] >> 31;
        }
        rs->steps_per_pixel = total / (double)npx;
    }
    free(steps);
    t0 = cls__now();
    if (s == CLS_OK)
        s = cls__buf_read(ctx, &b->fb, img->px, fb_bytes);
    rs->seconds_download = cls__now() - t0;
    return s;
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
    cls_render_options zero = {0};
    const cls_render_options *o = opt ? opt : &zero;
    render_plan p;
    memset(&p, 0, sizeof p);
    p.su.pts = pts;
    p.coarse = o->coarse_density != 0;
    cls_status s = check_request(ctx, pts, o, export_path != NULL, &p.su.width, &p.su.height);
    if (s == CLS_OK)
        s = view_light(pts, o, &p);
    if (s == CLS_OK)
        s = view_camera(pts, o, &p);
    cls_image *img = NULL;
    if (s == CLS_OK && !export_path)
        s = cls_image_create(p.su.width, p.su.height, &img);
    if (s == CLS_OK)
        s = view_phase(ctx, pts, o, &p);
    if (s != CLS_OK) {
        cls_image_destroy(img);
        return s;
    }

    cls_render_stats rs;
    memset(&rs, 0, sizeof rs);
    rs.width = p.su.width;
    rs.height = p.su.height;
    rs.sigma_e = p.su.sigma_e;
    ctx->bytes_peak = ctx->bytes_live;
    render_bufs b;
    memset(&b, 0, sizeof b);
    /* the wide tents only for the march: the export and the path tracer
     * read the field's density (or the points' own where there is none) */
    s = build_grid(ctx, pts, &p, !export_path && o->method != CLS_METHOD_PATHTRACE, &b, &rs);
    if (s == CLS_OK && export_path)
        s = cls__export_density_write(ctx, &b.vol, &p.su, export_path);
    else if (s == CLS_OK && o->method == CLS_METHOD_PATHTRACE)
        s = cls__pathtrace(ctx, &b.vol, &b.tab, p.table, &p.su, &p.mp, o, img->px, &rs);
    else if (s == CLS_OK)
        s = march(ctx, &p, &b, img, o, &rs);
    rs.device_bytes = ctx->bytes_peak;
    release_bufs(ctx, &b);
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
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "export_density: no file name given");
    }
    return render_impl(ctx, pts, opt, NULL, NULL, path);
}
