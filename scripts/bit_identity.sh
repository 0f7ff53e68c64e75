#!/usr/bin/env bash
# Are two builds' results the same bits? Runs the tiny scene, a tiny run stopped at 1.6 s by the
# old build and resumed by the new one (the old checkpoint format must still resume), and the
# reduced scene on one thread, with both binaries, and compares each pair with
# scripts/compare_runs.py (every table column by its f64 bits; run.json's results, steadiness,
# phases, particle-steps and windows, timings left out).
#
#   bash scripts/bit_identity.sh OLD_BINARY NEW_BINARY OUT_DIR [SCENES_DIR]
#
# SCENES_DIR (default scenes/) is read once for both builds. Exit 0 when every pair agrees.
# About 20 min on 2 cores, most of it the two reduced runs.
set -euo pipefail
OLD=$(realpath "${1:?old binary}"); NEW=$(realpath "${2:?new binary}"); O=${3:?output directory}
S=${4:-scenes}
cd "$(dirname "$0")/.."
mkdir -p "$O"
rm -rf "$O"/old_* "$O"/new_*
"$OLD" run "$S/tiny_R04.toml" --out "$O/old_tiny" --quiet
"$NEW" run "$S/tiny_R04.toml" --out "$O/new_tiny" --quiet
"$OLD" run "$S/tiny_R04.toml" --out "$O/new_tiny_resumed" --until 1.6 --quiet
"$NEW" run --resume "$O/new_tiny_resumed" --quiet
"$OLD" run "$S/reduced_R06.toml" --out "$O/old_reduced" --threads 1 --quiet
"$NEW" run "$S/reduced_R06.toml" --out "$O/new_reduced" --threads 1 --quiet
status=0
for pair in "old_tiny new_tiny" "old_tiny new_tiny_resumed" "old_reduced new_reduced"; do
    set -- $pair
    echo "== $1 against $2"
    python3 scripts/compare_runs.py "$O/$1" "$O/$2" || status=1
done
exit $status
