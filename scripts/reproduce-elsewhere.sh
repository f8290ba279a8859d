#!/usr/bin/env bash
# `make test-reproducible`: same inputs, same bytes, from any folder.
#
# Copies the repository's tracked files (as they are in the working tree) twice into a
# temp dir, the second time below a folder whose name holds a space, runs every stage of
# `make reproduce` in each copy (`make -B`, with this checkout's exocal binary, so nothing
# is compiled again), and compares the two `reports/` folders file for file, byte for
# byte, except the wall-time files (`timings.json`). Then says whether the copies'
# reports also equal the ones checked in here. Exit 0 when the two runs agree; the temp
# dir is removed either way.
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$repo"
bin=$repo/target/release/exocal
[[ -x $bin ]] || { echo "reproduce-elsewhere: build $bin first (make test-reproducible does)" >&2; exit 2; }
tmp=$(mktemp -d /tmp/exocal-elsewhere.XXXXXX)
trap 'rm -rf "$tmp"' EXIT

copy() {
    mkdir -p "$1"
    git ls-files -z | tar --null -T - -cf - | tar -xf - -C "$1"
}

run() {
    local dir=$1 start end
    start=$(date +%s)
    copy "$dir"
    # `make -B` reruns every stage of `make reproduce` in the copy, with this checkout's
    # binary (-o: not rebuilt); the committed results of the separate targets the page
    # shows (make extended, make solver-sweep: minutes to hours) are held as they are.
    (cd "$dir" && make --no-print-directory -B -o "$bin" -o reports/protocol.json -o reports/solver_sweep.json \
        reproduce CARGO=true EXOCAL="$bin" > "$dir.log" 2>&1) || {
        echo "reproduce-elsewhere: make reproduce failed in '$dir':" >&2
        tail -n 30 "$dir.log" >&2
        exit 1
    }
    end=$(date +%s)
    echo "reproduce-elsewhere: make reproduce in '$dir': $((end - start)) s"
}

first=$tmp/first/exocal
second="$tmp/second copy/exocal"
run "$first"
run "$second"

compare=(diff -r --exclude=timings.json)
if ! "${compare[@]}" "$first/reports" "$second/reports" > "$tmp/diff.txt"; then
    echo "reproduce-elsewhere: reports/ differ between the two folders:" >&2
    head -n 40 "$tmp/diff.txt" >&2
    exit 1
fi
n=$(find "$first/reports" -type f ! -name timings.json | wc -l)
echo "reproduce-elsewhere: PASSED: $n files of reports/ byte-identical between '$first' and '$second' (timings.json aside)"
if "${compare[@]}" "$first/reports" "$repo/reports" > "$tmp/diff-repo.txt"; then
    echo "reproduce-elsewhere: they also equal this checkout's reports/"
else
    echo "reproduce-elsewhere: note: they differ from this checkout's reports/ (stale or edited here):"
    grep -E '^(Only in|Files|Binary)' "$tmp/diff-repo.txt" | head -n 20
fi
