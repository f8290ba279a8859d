#!/usr/bin/env bash
# The Python package's tests, run by `make test` after `cargo test`: the venv
# under target/ (scripts/python-env.sh), the wheel built from source by maturin into
# target/wheels (same target dir and profile as cargo's, so the library's dependencies
# are shared with the test build where their features agree), installed into the venv,
# then pytest over python/tests (the package and the LSL loopback tests). Fails when
# pytest fails or collects nothing (exit 5).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${EXOCAL_VENV:-target/py}
scripts/python-env.sh
rm -rf target/wheels
(cd python && "../$VENV/bin/maturin" build --release --locked --quiet -o ../target/wheels)
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps target/wheels/exocal-*.whl
test -x target/release/exocal || cargo build --release --locked --bin exocal
# From outside the source tree, so the installed wheel is what is imported.
cd python/tests
exec "../../$VENV/bin/python" -m pytest -p no:cacheprovider -q "$@"
