/* Phase tables as CSV: theta_deg, r, g, b rows, read strictly. */
#define _POSIX_C_SOURCE 200809L
#include "io/io.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PI 3.14159265358979323846

void cls__phase_free_csv(cls__phase_csv *t)
{
    free(t->theta);
    free(t->val);
    memset(t, 0, sizeof *t);
}


/* Reads theta_deg, r, g, b rows ('#' comments and one header line allowed);
 * angles must increase from 0 to 180 and values be finite and positive.
 * Closes f. */
static cls_status read_csv(FILE *f, const char *path, cls__phase_csv *t)
{
    char line[512];
    size_t cap = 0, lineno = 0;
    cls_status s = CLS_OK;
    while (fgets(line, sizeof line, f)) {
        ++lineno;
        char *p = line;
        while (*p == ' ' || *p == '\t')
            ++p;
        if (*p == '#' || *p == '\n' || *p == '\r' || !*p)
            continue;
        double v[4];
        char *q = p, *end;
        int k = 0;
        for (; k < 4; ++k) {
            v[k] = strtod(q, &end);
            if (end == q)
                break;
            q = end;
            while (*q == ' ' || *q == '\t' || *q == ',')
                ++q;
        }
        if (k == 0 && t->n == 0)
            continue; /* the header line (theta_deg,r,g,b) before the rows */
        if (k < 4 || !(isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]) && isfinite(v[3])) ||
            v[1] < 0 || v[2] < 0 || v[3] < 0 || v[0] < 0 || v[0] > 180 ||
            (t->n && v[0] <= t->theta[t->n - 1])) {
            s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                          "%s:%zu: expected increasing theta_deg in [0,180] and three "
                          "non-negative values",
                          path, lineno);
            break;
        }
        if (t->n == cap) {
            cap = cap ? 2 * cap : 256;
            double *nt = realloc(t->theta, cap * sizeof *nt);
            double *nv = nt ? realloc(t->val, cap * 3 * sizeof *nv) : NULL;
            if (nt)
                t->theta = nt;
            if (!nv) {
                s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
                break;
            }
            t->val = nv;
        }
        t->theta[t->n] = v[0] * PI / 180.0;
        memcpy(t->val + 3 * t->n, v + 1, 3 * sizeof(double));
        t->n++;
    }
    fclose(f);
    if (s == CLS_OK && (t->n < 2 || t->theta[0] > 1e-9 || fabs(t->theta[t->n - 1] - PI) > 1e-9))
        s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                      "%s: a phase table needs rows from theta 0 to 180 degrees", path);
    if (s != CLS_OK) {
        cls__phase_free_csv(t);
        return s;
    }
    /* Normalise each channel: (1/2) integral of Mie(theta) sin(theta) dtheta = 1,
     * piecewise linear like the lookup. */
    for (int c = 0; c < 3; ++c) {
        double integral = 0.0;
        for (size_t i = 1; i < t->n; ++i) {
            double a = t->theta[i - 1], b = t->theta[i];
            double fa = t->val[3 * (i - 1) + c], fb = t->val[3 * i + c];
            /* exact integral of the linear interpolant times sin over [a, b] */
            double h = b - a, sa = sin(a), sb = sin(b), cb = cos(b);
            /* int_a^b sin = cos a - cos b; int_a^b (x - a)/h sin = (sin b - sin a - h cos b)/h */
            integral += fa * (cos(a) - cb) + (fb - fa) * (sb - sa - h * cb) / h;
        }
        integral *= 0.5;
        if (!(integral > 0.0)) {
            cls__phase_free_csv(t);
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "%s: channel %d integrates to zero",
                             path, c);
        }
        for (size_t i = 0; i < t->n; ++i)
            t->val[3 * i + c] /= integral;
    }
    return CLS_OK;
}

cls_status cls__phase_read_csv(const char *path, cls__phase_csv *t)
{
    memset(t, 0, sizeof *t);
    FILE *f = fopen(path, "r");
    if (!f)
        return cls__fail(CLS_ERROR_IO, "%s: cannot open phase table: %s", path, strerror(errno));
    return read_csv(f, path, t);
}

cls_status cls__phase_parse_csv(const char *text, size_t len, const char *name, cls__phase_csv *t)
{
    memset(t, 0, sizeof *t);
    FILE *f = len ? fmemopen((void *)text, len, "r") : NULL;
    if (!f)
        return cls__fail(CLS_ERROR_IO, "%s: cannot read the phase table", name);
    return read_csv(f, name, t);
}

