#!/usr/bin/env bash
# Instructions per particle-step of the engine on the settled packing of benches/settled_packing.rs,
# counted by callgrind (valgrind), which counts the same whatever else the machine is doing: a
# speed measure that needs no quiet machine, though not a timing (memory stalls are not counted).
#
#   bash benches/instructions.sh [N] [PRECISIONS]      default: 20000 f64,mixed
#
# For each precision the benchmark runs under callgrind with 100 and with 200 timed steps (after
# its 500 warm-up steps, on one thread); the difference of the two totals over 100 N is the
# count per particle-step of the step loop alone (start-up, packing and warm-up cancel).
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-20000}
precisions=${2:-f64,mixed}
command -v valgrind >/dev/null || { echo "valgrind is required (Debian: apt-get install valgrind)" >&2; exit 1; }
cargo build --release -p dem-core --bench settled_packing >&2
bench=$(ls -t target/release/deps/settled_packing-* | grep -v '\.d$' | head -1)
# The packing is made (and cached) by a plain run first, so that callgrind times only the steps.
"$bench" "$n" --threads 1 --steps 1 >/dev/null
tmp=$(mktemp -d)
echo "| particles | precision | instructions per particle-step |"
echo "|---|---|---|"
for p in ${precisions//,/ }; do
    total() {
        valgrind --tool=callgrind --callgrind-out-file="$tmp/cg.out" "$bench" "$n" --threads 1 --steps "$1" --precision "$p" 2>&1 >/dev/null \
            | sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
    }
    a=$(total 100)
    b=$(total 200)
    echo "| $n | $p | $(( (b - a) / (100 * n) )) |"
done
rm -rf "$tmp"
