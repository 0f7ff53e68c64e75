#!/usr/bin/env bash
# siloflow against LAMMPS on the same settled state (see README.md beside this file).
#
#   bash benches/lammps/compare.sh [compare.py options]      e.g. --reps 5 --steps 2000
#
# 1. installs LAMMPS (the PyPI wheel lammps==2025.7.22.4.0, the 22 Jul 2025 stable release,
#    update 4, with MPICH from the `mpi` extra) and pyarrow into target/lammps-env, once;
# 2. builds siloflow (for the fill) and the engine bench benches/lammps_state.rs, and copies the
#    bench binary to target/lammps-bench/bin/ so that later edits to the tree cannot rebuild it
#    half-way through the timings;
# 3. runs compare.py with the environment's Python: fill (cached), both codes, the tables.
#
# Environment: LAMMPS_ENV (default target/lammps-env), SKIP_BUILD=1 to reuse the built binaries.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
env_dir="${LAMMPS_ENV:-$root/target/lammps-env}"
lammps_version="2025.7.22.4.0"
stamp="$env_dir/.installed-lammps-$lammps_version"

# --- 1. LAMMPS in its own virtual environment (idempotent) ---------------------------------
installed() {
    [[ -f "$stamp" ]] && "$env_dir/bin/python" - <<'EOF' 2>/dev/null
import os, lammps, pyarrow
assert os.access(os.path.join(os.path.dirname(lammps.__file__), "lmp"), os.X_OK)
EOF
}
if installed; then
    echo "LAMMPS $lammps_version: installed in $env_dir"
else
    echo "installing LAMMPS $lammps_version (PyPI wheel, MPICH) and pyarrow into $env_dir"
    python3 -m venv "$env_dir"
    "$env_dir/bin/python" -m pip install --quiet "lammps[mpi]==$lammps_version" pyarrow
    lmp_bin="$("$env_dir/bin/python" -c 'import lammps, os; print(os.path.join(os.path.dirname(lammps.__file__), "lmp"))')"
    # The wheel's binary needs MPICH's libmpi.so.12, which the mpich wheel puts in $env_dir/lib.
    help="$(LD_LIBRARY_PATH="$env_dir/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" "$lmp_bin" -h)"
    for pkg in GRANULAR OPENMP; do
        grep -qw "$pkg" <<<"$help" || { echo "the LAMMPS wheel lacks the $pkg package" >&2; exit 1; }
    done
    for style in gran/hooke/history wall/gran wall/gran/region nve/sphere; do
        grep -qF "$style" <<<"$help" || { echo "the LAMMPS wheel lacks $style" >&2; exit 1; }
    done
    grep -q "MPICH" <<<"$help" || echo "warning: this LAMMPS build reports no MPICH; use --lammps-parallel omp" >&2
    touch "$stamp"
fi

# --- 2. siloflow and its bench -----------------------------------------------------------------
bench_dir="$root/target/lammps-bench/bin"
mkdir -p "$bench_dir"
if [[ "${SKIP_BUILD:-0}" != 1 || ! -x "$bench_dir/lammps_state" ]]; then
    # siloflow itself only makes the settled packing (cached, never timed): if the tree does not
    # build right now but a binary exists, go on with it.
    if ! cargo build --release -p siloflow; then
        [[ -x "$root/target/release/siloflow" ]] || { echo "siloflow does not build" >&2; exit 1; }
        echo "warning: cargo build -p siloflow failed; using the existing target/release/siloflow for the fill" >&2
    fi
    exe="$(cargo build --release --benches -p dem-core --message-format=json \
        | "$env_dir/bin/python" -c '
import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == "lammps_state" and m.get("executable"):
        print(m["executable"])')"
    [[ -x "$exe" ]] || { echo "could not build the lammps_state bench" >&2; exit 1; }
    cp "$exe" "$bench_dir/lammps_state"
fi

# --- 3. the comparison -------------------------------------------------------------------------
exec "$env_dir/bin/python" "$root/benches/lammps/compare.py" --env "$env_dir" \
    --bench "$bench_dir/lammps_state" "$@"
