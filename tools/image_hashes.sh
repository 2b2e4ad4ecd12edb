#!/usr/bin/env bash
# Renders a fixed set of scenes (the built-in cloud under each phase model and
# iteration, the Lorenz-Mie effects, the path tracer, a saved-points re-render,
# the density export and, when the shared assets are beside the repository, the
# bunny) and prints one SHA-256 a file. EXR files carry the time they were
# written (the capDate attribute), which is blanked before hashing; everything
# else is hashed as written. Two builds that print the same lines make
# bit-identical images: a refactor is checked by running this on the
# build before and after and comparing (diff) the two listings.
# Usage: tools/image_hashes.sh [CLSCATTER_BINARY] [OUTDIR]
#        (defaults: build/clscatter, a temporary folder removed afterwards)
set -euo pipefail
cd "$(dirname "$0")/.."
cls=$(realpath "${1:-build/clscatter}")
if [ -n "${2:-}" ]; then
  out=$2
  mkdir -p "$out"
else
  out=$(mktemp -d)
  trap 'rm -rf "$out"' EXIT
fi
export POCL_CACHE_DIR=${POCL_CACHE_DIR:-$(mktemp -d)}
small=(--res 160x120 --quiet)
r() { local name=$1; shift; "$cls" "$@" >/dev/null; }

r cloud         render -o "$out/cloud.exr" "${small[@]}" --export-density "$out/cloud.density"
r cloud-hg      render -o "$out/cloud-hg.exr" "${small[@]}" --phase hg:0.85
r cloud-hgtab   render -o "$out/cloud-hgtab.exr" "${small[@]}" --phase hg-table:0.85 --passes 3
r cloud-iso     render -o "$out/cloud-iso.exr" "${small[@]}" --phase isotropic
r cloud-thesis  render -o "$out/cloud-thesis.exr" "${small[@]}" --iteration thesis --passes 3
r cloud-draine  render -o "$out/cloud-draine.exr" "${small[@]}" --phase draine:20 --passes 3
r glory         render -o "$out/glory.exr" --res 160x160 --quiet \
                --camera 0,0.76,8:0,0.76,0:12 --sun-dir 0,0,-1 --sigma-e 4r
r fogbow        render -o "$out/fogbow.exr" --res 160x120 --quiet \
                --camera 0,0.6,0.9:0,0.6,-1:100 --sun-dir 0,0,-1 --sigma-e 4r
r silver        render -o "$out/silver-lining.exr" --res 160x120 --quiet \
                --camera 0,10.4,52:0,0.76,0:3.2 --sun-dir 0,0.18,1 --sigma-e 30r
r pathtrace     render -o "$out/pathtrace.exr" "${small[@]}" --method pathtrace --spp 16
r pathtrace-hg  render -o "$out/pathtrace-hg.exr" "${small[@]}" --method pathtrace --spp 8 \
                --phase hg:0.85 --albedo 0.9
r solve         solve -o "$out/points.ply" --quiet --spacing 0.05r --passes 4
r points        render --points "$out/points.ply" -o "$out/points.exr" "${small[@]}" \
                --camera 2,1.5,5:0,0.5,0:35
r png           render -o "$out/cloud.png" "${small[@]}" --passes 2
bunny=../shared/assets/models/stanford-bunny/stanford-bunny.glb
if [ -f "$bunny" ]; then
  r bunny render "$bunny" -o "$out/bunny.exr" "${small[@]}"
fi
cd "$out"
for f in *.exr *.png *.ply *.density*; do
  case $f in
    *.exr) h=$(perl -0777 -pe 's/(capDate\0string\0.{4})[0-9: ]{19}/$1 . ("0" x 19)/se' "$f" |
               sha256sum) ;;
    *) h=$(sha256sum < "$f") ;;
  esac
  echo "${h%% *}  $f"
done | sort -k2
