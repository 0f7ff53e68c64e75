#!/usr/bin/env bash
# Two workers of one thread each against one worker of two threads, on one settled state: the
# question `siloflow sweep --workers 2 --threads-per-worker 1` against `--workers 1
# --threads-per-worker 2` asks of a machine with two cores. Each configuration runs the discharge
# bench (`benches/discharge.rs --run-only`: the whole run driver, --time simulated seconds from
# the opening) and the two run in turn, --reps times. Two workers' throughput is the sum of the
# two side-by-side runs' particle-steps/s; the ratio printed is that over one two-thread run of
# the same repetition.
#
#   bash benches/workers_vs_threads.sh SETTLED_DIR [--time 0.005] [--reps 2]
#
# SETTLED_DIR is a fill (`siloflow fill SCENE --out DIR`, or a sweep's runs/<root>/fills/<key>/)
# with its scene.toml. Run it with nothing else on the machine; it prints the CPU model beside
# the table.
set -euo pipefail
cd "$(dirname "$0")/.."
from=${1:?usage: workers_vs_threads.sh SETTLED_DIR [--time T] [--reps N]}
shift
time=0.005
reps=2
while [ $# -gt 0 ]; do
    case "$1" in
    --time) time=$2; shift 2 ;;
    --reps) reps=$2; shift 2 ;;
    *) echo "unknown argument '$1'" >&2; exit 2 ;;
    esac
done
cargo bench -q -p siloflow --bench discharge --no-run 2>/dev/null
bin=$(ls -t target/release/deps/discharge-* | grep -v '\.d$' | head -1)
out=target/bench-workers
rate() { awk -F'|' '/^\| [0-9]+ \| [0-9.e+]+ \|/ {gsub(/ /, "", $3); print $3; exit}' "$1"; }
echo "CPU: $(grep -m1 '^model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//'), $(nproc) logical CPUs; $time s of discharge per run from $from"
echo
echo "| repetition | 1 worker x 2 threads (particle-steps/s) | 2 workers x 1 thread, each | 2 workers x 1 thread, sum | sum / two threads |"
echo "|---|---|---|---|---|"
mkdir -p "$out"
for r in $(seq 1 "$reps"); do
    "$bin" --from "$from" --threads 2 --time "$time" --run-only --out "$out/t2" > "$out/t2.txt"
    "$bin" --from "$from" --threads 1 --time "$time" --run-only --out "$out/w1" > "$out/w1.txt" &
    a=$!
    "$bin" --from "$from" --threads 1 --time "$time" --run-only --out "$out/w2" > "$out/w2.txt" &
    b=$!
    wait $a $b
    t2=$(rate "$out/t2.txt") w1=$(rate "$out/w1.txt") w2=$(rate "$out/w2.txt")
    python3 -c 'import sys; r = sys.argv[1]; t2, w1, w2 = map(float, sys.argv[2:]); print(f"| {r} | {t2:.3e} | {w1:.3e}, {w2:.3e} | {w1 + w2:.3e} | {(w1 + w2) / t2:.2f} |")' "$r" "$t2" "$w1" "$w2"
done
