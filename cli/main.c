/* The clscatter command-line tool: main parses the command line (cli/options.c)
 * and runs one command. All printing happens here, never in the library. */
#include "clscatter.h"
#include "options.h"
#include "stats.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>

static int g_quiet;

CLI_PRINTF(1, 2) static void say(const char *fmt, ...)
{
    if (g_quiet)
        return;
    va_list ap;
    va_start(ap, fmt);
    fputs("clscatter: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static void progress(void *user, const char *stage, int done, int total)
{
    (void)user;
    if (!g_quiet)
        fprintf(stderr, "\rclscatter: %s %d/%d%s", stage, done, total, done == total ? "\n" : "");
}

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

/* A failed library call: its message, under the flag the user typed for the
 * field it names; `file` (may be NULL) first. Returns the exit status 1. */
static int fail_in(const cli_args *a, const char *file, cls_status s)
{
    char buf[4096];
    fprintf(stderr, "clscatter: error: %s%s%s\n", file ? file : "", file ? ": " : "",
            cli_error_text(a, cls_status_string(s), buf, sizeof buf));
    return 1;
}

static int fail_status(const cli_args *a, cls_status s) { return fail_in(a, NULL, s); }

/* ---------------------------------------------------------------- mie, devices */

static int cmd_mie(const cli_args *a)
{
    const char *ext = strrchr(a->out, '.');
    if (!(ext && !strcasecmp(ext, ".csv")))
        return cli_usage_error("-o %s: a phase table is written as .csv", a->out);
    say("computing the Lorenz-Mie phase function (%s)",
        a->mie.radius_um > 0 ? "one radius" : "gamma distribution");
    cls_mie_result r;
    cls_status s = cls_mie_table_write(&a->mie, a->out, &r);
    if (s != CLS_OK)
        return fail_status(a, s);
    for (int c = 0; c < 3; ++c)
        say("%c %.0f nm: m = %.4f + %.3gi, g = %.5f, Q_ext = %.4f, albedo = %.8f", "RGB"[c],
            r.wavelength_nm[c], r.m_re[c], r.m_im[c], r.g[c], r.q_ext[c], r.albedo[c]);
    say("wrote %s: %zu angles in %.2f s", a->out, r.angles, r.seconds);
    return 0;
}

static int cmd_devices(const cli_args *a)
{
    char buf[8];
    for (int i = 0; i < 64; ++i) {
        snprintf(buf, sizeof buf, "%d", i);
        cls_context_options o = {a->platform, buf, NULL};
        cls_context *ctx;
        cls_status s = cls_context_create(&o, &ctx);
        if (s == CLS_ERROR_NO_DEVICE && i > 0)
            break;
        if (s != CLS_OK && s != CLS_ERROR_BUILD_PROGRAM) {
            cls_context_destroy(ctx);
            return fail_status(a, s);
        }
        printf("[%d] %s (%s)%s\n", i, cls_context_device_name(ctx), cls_context_platform_name(ctx),
               s == CLS_OK ? "" : " - kernels do not build");
        cls_context_destroy(ctx);
    }
    return 0;
}

/* ---------------------------------------------------------------- render, solve */

/* What a render or a solve makes on its way. */
typedef struct run {
    cls_context *ctx;
    cls_scene *scene;
    cls_points *pts;
    cls_image *img;
    cls_solve_stats ss;
    cls_render_stats rs;
    int have_solve;
    double t_points, t_write;
} run;

static void run_free(run *r)
{
    cls_image_destroy(r->img);
    cls_points_destroy(r->pts);
    cls_scene_destroy(r->scene);
    cls_context_destroy(r->ctx);
}

/* Warnings are printed also with --quiet: a warning is not progress. */
static void print_warnings(const cls_scene *scene)
{
    const char *w = cls_scene_warnings(scene);
    while (*w) {
        const char *e = strchr(w, '\n');
        int len = e ? (int)(e - w) : (int)strlen(w);
        fprintf(stderr, "clscatter: warning: %.*s\n", len, w);
        w += len + (e != NULL);
    }
}

static cls_status load_scene(const cli_args *a, run *r)
{
    cls_status s = cls_scene_create(&r->scene);
    if (s != CLS_OK)
        return s;
    if (!a->scene)
        return cls_scene_add_default_cloud(r->scene);
    say("loading %s", a->scene);
    cls_gltf_options g = {a->select};
    s = cls_scene_load_gltf(r->scene, a->scene, &g);
    if (s == CLS_OK)
        print_warnings(r->scene);
    return s;
}

/* The scene's sun, camera and size fill in what the command line left open. */
static void apply_scene(cli_args *a, const cls_scene *scene)
{
    cls_sun sun;
    if (!cli_given(a, "--sun-dir") && cls_scene_sun(scene, &sun))
        memcpy(a->sopt.sun_dir, sun.direction, sizeof sun.direction);
    if (!a->have_sun_color && cls_scene_sun(scene, &sun)) {
        a->ropt.sun = sun;
        a->have_sun_color = 1;
        a->sun_intensity *= sun.intensity;
    }
    if (!a->ropt.camera_set && cls_scene_camera(scene, &a->ropt.camera))
        a->ropt.camera_set = 1;
    if (a->noise_scale_rel != 0) {
        double lo[3], hi[3], size = 0;
        cls_scene_bounds(scene, lo, hi);
        for (int c = 0; c < 3; ++c)
            size = fmax(size, hi[c] - lo[c]);
        a->popt.noise_scale = a->noise_scale_rel * size;
    }
}

/* Stage 1: the points, read from --points or made from the scene (first, so
 * that a broken file is refused before OpenCL starts). 0 or the exit status. */
static int make_points(cli_args *a, run *r)
{
    cls_status s;
    if (a->points) {
        say("reading points %s", a->points);
        s = cls_points_read_ply(a->points, &r->pts);
        return s == CLS_OK ? 0 : fail_status(a, s);
    }
    s = load_scene(a, r);
    if (s != CLS_OK)
        return fail_status(a, s);
    apply_scene(a, r->scene);
    say("%zu triangles; filling with points", cls_scene_triangle_count(r->scene));
    double t0 = now();
    s = cls_points_create(r->scene, &a->popt, &r->pts);
    r->t_points = now() - t0;
    if (s != CLS_OK) /* name the file the geometry came from */
        return fail_in(a, a->scene, s);
    return 0;
}

static int open_context(const cli_args *a, run *r)
{
    cls_context_options copt = {a->platform, a->device, a->build_options};
    cls_status s = cls_context_create(&copt, &r->ctx);
    if (s == CLS_ERROR_BUILD_PROGRAM)
        fprintf(stderr, "clscatter: kernel build log:\n%s\n", cls_context_build_log(r->ctx));
    if (s != CLS_OK)
        return fail_status(a, s);
    say("device: %s (%s)", cls_context_device_name(r->ctx), cls_context_platform_name(r->ctx));
    return 0;
}

/* Stage 2: the scattering passes. */
static int solve_points(cli_args *a, run *r)
{
    cls_points_stats ps;
    if (cls_points_get_stats(r->pts, &ps) == CLS_OK)
        say("%zu points, spacing %g (%s)", cls_points_count(r->pts), ps.spacing, ps.rule);
    a->sopt.progress = progress;
    cls_status s = cls_solve(r->ctx, r->pts, &a->sopt, &r->ss);
    if (s != CLS_OK)
        return fail_status(a, s);
    r->have_solve = 1;
    say("solved: %d passes (%s), %.0f interactions a pass, %.3f s a pass, cutoff %g",
        r->ss.passes_run, r->ss.stop_reason, r->ss.interactions_per_pass, r->ss.seconds_per_pass,
        r->ss.cutoff_radius);
    return 0;
}

/* What render and solve share: the points, the device and, unless the
 * points were saved or the path tracer needs none, the solve. */
static int prepare(cli_args *a, run *r, int solve)
{
    int rc = make_points(a, r);
    if (!rc)
        rc = open_context(a, r);
    if (!rc && solve)
        rc = solve_points(a, r);
    return rc;
}

static int write_stats(const cli_args *a, const run *r, int render)
{
    if (!a->stats)
        return 0;
    return cli_write_stats(a->stats, r->have_solve ? &r->ss : NULL, render ? &r->rs : NULL,
                           cls_context_device_name(r->ctx), r->t_points, r->t_write, r->pts,
                           r->scene);
}

/* The render's sun: the given or the scene's colour, times --sun-intensity. */
static void set_render_sun(cli_args *a)
{
    if (a->have_sun_color) {
        a->ropt.sun_set = 1;
        a->ropt.sun.intensity = a->sun_intensity;
    } else if (a->sun_intensity != 1.0) {
        a->ropt.sun_set = 1;
        a->ropt.sun.color[0] = a->ropt.sun.color[1] = a->ropt.sun.color[2] = 1.0;
        a->ropt.sun.intensity = a->sun_intensity;
    }
}

/* Stage 3: the density export, the image and its file. */
static int render_image(cli_args *a, run *r)
{
    set_render_sun(a);
    if (a->ropt.phase.kind == CLS_PHASE_DEFAULT)
        a->ropt.phase = a->sopt.phase;
    cls_status s;
    if (a->export_density) {
        s = cls_export_density(r->ctx, r->pts, &a->ropt, a->export_density);
        if (s != CLS_OK)
            return fail_status(a, s);
        say("wrote %s and %s.json", a->export_density, a->export_density);
    }
    int w = a->ropt.width ? a->ropt.width : CLS_DEFAULT_WIDTH;
    int h = a->ropt.height ? a->ropt.height : CLS_DEFAULT_HEIGHT;
    if (a->ropt.method == CLS_METHOD_PATHTRACE)
        say("path tracing %zu points, %dx%d, %d spp", cls_points_count(r->pts), w, h,
            a->ropt.spp ? a->ropt.spp : 64);
    else
        say("rendering %dx%d", w, h);
    s = cls_render(r->ctx, r->pts, &a->ropt, &r->img, &r->rs);
    if (s != CLS_OK)
        return fail_status(a, s);
    double t0 = now();
    s = cls_image_write(r->img, a->out, &a->wopt);
    r->t_write = now() - t0;
    return s == CLS_OK ? 0 : fail_status(a, s);
}

static int cmd_render(cli_args *a)
{
    const char *ext = strrchr(a->out, '.');
    if (!(ext && (!strcasecmp(ext, ".exr") || !strcasecmp(ext, ".png"))))
        return cli_usage_error("-o %s: the image must end in .exr or .png", a->out);
    /* The path tracer needs only the points' positions and densities; the
     * medium (sigma_e, sun direction, phase) comes from the solve options. */
    int pathtrace = a->ropt.method == CLS_METHOD_PATHTRACE;
    if (pathtrace)
        a->ropt.medium = &a->sopt;
    /* What the render and the image writer will refuse, refused before the solve. */
    set_render_sun(a);
    cls_status s = cls_render_check_options(&a->ropt);
    if (s == CLS_OK)
        s = cls_image_write_check(a->out, &a->wopt);
    if (s != CLS_OK)
        return fail_status(a, s);
    run r;
    memset(&r, 0, sizeof r);
    int rc = prepare(a, &r, !a->points && !pathtrace);
    if (!rc)
        rc = render_image(a, &r);
    if (!rc) {
        say("wrote %s", a->out);
        rc = write_stats(a, &r, 1);
    }
    run_free(&r);
    return rc;
}

static int cmd_solve(cli_args *a)
{
    const char *ext = strrchr(a->out, '.');
    if (!(ext && !strcasecmp(ext, ".ply")))
        return cli_usage_error("-o %s: solved points are written as .ply", a->out);
    run r;
    memset(&r, 0, sizeof r);
    int rc = prepare(a, &r, 1);
    if (!rc) {
        double t0 = now();
        cls_status s = cls_points_write_ply(r.pts, a->out);
        r.t_write = now() - t0;
        if (s != CLS_OK)
            rc = fail_status(a, s);
    }
    if (!rc) {
        say("wrote %s", a->out);
        rc = write_stats(a, &r, 0);
    }
    run_free(&r);
    return rc;
}

int main(int argc, char **argv)
{
    cli_args a;
    int rc = cli_parse(argc, argv, &a);
    if (rc)
        return rc;
    g_quiet = a.quiet;
    switch (a.cmd) {
    case CLI_RENDER: return cmd_render(&a);
    case CLI_SOLVE: return cmd_solve(&a);
    case CLI_MIE: return cmd_mie(&a);
    default: return cmd_devices(&a);
    }
}
