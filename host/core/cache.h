/* A folder of results that do not change between runs (the cone-averaged
 * phase tables), each file keyed by the full text of its inputs and checked
 * on every read. Private. */
#ifndef CLS_CORE_CACHE_H
#define CLS_CORE_CACHE_H

#include <stddef.h>
#include <stdint.h>

/* The cache folder, by the first rule that applies: `given` when not NULL
 * ("" = no cache); else $CLSCATTER_CACHE_DIR when set (set and empty = no
 * cache); else $XDG_CACHE_HOME/clscatter; else $HOME/.cache/clscatter.
 * Writes the folder to dir and returns 1, or returns 0 (dir = "") when there
 * is none. */
int cls__cache_dir(const char *given, char *dir, size_t cap);

/* 64-bit hash of n bytes, continued from h (start from CLS__HASH64_SEED): a
 * check against truncation and corruption, not against a forger. */
#define CLS__HASH64_SEED 0x9e3779b97f4a7c15ull
uint64_t cls__hash64(uint64_t h, const void *p, size_t n);

/* The file of `key` in dir: "dir/NAME-<16 hex digits of the key's hash>.bin". */
int cls__cache_path(const char *dir, const char *name, const char *key, char *path, size_t cap);

/* Reads the entry of key into payload (exactly `bytes`). Returns 1 when the
 * file exists, its header carries this format, exactly this key and this
 * payload size, and the payload's checksum matches; else 0, with why in note
 * ("not cached yet", or "refused: " and the check that failed); the path on
 * success. Never records an error. */
int cls__cache_load(const char *dir, const char *name, const char *key, void *payload,
                    size_t bytes, char *note, size_t cap);

/* Writes the entry of key (creating dir and its parents as needed) under a
 * temporary name in dir, then renames it over the entry, so that a reader
 * sees the old file or the whole new one. Returns 1 on success (the path in
 * note), else 0 with why in note; nothing is left behind on failure. Never records an error. */
int cls__cache_store(const char *dir, const char *name, const char *key, const void *payload,
                     size_t bytes, char *note, size_t cap);
#endif
