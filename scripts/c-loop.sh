#!/usr/bin/env bash
# The CPU backend against the hand-vectorised C reference loop (benches/c/forced_rk4.c), on the
# same work in the same run, twice:
#  1. the forced f32 case of `duffsweep bench` (N trajectories × S RK4 steps of dt = 0.01,
#     Ω = 0.5…3.5, from x0 = 1, t-measure = max(t-end/4, 60)), where the sweep also runs its
#     phase fit over the measuring window (30 % of the steps at S = 20,000);
#  2. a long transient: 5·S steps with the shortest window the sweep accepts at Ω = 0.5
#     (t-measure 60, four periods), so that 94 % of the steps are the mechanics alone, the work
#     the C loop does.
#
#   scripts/c-loop.sh [N] [S] [PAIRS] > results/c-loop.md
#
# Needs gcc with OpenMP and a release build of duffsweep (`cargo build --release`, or
# DUFFSWEEP=path). Each pair runs the C loop, the C loop without FMA contraction, and then the
# whole `duffsweep sweep` command (CPU backend, f32, CSV to a temporary folder); each table gives
# every pair and the median ratio. The C loop's peaks of every 4096-th trajectory are compared
# with the sweep's `peak` column, to show that both integrate the same trajectories.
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
cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')
# The C loop's vector width (floats per register, 16 with AVX-512, else 8): its last field.
width=$("$tmp/forced_rk4" 32 1 | awk '{ print $6 }')
isa=$([ "$width" = 16 ] && echo AVX-512 || echo AVX2)
threads=$(nproc)

# compare STEPS T_MEASURE: the table of PAIRS pairs, its median and the peaks' agreement.
compare() {
    local s=$1 t_meas=$2 t_end rows=() ratios=() median agree col
    t_end=$(awk -v s="$s" 'BEGIN { printf "%.10g", s * 0.01 }')
    sweep=(sweep --model forced --omega "0.5:3.5:$n" --t-end "$t_end" --t-measure "$t_meas"
        --precision f32 --backend cpu --quiet -o "$tmp/sweep.csv")
    for _ in $(seq "$pairs"); do
        read -r _ _ c_s c_rate _ < <("$tmp/forced_rk4" "$n" "$s" 0 "$t_meas")
        read -r _ _ nf_s nf_rate _ < <("$tmp/no_fma" "$n" "$s" 0 "$t_meas")
        start=$(date +%s.%N)
        "$bin" "${sweep[@]}"
        end=$(date +%s.%N)
        d_s=$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.3f", b - a }')
        d_rate=$(awk -v n="$n" -v s="$s" -v t="$d_s" 'BEGIN { printf "%.3e", n * s / t }')
        ratio=$(awk -v c="$c_s" -v d="$d_s" 'BEGIN { printf "%.3f", c / d }')
        nf_ratio=$(awk -v c="$nf_s" -v d="$d_s" 'BEGIN { printf "%.3f", c / d }')
        rows+=("| $c_s | $c_rate | $nf_s | $nf_rate | $d_s | $d_rate | $ratio | $nf_ratio |")
        ratios+=("$ratio")
    done
    median=$(printf '%s\n' "${ratios[@]}" | sort -g | awk '{ a[NR] = $1 } END { print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2 }')
    "$tmp/forced_rk4" "$n" "$s" 4096 "$t_meas" | tail -n +2 > "$tmp/c_peaks"
    col=$(head -1 "$tmp/sweep.csv" | tr ',' '\n' | grep -nx peak | cut -d: -f1)
    agree=$(awk -F, -v col="$col" 'NR == FNR { c[$1] = $2; next } FNR > 1 && ((FNR - 2) in c) {
            k++; d = $col - c[FNR - 2]; if (d < 0) d = -d; r = d / c[FNR - 2]; if (r > worst) worst = r; if (r < 1e-3) ok++ }
        END { printf "%d of %d within 1e-3 (largest relative difference %.2e)", ok, k, worst }' \
        FS=' ' "$tmp/c_peaks" FS=, "$tmp/sweep.csv")
    cat <<TABLE
The command: \`duffsweep ${sweep[*]:0:14}\`.

| C s | C steps/s | C, no FMA, s | C, no FMA, steps/s | duffsweep s | duffsweep steps/s | ratio | ratio to C without FMA |
|---|---|---|---|---|---|---|---|
$(printf '%s\n' "${rows[@]}")

Median ratio: **$median**. Same trajectories: the C loop's peak |x| against the sweep's \`peak\`
column, every 4096-th trajectory: $agree.
TABLE
}

t_end=$(awk -v s="$steps" 'BEGIN { printf "%.10g", s * 0.01 }')
t_meas=$(awk -v t="$t_end" 'BEGIN { m = t / 4; if (m < 60) m = 60; if (m > t) m = t; printf "%.10g", m }')
bench_table=$(compare "$steps" "$t_meas")
long_table=$(compare $((5 * steps)) 60)
cat <<EOF
# The CPU backend against a hand-vectorised C loop

Command: \`scripts/c-loop.sh $n $steps $pairs\` on $cpu ($threads threads). The C loop
(\`benches/c/forced_rk4.c\`, \`gcc $flags\`) integrates the forced f32 case of \`duffsweep bench\`
($n trajectories, RK4 with dt = 0.01, Ω = 0.5…3.5, from x0 = 1), with the kernel's phasor
rotation and the peak |x| over the measuring window: vectors of $width floats (one $isa
register, the widest this CPU has; duffsweep's lanes loop runs $isa here too), two groups
interleaved, FMA, OpenMP. It leaves out what the kernel also does: the divergence test, the
phase fit over the measuring window and its observables, the rows. The other column is the
whole \`duffsweep sweep\` command (its CSV in a temporary folder). Each pair runs the C loop, the
same loop compiled without FMA contraction (\`-ffp-contract=off\`), then the command; ratio = C
seconds / duffsweep seconds (1.0: as fast as the C loop).

## The bench's work: $steps steps, a measuring window of $t_meas

The sweep's phase fit runs over the last $t_meas time units, $(awk -v a="$t_meas" -v b="$t_end" 'BEGIN { printf "%.0f", 100 * a / b }') % of the steps.

$bench_table

## A long transient: $((5 * steps)) steps, a measuring window of 60

The shortest window the sweep accepts at Ω = 0.5 (four periods), so that
$(awk -v s="$((5 * steps))" 'BEGIN { printf "%.0f", 100 * (1 - 6000 / s) }') % of the steps are the mechanics alone: what the C loop does.

$long_table
EOF
