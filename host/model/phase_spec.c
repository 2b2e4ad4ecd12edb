/* The phase function as a value: parsed from its text form ("hg:0.85"),
 * formatted back, and recorded in a solved point set. */
#include "model/model.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

cls_status cls_phase_parse(const char *spec, cls_phase *out)
{
    memset(out, 0, sizeof *out);
    if (!spec || !*spec)
        return cls__fail(CLS_ERROR_INVALID_ARGUMENT, "phase: empty phase specification");
    char *end;
    if (!strcmp(spec, "mie") || !strcmp(spec, "default")) {
        out->kind = CLS_PHASE_DEFAULT; /* the built-in Lorenz-Mie table */
        return CLS_OK;
    }
    if (!strcmp(spec, "isotropic")) {
        out->kind = CLS_PHASE_ISOTROPIC;
        return CLS_OK;
    }
    if (!strncmp(spec, "hg:", 3) || !strncmp(spec, "hg-table:", 9)) {
        const char *num = spec[2] == ':' ? spec + 3 : spec + 9;
        errno = 0;
        out->g = strtod(num, &end);
        if (errno || end == num || *end || !(out->g > -1.0 && out->g < 1.0))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "phase %s: hg needs an anisotropy g with -1 < g < 1", spec);
        out->kind = CLS_PHASE_HG;
        out->tabulate = spec[2] != ':';
        return CLS_OK;
    }
    if (!strncmp(spec, "draine:", 7)) {
        errno = 0;
        out->diameter_um = strtod(spec + 7, &end);
        if (errno || end == spec + 7 || *end || !(out->diameter_um >= 5.0 && out->diameter_um <= 50.0))
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "phase %s: the HG + Draine fit holds for droplet diameters "
                             "of 5 to 50 um",
                             spec);
        out->kind = CLS_PHASE_DRAINE;
        return CLS_OK;
    }
    if (!strncmp(spec, "table:", 6) && spec[6]) {
        /* kept whole in a solved point set (phase_path) and in the context's
         * table cache key: a longer path would be cut there, silently */
        size_t len = strlen(spec + 6);
        if (len >= sizeof ((cls_points *)0)->phase_path)
            return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                             "phase table:%.40s...: a path of %zu characters; at most %zu", spec + 6,
                             len, sizeof ((cls_points *)0)->phase_path - 1);
        out->kind = CLS_PHASE_TABLE;
        out->path = spec + 6;
        return CLS_OK;
    }
    return cls__fail(CLS_ERROR_INVALID_ARGUMENT,
                     "phase %s: unknown phase (use mie, hg:G, hg-table:G, draine:D_UM, table:FILE or isotropic)",
                     spec);
}

void cls__phase_format(const cls_phase *ph, char *buf, size_t cap)
{
    switch (ph->kind) {
    case CLS_PHASE_HG: snprintf(buf, cap, "%s:%.17g", ph->tabulate ? "hg-table" : "hg", ph->g); break;
    case CLS_PHASE_DRAINE: snprintf(buf, cap, "draine:%.17g", ph->diameter_um); break;
    case CLS_PHASE_TABLE: snprintf(buf, cap, "table:%s", ph->path ? ph->path : ""); break;
    case CLS_PHASE_ISOTROPIC: snprintf(buf, cap, "isotropic"); break;
    default: snprintf(buf, cap, "mie"); break;
    }
}

void cls__points_set_phase(cls_points *pts, const cls_phase *ph)
{
    pts->phase = *ph;
    pts->phase.path = NULL;
    if (ph->kind == CLS_PHASE_TABLE && ph->path) {
        snprintf(pts->phase_path, sizeof pts->phase_path, "%s", ph->path);
        pts->phase.path = pts->phase_path;
    }
}
