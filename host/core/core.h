/* The bottom layer of the library, used by every other: the error record
 * behind cls_last_error(), the clock, small string helpers and the temporary
 * name every output is written under. Private: never installed. */
#ifndef CLS_CORE_H
#define CLS_CORE_H

#include "clscatter.h"
#include <stdarg.h>
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Records a formatted message for cls_last_error() and returns s. Messages name
 * what the caller gave by the option struct's field ("spp: 0 must be >= 1"), so
 * that a front end can say which of its own options that was. */
cls_status cls__fail(cls_status s, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
void cls__clear_error(void);

/* ---- small helpers (core/util.c) */
double cls__now(void);                 /* monotonic seconds */
int cls__ends_with_ci(const char *s, const char *suffix);
int cls__finite3(const double v[3]);   /* all three finite */

/* ---- outputs (core/tempfile.c) */
/* "dir/name.ext" -> "dir/.name.tmp<pid>.ext" (malloc'd; NULL when out of memory):
 * outputs are written there and renamed, so a failure leaves no half file. */
char *cls__temp_path(const char *path);
/* Renames the finished temporary file tmp (from cls__temp_path) over path, or
 * removes it when that fails; frees tmp either way. */
cls_status cls__commit_temp(char *tmp, const char *path);
/* Closes f, then commits tmp when ok and the close succeeded, else removes it;
 * `what` names the output in the message. */
cls_status cls__finish_temp(FILE *f, int ok, char *tmp, const char *path, const char *what);

#ifdef __cplusplus
}
#endif
#endif
