/* The cache of phase tables (host/core/cache.c, host/physics/phase.c): an
 * entry read back is the computed table bit for bit; a corrupt, truncated,
 * foreign or other-key file is refused, the table computed and the entry
 * rewritten; a folder that cannot be made still gives the table; each phase
 * (and each table file's contents) has its own entry; the folder follows
 * cls_context_options.cache_dir, then CLSCATTER_CACHE_DIR ("" = none), then
 * XDG_CACHE_HOME, then HOME. Every folder is a private one under the test
 * tree, never the user's. */
#define _DEFAULT_SOURCE
#include "testutil.h"
#include "core/cache.h"
#include "core/cl.h"
#include "physics/phase.h"

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* A fresh, empty folder under the test tree (a static buffer). */
static const char *fresh_dir(const char *name)
{
    static char dir[4096];
    snprintf(dir, sizeof dir, "%s", tu_tmp(name));
    char cmd[4200];
    snprintf(cmd, sizeof cmd, "rm -rf '%s' && mkdir -p '%s'", dir, dir);
    assert_int_equal(tu_run(cmd, NULL), 0);
    return dir;
}

/* A context for the phase tables alone (no OpenCL device: they are host
 * work), its cache in dir ("" = none). */
static cls_context *table_context(const char *dir)
{
    cls_context *ctx = calloc(1, sizeof *ctx);
    assert_non_null(ctx);
    cls__cache_dir(dir, ctx->cache_dir, sizeof ctx->cache_dir);
    return ctx;
}

/* The table of ph through a new context on dir, checked against `want`
 * bit for bit; the context's note must contain `note`. */
static void expect_table(const char *dir, const cls_phase *ph, const float *want, const char *note)
{
    cls_context *ctx = table_context(dir);
    const float *got = NULL;
    tu_assert_ok(cls__context_phase_table(ctx, ph, &got));
    if (!strstr(cls_context_phase_note(ctx), note))
        fail_msg("phase table note \"%s\", expected it to say \"%s\"", cls_context_phase_note(ctx),
                 note);
    if (memcmp(got, want, CLS_PHASE_TABLE_BYTES) != 0)
        fail_msg("the phase table (%s) differs from the computed one", cls_context_phase_note(ctx));
    cls_context_destroy(ctx);
}

static float *computed(const cls_phase *ph)
{
    float *t = malloc(CLS_PHASE_TABLE_BYTES);
    assert_non_null(t);
    tu_assert_ok(cls__phase_table(ph, t));
    return t;
}

/* The one entry file of dir (there must be exactly one, and no temporary
 * file) into path. */
static void only_entry(const char *dir, char *path, size_t cap)
{
    DIR *d = opendir(dir);
    assert_non_null(d);
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, ".."))
            continue;
        if (strncmp(e->d_name, "phase-", 6) != 0)
            fail_msg("%s holds %s, not a phase table entry", dir, e->d_name);
        snprintf(path, cap, "%s/%s", dir, e->d_name);
        ++n;
    }
    closedir(d);
    assert_int_equal(n, 1);
}

static int count_entries(const char *dir)
{
    DIR *d = opendir(dir);
    assert_non_null(d);
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)))
        n += strncmp(e->d_name, "phase-", 6) == 0;
    closedir(d);
    return n;
}

static void test_cache_entry_is_the_computed_table(void **state)
{
    (void)state;
    const char *dir = fresh_dir("entry");
    cls_phase mie = {CLS_PHASE_DEFAULT};
    float *want = computed(&mie);
    expect_table(dir, &mie, want, "cached in");
    char path[4096];
    only_entry(dir, path, sizeof path);
    size_t len = 0;
    char *bytes = tu_slurp(path, &len);
    assert_non_null(bytes);
    assert_true(len > CLS_PHASE_TABLE_BYTES);
    /* the payload is the table as computed, at the end of the file */
    assert_memory_equal(bytes + len - CLS_PHASE_TABLE_BYTES, want, CLS_PHASE_TABLE_BYTES);
    free(bytes);
    expect_table(dir, &mie, want, "read from the cache");
    expect_table(dir, &mie, want, "read from the cache");
    free(want);
}

/* Damages the entry of dir with `how`, then expects it refused (the note
 * naming `why`), the table computed, and the entry rewritten whole. */
static void damaged(const char *dir, const cls_phase *ph, const float *want,
                    void (*how)(const char *path), const char *why)
{
    expect_table(dir, ph, want, "");
    char path[4096];
    only_entry(dir, path, sizeof path);
    how(path);
    expect_table(dir, ph, want, why);
    expect_table(dir, ph, want, "read from the cache");
    only_entry(dir, path, sizeof path);
}

static void flip_byte_at(const char *path, long off) /* off < 0: from the end */
{
    FILE *f = fopen(path, "r+b");
    assert_non_null(f);
    assert_int_equal(fseek(f, off, off < 0 ? SEEK_END : SEEK_SET), 0);
    int c = fgetc(f);
    assert_true(c != EOF);
    assert_int_equal(fseek(f, -1, SEEK_CUR), 0);
    fputc(c ^ 0x40, f);
    assert_int_equal(fclose(f), 0);
}

static void corrupt_payload(const char *path) { flip_byte_at(path, -1000); }
static void corrupt_key(const char *path) { flip_byte_at(path, 50); }       /* inside the key text */
static void corrupt_format(const char *path) { flip_byte_at(path, 8); }     /* the format field */
static void corrupt_magic(const char *path) { flip_byte_at(path, 0); }

static void truncate_half(const char *path)
{
    struct stat st;
    assert_int_equal(stat(path, &st), 0);
    assert_int_equal(truncate(path, st.st_size / 2), 0);
}

static void truncate_empty(const char *path) { assert_int_equal(truncate(path, 0), 0); }

static void replace_with_garbage(const char *path) /* the right size, nothing else */
{
    struct stat st;
    assert_int_equal(stat(path, &st), 0);
    char *junk = malloc((size_t)st.st_size);
    assert_non_null(junk);
    for (off_t i = 0; i < st.st_size; ++i)
        junk[i] = (char)(i * 131 + 7);
    assert_int_equal(tu_write_file(path, junk, (size_t)st.st_size), 0);
    free(junk);
}

static void test_cache_refuses_damaged_entries_and_rewrites_them(void **state)
{
    (void)state;
    const char *dir = fresh_dir("damaged");
    cls_phase ph = {CLS_PHASE_HG, .g = 0.6, .tabulate = 1};
    float *want = computed(&ph);
    damaged(dir, &ph, want, corrupt_payload, "checksum");
    damaged(dir, &ph, want, corrupt_key, "another key");
    damaged(dir, &ph, want, corrupt_format, "foreign header");
    damaged(dir, &ph, want, corrupt_magic, "foreign header");
    damaged(dir, &ph, want, truncate_half, "wrong size");
    damaged(dir, &ph, want, truncate_empty, "wrong size");
    damaged(dir, &ph, want, replace_with_garbage, "foreign header");
    free(want);
}

/* Another phase's entry under this phase's name: the key in it differs. */
static void test_cache_refuses_another_phases_entry(void **state)
{
    (void)state;
    const char *dir = fresh_dir("foreign");
    /* keys of one length ("hg-table:0.25", "hg-table:0.75"), so the size check passes */
    cls_phase a = {CLS_PHASE_HG, .g = 0.25, .tabulate = 1}, b = {CLS_PHASE_HG, .g = 0.75, .tabulate = 1};
    float *want_a = computed(&a), *want_b = computed(&b);
    expect_table(dir, &a, want_a, "cached in");
    expect_table(dir, &b, want_b, "cached in");
    assert_int_equal(count_entries(dir), 2);
    char ka[512], kb[512]; /* the two entries' files */
    DIR *d = opendir(dir);
    assert_non_null(d);
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)))
        if (!strncmp(e->d_name, "phase-", 6))
            snprintf(n++ ? kb : ka, 512, "%s", e->d_name);
    closedir(d);
    char pa[4096], pb[4096];
    snprintf(pa, sizeof pa, "%s/%s", dir, ka);
    snprintf(pb, sizeof pb, "%s/%s", dir, kb);
    assert_int_equal(rename(pa, pb), 0); /* one entry now sits under the other's name */
    cls_context *ctx = table_context(dir);
    const float *got;
    tu_assert_ok(cls__context_phase_table(ctx, &a, &got));
    int a_moved = strstr(cls_context_phase_note(ctx), "another key") != NULL;
    assert_memory_equal(got, want_a, CLS_PHASE_TABLE_BYTES);
    tu_assert_ok(cls__context_phase_table(ctx, &b, &got));
    int b_moved = strstr(cls_context_phase_note(ctx), "another key") != NULL;
    assert_memory_equal(got, want_b, CLS_PHASE_TABLE_BYTES);
    assert_true(a_moved + b_moved == 1); /* exactly one found the other's file */
    cls_context_destroy(ctx);
    expect_table(dir, &a, want_a, "read from the cache");
    expect_table(dir, &b, want_b, "read from the cache");
    free(want_a);
    free(want_b);
}

static void test_cache_unwritable_folder_still_gives_the_table(void **state)
{
    (void)state;
    const char *base = fresh_dir("unwritable");
    char file[4096], under[4200];
    snprintf(file, sizeof file, "%s/a-file", base);
    assert_int_equal(tu_write_file(file, "x", 1), 0);
    snprintf(under, sizeof under, "%s/cache", file); /* a folder under a file cannot be made */
    cls_phase ph = {CLS_PHASE_DRAINE, .diameter_um = 20};
    float *want = computed(&ph);
    expect_table(under, &ph, want, "not cached");
    expect_table(file, &ph, want, "not cached"); /* the folder is a file */
    expect_table("", &ph, want, "(no cache)");
    /* a folder without write permission (root writes anyway: then cached) */
    char ro[4200];
    snprintf(ro, sizeof ro, "%s/read-only", base);
    assert_int_equal(mkdir(ro, 0500), 0);
    expect_table(ro, &ph, want, geteuid() == 0 ? "cached in" : "not cached");
    free(want);
}

static void test_cache_each_phase_has_its_entry(void **state)
{
    (void)state;
    const char *dir = fresh_dir("kinds");
    cls_phase kinds[] = {{CLS_PHASE_DEFAULT},
                         {CLS_PHASE_HG, .g = 0.5, .tabulate = 1},
                         {CLS_PHASE_HG, .g = 0.50000000000000011, .tabulate = 1},
                         {CLS_PHASE_DRAINE, .diameter_um = 20},
                         {CLS_PHASE_ISOTROPIC}};
    enum { K = sizeof kinds / sizeof kinds[0] };
    float *want[K];
    for (int k = 0; k < K; ++k) {
        want[k] = computed(&kinds[k]);
        expect_table(dir, &kinds[k], want[k], "cached in");
        assert_int_equal(count_entries(dir), k + 1);
    }
    for (int k = 0; k < K; ++k) {
        expect_table(dir, &kinds[k], want[k], "read from the cache");
        free(want[k]);
    }
    assert_int_equal(count_entries(dir), K);
}

/* A table file is keyed by its values, not its path: new contents under the
 * same name get a new entry, the same contents under another name the same. */
static void test_cache_table_file_keyed_by_contents(void **state)
{
    (void)state;
    char dir[4096], csv[4200], csv2[4200];
    snprintf(dir, sizeof dir, "%s", fresh_dir("csv-files"));
    snprintf(csv, sizeof csv, "%s/phase.csv", dir);
    snprintf(csv2, sizeof csv2, "%s/phase-copy.csv", dir);
    snprintf(dir, sizeof dir, "%s", fresh_dir("csv"));
    const char *one = "theta_deg,r,g,b\n0,3,3,3\n90,0.6,0.6,0.6\n180,0.9,0.9,0.9\n";
    const char *two = "theta_deg,r,g,b\n0,3,3,3\n90,0.6,0.6,0.6\n180,1.0,0.9,0.9\n";
    cls_phase ph = {CLS_PHASE_TABLE, .path = csv};
    assert_int_equal(tu_write_file(csv, one, strlen(one)), 0);
    float *want1 = computed(&ph);
    expect_table(dir, &ph, want1, "cached in");
    assert_int_equal(tu_write_file(csv, two, strlen(two)), 0);
    float *want2 = computed(&ph);
    assert_true(memcmp(want1, want2, CLS_PHASE_TABLE_BYTES) != 0);
    expect_table(dir, &ph, want2, "cached in");
    assert_int_equal(count_entries(dir), 2);
    assert_int_equal(tu_write_file(csv2, one, strlen(one)), 0);
    cls_phase copy = {CLS_PHASE_TABLE, .path = csv2};
    expect_table(dir, &copy, want1, "read from the cache");
    assert_int_equal(count_entries(dir), 2);
    free(want1);
    free(want2);
}

/* The folder rules, and a real context following them. */
static void test_cache_folder_rules(void **state)
{
    (void)state;
    char dir[4096], home[4096] = "", xdg[4096] = "";
    const char *h = getenv("HOME"), *x = getenv("XDG_CACHE_HOME");
    snprintf(home, sizeof home, "%s", h ? h : "");
    snprintf(xdg, sizeof xdg, "%s", x ? x : "");
    setenv("CLSCATTER_CACHE_DIR", "/x/explicit", 1);
    setenv("XDG_CACHE_HOME", "/x/xdg", 1);
    setenv("HOME", "/x/home", 1);
    assert_int_equal(cls__cache_dir("/x/given", dir, sizeof dir), 1);
    assert_string_equal(dir, "/x/given");
    assert_int_equal(cls__cache_dir("", dir, sizeof dir), 0);
    assert_string_equal(dir, "");
    assert_int_equal(cls__cache_dir(NULL, dir, sizeof dir), 1);
    assert_string_equal(dir, "/x/explicit");
    setenv("CLSCATTER_CACHE_DIR", "", 1);
    assert_int_equal(cls__cache_dir(NULL, dir, sizeof dir), 0);
    unsetenv("CLSCATTER_CACHE_DIR");
    assert_int_equal(cls__cache_dir(NULL, dir, sizeof dir), 1);
    assert_string_equal(dir, "/x/xdg/clscatter");
    setenv("XDG_CACHE_HOME", "", 1);
    assert_int_equal(cls__cache_dir(NULL, dir, sizeof dir), 1);
    assert_string_equal(dir, "/x/home/.cache/clscatter");
    unsetenv("HOME");
    unsetenv("XDG_CACHE_HOME");
    assert_int_equal(cls__cache_dir(NULL, dir, sizeof dir), 0);
    if (h) /* as they were, for PoCL's own cache */
        setenv("HOME", home, 1);
    if (x)
        setenv("XDG_CACHE_HOME", xdg, 1);

    /* a real context takes CLSCATTER_CACHE_DIR, making the folder and its parents */
    const char *base = fresh_dir("context");
    char deep[4200];
    snprintf(deep, sizeof deep, "%s/a/b", base);
    setenv("CLSCATTER_CACHE_DIR", deep, 1);
    cls_context *ctx = tu_context();
    const float *table;
    int eval;
    float g;
    cls_phase mie = {CLS_PHASE_DEFAULT};
    tu_assert_ok(cls__context_phase_setup(ctx, &mie, &table, &eval, &g));
    assert_non_null(strstr(cls_context_phase_note(ctx), deep));
    assert_int_equal(count_entries(deep), 1);
    setenv("CLSCATTER_CACHE_DIR", "", 1);
}

/* The CLI: a solve computes and caches the table, a view of its points
 * reads it, --no-cache computes it again, and the images agree bit for bit. */
static void cli(const char *dir, const char *args, const char *stats, const char *note)
{
    char cmd[16384];
    snprintf(cmd, sizeof cmd, "CLSCATTER_CACHE_DIR='%s' '%s' %s --quiet --stats '%s'", dir,
             CLS_CLI_PATH, args, stats);
    assert_int_equal(tu_run(cmd, tu_tmp("cli.log")), 0);
    char *text = tu_slurp(stats, NULL);
    assert_non_null(text);
    const char *p = strstr(text, "\"phase_table\": ");
    if (!p || !strstr(p, note) || strstr(p, note) > strchr(p, '\n'))
        fail_msg("clscatter %s: --stats phase_table does not say \"%s\": %s", args, note, text);
    free(text);
}

static void test_cache_cli_solve_then_view(void **state)
{
    (void)state;
    char dir[4096], ply[4200], a[4200], b[4200], stats[4200], args[16384];
    snprintf(dir, sizeof dir, "%s", fresh_dir("cli"));
    snprintf(ply, sizeof ply, "%s/cloud.ply", dir);
    snprintf(a, sizeof a, "%s/a.png", dir);
    snprintf(b, sizeof b, "%s/b.png", dir);
    snprintf(stats, sizeof stats, "%s/stats.json", dir);
    char cache[4200];
    snprintf(cache, sizeof cache, "%s/cache", dir);
    snprintf(args, sizeof args, "solve -o '%s' --spacing 0.06r --passes 1", ply);
    cli(cache, args, stats, "cached in");
    snprintf(args, sizeof args, "render --points '%s' -o '%s' --res 48x32", ply, a);
    cli(cache, args, stats, "read from the cache");
    snprintf(args, sizeof args, "render --points '%s' -o '%s' --res 48x32 --no-cache", ply, b);
    cli(cache, args, stats, "(no cache)");
    size_t na = 0, nb = 0;
    char *pa = tu_slurp(a, &na), *pb = tu_slurp(b, &nb);
    assert_non_null(pa);
    assert_non_null(pb);
    assert_int_equal(na, nb);
    assert_memory_equal(pa, pb, na);
    free(pa);
    free(pb);
    assert_int_equal(count_entries(cache), 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cache_entry_is_the_computed_table),
        cmocka_unit_test(test_cache_refuses_damaged_entries_and_rewrites_them),
        cmocka_unit_test(test_cache_refuses_another_phases_entry),
        cmocka_unit_test(test_cache_unwritable_folder_still_gives_the_table),
        cmocka_unit_test(test_cache_each_phase_has_its_entry),
        cmocka_unit_test(test_cache_table_file_keyed_by_contents),
        cmocka_unit_test(test_cache_folder_rules),
        cmocka_unit_test(test_cache_cli_solve_then_view),
    };
    return cmocka_run_group_tests(tests, NULL, tu_teardown);
}
