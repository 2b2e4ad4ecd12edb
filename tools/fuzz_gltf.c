/* libFuzzer target for the glTF adapter (cls_scene_load_gltf) and the inside test
 * (cls_points_create) on whatever it loads.
 *
 * The loader reads a path and picks the container by content ("glTF" magic) or by
 * extension (.glb), so each input is written to a file in a private temporary
 * folder first: inputs that start with the GLB magic go to in.glb, the rest to
 * in.gltf (a mutated GLB stays a GLB). FUZZ_GLTF_EXT=glb or FUZZ_GLTF_EXT=gltf
 * forces one extension (e.g. non-GLB bytes under a .glb name). Relative URIs in an
 * input resolve inside that folder, where only the input itself lies.
 *
 * Built by CLS_FUZZ=ON as fuzz_gltf (-fsanitize=fuzzer,address,undefined; see
 * tools/fuzz.sh). Built with CLS_FUZZ_REPLAY_MAIN (target fuzz_gltf_replay, in the
 * CLS_SANITIZE and CLS_FUZZ builds) it is a plain program that runs the same body on
 * files given on the command line, in place, so that .gltf files find their .bin. */
#define _POSIX_C_SOURCE 200809L
#include <clscatter.h>
#include "fuzz_common.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* Loads `path`, and when it loads, fills it with points on a coarse lattice.
 * Returns the status of the last call made. */
static cls_status run_path(const char *path)
{
    cls_scene *scene = NULL;
    cls_status s = cls_scene_create(&scene);
    if (s != CLS_OK)
        return s;
    s = cls_scene_load_gltf(scene, path, NULL);
    if (s == CLS_OK) {
        /* Coarse: at most 21^3 lattice nodes, so one input stays cheap. */
        cls_points_options popt = {0};
        popt.spacing_rel = 1.0 / 20.0;
        popt.max_points = 20000;
        cls_points *pts = NULL;
        s = cls_points_create(scene, &popt, &pts);
        if (s == CLS_OK && cls_points_count(pts) == 0)
            abort(); /* cls_points_create promises at least one point on success */
        cls_points_destroy(pts);
    }
    if (s != CLS_OK && cls_last_error()[0] == '\0')
        abort(); /* every failure must say why */
    cls_scene_destroy(scene);
    return s;
}

#ifndef CLS_FUZZ_REPLAY_MAIN

static char g_dir[4096];
static char g_gltf[4200], g_glb[4200];

static void cleanup(void)
{
    unlink(g_gltf);
    unlink(g_glb);
    rmdir(g_dir);
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    const char *tmp = getenv("TMPDIR");
    snprintf(g_dir, sizeof g_dir, "%s/fuzz_gltf.XXXXXX", tmp && *tmp ? tmp : "/tmp");
    if (!mkdtemp(g_dir)) {
        perror("fuzz_gltf: mkdtemp");
        exit(1);
    }
    snprintf(g_gltf, sizeof g_gltf, "%s/in.gltf", g_dir);
    snprintf(g_glb, sizeof g_glb, "%s/in.glb", g_dir);
    atexit(cleanup);
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *force = getenv("FUZZ_GLTF_EXT");
    int glb = size >= 4 && memcmp(data, "glTF", 4) == 0;
    if (force && strcmp(force, "glb") == 0)
        glb = 1;
    else if (force && strcmp(force, "gltf") == 0)
        glb = 0;
    const char *path = glb ? g_glb : g_gltf;
    fuzz_run_input(path, data, size, run_path);
    return 0;
}

#else /* CLS_FUZZ_REPLAY_MAIN */

int main(int argc, char **argv)
{
    return fuzz_replay_main(argc, argv,
                            "Loads each .gltf or .glb and fills it with points, as the fuzz "
                            "target does",
                            run_path);
}

#endif
