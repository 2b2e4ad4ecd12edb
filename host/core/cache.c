/* The result cache (core/cache.h). An entry is one file:
 *
 *   "CLSCACHE"  8 bytes
 *   format      u32, CACHE_FORMAT
 *   byte order  u32, 0x01020304 as this host writes it
 *   key bytes   u32, then 4 bytes of zero
 *   payload     u64 bytes, then its u64 checksum (cls__hash64)
 *   the key text, then the payload.
 *
 * A reader trusts nothing: the size must be exactly that of this key and
 * payload, every header field must match, the key must be the same text, and
 * the checksum must agree; anything else is a miss, and the caller computes
 * and rewrites the entry. */
#define _POSIX_C_SOURCE 200809L
#define _DEFAULT_SOURCE
#include "core/cache.h"
#include "core/core.h"

#include <errno.h>
#include <fcntl.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define CACHE_FORMAT 1u
#define CACHE_ORDER 0x01020304u
#define HEADER_BYTES 40
#define KEY_MAX 8192

int cls__cache_dir(const char *given, char *dir, size_t cap)
{
    const char *env = getenv("CLSCATTER_CACHE_DIR"), *xdg = getenv("XDG_CACHE_HOME"),
               *home = getenv("HOME");
    int n = -1;
    if (given)
        n = *given ? snprintf(dir, cap, "%s", given) : -1;
    else if (env)
        n = *env ? snprintf(dir, cap, "%s", env) : -1;
    else if (xdg && *xdg)
        n = snprintf(dir, cap, "%s/clscatter", xdg);
    else if (home && *home)
        n = snprintf(dir, cap, "%s/.cache/clscatter", home);
    if (n <= 0 || (size_t)n >= cap) { /* none, or too long to use */
        if (cap)
            dir[0] = '\0';
        return 0;
    }
    return 1;
}

static uint64_t rotl(uint64_t x, int r) { return (x << r) | (x >> (64 - r)); }

uint64_t cls__hash64(uint64_t h, const void *p, size_t n)
{
    const uint64_t P1 = 0x9e3779b185ebca87ull, P2 = 0xc2b2ae3d27d4eb4full;
    const unsigned char *b = p;
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
        uint64_t w;
        memcpy(&w, b + i, 8);
        h = rotl(h ^ (w * P2), 31) * P1;
    }
    uint64_t w = 0;
    memcpy(&w, b + i, n - i);
    h = rotl(h ^ ((w ^ (uint64_t)(n - i) << 56) * P2), 31) * P1;
    h ^= (uint64_t)n;
    h ^= h >> 33; /* avalanche (the xxHash64 finaliser) */
    h *= P2;
    h ^= h >> 29;
    h *= 0x165667b19e3779f9ull;
    h ^= h >> 32;
    return h;
}

int cls__cache_path(const char *dir, const char *name, const char *key, char *path, size_t cap)
{
    uint64_t h = cls__hash64(CLS__HASH64_SEED, key, strlen(key));
    int n = snprintf(path, cap, "%s/%s-%016llx.bin", dir, name, (unsigned long long)h);
    return n > 0 && (size_t)n < cap;
}

static void note_set(char *note, size_t cap, const char *fmt, const char *a, const char *b)
{
    if (note && cap)
        snprintf(note, cap, fmt, a, b);
}

static void header_make(unsigned char h[HEADER_BYTES], size_t key_len, size_t bytes,
                        uint64_t sum)
{
    uint32_t u[4] = {CACHE_FORMAT, CACHE_ORDER, (uint32_t)key_len, 0};
    uint64_t v[2] = {(uint64_t)bytes, sum};
    memcpy(h, "CLSCACHE", 8);
    memcpy(h + 8, u, sizeof u);
    memcpy(h + 24, v, sizeof v);
}

/* Reads exactly n bytes (1), or fails (0). */
static int read_all(int fd, void *p, size_t n)
{
    unsigned char *b = p;
    while (n) {
        ssize_t r = read(fd, b, n);
        if (r < 0 && errno == EINTR)
            continue;
        if (r <= 0)
            return 0;
        b += r;
        n -= (size_t)r;
    }
    return 1;
}

static int write_all(int fd, const void *p, size_t n)
{
    const unsigned char *b = p;
    while (n) {
        ssize_t r = write(fd, b, n);
        if (r < 0 && errno == EINTR)
            continue;
        if (r <= 0)
            return 0;
        b += r;
        n -= (size_t)r;
    }
    return 1;
}

int cls__cache_load(const char *dir, const char *name, const char *key, void *payload,
                    size_t bytes, char *note, size_t cap)
{
    char path[4096];
    const size_t key_len = strlen(key);
    if (!dir || !*dir || key_len > KEY_MAX || !cls__cache_path(dir, name, key, path, sizeof path)) {
        note_set(note, cap, "no cache%s%s", "", "");
        return 0;
    }
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        note_set(note, cap, "%s%s", errno == ENOENT ? "not cached yet" : "cannot open: ",
                 errno == ENOENT ? "" : strerror(errno));
        return 0;
    }
    struct stat st;
    unsigned char head[HEADER_BYTES], want[HEADER_BYTES];
    char *key_read = malloc(key_len + 1);
    const char *why = NULL;
    if (!key_read)
        why = "out of memory";
    else if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode))
        why = "not a regular file";
    else if ((uint64_t)st.st_size != (uint64_t)HEADER_BYTES + key_len + bytes)
        why = "wrong size (truncated or another entry)";
    else if (!read_all(fd, head, sizeof head) || !read_all(fd, key_read, key_len))
        why = "unreadable";
    else {
        uint64_t sum;
        memcpy(&sum, head + 32, sizeof sum); /* compared below, with the payload's */
        header_make(want, key_len, bytes, sum);
        if (memcmp(head, want, sizeof head) != 0)
            why = "foreign header (another format, byte order or size)";
        else if (memcmp(key_read, key, key_len) != 0)
            why = "another key";
        else if (!read_all(fd, payload, bytes))
            why = "unreadable";
        else if (cls__hash64(CLS__HASH64_SEED, payload, bytes) != sum)
            why = "checksum mismatch (corrupt)";
    }
    close(fd);
    free(key_read);
    if (why) {
        note_set(note, cap, "refused: %s%s", why, "");
        return 0;
    }
    note_set(note, cap, "%s%s", path, "");
    return 1;
}

/* mkdir -p dir, new folders private to the user (as XDG asks of its base
 * folders); 1 when dir is a folder afterwards. */
static int make_dirs(const char *dir)
{
    char p[4096];
    int n = snprintf(p, sizeof p, "%s", dir);
    if (n <= 0 || (size_t)n >= sizeof p)
        return 0;
    for (char *s = p + 1; *s; ++s) {
        if (*s != '/')
            continue;
        *s = '\0';
        if (mkdir(p, 0700) != 0 && errno != EEXIST)
            return 0;
        *s = '/';
    }
    if (mkdir(p, 0700) != 0 && errno != EEXIST)
        return 0;
    struct stat st;
    return stat(p, &st) == 0 && S_ISDIR(st.st_mode);
}

int cls__cache_store(const char *dir, const char *name, const char *key, const void *payload,
                     size_t bytes, char *note, size_t cap)
{
    static atomic_uint counter;
    char path[4096], tmp[4096 + 64];
    const size_t key_len = strlen(key);
    if (!dir || !*dir || key_len > KEY_MAX || !cls__cache_path(dir, name, key, path, sizeof path)) {
        note_set(note, cap, "no cache%s%s", "", "");
        return 0;
    }
    if (!make_dirs(dir)) {
        note_set(note, cap, "%s: cannot make the folder: %s", dir, strerror(errno));
        return 0;
    }
    cls_temp_remove_stale(path); /* the leftovers of writers that died */
    /* ".cls-<pid>-" as every temporary name (core/tempfile.c), so that
     * cls_temp_remove_stale knows it; the counter tells threads apart */
    const char *base = strrchr(path, '/') + 1;
    snprintf(tmp, sizeof tmp, "%s/.cls-%ld-%u-%s", dir, (long)getpid(),
             atomic_fetch_add(&counter, 1u), base);
    int fd = open(tmp, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd < 0) {
        note_set(note, cap, "%s: not writable: %s", dir, strerror(errno));
        return 0;
    }
    unsigned char head[HEADER_BYTES];
    header_make(head, key_len, bytes, cls__hash64(CLS__HASH64_SEED, payload, bytes));
    int ok = write_all(fd, head, sizeof head) && write_all(fd, key, key_len) &&
             write_all(fd, payload, bytes);
    int e = errno;
    if (close(fd) != 0 && ok) {
        ok = 0;
        e = errno;
    }
    if (ok && rename(tmp, path) != 0) {
        ok = 0;
        e = errno;
    }
    if (!ok) {
        unlink(tmp);
        note_set(note, cap, "%s: writing failed: %s", path, strerror(e));
        return 0;
    }
    note_set(note, cap, "%s%s", path, "");
    return 1;
}
