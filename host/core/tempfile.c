/* Every output is written under a temporary name in its own folder and renamed
 * when complete, so that a failed run leaves no half-written file. */
#define _POSIX_C_SOURCE 200809L
#include "core/core.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* "dir/name.ext" -> "dir/.name.tmp<pid>.ext": the same folder so that rename() is
 * atomic, hidden so a half-written file is not mistaken for output, and the real
 * extension last so that tools choosing a format by extension still do. */
char *cls__temp_path(const char *path)
{
    const char *slash = strrchr(path, '/');
    size_t dir_len = slash ? (size_t)(slash - path + 1) : 0;
    const char *base = path + dir_len;
    const char *dot = strrchr(base, '.');
    if (!dot || dot == base)
        dot = base + strlen(base);
    size_t n = strlen(path) + 40;
    char *t = malloc(n);
    if (t)
        snprintf(t, n, "%.*s.%.*s.tmp%ld%s", (int)dir_len, path, (int)(dot - base), base,
                 (long)getpid(), dot);
    return t;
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
