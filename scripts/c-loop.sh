#!/usr/bin/env bash
# The CPU backend against the hand-vectorised C reference loop (benches/c/forced_rk4.c), on the
# same work in the same run: the forced f32 case of `duffsweep bench` (N trajectories × S RK4
# steps of dt = 0.01, Ω = 0.5…3.5, from x0 = 1, t-measure = max(t-end/4, 60)).
#
#   scripts/c-loop.sh [N] [S] [PAIRS] > results/c-loop.md
#
# Needs gcc with OpenMP and a release build of duffsweep (`cargo build --release`, or
# DUFFSWEEP=path). Each pair runs the C loop and then the whole `duffsweep sweep` command (CPU
# backend, f32, CSV to a temporary folder); the table gives every pair and the median ratio.
# The C loop's peaks of every 4096-th trajectory are compared with the sweep's `peak` column, to
# show that both integrate the same trajectories.
set -euo pipefail
n=${1:-65536}
steps=${2:-20000}
pairs=${3:-3}
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${DUFFSWEEP:-$root/target/release/duffsweep}
[ -x "$bin" ] || { echo "c-loop.sh: no $bin; run cargo build --release first" >&2; exit 2; }
command -v gcc >/dev/null || { echo "c-loop.sh: needs gcc" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
flags="-O3 -march=native -ffp-contract=fast -fopenmp"
gcc $flags "$root/benches/c/forced_rk4.c" -o "$tmp/forced_rk4" -lm
gcc ${flags/-ffp-contract=fast/-ffp-contract=off} "$root/benches/c/forced_rk4.c" -o "$tmp/no_fma" -lm
t_end=$(awk -v s="$steps" 'BEGIN { printf "%.10g", s * 0.01 }')
t_meas=$(awk -v t="$t_end" 'BEGIN { m = t / 4; if (m < 60) m = 60; if (m > t) m = t; printf "%.10g", m }')
sweep=(sweep --model forced --omega "0.5:3.5:$n" --t-end "$t_end" --t-measure "$t_meas"
    --precision f32 --backend cpu --quiet -o "$tmp/sweep.csv")
cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')
threads=$(nproc)
rows=()
ratios=()
for _ in $(seq "$pairs"); do
    read -r _ _ c_s c_rate _ < <("$tmp/forced_rk4" "$n" "$steps")
    read -r _ _ nf_s nf_rate _ < <("$tmp/no_fma" "$n" "$steps")
    start=$(date +%s.%N)
    "$bin" "${sweep[@]}"
    end=$(date +%s.%N)
    d_s=$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.3f", b - a }')
    d_rate=$(awk -v n="$n" -v s="$steps" -v t="$d_s" 'BEGIN { printf "%.3e", n * s / t }')
    ratio=$(awk -v c="$c_s" -v d="$d_s" 'BEGIN { printf "%.3f", c / d }')
    nf_ratio=$(awk -v c="$nf_s" -v d="$d_s" 'BEGIN { printf "%.3f", c / d }')
    rows+=("| $c_s | $c_rate | $nf_s | $nf_rate | $d_s | $d_rate | $ratio | $nf_ratio |")
    ratios+=("$ratio")
done
median=$(printf '%s\n' "${ratios[@]}" | sort -g | awk '{ a[NR] = $1 } END { print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2 }')
# Same trajectories: the C loop's peaks against the sweep's, every 4096-th trajectory.
"$tmp/forced_rk4" "$n" "$steps" 4096 | tail -n +2 > "$tmp/c_peaks"
col=$(head -1 "$tmp/sweep.csv" | tr ',' '\n' | grep -nx peak | cut -d: -f1)
agree=$(awk -F, -v col="$col" 'NR == FNR { c[$1] = $2; next } FNR > 1 && ((FNR - 2) in c) {
        k++; d = $col - c[FNR - 2]; if (d < 0) d = -d; r = d / c[FNR - 2]; if (r > worst) worst = r; if (r < 1e-3) ok++ }
    END { printf "%d of %d within 1e-3 (largest relative difference %.2e)", ok, k, worst }' \
    FS=' ' "$tmp/c_peaks" FS=, "$tmp/sweep.csv")
cat <<EOF
# The CPU backend against a hand-vectorised C loop

Command: \`scripts/c-loop.sh $n $steps $pairs\` on $cpu ($threads threads). The C loop
(\`benches/c/forced_rk4.c\`, \`gcc $flags\`) integrates the forced f32 case of \`duffsweep bench\`
($n trajectories × $steps RK4 steps, dt = 0.01, Ω = 0.5…3.5, from x0 = 1), with the kernel's
phasor rotation and its peak |x| over the last $t_meas time units: eight-float vectors, two
groups interleaved, FMA, OpenMP. It leaves out what the kernel also does: the divergence test,
the phase fit over the measuring window and its observables, the rows. The other column is the
whole \`duffsweep ${sweep[*]:0:14}\` command (its CSV in a temporary folder). Each pair runs the
C loop, the same loop compiled without FMA contraction (\`-ffp-contract=off\`), then the
command; ratio = C seconds / duffsweep seconds (1.0: as fast as the C loop).

| C s | C steps/s | C, no FMA, s | C, no FMA, steps/s | duffsweep s | duffsweep steps/s | ratio | ratio to C without FMA |
|---|---|---|---|---|---|---|---|
$(printf '%s\n' "${rows[@]}")

Median ratio: **$median**. Same trajectories: the C loop's peak |x| against the sweep's \`peak\`
column, every 4096-th trajectory: $agree.
EOF
