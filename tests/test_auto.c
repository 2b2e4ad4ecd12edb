/* Settings that follow from the scene (issue 6): the spacing from the mean
 * free path and the thinnest part of each mesh, the passes that stop by
 * themselves, and the stats that say why. */
#include "testutil.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Adds an axis-aligned box [-a, a] x [-b, b] x [-c, c] moved by x0 along x,
 * outward winding. */
static void add_box(cls_scene *sc, const char *name, double a, double b, double c, double x0)
{
    float v[24];
    for (int i = 0; i < 8; ++i) {
        v[3 * i] = (float)(x0 + ((i == 1 || i == 2 || i == 5 || i == 6) ? a : -a));
        v[3 * i + 1] = (float)((i & 2) ? b : -b);
        v[3 * i + 2] = (float)(i >= 4 ? c : -c);
    }
    const uint32_t ix[36] = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                             1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7};
    tu_assert_ok(cls_scene_add_triangles(sc, name, v, 8, ix, 36));
}

static cls_scene *box_scene(double a, double b, double c)
{
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    add_box(sc, "sheet", a, b, c, 0);
    return sc;
}

/* Lattice layers along z: the points' z values are node multiples of h. */
static int layers_z(const cls_points *pts)
{
    cls_points_view v;
    cls_points_get_view(pts, &v);
    double lo = 1e30, hi = -1e30;
    for (size_t i = 0; i < v.n; ++i) {
        lo = fmin(lo, v.p[3 * i + 2]);
        hi = fmax(hi, v.p[3 * i + 2]);
    }
    return v.n ? (int)lround((hi - lo) / v.spacing) + 1 : 0;
}

/* A 1 x 1 x 0.02 sheet: the old default spacing (size / 40 = 0.025) is thicker
 * than the sheet, which then got one layer of points or none. The thinnest-part
 * rule must give >= 3 layers, and a view from above must see no hole: every
 * pixel over the sheet's inner part has alpha above 0.1. The expected alpha is
 * 1 - exp(-sigma_e D t) = 1 - exp(-12 x 0.02) = 0.21 (sigma_e = 12 / size at
 * D = 1); 0.1 leaves room for the render grid's smoothing, while a hole (no
 * point under a pixel) gives about 0. */
static void test_thin_sheet_gets_points_across_and_no_holes(void **state)
{
    (void)state;
    cls_scene *sc = box_scene(0.5, 0.5, 0.01);
    cls_points_options po = {0};
    po.spacing_rel = 1.0 / 40; /* the old default */
    cls_points *old = NULL;
    cls_status s = cls_points_create(sc, &po, &old);
    if (s == CLS_OK)
        assert_true(layers_z(old) < 3); /* the test would not show anything otherwise */
    cls_points_destroy(old);

    /* Unbudgeted, the thinnest-part rule gives 3.5 points across. */
    cls_points_options fine = {0};
    fine.pair_budget = 1e15;
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &fine, &pts));
    int layers = layers_z(pts);
    if (layers < 3)
        fail_msg("%d layers of points across a sheet 0.02 thick (spacing %g)", layers,
                 cls_points_spacing(pts));
    cls_points_stats st;
    tu_assert_ok(cls_points_get_stats(pts, &st));
    if (!strstr(st.rule, "thinnest part of mesh 'sheet'"))
        fail_msg("spacing rule: %s", st.rule);
    cls_points_destroy(pts);

    /* At the default pair budget (1e8 a pass) a sheet this wide would need
     * ~3e9 pairs at that spacing: the budget wins, and a warning names the
     * sheet, its thickness, the points across it and what resolving it costs. */
    cls_points_options autop = {0};
    tu_assert_ok(cls_points_create(sc, &autop, &pts));
    tu_assert_ok(cls_points_get_stats(pts, &st));
    if (!strstr(st.rule, "pair budget") || strcmp(st.rule_name, "pair budget") ||
        !(st.planned_pairs <= 1.05e8))
        fail_msg("spacing %g, %.3g pairs, rule: %s", cls_points_spacing(pts), st.planned_pairs,
                 st.rule);
    const char *w = cls_points_warnings(pts);
    if (!strstr(w, "mesh 'sheet': its thinnest part, 0.02") || !strstr(w, "points across") ||
        !strstr(w, "`keep_thin`") || !strstr(w, "x the budget"))
        fail_msg("spacing %g: warnings \"%s\"", cls_points_spacing(pts), w);
    assert_true(cls_points_spacing(pts) > 0.02 / 2.5);
    cls_points_destroy(pts);

    /* keep_thin: the sheet keeps >= 2.5 points across (2 or 3 lattice layers)
     * over the budget, says so, and must render without holes. */
    autop.keep_thin = 1;
    tu_assert_ok(cls_points_create(sc, &autop, &pts));
    layers = layers_z(pts);
    if (layers < 2)
        fail_msg("%d layers of points across a sheet 0.02 thick at the default budget "
                 "(spacing %g)", layers, cls_points_spacing(pts));
    tu_assert_ok(cls_points_get_stats(pts, &st));
    if (!strstr(st.rule, "pair budget") || !strstr(st.rule, "(keep_thin)") ||
        !(cls_points_spacing(pts) <= 0.02 / 2.5 * 1.0001))
        fail_msg("spacing %g, rule: %s", cls_points_spacing(pts), st.rule);
    assert_string_equal(cls_points_warnings(pts), "");
    cls_points_mesh_stats ms;
    tu_assert_ok(cls_points_get_mesh_stats(pts, 0, &ms));
    tu_assert_near(ms.thickness, 0.02, 0, 0.01, "estimated thickness", 0);
    assert_int_equal(ms.points, cls_points_count(pts));
    assert_int_equal(ms.triangles, 12);

    cls_solve_options so = {0};
    so.passes = CLS_PASSES_NONE; /* alpha needs only the density */
    tu_assert_ok(cls_solve(tu_context(), pts, &so, NULL));
    cls_render_options ro = {0};
    ro.width = ro.height = 48;
    ro.camera_set = 1;
    ro.camera = (cls_camera){{0, 0, 3}, {0, 0, 0}, {0, 1, 0}, 30};
    ro.no_sky = 1;
    cls_image *img;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, &img, NULL));
    const float *px = cls_image_pixels_const(img);
    double half = 3 * tan(15 * M_PI / 180); /* half the view's width at z = 0 */
    int covered = 0;
    for (int y = 0; y < 48; ++y)
        for (int x = 0; x < 48; ++x) {
            double wx = (2 * (x + 0.5) / 48 - 1) * half, wy = (1 - 2 * (y + 0.5) / 48) * half;
            if (fabs(wx) > 0.45 || fabs(wy) > 0.45)
                continue; /* the edges blur over a spacing or two */
            covered++;
            float a = px[((size_t)y * 48 + x) * CLS_CHANNELS + CLS_CH_A];
            if (!(a > 0.1f))
                fail_msg("pixel (%d, %d) over the sheet has alpha %g: a hole", x, y, a);
        }
    assert_true(covered > 500);
    cls_image_destroy(img);
    cls_points_destroy(pts);
    cls_scene_destroy(sc);
}

/* Two meshes needing different spacings: the scene takes the finer (one
 * lattice), the stats give each mesh's own need, rule and points. */
static void test_meshes_needing_different_spacings(void **state)
{
    (void)state;
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    add_box(sc, "block", 0.15, 0.15, 0.15, -0.25);
    add_box(sc, "thin", 0.15, 0.15, 0.01, 0.25);
    cls_points_options po = {0};
    po.pair_budget = 1e15; /* the rules themselves, not the budget */
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_points_stats st;
    tu_assert_ok(cls_points_get_stats(pts, &st));
    assert_int_equal(st.meshes, 2);
    if (!strstr(st.rule, "thinnest part of mesh 'thin'"))
        fail_msg("rule: %s", st.rule);
    cls_points_mesh_stats m[2];
    size_t sum = 0;
    for (size_t i = 0; i < 2; ++i) {
        tu_assert_ok(cls_points_get_mesh_stats(pts, i, &m[i]));
        assert_true(m[i].points > 0);
        sum += m[i].points;
    }
    assert_int_equal(sum, cls_points_count(pts));
    assert_string_equal(m[0].name, "block");
    assert_string_equal(m[0].rule, "mean free path"); /* 0.3 thick: the mean free path binds */
    assert_string_equal(m[1].rule, "thinnest part");
    tu_assert_near(m[1].thickness, 0.02, 0, 0.01, "thin thickness", 1);
    tu_assert_near(m[0].thickness, 0.3, 0, 0.01, "block thickness", 0);
    assert_true(m[1].spacing_needed < m[0].spacing_needed);
    tu_assert_near(cls_points_spacing(pts), m[1].spacing_needed, 0, 1e-12, "scene spacing", 0);
    cls_points_destroy(pts);
    cls_scene_destroy(sc);
}

/* Quality moves the automatic spacing as 1 / Q. */
static void test_quality_scales_spacing(void **state)
{
    (void)state;
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    cls_points_options po = {0};
    cls_points *a, *b;
    tu_assert_ok(cls_points_create(sc, &po, &a));
    po.quality = 0.5;
    tu_assert_ok(cls_points_create(sc, &po, &b));
    tu_assert_near(cls_points_spacing(b), 2 * cls_points_spacing(a), 0, 1e-9, "spacing at Q/2", 0);
    cls_points_stats st;
    tu_assert_ok(cls_points_get_stats(a, &st));
    /* the default cloud is thick: the mean free path sets it, at size / 40 */
    if (!strstr(st.rule, "mean free path"))
        fail_msg("default cloud's rule: %s", st.rule);
    double lo[3], hi[3], size = 0;
    cls_scene_bounds(sc, lo, hi);
    for (int c = 0; c < 3; ++c)
        size = fmax(size, hi[c] - lo[c]);
    tu_assert_near(cls_points_spacing(a), size / 40, 0, 1e-9, "default cloud spacing", 0);
    /* a point budget coarsens it and says so */
    po.quality = 1;
    po.point_budget = 1000;
    cls_points_destroy(b);
    tu_assert_ok(cls_points_create(sc, &po, &b));
    tu_assert_ok(cls_points_get_stats(b, &st));
    if (!strstr(st.rule, "point budget"))
        fail_msg("budget rule: %s", st.rule);
    assert_true(cls_points_spacing(b) > cls_points_spacing(a));
    /* it plans from the meshes' volume; overlapping puffs make the plan high */
    assert_true(cls_points_count(b) <= 1000);
    po.point_budget = 0;
    po.quality = -1;
    cls_points *bad = NULL;
    assert_int_equal(cls_points_create(sc, &po, &bad), CLS_ERROR_INVALID_ARGUMENT);
    assert_null(bad);
    assert_non_null(strstr(cls_last_error(), "quality:"));
    cls_points_destroy(a);
    cls_points_destroy(b);
    cls_scene_destroy(sc);
}

static cls_points *coarse_cloud(void)
{
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    cls_points_options po = {0};
    po.spacing_rel = 1.0 / 14;
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_scene_destroy(sc);
    return pts;
}

static cls_solve_stats solve_with(cls_points *pts, double sigma_rel, int passes, cls_iteration it)
{
    cls_solve_options so = {0};
    so.sigma_e_rel = sigma_rel;
    so.passes = passes;
    so.iteration = it;
    so.tail = CLS_TAIL_OFF; /* the plain series' rule (test_series.c tests the tail) */
    cls_solve_stats st;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, &st));
    return st;
}

/* Orders mode stops when a pass adds less than the tolerance: a thin cloud
 * (optical thickness 2 across) sooner than a thick one (24), both before the
 * cap; each pass's added fraction is recorded and the last is below it. */
static void test_passes_stop_by_themselves(void **state)
{
    (void)state;
    cls_points *pts = coarse_cloud();
    cls_solve_stats thin = solve_with(pts, 2, 0, CLS_ITER_ORDERS);
    cls_solve_stats thick = solve_with(pts, 24, 0, CLS_ITER_ORDERS);
    if (!(thin.passes_run < thick.passes_run))
        fail_msg("thin cloud ran %d passes, thick %d: thin should stop sooner", thin.passes_run,
                 thick.passes_run);
    const cls_solve_stats *both[2] = {&thin, &thick};
    for (int k = 0; k < 2; ++k) {
        const cls_solve_stats *s = both[k];
        assert_true(s->passes_run >= 1 && s->passes_run < 64);
        if (!strstr(s->stop_reason, "tolerance"))
            fail_msg("stop reason: %s", s->stop_reason);
        assert_true(s->tolerance == CLS_DEFAULT_TOLERANCE);
        double last = s->added_fraction[s->passes_run - 1];
        assert_true(last < s->tolerance && last > 0);
        if (s->passes_run > 1)
            assert_true(s->added_fraction[s->passes_run - 2] >= s->tolerance);
    }
    /* a cap below what the thick cloud needs stops it there, and says so */
    cls_solve_options so = {0};
    so.sigma_e_rel = 24;
    so.max_passes = 2;
    so.tail = CLS_TAIL_OFF;
    cls_solve_stats st;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, &st));
    assert_int_equal(st.passes_run, 2);
    assert_non_null(strstr(st.stop_reason, "cap of 2"));
    cls_points_destroy(pts);
}

/* --passes N forces N in orders mode; thesis keeps 8 without a count. */
static void test_forced_and_thesis_pass_counts(void **state)
{
    (void)state;
    cls_points *pts = coarse_cloud();
    cls_solve_stats f = solve_with(pts, 2, 5, CLS_ITER_ORDERS);
    assert_int_equal(f.passes_run, 5);
    assert_string_equal(f.stop_reason, "forced (a pass count was given)");
    /* the forced count runs past the point the tolerance would stop at */
    cls_solve_stats t = solve_with(pts, 2, 0, CLS_ITER_THESIS);
    assert_int_equal(t.passes_run, 8);
    assert_non_null(strstr(t.stop_reason, "thesis"));
    cls_solve_stats n = solve_with(pts, 2, CLS_PASSES_NONE, CLS_ITER_ORDERS);
    assert_int_equal(n.passes_run, 0);
    /* the added fraction the device sums matches the host's sums of the points */
    cls_solve_stats one = solve_with(pts, 12, 1, CLS_ITER_ORDERS);
    cls_points_view v;
    cls_points_get_view(pts, &v);
    double add = 0, all = 0;
    const double w[3] = {0.2126, 0.7152, 0.0722};
    for (size_t i = 0; i < v.n; ++i)
        for (int c = 0; c < 3; ++c) {
            add += w[c] * v.co[3 * i + c];
            all += w[c] * v.ci[3 * i + c];
        }
    /* float partial sums against double: 1e-4 relative */
    tu_assert_near(one.added_fraction[0], add / all, 0, 1e-4, "added fraction", 0);
    /* the cutoff says its rule */
    assert_non_null(strstr(one.cutoff_rule, "median density"));
    assert_true(one.d_min > 0 && one.d_min <= 1);
    cls_points_destroy(pts);
}

/* The CLI's --stats names the rule, the meshes' points and why the passes stopped. */
static void test_cli_stats_list_model(void **state)
{
    (void)state;
    char json[256], out[256], cmd[1024];
    snprintf(json, sizeof json, "%s", tu_tmp("stats.json"));
    snprintf(out, sizeof out, "%s", tu_tmp("stats.png"));
    snprintf(cmd, sizeof cmd,
             "'%s' render -o '%s' --res 32x24 --quality 0.35 --sigma-e 3r --quiet --stats '%s'",
             CLS_CLI_PATH, out, json);
    assert_int_equal(tu_run(cmd, NULL), 0);
    FILE *f = fopen(json, "r");
    assert_non_null(f);
    static char text[65536];
    size_t n = fread(text, 1, sizeof text - 1, f);
    fclose(f);
    text[n] = 0;
    const char *need[] = {"\"spacing_rule\": \"", "\"meshes\": [", "\"name\": \"default_cloud\"",
                          "\"meshes_left_out\": []", "\"stop_reason\": \"",
                          "\"tail\": {\"used\": ", "\"estimate\": {\"pairs_per_pass\": ",
                          "\"added_fraction\": [", "\"cutoff\": {\"radius\""};
    for (size_t i = 0; i < sizeof need / sizeof need[0]; ++i)
        if (!strstr(text, need[i]))
            fail_msg("stats lack %s:\n%s", need[i], text);
    /* the mesh's points are the solve's points (one mesh) */
    const char *m = strstr(text, "\"name\": \"default_cloud\"");
    const char *p = strstr(m, "\"points\": "), *sp = strstr(text, "\"solve\": {\"points\": ");
    assert_non_null(p);
    assert_non_null(sp);
    long mp = strtol(p + 10, NULL, 10), so = strtol(sp + 20, NULL, 10);
    assert_true(mp > 0);
    assert_int_equal(mp, so);
    /* passes run = the number of added fractions listed */
    const char *run = strstr(text, "\"run\": ");
    long r = strtol(run + 7, NULL, 10);
    const char *af = strstr(text, "\"added_fraction\": [");
    long commas = 0;
    for (const char *c = af; *c && *c != ']'; ++c)
        commas += *c == ',';
    assert_int_equal(commas + 1, r);
}

/* At the default quality the automatic settings (spacing, passes that stop
 * by themselves) give an image close to a much finer fixed setting, for a
 * fraction of its work. The cloud has optical thickness 6 (sigma_e 6r), where
 * the automatic spacing is the extent rule (size / 32; the mean free path
 * alone would allow size / 20) and the fine setting (0.8 of that spacing: 2x
 * the points, and 40 passes) stays affordable in a test. The metric is the trade tool's relative MSE of the
 * RGB; the work is pairs x passes (timings are never asserted). */
static void render_cloud(const cls_points_options *po, const cls_solve_options *so,
                         cls_camera *cam, int cam_set, cls_image **img, double *work,
                         double *spacing)
{
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, po, &pts));
    cls_solve_stats ss;
    tu_assert_ok(cls_solve(tu_context(), pts, so, &ss));
    *work = ss.interactions_per_pass * ss.passes_run;
    *spacing = cls_points_spacing(pts);
    cls_render_options ro = {0};
    ro.width = 64;
    ro.height = 48;
    ro.no_sky = 1;
    /* one view for both: the default one frames the points, which the
     * spacing moves by a fraction of a spacing */
    if (!cam_set)
        tu_assert_ok(cls_points_default_camera(pts, cam));
    ro.camera = *cam;
    ro.camera_set = 1;
    tu_assert_ok(cls_render(tu_context(), pts, &ro, img, NULL));
    cls_points_destroy(pts);
    cls_scene_destroy(sc);
}

static void test_auto_settings_near_a_much_finer_fixed_setting(void **state)
{
    (void)state;
    cls_points_options pa = {0};
    pa.sigma_e_rel = 6.0;
    pa.edge_rel = 0.03; /* the CLI's soft edge: hard edges alias with the lattice */
    cls_solve_options sa = {0};
    sa.sigma_e_rel = 6.0;
    cls_image *ia, *ifine;
    double wa, wf, ha, hf;
    cls_camera cam;
    render_cloud(&pa, &sa, &cam, 0, &ia, &wa, &ha);
    cls_points_options pf = pa;
    pf.spacing = 0.8 * ha;
    cls_solve_options sf = sa;
    sf.passes = 40;
    render_cloud(&pf, &sf, &cam, 1, &ifine, &wf, &hf);
    const float *a = cls_image_pixels_const(ia), *f = cls_image_pixels_const(ifine);
    double num = 0, den = 0;
    for (int i = 0; i < 64 * 48; ++i)
        for (int c = 0; c < 3; ++c) {
            double d = a[i * CLS_CHANNELS + c] - f[i * CLS_CHANNELS + c];
            num += d * d;
            den += (double)f[i * CLS_CHANNELS + c] * f[i * CLS_CHANNELS + c];
        }
    double rel_mse = num / den;
    print_message("auto: spacing %.4g, work %.3g pairs; fine: spacing %.4g, work %.3g pairs; "
                  "relative MSE %.5f, work ratio %.1f\n", ha, wa, hf, wf, rel_mse, wf / wa);
    /* Measured on PoCL: relative MSE 0.0026 (5 % RMS) for 11x less work, in
     * one view (with each set's own default view and the density resampled
     * from the points it was 0.016, mostly the silhouette moving with the
     * lattice). The bound leaves room for other devices' rounding, not for a
     * change of method. */
    assert_true(rel_mse < 0.01);
    assert_true(wf > 8 * wa);
    cls_image_destroy(ia);
    cls_image_destroy(ifine);
}

/* The camera decides the finest spacing worth solving: a unit cube seen from
 * 30 units (fov 40) has a pixel footprint of 30 x 2 tan 20 deg / height at
 * its nearest face, 0.0455 at 640x480 and 0.341 at 64x64, both coarser than
 * the mean free path's 0.025 (and finer than the 0.4 that keeps the cube 2.5
 * points across): the spacing is the footprint, and the preview's is 480 / 64
 * = 7.5 times the frame's. A near camera, or no view (a solve), leaves the
 * mean free path's spacing. */
static void test_camera_footprint_sets_the_spacing(void **state)
{
    (void)state;
    cls_scene *sc = box_scene(0.5, 0.5, 0.5);
    cls_points_options po = {0};
    po.pair_budget = 1e15; /* the camera alone */
    cls_points *none, *big, *small, *near;
    tu_assert_ok(cls_points_create(sc, &po, &none));
    cls_render_options ro = {0};
    ro.camera_set = 1;
    ro.camera = (cls_camera){{0, 0, 30.5}, {0, 0, 0}, {0, 1, 0}, 40};
    ro.width = 640;
    ro.height = 480;
    po.view = &ro;
    tu_assert_ok(cls_points_create(sc, &po, &big));
    ro.width = ro.height = 64;
    tu_assert_ok(cls_points_create(sc, &po, &small));
    ro.camera.eye[2] = 2; /* 1.5 from the cube: a footprint of 0.017, finer than 0.025 */
    tu_assert_ok(cls_points_create(sc, &po, &near));
    cls_points_stats st;
    tu_assert_ok(cls_points_get_stats(none, &st));
    assert_string_equal(st.rule_name, "mean free path");
    assert_true(st.footprint == 0);
    tu_assert_near(cls_points_spacing(none), 0.3 / 12, 0, 1e-9, "mean free path spacing", 0);
    const double fp = 30 * 2 * tan(20 * M_PI / 180);
    tu_assert_ok(cls_points_get_stats(big, &st));
    if (strcmp(st.rule_name, "camera") || !strstr(st.rule, "pixel footprint"))
        fail_msg("640x480: rule %s", st.rule);
    tu_assert_near(st.footprint, fp / 480, 0, 1e-9, "640x480 footprint", 0);
    tu_assert_near(cls_points_spacing(big), CLS_FOOTPRINT_SPACING * fp / 480, 0, 1e-9,
                   "640x480 spacing", 0);
    tu_assert_ok(cls_points_get_stats(small, &st));
    assert_string_equal(st.rule_name, "camera");
    tu_assert_near(cls_points_spacing(small) / cls_points_spacing(big), 480.0 / 64, 0, 1e-9,
                   "64x64 over 640x480", 0);
    assert_true(cls_points_count(small) > 0 && cls_points_count(small) < cls_points_count(big));
    tu_assert_ok(cls_points_get_stats(near, &st));
    assert_string_equal(st.rule_name, "mean free path");
    tu_assert_near(st.footprint, 1.5 * 2 * tan(20 * M_PI / 180) / 64, 0, 1e-9, "near footprint", 0);
    tu_assert_near(cls_points_spacing(near), cls_points_spacing(none), 0, 1e-12, "near", 0);
    /* quality scales the footprint's spacing as all the others */
    ro.camera.eye[2] = 30.5;
    po.quality = 2;
    cls_points *q2;
    tu_assert_ok(cls_points_create(sc, &po, &q2));
    tu_assert_near(cls_points_spacing(q2), cls_points_spacing(small) / 2, 0, 1e-9, "quality 2", 0);
    /* a bad view is refused as the render would refuse it */
    ro.height = -1;
    cls_points *bad = NULL;
    tu_expect_status(cls_points_create(sc, &po, &bad), CLS_ERROR_INVALID_ARGUMENT,
                     "width x height");
    assert_null(bad);
    cls_points *pl[] = {none, big, small, near, q2};
    for (size_t i = 0; i < sizeof pl / sizeof pl[0]; ++i)
        cls_points_destroy(pl[i]);
    cls_scene_destroy(sc);
}

/* The camera never thins a thin part below 2.5 points across: a sheet 0.02
 * thick seen from far keeps its layers; the rule says the sheet held it. */
static void test_camera_keeps_thin_parts(void **state)
{
    (void)state;
    cls_scene *sc = box_scene(0.5, 0.5, 0.01);
    cls_points_options po = {0};
    po.pair_budget = 1e15;
    cls_render_options ro = {0};
    ro.camera_set = 1;
    ro.camera = (cls_camera){{0, 0, 40}, {0, 0, 0}, {0, 1, 0}, 40};
    ro.width = ro.height = 64;
    po.view = &ro;
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_points_stats st;
    tu_assert_ok(cls_points_get_stats(pts, &st));
    assert_string_equal(st.rule_name, "camera");
    if (!strstr(st.rule, "thinnest part of mesh 'sheet'"))
        fail_msg("rule: %s", st.rule);
    assert_true(cls_points_spacing(pts) <= 0.02 / 2.5 * 1.0001);
    assert_true(layers_z(pts) >= 2);
    assert_string_equal(cls_points_warnings(pts), "");
    cls_points_destroy(pts);
    cls_scene_destroy(sc);
}

/* The pair budget holds, and the estimate it plans with is the solve's count:
 * the default cloud at a budget of 3e6 pairs a pass gets a spacing whose
 * measured interactions a pass lie within 10 % of the prediction (measured
 * 1.00-1.03 on the cloud, Box, bunny and teapot at 1e8) and of the budget. */
static void test_pair_budget_holds(void **state)
{
    (void)state;
    cls_scene *sc;
    tu_assert_ok(cls_scene_create(&sc));
    tu_assert_ok(cls_scene_add_default_cloud(sc));
    cls_points_options po = {0};
    po.pair_budget = 3e6;
    po.noise = CLS_TOOL_NOISE;
    po.edge_rel = CLS_TOOL_EDGE_REL;
    po.seed = CLS_TOOL_SEED;
    cls_points *pts;
    tu_assert_ok(cls_points_create(sc, &po, &pts));
    cls_points_stats st;
    tu_assert_ok(cls_points_get_stats(pts, &st));
    assert_string_equal(st.rule_name, "pair budget");
    cls_solve_options so = {0};
    so.passes = 1;
    so.far_field = CLS_FAR_FIELD_OFF; /* the budget counts every pair within the cutoff */
    cls_solve_stats ss;
    tu_assert_ok(cls_solve(tu_context(), pts, &so, &ss));
    print_message("budget 3e6: %zu points, spacing %.4g, predicted %.4g pairs, measured %.4g "
                  "(ratio %.3f)\n", cls_points_count(pts), cls_points_spacing(pts),
                  st.planned_pairs, ss.interactions_per_pass,
                  st.planned_pairs / ss.interactions_per_pass);
    tu_assert_near(st.planned_pairs, ss.interactions_per_pass, 0, 0.1, "predicted pairs", 0);
    assert_true(ss.interactions_per_pass <= 1.1 * po.pair_budget);
    assert_true(ss.interactions_per_pass >= 0.7 * po.pair_budget); /* not needlessly coarse */
    cls_points_destroy(pts);
    cls_scene_destroy(sc);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_thin_sheet_gets_points_across_and_no_holes),
        cmocka_unit_test(test_auto_settings_near_a_much_finer_fixed_setting),
        cmocka_unit_test(test_meshes_needing_different_spacings),
        cmocka_unit_test(test_quality_scales_spacing),
        cmocka_unit_test(test_passes_stop_by_themselves),
        cmocka_unit_test(test_forced_and_thesis_pass_counts),
        cmocka_unit_test(test_cli_stats_list_model),
        cmocka_unit_test(test_camera_footprint_sets_the_spacing),
        cmocka_unit_test(test_camera_keeps_thin_parts),
        cmocka_unit_test(test_pair_budget_holds),
    };
    return cmocka_run_group_tests(tests, NULL, tu_teardown);
}
