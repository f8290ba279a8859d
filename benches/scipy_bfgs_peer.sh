#!/usr/bin/env bash
# SciPy cross-check of the paper-exact BFGS: SciPy's minimize(method="BFGS")
# under exocal's stopping rules on the problems `cargo bench --bench bfgs` wrote to
# target/bench-problems/bfgs/. The venv is benches/scipy_peer.sh's (target/scipy-venv).
#
#   cargo bench --bench bfgs -- --warm-up-time 1 --measurement-time 3
#   benches/scipy_bfgs_peer.sh
set -euo pipefail
cd "$(dirname "$0")/.."
SCIPY_PEER_SCRIPT=benches/scipy_bfgs_peer.py exec benches/scipy_peer.sh "$@"
