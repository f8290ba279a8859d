#!/usr/bin/env bash
# One stage of the exocal study as a SLURM batch job: `sbatch … stage.sh STAGE`.
# submit.sh submits every stage with the resources of cluster.conf and chains them with
# --dependency=afterok; the config path comes in EXOCAL_SLURM_CONF, the job runs in
# WORKDIR (--chdir). The search stage is an array job: task I of SHARDS runs shard I/SHARDS.
set -euo pipefail
: "${EXOCAL_SLURM_CONF:?set by submit.sh: the cluster.conf to use}"
# shellcheck source=cluster.conf
source "$EXOCAL_SLURM_CONF"
stage=${1:?usage: stage.sh simulate|ingest|sync|search|merge|average|validate|sensitivity|report}
# rayon uses the CPUs SLURM granted, not every core of the node.
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
shard_file() { echo "$BUILD/shards/search-$1of$SHARDS.json"; }
echo "exocal $stage: job ${SLURM_JOB_ID:-?} task ${SLURM_ARRAY_TASK_ID:--} on $(hostname) with $RAYON_NUM_THREADS CPU(s) in $PWD"
case $stage in
simulate)
    tmp="$DATASET.tmp-${SLURM_JOB_ID:-$$}"
    rm -rf "$tmp"
    "$EXOCAL" simulate --cohort "$COHORT" --out "$tmp"
    rm -rf "$DATASET"
    mv "$tmp" "$DATASET"
    ;;
ingest)
    rm -rf "$BUILD/subjects"
    "$EXOCAL" ingest --dataset "$DATASET" --out "$BUILD/subjects" --device "$DEVICE"
    ;;
sync)
    "$EXOCAL" sync --build "$BUILD/subjects" --device "$DEVICE"
    ;;
search)
    i=${SLURM_ARRAY_TASK_ID:?the search stage runs as an array job (--array=1-SHARDS)}
    mkdir -p "$BUILD/shards"
    "$EXOCAL" search --build "$BUILD/subjects" --pipeline "$PIPELINE" --shard "$i/$SHARDS" \
        --out "$(shard_file "$i")"
    ;;
merge)
    files=()
    for i in $(seq 1 "$SHARDS"); do files+=("$(shard_file "$i")"); done
    "$EXOCAL" merge "${files[@]}" --out "$BUILD/search.json"
    ;;
average)
    "$EXOCAL" average --search "$BUILD/search.json" --out "$BUILD/average.json"
    ;;
validate)
    mkdir -p "$REPORTS"
    "$EXOCAL" validate --build "$BUILD/subjects" --pipeline "$PIPELINE" --search "$BUILD/search.json" \
        --average "$BUILD/average.json" --out "$BUILD/validate.json" --summary "$REPORTS/summary.json"
    ;;
sensitivity)
    mkdir -p "$REPORTS"
    "$EXOCAL" sensitivity --device "$DEVICE" --pipeline "$PIPELINE" --out "$REPORTS/sensitivity.json"
    ;;
report)
    "$EXOCAL" report --summary "$REPORTS/summary.json" --sensitivity "$REPORTS/sensitivity.json" \
        --published "$PUBLISHED" --out "$REPORTS" > /dev/null
    ;;
*)
    echo "stage.sh: unknown stage '$stage'" >&2
    exit 2
    ;;
esac
echo "exocal $stage: done"
