#!/usr/bin/env bash
# SciPy peer of the calibration benches. Makes its own venv under target/,
# installs numpy and scipy with pip, and times scipy.optimize.least_squares(method="lm")
# on the problems `cargo bench --bench calibrate` wrote to target/bench-problems/.
#
#   cargo bench --bench calibrate -- --warm-up-time 1 --measurement-time 3
#   benches/scipy_peer.sh [repeats]
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=target/scipy-venv
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet numpy scipy
fi
"$VENV/bin/python" -c 'import numpy, scipy; print(f"numpy {numpy.__version__}, scipy {scipy.__version__}")'
# benches/scipy_bfgs_peer.sh runs its own script in the same venv.
exec "$VENV/bin/python" "${SCIPY_PEER_SCRIPT:-benches/scipy_peer.py}" "$@"
