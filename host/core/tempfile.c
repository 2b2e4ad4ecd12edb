/* Every output is written under a temporary name in its own folder and renamed
 * when complete, so that a failed run leaves no half-written file. */
#define _POSIX_C_SOURCE 200809L
#define _DEFAULT_SOURCE
#include "core/core.h"

#include <dirent.h>
#include <errno.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* The longest file name most file systems take (NAME_MAX on Linux). */
#define CLS__NAME_MAX 255

/* FNV-1a of s: tells apart long names cut to the same prefix. */
static uint32_t name_hash(const char *s)
{
    uint32_t h = 2166136261u;
    for (; *s; ++s)
        h = (h ^ (unsigned char)*s) * 16777619u;
    return h;
}

/* "dir/name.ext" -> "dir/.cls-<pid>-name.ext": the same folder so that rename()
 * is atomic, hidden so a half-written file is not mistaken for output, the
 * writer's pid so that a later run can tell a dead run's leftovers
 * (cls_temp_remove_stale), and the real extension last so that tools choosing a
 * format by extension still do. A name that would pass NAME_MAX (255 bytes)
 * keeps the start of its stem and the extension, with a hash of the whole
 * name: "dir/.cls-<pid>-<hash>-<stem start>.ext". */
char *cls__temp_path(const char *path)
{
    const char *slash = strrchr(path, '/');
    size_t dir_len = slash ? (size_t)(slash - path + 1) : 0;
    const char *base = path + dir_len;
    const char *dot = strrchr(base, '.');
    if (!dot || dot == base)
        dot = base + strlen(base);
    size_t stem = (size_t)(dot - base), ext = strlen(dot);
    char prefix[64];
    int np = snprintf(prefix, sizeof prefix, ".cls-%ld-", (long)getpid());
    if ((size_t)np + stem + ext > CLS__NAME_MAX) {
        np += snprintf(prefix + np, sizeof prefix - (size_t)np, "%08x-", (unsigned)name_hash(base));
        size_t room = CLS__NAME_MAX > (size_t)np + ext ? CLS__NAME_MAX - (size_t)np - ext : 0;
        if (stem > room)
            stem = room;
    }
    size_t n = dir_len + (size_t)np + stem + ext + 1;
    char *t = malloc(n);
    if (t)
        snprintf(t, n, "%.*s%s%.*s%s", (int)dir_len, path, prefix, (int)stem, base, dot);
    return t;
}

char *cls_temp_path(const char *path)
{
    return path && *path ? cls__temp_path(path) : NULL;
}

/* The pid of a temporary name ".cls-<pid>-...", or 0 when it is not one. */
static long temp_pid(const char *name)
{
    if (strncmp(name, ".cls-", 5) != 0)
        return 0;
    char *end;
    long pid = strtol(name + 5, &end, 10);
    return end != name + 5 && *end == '-' && pid > 0 ? pid : 0;
}

/* Removes the regular files of folder dir and then dir (one level: a staging
 * folder holds files only); returns how many it removed. */
static int remove_folder(const char *dir)
{
    DIR *d = opendir(dir);
    if (!d)
        return 0;
    int removed = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        char full[8192];
        snprintf(full, sizeof full, "%s/%s", dir, e->d_name);
        struct stat st; /* regular files only: never "." or ".." */
        if (lstat(full, &st) == 0 && S_ISREG(st.st_mode) && unlink(full) == 0)
            ++removed;
    }
    closedir(d);
    return removed + (rmdir(dir) == 0);
}

int cls_temp_remove_stale(const char *path)
{
    if (!path || !*path)
        return 0;
    const char *slash = strrchr(path, '/');
    size_t dir_len = slash ? (size_t)(slash - path + 1) : 0;
    char dir[4096];
    if (dir_len >= sizeof dir)
        return 0;
    snprintf(dir, sizeof dir, "%.*s", (int)(dir_len ? dir_len : 2), dir_len ? path : "./");
    DIR *d = opendir(dir);
    if (!d)
        return 0;
    int removed = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        long pid = temp_pid(e->d_name);
        /* kill(pid, 0) fails with ESRCH only when no such process exists */
        if (pid == 0 || pid == (long)getpid() || kill((pid_t)pid, 0) == 0 || errno != ESRCH)
            continue;
        char full[4096 + 256];
        snprintf(full, sizeof full, "%s%s", dir, e->d_name);
        struct stat st;
        if (lstat(full, &st) != 0)
            continue;
        if (S_ISREG(st.st_mode) && unlink(full) == 0)
            ++removed;
        else if (S_ISDIR(st.st_mode)) /* a staging folder: its files, then itself */
            removed += remove_folder(full);
    }
    closedir(d);
    return removed;
}

/* Closes f (fopen'ed on the temporary name tmp, ok = every write succeeded)
 * and commits it over path, or removes it and fails naming `what`. */
cls_status cls__finish_temp(FILE *f, int ok, char *tmp, const char *path, const char *what)
{
    int e = errno;
    if (ferror(f))
        ok = 0;
    if (fclose(f) != 0) {
        e = errno;
        ok = 0;
    }
    if (ok)
        return cls__commit_temp(tmp, path);
    remove(tmp);
    cls_status s = cls__fail(CLS_ERROR_IO, "%s: writing %s failed: %s", what, tmp, strerror(e));
    free(tmp);
    return s;
}

cls_status cls__commit_temp(char *tmp, const char *path)
{
    cls_status s = CLS_OK;
    if (rename(tmp, path) != 0) {
        int e = errno;
        remove(tmp);
        s = cls__fail(CLS_ERROR_IO, "%s: cannot rename %s over it: %s", path, tmp, strerror(e));
    }
    free(tmp);
    return s;
}
