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
# The environment:
#   SBATCH_OPTS  extra sbatch options for both jobs (partition, time, account, --cpus-per-task)
#   SBATCH_WAIT  if set, the script returns only when the merge job has ended (its exit status)
#   FORMAT       csv (default) or parquet: the shards' and the merged files' format
#   ARRAY        the task ids to (re)submit, e.g. 3,7 (default 0-(N-1)); each task then runs
#                shard TASK/N, and the merge job waits for these tasks
#   DUFFSWEEP    the binary (default: duffsweep on the PATH)
# SWEEP-FLAGS must not hold -o, --meta, --sections-out, --format, --checkpoint, --resume, --shard,
# --shard-from-env or --shard-count: the script gives each task its shard and its files (FORMAT
# sets the format), nor a --config file that sets meta, sections-out or a checkpoint. They are
# checked (`duffsweep sweep --dry-run`, shard 0) before anything is submitted; a bad flag stops
# the script there (exit 2), and an OUTDIR it made is removed again.
set -euo pipefail
if [ $# -lt 3 ] || [ "$3" != "--" ]; then
    echo "usage: $0 N OUTDIR -- SWEEP-FLAGS..." >&2
    exit 2
fi
n=$1
out=$2
shift 3
case $n in
    '' | *[!0-9]* | 0) echo "$0: N must be a whole number of shards, at least 1 (got '$n')" >&2; exit 2 ;;
esac
for f in "$@"; do
    case $f in
        -o | --output | --output=* | -o?* | --meta | --meta=* | --sections-out | --sections-out=* | \
            --shard | --shard=* | --shard-from-env | --shard-count | --shard-count=*)
            echo "$0: leave $f out of SWEEP-FLAGS: the script gives each task its shard and its files" >&2
            exit 2
            ;;
        --dry-run)
            echo "$0: leave --dry-run out of SWEEP-FLAGS: the script runs one itself before it submits" >&2
            exit 2
            ;;
        --format | --format=*)
            echo "$0: leave $f out of SWEEP-FLAGS: set FORMAT=csv or FORMAT=parquet instead" >&2
            exit 2
            ;;
        --checkpoint | --checkpoint=* | --resume | --resume=* | --checkpoint-every | --checkpoint-every=*)
            echo "$0: leave $f out of SWEEP-FLAGS: every task would save to the same file; split the sweep into more, shorter shards instead" >&2
            exit 2
            ;;
    esac
done
ext=${FORMAT:-csv}
case $ext in
    csv | parquet) ;;
    *) echo "$0: FORMAT must be csv or parquet (got '$ext')" >&2; exit 2 ;;
esac
bin=${DUFFSWEEP:-$(command -v duffsweep || true)}
if [ -z "$bin" ] || [ ! -x "$bin" ]; then
    echo "$0: no duffsweep binary: put it on the PATH or set DUFFSWEEP=/path/to/duffsweep" >&2
    exit 2
fi
# The topmost folder of OUTDIR that this script makes (none if OUTDIR is there).
made=
if [ ! -d "$out" ]; then
    made=$out
    while [ ! -d "$(dirname -- "$made")" ]; do made=$(dirname -- "$made"); done
    mkdir -p -- "$out"
fi
# Removes the folders this script made, where nothing was submitted (empty ones only).
undo() {
    [ -n "$made" ] || return 0
    local d=$out
    while rmdir -- "$d" 2>/dev/null && [ "$d" != "$made" ]; do d=$(dirname -- "$d"); done
}
if ! check=$("$bin" sweep --dry-run --quiet "$@" --shard "0/$n" -o "$out/part-0.$ext" 2>&1); then
    printf '%s\n' "$check" >&2
    echo "$0: the sweep's flags above were refused; nothing was submitted" >&2
    undo
    exit 2
fi
# A --config file may name the sidecar or the sections file (every task would write that one)
# or a checkpoint: the dry run says which files shard 0 would write.
own=yes
case $check in
    *"; sidecar $out/part-0.$ext.json"*) ;;
    *) own=meta ;;
esac
case $check in
    *"; sections to $out/part-0.sections.$ext"*) ;;
    *"; sections to "*) own=sections-out ;;
esac
case $check in
    *"; checkpointed to "* | *"; resumed from "*) own=checkpoint ;;
esac
if [ "$own" != yes ]; then
    echo "$0: a --config file names $own: every task would write that one file; leave it out" >&2
    undo
    exit 2
fi
flags=$(printf '%q ' "$@")
qbin=$(printf '%q' "$bin")
qout=$(printf '%q' "$out")
# A whole array takes its shard from Slurm's variables; some of its tasks alone (ARRAY) name
# theirs, as SLURM_ARRAY_TASK_COUNT then counts only them.
if [ -n "${ARRAY:-}" ]; then
    array=$ARRAY
    shard="--shard \$SLURM_ARRAY_TASK_ID/$n"
else
    array=0-$((n - 1))
    shard=--shard-from-env
fi
# shellcheck disable=SC2086
if ! job=$(sbatch --parsable ${SBATCH_OPTS:-} --array="$array" --job-name=duffsweep \
    --output="$out/slurm-%A_%a.out" \
    --wrap="$qbin sweep --quiet $flags $shard -o $qout/part-\$SLURM_ARRAY_TASK_ID.$ext"); then
    echo "$0: sbatch refused the array; nothing was submitted" >&2
    undo
    exit 1
fi
# shellcheck disable=SC2086
sbatch --parsable ${SBATCH_OPTS:-} ${SBATCH_WAIT:+--wait} --dependency=afterok:"$job" --job-name=duffsweep-merge \
    --output="$out/slurm-merge-%j.out" \
    --wrap="$qbin merge $qout -o $qout/sweep.$ext"
echo "submitted array $job (tasks $array of $n shards) and its merge"
