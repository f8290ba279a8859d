#!/usr/bin/env bash
# Replay pages of `exocal view` in headless Chromium (docs/formats.md §7, "exocal view"):
# scripts/view-browser-test.py drives each page over the DevTools protocol and checks no
# console error and no network request, a WebGL context, the deep links, play, the slider
# (the hand moves, nothing else does) and a method's toggle, and measures the frames drawn
# per second while playing. The pages: the twin's S6 simulated alone (its pinch trial with
# mocap, calibrated, uncalibrated and adaptive), a 30-s recording (a task trial of S6
# repeated to 30 s, no mocap: the page size and frame rate of a 30-s trial), a task trial
# of the example lab dataset's session subject P01, and the report's committed replays
# (reports/replay/*.html). Screenshots and measures.json per page go to
# target/view-browser/<page>/. Needs target/release/exocal (`make test` builds it first);
# Chromium as scripts/report-browser-test.sh finds or installs it. ~1 min.
set -euo pipefail
cd "$(dirname "$0")/.."
name=view-browser-test
source scripts/chromium.sh
exocal=${EXOCAL:-target/release/exocal}
[ -x "$exocal" ] || { echo "$name: $exocal is missing (cargo test --release --no-run builds it)" >&2; exit 1; }
device=pipelines/devices/maestro-twin.toml
out=target/view-browser
work=$out/work
rm -rf "$work"
mkdir -p "$work"

# The twin's cohort with S6 alone (its device path made absolute, no subject without sync).
python3 - "$PWD" "$work/cohort.toml" <<'PY'
import re, sys
root, out = sys.argv[1], sys.argv[2]
text = open(f"{root}/datasets/maestro-twin/cohort.toml").read()
blocks = re.split(r"(?m)^(?=\[\[subjects\]\])", text)
head, subjects = blocks[0], blocks[1:]
last = subjects[-1]
tail_at = re.search(r"(?m)^\[(?!\[)", last)
subjects[-1], tail = (last[:tail_at.start()], last[tail_at.start():]) if tail_at else (last, "")
keep = [b for b in subjects if re.search(r'(?m)^id = "S6"$', b)]
assert len(keep) == 1, "S6 not found in the cohort"
head = re.sub(r'(?m)^device = .*$', f'device = "{root}/pipelines/devices/maestro-twin.toml"', head)
tail = re.sub(r'(?m)^subjects_without_sync = .*$', "subjects_without_sync = []", tail)
open(out, "w").write(head + keep[0] + tail)
PY
"$exocal" -q simulate --cohort "$work/cohort.toml" -o "$work/recordings"
"$exocal" -q ingest --dataset "$work/recordings" --device "$device" -o "$work/build"
"$exocal" -q sync --build "$work/build" --device "$device"
rec=$work/recordings/S6
hand=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["hand_length_cm"])' "$rec/subject.json")
"$exocal" -q calibrate --device "$device" --flat "$rec/exo/flat.csv" --mcp "$rec/exo/mcp_flexion.csv" \
  --hand-length-cm "$hand" -o "$work/S6-links.json"
"$exocal" -q view --device "$device" --links "$work/S6-links.json" --build "$work/build" --subject S6 --trial pinch \
  --compare nominal adaptive -o "$work/S6-pinch.html"
# 30 s: the task trial's rows repeated, each copy shifted by the trial's length.
python3 - "$rec/exo/index_mcp_pip_r1.csv" "$work/long.csv" 30 <<'PY'
import sys
src, out, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
lines = open(src).read().splitlines()
head, rows = lines[0], [r.split(",", 1) for r in lines[1:]]
t = [float(r[0]) for r in rows]
period = t[-1] - t[0] + (t[1] - t[0])
with open(out, "w") as f:
    f.write(head + "\n")
    k = 0
    while True:
        for ti, rest in zip(t, rows):
            tt = ti - t[0] + k * period
            if tt > seconds:
                sys.exit(0)
            f.write(f"{tt:.6f},{rest[1]}\n")
        k += 1
PY
"$exocal" -q view --device "$device" --links "$work/S6-links.json" --exo "$work/long.csv" --compare nominal adaptive \
  -o "$work/30s.html"

# The example lab dataset's session subject P01 (one XDF session, raw counts): ingested,
# synced on the LSL clock, calibrated from its own flat-hand and MCP-flexion trials, one
# task trial replayed beside the uncalibrated hand and the mocap.
lab=datasets/example-lab
lab_device=$lab/maestro-lab.toml
"$exocal" -q ingest --dataset "$lab" --device "$lab_device" -o "$work/lab-build"
"$exocal" -q sync --build "$work/lab-build" --device "$lab_device"
"$exocal" -q calibrate --device "$lab_device" --build "$work/lab-build" --subject P01 -o "$work/P01-links.json"
"$exocal" -q view --device "$lab_device" --links "$work/P01-links.json" --build "$work/lab-build" --subject P01 \
  --trial index_mcp_pip_r1 --compare nominal -o "$work/example-lab-P01.html"

pages=("$work/S6-pinch.html" "$work/30s.html" "$work/example-lab-P01.html")
for p in reports/replay/*.html; do [ -e "$p" ] && pages+=("$p"); done
status=0
for p in "${pages[@]}"; do
  CHROMIUM="$browser" python3 scripts/view-browser-test.py "$p" "$out/$(basename "$p" .html)" || status=1
done
exit $status
