/* The files a command writes: checked against its inputs and each other before
 * any work, written under staged names, and renamed into place together at the
 * end, so that a run writes all of its outputs or none, never names an input,
 * and leaves nothing behind when it fails or is interrupted (SIGINT, SIGTERM,
 * SIGHUP). Staged files keep their names, in a folder ".cls-<pid>-stage" beside
 * the output. A run killed by SIGKILL leaves them; the next run that writes
 * into the same folder removes them (cls_temp_remove_stale). */
#ifndef CLSCATTER_CLI_OUTPUTS_H
#define CLSCATTER_CLI_OUTPUTS_H

#include <stddef.h>

#define CLI_MAX_FILES 8

typedef struct cli_output {
    const char *flag;         /* as the user typed it: "-o", "--stats", ... */
    const char *path;         /* where it must end up */
    char *stage;              /* where it is written first: .cls-<pid>-stage/NAME */
    int with_json;            /* also path.json (the density export) */
} cli_output;

typedef struct cli_inputs {
    const char *flag[CLI_MAX_FILES], *path[CLI_MAX_FILES];
    int n;
} cli_inputs;

typedef struct cli_outputs {
    cli_output out[CLI_MAX_FILES];
    int n;
} cli_outputs;

/* Adds an input that no output may name (path NULL: nothing added). */
void cli_inputs_add(cli_inputs *in, const char *flag, const char *path);
/* Adds an output (path NULL: nothing added). */
void cli_outputs_add(cli_outputs *o, const char *flag, const char *path, int with_json);
/* Checks every output (its folder exists and is writable; it names no input
 * and no other output, by device and inode where the file exists and by the
 * resolved path otherwise), removes dead runs' temporary files from the
 * output folders, chooses the staged names and installs the signal handlers
 * that remove them. Returns 0, or 2 after printing a usage error. */
int cli_outputs_prepare(cli_outputs *o, const cli_inputs *in);
/* The staged name to write output i to. */
const char *cli_output_stage(const cli_outputs *o, int i);
/* Renames every staged file over its output. 0, or 1 after printing why. */
int cli_outputs_commit(cli_outputs *o);
/* Names the outputs in text (a library message) by the paths the user gave,
 * not their staged names. */
void cli_outputs_unstage(const cli_outputs *o, char *text, size_t cap);
/* Removes the staged files (after a failure) and frees the names. */
void cli_outputs_abort(cli_outputs *o);

#endif
