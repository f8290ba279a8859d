#!/usr/bin/env bash
# Submit the exocal study to SLURM: `pipelines/slurm/submit.sh [cluster.conf]` (what
# `make slurm` runs). Every stage is one job of stage.sh, with the resources the config
# states, chained with --dependency=afterok (a failed job cancels the jobs after it):
#
#   simulate → ingest → sync → search (array 1-SHARDS) → merge → average → validate ─┐
#   sensitivity ─────────────────────────────────────────────────────────────────────┴→ report
#
# Prints one line per job, "<stage> <job id>", also written to LOGS/jobs.txt.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
conf=$(realpath "${1:-$here/cluster.conf}")
# shellcheck source=cluster.conf
source "$conf"
workdir=$(realpath "${WORKDIR:-$PWD}")
cd "$workdir"
[[ -x $EXOCAL ]] || { echo "submit.sh: $conf: EXOCAL=$EXOCAL is not an executable (in $workdir)" >&2; exit 2; }
[[ $SHARDS =~ ^[1-9][0-9]*$ ]] || { echo "submit.sh: $conf: SHARDS=$SHARDS must be a positive integer" >&2; exit 2; }
for f in "$PIPELINE" "$DEVICE" "$PUBLISHED" ${COHORT:+"$COHORT"}; do
    [[ -f $f ]] || { echo "submit.sh: $conf: no file $f (in $workdir)" >&2; exit 2; }
done
[[ -n ${COHORT:-} || -d $DATASET ]] || { echo "submit.sh: $conf: COHORT is empty and DATASET=$DATASET is no folder" >&2; exit 2; }
mkdir -p "$LOGS"
common=(--parsable --chdir="$workdir" --export="ALL,EXOCAL_SLURM_CONF=$conf")
[[ -n ${PARTITION:-} ]] && common+=(--partition="$PARTITION")
[[ -n ${ACCOUNT:-} ]] && common+=(--account="$ACCOUNT")
[[ -n ${QOS:-} ]] && common+=(--qos="$QOS")
# shellcheck disable=SC2206
[[ -n ${SBATCH_EXTRA:-} ]] && common+=($SBATCH_EXTRA)

# submit STAGE AFTER [sbatch options…]: prints the job id.
submit() {
    local stage=$1 after=$2
    shift 2
    local up=${stage^^} dep=()
    local cpus=${up}_CPUS mem=${up}_MEM time=${up}_TIME
    [[ -n $after ]] && dep=(--dependency="afterok:$after" --kill-on-invalid-dep=yes)
    local id
    id=$(sbatch "${common[@]}" "${dep[@]}" --job-name="exocal-$stage" --cpus-per-task="${!cpus}" \
        --mem="${!mem}" --time="${!time}" --output="$LOGS/%x-%j.out" "$@" "$here/stage.sh" "$stage")
    echo "${id%%;*}"
}

jobs=()
record() { jobs+=("$1 $2"); printf '%-12s %s\n' "$1" "$2"; }
after=
if [[ -n ${COHORT:-} ]]; then
    after=$(submit simulate "")
    record simulate "$after"
fi
after=$(submit ingest "$after"); record ingest "$after"
after=$(submit sync "$after"); record sync "$after"
after=$(submit search "$after" --array="1-$SHARDS" --output="$LOGS/%x-%A_%a.out"); record search "$after"
after=$(submit merge "$after"); record merge "$after"
after=$(submit average "$after"); record average "$after"
validate=$(submit validate "$after"); record validate "$validate"
sens=$(submit sensitivity ""); record sensitivity "$sens"
report=$(submit report "$validate:$sens"); record report "$report"
printf '%s\n' "${jobs[@]}" > "$LOGS/jobs.txt"
