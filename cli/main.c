/* The clscatter command-line tool: main parses the command line (cli/options.c)
 * and runs one command. All printing happens here, never in the library. */
#include "clscatter.h"
#include "options.h"
#include "outputs.h"
#include "stats.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>
#include <unistd.h>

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

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

/* "1h02m", "3m05s", "12.3s" */
static const char *duration(double s, char *buf, size_t cap)
{
    if (s >= 3600)
        snprintf(buf, cap, "%dh%02dm", (int)(s / 3600), (int)(s / 60) % 60);
    else if (s >= 60)
        snprintf(buf, cap, "%dm%02ds", (int)(s / 60), (int)s % 60);
    else
        snprintf(buf, cap, "%.1fs", s);
    return buf;
}

/* Progress of a long stage with its elapsed time and an estimate of the time
 * left: one updating line on a terminal, plain lines at most every 5 s (and
 * the last) when stderr is a file or a pipe. */
static void progress(void *user, const char *stage, int done, int total)
{
    (void)user;
    static const char *g_stage;
    static double t_start, t_printed;
    if (g_quiet)
        return;
    double t = now();
    if (stage != g_stage || done == 0) {
        g_stage = stage;
        t_start = t;
        t_printed = 0;
    }
    int tty = isatty(STDERR_FILENO), last = done >= total;
    if (done == 0 || (!tty && !last && t - t_printed < 5.0 && t_printed > 0))
        return;
    t_printed = t;
    char el[32], eta[32] = "";
    double spent = t - t_start;
    if (done > 0 && !last)
        duration(spent / done * (total - done), eta, sizeof eta);
    fprintf(stderr, "%sclscatter: %s %d/%d, %s%s%s%s", tty ? "\r" : "", stage, done, total,
            duration(spent, el, sizeof el), eta[0] ? ", about " : "", eta, eta[0] ? " left" : "");
    fputs(tty && !last ? "\033[K" : "\n", stderr);
}

/* A failed library call: its message, under the flag the user typed for the
 * field it names; `file` (may be NULL) first. Returns the exit status 1. */
/* The outputs of the command being run, so that messages name them as typed. */
static const cli_outputs *g_outputs;

static int fail_in(const cli_args *a, const char *file, cls_status s)
{
    char buf[4096];
    cli_error_text(a, cls_status_string(s), buf, sizeof buf);
    if (g_outputs)
        cli_outputs_unstage(g_outputs, buf, sizeof buf);
    fprintf(stderr, "clscatter: error: %s%s%s\n", file ? file : "", file ? ": " : "", buf);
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
    cli_outputs out = {0};
    cli_inputs in = {0};
    cli_outputs_add(&out, "-o", a->out, 0);
    g_outputs = &out;
    int rc = cli_outputs_prepare(&out, &in);
    if (rc)
        return rc;
    cls_mie_result r;
    cls_status s = cls_mie_table_write(&a->mie, cli_output_stage(&out, 0), &r);
    if (s != CLS_OK) {
        cli_outputs_abort(&out);
        return fail_status(a, s);
    }
    if (cli_outputs_commit(&out))
        return 1;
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
    cli_outputs out;          /* -o first, then the others (cli/outputs.h) */
    int out_stats, out_density; /* their indices in out, -1 when not asked for */
} run;

static void run_free(run *r)
{
    cli_outputs_abort(&r->out); /* nothing once committed */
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

static int scene_is_vdb(const char *path)
{
    const char *ext = path ? strrchr(path, '.') : NULL;
    return ext && !strcasecmp(ext, ".vdb");
}

static cls_status load_scene(const cli_args *a, run *r)
{
    cls_status s = cls_scene_create(&r->scene);
    if (s != CLS_OK)
        return s;
    if (!a->scene)
        return cls_scene_add_default_cloud(r->scene);
    say("loading %s", a->scene);
    /* The extension picks the reader; a .vdb that is not OpenVDB is refused by it. */
    if (scene_is_vdb(a->scene)) {
        cls_vdb_options v = {.grid = a->grid};
        s = cls_scene_load_vdb(r->scene, a->scene, &v);
    } else {
        cls_gltf_options g = {.select = a->select, .max_memory = a->max_memory};
        s = cls_scene_load_gltf(r->scene, a->scene, &g);
    }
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
    if (a->select && scene_is_vdb(a->scene))
        return cli_usage_error("--select names meshes of a glTF scene; %s is a volume (--grid "
                               "NAME picks its grid)", a->scene);
    if (a->grid && !scene_is_vdb(a->scene))
        return cli_usage_error("--grid names a grid of a .vdb scene; %s is not one",
                               a->scene ? a->scene : "the built-in cloud");
    /* a volume fades as its values do: the meshes' default soft edge is off */
    if (scene_is_vdb(a->scene) && !cli_given(a, "--edge"))
        a->popt.edge = a->popt.edge_rel = 0;
    s = load_scene(a, r);
    if (s != CLS_OK)
        return fail_status(a, s);
    apply_scene(a, r->scene);
    if (scene_is_vdb(a->scene))
        say("volume grid '%s'; filling with points", a->grid ? a->grid : "density");
    else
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

/* The outputs of render or solve, checked against the inputs before any work. */
static int plan_outputs(const cli_args *a, run *r)
{
    cli_inputs in = {0};
    cli_inputs_add(&in, "", a->scene);
    cli_inputs_add(&in, "--points", a->points);
    const cls_phase *ph[] = {&a->sopt.phase, &a->ropt.phase};
    for (int k = 0; k < 2; ++k)
        if (ph[k]->kind == CLS_PHASE_TABLE)
            cli_inputs_add(&in, "--phase table:", ph[k]->path);
    cli_outputs_add(&r->out, "-o", a->out, 0);
    r->out_stats = a->stats ? r->out.n : -1;
    cli_outputs_add(&r->out, "--stats", a->stats, 0);
    r->out_density = a->export_density ? r->out.n : -1;
    /* raw floats come with FILE.json; a .vdb carries its description inside */
    cli_outputs_add(&r->out, "--export-density", a->export_density,
                    !scene_is_vdb(a->export_density));
    g_outputs = &r->out;
    return cli_outputs_prepare(&r->out, &in);
}

/* What render and solve share: the points, the device and, unless the
 * points were saved or the path tracer needs none, the solve. */
static int prepare(cli_args *a, run *r, int solve, int render)
{
    int rc = make_points(a, r);
    /* what the render will refuse of these points, refused before the solve */
    if (!rc && render && cls_render_check_options(r->pts, &a->ropt) != CLS_OK)
        rc = fail_status(a, CLS_ERROR_INVALID_ARGUMENT);
    if (!rc)
        rc = open_context(a, r);
    if (!rc && solve)
        rc = solve_points(a, r);
    return rc;
}

static int write_stats(const cli_args *a, const run *r, int render)
{
    if (r->out_stats < 0)
        return 0;
    return cli_write_stats(cli_output_stage(&r->out, r->out_stats), r->have_solve ? &r->ss : NULL, render ? &r->rs : NULL,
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
    if (r->out_density >= 0) {
        s = cls_export_density(r->ctx, r->pts, &a->ropt, cli_output_stage(&r->out, r->out_density));
        if (s != CLS_OK)
            return fail_status(a, s);
    }
    int w = a->ropt.width ? a->ropt.width : CLS_DEFAULT_WIDTH;
    int h = a->ropt.height ? a->ropt.height : CLS_DEFAULT_HEIGHT;
    if (a->ropt.method == CLS_METHOD_PATHTRACE)
        say("path tracing %zu points, %dx%d, %d spp", cls_points_count(r->pts), w, h,
            a->ropt.spp ? a->ropt.spp : 64);
    else
        say("rendering %dx%d", w, h);
    a->ropt.progress = progress;
    s = cls_render(r->ctx, r->pts, &a->ropt, &r->img, &r->rs);
    if (s != CLS_OK)
        return fail_status(a, s);
    double t0 = now();
    s = cls_image_write(r->img, cli_output_stage(&r->out, 0), &a->wopt);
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
    cls_status s = cls_render_check_options(NULL, &a->ropt);
    if (s == CLS_OK)
        s = cls_image_write_check(a->out, &a->wopt);
    if (s != CLS_OK)
        return fail_status(a, s);
    run r;
    memset(&r, 0, sizeof r);
    int rc = plan_outputs(a, &r);
    if (!rc)
        rc = prepare(a, &r, !a->points && !pathtrace, 1);
    if (!rc)
        rc = render_image(a, &r);
    if (!rc)
        rc = write_stats(a, &r, 1);
    if (!rc)
        rc = cli_outputs_commit(&r.out);
    if (!rc) {
        say("wrote %s", a->out);
        if (a->export_density && scene_is_vdb(a->export_density))
            say("wrote %s", a->export_density);
        else if (a->export_density)
            say("wrote %s and %s.json", a->export_density, a->export_density);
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
    int rc = plan_outputs(a, &r);
    if (!rc)
        rc = prepare(a, &r, 1, 0);
    if (!rc) {
        double t0 = now();
        cls_status s = cls_points_write_ply(r.pts, cli_output_stage(&r.out, 0));
        r.t_write = now() - t0;
        if (s != CLS_OK)
            rc = fail_status(a, s);
    }
    if (!rc)
        rc = write_stats(a, &r, 0);
    if (!rc)
        rc = cli_outputs_commit(&r.out);
    if (!rc)
        say("wrote %s", a->out);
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
