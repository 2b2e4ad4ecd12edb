/* The --stats JSON: counts and per-stage times of a render or a solve. */
#include "stats.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

/* A JSON string: quotes, backslashes and control characters escaped. */
static void json_str(FILE *f, const char *s)
{
    fputc('"', f);
    for (; s && *s; ++s) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\')
            fprintf(f, "\\%c", c);
        else if (c < 0x20)
            fprintf(f, "\\u%04x", c);
        else
            fputc(c, f);
    }
    fputc('"', f);
}

/* What was modelled: the spacing and its rule, per mesh the points, and the
 * meshes the scene left out (issue 6). */
static void write_model_stats(FILE *f, const cls_points *pts, const cls_scene *scene)
{
    cls_points_stats ps;
    if (pts && cls_points_get_stats(pts, &ps) == CLS_OK) {
        fputs("  \"spacing_rule\": ", f);
        json_str(f, ps.rule);
        fputs(",\n  \"spacing_rule_name\": ", f);
        json_str(f, ps.rule_name);
        fprintf(f, ",\n  \"pixel_footprint\": %.6g,\n  \"planned_pairs\": %.4g", ps.footprint,
                ps.planned_pairs);
        fputs(",\n  \"spacing_warnings\": [", f);
        const char *w = cls_points_warnings(pts);
        for (int first = 1; *w; first = 0) { /* one a line */
            size_t len = strcspn(w, "\n");
            char line[4096];
            snprintf(line, sizeof line, "%.*s", (int)(len < sizeof line ? len : sizeof line - 1), w);
            fputs(first ? "\n    " : ",\n    ", f);
            json_str(f, line);
            w += len + (w[len] == '\n');
            if (!*w)
                fputs("\n  ", f);
        }
        fprintf(f, "],\n  \"quality\": %.6g,\n  \"planned_points\": %.0f,\n  \"plan_sigma_e\": %.9g,"
                   "\n  \"meshes\": [", ps.quality, ps.planned_points, ps.sigma_e);
        for (size_t i = 0; i < ps.meshes; ++i) {
            cls_points_mesh_stats m;
            if (cls_points_get_mesh_stats(pts, i, &m) != CLS_OK)
                break;
            fputs(i ? ",\n    {\"name\": " : "\n    {\"name\": ", f);
            json_str(f, m.name);
            fprintf(f,
                    ", \"triangles\": %zu, \"points\": %zu, \"thickness\": %.6g, "
                    "\"volume\": %.6g, \"spacing_needed\": %.6g, \"spacing\": %.6g, "
                    "\"points_across\": %.3g, \"rule\": ",
                    m.triangles, m.points, m.thickness, m.volume, m.spacing_needed, ps.spacing,
                    ps.spacing > 0 ? m.thickness / ps.spacing : 0);
            json_str(f, m.rule);
            fputc('}', f);
        }
        fputs(ps.meshes ? "\n  ],\n" : "],\n", f);
    }
    if (scene) {
        fputs("  \"meshes_left_out\": [", f);
        const char *w = cls_scene_left_out(scene);
        int first = 1;
        while (*w) { /* lines "NAME\tREASON" */
            const char *e = strchr(w, '\n');
            size_t len = e ? (size_t)(e - w) : strlen(w);
            char line[1024];
            snprintf(line, sizeof line, "%.*s", (int)(len < sizeof line ? len : sizeof line - 1), w);
            char *tab = strchr(line, '\t');
            if (tab)
                *tab++ = '\0';
            fputs(first ? "\n    {\"name\": " : ",\n    {\"name\": ", f);
            json_str(f, line);
            fputs(", \"reason\": ", f);
            json_str(f, tab ? tab : "");
            fputc('}', f);
            first = 0;
            w += len + (e != NULL);
        }
        fputs(first ? "],\n" : "\n  ],\n", f);
    }
}

/* The passes, the cutoff and the solve's counts and times. */
static void write_solve_stats(FILE *f, const cls_solve_stats *ss)
{
    fputs("  \"passes\": {\"run\": ", f);
    fprintf(f, "%d, \"tolerance\": %.6g, \"stop_reason\": ", ss->passes_run, ss->tolerance);
    json_str(f, ss->stop_reason);
    fputs(", \"added_fraction\": [", f);
    for (int k = 0; k < ss->passes_run && k < CLS_PASS_STATS; ++k)
        fprintf(f, "%s%.6g", k ? ", " : "", ss->added_fraction[k]);
    fprintf(f, "]},\n  \"cutoff\": {\"radius\": %.9g, \"cell_size\": %.9g, \"d_min\": %.6g, "
               "\"rule\": ",
            ss->cutoff_radius, ss->cell_size, ss->d_min);
    json_str(f, ss->cutoff_rule);
    fputs("},\n", f);
    fprintf(f,
            "  \"tail\": {\"used\": %s, \"ratio\": %.6g, \"fraction\": %.6g, "
            "\"estimated_error_rms\": %.6g, \"estimated_error_max\": %.6g},\n",
            ss->tail_used ? "true" : "false", ss->tail_ratio, ss->tail_fraction,
            ss->tail_used ? ss->tail_error : 0.0, ss->tail_used ? ss->tail_error_max : 0.0);
    fprintf(f,
            "  \"estimate\": {\"pairs_per_pass\": %.0f, \"pairs_first_passes\": %.0f, "
            "\"passes\": %d, \"seconds_first_pass\": %.6f, \"seconds\": %.6f},\n",
            ss->estimated_pairs_per_pass, ss->estimated_pairs_first_passes, ss->estimated_passes,
            ss->seconds_first_pass,
            ss->estimated_seconds);
    fprintf(f,
            "  \"solve\": {\"points\": %zu, \"cells\": %zu, \"cells_occupied\": %zu, "
            "\"cutoff_radius\": %.9g, \"cell_size\": %.9g, \"sigma_e\": %.9g, "
            "\"interactions_per_pass\": %.0f, \"passes\": %d, \"seconds_upload\": %.6f, "
            "\"seconds_direct\": %.6f, \"seconds_binning\": %.6f, \"seconds_passes\": %.6f, "
            "\"seconds_per_pass\": %.6f, \"seconds_download\": %.6f, \"device_bytes\": %zu},\n",
            ss->points, ss->cells, ss->cells_occupied, ss->cutoff_radius, ss->cell_size,
            ss->sigma_e, ss->interactions_per_pass, ss->passes_run, ss->seconds_upload,
            ss->seconds_direct, ss->seconds_binning, ss->seconds_passes, ss->seconds_per_pass,
            ss->seconds_download, ss->device_bytes);
    fprintf(f,
            "  \"far_field\": {\"used\": %s, \"levels\": %d, \"theta\": %.6g, "
            "\"interactions_per_pass\": %.0f, \"device_bytes\": %zu},\n",
            ss->far_field_used ? "true" : "false", ss->far_levels, ss->far_theta,
            ss->far_interactions_per_pass, ss->far_device_bytes);
    fprintf(f, "  \"lobes\": %d,\n", ss->lobes);
}

/* The render's counts and times. */
static void write_render_stats(FILE *f, const cls_render_stats *rs)
{
    fprintf(f,
            "  \"render\": {\"width\": %d, \"height\": %d, \"grid_cells\": %zu, "
            "\"seconds_resample\": %.6f, \"seconds_march\": %.6f, \"seconds_download\": %.6f, "
            "\"device_bytes\": %zu, \"bricks_occupied\": %zu, \"bricks_total\": %.0f, "
            "\"rays_marched\": %zu, \"steps_per_pixel\": %.3f, \"paths\": %.0f, "
            "\"scatter_events\": %.0f, \"sigma_e\": %.9g, \"density_field\": %s, "
            "\"seconds_field\": %.6f, \"field_bytes\": %zu, \"field_octaves\": %d},\n",
            rs->width, rs->height, rs->grid_cells, rs->seconds_resample, rs->seconds_march,
            rs->seconds_download, rs->device_bytes, rs->bricks_occupied, rs->bricks_total,
            rs->rays_marched, rs->steps_per_pixel, rs->paths, rs->scatter_events, rs->sigma_e,
            rs->field ? "true" : "false", rs->seconds_field, rs->field_bytes, rs->field_octaves);
}

/* Writes the stats JSON to path (a staged name: cli/outputs.c renames it). */
int cli_write_stats(const char *path, const cls_solve_stats *ss, const cls_render_stats *rs,
                    const char *device, double seconds_points, double seconds_write,
                    const cls_points *pts, const cls_scene *scene, const char *phase_note)
{
    double spacing = pts ? cls_points_spacing(pts) : 0;
    size_t triangles = scene ? cls_scene_triangle_count(scene) : 0;
    FILE *f = fopen(path, "w");
    if (!f) {
        fprintf(stderr, "clscatter: error: --stats %s: cannot write: %s\n", path, strerror(errno));
        return 1;
    }
    fprintf(f, "{\n  \"device\": \"%s\",\n  \"triangles\": %zu,\n  \"spacing\": %.9g,\n", device,
            triangles, spacing);
    fprintf(f, "  \"seconds_points\": %.6f,\n", seconds_points);
    if (phase_note && *phase_note) { /* the phase table: the cache, or computed and why */
        fputs("  \"phase_table\": ", f);
        json_str(f, phase_note);
        fputs(",\n", f);
    }
    write_model_stats(f, pts, scene);
    if (ss)
        write_solve_stats(f, ss);
    if (rs)
        write_render_stats(f, rs);
    fprintf(f, "  \"seconds_write\": %.6f\n}\n", seconds_write);
    if (ferror(f) | (fclose(f) != 0)) {
        remove(path);
        fprintf(stderr, "clscatter: error: --stats %s: cannot write\n", path);
        return 1;
    }
    return 0;
}

