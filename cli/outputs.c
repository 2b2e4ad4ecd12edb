/* Output files of a command: checks before work, staged writes, one commit. */
#define _XOPEN_SOURCE 700
#include "outputs.h"
#include "options.h"

#include "clscatter.h"

#include <errno.h>
#include <limits.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* What the signal handler removes: the staged files and the library's
 * temporary names for them, computed before any work (a handler may only call
 * async-signal-safe functions such as unlink). */
#define MAX_DOOMED (CLI_MAX_FILES * 4)
static char *g_doomed[MAX_DOOMED];
static volatile sig_atomic_t g_ndoomed;

static char *g_stage_dirs[CLI_MAX_FILES];
static volatile sig_atomic_t g_nstage_dirs;

static void on_signal(int sig)
{
    for (int i = 0; i < g_ndoomed; ++i)
        unlink(g_doomed[i]);
    for (int i = 0; i < g_nstage_dirs; ++i)
        rmdir(g_stage_dirs[i]);
    signal(sig, SIG_DFL);
    raise(sig);
}

static void doom(const char *path)
{
    if (g_ndoomed >= MAX_DOOMED)
        return;
    char *p = strdup(path), *t = cls_temp_path(path);
    if (p)
        g_doomed[g_ndoomed++] = p;
    if (t && g_ndoomed < MAX_DOOMED)
        g_doomed[g_ndoomed++] = t;
    else
        free(t);
}

void cli_inputs_add(cli_inputs *in, const char *flag, const char *path)
{
    if (path && *path && in->n < CLI_MAX_FILES) {
        in->flag[in->n] = flag;
        in->path[in->n++] = path;
    }
}

void cli_outputs_add(cli_outputs *o, const char *flag, const char *path, int with_json)
{
    if (path && *path && o->n < CLI_MAX_FILES)
        o->out[o->n++] = (cli_output){flag, path, NULL, with_json};
}

/* A file's identity: device and inode when it exists, and its path with the
 * folder resolved (symbolic links, "..") either way. 0, or -1 when its folder
 * does not exist. */
typedef struct identity {
    int exists;
    dev_t dev;
    ino_t ino;
    char path[2 * PATH_MAX + 8];
} identity;

static int identify(const char *path, identity *id)
{
    /* a dangling symbolic link names the file it would create: follow it */
    static char target[2][2 * PATH_MAX];
    char link[PATH_MAX];
    struct stat lst;
    for (int depth = 0; depth < 8 && lstat(path, &lst) == 0 && S_ISLNK(lst.st_mode); ++depth) {
        ssize_t n = readlink(path, link, sizeof link - 1);
        if (n <= 0)
            break;
        link[n] = '\0';
        const char *slash = strrchr(path, '/');
        char *t = target[depth & 1]; /* never the buffer path points into */
        if (link[0] == '/' || !slash)
            snprintf(t, sizeof target[0], "%s", link);
        else
            snprintf(t, sizeof target[0], "%.*s/%s", (int)(slash - path), path, link);
        path = t;
        if (stat(path, &lst) == 0)
            break; /* an existing file: device and inode settle it */
    }
    struct stat st;
    id->exists = stat(path, &st) == 0;
    if (id->exists) {
        id->dev = st.st_dev;
        id->ino = st.st_ino;
    }
    char dir[PATH_MAX];
    const char *slash = strrchr(path, '/');
    const char *base = slash ? slash + 1 : path;
    if (slash == path)
        snprintf(dir, sizeof dir, "/");
    else
        snprintf(dir, sizeof dir, "%.*s", slash ? (int)(slash - path) : 1, slash ? path : ".");
    char real[PATH_MAX];
    if (!realpath(dir, real))
        return -1;
    snprintf(id->path, sizeof id->path, "%s/%s", real, base);
    return 0;
}

static int same(const identity *a, const identity *b)
{
    if (a->exists && b->exists)
        return a->dev == b->dev && a->ino == b->ino;
    return strcmp(a->path, b->path) == 0;
}

/* The folder of path exists and takes new files. 0, or 2 after the message. */
static int check_folder(const char *flag, const char *path)
{
    const char *slash = strrchr(path, '/');
    char dir[PATH_MAX];
    snprintf(dir, sizeof dir, "%.*s", slash ? (int)(slash - path + (slash == path)) : 1,
             slash ? path : ".");
    struct stat st;
    if (stat(dir, &st) != 0 || !S_ISDIR(st.st_mode))
        return cli_usage_error("%s %s: the folder %s does not exist", flag, path, dir);
    if (access(dir, W_OK | X_OK) != 0)
        return cli_usage_error("%s %s: the folder %s is not writable: %s", flag, path, dir,
                               strerror(errno));
    if (stat(path, &st) == 0 && !S_ISREG(st.st_mode))
        return cli_usage_error("%s %s: exists and is not a regular file", flag, path);
    return 0;
}

/* This run's staging folder beside path, ".cls-<pid>-stage" (cls_temp_path's
 * form, so that cls_temp_remove_stale removes it once this run is gone),
 * made on first use; NULL when it cannot be made. */
static char *stage_dir(const char *path)
{
    const char *slash = strrchr(path, '/');
    char dir[PATH_MAX + 64];
    snprintf(dir, sizeof dir, "%.*s%s.cls-%ld-stage", slash ? (int)(slash - path + 1) : 0, path,
             "", (long)getpid());
    for (int i = 0; i < g_nstage_dirs; ++i)
        if (!strcmp(g_stage_dirs[i], dir)) /* made again after a commit removed it (a shot) */
            return mkdir(dir, 0700) != 0 && errno != EEXIST ? NULL : g_stage_dirs[i];
    if (g_nstage_dirs >= CLI_MAX_FILES || (mkdir(dir, 0700) != 0 && errno != EEXIST))
        return NULL;
    char *d = strdup(dir);
    if (d)
        g_stage_dirs[g_nstage_dirs++] = d;
    return d;
}

int cli_outputs_prepare(cli_outputs *o, const cli_inputs *in)
{
    identity ids[CLI_MAX_FILES * 2];
    const char *flags[CLI_MAX_FILES * 2], *paths[CLI_MAX_FILES * 2];
    char json[CLI_MAX_FILES][PATH_MAX];
    int n = 0;
    for (int i = 0; i < o->n; ++i) {
        const cli_output *out = &o->out[i];
        int rc = check_folder(out->flag, out->path);
        if (rc)
            return rc;
        flags[n] = out->flag;
        paths[n] = out->path;
        if (identify(out->path, &ids[n++]) != 0)
            return cli_usage_error("%s %s: its folder cannot be resolved", out->flag, out->path);
        if (out->with_json) {
            snprintf(json[i], sizeof json[i], "%s.json", out->path);
            flags[n] = out->flag;
            paths[n] = json[i];
            if (identify(json[i], &ids[n++]) != 0)
                return cli_usage_error("%s %s: its folder cannot be resolved", out->flag, json[i]);
        }
    }
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < i; ++j)
            if (same(&ids[i], &ids[j]))
                return cli_usage_error("%s %s and %s %s are the same file: give each output "
                                       "its own name",
                                       flags[j], paths[j], flags[i], paths[i]);
    for (int k = 0; k < in->n; ++k) {
        identity src;
        if (identify(in->path[k], &src) != 0)
            continue; /* its reader will say that it does not exist */
        for (int i = 0; i < n; ++i)
            if (same(&ids[i], &src))
                return cli_usage_error("%s %s is the input %s%s%s: no input is ever written over",
                                       flags[i], paths[i], in->flag[k], in->flag[k][0] ? " " : "",
                                       in->path[k]);
    }
    for (int i = 0; i < o->n; ++i) {
        cli_output *out = &o->out[i];
        cls_temp_remove_stale(out->path);
        /* The staged file keeps the output's own name (the density export's
         * JSON names its raw file), in a folder of this run beside it. */
        char *dir = stage_dir(out->path);
        if (!dir)
            return cli_usage_error("%s %s: cannot make a staging folder beside it: %s",
                                   out->flag, out->path, strerror(errno));
        const char *slash = strrchr(out->path, '/');
        const char *base = slash ? slash + 1 : out->path;
        size_t n = strlen(dir) + strlen(base) + 2;
        out->stage = malloc(n);
        if (!out->stage)
            return cli_usage_error("%s %s: out of memory", out->flag, out->path);
        snprintf(out->stage, n, "%s/%s", dir, base);
        doom(out->stage);
        if (out->with_json) {
            char sj[PATH_MAX + 8];
            snprintf(sj, sizeof sj, "%s.json", out->stage);
            doom(sj);
        }
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    int sigs[] = {SIGINT, SIGTERM, SIGHUP};
    for (size_t i = 0; i < sizeof sigs / sizeof sigs[0]; ++i)
        sigaction(sigs[i], &sa, NULL);
    return 0;
}

const char *cli_output_stage(const cli_outputs *o, int i) { return o->out[i].stage; }

static void remove_stage_dirs(void)
{
    for (int i = 0; i < g_nstage_dirs; ++i)
        rmdir(g_stage_dirs[i]);
}

/* Holds off SIGINT, SIGTERM and SIGHUP (the signals the handler takes) until
 * sigprocmask(SIG_SETMASK, old, NULL). */
static void block_signals(sigset_t *old)
{
    sigset_t block;
    sigemptyset(&block);
    sigaddset(&block, SIGINT);
    sigaddset(&block, SIGTERM);
    sigaddset(&block, SIGHUP);
    sigprocmask(SIG_BLOCK, &block, old);
}

/* Renames from -> to; 0, or 1 after the message. */
static int move(const char *flag, const char *from, const char *to)
{
    if (rename(from, to) == 0)
        return 0;
    fprintf(stderr, "clscatter: error: %s %s: cannot rename %s over it: %s\n", flag, to, from,
            strerror(errno));
    return 1;
}

int cli_outputs_commit(cli_outputs *o)
{
    /* No signal between the renames: a run interrupted now ends with all of
     * its outputs (the signal is taken after the last rename) or none. */
    sigset_t old;
    block_signals(&old);
    int rc = 0;
    for (int i = 0; i < o->n && !rc; ++i) {
        cli_output *out = &o->out[i];
        rc = move(out->flag, out->stage, out->path);
        if (!rc && out->with_json) {
            char sj[PATH_MAX + 8], pj[PATH_MAX + 8];
            snprintf(sj, sizeof sj, "%s.json", out->stage);
            snprintf(pj, sizeof pj, "%s.json", out->path);
            rc = move(out->flag, sj, pj);
        }
    }
    cli_outputs_abort(o); /* what is left after a failed rename; frees the names */
    sigprocmask(SIG_SETMASK, &old, NULL);
    return rc;
}

/* Takes path and its temporary name off the signal handler's list (so that
 * a shot's frames, each staged and committed in turn, never fill it). */
static void undoom(const char *path)
{
    sigset_t old;
    block_signals(&old);
    char *t = cls_temp_path(path);
    for (int i = 0; i < g_ndoomed;) {
        if (!strcmp(g_doomed[i], path) || (t && !strcmp(g_doomed[i], t))) {
            free(g_doomed[i]);
            g_doomed[i] = g_doomed[g_ndoomed - 1];
            g_ndoomed = g_ndoomed - 1;
        } else {
            ++i;
        }
    }
    free(t);
    sigprocmask(SIG_SETMASK, &old, NULL);
}

void cli_outputs_abort(cli_outputs *o)
{
    for (int i = 0; i < o->n; ++i) {
        cli_output *out = &o->out[i];
        if (!out->stage)
            continue;
        unlink(out->stage);
        undoom(out->stage);
        if (out->with_json) {
            char sj[PATH_MAX + 8];
            snprintf(sj, sizeof sj, "%s.json", out->stage);
            unlink(sj);
            undoom(sj);
        }
        free(out->stage);
        out->stage = NULL;
    }
    remove_stage_dirs();
}

void cli_outputs_unstage(const cli_outputs *o, char *text, size_t cap)
{
    for (int i = 0; i < o->n; ++i) {
        const cli_output *out = &o->out[i];
        if (!out->stage)
            continue;
        size_t ls = strlen(out->stage), lp = strlen(out->path);
        for (char *at = strstr(text, out->stage); at; at = strstr(at + lp, out->stage)) {
            size_t tail = strlen(at + ls);
            if ((size_t)(at - text) + lp + tail + 1 > cap)
                break;
            memmove(at + lp, at + ls, tail + 1);
            memcpy(at, out->path, lp);
        }
    }
}
