#!/usr/bin/env bash
# Instructions per particle-step of the engine on the settled packing of benches/settled_packing.rs,
# counted by callgrind (valgrind), which counts the same whatever else the machine is doing: a
# speed measure that needs no quiet machine, though not a timing (memory stalls are not counted).
#
#   bash benches/instructions.sh [N] [PRECISIONS]      default: 20000 f64,mixed
#
# For each precision the benchmark runs under callgrind with 100 and with 200 timed steps (after
# its 500 warm-up steps, on one thread); the difference of the two totals over 100 N is the
# count per particle-step of the step loop alone (start-up, packing and warm-up cancel), in all and
# per function (callgrind_annotate).
#
# The bench is built for x86-64-v3 (AVX2, FMA available but unused by the kernels) into
# target/callgrind/, whatever the machine: valgrind cannot run AVX-512 code, which the work
# tree's native build uses where the CPU has it, and one fixed target makes counts from
# different machines comparable. The counts are of that build, not of the native one that the
# timings run.
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-20000}
precisions=${2:-f64,mixed}
command -v valgrind >/dev/null || { echo "valgrind is required (Debian: apt-get install valgrind)" >&2; exit 1; }
export CARGO_TARGET_DIR=target/callgrind RUSTFLAGS="-C target-cpu=x86-64-v3"
cargo build --release -p dem-core --bench settled_packing >&2
bench=$(ls -t target/callgrind/release/deps/settled_packing-* | grep -v '\.d$' | head -1)
# The packing is made (and cached) by a plain run first, so that callgrind times only the steps.
"$bench" "$n" --threads 1 --steps 1 >/dev/null
tmp=$(mktemp -d)
echo "| particles | precision | instructions per particle-step |"
echo "|---|---|---|"
for p in ${precisions//,/ }; do
    total() {
        valgrind --tool=callgrind --callgrind-out-file="$tmp/cg.$p.$1.out" "$bench" "$n" --threads 1 --steps "$1" --precision "$p" 2>&1 >/dev/null \
            | sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
    }
    a=$(total 100)
    b=$(total 200)
    echo "| $n | $p | $(( (b - a) / (100 * n) )) |"
done
# Where they go: per function (callgrind_annotate's exclusive counts, inlined code counted in the
# function it was inlined into), the same difference of the two runs over 100 N.
echo
echo "| precision | function | instructions per particle-step |"
echo "|---|---|---|"
for p in ${precisions//,/ }; do
    python3 - "$tmp/cg.$p.100.out" "$tmp/cg.$p.200.out" "$n" "$p" <<'PY'
import collections, re, subprocess, sys

def per_function(path):
    out = subprocess.run(["callgrind_annotate", "--auto=no", "--inclusive=no", "--threshold=100", path],
                         capture_output=True, text=True, check=True).stdout
    counts = collections.Counter()
    for line in out.splitlines():
        m = re.match(r"\s*([\d,]+) \(\s*[\d.]+%\)\s+(.*)", line)
        if not m or "PROGRAM TOTALS" in line:
            continue
        f = re.search(r"\.(?:rs|S|c):(.*)", m.group(2))
        name = (f.group(1) if f else m.group(2)).split(" [")[0].replace("::{{closure}}", "")
        counts[name] += int(m.group(1).replace(",", ""))
    return counts

a, b, n, p = per_function(sys.argv[1]), per_function(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
rows = sorted(((b[k] - a[k]) / (100 * n), k) for k in b)[::-1]
for v, k in rows:
    if v >= 1.0:
        print(f"| {p} | `{k}` | {v:.0f} |")
PY
done
rm -rf "$tmp"
