#!/usr/bin/env bash
# A new view from saved points (issue 11, target 3: <= 1 s wall, start-up
# included): the wall time and CPU-seconds (user + sys) of
#   clscatter render --points P.ply -o view.png --res 640x480
# median of N runs (default 5) in each state of the two caches:
#   warm       the phase-table cache (CLSCATTER_CACHE_DIR) and PoCL's kernel
#              cache both hold this run's entries
#   cold       an empty phase-table cache (the table is computed and written)
#   no-cache   --no-cache (computed, nothing read or written)
#   first      both caches empty: the kernels are built too (PoCL)
# Usage: tools/view_bench.sh [--points P.ply] [--runs N] [--bin CLSCATTER]
# Without --points the built-in cloud is solved once first (about 25 s). Uses
# ${CLS_BUILD_DIR:-build}/clscatter unless --bin names another (built already).
# Timings on a shared machine are noisy: compare CPU-seconds, and runs made side
# by side.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${CLS_BUILD_DIR:-build}/clscatter
points="" runs=5
while [ $# -gt 0 ]; do
  case "$1" in
    --points) points=$2; shift 2 ;;
    --runs) runs=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    *) echo "usage: $0 [--points P.ply] [--runs N] [--bin CLSCATTER]" >&2; exit 2 ;;
  esac
done
[ -x "$bin" ] || { echo "$0: $bin is not built (tools/build.sh)" >&2; exit 1; }
[ -x /usr/bin/time ] || { echo "$0: needs /usr/bin/time (apt-get install time)" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
pocl_warm=$work/pocl-warm
mkdir -p "$pocl_warm"
if [ -z "$points" ]; then
  points=$work/points.ply
  echo "solving the built-in cloud into $points ..." >&2
  POCL_CACHE_DIR=$pocl_warm CLSCATTER_CACHE_DIR= "$bin" solve -o "$points" --quiet
fi

# one run: prints "WALL CPU" (seconds); $1 = phase cache folder ("" = none),
# $2 = PoCL cache folder, the rest extra options
one() {
  local cache=$1 pocl=$2
  shift 2
  CLSCATTER_CACHE_DIR=$cache POCL_CACHE_DIR=$pocl /usr/bin/time -f "%e %U %S" -o "$work/t" \
    "$bin" render --points "$points" -o "$work/view.png" --res 640x480 --quiet \
    --stats "$work/stats.json" "$@" >/dev/null
  awk '{printf "%.3f %.3f\n", $1, $2 + $3}' "$work/t"
}

median() { sort -n | awk '{v[NR] = $1} END {print v[int((NR + 1) / 2)]}'; }

# N runs of a state; $1 = name, $2 = what to do before each run ("warm",
# "cold", "nocache", "first")
state() {
  local name=$1 how=$2 i cache pocl
  : >"$work/runs"
  for ((i = 0; i < runs; ++i)); do
    cache=$work/phase-warm pocl=$pocl_warm
    case "$how" in
      cold) cache=$work/phase-cold-$i ;;
      nocache) ;; # the warm folder, which --no-cache must leave unread
      first) cache=$work/phase-first-$i pocl=$work/pocl-first-$i; mkdir -p "$pocl" ;;
    esac
    if [ "$how" = nocache ]; then one "$cache" "$pocl" --no-cache >>"$work/runs"
    else one "$cache" "$pocl" >>"$work/runs"; fi
  done
  local wall cpu note
  wall=$(cut -d' ' -f1 "$work/runs" | median)
  cpu=$(cut -d' ' -f2 "$work/runs" | median)
  note=$(sed -n 's/.*"phase_table": "\([^",]*\).*/\1/p' "$work/stats.json" | cut -c1-40)
  printf "%-10s %8s %8s   %s\n" "$name" "$wall" "$cpu" "$note"
}

echo "render --points $(basename "$points") 640x480, median of $runs ($bin)"
printf "%-10s %8s %8s   %s\n" state "wall s" "cpu s" "phase table (last run)"
one "$work/phase-warm" "$pocl_warm" >/dev/null # fills both warm caches
state warm warm
state cold cold
if "$bin" --help 2>&1 | grep -q -- --no-cache; then state no-cache nocache
else echo "no-cache   (this clscatter has no --no-cache: no phase-table cache)"; fi
state first first
