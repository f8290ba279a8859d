#!/usr/bin/env bash
# The Python test environment under target/: a venv with maturin, numpy,
# pandas, polars, pytest and pylsl (whose wheel carries liblsl, the LSL library that
# `exocal track --lsl-in/--lsl-out` loads). Idempotent: a venv whose stamp matches the
# requirements is reused. Prints nothing on reuse.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${EXOCAL_VENV:-target/py}
REQ=python/requirements-test.txt
STAMP=$VENV/.requirements.sha256
want=$(sha256sum "$REQ" | cut -d' ' -f1)
if [[ -x $VENV/bin/python && -f $STAMP && $(cat "$STAMP") == "$want" ]]; then
  exit 0
fi
rm -rf "$VENV"
python3 -m venv "$VENV"
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r "$REQ"
echo "$want" > "$STAMP"
