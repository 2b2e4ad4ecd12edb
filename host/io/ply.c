/* Point sets as PLY: the library's own binary little-endian layout (all fields,
 * solve metadata in comments), and plain point clouds from other tools. The reader
 * treats every byte as hostile: any inconsistency is an error naming the file, and
 * every value must lie where the solver could have put it (docs/input-files.md,
 * "PLY point files", lists each check). */
#define _POSIX_C_SOURCE 200809L
#include "io/io.h"
#include "cls_shared.h" /* CLS_KEY_AXIS, CLS_LIGHT_MAX */
#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* The range of a spacing the float kernels can use (h^3 inside float range), as
 * cls_points_from_arrays. */
#define PLY_SPACING_MIN 1e-11
#define PLY_SPACING_MAX 1e11
/* The origin's distance from 0 in spacings: at 1e10, a double still resolves a
 * position near the origin to 2e-6 of a spacing (the render adds camera offsets
 * to it in double). */
#define PLY_ORIGIN_SPACINGS 1e10
/* The largest optical thickness sigma_e x the cloud's size: 1e6 is opaque many
 * times over (exp(-745) already underflows a double), and with the spacing of at
 * least 1e-11 it keeps sigma_e below 1e17, so that sigma_e times light of up to
 * CLS_LIGHT_MAX stays inside float range in the kernels' sums. */
#define PLY_TAU_MAX 1e6
/* How far |l| may stray from 1: the solver normalises l in float (error ~1e-7). */
#define PLY_UNIT_TOL 1e-3
enum { F_X, F_Y, F_Z, F_LX, F_LY, F_LZ, F_CI_R, F_CI_G, F_CI_B, F_CO_R, F_CO_G, F_CO_B,
       F_CD_R, F_CD_G, F_CD_B, F_R, F_D, F_SDF,
       /* the two lobes of the scattered light (cls_points_view co1 .. r2) */
       F_CO1_R, F_CO1_G, F_CO1_B, F_L1X, F_L1Y, F_L1Z, F_R1, F_CO2_R, F_CO2_G, F_CO2_B, F_L2X,
       F_L2Y, F_L2Z, F_R2, F_COUNT };
/* Property names in the order the writer stores them. */
static const char *const k_field[F_COUNT] = {
    "x",     "y",     "z",     "lx",  "ly",  "lz",  "ci_r",  "ci_g",  "ci_b",  "co_r",
    "co_g",  "co_b",  "cd_r",  "cd_g", "cd_b", "r",  "d",     "sdf",   "co1_r", "co1_g",
    "co1_b", "l1x",   "l1y",   "l1z", "r1",  "co2_r", "co2_g", "co2_b", "l2x",  "l2y",
    "l2z",   "r2"};

/* Where field f of point i lives: base[f][stride[f] * i]; NULL for a field
 * the points do not have (sdf, the lobes). */
static void field_layout(const cls_points *p, float *base[F_COUNT], size_t stride[F_COUNT])
{
    float *a3[5] = {p->p, p->l, p->ci, p->co, p->cd};
    for (int f = 0; f < 15; f++) {
        base[f] = a3[f / 3] + f % 3;
        stride[f] = 3;
    }
    base[F_R] = p->r;
    base[F_D] = p->d;
    base[F_SDF] = p->sdf; /* the density field's distances; NULL: none */
    stride[F_R] = stride[F_D] = stride[F_SDF] = 1;
    float *lobe[6] = {p->co1, p->l1, p->r1, p->co2, p->l2, p->r2};
    for (int f = F_CO1_R; f < F_COUNT; f++) {
        int k = f - F_CO1_R, a = k / 7 * 3 + (k % 7 < 3 ? 0 : k % 7 < 6 ? 1 : 2);
        int c = k % 7 < 3 ? k % 7 : k % 7 < 6 ? k % 7 - 3 : 0;
        base[f] = lobe[a] ? lobe[a] + c : NULL;
        stride[f] = a % 3 == 2 ? 1 : 3;
    }
}

/* The lobes' fields, all or none (cls_points.co1 .. r2). */
static int is_lobe_field(int f) { return f >= F_CO1_R && f < F_COUNT; }

/* ------------------------------------------------------------------ writer */

static void put_f32le(unsigned char *b, float v)
{
    uint32_t u;
    memcpy(&u, &v, 4);
    b[0] = (unsigned char)u;
    b[1] = (unsigned char)(u >> 8);
    b[2] = (unsigned char)(u >> 16);
    b[3] = (unsigned char)(u >> 24);
}

cls_status cls_points_write_ply(const cls_points *pts, const char *path)
{
    if (!pts || !path || !*path)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_points_write_ply: %s is NULL or empty",
                         pts ? "path" : "points");
    enum { CHUNK = 4096, VBYTES = F_COUNT * 4 };
    /* The density field (cls_points.sdf, .shell, .field) travels with the
     * points: a vertex property sdf, its settings in 'comment field' and the
     * outside nodes next to the cloud as the element 'shell'. The two lobes
     * of the light, where the points have them, follow as properties. */
    float *base[F_COUNT];
    size_t stride[F_COUNT];
    field_layout(pts, base, stride);
    int field[F_COUNT], nf = 0;
    for (int k = 0; k < F_COUNT; k++)
        if (base[k])
            field[nf++] = k;
    char *tmp = cls__temp_path(path);
    unsigned char *buf = malloc((size_t)CHUNK * VBYTES);
    if (!tmp || !buf) {
        free(tmp);
        free(buf);
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
    }
    FILE *f = fopen(tmp, "wb");
    if (!f) {
        int e = errno;
        cls_status s = cls__fail(CLS_ERROR_IO, "%s: cannot create %s: %s", path, tmp,
                                 strerror(e));
        free(tmp);
        free(buf);
        return s;
    }
    char phase[1100];
    cls__phase_format(&pts->phase, phase, sizeof phase);
    fprintf(f,
            "ply\nformat binary_little_endian 1.0\ncomment clscatter 1\n"
            "comment origin %.17g %.17g %.17g\ncomment spacing %.17g\ncomment sigma_e %.17g\n"
            "comment iteration %d\ncomment solved %d\ncomment sun_dir %.17g %.17g %.17g\n"
            "comment phase %s\ncomment values are per unit white sun\n",
            pts->origin[0], pts->origin[1], pts->origin[2], pts->spacing, pts->sigma_e,
            pts->iteration, pts->solved ? 1 : 0, pts->sun_dir[0], pts->sun_dir[1],
            pts->sun_dir[2], phase);
    /* the scene's extent that sigma_e_rel is relative to (cls__points_extent) */
    if (pts->extent > 0)
        fprintf(f, "comment extent %.17g\n", pts->extent);
    if (pts->sdf)
        fprintf(f, "comment field %.17g %.17g %.17g %.17g %u %.17g\n", pts->field.dens,
                pts->field.noise, pts->field.nscale, pts->field.edge, pts->field.seed,
                pts->field.quality > 0 ? pts->field.quality : 1.0);
    fprintf(f, "element vertex %zu\n", pts->n);
    for (int k = 0; k < nf; k++)
        fprintf(f, "property float %s\n", k_field[field[k]]);
    if (pts->sdf)
        fprintf(f, "element shell %zu\nproperty float x\nproperty float y\nproperty float z\n"
                   "property float sdf\n",
                pts->nshell);
    fputs("end_header\n", f);

    int ok = 1;
    for (size_t i0 = 0; i0 < pts->n && ok; i0 += CHUNK) {
        size_t m = pts->n - i0 < CHUNK ? pts->n - i0 : CHUNK;
        unsigned char *b = buf;
        for (size_t i = i0; i < i0 + m; i++)
            for (int k = 0; k < nf; k++, b += 4)
                put_f32le(b, base[field[k]][stride[field[k]] * i]);
        ok = fwrite(buf, (size_t)nf * 4, m, f) == m;
    }
    for (size_t i0 = 0; pts->sdf && i0 < pts->nshell && ok; i0 += CHUNK) {
        size_t m = pts->nshell - i0 < CHUNK ? pts->nshell - i0 : CHUNK;
        for (size_t i = 0; i < 4 * m; i++)
            put_f32le(buf + 4 * i, pts->shell[4 * i0 + i]);
        ok = fwrite(buf, 16, m, f) == m;
    }
    free(buf);
    return cls__finish_temp(f, ok, tmp, path, path);
}

/* ------------------------------------------------------------------ reader */

enum { T_I8, T_U8, T_I16, T_U16, T_I32, T_U32, T_F32, T_F64, T_COUNT };
static const struct {
    const char *name, *alias;
    int size;
} k_type[T_COUNT] = {{"char", "int8", 1},    {"uchar", "uint8", 1},  {"short", "int16", 2},
                     {"ushort", "uint16", 2}, {"int", "int32", 4},    {"uint", "uint32", 4},
                     {"float", "float32", 4}, {"double", "float64", 8}};

enum { FMT_NONE, FMT_ASCII, FMT_LE, FMT_BE };
enum { MAX_PROPS = 64, MAX_LINE = 4096, MAX_HEADER_LINES = 100000 };

typedef struct ply_header {
    int format;
    int any_element, in_vertex, have_vertex, is_cls;
    /* the density field: 'comment field', and the element 'shell' (x y z sdf
     * floats) when it directly follows the vertices */
    int have_spec, in_shell, shell_props, shell_ok;
    cls__field_spec spec;
    size_t nshell;
    size_t n, stride;
    int nprop, ptype[MAX_PROPS], pfield[MAX_PROPS]; /* pfield: F_* or -1 (ignored) */
    const char *pname[MAX_PROPS];                    /* the file's name of a field */
    int have_field[F_COUNT];
    int have_origin, have_spacing, iteration, solved;
    double origin[3], spacing, sigma_e, sun_dir[3], extent;
    char phase_spec[1100];
} ply_header;

/* Opens path as a stream, refusing anything but a regular file (io/files.c). */
static cls_status open_regular(const char *path, FILE **out, long long *size)
{
    *out = NULL;
    int fd;
    cls_status s = cls__open_regular(path, NULL, &fd, size);
    if (s != CLS_OK)
        return s;
    FILE *f = fdopen(fd, "rb");
    if (!f) {
        int e = errno;
        close(fd);
        return cls__fail(CLS_ERROR_IO, "%s: cannot open: %s", path, strerror(e));
    }
    *out = f;
    return CLS_OK;
}

/* One header line without its newline (nor a trailing '\r'). Returns the length,
 * -1 at end of file, -2 when too long or binary (a NUL byte). */
static long read_line(FILE *f, char *buf, size_t cap)
{
    size_t n = 0;
    int c;
    while ((c = getc(f)) != EOF && c != '\n') {
        if (c == 0 || n + 1 >= cap)
            return -2;
        buf[n++] = (char)c;
    }
    if (c == EOF) /* a header line always ends in a newline: this one was cut off */
        return -1;
    if (n && buf[n - 1] == '\r')
        n--;
    buf[n] = '\0';
    return (long)n;
}

/* Splits s in place at whitespace; returns the number of tokens (max + 1 = too many). */
static int split(char *s, char **tok, int max)
{
    int n = 0;
    for (;;) {
        while (isspace((unsigned char)*s))
            s++;
        if (!*s)
            return n;
        if (n == max)
            return max + 1;
        tok[n++] = s;
        while (*s && !isspace((unsigned char)*s))
            s++;
        if (*s)
            *s++ = '\0';
    }
}

/* Exactly n finite numbers and nothing else. */
static int parse_nums(const char *s, double *v, int n)
{
    for (int k = 0; k < n; k++) {
        char *e;
        v[k] = strtod(s, &e);
        if (e == s || !isfinite(v[k]) || (*e && !isspace((unsigned char)*e)))
            return -1;
        s = e;
    }
    while (isspace((unsigned char)*s))
        s++;
    return *s ? -1 : 0;
}

/* "KEY rest": returns rest when s starts with the word KEY, else NULL. */
static const char *word(const char *s, const char *key)
{
    size_t n = strlen(key);
    if (strncmp(s, key, n) != 0 || (s[n] && !isspace((unsigned char)s[n])))
        return NULL;
    return s + n;
}

static cls_status parse_comment(ply_header *h, const char *s, const char *path)
{
    while (isspace((unsigned char)*s))
        s++;
    const char *a;
    double v[3];
    if ((a = word(s, "field"))) {
        double fv[4], q = 1.0;
        unsigned seed;
        int used = 0, qused = 0;
        int ok = sscanf(a, "%lf %lf %lf %lf %u%n", &fv[0], &fv[1], &fv[2], &fv[3], &seed, &used) == 5;
        /* the quality, optional (files before it have none: 1) */
        if (ok && sscanf(a + used, " %lf%n", &q, &qused) == 1) {
            ok = q >= CLS_QUALITY_MIN && q <= 1000.0;
            used += qused;
        }
        while (ok && isspace((unsigned char)a[used]))
            used++;
        if (!ok || a[used] != '\0' || !(fv[0] > 0 && fv[0] <= 1) || !(fv[1] >= 0 && fv[1] <= 1) ||
            !(fv[2] > 0) || !isfinite(fv[2]) || !(fv[3] >= 0) || !isfinite(fv[3]))
            return cls__fail(CLS_ERROR_IO,
                             "%s: malformed 'comment field' (need density in (0,1], noise in "
                             "[0,1], a noise scale > 0, an edge >= 0, a seed and optionally a "
                             "quality in [%g, 1000])",
                             path, CLS_QUALITY_MIN);
        h->spec = (cls__field_spec){fv[0], fv[1], fv[2], fv[3], seed, q};
        h->have_spec = 1;
        return CLS_OK;
    }
    if ((a = word(s, "clscatter"))) {
        if (parse_nums(a, v, 1) || v[0] < 1)
            return cls__fail(CLS_ERROR_IO, "%s: malformed 'comment clscatter' line", path);
        if (v[0] != 1)
            return cls__fail(CLS_ERROR_UNSUPPORTED, "%s: clscatter PLY version %g (this is 1)",
                             path, v[0]);
        h->is_cls = 1;
    } else if ((a = word(s, "origin")) || (a = word(s, "sun_dir"))) {
        int origin = s[0] == 'o';
        if (parse_nums(a, v, 3))
            return cls__fail(CLS_ERROR_IO, "%s: malformed 'comment %s' (need 3 finite numbers)",
                             path, origin ? "origin" : "sun_dir");
        memcpy(origin ? h->origin : h->sun_dir, v, sizeof v);
        if (origin)
            h->have_origin = 1;
    } else if ((a = word(s, "spacing"))) {
        if (parse_nums(a, v, 1) || !(v[0] > 0))
            return cls__fail(CLS_ERROR_IO, "%s: malformed 'comment spacing' (need a number > 0)",
                             path);
        h->spacing = v[0];
        h->have_spacing = 1;
    } else if ((a = word(s, "extent"))) {
        if (parse_nums(a, v, 1) || !(v[0] > 0))
            return cls__fail(CLS_ERROR_IO, "%s: malformed 'comment extent' (need a number > 0)",
                             path);
        h->extent = v[0];
    } else if ((a = word(s, "sigma_e"))) {
        if (parse_nums(a, v, 1) || v[0] < 0)
            return cls__fail(CLS_ERROR_IO, "%s: malformed 'comment sigma_e' (need a number >= 0)",
                             path);
        h->sigma_e = v[0];
    } else if ((a = word(s, "iteration"))) {
        if (parse_nums(a, v, 1) || (v[0] != CLS_ITER_DEFAULT && v[0] != CLS_ITER_ORDERS &&
                                    v[0] != CLS_ITER_THESIS))
            return cls__fail(CLS_ERROR_IO, "%s: malformed 'comment iteration' (need 0, 1 or 2)",
                             path);
        h->iteration = (int)v[0];
    } else if ((a = word(s, "phase"))) {
        while (isspace((unsigned char)*a))
            a++;
        if (strcmp(a, "default") != 0) {
            cls_phase ph;
            if (cls_phase_parse(a, &ph) != CLS_OK)
                return cls__fail(CLS_ERROR_IO, "%s: malformed 'comment phase': %s", path,
                                 cls_last_error());
            /* Kept whole or not at all: a cut path could name another file. */
            if (strlen(a) >= sizeof h->phase_spec ||
                (ph.kind == CLS_PHASE_TABLE &&
                 strlen(ph.path) >= sizeof ((cls_points *)0)->phase_path))
                return cls__fail(CLS_ERROR_UNSUPPORTED, "%s: 'comment phase' is too long", path);
            /* The render reads the table: a FIFO or a device there would block or
             * never end. A missing table is reported when it is read (a render
             * with another --phase does not read it). */
            struct stat ts;
            if (ph.kind == CLS_PHASE_TABLE && stat(ph.path, &ts) == 0 && !S_ISREG(ts.st_mode))
                return cls__fail(CLS_ERROR_IO,
                                 "%s: 'comment phase table:%s': %s: not a regular file%s", path,
                                 ph.path, ph.path, cls__file_kind(ts.st_mode));
            snprintf(h->phase_spec, sizeof h->phase_spec, "%s", a);
        }
    } else if ((a = word(s, "solved"))) {
        if (parse_nums(a, v, 1) || (v[0] != 0 && v[0] != 1))
            return cls__fail(CLS_ERROR_IO, "%s: malformed 'comment solved' (need 0 or 1)", path);
        h->solved = (int)v[0];
    }
    return CLS_OK; /* other comments are free text */
}

static int parse_count(const char *s, size_t *out)
{
    if (!isdigit((unsigned char)*s))
        return -1;
    errno = 0;
    char *e;
    unsigned long long v = strtoull(s, &e, 10);
    if (*e || errno == ERANGE || v > SIZE_MAX)
        return -1;
    *out = (size_t)v;
    return 0;
}

static cls_status parse_property(ply_header *h, char **tok, int nt, const char *path)
{
    if (nt >= 2 && strcmp(tok[1], "list") == 0)
        return cls__fail(CLS_ERROR_UNSUPPORTED,
                         "%s: vertex property list '%s' is not supported (scalars only)", path,
                         nt >= 5 ? tok[4] : "?");
    if (nt != 3)
        return cls__fail(CLS_ERROR_IO, "%s: malformed vertex property line", path);
    int t = 0;
    while (t < T_COUNT && strcmp(tok[1], k_type[t].name) && strcmp(tok[1], k_type[t].alias))
        t++;
    if (t == T_COUNT)
        return cls__fail(CLS_ERROR_IO, "%s: vertex property '%s' has unknown type '%.32s'", path,
                         tok[2], tok[1]);
    if (h->nprop == MAX_PROPS)
        return cls__fail(CLS_ERROR_IO, "%s: more than %d vertex properties", path, MAX_PROPS);
    int f = -1;
    for (int k = 0; k < F_COUNT && f < 0; k++)
        if (strcmp(tok[2], k_field[k]) == 0)
            f = k;
    if (strcmp(tok[2], "density") == 0)
        f = F_D;
    if (f >= 0 && h->have_field[f])
        return cls__fail(CLS_ERROR_IO, "%s: vertex property '%s' given twice", path, tok[2]);
    if (f >= 0)
        h->have_field[f] = 1;
    h->ptype[h->nprop] = t;
    h->pfield[h->nprop] = f;
    h->pname[h->nprop] = f == F_D && strcmp(tok[2], "d") ? "density" : f >= 0 ? k_field[f] : "";
    h->nprop++;
    h->stride += (size_t)k_type[t].size;
    return CLS_OK;
}

static cls_status parse_header(FILE *f, ply_header *h, const char *path)
{
    char line[MAX_LINE], *tok[8];
    long len = read_line(f, line, sizeof line);
    if (len < 0 || strcmp(line, "ply") != 0)
        return cls__fail(CLS_ERROR_IO, "%s: not a PLY file (no 'ply' on the first line)", path);
    for (int count = 0;; count++) {
        len = read_line(f, line, sizeof line);
        if (len == -1)
            return cls__fail(CLS_ERROR_IO, "%s: header ends before 'end_header' (truncated?)",
                             path);
        if (len == -2 || count > MAX_HEADER_LINES)
            return cls__fail(CLS_ERROR_IO, "%s: malformed header (binary data or overlong line)",
                             path);
        const char *rest;
        if ((rest = word(line, "comment"))) {
            cls_status s = parse_comment(h, rest, path);
            if (s != CLS_OK)
                return s;
            continue;
        }
        if (word(line, "obj_info"))
            continue;
        int nt = split(line, tok, 8);
        if (nt == 0)
            continue;
        if (strcmp(tok[0], "end_header") == 0 && nt == 1)
            break;
        if (strcmp(tok[0], "format") == 0) {
            if (nt != 3 || strcmp(tok[2], "1.0") != 0 || h->format != FMT_NONE)
                return cls__fail(CLS_ERROR_IO, "%s: malformed 'format' line", path);
            h->format = !strcmp(tok[1], "ascii")                  ? FMT_ASCII
                        : !strcmp(tok[1], "binary_little_endian") ? FMT_LE
                        : !strcmp(tok[1], "binary_big_endian")    ? FMT_BE
                                                                  : FMT_NONE;
            if (h->format == FMT_NONE)
                return cls__fail(CLS_ERROR_IO, "%s: unknown PLY format '%.32s'", path, tok[1]);
        } else if (strcmp(tok[0], "element") == 0) {
            size_t cnt;
            if (nt != 3 || parse_count(tok[2], &cnt))
                return cls__fail(CLS_ERROR_IO, "%s: malformed 'element' line (count must be a "
                                 "non-negative integer that fits in memory)", path);
            int after_vertex = h->in_vertex;
            h->any_element = 1;
            h->in_vertex = 0;
            h->in_shell = 0;
            if (strcmp(tok[1], "shell") == 0 && after_vertex) {
                h->in_shell = 1;
                h->shell_ok = 1;
                h->nshell = cnt;
            } else if (strcmp(tok[1], "vertex") == 0) {
                if (h->have_vertex)
                    return cls__fail(CLS_ERROR_IO, "%s: two 'element vertex' lines", path);
                h->have_vertex = h->in_vertex = 1;
                h->n = cnt;
            } else if (!h->have_vertex && cnt > 0) {
                /* Its data would precede the vertices; nobody writes that for points. */
                return cls__fail(CLS_ERROR_UNSUPPORTED,
                                 "%s: element '%.32s' before 'element vertex'", path, tok[1]);
            }
        } else if (strcmp(tok[0], "property") == 0) {
            if (h->in_shell) {
                static const char *const want[4] = {"x", "y", "z", "sdf"};
                if (nt != 3 || h->shell_props >= 4 ||
                    (strcmp(tok[1], "float") && strcmp(tok[1], "float32")) ||
                    strcmp(tok[2], want[h->shell_props]))
                    h->shell_ok = 0;
                h->shell_props++;
            } else if (h->in_vertex) {
                cls_status s = parse_property(h, tok, nt, path);
                if (s != CLS_OK)
                    return s;
            } else if (!h->any_element) {
                return cls__fail(CLS_ERROR_IO, "%s: 'property' before any 'element'", path);
            }
        } else {
            return cls__fail(CLS_ERROR_IO, "%s: unexpected header line '%.40s'", path, tok[0]);
        }
    }
    if (h->format == FMT_NONE)
        return cls__fail(CLS_ERROR_IO, "%s: no 'format' line", path);
    if (!h->have_vertex)
        return cls__fail(CLS_ERROR_IO, "%s: no 'element vertex'", path);
    for (int k = 0; k < F_COUNT; k++)
        if ((k <= F_Z || (h->is_cls && k < F_SDF)) && !h->have_field[k])
            return cls__fail(CLS_ERROR_IO, "%s: vertex property '%s' missing", path, k_field[k]);
    int lobe_fields = 0;
    for (int k = 0; k < F_COUNT; k++)
        lobe_fields += is_lobe_field(k) && h->have_field[k];
    for (int k = 0; k < F_COUNT && lobe_fields; k++)
        if (is_lobe_field(k) && !h->have_field[k])
            return cls__fail(CLS_ERROR_IO,
                             "%s: vertex property '%s' missing (the light's two lobes, co1_r .. "
                             "r2, come all or none)",
                             path, k_field[k]);
    if (h->n == 0)
        return cls__fail(CLS_ERROR_EMPTY_SCENE, "%s: no vertices", path);
    return CLS_OK;
}

static uint32_t load32(const unsigned char *b, int big)
{
    return big ? (uint32_t)b[0] << 24 | (uint32_t)b[1] << 16 | (uint32_t)b[2] << 8 | b[3]
               : (uint32_t)b[3] << 24 | (uint32_t)b[2] << 16 | (uint32_t)b[1] << 8 | b[0];
}

/* A binary scalar of type t, independent of the host's byte order. */
static double decode(const unsigned char *b, int t, int big)
{
    switch (t) {
    case T_I8: return (double)(int8_t)b[0];
    case T_U8: return (double)b[0];
    case T_I16:
    case T_U16: {
        uint16_t u = big ? (uint16_t)(b[0] << 8 | b[1]) : (uint16_t)(b[1] << 8 | b[0]);
        return t == T_I16 ? (double)(int16_t)u : (double)u;
    }
    case T_I32: return (double)(int32_t)load32(b, big);
    case T_U32: return (double)load32(b, big);
    case T_F32: {
        uint32_t u = load32(b, big);
        float x;
        memcpy(&x, &u, 4);
        return (double)x;
    }
    default: {
        uint64_t hi = load32(big ? b : b + 4, big), lo = load32(big ? b + 4 : b, big);
        uint64_t u = hi << 32 | lo;
        double x;
        memcpy(&x, &u, 8);
        return x;
    }
    }
}

/* One whitespace-separated ASCII number: 1 ok, 0 end of file, -1 malformed. */
static int read_ascii(FILE *f, double *v)
{
    char buf[64];
    size_t n = 0;
    int c;
    while ((c = getc(f)) != EOF && isspace(c))
        ;
    if (c == EOF)
        return 0;
    while (c != EOF && !isspace(c)) {
        if (n + 1 >= sizeof buf)
            return -1;
        buf[n++] = (char)c;
        c = getc(f);
    }
    buf[n] = '\0';
    char *e;
    *v = strtod(buf, &e);
    return *e ? -1 : 1;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Median nearest-neighbour distance over up to 1000 evenly strided points, for
 * files without a spacing comment. Brute force, O(1000 n). Coincident points do not
 * count as neighbours; with no neighbour at all, 1. Returns -1 when out of memory. */
static double estimate_spacing(const float *p, size_t n)
{
    size_t m = n < 1000 ? n : 1000, k = 0;
    double *nn = malloc(m * sizeof *nn);
    if (!nn)
        return -1;
    for (size_t s = 0; s < m; s++) {
        size_t i = (size_t)((unsigned long long)s * n / m);
        double best = INFINITY;
        for (size_t j = 0; j < n; j++) {
            double dx = (double)p[3 * j] - p[3 * i], dy = (double)p[3 * j + 1] - p[3 * i + 1],
                   dz = (double)p[3 * j + 2] - p[3 * i + 2];
            double d2 = dx * dx + dy * dy + dz * dz;
            if (d2 > 0 && d2 < best)
                best = d2;
        }
        if (best < INFINITY)
            nn[k++] = sqrt(best);
    }
    double h = 1.0;
    if (k) {
        qsort(nn, k, sizeof *nn, cmp_double);
        h = nn[k / 2];
    }
    free(nn);
    return h;
}

static cls_status read_data(FILE *f, const ply_header *h, cls_points *pts, double *xyz,
                            const char *path)
{
    float *base[F_COUNT];
    size_t stride[F_COUNT];
    field_layout(pts, base, stride);
    const int have_l = h->have_field[F_LX] || h->have_field[F_LY] || h->have_field[F_LZ];
    const size_t chunk = h->format == FMT_ASCII ? 1 : ((size_t)1 << 20) / h->stride + 1;
    unsigned char *buf = h->format == FMT_ASCII ? NULL : malloc(chunk * h->stride);
    if (h->format != FMT_ASCII && !buf)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
    cls_status s = CLS_OK;
    for (size_t i0 = 0; i0 < h->n && s == CLS_OK; i0 += chunk) {
        size_t m = h->n - i0 < chunk ? h->n - i0 : chunk;
        if (buf && fread(buf, h->stride, m, f) != m) {
            s = cls__fail(CLS_ERROR_IO, "%s: data truncated near vertex %zu of %zu", path, i0,
                          h->n);
            break;
        }
        const unsigned char *b = buf;
        for (size_t i = i0; i < i0 + m && s == CLS_OK; i++) {
            for (int k = 0; k < h->nprop; k++) {
                double v;
                if (buf) {
                    v = decode(b, h->ptype[k], h->format == FMT_BE);
                    b += k_type[h->ptype[k]].size;
                } else {
                    int r = read_ascii(f, &v);
                    if (r <= 0) {
                        s = cls__fail(CLS_ERROR_IO, "%s: vertex %zu of %zu: %s", path, i, h->n,
                                      r ? "malformed number" : "data truncated");
                        break;
                    }
                }
                int fd = h->pfield[k];
                if (fd < 0)
                    continue;
                float fv = (float)v;
                if (!isfinite(v) || (!(fd <= F_Z && xyz) && !isfinite(fv))) {
                    s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                                  "%s: vertex %zu: %s = %g is not a finite float", path, i,
                                  h->pname[k], v);
                    break;
                }
                /* Light per unit sun is never negative and the solver caps it at
                 * CLS_LIGHT_MAX; the ratio R and the density are fractions. */
                const char *range = NULL;
                int light = (fd >= F_CI_R && fd <= F_CD_B) || (fd >= F_CO1_R && fd <= F_CO1_B) ||
                            (fd >= F_CO2_R && fd <= F_CO2_B);
                if (light && !(fv >= 0 && fv <= CLS_LIGHT_MAX))
                    range = "[0, 1e20] (light per unit sun)";
                else if ((fd == F_R || fd == F_D || fd == F_R1 || fd == F_R2) &&
                         !(fv >= 0 && fv <= 1))
                    range = "[0, 1]";
                if (range) {
                    s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                                  "%s: vertex %zu: %s = %g must lie in %s", path, i,
                                  h->pname[k], v, range);
                    break;
                }
                if (fd <= F_Z && xyz)
                    xyz[3 * i + fd] = v; /* no origin: recentred in double later */
                else
                    base[fd][stride[fd] * i] = fv;
            }
            /* The direction of the scattered light matters where R > 0 (the Mie
             * share of it): there it must be a unit vector. */
            const float *dirs[3] = {pts->l, pts->l1, pts->l2}, *rs[3] = {pts->r, pts->r1, pts->r2};
            static const char *const names[3][2] = {{"l", "r"}, {"l1", "r1"}, {"l2", "r2"}};
            for (int q = 0; q < 3 && s == CLS_OK; q++) {
                if (!dirs[q] || (q == 0 && !have_l))
                    continue;
                const float *l = dirs[q] + 3 * i;
                double len = sqrt((double)l[0] * l[0] + (double)l[1] * l[1] + (double)l[2] * l[2]);
                if (rs[q][i] > 0 && !(fabs(len - 1) <= PLY_UNIT_TOL))
                    s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                                  "%s: vertex %zu: %s = (%g, %g, %g) has length %g: where %s > 0 "
                                  "it must be a unit vector (the scattered light's direction)",
                                  path, i, names[q][0], l[0], l[1], l[2], len, names[q][1]);
            }
        }
    }
    free(buf);
    return s;
}

/* The shell of the density field: h->nshell nodes of x y z sdf floats. */
static cls_status read_shell(FILE *f, const ply_header *h, cls_points *pts, long long file_size,
                             const char *path)
{
    /* Refuse a count the file cannot hold before allocating for it. */
    off_t pos = ftello(f);
    unsigned long long left =
        pos >= 0 && file_size > pos ? (unsigned long long)(file_size - pos) : 0;
    if (h->nshell > left / (h->format == FMT_ASCII ? 8 : 16))
        return cls__fail(CLS_ERROR_IO,
                         "%s: header claims %zu shell nodes but only %llu bytes of data follow "
                         "(truncated or corrupt)",
                         path, h->nshell, left);
    pts->shell = malloc((h->nshell ? h->nshell : 1) * 16);
    if (!pts->shell)
        return cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
    pts->nshell = h->nshell;
    for (size_t i = 0; i < 4 * h->nshell; i++) {
        double v;
        if (h->format == FMT_ASCII) {
            if (read_ascii(f, &v) <= 0)
                return cls__fail(CLS_ERROR_IO, "%s: shell node %zu of %zu: malformed or truncated",
                                 path, i / 4, h->nshell);
        } else {
            unsigned char b[4];
            if (fread(b, 4, 1, f) != 1)
                return cls__fail(CLS_ERROR_IO, "%s: data truncated in shell node %zu of %zu",
                                 path, i / 4, h->nshell);
            v = decode(b, T_F32, h->format == FMT_BE);
        }
        if (!isfinite(v))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "%s: shell node %zu: a value is not a finite float", path, i / 4);
        pts->shell[i] = (float)v;
    }
    return CLS_OK;
}

/* What the solve and the render need of the whole set: a spacing the kernels can
 * use, an origin a double resolves, a render grid inside the cell-key range, an
 * extinction that keeps the light sums finite, and for solved points the solve's
 * extinction and sun. */
static cls_status check_set(const ply_header *h, const cls_points *pts, int solved,
                            const char *path)
{
    const double sp = h->spacing;
    if (!(sp >= PLY_SPACING_MIN && sp <= PLY_SPACING_MAX))
        return cls__fail(CLS_ERROR_UNSUPPORTED,
                         "%s: %s %g lies outside 1e-11..1e11 scene units (scale the points)",
                         path, h->have_spacing ? "'comment spacing'" : "the estimated spacing",
                         sp);
    for (int c = 0; c < 3; c++)
        if (!(fabs(h->origin[c]) <= PLY_ORIGIN_SPACINGS * sp))
            return cls__fail(CLS_ERROR_UNSUPPORTED,
                             "%s: %s (%g, %g, %g) lies more than 1e10 spacings (%g) from 0, "
                             "where positions lose their precision: move the cloud nearer 0",
                             path, h->have_origin ? "'comment origin'" : "the points' centre",
                             h->origin[0], h->origin[1], h->origin[2], sp);
    double lo[3], hi[3], size = sp;
    cls__points_bounds(pts, lo, hi);
    for (int c = 0; c < 3; c++) {
        /* The render grid (cls__resample): nodes one spacing apart from lo - h to
         * hi + 1.0001 h, fewer than CLS_KEY_AXIS an axis; the solve's cells are
         * at least 2.5 spacings, so its grid is smaller. */
        double cells = floor(((hi[c] + sp * 1.0001) - (lo[c] - sp)) / sp) + 1;
        if (!(cells < CLS_KEY_AXIS))
            return cls__fail(CLS_ERROR_UNSUPPORTED,
                             "%s: the points span %g along %c, %.3g cells of the spacing %g: a "
                             "render grid has at most %d cells an axis (%s, or split the cloud)",
                             path, hi[c] - lo[c], 'x' + c, cells, sp, CLS_KEY_AXIS - 1,
                             h->have_spacing ? "give a larger 'comment spacing'"
                                             : "add a 'comment spacing' line with a larger one");
        size = fmax(size, hi[c] - lo[c]);
    }
    /* The scene held its points: its extent is at least their span (float
     * positions: a relative 1e-5 of rounding). */
    double span = 0;
    for (int c = 0; c < 3; c++)
        span = fmax(span, hi[c] - lo[c]);
    if (h->extent > 0 && h->extent < span * (1 - 1e-5))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "%s: 'comment extent' = %g is smaller than the points' span %g: it is "
                         "the extent of the scene that held them",
                         path, h->extent, span);
    if (solved && !(h->sigma_e > 0))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "%s: 'comment sigma_e' = %g: solved points need the solve's "
                         "extinction, > 0",
                         path, h->sigma_e);
    if (h->sigma_e * size > PLY_TAU_MAX)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "%s: 'comment sigma_e' = %g over the cloud's size %g is an optical "
                         "thickness of %.3g: at most 1e6",
                         path, h->sigma_e, size, h->sigma_e * size);
    const double *u = h->sun_dir;
    double len = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    if (solved && !(fabs(len - 1) <= PLY_UNIT_TOL))
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                         "%s: 'comment sun_dir' (%g, %g, %g) has length %g: solved points need "
                         "the unit direction the sunlight travels",
                         path, u[0], u[1], u[2], len);
    return CLS_OK;
}

cls_status cls_points_read_ply(const char *path, cls_points **out)
{
    if (!out)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_points_read_ply: out is NULL");
    *out = NULL;
    if (!path || !*path)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "cls_points_read_ply: path is NULL or empty");
    FILE *f;
    long long file_size;
    cls_status so = open_regular(path, &f, &file_size);
    if (so != CLS_OK)
        return so;
    ply_header h = {0};
    cls_status s = parse_header(f, &h, path);
    cls_points *pts = NULL;
    double *xyz = NULL;
    if (s == CLS_OK) {
        /* Refuse counts the file cannot hold before allocating for them. An ASCII
         * value takes at least one character and one separator. */
        off_t pos = ftello(f);
        unsigned long long left =
            pos >= 0 && file_size > pos ? (unsigned long long)(file_size - pos) : 0;
        size_t per = h.format == FMT_ASCII ? 2 * (size_t)h.nprop : h.stride;
        unsigned long long room = h.format == FMT_ASCII ? (left + 1) / per : left / per;
        if (h.n > room)
            s = cls__fail(CLS_ERROR_IO,
                          "%s: header claims %zu vertices (at least %zu bytes each) but only "
                          "%llu bytes of data follow (truncated or corrupt)",
                          path, h.n, per, left);
    }
    if (s == CLS_OK)
        s = cls__points_alloc(h.n, &pts);
    if (s == CLS_OK && !h.have_origin && !(xyz = malloc(h.n * 3 * sizeof *xyz)))
        s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
    if (s == CLS_OK) {
        for (size_t i = 0; i < h.n; i++) {
            pts->d[i] = 1.0f;
            pts->r[i] = 1.0f;
            pts->l[3 * i + 1] = -1.0f;
        }
        if (h.have_field[F_SDF] && !(pts->sdf = calloc(h.n, sizeof *pts->sdf)))
            s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
        if (s == CLS_OK && h.have_field[F_CO1_R]) /* the lobes: all there (parse_header) */
            s = cls__points_set_lobes(pts, 1);
        if (s == CLS_OK)
            s = read_data(f, &h, pts, xyz, path);
    }
    /* The density field, whole or not at all (a file without it renders the
     * density resampled from the points). */
    int field = h.have_field[F_SDF] && h.have_spec && h.shell_ok && h.shell_props == 4;
    if (s == CLS_OK && field)
        s = read_shell(f, &h, pts, file_size, path);
    if (pts && (!field || s != CLS_OK)) {
        free(pts->sdf);
        pts->sdf = NULL;
    }
    if (pts && pts->sdf)
        pts->field = h.spec;
    fclose(f);
    if (s == CLS_OK && xyz) {
        /* World positions from another tool: origin at the bounding-box centre keeps
         * float positions precise far from the world origin. */
        for (int c = 0; c < 3; c++) {
            double lo = xyz[c], hi = xyz[c];
            for (size_t i = 1; i < h.n; i++) {
                lo = fmin(lo, xyz[3 * i + c]);
                hi = fmax(hi, xyz[3 * i + c]);
            }
            h.origin[c] = 0.5 * lo + 0.5 * hi;
            if (!isfinite((float)(hi - h.origin[c])) || !isfinite((float)(lo - h.origin[c])))
                s = cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                              "%s: positions span more than a float can hold", path);
            for (size_t i = 0; i < h.n; i++)
                pts->p[3 * i + c] = (float)(xyz[3 * i + c] - h.origin[c]);
        }
    }
    free(xyz);
    if (s == CLS_OK && !h.have_spacing) {
        h.spacing = estimate_spacing(pts->p, h.n);
        if (h.spacing < 0)
            s = cls__fail(CLS_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
    }
    /* A "solved" flag is only meaningful with the light fields present. */
    int solved = h.solved;
    for (int k = F_CI_R; k <= F_CD_B; k++)
        if (!h.have_field[k])
            solved = 0;
    if (s == CLS_OK)
        s = check_set(&h, pts, solved, path);
    if (s != CLS_OK) {
        cls_points_destroy(pts);
        return s;
    }
    memcpy(pts->origin, h.origin, sizeof h.origin);
    memcpy(pts->sun_dir, h.sun_dir, sizeof h.sun_dir);
    pts->spacing = h.spacing;
    pts->sigma_e = h.sigma_e;
    pts->extent = h.extent;
    if (h.phase_spec[0]) {
        cls_phase ph;
        if (cls_phase_parse(h.phase_spec, &ph) == CLS_OK)
            cls__points_set_phase(pts, &ph);
    }
    pts->iteration = h.iteration;
    pts->solved = solved;
    /* Where the points came from, for the render's "not solved" message. */
    snprintf(pts->source, sizeof pts->source, "%s", path);
    *out = pts;
    return CLS_OK;
}
