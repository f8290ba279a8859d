#!/usr/bin/env bash
# SciPy cross-check of the paper-exact BFGS (issue 22): SciPy's minimize(method="BFGS")
# under exocal's stopping rules on the problems `cargo bench --bench bfgs` wrote to
# target/bench-problems/bfgs/. Uses the venv of benches/scipy_peer.sh (target/scipy-venv).
#
#   cargo bench --bench bfgs -- --warm-up-time 1 --measurement-time 3
#   benches/scipy_bfgs_peer.sh
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=target/scipy-venv
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet numpy scipy
fi
"$VENV/bin/python" -c 'import numpy, scipy; print(f"numpy {numpy.__version__}, scipy {scipy.__version__}")'
exec "$VENV/bin/python" benches/scipy_bfgs_peer.py "$@"
