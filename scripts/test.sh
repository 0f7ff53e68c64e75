#!/usr/bin/env bash
# The whole test suite: Rust (release build, shared with the Python extension) and pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TERM_COLOR=never
cargo test --release --workspace --exclude siloflow-py
# The stiff and extreme suite once more with the pair kernel in mixed precision (docs/physics.md §6).
DEM_CORE_TEST_PRECISION=mixed cargo test --release -p dem-core --test stability
# The benchmarks are not run here (timings are not tests), but they must build.
cargo build --release --benches --workspace --exclude siloflow-py
python3 -m pip install --quiet --disable-pip-version-check --root-user-action=ignore ".[test]"
# Lint and strict types of the Python package (settings in pyproject.toml), and the extension's
# stub against the module just built.
python3 -m ruff check python/siloflow
python3 -m mypy
python3 -m mypy.stubtest siloflow._core --mypy-config-file pyproject.toml --allowlist scripts/stubtest-allowlist.txt
python3 -m pytest -q tests
