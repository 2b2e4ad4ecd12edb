#!/usr/bin/env bash
# Installs the Debian 12 packages clscatter needs, only when one is missing.
# Run as root (or with sudo available). Safe to run again. Extra package names on
# the command line are installed too: tools/fuzz.sh adds clang and libclang-rt-14-dev
# (libFuzzer and clang's sanitizer runtimes, which clang-14 only recommends).
# --plots adds python3-matplotlib, which only tools/effects.sh's phase.png needs
# (with its dependencies about 40 packages and 335 MB: never installed unasked).
set -euo pipefail
extra=()
for a in "$@"; do
  case $a in
    --plots) extra+=(python3-matplotlib) ;;
    -*) echo "install-deps: unknown option $a (--plots, or package names)" >&2; exit 2 ;;
    *) extra+=("$a") ;;
  esac
done
pkgs=(cmake g++ make pkg-config pocl-opencl-icd ocl-icd-opencl-dev opencl-headers
      libopenexr-dev libpng-dev libopenimageio-dev nlohmann-json3-dev libcmocka-dev libopenvdb-dev
      libboost-iostreams-dev "${extra[@]}")
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "install-deps: installing ${missing[*]}" >&2
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
