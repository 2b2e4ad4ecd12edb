/* The command line of clscatter: one option table (cli/options.c) gives the
 * parsing, the --help text and the translation of the library's messages
 * from option-struct field names to the flags the user typed. */
#ifndef CLSCATTER_CLI_OPTIONS_H
#define CLSCATTER_CLI_OPTIONS_H

#include "clscatter.h"

#include <stddef.h>

#if defined(__GNUC__) || defined(__clang__)
#define CLI_PRINTF(f, a) __attribute__((format(printf, f, a)))
#else
#define CLI_PRINTF(f, a)
#endif

/* The commands; an option's table entry says which of them take it. */
enum { CLI_RENDER = 1, CLI_SOLVE = 2, CLI_MIE = 4, CLI_DEVICES = 8 };

/* Entries of the option table, at most (checked in cli/options.c). */
#define CLI_MAX_OPTIONS 80

typedef struct cli_args {
    int cmd;                  /* CLI_RENDER, ... */
    const char *cmd_name;
    const char *scene, *out, *points, *stats, *select, *device, *platform, *build_options;
    const char *view;         /* --view: a glTF file for the camera and the sun */
    const char *export_density;
    const char *grid;         /* --grid: cls_vdb_options.grid */
    cls_points_options popt;
    cls_solve_options sopt;
    cls_render_options ropt;
    cls_image_write_options wopt;
    cls_mie_options mie;
    int quiet;
    int have_sun_color;       /* --sun-color given, or the scene's sun */
    int sun_dir_set;          /* sopt.sun_dir came from --view's or the scene's sun */
    double sun_intensity;
    double noise_scale_rel;   /* --noise-scale Xr: resolved once the scene is known */
    size_t max_memory;        /* --max-memory: cls_gltf_options.max_memory (0: its default) */
    /* A shot (cli/main.c): --frames A-B, --orbit N, --fps, --resume. */
    const char *frames;
    int orbit;
    double fps;               /* 0 = 24 */
    int resume;
    int no_cache;             /* --no-cache: cls_context_options.cache_dir = "" */
    /* Per table entry: the spelling the user typed (e.g. "-o"), NULL if not given. */
    const char *typed[CLI_MAX_OPTIONS];
} cli_args;

/* Parses argv into *a (defaults first). Returns 0, or the exit status of a
 * usage error, which it has printed; --help prints the help and exits 0. */
int cli_parse(int argc, char **argv, cli_args *a);
/* Whether the user typed the option `flag` (its long spelling). */
int cli_given(const cli_args *a, const char *flag);
/* Prints "clscatter: error: ... (see clscatter --help)" and returns 2. */
int cli_usage_error(const char *fmt, ...) CLI_PRINTF(1, 2);
/* The message of the last failing library call, or `fallback` when there is
 * none, with the option-struct field it starts with ("spp: ...") replaced by
 * the flag the user typed that sets the field ("--spp: ..."). Returns buf. */
const char *cli_error_text(const cli_args *a, const char *fallback, char *buf, size_t cap);
/* msg with each library field in backquotes (`keep_thin`) given as its flag
 * (--keep-thin), for the library's warnings. */
const char *cli_fields_text(const char *msg, char *buf, size_t cap);

#endif
