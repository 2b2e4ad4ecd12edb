#!/usr/bin/env bash
# Renders the effects the Lorenz-Mie table makes visible on the built-in cloud, and
# plots the table: glory.png (sun exactly behind the camera, a 6 degree view of the
# anti-solar point on a thin cloud, so that single scattering shows: a white centre,
# a bluish ring about 1 degree out and a reddish one at about 1.8 degrees),
# fogbow.png (wide view, sun behind the camera: a pale bow about 40 degrees from the
# anti-solar point), silver-lining.png (sun behind the cloud: the thin rim glows),
# phase.png (the table, log-scale and polar).
# Usage: tools/effects.sh [OUTDIR] (default: effects/)
#
# It installs nothing. It builds clscatter incrementally in ${CLS_BUILD_DIR:-build}
# (configuring it first if needed; tools/install-deps.sh installs the build's
# packages), prints a line per step with its time and shows clscatter's progress.
# phase.png needs python3 with matplotlib (tools/install-deps.sh --plots installs
# it); without it the plot is skipped with a message saying so, and the script
# still exits 0 once the three renders are written. Any failed step exits non-zero.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-effects}
dir=${CLS_BUILD_DIR:-build}
cls=$dir/clscatter

# Debian's matplotlib serves Debian's python (another python3 may come first on PATH)
py=
for p in /usr/bin/python3 python3; do
  if command -v "$p" >/dev/null && "$p" -c 'import matplotlib' 2>/dev/null; then
    py=$p
    break
  fi
done

echo "effects: writes $out/glory.png, fogbow.png, silver-lining.png and phase.png"
echo "effects: needs a clscatter build in $dir (cmake, g++, OpenCL, OpenEXR, libpng: tools/install-deps.sh)"
echo "effects: each render solves the cloud on the OpenCL device: minutes each on a CPU"
if [ -z "$py" ]; then
  echo "effects: phase.png needs python3 matplotlib: run tools/install-deps.sh --plots" \
       "(it will be skipped)"
fi

t0=$SECONDS
step_start=0
step() { # NAME: starts a step
  step_start=$SECONDS
  echo "effects: $1 ..."
}
done_step() { # NAME
  local s=$((SECONDS - step_start))
  printf 'effects: %s done in %dm%02ds\n' "$1" $((s / 60)) $((s % 60))
}

step "build ($dir)"
if [ ! -f "$dir/CMakeCache.txt" ]; then
  command -v cmake >/dev/null || {
    echo "effects: cmake is missing: run tools/install-deps.sh, or tools/build.sh" >&2
    exit 1
  }
  cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE:-RelWithDebInfo} >/dev/null || {
    echo "effects: configuring failed: tools/install-deps.sh installs what the build needs" >&2
    exit 1
  }
fi
cmake --build "$dir" -j "$(nproc)" --target clscatter_cli >/dev/null
done_step build
mkdir -p "$out"

render() { # NAME ARGS...: one image, with clscatter's progress
  local name=$1
  shift
  step "$name"
  "$cls" render -o "$out/$name" "$@"
  done_step "$name"
}
# The cloud's centre is at (-0.03, 0.76, 0); the camera looks along -z, the sun
# travels along -z, so the anti-solar point is the image's centre. The glory is
# single-scattered light: a thin cloud (--sigma-e 2r) keeps the multiple
# scattering from washing it out, no sky light tints it, and the exposure puts its
# radiance (about 0.02) on the straight part of the tone curve.
render glory.png --res 480x480 --camera 0,0.76,8:0,0.76,0:6 \
       --sun-dir 0,0,-1 --sigma-e 2r --no-sky --exposure 25
render fogbow.png --res 640x480 --camera 0,0.6,0.9:0,0.6,-1:100 \
       --sun-dir 0,0,-1 --sigma-e 4r --exposure 10
render silver-lining.png --res 640x480 --camera 0,10.4,52:0,0.76,0:3.2 \
       --sun-dir 0,0.18,1 --sigma-e 30r --exposure 3

wrote="$out/glory.png $out/fogbow.png $out/silver-lining.png"
if [ -n "$py" ]; then
  step phase.png
  "$py" tools/plot_phase.py assets/mie-reff10-veff0.1.csv "$out/phase.png"
  done_step phase.png
  wrote="$wrote $out/phase.png"
else
  echo "effects: skipped phase.png: it needs python3 matplotlib: run tools/install-deps.sh --plots"
fi
s=$((SECONDS - t0))
printf 'effects: wrote %s in %dm%02ds\n' "$wrote" $((s / 60)) $((s % 60))
