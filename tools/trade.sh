#!/usr/bin/env bash
# The speed/accuracy trade, measured: builds clscatter, sets up a Python venv with
# flip-evaluator (PyPI) over Debian's numpy, matplotlib and OpenImageIO bindings,
# and runs tools/trade.py, which writes OUT/trade.csv, OUT/trade.png and
# OUT/summary.json (and OUT/trade-WxH.png per image size).
# Usage: tools/trade.sh [--bunny FILE.glb] [--out DIR] [--res WxH[,WxH...]] [--ref-spp N] [--no-thesis]
#                       [--phase SPEC] [--alpha-min A] [--quick] [--self-test]
# e.g. --res 160x120,640x480 redoes the trade where the path tracer pays for every
# pixel and the solve does not. The full sweep takes about half an hour on two CPU
# cores at 160x120 (several times that at 640x480); --quick a few minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh python3-venv python3-numpy python3-matplotlib python3-openimageio
bash tools/build.sh
venv=${CLS_BUILD_DIR:-build}/trade-venv
export CLSCATTER=${CLSCATTER:-${CLS_BUILD_DIR:-build}/clscatter}
if [ ! -x "$venv/bin/python" ]; then
  # Debian's python: its numpy, matplotlib and OpenImageIO bindings are visible.
  /usr/bin/python3 -m venv --system-site-packages "$venv"
fi
"$venv/bin/python" -c 'import flip_evaluator' 2>/dev/null ||
  "$venv/bin/pip" install -q 'flip-evaluator==1.7'
exec "$venv/bin/python" tools/trade.py "$@"
