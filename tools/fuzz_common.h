/* What the fuzz targets over files share: a fuzzer's input written to the file
 * the reader opens, and the main of a target's replay program
 * (CLS_FUZZ_REPLAY_MAIN), which sends each file named on the command line
 * through the target's body, one line a file (tools/sanitize.sh and
 * tools/fuzz.sh run these on corpora and findings). */
#ifndef CLS_FUZZ_COMMON_H
#define CLS_FUZZ_COMMON_H

#include "clscatter.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

/* Writes the input to path, runs it, removes the file; aborts (a finding)
 * when the input cannot be written. */
static inline void fuzz_run_input(const char *path, const uint8_t *data, size_t size,
                                  cls_status (*run)(const char *path))
{
    FILE *f = fopen(path, "wb");
    if (!f || (size && fwrite(data, 1, size, f) != size) || fclose(f) != 0) {
        perror(path);
        abort();
    }
    run(path);
    unlink(path);
}

/* Exit 0 unless a check or a sanitizer stops it; 2 without files. */
static inline int fuzz_replay_main(int argc, char **argv, const char *what,
                            cls_status (*run)(const char *path))
{
    if (argc < 2) {
        fprintf(stderr, "usage: %s FILE...\n%s; prints one line a file. Exit 0 unless a check "
                        "or a sanitizer stops it.\n",
                argv[0], what);
        return 2;
    }
    for (int i = 1; i < argc; i++) {
        cls_status s = run(argv[i]);
        printf("%s: %s%s%s\n", argv[i], cls_status_string(s), s == CLS_OK ? "" : ": ",
               s == CLS_OK ? "" : cls_last_error());
    }
    return 0;
}

#endif
