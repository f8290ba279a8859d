"""exocal.track throughput: 1 M rows of one digit (index) and of three digits, from a
dict of numpy arrays, best of 5 runs. Target: >= 3 M rows/s per digit.

    make bench-python      (or: target/py/bin/python python/bench/track_throughput.py)
"""

import time
from pathlib import Path

import numpy as np

import exocal

ROOT = Path(__file__).resolve().parents[2]
ROWS = 1_000_000


def sensors(device, digits, rows):
    rng = np.random.default_rng(7)
    cols = {"time_s": np.arange(rows) / 500.0}
    # Readings around the nominal links' range: smooth motion plus noise (degrees).
    t = cols["time_s"]
    base = {"alpha2": 0.0, "beta2": 30.0, "gamma2": 0.0, "delta1": 150.0, "delta2": 80.0, "delta2p": 80.0}
    for d in digits:
        for k, c in enumerate(device.sensor_columns(d)):
            s = c.split("_", 1)[1]
            cols[c] = base[s] + 10.0 * np.sin(t * (1.0 + 0.3 * k)) + rng.normal(0, 0.2, rows)
    return cols


def best(f, n=5):
    times = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def main():
    device = exocal.Device.load(ROOT / "pipelines/devices/maestro-twin.toml")
    links = exocal.Links.nominal(device)
    for digits in (["index"], ["index", "middle", "thumb"]):
        data = sensors(device, digits, ROWS)
        sub = exocal.Links.from_json(_only(links.to_json(), digits), device)
        s = best(lambda: exocal.track(sub, data))
        print(f"exocal.track {ROWS} rows x {len(digits)} digit(s): {s * 1e3:.1f} ms, "
              f"{ROWS / s / 1e6:.2f} M rows/s, {ROWS * len(digits) / s / 1e6:.2f} M digit-rows/s")


def _only(text, digits):
    import json

    j = json.loads(text)
    j["digits"] = {d: v for d, v in j["digits"].items() if d in digits}
    return json.dumps(j)


if __name__ == "__main__":
    main()
