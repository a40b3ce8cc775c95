#!/usr/bin/env bash
# A duffsweep sweep as a Slurm job array: task k of the array runs shard k of the rows, and a
# second job, started once every task has succeeded, merges the shards into the CSV the whole
# sweep would have written (and, with --sections, their sections files into its sections file).
#
#   scripts/slurm/sweep-array.sh N OUTDIR -- SWEEP-FLAGS...
#
# e.g. scripts/slurm/sweep-array.sh 16 atlas -- --model forced --omega 1:2.2:121 --x0=-8:8:64 --v0=-16:16:64 --t-end 600
# writes atlas/part-0.csv … atlas/part-15.csv (with their sidecars) and atlas/sweep.csv
# (with --sections also atlas/part-K.sections.csv and atlas/sweep.sections.csv).
# Extra sbatch options (partition, time, account) go in SBATCH_OPTS; with SBATCH_WAIT=1 the
# script returns only when the merge job has ended (its exit status).
set -euo pipefail
if [ $# -lt 3 ] || [ "$3" != "--" ]; then
    echo "usage: $0 N OUTDIR -- SWEEP-FLAGS..." >&2
    exit 2
fi
n=$1
out=$2
shift 3
bin=${DUFFSWEEP:-$(command -v duffsweep)}
mkdir -p "$out"
flags=$(printf '%q ' "$@")
# shellcheck disable=SC2086
job=$(sbatch --parsable ${SBATCH_OPTS:-} --array=0-$((n - 1)) --job-name=duffsweep \
    --output="$out/slurm-%A_%a.out" \
    --wrap="$bin sweep --quiet $flags --shard-from-env -o $out/part-\$SLURM_ARRAY_TASK_ID.csv")
# shellcheck disable=SC2086
sbatch --parsable ${SBATCH_OPTS:-} ${SBATCH_WAIT:+--wait} --dependency=afterok:"$job" --job-name=duffsweep-merge \
    --output="$out/slurm-merge-%j.out" \
    --wrap="$bin merge $out -o $out/sweep.csv"
echo "submitted array $job ($n shards) and its merge"
