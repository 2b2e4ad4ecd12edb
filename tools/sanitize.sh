#!/usr/bin/env bash
# Builds with AddressSanitizer + UndefinedBehaviorSanitizer (CLS_SANITIZE=ON) into
# ${CLS_BUILD_DIR:-build-asan}, runs every test there, then loads every file of the
# shared glTF sets (../shared/assets/invalid and models, when present) through the
# fuzz target's body (fuzz_gltf_replay: load, then fill with points). Any report
# from a sanitizer fails the run. Extra arguments go to the CMake configure step.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
export CLS_BUILD_DIR=${CLS_BUILD_DIR:-build-asan}
bash tools/build.sh -DCLS_SANITIZE=ON "$@"
dir=$CLS_BUILD_DIR

# Leaks are reported, except PoCL's own when it compiles a kernel on its device
# thread (tools/lsan.supp says which and why). Matching that needs whole stacks:
# libpocl and libLLVM keep no frame pointers, so the fast unwinder stops one frame
# above operator new (fast_unwind_on_malloc=0; LLVM stacks are deep, hence 128).
export ASAN_OPTIONS=detect_leaks=1:fast_unwind_on_malloc=0:malloc_context_size=128
export LSAN_OPTIONS=suppressions=$root/tools/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
# A render of a shared asset takes 1-2 s normally and up to a minute under ASan on
# a loaded 2-core machine: give each run of test_assets five minutes here.
export CLS_ASSETS_TIMEOUT=${CLS_ASSETS_TIMEOUT:-300}
export POCL_CACHE_DIR=$(mktemp -d)
trap 'rm -rf "$POCL_CACHE_DIR"' EXIT

# LeakSanitizer's tracer thread sometimes dies at a test's exit, on a signal,
# with no report (google/sanitizers#1353: "Tracer caught signal 11",
# "LeakSanitizer has encountered a fatal error"); the test's own checks have
# passed by then. Only then are the failed tests run once more; any sanitizer
# report or failing check fails the run.
log_ctest=$dir/ctest.log
if ! ctest --test-dir "$dir" --output-on-failure -j "$(nproc)" 2>&1 | tee "$log_ctest"; then
  if grep -q "LeakSanitizer has encountered a fatal error" "$log_ctest" &&
     ! grep -qE "ERROR: (AddressSanitizer|LeakSanitizer: detected)|runtime error:|FAILED  \]" \
       "$log_ctest"; then
    echo "sanitize: LeakSanitizer's tracer crashed without a report; the failed tests once more:"
    ctest --test-dir "$dir" --output-on-failure --rerun-failed
  else
    exit 1
  fi
fi

assets=../shared/assets
files=()
for sub in invalid models; do
  [ -d "$assets/$sub" ] || continue
  while IFS= read -r -d '' f; do files+=("$f"); done \
    < <(find "$assets/$sub" -type f \( -name '*.gltf' -o -name '*.glb' \) -print0 | sort -z)
done
if [ ${#files[@]} -eq 0 ]; then
  echo "sanitize: no glTF assets under $assets, skipping the file sets"
else
  log=$dir/fuzz_gltf_replay.log
  if ! "$dir/fuzz_gltf_replay" "${files[@]}" >"$log" 2>&1; then
    tail -n 60 "$log"
    echo "sanitize: fuzz_gltf_replay failed on the glTF sets (full log: $log)" >&2
    exit 1
  fi
  echo "sanitize: ${#files[@]} glTF files loaded under ASan+UBSan without a report:" \
       "$(grep -c ': ok$' "$log") loaded, $(grep -vc ': ok$' "$log") refused"
fi
