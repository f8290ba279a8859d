"""Latency through LSL at 500 Hz: an exo outlet (pylsl) → `exocal track
--lsl-in exo --lsl-out cal` → a consumer inlet (pylsl), on this machine. A sample's
latency is the consumer's liblsl clock when the calibrated sample arrives minus the
exo sample's timestamp, which exocal carries over (both on the same clock). Beside it,
the same measure for one LSL hop without exocal (exo outlet → consumer), so the part
exocal adds is the difference. 5000 samples (10 s) each, after 250 warm-up samples.

    make bench-python   (or: LSLAPICFG=python/tests/lsl_api.cfg target/py/bin/python python/bench/lsl_latency.py)
"""

import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pylsl

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "python/tests"))
RATE, N, WARM = 500.0, 5000, 250


def outlet(name, cols):
    info = pylsl.StreamInfo(name, "Exo", len(cols), RATE, pylsl.cf_double64, f"bench-{name}")
    ch = info.desc().append_child("channels")
    for c in cols:
        ch.append_child("channel").append_child_value("label", c)
    return pylsl.StreamOutlet(info, chunk_size=1)


def measure(out, stream, sample):
    inlet = pylsl.StreamInlet(pylsl.resolve_byprop("name", stream, 1, 20)[0], max_buflen=10)
    inlet.open_stream(20)
    while not out.have_consumers():
        time.sleep(0.01)
    lat = []

    def recv():
        while len(lat) < N + WARM:
            s, t = inlet.pull_sample(timeout=5)
            if t is None:
                break
            lat.append(pylsl.local_clock() - t)

    th = threading.Thread(target=recv)
    th.start()
    start = pylsl.local_clock()
    for i in range(N + WARM):
        target = start + i / RATE
        while pylsl.local_clock() < target:
            pass
        out.push_sample(sample, pylsl.local_clock())
    th.join()
    a = np.array(lat[WARM:]) * 1e3
    return len(a), np.percentile(a, 50), np.percentile(a, 99), a.max()


def main():
    from conftest import DEVICE, EXOCAL, run_exocal

    links = ROOT / "target/bench-lsl-links.json"
    run_exocal("--quiet", "links", "--device", DEVICE, "--nominal", "--out", links)
    cols = ["index_alpha2", "index_beta2", "index_delta1", "index_delta2", "middle_alpha2", "middle_beta2",
            "middle_delta1", "middle_delta2", "thumb_alpha2", "thumb_beta2", "thumb_gamma2", "thumb_delta1", "thumb_delta2p"]
    sample = [0.8, 24.8, 160.3, 88.3, -6.9, 40.1, 131.0, 70.9, -10.6, 51.8, 10.0, 150.0, 80.0]
    direct = outlet("bench-direct", cols)
    n, p50, p99, mx = measure(direct, "bench-direct", sample)
    print(f"one LSL hop (no exocal):      {n} samples at {RATE:.0f} Hz: p50 {p50:.3f} ms, p99 {p99:.3f} ms, max {mx:.3f} ms")
    exo = outlet("bench-exo", cols)
    proc = subprocess.Popen([str(EXOCAL), "--quiet", "track", "--device", str(DEVICE), "--links", str(links),
                             "--lsl-in", "bench-exo", "--lsl-out", "bench-cal"], stdin=subprocess.DEVNULL)
    try:
        n, p50, p99, mx = measure(exo, "bench-cal", sample)
        print(f"exo -> exocal track -> inlet: {n} samples at {RATE:.0f} Hz: p50 {p50:.3f} ms, p99 {p99:.3f} ms, max {mx:.3f} ms")
    finally:
        proc.kill()
        proc.wait()


if __name__ == "__main__":
    main()
