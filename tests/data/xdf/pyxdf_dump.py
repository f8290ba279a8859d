"""pyxdf's reading of the XDF files beside this script, as the golden file the Rust
reader is tested against (tests/suite/xdf_pyxdf.rs):

    python tests/data/xdf/pyxdf_dump.py > tests/golden/xdf_pyxdf.json

in a Python with pyxdf (benches/pyxdf_peer.sh makes one: target/pyxdf-venv). pyxdf reads
with its defaults (clock synchronisation with clock-reset handling) and without jitter
removal, as exocal reads. Per stream: its header fields, the ClockOffset chunks, the
clock segments, every corrected timestamp, the first samples' values in full and the
SHA-256 of all values (numeric streams: float64 little-endian, sample-major; string
streams: the values themselves are listed).
"""

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pyxdf

FILES = ["minimal.xdf", "clock_resets_thinned.xdf", "empty_streams.xdf"]


def stream_record(s):
    info = s["info"]
    fmt = info["channel_format"][0]
    n = len(s["time_stamps"])
    rec = {
        "id": int(info["stream_id"]),
        "name": info["name"][0],
        "type": (info.get("type") or [""])[0] or "",
        "channel_format": fmt,
        "channel_count": int(info["channel_count"][0]),
        "nominal_srate": float(info["nominal_srate"][0]),
        "samples": n,
        "clock_times": [float(t) for t in s["clock_times"]],
        "clock_values": [float(v) for v in s["clock_values"]],
        "clock_segments": [[int(a), int(b)] for a, b in info["clock_segments"]],
        "time_stamps": [float(t) for t in s["time_stamps"]],
    }
    if fmt == "string":
        rec["values"] = [list(row) for row in s["time_series"]]
    else:
        values = np.asarray(s["time_series"], dtype="<f8").reshape(n, rec["channel_count"])
        rec["first_values"] = values[:3].tolist()
        rec["values_sha256"] = hashlib.sha256(values.tobytes()).hexdigest()
    return rec


def main():
    here = Path(__file__).parent
    out = {"pyxdf": pyxdf.__version__, "numpy": np.__version__, "files": {}}
    for f in FILES:
        streams, _ = pyxdf.load_xdf(str(here / f), dejitter_timestamps=False)
        out["files"][f] = [stream_record(s) for s in streams]
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
