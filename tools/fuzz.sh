#!/usr/bin/env bash
# Fuzzes one reader with libFuzzer: tools/fuzz.sh [TARGET] [SECONDS]
#
#   TARGET   gltf (default): the glTF adapter, then the inside test (tools/fuzz_gltf.c)
#            ply: the PLY point reader, and its writer on what it reads (tools/fuzz_ply.c)
#            csv: the phase-table CSV parser (tools/fuzz_csv.c)
#   SECONDS  how long to run (default 60). A number alone is the older form:
#            tools/fuzz.sh 300 fuzzes gltf for 300 s.
#
# Builds the libFuzzer target fuzz_TARGET (-DCLS_FUZZ=ON, clang,
# -fsanitize=fuzzer,address,undefined) into ${CLS_BUILD_DIR:-build-fuzz} and runs it
# for SECONDS on one core. The corpus starts from seeds in a fresh folder under
# ${TMPDIR:-/tmp} (never in the repository): for gltf the .gltf/.glb files of
# ../shared/assets/models and ../shared/assets/invalid (when present) and a few small
# files made here; for ply and csv only small valid and broken files this script
# writes itself. That folder also keeps the log, the grown corpus and every crash,
# timeout, OOM or leak input. libFuzzer runs in fork mode (one worker) and goes on
# after a finding, so one run can report several.
#
# Prints the number of executions, the corpus size and the findings at the end;
# exits 1 when there is a finding. Reproduce one with: build-fuzz/fuzz_TARGET FILE
# (stack included), or build-fuzz/fuzz_TARGET_replay FILE.
# Environment: FUZZ_ARGS adds libFuzzer flags; FUZZ_SEED_DIRS (colon-separated
# folders, e.g. an earlier run's corpus) adds seeds; FUZZ_GLTF_EXT=glb|gltf forces
# the file name extension the gltf target writes (default: .glb for GLB magic, else
# .gltf).
set -euo pipefail
cd "$(dirname "$0")/.."
usage() { echo "usage: tools/fuzz.sh [gltf|ply|csv] [SECONDS]" >&2; exit 2; }
target=gltf secs=60
case $# in
  0) ;;
  1) case $1 in '' | *[!0-9]*) target=$1 ;; *) secs=$1 ;; esac ;;
  2) target=$1 secs=$2 ;;
  *) usage ;;
esac
case $target in gltf | ply | csv) ;; *) usage ;; esac
case $secs in '' | *[!0-9]*) usage ;; esac

bash tools/install-deps.sh clang libclang-rt-14-dev
dir=${CLS_BUILD_DIR:-build-fuzz}
CC=clang CXX=clang++ cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCLS_FUZZ=ON \
  -DCLS_BUILD_TESTS=OFF -DCLS_BUILD_TOOLS=OFF >/dev/null
cmake --build "$dir" --target "fuzz_$target" -j "$(nproc)"
fuzzer=$PWD/$dir/fuzz_$target

work=$(mktemp -d "${TMPDIR:-/tmp}/clscatter-fuzz-$target.XXXXXX")
corpus=$work/corpus seeds=$work/seeds art=$work/artifacts dict=$work/$target.dict
mkdir -p "$corpus" "$seeds" "$art" "$work/tmp"
n=0 maxlen=4096

# Extra seeds from FUZZ_SEED_DIRS (files up to maxlen bytes).
add_seed_dirs() {
  local d f
  IFS=: read -r -a extra <<<"${FUZZ_SEED_DIRS:-}"
  for d in "${extra[@]}"; do
    [ -d "$d" ] || continue
    while IFS= read -r -d '' f; do
      n=$((n + 1))
      cp "$f" "$seeds/$(printf %03d $n)-x-$(basename "$f")"
    done < <(find "$d" -maxdepth 1 -type f -size -"$((maxlen + 1))"c -print0)
  done
}

# ================================================================ gltf
seeds_gltf() {
  local sub f sz
  for sub in models invalid; do
    [ -d "../shared/assets/$sub" ] || continue
    while IFS= read -r -d '' f; do
      n=$((n + 1))
      cp "$f" "$seeds/$(printf %03d $n)-$(basename "$f")"
      sz=$(stat -c %s "$f")
      [ "$sz" -le "$maxlen" ] || maxlen=$sz
    done < <(find "../shared/assets/$sub" -type f \( -name '*.gltf' -o -name '*.glb' \) -print0 | sort -z)
  done
  add_seed_dirs

  le32() { local v=$1; printf "\\x$(printf %02x $((v & 255)))\\x$(printf %02x $((v >> 8 & 255)))\\x$(printf %02x $((v >> 16 & 255)))\\x$(printf %02x $((v >> 24 & 255)))"; }
  # A closed tetrahedron: 4 float VEC3 positions (48 bytes), 12 uint16 indices (24 bytes).
  tetra_bin() {
    printf '\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00'  # 0 0 0
    printf '\x00\x00\x80\x3f\x00\x00\x00\x00\x00\x00\x00\x00'  # 1 0 0
    printf '\x00\x00\x00\x00\x00\x00\x80\x3f\x00\x00\x00\x00'  # 0 1 0
    printf '\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x80\x3f'  # 0 0 1
    printf '\x00\x00\x02\x00\x01\x00\x00\x00\x01\x00\x03\x00\x00\x00\x03\x00\x02\x00\x01\x00\x02\x00\x03\x00'
  }
  b64=$(tetra_bin | base64 -w0)
  views='"bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":48},{"buffer":0,"byteOffset":48,"byteLength":24}]'
  accs='"accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,1]},{"bufferView":1,"componentType":5123,"count":12,"type":"SCALAR"}]'
  mesh='"meshes":[{"name":"cloud","primitives":[{"attributes":{"POSITION":0},"indices":1}]}]'
  asset='"asset":{"version":"2.0"}'
  printf '{%s,"buffers":[{"byteLength":72,"uri":"data:application/octet-stream;base64,%s"}],%s,%s,%s}\n' \
    "$asset" "$b64" "$views" "$accs" "$mesh" >"$seeds/gen-tetra.gltf"
  # The same as a .glb: JSON chunk padded with spaces, then the BIN chunk.
  json=$(printf '{%s,"buffers":[{"byteLength":72}],%s,%s,%s}' "$asset" "$views" "$accs" "$mesh")
  while [ $((${#json} % 4)) -ne 0 ]; do json="$json "; done
  {
    printf 'glTF'; le32 2; le32 $((12 + 8 + ${#json} + 8 + 72))
    le32 ${#json}; printf 'JSON'; printf '%s' "$json"
    le32 72; printf 'BIN\x00'; tetra_bin
  } >"$seeds/gen-tetra.glb"
  # Node hierarchy (matrix and TRS), two instances, a camera and a directional light.
  printf '{%s,"extensionsUsed":["KHR_lights_punctual"],"extensions":{"KHR_lights_punctual":{"lights":[{"type":"directional","color":[1,0.9,0.8],"intensity":2}]}},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"name":"root","matrix":[2,0,0,0,0,2,0,0,0,0,2,0,1,2,3,1],"children":[1,2,3,4]},{"mesh":0,"translation":[3,0,0],"rotation":[0,0.7071068,0,0.7071068],"scale":[1,2,1]},{"mesh":0,"name":"second"},{"camera":0,"translation":[0,0,10]},{"extensions":{"KHR_lights_punctual":{"light":0}},"rotation":[-0.3826834,0,0,0.9238795]}],"cameras":[{"type":"perspective","perspective":{"yfov":0.8,"znear":0.1}}],"buffers":[{"byteLength":72,"uri":"data:application/octet-stream;base64,%s"}],%s,%s,%s}\n' \
    "$asset" "$b64" "$views" "$accs" "$mesh" >"$seeds/gen-scene.gltf"
  # Strip and fan modes over the same data, plus a sparse accessor without a bufferView.
  printf '{%s,"buffers":[{"byteLength":72,"uri":"data:application/octet-stream;base64,%s"}],%s,"accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3"},{"bufferView":1,"componentType":5123,"count":12,"type":"SCALAR"},{"componentType":5126,"count":4,"type":"VEC3","sparse":{"count":3,"indices":{"bufferView":1,"byteOffset":2,"componentType":5123},"values":{"bufferView":0,"byteOffset":12}}}],"meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1,"mode":5},{"attributes":{"POSITION":0},"mode":6},{"attributes":{"POSITION":2},"indices":1,"mode":4}]}]}\n' \
    "$asset" "$b64" "$views" >"$seeds/gen-modes.gltf"
  # Quantized positions: normalized SHORT, with KHR_mesh_quantization required.
  qb64=$(printf '\x00\x00\x00\x00\x00\x00\x00\x00\xff\x7f\x00\x00\x00\x00\x00\x00\x00\x00\xff\x7f\x00\x00\x00\x00\x00\x00\x00\x00\xff\x7f\x00\x00\x00\x00\x02\x00\x01\x00\x00\x00\x01\x00\x03\x00\x00\x00\x03\x00\x02\x00\x01\x00\x02\x00\x03\x00' | base64 -w0)
  printf '{%s,"extensionsUsed":["KHR_mesh_quantization"],"extensionsRequired":["KHR_mesh_quantization"],"buffers":[{"byteLength":56,"uri":"data:application/octet-stream;base64,%s"}],"bufferViews":[{"buffer":0,"byteLength":32,"byteStride":8},{"buffer":0,"byteOffset":32,"byteLength":24}],"accessors":[{"bufferView":0,"componentType":5122,"normalized":true,"count":4,"type":"VEC3"},{"bufferView":1,"componentType":5123,"count":12,"type":"SCALAR"}],%s}\n' \
    "$asset" "$qb64" "$mesh" >"$seeds/gen-quantized.gltf"
}

# glTF and GLB tokens for the mutator (libFuzzer dictionary syntax).
dict_gltf() {
    for w in asset version 2.0 1.0 scene scenes nodes children matrix translation rotation scale \
      mesh meshes primitives attributes POSITION NORMAL indices mode material accessors \
      bufferView bufferViews buffer buffers byteOffset byteLength byteStride componentType \
      normalized count type SCALAR VEC2 VEC3 VEC4 MAT4 min max sparse values uri \
      camera cameras perspective orthographic yfov znear zfar aspectRatio extensions \
      extensionsUsed extensionsRequired KHR_lights_punctual KHR_mesh_quantization \
      KHR_draco_mesh_compression lights light directional point spot color intensity name \
      in.gltf in.glb data:application/octet-stream\;base64, data:application/gltf-buffer\;base64, \
      images textures samplers materials skins animations; do
      printf 'kw="\\"%s\\""\n' "$w"
    done
    for w in 5120 5121 5122 5123 5125 5126 0 1 4 5 6 7 -1 65535 65536 4294967295 2147483647 \
      67108864 1e308 -1e308 1e-300 NaN Infinity true false null '[]' '{}' ',' ':'; do
      printf 'kw="%s"\n' "$w"
    done
    printf 'kw="glTF\\x02\\x00\\x00\\x00"\nkw="JSON"\nkw="BIN\\x00"\nkw="\\xff\\xff\\xff\\xff"\n'
}

# ================================================================ ply
# Little-endian float32 bytes of the few values the seeds use.
f32() {
  case $1 in
    0) printf '\x00\x00\x00\x00' ;;
    1) printf '\x00\x00\x80\x3f' ;;
    -1) printf '\x00\x00\x80\xbf' ;;
    0.5) printf '\x00\x00\x00\x3f' ;;
    0.25) printf '\x00\x00\x80\x3e' ;;
    -0.25) printf '\x00\x00\x80\xbe' ;;
    0.75) printf '\x00\x00\x40\x3f' ;;
    5) printf '\x00\x00\xa0\x40' ;;
    nan) printf '\x00\x00\xc0\x7f' ;;
    inf) printf '\x00\x00\x80\x7f' ;;
    *) echo "fuzz.sh: f32 $1: not in the table" >&2; exit 1 ;;
  esac
}
# Big-endian float64 bytes.
be64() {
  case $1 in
    0) printf '\x00\x00\x00\x00\x00\x00\x00\x00' ;;
    1) printf '\x3f\xf0\x00\x00\x00\x00\x00\x00' ;;
    2) printf '\x40\x00\x00\x00\x00\x00\x00\x00' ;;
  esac
}
# The library's own header (cls_points_write_ply): SOLVED SIGMA_E PHASE COUNT.
cls_header() {
  printf 'ply\nformat binary_little_endian 1.0\ncomment clscatter 1\ncomment origin 1 2 3\n'
  printf 'comment spacing 0.5\ncomment sigma_e %s\ncomment iteration 1\ncomment solved %s\n' "$2" "$1"
  printf 'comment sun_dir 0 -1 0\ncomment phase %s\ncomment values are per unit white sun\n' "$3"
  printf 'element vertex %s\n' "$4"
  local p
  for p in x y z lx ly lz ci_r ci_g ci_b co_r co_g co_b cd_r cd_g cd_b r d; do
    printf 'property float %s\n' "$p"
  done
  printf 'end_header\n'
}
# One vertex of it: X Y Z [R [CI]]; l = (0, -1, 0), Co 0.25, Cd 0.5, D 1.
cls_row() {
  f32 "$1"; f32 "$2"; f32 "$3"; f32 0; f32 -1; f32 0
  f32 "${5:-0.75}"; f32 "${5:-0.75}"; f32 "${5:-0.75}"
  f32 0.25; f32 0.25; f32 0.25; f32 0.5; f32 0.5; f32 0.5
  f32 "${4:-0.5}"; f32 1
}
# A 2x2x2 lattice of spacing 0.5; arguments go to each cls_row.
lattice() {
  local x y z
  for z in -0.25 0.25; do for y in -0.25 0.25; do for x in -0.25 0.25; do
    cls_row "$x" "$y" "$z" "$@"
  done; done; done
}
xyz_props() { printf 'property %s x\nproperty %s y\nproperty %s z\n' "$1" "$1" "$1"; }

seeds_ply() {
  local s=$seeds i
  # valid: solved, unsolved, and other tools' ASCII and binary clouds
  { cls_header 1 10 hg:0.8 8; lattice; } >"$s/cls-solved.ply"
  { cls_header 0 0 default 8; lattice; } >"$s/cls-unsolved.ply"
  { cls_header 1 10 draine:20 8; lattice 0 0; } >"$s/cls-dark.ply"
  { printf 'ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nelement vertex 27\r\n'
    xyz_props float | sed 's/$/\r/'; printf 'end_header\r\n'
    for i in $(seq 0 26); do printf '%d %d %d\r\n' $((i % 3)) $((i / 3 % 3)) $((i / 9)); done
  } >"$s/ascii-crlf.ply"
  { printf 'ply\nformat ascii 1.0\ncomment spacing 0.5\nobj_info scanner\nelement vertex 4\n'
    xyz_props double; printf 'property uchar red\nproperty float density\n'
    printf 'element face 1\nproperty list uchar int vertex_indices\nend_header\n'
    printf '1e6 0 0 200 0.5\n1000000.5 0 0 10 1\n1e6 0.5 0 0 0\n1e6 0 0.5 255 0.25\n3 0 1 2\n'
  } >"$s/ascii-density.ply"
  { printf 'ply\nformat binary_big_endian 1.0\nelement vertex 4\n'; xyz_props double
    printf 'property uchar red\nproperty short intensity\nend_header\n'
    for i in "0 0 0" "2 0 0" "0 2 0" "0 0 2"; do
      set -- $i; be64 "$1"; be64 "$2"; be64 "$3"; printf '\xc8\x01\x02'
    done
  } >"$s/be-double.ply"
  { printf 'ply\nformat binary_little_endian 1.0\nelement vertex 3\n'; xyz_props int
    printf 'property ushort u\nproperty char c\nend_header\n'
    printf '\x01\x00\x00\x00\x02\x00\x00\x00\x03\x00\x00\x00\xff\xff\x80'
    printf '\xff\xff\xff\xff\x02\x00\x00\x00\x03\x00\x00\x00\x00\x00\x7f'
    printf '\x01\x00\x00\x00\x00\x00\x00\x00\x03\x00\x00\x00\x10\x00\x00'
  } >"$s/le-int.ply"
  # broken: values out of range, non-finite, the header, the grid, the phase table
  { cls_header 1 10 isotropic 8; lattice 5; } >"$s/bad-r.ply"
  { cls_header 1 10 mie 8; lattice 0.5 -1; } >"$s/bad-light.ply"
  { cls_header 1 10 mie 8; lattice nan; } >"$s/bad-nan.ply"
  { cls_header 1 10 mie 8; lattice 0.5 inf; } >"$s/bad-inf.ply"
  { cls_header 1 1e39 mie 8; lattice; } >"$s/bad-sigma.ply"
  { cls_header 1 0 mie 8; lattice; } >"$s/bad-sigma0.ply"
  { cls_header 1 10 table:/dev/zero 8; lattice; } >"$s/bad-table.ply"
  { cls_header 1 10 mie 8; lattice; } | head -c -40 >"$s/bad-truncated.ply"
  { cls_header 1 10 mie 9; lattice; } >"$s/bad-count.ply"
  { printf 'ply\nformat ascii 1.0\nelement vertex 2\n'; xyz_props float
    printf 'property float density\nend_header\n0 0 0 1\n1 0 0 2\n'; } >"$s/bad-density.ply"
  { printf 'ply\nformat ascii 1.0\ncomment spacing 1e-6\nelement vertex 2\n'; xyz_props float
    printf 'end_header\n0 0 0\n10 0 0\n'; } >"$s/bad-grid.ply"
  { printf 'ply\nformat ascii 1.0\nelement vertex 1\n'; xyz_props double
    printf 'end_header\n1e300 0 0\n'; } >"$s/bad-far.ply"
  { printf 'ply\nformat ascii 1.0\nelement vertex 1\n'; xyz_props float
    printf 'property list uchar int idx\nend_header\n0 0 0 1 1\n'; } >"$s/bad-list.ply"
  { printf 'ply\nformat binary_little_endian 1.0\nelement vertex 99999999999\n'; xyz_props float
    printf 'end_header\n'; f32 0; f32 0; f32 0; } >"$s/bad-huge.ply"
  { printf 'ply\nformat ascii 1.0\nelement vertex 1\n'; xyz_props float; } >"$s/bad-no-end.ply"
  add_seed_dirs
}

dict_ply() {
  local w
  for w in ply format ascii binary_little_endian binary_big_endian 1.0 element vertex face \
    property list char uchar short ushort int uint float double int8 uint8 int16 uint16 int32 \
    uint32 float32 float64 x y z lx ly lz ci_r ci_g ci_b co_r co_g co_b cd_r cd_g cd_b r d \
    density red vertex_indices comment obj_info clscatter origin spacing sigma_e iteration \
    solved sun_dir phase table: hg: hg-table: draine: isotropic mie default end_header \
    0 1 2 -1 0.5 1e39 -1e39 1e300 1e-300 1e-11 1e11 nan inf -inf 1048576 4294967295 \
    18446744073709551616 /dev/zero in.ply; do
    printf 'kw="%s"\n' "$w"
  done
  printf 'kw="\\x0a"\nkw="\\x0d\\x0a"\nkw=" "\n'
  printf 'kw="\\x00\\x00\\x80\\x3f"\nkw="\\x00\\x00\\xc0\\x7f"\nkw="\\x00\\x00\\x80\\x7f"\nkw="\\xff\\xff\\x7f\\x7f"\n'
}

# ================================================================ csv
seeds_csv() {
  local s=$seeds
  # valid: flat, peaked with comments, tabs and CRLF, an HG table, extremes
  printf 'theta_deg,r,g,b\n0,1,1,1\n90,1,1,1\n180,1,1,1\n' >"$s/flat.csv"
  printf '# a comment\r\ntheta_deg, r, g, b\r\n0,\t100, 90 ,80\r\n1, 50,45,40\r\n5,10,9,8\r\n' >"$s/peaked.csv"
  printf '30,1,1,1\r\n90,0.5,0.5,0.5\r\n\r\n180,0.8,0.7,0.6\r\n' >>"$s/peaked.csv"
  awk 'BEGIN { g = 0.85; pi = atan2(0, -1); print "theta_deg,r,g,b"
    for (t = 0; t <= 180; t += 2) { c = cos(t * pi / 180); v = (1 - g * g) / (1 + g * g - 2 * g * c) ^ 1.5
      printf "%d,%.6g,%.6g,%.6g\n", t, v, v * 0.9, v * 0.8 } }' >"$s/hg.csv"
  printf '0,1e-300,1e-300,1e-300\n180,1e300,1e300,1e300\n' >"$s/extreme.csv"
  printf '0.0e0,1,2,3\n1.8e2,3,2,1' >"$s/no-newline.csv"
  # broken
  printf '0,1,1,1\n90,1,1,1\n45,1,1,1\n180,1,1,1\n' >"$s/bad-order.csv"
  printf '0,1,1,1\n180,-1,1,1\n' >"$s/bad-negative.csv"
  printf '0,nan,1,1\n180,1,inf,1\n' >"$s/bad-nan.csv"
  printf '0,1,1,1\n90,1,1,1\n' >"$s/bad-no-180.csv"
  printf '0,1,1,1\n' >"$s/bad-one-row.csv"
  printf 'theta_deg,r,g,b\n' >"$s/bad-header-only.csv"
  printf '0,1,1\n180,1,1\n' >"$s/bad-columns.csv"
  printf '0,0,0,0\n180,0,0,0\n' >"$s/bad-zero.csv"
  printf '0,1,1,1\n181,1,1,1\n' >"$s/bad-181.csv"
  { printf '0,1,1,1'; printf ' %.0s' $(seq 600); printf '\n180,1,1,1\n'; } >"$s/bad-long-line.csv"
  printf '0,1,1,1\n180,1,1,1\x00,2\n' >"$s/bad-nul.csv"
  : >"$s/empty.csv"
  add_seed_dirs
}

dict_csv() {
  local w
  for w in theta_deg r g b , '#' 0 1 90 180 180.0 1e308 -1e308 1e-300 nan inf -inf -0 0x1p-3 e+; do
    printf 'kw="%s"\n' "$w"
  done
  printf 'kw="\\x0a"\nkw="\\x0d\\x0a"\nkw="\\x09"\nkw=" "\n'
}

"seeds_$target"
"dict_$target" >"$dict"
for f in "$seeds"/*; do
  sz=$(stat -c %s "$f")
  [ "$sz" -le "$maxlen" ] || maxlen=$sz
done
cp "$seeds"/* "$corpus"/

nseeds=$(ls "$corpus" | wc -l)
echo "fuzz: $target, $nseeds seeds (largest $maxlen bytes), ${secs}s, work folder $work"
export TMPDIR=$work/tmp  # the target's own temporary folders (left behind by a crash)
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
set +e
(cd "$work" && "$fuzzer" -fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1 \
  -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -max_len="$maxlen" \
  -dict="$dict" -artifact_prefix="$art/" -print_final_stats=1 ${FUZZ_ARGS:-} "$corpus" \
  >"$work/fuzz.log" 2>&1)
rc=$?
set -e

grep -E '^#[0-9]+:|^INFO: exiting|^==[0-9]+==ERROR' "$work/fuzz.log" | tail -n 3
execs=$(grep -oE '^#[0-9]+' "$work/fuzz.log" | tail -n 1 | tr -d '#')
secs_run=$(grep -oE "time: [0-9]+s" "$work/fuzz.log" | tail -n 1 | grep -oE "[0-9]+")
echo "fuzz: ${execs:-0} executions in ${secs_run:-$secs}s (libFuzzer exit $rc); log $work/fuzz.log"
echo "fuzz: corpus $(ls "$corpus" | wc -l) inputs (from $nseeds seeds) in $corpus"
mapfile -t found < <(find "$art" -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' \
  -o -name 'oom-*' \) | sort)
if [ ${#found[@]} -gt 0 ]; then
  echo "fuzz: ${#found[@]} finding(s); reproduce with: $fuzzer FILE"
  printf '  %s\n' "${found[@]}"
  exit 1
fi
if [ "$rc" -ne 0 ]; then
  echo "fuzz: libFuzzer failed (exit $rc) without leaving a finding; see the log" >&2
  exit 1
fi
echo "fuzz: no crash, timeout, OOM or leak"
