/* Phase tables as CSV: theta_deg, r, g, b rows, read strictly.
 *
 * The whole input is taken into memory first (a file: only a regular one, at
 * most CSV_MAX_BYTES), then split into lines at '\n' and parsed; the file and
 * the in-memory form (cls__phase_parse_csv) share the parser, so they accept
 * and refuse the same text. Every line is read whole, whatever its length, and
 * every step of the loop moves on by at least one byte, so no input can make
 * the reader wait or loop: a FIFO or a device is refused before a byte is read
 * (open with O_NONBLOCK, then fstat), and a NUL byte is an error naming its line.
 *
 * The format, and what is refused (docs/input-files.md, "Phase tables (CSV)"):
 *  - '#' lines (comments) and blank lines anywhere, a UTF-8 byte-order mark at
 *    the start, "\r\n" line ends;
 *  - at most one header line, before the first row: 4 comma-separated names,
 *    none empty and none a number (theta_deg,r,g,b);
 *  - rows of exactly 4 numbers separated by commas (spaces or tabs around them
 *    allowed): theta_deg in [0, 180], strictly increasing, from 0 to 180, and
 *    three finite values >= 0; nothing else on the line;
 *  - each channel is normalised to (1/2) int f(theta) sin(theta) dtheta = 1
 *    (piecewise linear, like the lookup), scaled by its largest value first so
 *    that no value near the top of the double range can overflow the integral;
 *    refused when a channel is zero everywhere, or when its largest normalised
 *    value would pass CSV_MAX_PEAK (the kernels' tables are floats). */
#define _POSIX_C_SOURCE 200809L
#include "io/io.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define PI 3.14159265358979323846
/* Larger than any table needs (a row every 1e-4 degree is 72 MB). */
#define CSV_MAX_BYTES ((size_t)256 << 20)
/* The largest normalised value 4 pi p(theta) a channel may reach: the forward
 * peak of a 1 mm droplet at 440 nm is ~1e9; the kernels' cone-averaged tables
 * are floats (FLT_MAX 3.4e38), and the samplers integrate them. */
#define CSV_MAX_PEAK 1e30

void cls__phase_free_csv(cls__phase_csv *t)
{
    free(t->theta);
    free(t->val);
    memset(t, 0, sizeof *t);
}

static int is_blank(char c) { return c == ' ' || c == '\t'; }

/* A field for messages: at most cap - 4 characters, then "...". */
static void clip(const char *s, size_t len, char *out, size_t cap)
{
    size_t n = len < cap - 4 ? len : cap - 4;
    memcpy(out, s, n);
    if (n < len)
        memcpy(out + n, "...", 4);
    else
        out[n] = '\0';
}

/* One row or header line (without its line end; no NUL inside), split at
 * commas: fields, the count on the line (5 = more than 4); numeric, how many
 * leading fields are a number with nothing but blanks around it; v, those
 * numbers; bad_field (1-based; 0 = none), bad_at and bad_len, the first field
 * that is not; numbers and empty, the counts of such fields among the first 4. */
typedef struct row_parse {
    int fields, numeric;
    int numbers, empty; /* fields (of the first 4) that are a number, that are empty */
    double v[4];
    int bad_field;
    const char *bad_at;
    size_t bad_len;
} row_parse;

static void parse_row(const char *p, const char *end, row_parse *r)
{
    memset(r, 0, sizeof *r);
    int all_numeric = 1;
    for (;;) {
        const char *comma = memchr(p, ',', (size_t)(end - p));
        const char *fe = comma ? comma : end;
        r->fields++;
        if (r->fields <= 4) {
            const char *a = p;
            while (a < fe && is_blank(*a))
                ++a;
            const char *b = fe;
            while (b > a && is_blank(b[-1]))
                --b;
            /* strtod needs a terminated string; fields are short, and a long one
             * is not a number anyway */
            char buf[128];
            size_t len = (size_t)(b - a);
            int ok = 0;
            if (len > 0 && len < sizeof buf) {
                memcpy(buf, a, len);
                buf[len] = '\0';
                char *e;
                double x = strtod(buf, &e);
                ok = e == buf + len; /* nothing after the number */
                if (ok)
                    r->v[r->fields - 1] = x;
            }
            r->numbers += ok;
            r->empty += len == 0;
            if (ok && all_numeric)
                r->numeric++;
            else if (all_numeric) {
                all_numeric = 0;
                r->bad_field = r->fields;
                r->bad_at = a;
                r->bad_len = len;
            }
        }
        if (!comma)
            break;
        if (r->fields == 5)
            break;
        p = comma + 1;
    }
}

/* The exact integral of the linear interpolant times sin theta over [a, a + h],
 * as m0 = int sin and m1 = int (x - a)/h sin, without the cancellation of
 * cos a - cos b and sin b - sin a - h cos b in short intervals (near the poles
 * those are the whole integral of a narrow peak):
 *   m0 = 2 sin(a + h/2) sin(h/2),
 *   m1 = (sin a (h sin h + cos h - 1) + cos a (sin h - h cos h)) / h,
 * the two brackets by their series below h = 0.5. */
static void sin_moments(double a, double h, double *m0, double *m1)
{
    *m0 = 2.0 * sin(a + 0.5 * h) * sin(0.5 * h);
    double p = 0.0, q = 0.0;
    if (h < 0.5) {
        /* p = sum_k (-1)^(k+1) (2k-1) h^2k / (2k)!, q = sum_k (-1)^(k+1) 2k h^(2k+1) / (2k+1)!;
         * 10 terms leave < 1e-22 of either */
        double pw = h * h, f = 2.0; /* h^2k and (2k)! */
        for (int k = 1; k <= 10; ++k) {
            double sg = k & 1 ? 1.0 : -1.0;
            p += sg * (2 * k - 1) * pw / f;
            q += sg * (2 * k) * pw * h / (f * (2 * k + 1));
            pw *= h * h;
            f *= (2.0 * k + 1) * (2.0 * k + 2);
        }
    } else {
        p = h * sin(h) + cos(h) - 1.0;
        q = sin(h) - h * cos(h);
    }
    *m1 = (sin(a) * p + cos(a) * q) / h;
}

/* Parses text[0..len) into t (theta in radians); name for messages. */
static cls_status parse(const char *text, size_t len, const char *name, cls__phase_csv *t)
{
    memset(t, 0, sizeof *t);
    size_t cap = 0, lineno = 0, prev_line = 0, header_line = 0;
    double prev_deg = 0.0;
    const char *p = text, *end = text + len;
    if (len >= 3 && !memcmp(p, "\xEF\xBB\xBF", 3))
        p += 3; /* a UTF-8 byte-order mark */
    cls_status s = CLS_OK;
    char show[64];
    while (p < end && s == CLS_OK) {
        ++lineno;
        const char *nl = memchr(p, '\n', (size_t)(end - p));
        const char *le = nl ? nl : end, *next = nl ? nl + 1 : end;
        if (memchr(p, '\0', (size_t)(le - p))) {
            s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                          "%s:%zu: a NUL byte: a phase table is text (theta_deg,r,g,b rows)",
                          name, lineno);
            break;
        }
        if (le > p && le[-1] == '\r')
            --le;
        const char *q = p;
        p = next;
        while (q < le && is_blank(*q))
            ++q;
        if (q == le || *q == '#')
            continue; /* a blank line or a comment */
        row_parse r;
        parse_row(q, le, &r);
        if (r.numeric == 0 && t->n == 0 && !header_line) {
            if (r.fields != 4 || r.numbers || r.empty) {
                s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                              "%s:%zu: not a row of 4 comma-separated numbers, nor a header of 4 "
                              "comma-separated names (theta_deg,r,g,b)",
                              name, lineno);
                break;
            }
            header_line = lineno; /* the header line (theta_deg,r,g,b) before the rows */
            continue;
        }
        if (r.fields > 4) {
            s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                          "%s:%zu: more than 4 columns (a row is theta_deg,r,g,b)", name, lineno);
            break;
        }
        if (r.numeric < 4) {
            if (r.bad_field && r.bad_field <= r.fields) {
                clip(r.bad_at, r.bad_len, show, sizeof show);
                if (r.numeric == 0 && t->n == 0)
                    s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                                  "%s:%zu: a second header line (line %zu is one; a row is 4 "
                                  "numbers theta_deg,r,g,b)",
                                  name, lineno, header_line);
                else if (r.bad_len == 0)
                    s = cls__fail(CLS_ERROR_INVALID_ARGUMENT, "%s:%zu: column %d is empty",
                                  name, lineno, r.bad_field);
                else
                    s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                                  "%s:%zu: column %d \"%s\" is not a number (nothing may follow "
                                  "a value but a comma)",
                                  name, lineno, r.bad_field, show);
            } else {
                s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                              "%s:%zu: %d columns; a row is 4 numbers theta_deg,r,g,b", name,
                              lineno, r.fields);
            }
            break;
        }
        const double *v = r.v;
        if (!(isfinite(v[0]) && v[0] >= 0.0 && v[0] <= 180.0)) {
            s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                          "%s:%zu: theta_deg %g outside [0, 180]", name, lineno, v[0]);
            break;
        }
        int bad = 0;
        for (int c = 1; c < 4 && !bad; ++c)
            if (!(isfinite(v[c]) && v[c] >= 0.0)) {
                s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                              "%s:%zu: value %g in column %d: values must be finite and >= 0",
                              name, lineno, v[c], c + 1);
                bad = 1;
            }
        if (bad)
            break;
        double rad = v[0] * PI / 180.0;
        if (t->n && v[0] == prev_deg) {
            s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                          "%s:%zu: duplicate angle: theta_deg %.17g, as on line %zu (angles "
                          "must increase strictly)",
                          name, lineno, v[0], prev_line);
            break;
        }
        if (t->n && v[0] < prev_deg) {
            s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                          "%s:%zu: theta_deg %.17g after %.17g on line %zu: angles must increase "
                          "strictly",
                          name, lineno, v[0], prev_deg, prev_line);
            break;
        }
        if (t->n && !(rad > t->theta[t->n - 1])) {
            s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                          "%s:%zu: theta_deg %.17g is the same angle in radians as %.17g on line "
                          "%zu: angles must increase strictly",
                          name, lineno, v[0], prev_deg, prev_line);
            break;
        }
        if (t->n == cap) {
            cap = cap ? 2 * cap : 256;
            double *nt = realloc(t->theta, cap * sizeof *nt);
            if (nt)
                t->theta = nt;
            double *nv = nt ? realloc(t->val, cap * 3 * sizeof *nv) : NULL;
            if (!nv) {
                s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", name);
                break;
            }
            t->val = nv;
        }
        t->theta[t->n] = rad;
        memcpy(t->val + 3 * t->n, v + 1, 3 * sizeof(double));
        t->n++;
        prev_deg = v[0];
        prev_line = lineno;
    }
    if (s == CLS_OK && (t->n < 2 || t->theta[0] > 1e-9 || fabs(t->theta[t->n - 1] - PI) > 1e-9))
        s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                      "%s: a phase table needs rows from theta 0 to 180 degrees (%zu rows%s)",
                      name, t->n, t->n ? "" : " found");
    if (s != CLS_OK) {
        cls__phase_free_csv(t);
        return s;
    }
    /* Normalise each channel: (1/2) integral of f(theta) sin(theta) dtheta = 1,
     * piecewise linear like the lookup. The values are divided by their largest
     * first, so the integral is at most 1 and cannot overflow. */
    static const char chan[3] = {'r', 'g', 'b'};
    for (int c = 0; c < 3; ++c) {
        double peak = 0.0;
        for (size_t i = 0; i < t->n; ++i)
            peak = fmax(peak, t->val[3 * i + c]);
        if (!(peak > 0.0)) {
            cls__phase_free_csv(t);
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "%s: channel %c (column %d) integrates to zero: every value is 0",
                             name, chan[c], c + 2);
        }
        double integral = 0.0;
        for (size_t i = 1; i < t->n; ++i) {
            double a = t->theta[i - 1], h = t->theta[i] - a, m0, m1;
            double fa = t->val[3 * (i - 1) + c] / peak, fb = t->val[3 * i + c] / peak;
            sin_moments(a, h, &m0, &m1);
            integral += fa * m0 + (fb - fa) * m1;
        }
        integral *= 0.5;
        /* the largest normalised value is 1 / integral */
        if (!(integral * CSV_MAX_PEAK > 1.0)) {
            cls__phase_free_csv(t);
            if (!(integral > 0.0))
                return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                                 "%s: channel %c (column %d) integrates to zero: its non-zero "
                                 "values cover no solid angle",
                                 name, chan[c], c + 2);
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "%s: channel %c (column %d): its largest value is %.3g times its "
                             "mean over the sphere, more than %g (the kernels' tables are floats)",
                             name, chan[c], c + 2, 1.0 / integral, CSV_MAX_PEAK);
        }
        for (size_t i = 0; i < t->n; ++i)
            t->val[3 * i + c] = t->val[3 * i + c] / peak / integral;
    }
    return CLS_OK;
}

cls_status cls__phase_read_csv(const char *path, cls__phase_csv *t)
{
    memset(t, 0, sizeof *t);
    int fd;
    long long file_size;
    cls_status so = cls__open_regular(path, "phase table", &fd, &file_size);
    if (so != CLS_OK)
        return so;
    if ((unsigned long long)file_size > CSV_MAX_BYTES) {
        close(fd);
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "%s: %lld bytes: larger than a phase table can be (%zu MiB)", path,
                         file_size, CSV_MAX_BYTES >> 20);
    }
    size_t size = (size_t)file_size, got = 0;
    char *buf = malloc(size ? size : 1);
    if (!buf) {
        close(fd);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
    }
    /* Never more than fstat said: a file that grows meanwhile is read as it was. */
    while (got < size) {
        ssize_t r = read(fd, buf + got, size - got);
        if (r < 0 && errno == EINTR)
            continue;
        if (r < 0) {
            int e = errno;
            free(buf);
            close(fd);
            return cls__fail(CLS_ERROR_IO, "%s: cannot read phase table: %s", path, strerror(e));
        }
        if (r == 0)
            break; /* truncated meanwhile */
        got += (size_t)r;
    }
    close(fd);
    cls_status s = parse(buf, got, path, t);
    free(buf);
    return s;
}

cls_status cls__phase_parse_csv(const char *text, size_t len, const char *name, cls__phase_csv *t)
{
    memset(t, 0, sizeof *t);
    if (!text && len)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "%s: no text", name);
    return parse(text ? text : "", len, name, t);
}
