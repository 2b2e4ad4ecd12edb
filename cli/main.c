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
/* A progress line on a terminal that has not ended yet (see progress). */
static int g_line_open;

/* Ends an updating progress line, so that what is printed next (a warning,
 * an error, the next stage) starts a line of its own and is never overwritten. */
static void end_progress_line(void)
{
    if (g_line_open)
        fputc('\n', stderr);
    g_line_open = 0;
}

CLI_PRINTF(1, 2) static void say(const char *fmt, ...)
{
    end_progress_line();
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
 * left. On a terminal, one line that updates in place (carriage return, cleared
 * to its end) at most every 0.2 s and ends with the stage, or with whatever is
 * printed next (end_progress_line). On a file or a pipe, plain lines: one once
 * a second has passed since the stage began or since the last line, and the
 * last, so that a quick stage prints one line and a long one about one a
 * second. --quiet prints none. */
static void progress(void *user, const char *stage, int done, int total)
{
    (void)user;
    static const char *g_stage;
    static double t_start, t_printed;
    if (g_quiet)
        return;
    double t = now();
    if (stage != g_stage || done == 0) {
        end_progress_line(); /* a stage that stopped early (the passes) */
        g_stage = stage;
        t_start = t_printed = t;
    }
    int tty = isatty(STDERR_FILENO), last = done >= total;
    if (done == 0 || (!last && t - t_printed < (tty ? 0.2 : 1.0)))
        return;
    t_printed = t;
    char el[32], eta[32] = "";
    double spent = t - t_start;
    if (done > 0 && !last)
        duration(spent / done * (total - done), eta, sizeof eta);
    fprintf(stderr, "%sclscatter: %s %d/%d, %s%s%s%s", tty ? "\r" : "", stage, done, total,
            duration(spent, el, sizeof el), eta[0] ? ", about " : "", eta, eta[0] ? " left" : "");
    if (tty && !last) {
        fputs("\033[K", stderr);
        g_line_open = 1;
    } else {
        fputs(tty ? "\033[K\n" : "\n", stderr);
        g_line_open = 0;
    }
    fflush(stderr);
}

/* A failed library call: its message, under the flag the user typed for the
 * field it names; `file` (may be NULL) first. Returns the exit status 1. */
/* The outputs of the command being run, so that messages name them as typed. */
static const cli_outputs *g_outputs;

static int fail_in(const cli_args *a, const char *file, cls_status s)
{
    end_progress_line();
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
        cls_context_options o = {a->platform, buf, NULL, NULL};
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
    cls_scene *view;          /* --view's file: its camera and sun */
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
    cls_scene_destroy(r->view);
    cls_context_destroy(r->ctx);
}

/* Warnings are printed also with --quiet: a warning is not progress. */
static void print_warning_lines(const char *w)
{
    end_progress_line();
    while (*w) {
        const char *e = strchr(w, '\n');
        int len = e ? (int)(e - w) : (int)strlen(w);
        char line[4096], flags[4096];
        snprintf(line, sizeof line, "%.*s", len, w);
        /* the library names its fields in backquotes: the flags here */
        fprintf(stderr, "clscatter: warning: %s\n", cli_fields_text(line, flags, sizeof flags));
        w += len + (e != NULL);
    }
}

static void print_warnings(const cls_scene *scene)
{
    print_warning_lines(cls_scene_warnings(scene));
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

/* The scene's sun, camera and size fill in what the command line (and
 * --view, applied first) left open. */
static void apply_scene(cli_args *a, const cls_scene *scene, int cloud)
{
    cls_sun sun;
    if (!cli_given(a, "--sun-dir") && !a->sun_dir_set && cls_scene_sun(scene, &sun)) {
        memcpy(a->sopt.sun_dir, sun.direction, sizeof sun.direction);
        a->sun_dir_set = 1;
    }
    if (!a->have_sun_color && cls_scene_sun(scene, &sun)) {
        a->ropt.sun = sun;
        a->have_sun_color = 1;
        a->sun_intensity *= sun.intensity;
    }
    if (!a->ropt.camera_set && cls_scene_camera(scene, &a->ropt.camera))
        a->ropt.camera_set = 1;
    if (a->noise_scale_rel != 0 && cloud) { /* the cloud's size, not the view's */
        double lo[3], hi[3], size = 0;
        cls_scene_bounds(scene, lo, hi);
        for (int c = 0; c < 3; ++c)
            size = fmax(size, hi[c] - lo[c]);
        a->popt.noise_scale = a->noise_scale_rel * size;
    }
}

/* --view FILE: its camera and sun, before the cloud's scene fills in the rest.
 * Saved points keep the sun direction they were solved for: a view whose sun
 * travels elsewhere is told. 0 or the exit status. */
static int apply_view(cli_args *a, run *r)
{
    if (!a->view)
        return 0;
    if (!r->view) { /* a shot loads it first, for its camera animation */
        say("view from %s", a->view);
        cls_gltf_options g = {.max_memory = a->max_memory, .view_only = 1};
        cls_status s = cls_scene_create(&r->view);
        if (s == CLS_OK)
            s = cls_scene_load_gltf(r->view, a->view, &g);
        if (s != CLS_OK)
            return fail_status(a, s);
        print_warnings(r->view);
        apply_scene(a, r->view, 0);
    }
    cls_sun sun;
    double solved[3];
    cls_points_view pv;
    if (r->pts)
        cls_points_get_view(r->pts, &pv);
    if (r->pts && pv.solved && cls_scene_sun(r->view, &sun) &&
        cls_render_view(r->pts, NULL, NULL, solved) == CLS_OK) {
        double dot = 0, n1 = 0, n2 = 0;
        for (int c = 0; c < 3; ++c) {
            dot += sun.direction[c] * solved[c];
            n1 += sun.direction[c] * sun.direction[c];
            n2 += solved[c] * solved[c];
        }
        double deg = acos(fmax(-1.0, fmin(1.0, dot / sqrt(n1 * n2)))) * 180 / M_PI;
        end_progress_line();
        if (deg > 0.5)
            fprintf(stderr,
                    "clscatter: warning: %s: its sun travels %.1f degrees away from the one %s was "
                    "solved for; the image shows the solved light (solve again for this sun)\n",
                    a->view, deg, a->points);
    }
    return 0;
}

/* Stage 1: the points, read from --points or made from the scene (first, so
 * that a broken file is refused before OpenCL starts). 0 or the exit status. */
static int make_points(cli_args *a, run *r)
{
    cls_status s;
    if (a->points) {
        say("reading points %s", a->points);
        s = cls_points_read_ply(a->points, &r->pts);
        if (s != CLS_OK)
            return fail_status(a, s);
        return apply_view(a, r);
    }
    int rc = apply_view(a, r);
    if (rc)
        return rc;
    if (a->select && scene_is_vdb(a->scene))
        return cli_usage_error("--select names meshes of a glTF scene; %s is a volume (--grid "
                               "NAME picks its grid)", a->scene);
    if (a->grid && !scene_is_vdb(a->scene))
        return cli_usage_error("--grid names a grid of a .vdb scene; %s is not one",
                               a->scene ? a->scene : "the built-in cloud");
    /* a volume fades as its values do: the meshes' default soft edge is off */
    if (scene_is_vdb(a->scene) && !cli_given(a, "--edge"))
        a->popt.edge = a->popt.edge_rel = 0;
    s = r->scene ? CLS_OK : load_scene(a, r); /* a shot may have loaded it */
    if (s != CLS_OK)
        return fail_status(a, s);
    apply_scene(a, r->scene, 1);
    if (scene_is_vdb(a->scene))
        say("volume grid '%s'; filling with points", a->grid ? a->grid : "density");
    else
        say("%zu triangles; filling with points", cls_scene_triangle_count(r->scene));
    double t0 = now();
    a->popt.progress = progress;
    s = cls_points_create(r->scene, &a->popt, &r->pts);
    r->t_points = now() - t0;
    if (s != CLS_OK) /* name the file the geometry came from */
        return fail_in(a, a->scene, s);
    print_warning_lines(cls_points_warnings(r->pts)); /* with --quiet too */
    return 0;
}

/* ---------------------------------------------------------------- what a run uses */

/* "(0.8, -0.35, 0.35)" */
static const char *vec3(const double v[3], char *buf, size_t cap)
{
    snprintf(buf, cap, "(%.4g, %.4g, %.4g)", v[0], v[1], v[2]);
    return buf;
}

/* "camera: ..." - which camera, with its eye, target and fov. */
static void say_camera(const cli_args *a, const run *r)
{
    cls_camera cam;
    if (cls_render_view(r->pts, &a->ropt, &cam, NULL) != CLS_OK)
        return;
    char from[512], e[64], t[64];
    if (cli_given(a, "--camera"))
        snprintf(from, sizeof from, "--camera");
    else if (r->view && cls_scene_camera(r->view, NULL))
        snprintf(from, sizeof from, "--view's camera \"%s\" from %s", cls_scene_camera_name(r->view),
                 a->view);
    else if (r->scene && cls_scene_camera(r->scene, NULL))
        snprintf(from, sizeof from, "the scene's camera \"%s\" from %s",
                 cls_scene_camera_name(r->scene), a->scene);
    else
        snprintf(from, sizeof from, "the default view (from the front, slightly above, framing "
                                    "the cloud)");
    say("camera: %s: eye %s, target %s, fov %.4g deg", from, vec3(cam.eye, e, sizeof e),
        vec3(cam.target, t, sizeof t), cam.yfov_deg);
}

/* "light: ..." - where the sun's direction and (for a render) its colour come
 * from. The scene's light keeps its name and its glTF colour and intensity. */
static void say_light(const cli_args *a, const run *r, int render)
{
    /* the render's view of the medium: the solve's options for points not yet solved */
    cls_render_options q = a->ropt;
    if (!q.medium)
        q.medium = &a->sopt;
    double dir[3];
    if (cls_render_view(r->pts, &q, NULL, dir) != CLS_OK)
        return;
    cls_sun sun;
    /* --view's light first, as apply_view applied it */
    const cls_scene *ls = r->view && cls_scene_sun(r->view, NULL) ? r->view : r->scene;
    const char *ls_file = ls == r->view ? a->view : a->scene;
    int scene_sun = ls && cls_scene_sun(ls, &sun);
    int scene_dir = scene_sun && !cli_given(a, "--sun-dir");
    int scene_color = scene_sun && !cli_given(a, "--sun-color");
    char d[64], c[64], what[640], color[320] = "";
    cls_points_view pv;
    if (a->points)
        cls_points_get_view(r->pts, &pv);
    if (a->points && pv.solved)
        snprintf(what, sizeof what, "the sun %s was solved with, travelling", a->points);
    else if (a->points) /* --sun-dir goes with a scene: unsolved points get the default */
        snprintf(what, sizeof what, "the default sun (%s holds no solve), travelling", a->points);
    else if (scene_dir)
        snprintf(what, sizeof what, "%s directional light \"%s\" from %s, travelling",
                 ls == r->view ? "--view's" : "the scene's", cls_scene_sun_name(ls), ls_file);
    else
        snprintf(what, sizeof what, "%s, travelling",
                 cli_given(a, "--sun-dir") ? "--sun-dir" : "the default sun");
    if (render) {
        int si = cli_given(a, "--sun-intensity");
        if (scene_color) {
            /* the loader's colour and intensity: renderer units, 1 = CLS_SUN_UNIT_LUX */
            char extra[64] = "";
            if (si)
                snprintf(extra, sizeof extra, " x --sun-intensity %g",
                         a->sun_intensity / sun.intensity);
            snprintf(color, sizeof color,
                     ", colour %s x intensity %.4g%s (the light's glTF color, and its %.6g lux "
                     "in units of the renderer's sun, %g lux)",
                     vec3(sun.color, c, sizeof c), sun.intensity, extra,
                     sun.intensity * CLS_SUN_UNIT_LUX, CLS_SUN_UNIT_LUX);
        } else {
            static const double white[3] = {1, 1, 1};
            const double *rgb = a->have_sun_color ? a->ropt.sun.color : white;
            snprintf(color, sizeof color, ", colour %s x intensity %g (%s%s)",
                     vec3(rgb, c, sizeof c), a->sun_intensity,
                     a->have_sun_color ? "--sun-color" : "white, the default",
                     si ? ", --sun-intensity" : "");
        }
    }
    say("light: %s %s%s", what, vec3(dir, d, sizeof d), color);
}

/* "meshes: NAME (T triangles, P points), ..." and the ones left out, and why. */
static void say_meshes(const cli_args *a, const run *r)
{
    cls_points_stats ps;
    if (a->points) {
        say("points: %s, %zu saved points (not solved again)", a->points,
            cls_points_count(r->pts));
        return;
    }
    if (cls_points_get_stats(r->pts, &ps) != CLS_OK)
        return;
    char line[2048];
    size_t len = 0;
    line[0] = '\0';
    for (size_t i = 0; i < ps.meshes; ++i) {
        cls_points_mesh_stats m;
        if (cls_points_get_mesh_stats(r->pts, i, &m) != CLS_OK || len >= sizeof line - 1)
            continue;
        len += (size_t)snprintf(line + len, sizeof line - len, "%s%s (%zu triangles, %zu points)",
                                i ? ", " : "", m.name, m.triangles, m.points);
    }
    if (len >= sizeof line - 1)
        snprintf(line + sizeof line - 5, 5, "...");
    say("meshes: %s%s", a->scene ? "" : "the built-in cumulus: ", line);
    const char *lo = cls_scene_left_out(r->scene);
    if (!*lo)
        return;
    len = 0;
    line[0] = '\0';
    while (*lo && len < sizeof line - 1) { /* "NAME\tWHY" lines */
        size_t ll = strcspn(lo, "\n");
        const char *tab = memchr(lo, '\t', ll);
        int nl = (int)(tab ? (size_t)(tab - lo) : ll);
        int wl = tab ? (int)(ll - (size_t)nl - 1) : 0;
        len += (size_t)snprintf(line + len, sizeof line - len, "%s%.*s: %.*s", len ? "; " : "",
                                nl, lo, wl, tab ? tab + 1 : "");
        lo += ll + (lo[ll] == '\n');
    }
    if (len >= sizeof line - 1)
        snprintf(line + sizeof line - 5, 5, "...");
    say("left out: %s", line);
}

static int open_context(const cli_args *a, run *r)
{
    cls_context_options copt = {a->platform, a->device, a->build_options,
                                a->no_cache ? "" : NULL};
    cls_status s = cls_context_create(&copt, &r->ctx);
    end_progress_line();
    if (s == CLS_ERROR_BUILD_PROGRAM)
        fprintf(stderr, "clscatter: kernel build log:\n%s\n", cls_context_build_log(r->ctx));
    if (s != CLS_OK)
        return fail_status(a, s);
    say("device: %s (%s)", cls_context_device_name(r->ctx), cls_context_platform_name(r->ctx));
    return 0;
}

/* The solve's cost: a line before the first pass (pairs a pass from the
 * binning, passes expected), and one after pass 1 with the time at its rate. */
static void solve_estimate(void *user, const cls_solve_stats *st)
{
    (void)user;
    int pass1 = st->seconds_first_pass > 0;
    static int told;
    if (!pass1)
        told = 0;
    if (told > pass1)
        return;
    told = pass1 + 1;
    char t[32];
    if (!pass1)
        say("solve: %.3g pairs a pass x about %d passes", st->estimated_pairs_per_pass,
            st->estimated_passes);
    else if (st->estimated_passes > 1)
        say("solve: about %s for about %d passes at the rate of pass 1 (%.3g pairs/s)",
            duration(st->estimated_seconds, t, sizeof t), st->estimated_passes,
            st->estimated_pairs_first_passes / st->seconds_first_pass);
}

/* Stage 2: the scattering passes. */
static int solve_points(cli_args *a, run *r)
{
    cls_points_stats ps;
    if (cls_points_get_stats(r->pts, &ps) == CLS_OK && ps.planned_pairs > 0)
        say("%zu points, spacing %g (%s); about %.3g pairs a pass", cls_points_count(r->pts),
            ps.spacing, ps.rule, ps.planned_pairs);
    else if (cls_points_get_stats(r->pts, &ps) == CLS_OK)
        say("%zu points, spacing %g (%s)", cls_points_count(r->pts), ps.spacing, ps.rule);
    a->sopt.progress = progress;
    a->sopt.estimate = solve_estimate;
    cls_status s = cls_solve(r->ctx, r->pts, &a->sopt, &r->ss);
    if (s != CLS_OK)
        return fail_status(a, s);
    r->have_solve = 1;
    say("solved: %d passes (%s), %.0f interactions a pass, %.3f s a pass, cutoff %g",
        r->ss.passes_run, r->ss.stop_reason, r->ss.interactions_per_pass, r->ss.seconds_per_pass,
        r->ss.cutoff_radius);
    return 0;
}

/* The files render and solve read, which no output may overwrite. */
static void add_inputs(const cli_args *a, cli_inputs *in)
{
    cli_inputs_add(in, "", a->scene);
    cli_inputs_add(in, "--points", a->points);
    cli_inputs_add(in, "--view", a->view);
    const cls_phase *ph[] = {&a->sopt.phase, &a->ropt.phase};
    for (int k = 0; k < 2; ++k)
        if (ph[k]->kind == CLS_PHASE_TABLE)
            cli_inputs_add(in, "--phase table:", ph[k]->path);
}

/* The outputs of render or solve, checked against the inputs before any work. */
static int plan_outputs(const cli_args *a, run *r)
{
    cli_inputs in = {0};
    add_inputs(a, &in);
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
    if (!rc) { /* one line each: what this run is made of */
        say_meshes(a, r);
        if (render)
            say_camera(a, r);
        say_light(a, r, render);
    }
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
                           r->scene, cls_context_phase_note(r->ctx));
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

/* ---------------------------------------------------------------- shots */

/* A shot: frames from one solve, each rendered and committed on its own. */
typedef struct shot {
    int first, last;          /* frame numbers, inclusive */
    int orbit;                /* > 0: a turntable of this many frames */
    double fps;
    int width;                /* of the %0Nd in -o; -1: -o has none (one frame) */
    size_t at, len;           /* where the %0Nd lies in -o */
} shot;

/* -o of a shot: exactly one %d or %0Nd (N in 1..9) and no other '%'. */
static int parse_pattern(const char *o, shot *sh)
{
    sh->width = -1;
    for (const char *p = o; *p; ++p) {
        if (*p != '%')
            continue;
        const char *q = p + 1;
        int w = 0;
        if (*q == '0') {
            for (++q; *q >= '0' && *q <= '9'; ++q)
                w = w * 10 + (*q - '0');
            if (w < 1 || w > 9)
                return cli_usage_error("-o %s: the frame number is %%d or %%0Nd with N in 1..9", o);
        }
        if (*q != 'd')
            return cli_usage_error("-o %s: a shot's file names take one %%d or %%0Nd (the frame "
                                   "number) and no other %%", o);
        if (sh->width >= 0)
            return cli_usage_error("-o %s: more than one frame number (%%d) in the name", o);
        sh->width = w;
        sh->at = (size_t)(p - o);
        sh->len = (size_t)(q + 1 - p);
        p = q;
    }
    return 0;
}

/* The file of frame f. */
static void frame_path(const char *o, const shot *sh, int f, char *buf, size_t cap)
{
    if (sh->width < 0)
        snprintf(buf, cap, "%s", o);
    else
        snprintf(buf, cap, "%.*s%0*d%s", (int)sh->at, o, sh->width, f, o + sh->at + sh->len);
}

/* --frames A-B (or A), --orbit, --fps and -o, checked together. */
static int plan_shot(const cli_args *a, shot *sh)
{
    memset(sh, 0, sizeof *sh);
    sh->fps = a->fps ? a->fps : 24.0;
    if (!(sh->fps > 0 && sh->fps <= 1e6))
        return cli_usage_error("--fps %g: frames a second must lie in (0, 1e6]", a->fps);
    sh->orbit = a->orbit;
    if (cli_given(a, "--orbit") && !(a->orbit >= 1 && a->orbit <= 1000000))
        return cli_usage_error("--orbit %d: a turntable has 1..1000000 frames", a->orbit);
    if (a->frames) {
        char *end;
        long lo = strtol(a->frames, &end, 10), hi = lo;
        if (end != a->frames && *end == '-' && end[1] >= '0' && end[1] <= '9')
            hi = strtol(end + 1, &end, 10);
        if (end == a->frames || *end || a->frames[0] < '0' || a->frames[0] > '9' || lo > hi ||
            hi > 9999999)
            return cli_usage_error("--frames %s: give A-B, integers with 0 <= A <= B <= 9999999",
                                   a->frames);
        sh->first = (int)lo;
        sh->last = (int)hi;
        if (sh->orbit && hi >= sh->orbit)
            return cli_usage_error("--frames %s: --orbit %d has frames 0..%d", a->frames, sh->orbit,
                                   sh->orbit - 1);
    } else {
        sh->first = 0;
        sh->last = sh->orbit - 1;
    }
    if (!sh->orbit) {
        if (a->points && !a->view)
            return cli_usage_error("--frames with --points needs --view SCENE (its camera "
                                   "animation) or --orbit N: saved points carry no camera animation");
        if (a->ropt.camera_set)
            return cli_usage_error("--camera fixes the camera, --frames follows the scene's "
                                   "animated camera: give one (--orbit N turns --camera)");
    }
    if (a->stats || a->export_density)
        return cli_usage_error("%s is written by a single render, not by a shot",
                               a->stats ? "--stats" : "--export-density");
    int rc = parse_pattern(a->out, sh);
    if (rc)
        return rc;
    if (sh->width < 0 && sh->last > sh->first)
        return cli_usage_error("-o %s: %d frames need the frame number in the name, e.g. "
                               "out.%%04d.exr", a->out, sh->last - sh->first + 1);
    return 0;
}

/* Frame f of the turntable: base turned by 2 pi f / n about the vertical (+Y)
 * axis through centre; the distance and the height stay. */
static void orbit_camera(const cls_camera *base, const double centre[3], int f, int n, cls_camera *out)
{
    double th = 2.0 * M_PI * f / n, c = cos(th), s = sin(th);
    *out = *base;
    const double *from[2] = {base->eye, base->target};
    double *to[2] = {out->eye, out->target};
    for (int k = 0; k < 2; ++k) {
        double x = from[k][0] - centre[0], z = from[k][2] - centre[2];
        to[k][0] = centre[0] + c * x + s * z;
        to[k][2] = centre[2] - s * x + c * z;
    }
    out->up[0] = c * base->up[0] + s * base->up[2];
    out->up[2] = -s * base->up[0] + c * base->up[2];
}

/* Sets o's camera to frame f's (the turntable's or the animation's) and
 * checks it as the render will. */
static cls_status frame_camera(const shot *sh, const cls_scene *scene, const cls_camera *base,
                               const double centre[3], int f, cls_render_options *o)
{
    cls_status s = CLS_OK;
    if (sh->orbit)
        orbit_camera(base, centre, f, sh->orbit, &o->camera);
    else
        s = cls_scene_camera_at(scene, f / sh->fps, &o->camera);
    o->camera_set = 1;
    return s == CLS_OK ? cls_render_check_options(NULL, o) : s;
}

/* Renders frame f to path through its own staged output. 0 or the exit status. */
static int render_frame(cli_args *a, run *r, const cli_inputs *in, const char *path)
{
    cli_outputs fo;
    memset(&fo, 0, sizeof fo);
    cli_outputs_add(&fo, "-o", path, 0);
    g_outputs = &fo;
    int rc = cli_outputs_prepare(&fo, in);
    if (!rc) {
        cls_status s = cls_render(r->ctx, r->pts, &a->ropt, &r->img, &r->rs);
        if (s == CLS_OK)
            s = cls_image_write(r->img, cli_output_stage(&fo, 0), &a->wopt);
        rc = s == CLS_OK ? cli_outputs_commit(&fo) : fail_status(a, s);
    }
    cli_outputs_abort(&fo); /* nothing once committed */
    g_outputs = NULL;
    cls_image_destroy(r->img);
    r->img = NULL;
    return rc;
}

static int cmd_shot(cli_args *a)
{
    shot sh;
    int rc = plan_shot(a, &sh);
    if (rc)
        return rc;
    int pathtrace = a->ropt.method == CLS_METHOD_PATHTRACE;
    if (pathtrace)
        a->ropt.medium = &a->sopt;
    set_render_sun(a);
    if (a->ropt.phase.kind == CLS_PHASE_DEFAULT)
        a->ropt.phase = a->sopt.phase;
    cls_status s = cls_render_check_options(NULL, &a->ropt);
    char path[4096];
    frame_path(a->out, &sh, sh.first, path, sizeof path);
    if (s == CLS_OK)
        s = cls_image_write_check(path, &a->wopt);
    if (s != CLS_OK)
        return fail_status(a, s);
    /* The frames left to render: with --resume, a frame's file is complete
     * when it exists (written under a temporary name, then renamed). */
    int total = sh.last - sh.first + 1, todo = 0;
    char *skip = calloc((size_t)total, 1);
    if (!skip)
        return cli_usage_error("out of memory");
    for (int f = sh.first; f <= sh.last; ++f) {
        frame_path(a->out, &sh, f, path, sizeof path);
        skip[f - sh.first] = a->resume && access(path, F_OK) == 0;
        todo += !skip[f - sh.first];
    }
    if (a->resume)
        say("resume: %d of %d frames exist, %d to render", total - todo, total, todo);
    if (todo == 0) {
        free(skip);
        return 0;
    }
    cli_inputs in = {0};
    add_inputs(a, &in);
    /* the first frame's file checked against the inputs before the solve */
    for (int f = sh.first; f <= sh.last; ++f)
        if (!skip[f - sh.first]) {
            frame_path(a->out, &sh, f, path, sizeof path);
            break;
        }
    cli_outputs first;
    memset(&first, 0, sizeof first);
    cli_outputs_add(&first, "-o", path, 0);
    rc = cli_outputs_prepare(&first, &in);
    cli_outputs_abort(&first);
    run r;
    memset(&r, 0, sizeof r);
    double t0 = 0, t1 = 0;
    /* the camera's animation: --view's file, else the cloud's scene */
    if (!rc && !sh.orbit)
        rc = apply_view(a, &r);
    if (!rc && !sh.orbit && !a->view && (s = load_scene(a, &r)) != CLS_OK) /* before the points */
        rc = fail_status(a, s);
    const cls_scene *anim = a->view ? r.view : r.scene;
    const char *anim_file = a->view ? a->view : a->scene;
    if (!rc && !sh.orbit && !cls_scene_camera_animation(anim, &t0, &t1)) {
        end_progress_line();
        fprintf(stderr, "clscatter: error: %s: no camera animation to render --frames from "
                "(an animation of the camera's node or its parents; --orbit N turns the camera "
                "around the cloud instead)\n", anim_file ? anim_file : "the built-in cloud");
        rc = 1;
    }
    if (sh.orbit) /* a turntable keeps its distance: its camera decides the spacing */
        a->popt.view = &a->ropt;
    if (!rc)
        rc = make_points(a, &r);
    end_progress_line();
    if (!rc && !sh.orbit && (sh.first / sh.fps < t0 - 1e-9 || sh.last / sh.fps > t1 + 1e-9))
        fprintf(stderr, "clscatter: warning: %s: frames %d-%d at %g fps run from %g to %g s, the "
                "camera's animation from %g to %g s (frames %g-%g): outside it the nearest pose "
                "holds\n", anim_file, sh.first, sh.last, sh.fps, sh.first / sh.fps,
                sh.last / sh.fps, t0, t1, t0 * sh.fps, t1 * sh.fps);
    if (!rc && cls_render_check_options(r.pts, &a->ropt) != CLS_OK)
        rc = fail_status(a, CLS_ERROR_INVALID_ARGUMENT);
    cls_camera base, centre_cam;
    memset(&base, 0, sizeof base);
    memset(&centre_cam, 0, sizeof centre_cam);
    if (!rc && sh.orbit) {
        s = cls_points_default_camera(r.pts, &centre_cam);
        base = a->ropt.camera_set ? a->ropt.camera : centre_cam;
        if (s != CLS_OK)
            rc = fail_status(a, s);
    }
    /* every frame's camera, checked before the solve (cheap: no rendering) */
    for (int f = sh.first; f <= sh.last && !rc; ++f)
        if (!skip[f - sh.first] && (s = frame_camera(&sh, anim, &base, centre_cam.target, f, &a->ropt)) != CLS_OK)
            rc = fail_status(a, s);
    if (!rc)
        rc = open_context(a, &r);
    if (!rc && !a->points && !pathtrace)
        rc = solve_points(a, &r);
    a->ropt.progress = progress;
    double t_start = now();
    int done = 0;
    for (int f = sh.first; f <= sh.last && !rc; ++f) {
        if (skip[f - sh.first])
            continue;
        frame_path(a->out, &sh, f, path, sizeof path);
        double tf = now();
        if ((s = frame_camera(&sh, anim, &base, centre_cam.target, f, &a->ropt)) != CLS_OK) {
            rc = fail_status(a, s);
            break;
        }
        rc = render_frame(a, &r, &in, path);
        if (rc)
            break;
        ++done;
        double spent = now() - t_start, dt = now() - tf;
        char eta[32];
        if (done < todo)
            say("frame %d/%d (%s) %.2f s, about %s left", done, todo, path, dt,
                duration(spent / done * (todo - done), eta, sizeof eta));
        else
            say("frame %d/%d (%s) %.2f s; %d frames in %s", done, todo, path, dt, done,
                duration(spent, eta, sizeof eta));
    }
    free(skip);
    run_free(&r);
    return rc;
}

static int cmd_render(cli_args *a)
{
    const char *ext = strrchr(a->out, '.');
    if (!(ext && (!strcasecmp(ext, ".exr") || !strcasecmp(ext, ".png"))))
        return cli_usage_error("-o %s: the image must end in .exr or .png", a->out);
    if (a->frames || cli_given(a, "--orbit"))
        return cmd_shot(a);
    if (a->resume || a->fps)
        return cli_usage_error("%s goes with a shot: --frames A-B or --orbit N",
                               a->resume ? "--resume" : "--fps");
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
    /* the camera and the image size decide the finest spacing worth solving */
    a->popt.view = &a->ropt;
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
