/* The clscatter command-line tool. All printing happens here, never in the library. */
#include "clscatter.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>
#include <unistd.h>

static int g_quiet;

static void say(const char *fmt, ...)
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

static int fail_status(cls_status s)
{
    fprintf(stderr, "clscatter: error: %s\n", cls_last_error()[0] ? cls_last_error() : cls_status_string(s));
    return 1;
}

static int usage_error(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("clscatter: error: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputs(" (see clscatter --help)\n", stderr);
    va_end(ap);
    return 2;
}

static const char *const help_text =
    "usage: clscatter render [SCENE.gltf|SCENE.glb] -o OUT.exr|OUT.png [options]\n"
    "       clscatter render --points POINTS.ply -o OUT.exr|OUT.png [render options]\n"
    "       clscatter solve [SCENE] -o POINTS.ply [options]\n"
    "       clscatter mie [--reff UM --veff V | --radius UM] [--wavelengths R,G,B]\n"
    "                     [--mie-step X] -o TABLE.csv\n"
    "       clscatter devices\n"
    "\n"
    "Without SCENE the built-in cumulus is used. Lengths may be given relative to the\n"
    "cloud's largest extent with a trailing 'r' (--spacing 0.02r = 2% of its size;\n"
    "--sigma-e 12r = optical thickness 12 across the cloud at density 1).\n"
    "\n"
    "scene and points:\n"
    "  --select NAMES         comma-separated mesh or node names that are cloud (default: the\n"
    "                         meshes named *cloud* or with extras clscatter.cloud, else all)\n"
    "  --spacing H            lattice spacing (default from the scene: the finest of 0.3 mean\n"
    "                         free paths and each mesh's thinnest part / 3.5, / quality)\n"
    "  --quality Q            scales the automatic spacing as 1/Q (default 1; higher = finer)\n"
    "  --pair-budget P        automatic spacing: at most P point pairs a pass (default 1e8;\n"
    "                         thin parts keep >= 2.5 points across)\n"
    "  --density D            base density in (0,1] (default 1)\n"
    "  --noise A              fBm noise amplitude in [0,1] (default 0.35)\n"
    "  --noise-scale S        fBm base wavelength (default 0.33r)\n"
    "  --edge W               soft-edge width (default 0.03r; 0 = hard)\n"
    "  --seed N               noise seed (default 1)\n"
    "scattering:\n"
    "  --sigma-e S            extinction at density 1, per scene unit (default 12r)\n"
    "  --eps E                Ad threshold eps_Ad; sets the cutoff radius (default 0.05)\n"
    "  --passes N             exactly N scattering passes (default: orders runs passes until\n"
    "                         one adds less than --tolerance of the light, at most 64;\n"
    "                         thesis runs 8)\n"
    "  --tolerance T          orders: stop when a pass adds less than this fraction of the\n"
    "                         summed luminance (default 0.002)\n"
    "  --iteration MODEL      orders (default: each pass scatters the previous order) or\n"
    "                         thesis (each pass re-scatters all light, as printed)\n"
    "  --lsum FORM            arriving (default: Eq 5 with the src->dst direction) or\n"
    "                         printed (Eq 5 as printed, with L_src)\n"
    "  --cells-per-cutoff K   binning cells across the cutoff radius, 1..8 (default 2)\n"
    "  --phase SPEC           mie | hg:G | hg-table:G | draine:D_UM | table:FILE | isotropic\n"
    "                         (default mie: the built-in Lorenz-Mie table, r_eff 10 um,\n"
    "                         v_eff 0.1); hg:G evaluates the HG formula in the kernels\n"
    "                         (cone average: HG of g (1 + cos c) / 2), hg-table:G reads\n"
    "                         the same HG from the cone-averaged table like the others\n"
    "  --sun-dir X,Y,Z        direction the sunlight travels (default scene light or 0.8,-0.35,0.35)\n"
    "render:\n"
    "  --res WxH              image size (default 640x480)\n"
    "  --camera EYE:TARGET:FOV  e.g. 0,1,5:0,0.5,0:40 (default scene camera or a front view)\n"
    "  --sun-color R,G,B      linear sun colour (default scene light or 1,1,1)\n"
    "  --sun-intensity I      multiplies the sun colour (default 1)\n"
    "  --sky R,G,B            ambient sky radiance (default 0.10,0.13,0.18); --no-sky for none\n"
    "  --step S               march step in spacings (default 0.5)\n"
    "  --mie-scale M          scale of the Mie terms (default 1)\n"
    "  --iso-scale A          A_iso, scale of the isotropic term (default 1)\n"
    "  --exposure E           PNG tone map 1 - exp(-E x) (default 8)\n"
    "  --half                 EXR in half floats (default float)\n"
    "  --transparent          PNG with alpha instead of the sky background\n"
    "  --method M             points (default: solve, then march the points) or pathtrace\n"
    "                         (the Monte Carlo reference on the same density grid; no solve)\n"
    "  --spp N                pathtrace: samples per pixel, >= 1 (default 64)\n"
    "  --pt-seed S            pathtrace: random sequence (default 0; --seed is the noise's)\n"
    "  --albedo A             pathtrace: single-scattering albedo in (0, 1] (default 1)\n"
    "  --export-density FILE  also write the density grid the renderer samples: raw\n"
    "                         little-endian float32 D per node, x fastest, and FILE.json\n"
    "                         (dims, world bounds, spacing, sigma_e, sun, sky, camera)\n"
    "mie (droplet phase tables for --phase table:FILE):\n"
    "  --reff UM --veff V     gamma size distribution (default 10 um, 0.1)\n"
    "  --radius UM            one droplet radius instead\n"
    "  --wavelengths R,G,B    nm, 400..700 (default 680,550,440)\n"
    "  --mie-step X           radius step in size parameter at the distribution's peak\n"
    "                         (default 0.015625 = 1/64: 1e-4..3e-3 from the converged\n"
    "                         phase function at 30-180 deg; 0.00048828125 = 1/2048 for\n"
    "                         1e-4 at every angle, about 30x the time)\n"
    "general:\n"
    "  -o, --output FILE      output image (.exr, .png) or points (.ply)\n"
    "  --points FILE          render saved points instead of solving\n"
    "  --device N|NAME|gpu    OpenCL device: index, name part or kind (env CLSCATTER_DEVICE)\n"
    "  --platform N|NAME      OpenCL platform (env CLSCATTER_PLATFORM)\n"
    "  --build-options OPTS   extra OpenCL kernel build options (for driver trouble)\n"
    "  --stats FILE.json      counts and per-stage times\n"
    "  --quiet                no progress on stderr\n"
    "  -h, --help             this text\n";

typedef struct args {
    const char *cmd, *scene, *out, *points, *stats, *select, *device, *platform, *build_options;
    const char *export_density;
    cls_points_options popt;
    cls_solve_options sopt;
    cls_render_options ropt;
    cls_image_write_options wopt;
    cls_mie_options mie;
    int have_sun_dir, have_sun_color;
    double sun_intensity;
} args;

static int parse_double(const char *opt, const char *s, double *out, int *relative)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (relative) {
        *relative = 0;
        if (*end == 'r' && end != s) {
            *relative = 1;
            ++end;
        }
    }
    if (errno || end == s || *end || !isfinite(v))
        return usage_error("%s: \"%s\" is not a number", opt, s);
    *out = v;
    return 0;
}

static int parse_vec3(const char *opt, const char *s, double v[3])
{
    char *end;
    const char *p = s;
    for (int i = 0; i < 3; ++i) {
        errno = 0;
        v[i] = strtod(p, &end);
        if (errno || end == p || !isfinite(v[i]) || (i < 2 ? *end != ',' : *end != '\0'))
            return usage_error("%s: \"%s\" is not three comma-separated numbers", opt, s);
        p = end + 1;
    }
    return 0;
}

static int parse_int(const char *opt, const char *s, int *out)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno || end == s || *end || v < -1000000000L || v > 1000000000L)
        return usage_error("%s: \"%s\" is not an integer", opt, s);
    *out = (int)v;
    return 0;
}

static int parse_camera(const char *s, cls_camera *cam)
{
    char buf[512];
    if (strlen(s) >= sizeof buf)
        return usage_error("--camera: too long");
    strcpy(buf, s);
    char *eye = buf, *target = strchr(eye, ':');
    char *fov = target ? strchr(target + 1, ':') : NULL;
    if (!target || !fov)
        return usage_error("--camera: \"%s\" is not EYE:TARGET:FOV (e.g. 0,1,5:0,0.5,0:40)", s);
    *target++ = '\0';
    *fov++ = '\0';
    if (parse_vec3("--camera eye", eye, cam->eye) || parse_vec3("--camera target", target, cam->target) ||
        parse_double("--camera fov", fov, &cam->yfov_deg, NULL))
        return 2;
    cam->up[0] = 0; cam->up[1] = 1; cam->up[2] = 0;
    if (!(cam->yfov_deg > 0 && cam->yfov_deg < 179))
        return usage_error("--camera: field of view %g must lie in (0, 179) degrees", cam->yfov_deg);
    return 0;
}

static int parse_args(int argc, char **argv, args *a)
{
    memset(a, 0, sizeof *a);
    a->popt.noise = 0.35;
    a->popt.edge_rel = 0.03;
    a->popt.seed = 1;
    a->wopt.exposure = 8.0;
    a->sun_intensity = 1.0;
    if (argc < 2)
        return usage_error("no command given");
    a->cmd = argv[1];
    if (!strcmp(a->cmd, "-h") || !strcmp(a->cmd, "--help")) {
        fputs(help_text, stdout);
        exit(0);
    }
    if (strcmp(a->cmd, "render") && strcmp(a->cmd, "solve") && strcmp(a->cmd, "devices") &&
        strcmp(a->cmd, "mie"))
        return usage_error("unknown command \"%s\" (render, solve, mie or devices)", a->cmd);
    for (int i = 2; i < argc; ++i) {
        const char *o = argv[i];
        if (!strcmp(o, "-h") || !strcmp(o, "--help")) {
            fputs(help_text, stdout);
            exit(0);
        }
        if (o[0] != '-' || !o[1]) {
            if (a->scene)
                return usage_error("more than one scene given (\"%s\" and \"%s\")", a->scene, o);
            a->scene = o;
            continue;
        }
        /* flags without a value */
        if (!strcmp(o, "--quiet")) { g_quiet = 1; continue; }
        if (!strcmp(o, "--no-sky")) { a->ropt.no_sky = 1; continue; }
        if (!strcmp(o, "--half")) { a->wopt.half = 1; continue; }
        if (!strcmp(o, "--transparent")) { a->wopt.transparent = 1; continue; }
        if (i + 1 >= argc)
            return usage_error("%s needs a value", o);
        const char *v = argv[++i];
        int rel = 0, rc = 0;
        double d;
        if (!strcmp(o, "-o") || !strcmp(o, "--output")) a->out = v;
        else if (!strcmp(o, "--points")) a->points = v;
        else if (!strcmp(o, "--stats")) a->stats = v;
        else if (!strcmp(o, "--select")) a->select = v;
        else if (!strcmp(o, "--device")) a->device = v;
        else if (!strcmp(o, "--platform")) a->platform = v;
        else if (!strcmp(o, "--build-options")) a->build_options = v;
        else if (!strcmp(o, "--export-density")) {
            if (!*v) return usage_error("--export-density: empty file name");
            a->export_density = v;
        } else if (!strcmp(o, "--method")) {
            if (!strcmp(v, "points")) a->ropt.method = CLS_METHOD_POINTS;
            else if (!strcmp(v, "pathtrace")) a->ropt.method = CLS_METHOD_PATHTRACE;
            else return usage_error("--method: \"%s\" is not points or pathtrace", v);
        } else if (!strcmp(o, "--spp")) {
            if (!(rc = parse_int(o, v, &a->ropt.spp)) && !(a->ropt.spp >= 1 && a->ropt.spp <= (1 << 24)))
                return usage_error("--spp: %s must be a sample count in 1..%d", v, 1 << 24);
        } else if (!strcmp(o, "--pt-seed")) {
            char *end;
            errno = 0;
            unsigned long s = strtoul(v, &end, 10);
            if (errno || end == v || *end || v[0] == '-' || s > 0xffffffffUL)
                return usage_error("--pt-seed: \"%s\" is not an integer in 0..4294967295", v);
            a->ropt.seed = (uint32_t)s;
        } else if (!strcmp(o, "--albedo")) {
            if (!(rc = parse_double(o, v, &a->ropt.albedo, NULL)) &&
                !(a->ropt.albedo > 0 && a->ropt.albedo <= 1))
                return usage_error("--albedo: %s must lie in (0, 1]", v);
        }
        else if (!strcmp(o, "--spacing")) {
            if (!(rc = parse_double(o, v, &d, &rel))) {
                if (!(d > 0)) return usage_error("--spacing: %s must be a positive length", v);
                if (rel) a->popt.spacing_rel = d; else a->popt.spacing = d;
            }
        } else if (!strcmp(o, "--sigma-e")) {
            if (!(rc = parse_double(o, v, &d, &rel))) {
                if (!(d > 0)) return usage_error("--sigma-e: %s must be a positive extinction", v);
                if (rel) a->sopt.sigma_e_rel = d; else a->sopt.sigma_e = d;
                /* the points' spacing follows the mean free path */
                a->popt.sigma_e_rel = a->sopt.sigma_e_rel;
                a->popt.sigma_e = a->sopt.sigma_e;
            }
        } else if (!strcmp(o, "--quality")) {
            if (!(rc = parse_double(o, v, &d, NULL))) {
                if (!(d > 0 && d <= 1000)) return usage_error("--quality: %s must lie in (0, 1000]", v);
                a->popt.quality = d;
            }
        } else if (!strcmp(o, "--pair-budget")) {
            if (!(rc = parse_double(o, v, &d, NULL))) {
                if (!(d >= 1e3 && d <= 1e15))
                    return usage_error("--pair-budget: %s must lie in [1e3, 1e15]", v);
                a->popt.pair_budget = d;
            }
        } else if (!strcmp(o, "--density")) {
            if (!(rc = parse_double(o, v, &d, NULL))) {
                if (!(d > 0 && d <= 1)) return usage_error("--density: %s must lie in (0, 1]", v);
                a->popt.density = d;
            }
        } else if (!strcmp(o, "--noise")) {
            if (!(rc = parse_double(o, v, &d, NULL))) {
                if (!(d >= 0 && d <= 1)) return usage_error("--noise: %s must lie in [0, 1]", v);
                a->popt.noise = d == 0 ? -1 : d;
            }
        } else if (!strcmp(o, "--noise-scale")) {
            if (!(rc = parse_double(o, v, &d, &rel))) {
                if (!(d > 0)) return usage_error("--noise-scale: %s must be positive", v);
                a->popt.noise_scale = d;
                if (rel) a->popt.noise_scale = -d; /* resolved once the scene is known */
            }
        } else if (!strcmp(o, "--edge")) {
            if (!(rc = parse_double(o, v, &d, &rel))) {
                if (!(d >= 0)) return usage_error("--edge: %s must be >= 0", v);
                a->popt.edge = rel ? 0 : d;
                a->popt.edge_rel = rel ? d : 0;
            }
        } else if (!strcmp(o, "--seed")) {
            int s;
            if (!(rc = parse_int(o, v, &s))) a->popt.seed = (uint32_t)s;
        } else if (!strcmp(o, "--eps")) {
            if (!(rc = parse_double(o, v, &d, NULL))) {
                if (!(d > 0 && d < 1)) return usage_error("--eps: %s must lie in (0, 1)", v);
                a->sopt.eps = d;
            }
        } else if (!strcmp(o, "--passes")) {
            if (!(rc = parse_int(o, v, &a->sopt.passes)) && a->sopt.passes < 0)
                return usage_error("--passes: %s must be >= 0", v);
            if (a->sopt.passes == 0) a->sopt.passes = CLS_PASSES_NONE; /* direct light only */
        } else if (!strcmp(o, "--tolerance")) {
            if (!(rc = parse_double(o, v, &d, NULL))) {
                if (!(d > 0 && d < 1)) return usage_error("--tolerance: %s must lie in (0, 1)", v);
                a->sopt.tolerance = d;
            }
        } else if (!strcmp(o, "--cells-per-cutoff")) {
            if (!(rc = parse_int(o, v, &a->sopt.cells_per_cutoff)) &&
                (a->sopt.cells_per_cutoff < 1 || a->sopt.cells_per_cutoff > 8))
                return usage_error("--cells-per-cutoff: %s must lie in 1..8", v);
        } else if (!strcmp(o, "--iteration")) {
            if (!strcmp(v, "orders")) a->sopt.iteration = CLS_ITER_ORDERS;
            else if (!strcmp(v, "thesis")) a->sopt.iteration = CLS_ITER_THESIS;
            else return usage_error("--iteration: \"%s\" is not thesis or orders", v);
        } else if (!strcmp(o, "--lsum")) {
            if (!strcmp(v, "arriving")) a->sopt.lsum = CLS_LSUM_ARRIVING;
            else if (!strcmp(v, "printed")) a->sopt.lsum = CLS_LSUM_PRINTED;
            else return usage_error("--lsum: \"%s\" is not arriving or printed", v);
        } else if (!strcmp(o, "--phase")) {
            if (cls_phase_parse(v, &a->sopt.phase) != CLS_OK)
                return usage_error("%s", cls_last_error());
            a->ropt.phase = a->sopt.phase;
        } else if (!strcmp(o, "--sun-dir")) {
            if (!(rc = parse_vec3(o, v, a->sopt.sun_dir))) {
                double *s = a->sopt.sun_dir;
                if (!(s[0] * s[0] + s[1] * s[1] + s[2] * s[2] > 1e-24))
                    return usage_error("--sun-dir: %s has zero length", v);
                a->have_sun_dir = 1;
            }
        } else if (!strcmp(o, "--sun-color")) {
            if (!(rc = parse_vec3(o, v, a->ropt.sun.color))) {
                double *c = a->ropt.sun.color;
                if (!(c[0] >= 0 && c[1] >= 0 && c[2] >= 0))
                    return usage_error("--sun-color: %s must be non-negative", v);
                a->have_sun_color = 1;
            }
        } else if (!strcmp(o, "--sun-intensity")) {
            if (!(rc = parse_double(o, v, &a->sun_intensity, NULL)) && !(a->sun_intensity >= 0))
                return usage_error("--sun-intensity: %s must be >= 0", v);
        } else if (!strcmp(o, "--sky")) {
            if (!(rc = parse_vec3(o, v, a->ropt.sky))) {
                double *c = a->ropt.sky;
                if (!(c[0] >= 0 && c[1] >= 0 && c[2] >= 0))
                    return usage_error("--sky: %s must be non-negative", v);
                if (c[0] == 0 && c[1] == 0 && c[2] == 0) a->ropt.no_sky = 1;
            }
        } else if (!strcmp(o, "--reff")) {
            if (!(rc = parse_double(o, v, &a->mie.r_eff_um, NULL)) && !(a->mie.r_eff_um > 0))
                return usage_error("--reff: %s must be a positive radius in um", v);
        } else if (!strcmp(o, "--veff")) {
            if (!(rc = parse_double(o, v, &a->mie.v_eff, NULL)) && !(a->mie.v_eff > 0 && a->mie.v_eff < 0.5))
                return usage_error("--veff: %s must lie in (0, 0.5)", v);
        } else if (!strcmp(o, "--radius")) {
            if (!(rc = parse_double(o, v, &a->mie.radius_um, NULL)) && !(a->mie.radius_um > 0))
                return usage_error("--radius: %s must be a positive radius in um", v);
        } else if (!strcmp(o, "--mie-step")) {
            if (!(rc = parse_double(o, v, &a->mie.step_x, NULL)) &&
                !(a->mie.step_x > 0 && a->mie.step_x <= 10))
                return usage_error("--mie-step: %s must lie in (0, 10] (size parameter)", v);
        } else if (!strcmp(o, "--wavelengths")) {
            if (!(rc = parse_vec3(o, v, a->mie.wavelength_nm)))
                for (int c = 0; c < 3; ++c)
                    if (!(a->mie.wavelength_nm[c] >= 400 && a->mie.wavelength_nm[c] <= 700))
                        return usage_error("--wavelengths: %s: each must lie in 400..700 nm", v);
        } else if (!strcmp(o, "--res")) {
            int w, h;
            char tail;
            if (sscanf(v, "%dx%d%c", &w, &h, &tail) != 2 || w <= 0 || h <= 0 || w > 16384 || h > 16384)
                return usage_error("--res: \"%s\" is not WxH with 1..16384 each", v);
            a->ropt.width = w;
            a->ropt.height = h;
        } else if (!strcmp(o, "--camera")) {
            if (!(rc = parse_camera(v, &a->ropt.camera))) a->ropt.camera_set = 1;
        } else if (!strcmp(o, "--step")) {
            if (!(rc = parse_double(o, v, &d, NULL))) {
                if (!(d > 0 && d <= 100)) return usage_error("--step: %s must lie in (0, 100]", v);
                a->ropt.step = d;
            }
        } else if (!strcmp(o, "--mie-scale")) {
            if (!(rc = parse_double(o, v, &a->ropt.mie_scale, NULL)) && !(a->ropt.mie_scale >= 0))
                return usage_error("--mie-scale: %s must be >= 0", v);
        } else if (!strcmp(o, "--iso-scale")) {
            if (!(rc = parse_double(o, v, &a->ropt.iso_scale, NULL)) && !(a->ropt.iso_scale >= 0))
                return usage_error("--iso-scale: %s must be >= 0", v);
        } else if (!strcmp(o, "--exposure")) {
            if (!(rc = parse_double(o, v, &a->wopt.exposure, NULL)) && !(a->wopt.exposure > 0))
                return usage_error("--exposure: %s must be > 0", v);
        } else
            return usage_error("unknown option \"%s\"", o);
        if (rc)
            return rc;
    }
    if (strcmp(a->cmd, "devices") && !a->out)
        return usage_error("%s needs an output file: -o FILE", a->cmd);
    if (a->mie.radius_um > 0 && (a->mie.r_eff_um > 0 || a->mie.v_eff > 0))
        return usage_error("--radius (one droplet size) excludes --reff and --veff (a distribution)");
    if (a->points && (a->scene || !strcmp(a->cmd, "solve")))
        return usage_error("--points renders saved points: give no scene, and use it with render");
    if (a->export_density && strcmp(a->cmd, "render"))
        return usage_error("--export-density goes with render");
    if (a->points && a->have_sun_dir)
        return usage_error("--sun-dir changes the scattering: solve again instead of --points");
    return 0;
}

static void progress(void *user, const char *stage, int done, int total)
{
    (void)user;
    if (!g_quiet)
        fprintf(stderr, "\rclscatter: %s %d/%d%s", stage, done, total, done == total ? "\n" : "");
}

/* A JSON string: quotes, backslashes and control characters escaped. */
static void json_str(FILE *f, const char *s)
{
    fputc('"', f);
    for (; s && *s; ++s) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\')
            fprintf(f, "\\%c", c);
        else if (c < 0x20)
            fprintf(f, "\\u%04x", c);
        else
            fputc(c, f);
    }
    fputc('"', f);
}

/* What was modelled: the spacing and its rule, per mesh the points, and the
 * meshes the scene left out (issue 6). */
static void write_model_stats(FILE *f, const cls_points *pts, const cls_scene *scene)
{
    cls_points_stats ps;
    if (pts && cls_points_get_stats(pts, &ps) == CLS_OK) {
        fputs("  \"spacing_rule\": ", f);
        json_str(f, ps.rule);
        fprintf(f, ",\n  \"quality\": %.6g,\n  \"planned_points\": %.0f,\n  \"meshes\": [", ps.quality,
                ps.planned_points);
        for (size_t i = 0; i < ps.meshes; ++i) {
            cls_points_mesh_stats m;
            if (cls_points_get_mesh_stats(pts, i, &m) != CLS_OK)
                break;
            fputs(i ? ",\n    {\"name\": " : "\n    {\"name\": ", f);
            json_str(f, m.name);
            fprintf(f,
                    ", \"triangles\": %zu, \"points\": %zu, \"thickness\": %.6g, "
                    "\"volume\": %.6g, \"spacing_needed\": %.6g, \"spacing\": %.6g, \"rule\": ",
                    m.triangles, m.points, m.thickness, m.volume, m.spacing_needed, ps.spacing);
            json_str(f, m.rule);
            fputc('}', f);
        }
        fputs(ps.meshes ? "\n  ],\n" : "],\n", f);
    }
    if (scene) {
        fputs("  \"meshes_left_out\": [", f);
        const char *w = cls_scene_left_out(scene);
        int first = 1;
        while (*w) { /* lines "NAME\tREASON" */
            const char *e = strchr(w, '\n');
            size_t len = e ? (size_t)(e - w) : strlen(w);
            char line[1024];
            snprintf(line, sizeof line, "%.*s", (int)(len < sizeof line ? len : sizeof line - 1), w);
            char *tab = strchr(line, '\t');
            if (tab)
                *tab++ = '\0';
            fputs(first ? "\n    {\"name\": " : ",\n    {\"name\": ", f);
            json_str(f, line);
            fputs(", \"reason\": ", f);
            json_str(f, tab ? tab : "");
            fputc('}', f);
            first = 0;
            w += len + (e != NULL);
        }
        fputs(first ? "],\n" : "\n  ],\n", f);
    }
}

/* Writes the stats JSON through a temporary file. */
static int write_stats(const char *path, const cls_solve_stats *ss, const cls_render_stats *rs,
                       const char *device, double seconds_points, double seconds_write,
                       const cls_points *pts, const cls_scene *scene)
{
    double spacing = pts ? cls_points_spacing(pts) : 0;
    size_t triangles = scene ? cls_scene_triangle_count(scene) : 0;
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp%ld", path, (long)getpid());
    FILE *f = fopen(tmp, "w");
    if (!f) {
        fprintf(stderr, "clscatter: error: --stats %s: cannot write: %s\n", path, strerror(errno));
        return 1;
    }
    fprintf(f, "{\n  \"device\": \"%s\",\n  \"triangles\": %zu,\n  \"spacing\": %.9g,\n", device,
            triangles, spacing);
    fprintf(f, "  \"seconds_points\": %.6f,\n", seconds_points);
    write_model_stats(f, pts, scene);
    if (ss) {
        fputs("  \"passes\": {\"run\": ", f);
        fprintf(f, "%d, \"tolerance\": %.6g, \"stop_reason\": ", ss->passes_run, ss->tolerance);
        json_str(f, ss->stop_reason);
        fputs(", \"added_fraction\": [", f);
        for (int k = 0; k < ss->passes_run && k < CLS_PASS_STATS; ++k)
            fprintf(f, "%s%.6g", k ? ", " : "", ss->added_fraction[k]);
        fprintf(f, "]},\n  \"cutoff\": {\"radius\": %.9g, \"cell_size\": %.9g, \"d_min\": %.6g, "
                   "\"rule\": ",
                ss->cutoff_radius, ss->cell_size, ss->d_min);
        json_str(f, ss->cutoff_rule);
        fputs("},\n", f);
    }
    if (ss)
        fprintf(f,
                "  \"solve\": {\"points\": %zu, \"cells\": %zu, \"cells_occupied\": %zu, "
                "\"cutoff_radius\": %.9g, \"cell_size\": %.9g, \"sigma_e\": %.9g, "
                "\"interactions_per_pass\": %.0f, \"passes\": %d, \"seconds_upload\": %.6f, "
                "\"seconds_direct\": %.6f, \"seconds_binning\": %.6f, \"seconds_passes\": %.6f, "
                "\"seconds_per_pass\": %.6f, \"seconds_download\": %.6f, \"device_bytes\": %zu},\n",
                ss->points, ss->cells, ss->cells_occupied, ss->cutoff_radius, ss->cell_size,
                ss->sigma_e, ss->interactions_per_pass, ss->passes_run, ss->seconds_upload,
                ss->seconds_direct, ss->seconds_binning, ss->seconds_passes, ss->seconds_per_pass,
                ss->seconds_download, ss->device_bytes);
    if (rs)
        fprintf(f,
                "  \"render\": {\"width\": %d, \"height\": %d, \"grid_cells\": %zu, "
                "\"seconds_resample\": %.6f, \"seconds_march\": %.6f, \"seconds_download\": %.6f, "
                "\"device_bytes\": %zu, \"bricks_occupied\": %zu, \"bricks_total\": %.0f, "
                "\"rays_marched\": %zu, \"steps_per_pixel\": %.3f, \"paths\": %.0f, "
                "\"scatter_events\": %.0f},\n",
                rs->width, rs->height, rs->grid_cells, rs->seconds_resample, rs->seconds_march,
                rs->seconds_download, rs->device_bytes, rs->bricks_occupied, rs->bricks_total,
                rs->rays_marched, rs->steps_per_pixel, rs->paths, rs->scatter_events);
    fprintf(f, "  \"seconds_write\": %.6f\n}\n", seconds_write);
    if (fclose(f) != 0 || rename(tmp, path) != 0) {
        remove(tmp);
        fprintf(stderr, "clscatter: error: --stats %s: cannot write\n", path);
        return 1;
    }
    return 0;
}

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static int run_mie(const args *a)
{
    const char *ext = strrchr(a->out, '.');
    if (!(ext && !strcasecmp(ext, ".csv")))
        return usage_error("-o %s: a phase table is written as .csv", a->out);
    say("computing the Lorenz-Mie phase function (%s)",
        a->mie.radius_um > 0 ? "one radius" : "gamma distribution");
    cls_mie_result r;
    cls_status s = cls_mie_table_write(&a->mie, a->out, &r);
    if (s != CLS_OK)
        return fail_status(s);
    for (int c = 0; c < 3; ++c)
        say("%c %.0f nm: m = %.4f + %.3gi, g = %.5f, Q_ext = %.4f, albedo = %.8f", "RGB"[c],
            r.wavelength_nm[c], r.m_re[c], r.m_im[c], r.g[c], r.q_ext[c], r.albedo[c]);
    say("wrote %s: %zu angles in %.2f s", a->out, r.angles, r.seconds);
    return 0;
}

static int list_devices(const args *a)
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
            return fail_status(s);
        }
        printf("[%d] %s (%s)%s\n", i, cls_context_device_name(ctx), cls_context_platform_name(ctx),
               s == CLS_OK ? "" : " - kernels do not build");
        cls_context_destroy(ctx);
    }
    return 0;
}

int main(int argc, char **argv)
{
    args a;
    int rc = parse_args(argc, argv, &a);
    if (rc)
        return rc;
    if (!strcmp(a.cmd, "devices"))
        return list_devices(&a);
    if (!strcmp(a.cmd, "mie"))
        return run_mie(&a);

    int render = !strcmp(a.cmd, "render");
    const char *ext = strrchr(a.out, '.');
    if (render && !(ext && (!strcasecmp(ext, ".exr") || !strcasecmp(ext, ".png"))))
        return usage_error("-o %s: the image must end in .exr or .png", a.out);
    if (!render && !(ext && !strcasecmp(ext, ".ply")))
        return usage_error("-o %s: solved points are written as .ply", a.out);

    cls_context_options copt = {a.platform, a.device, a.build_options};
    cls_context *ctx = NULL;
    cls_scene *scene = NULL;
    cls_points *pts = NULL;
    cls_image *img = NULL;
    cls_solve_stats ss;
    cls_render_stats rs;
    int have_solve = 0;
    double t_points = 0, t_write = 0;
    cls_status s = CLS_OK;
    /* The scene and its points first: a broken file is refused before
     * OpenCL starts. */
    if (a.points) {
        say("reading points %s", a.points);
        s = cls_points_read_ply(a.points, &pts);
    } else {
        s = cls_scene_create(&scene);
        if (s == CLS_OK) {
            if (a.scene) {
                say("loading %s", a.scene);
                cls_gltf_options g = {a.select};
                s = cls_scene_load_gltf(scene, a.scene, &g);
                const char *w = s == CLS_OK ? cls_scene_warnings(scene) : "";
                while (*w) { /* also with --quiet: a warning is not progress */
                    const char *e = strchr(w, '\n');
                    int len = e ? (int)(e - w) : (int)strlen(w);
                    fprintf(stderr, "clscatter: warning: %.*s\n", len, w);
                    w += len + (e != NULL);
                }
            } else {
                s = cls_scene_add_default_cloud(scene);
            }
        }
        if (s == CLS_OK) {
            cls_sun sun;
            if (!a.have_sun_dir && cls_scene_sun(scene, &sun))
                memcpy(a.sopt.sun_dir, sun.direction, sizeof sun.direction);
            if (!a.have_sun_color && cls_scene_sun(scene, &sun)) {
                a.ropt.sun = sun;
                a.have_sun_color = 1;
                a.sun_intensity *= sun.intensity;
            }
            if (!a.ropt.camera_set && cls_scene_camera(scene, &a.ropt.camera))
                a.ropt.camera_set = 1;
            if (a.popt.noise_scale < 0) {
                double lo[3], hi[3], size = 0;
                cls_scene_bounds(scene, lo, hi);
                for (int c = 0; c < 3; ++c)
                    size = fmax(size, hi[c] - lo[c]);
                a.popt.noise_scale *= -size;
            }
            say("%zu triangles; filling with points", cls_scene_triangle_count(scene));
            double t0 = now();
            s = cls_points_create(scene, &a.popt, &pts);
            t_points = now() - t0;
            if (s != CLS_OK && a.scene) { /* name the file the geometry came from */
                fprintf(stderr, "clscatter: error: %s: %s\n", a.scene, cls_last_error());
                rc = 1;
                goto done;
            }
        }
    }
    if (s == CLS_OK) {
        s = cls_context_create(&copt, &ctx);
        if (s == CLS_ERROR_BUILD_PROGRAM)
            fprintf(stderr, "clscatter: kernel build log:\n%s\n", cls_context_build_log(ctx));
        if (s == CLS_OK)
            say("device: %s (%s)", cls_context_device_name(ctx), cls_context_platform_name(ctx));
    }
    /* The path tracer needs only the points' positions and densities. */
    int pathtrace = render && a.ropt.method == CLS_METHOD_PATHTRACE;
    if (pathtrace)
        a.ropt.medium = &a.sopt; /* sigma_e, sun direction, phase of unsolved points */
    if (s == CLS_OK && !a.points && !pathtrace) {
        cls_points_stats ps;
        if (cls_points_get_stats(pts, &ps) == CLS_OK)
            say("%zu points, spacing %g (%s)", cls_points_count(pts), ps.spacing, ps.rule);
        a.sopt.progress = progress;
        s = cls_solve(ctx, pts, &a.sopt, &ss);
        have_solve = s == CLS_OK;
        if (have_solve)
            say("solved: %d passes (%s), %.0f interactions a pass, %.3f s a pass, cutoff %g",
                ss.passes_run, ss.stop_reason, ss.interactions_per_pass, ss.seconds_per_pass,
                ss.cutoff_radius);
    }
    if (s == CLS_OK && render) {
        if (a.have_sun_color) {
            a.ropt.sun_set = 1;
            a.ropt.sun.intensity = a.sun_intensity;
        } else if (a.sun_intensity != 1.0) {
            a.ropt.sun_set = 1;
            a.ropt.sun.color[0] = a.ropt.sun.color[1] = a.ropt.sun.color[2] = 1.0;
            a.ropt.sun.intensity = a.sun_intensity;
        }
        if (a.ropt.phase.kind == CLS_PHASE_DEFAULT)
            a.ropt.phase = a.sopt.phase;
        if (a.export_density) {
            s = cls_export_density(ctx, pts, &a.ropt, a.export_density);
            if (s == CLS_OK)
                say("wrote %s and %s.json", a.export_density, a.export_density);
        }
        if (pathtrace)
            say("path tracing %zu points, %dx%d, %d spp", cls_points_count(pts),
                a.ropt.width ? a.ropt.width : 640, a.ropt.height ? a.ropt.height : 480,
                a.ropt.spp ? a.ropt.spp : 64);
        else
            say("rendering %dx%d", a.ropt.width ? a.ropt.width : 640,
                a.ropt.height ? a.ropt.height : 480);
        if (s == CLS_OK)
            s = cls_render(ctx, pts, &a.ropt, &img, &rs);
        if (s == CLS_OK) {
            double t0 = now();
            s = cls_image_write(img, a.out, &a.wopt);
            t_write = now() - t0;
        }
    } else if (s == CLS_OK) {
        double t0 = now();
        s = cls_points_write_ply(pts, a.out);
        t_write = now() - t0;
    }
    if (s == CLS_OK) {
        say("wrote %s", a.out);
        if (a.stats &&
            write_stats(a.stats, have_solve ? &ss : NULL, render ? &rs : NULL,
                        cls_context_device_name(ctx), t_points, t_write, pts, scene))
            rc = 1;
    }
done:
    if (s != CLS_OK && rc == 0)
        rc = fail_status(s);
    cls_image_destroy(img);
    cls_points_destroy(pts);
    cls_scene_destroy(scene);
    cls_context_destroy(ctx);
    return rc;
}
