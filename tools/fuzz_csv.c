/* libFuzzer target for the phase-table CSV parser (cls__phase_parse_csv, the
 * reader behind --phase table:FILE and the built-in Mie table).
 *
 * Each input is parsed from memory. A table the parser accepts must be what
 * host/io/io.h promises: at least two rows, angles increasing from 0 to pi, and
 * finite, non-negative normalised values; anything else aborts, and so does a
 * failure without a message. The table is freed either way (leaks are findings).
 *
 * Built by CLS_FUZZ=ON as fuzz_csv (-fsanitize=fuzzer,address,undefined; see
 * tools/fuzz.sh csv). Built with CLS_FUZZ_REPLAY_MAIN (target fuzz_csv_replay, in
 * the CLS_SANITIZE and CLS_FUZZ builds) it is a plain program that runs the same
 * body on files given on the command line. */
#define _POSIX_C_SOURCE 200809L
#include "io/io.h"
#include "fuzz_common.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static cls_status run_bytes(const uint8_t *data, size_t size, const char *name)
{
    cls__phase_csv t;
    memset(&t, 0, sizeof t);
    cls_status s = cls__phase_parse_csv((const char *)data, size, name, &t);
    if (s == CLS_OK) {
        const double pi = 3.14159265358979323846;
        if (t.n < 2 || !t.theta || !t.val || !(fabs(t.theta[0]) <= 1e-9) ||
            !(fabs(t.theta[t.n - 1] - pi) <= 1e-9))
            abort();
        for (size_t i = 0; i < t.n; i++) {
            if (i && !(t.theta[i] > t.theta[i - 1]))
                abort();
            for (int c = 0; c < 3; c++)
                if (!(isfinite(t.val[3 * i + c]) && t.val[3 * i + c] >= 0))
                    abort();
        }
    } else if (cls_last_error()[0] == '\0') {
        abort(); /* every failure must say why */
    }
    cls__phase_free_csv(&t);
    return s;
}

#ifndef CLS_FUZZ_REPLAY_MAIN

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    run_bytes(data, size, "fuzz.csv");
    return 0;
}

#else /* CLS_FUZZ_REPLAY_MAIN */

/* The whole file (free it); NULL when it cannot be read. */
static uint8_t *slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    size_t cap = 4096, n = 0;
    uint8_t *buf = malloc(cap);
    for (size_t got; buf && (got = fread(buf + n, 1, cap - n, f)) > 0;) {
        n += got;
        if (n == cap) {
            uint8_t *nb = realloc(buf, cap *= 2);
            if (!nb)
                free(buf);
            buf = nb;
        }
    }
    fclose(f);
    *len = n;
    return buf;
}

/* One file's bytes through the target's body (CLS_ERROR_IO: unreadable). */
static cls_status run_file(const char *path)
{
    size_t len = 0;
    uint8_t *data = slurp(path, &len);
    if (!data) {
        fprintf(stderr, "%s: cannot read\n", path);
        return CLS_ERROR_IO;
    }
    cls_status s = run_bytes(data, len, path);
    free(data);
    return s;
}

int main(int argc, char **argv)
{
    return fuzz_replay_main(argc, argv,
                            "Parses each file's bytes as a phase table, as the fuzz target does",
                            run_file);
}

#endif
