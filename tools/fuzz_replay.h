/* The main of a fuzz target's replay program (CLS_FUZZ_REPLAY_MAIN): each file
 * named on the command line goes through the target's body, one line a file.
 * tools/sanitize.sh and tools/fuzz.sh run these on corpora and findings. */
#ifndef CLS_FUZZ_REPLAY_H
#define CLS_FUZZ_REPLAY_H

#include "clscatter.h"

#include <stdio.h>

/* Exit 0 unless a check or a sanitizer stops it; 2 without files. */
static int fuzz_replay_main(int argc, char **argv, const char *what,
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
