#!/usr/bin/env bash
# The study-level test of the mixed-precision pair kernel (docs/physics.md §6): each scene run in
# f64 and in mixed precision on the same settled state, seed by seed, and every difference of W,
# v(0), ν_v, φ(0) and ν_φ tested at once (python -m siloflow.converge.paired, joint.json).
#
#   bash scripts/precision_study.sh run SEED...   the reduced sweep (scenes/reduced_R05..R08.toml,
#                                                 k_n = 1e6) and the reduced silo at the paper's
#                                                 stiffness (scenes/stiff_R06_tc40.toml,
#                                                 k_n = 1e8), each with its mixed twin, as one
#                                                 sweep into runs/precision/ (2 workers of one
#                                                 thread; rerun to continue)
#   bash scripts/precision_study.sh report DIR    the paired differences of every scene and its
#                                                 twin into DIR/<scene>/, and DIR/joint.json: one
#                                                 test over all of them
#
# The twins are made on the first call: each scene's copy with run.precision = "mixed" and
# nothing else changed (checked), frozen into runs/precision/scenes/ with the commit the scenes
# came from. The fill ignores run.precision (it always runs in f64), so a scene and its twin open
# one settled state per seed. The runs use the build of PINNED (runs/pinned-<short>, made by
# `bash scripts/paper_study.sh pin COMMIT` from a commit that has the mixed mode); the report
# uses the work tree's installed package.
set -euo pipefail
cd "$(dirname "$0")/.."
SCENES=(reduced_R05 reduced_R06 reduced_R07 reduced_R08 stiff_R06_tc40)
OUT=runs/precision

case "${1:-}" in
run)
    shift
    [ $# -gt 0 ] || { echo "run needs seeds" >&2; exit 2; }
    p=${PINNED:?set PINNED=runs/pinned-<short>, a build with run.precision}
    [ -x "$p/bin/siloflow" ] || { echo "no build in $p: bash scripts/paper_study.sh pin COMMIT" >&2; exit 2; }
    export PATH="$(pwd)/$p/venv/bin:$(pwd)/$p/bin:$PATH" VIRTUAL_ENV="$(pwd)/$p/venv"
    mkdir -p "$OUT/scenes"
    if [ ! -e "$OUT/scenes/COMMIT" ]; then
        python3 - "$OUT/scenes" "${SCENES[@]}" <<'PY'
import sys, tomllib
from pathlib import Path

out = Path(sys.argv[1])
for name in sys.argv[2:]:
    text = Path(f"scenes/{name}.toml").read_text()
    (out / f"{name}.toml").write_text(text)
    lines = text.splitlines(keepends=True)
    k = lines.index("[run]\n")
    lines.insert(k + 1, 'precision = "mixed"\n')
    head = 'description = """\n'
    assert lines[0] == head, name
    lines[0] = head + f'The mixed-precision twin of scenes/{name}.toml (run.precision = "mixed", nothing else\nchanged). '
    twin = "".join(lines)
    a, b = tomllib.loads(text), tomllib.loads(twin)
    assert b["run"].pop("precision") == "mixed" and "precision" not in a["run"], name
    a.pop("description"), b.pop("description")
    assert a == b, name
    (out / f"{name}_mixed.toml").write_text(twin)
PY
        git log -1 --format=%H -- scenes > "$OUT/scenes/COMMIT"
    fi
    files=()
    for s in "${SCENES[@]}"; do files+=("$OUT/scenes/$s.toml" "$OUT/scenes/${s}_mixed.toml"); done
    siloflow sweep "${files[@]}" --out "$OUT" --seed-list "$@" --workers 2 --threads-per-worker 1
    ;;
report)
    dir=${2:?report needs an output directory}
    for s in "${SCENES[@]}"; do
        python3 -m siloflow.converge.paired "$OUT" --ref "$s" --test "${s}_mixed" --out "$dir/$s"
    done
    python3 - "$dir" "${SCENES[@]}" <<'PY'
import json, sys
from pathlib import Path

import polars as pl

from siloflow.converge.paired import joint_test

d = Path(sys.argv[1])
frames = [
    pl.read_parquet(d / s / "differences.parquet").with_columns((pl.lit(s + ":") + pl.col("quantity")).alias("quantity"))
    for s in sys.argv[2:]
]
j = joint_test(pl.concat(frames))
(d / "joint.json").write_text(json.dumps({"scenes": sys.argv[2:], **j}, indent=2) + "\n")
print(f"all differences zero: chi2 = {j['chi2']:.2f} on {j['dof']} degrees of freedom, p = {j['p']:.3g}")
PY
    ;;
*)
    sed -n '2,21p' "$0"
    exit 2
    ;;
esac
