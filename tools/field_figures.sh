#!/usr/bin/env bash
# Renders the README's before/after figures of the density field (issue 12)
# into docs/: for the built-in cloud, the silver lining (sun behind the cloud,
# as tools/effects.sh) and, given --bunny FILE, the Stanford bunny, each at
# 320x240 as field-NAME-before.png (--density-field off: the density and
# direct light resampled from the points), field-NAME-after.png (the default)
# and field-NAME-pathtrace.png (the path tracer on the same field, 256 spp).
# Usage: tools/field_figures.sh [--bunny FILE.glb] [OUTDIR] (default docs/)
# It builds clscatter incrementally in ${CLS_BUILD_DIR:-build} and installs
# nothing; each figure solves once (saved points) and renders three times.
set -euo pipefail
cd "$(dirname "$0")/.."
bunny=
if [ "${1:-}" = "--bunny" ]; then
  bunny=$2
  shift 2
  [ -f "$bunny" ] || { echo "field_figures: $bunny: no such file" >&2; exit 2; }
fi
out=${1:-docs}
dir=${CLS_BUILD_DIR:-build}
[ -f "$dir/CMakeCache.txt" ] || cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$dir" -j "$(nproc)" --target clscatter_cli >/dev/null
cls=$dir/clscatter
mkdir -p "$out"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# figure NAME EXPOSURE [SCENE] [options...]: solve once, render three ways.
figure() {
  local name=$1 exposure=$2
  shift 2
  local t0=$SECONDS
  "$cls" solve "$@" -o "$tmp/$name.ply" 2>/dev/null
  local view=("--res" "320x240" "--exposure" "$exposure")
  [ -n "${CAMERA:-}" ] && view+=("--camera" "$CAMERA")
  "$cls" render --points "$tmp/$name.ply" "${view[@]}" --density-field off \
    -o "$out/field-$name-before.png" 2>/dev/null
  "$cls" render --points "$tmp/$name.ply" "${view[@]}" -o "$out/field-$name-after.png" 2>/dev/null
  "$cls" render --points "$tmp/$name.ply" "${view[@]}" --method pathtrace --spp 256 \
    -o "$out/field-$name-pathtrace.png" 2>/dev/null
  echo "field_figures: $out/field-$name-{before,after,pathtrace}.png ($((SECONDS - t0)) s)"
}

CAMERA= figure cloud 8
CAMERA=0,10.4,52:0,0.76,0:3.2 figure silver 3 --sun-dir 0,0.18,1 --sigma-e 30r
if [ -n "$bunny" ]; then
  CAMERA= figure bunny 8 "$bunny"
fi
