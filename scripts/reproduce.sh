#!/usr/bin/env bash
# Remakes one folder of results/ from its command, at the checked-out commit, and writes the
# folder's README header (command, commit, CPU, threads, wall time).
#
#   bash scripts/reproduce.sh NAME [RUNS]
#
# NAME is one of:
#   tiny_R04             the tiny scene's run (1500 spheres, ~30 s): the committed numbers the
#                        test suite compares bit for bit (crates/siloflow/tests/resume.rs)
#   main_R06             the README's main job: scenes/reduced_R06.toml, seed 1 (~4 min)
#   reduced_sweep_seeds  the reduced radii R = 5..8 r_p x 4 seeds as one sweep, and its report
#                        (~40 min on 2 cores)
#   converge_R06         the error-against-run-time study on scenes/reduced_R06.toml (~20 min)
#
# RUNS is the scratch folder for the full outputs (default runs/reproduce/NAME, ignored by git);
# only the small outputs are copied into results/NAME. The records of their own commit
# (results/bench, results/paper_R09_fill, results/paper_R09_fill_attempt) are not remade here:
# their READMEs name their commands and commits.
#
# Needs the Python package of this checkout installed (`pip install .`) for the sweep, report and
# converge commands; the run itself uses the same engine through the `siloflow` command.
set -euo pipefail
cd "$(dirname "$0")/.."
name=${1:?usage: bash scripts/reproduce.sh NAME [RUNS] (NAME: tiny_R04, main_R06, reduced_sweep_seeds, converge_R06)}
runs=${2:-runs/reproduce/$name}
dest=results/$name
commit=$(git rev-parse HEAD)
if ! git diff --quiet HEAD -- crates python scenes Cargo.toml Cargo.lock pyproject.toml; then
  echo "error: the working tree differs from $commit in crates/, python/, scenes/ or the manifests; commit first, so the results name the code that made them" >&2
  exit 2
fi
cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//')
cores=$(nproc)
command -v siloflow >/dev/null || { echo "error: the siloflow command is missing: pip install . first" >&2; exit 2; }
# The installed Python package must be this checkout's (its sources; the extension is built by
# the same `pip install .`).
site=$(cd / && python3 -c 'import os, siloflow; print(os.path.dirname(siloflow.__file__))')
if ! diff -rq -x '__pycache__' -x '*.so' python/siloflow "$site" >/dev/null; then
  echo "error: the installed siloflow package ($site) is not this checkout's python/siloflow: pip install . first" >&2
  exit 2
fi
rm -rf "$runs"
mkdir -p "$runs" "$dest"
start=$(date +%s)

header() { # header TITLE COMMAND...
  local title=$1; shift
  {
    echo "# $title"
    echo
    echo "Made by \`bash scripts/reproduce.sh $name\` at commit \`$commit\`, on a $cores-core machine"
    echo "($cpu), with nothing else running unless noted below. The command:"
    echo
    echo '```bash'
    printf '%s\n' "$@"
    echo '```'
    echo
    echo "Wall time of the whole command: $(( $(date +%s) - start )) s."
    echo
  }
}

case "$name" in
  tiny_R04)
    cmd="siloflow run scenes/tiny_R04.toml --out $runs --threads 2 --quiet"
    $cmd | tee "$runs/final_line.txt"
    rm -f "$dest"/*.parquet "$dest"/run.json
    cp "$runs"/run.json "$runs"/crossings.parquet "$runs"/flow.parquet "$runs"/profiles.parquet "$runs"/final_line.txt "$dest/"
    {
      header "The tiny scene's run, kept bit for bit" "$cmd"
      echo "The test suite runs the same scene on two threads and compares its crossings table and"
      echo "its results in \`run.json\` with these files bit for bit"
      echo "(\`crates/siloflow/tests/resume.rs\`), so that a change that moves results is seen. A"
      echo "change meant to move them remakes this folder with the command above."
      echo
      echo "Final line:"
      echo
      echo '```text'
      cat "$runs/final_line.txt"
      echo '```'
    } > "$dest/README.md"
    ;;
  main_R06)
    cmd="siloflow run scenes/reduced_R06.toml --out $runs --quiet"
    $cmd | tee "$runs/final_line.txt"
    rm -f "$dest"/*
    cp "$runs"/run.json "$runs"/profiles.parquet "$runs"/flow.parquet "$runs"/final_line.txt "$dest/"
    {
      header "The README's main job: the reduced silo at R = 6 r_p, seed 1" "$cmd"
      echo "(The README's command, \`cargo run --release -- run scenes/reduced_R06.toml --out out/\`,"
      echo "runs the same engine and gives the same bits.)"
      echo
      echo "Final line:"
      echo
      echo '```text'
      cat "$runs/final_line.txt"
      echo '```'
    } > "$dest/README.md"
    ;;
  reduced_sweep_seeds)
    S="scenes/reduced_R05.toml scenes/reduced_R06.toml scenes/reduced_R07.toml scenes/reduced_R08.toml"
    cmd1="siloflow sweep $S --seeds 4 --workers 2 --out $runs"
    cmd2="siloflow report $runs"
    $cmd1
    mkdir -p "$runs/report"
    $cmd2 > "$runs/report.txt"
    cp "$runs/report.txt" "$runs/report/summary.txt"
    rm -rf "$dest/runs" "$dest/report" "$dest/runs.parquet"
    mkdir -p "$dest/runs" "$dest/report"
    cp "$runs/runs.parquet" "$dest/"
    cp "$runs"/report/* "$dest/report/"
    for d in "$runs"/runs/scene=*/seed=*; do
      scene=$(basename "$(dirname "$d")"); scene=${scene#scene=reduced_}
      seed=$(basename "$d"); seed=${seed#seed=}
      mkdir -p "$dest/runs/${scene}_seed$seed"
      cp "$d"/run.json "$d"/profiles.parquet "$d"/flow.parquet "$dest/runs/${scene}_seed$seed/"
    done
    {
      header "The reduced sweep with 4 seeds per radius" "$cmd1" "$cmd2 > $runs/report/summary.txt"
      echo "Four fills (one per seed, shared by the four radii) and 16 discharges, two at a time on"
      echo "one thread each."
      echo
      echo "* \`runs.parquet\`: one row per run (the report's sweep columns with the steadiness"
      echo "  flags and the measured v(0), plus scene, seed, status, wall time, particle-steps/s);"
      echo "* \`report/\`: \`fig2.png\`, \`fig3.png\`, \`w_of_R.png\`, \`sweep.parquet\`, \`fits.json\`"
      echo "  (every fit with χ²/dof, its degrees of freedom, the p-value and the errors scaled by"
      echo "  √(χ²/dof) where it exceeds 1, the unscaled ones beside them), \`ensemble.parquet\` and"
      echo "  \`summary.txt\` (the report's text: fits, each run's v(0) against √(2gR), the"
      echo "  steadiness flags, the continuity check and the flux decomposition per run);"
      echo "* \`runs/<R>_seed<k>/\`: each run's \`run.json\`, \`profiles.parquet\` and \`flow.parquet\`."
      echo
      echo "Paths in these files are relative to the repository root."
    } > "$dest/README.md"
    ;;
  converge_R06)
    cmd="siloflow converge scenes/reduced_R06.toml --out $runs --threads 2"
    $cmd
    rm -f "$dest"/*
    for f in verdict.txt verdict.json convergence.parquet work_precision.png contact.parquet contact_order.png; do
      cp "$runs/$f" "$dest/"
    done
    # Each variant's run.json (its results and steadiness flags), for the README's table.
    rm -rf "$dest/runs"
    for d in "$runs"/runs/*/; do
      mkdir -p "$dest/runs/$(basename "$d")"
      cp "$d/run.json" "$dest/runs/$(basename "$d")/"
    done
    {
      header "The convergence study on the reduced silo" "$cmd"
      echo "* \`verdict.txt\` / \`verdict.json\`: the study's table, the cheapest acceptable level of"
      echo "  each knob for a 2 % tolerance on W, the combined setting and the predicted cost of the"
      echo "  paper scene;"
      echo "* \`convergence.parquet\`: one row per variant (wall time, particle-steps/s, W ± SE, v(0),"
      echo "  φ(0), their errors split into statistical and systematic parts);"
      echo "* \`work_precision.png\`: error of W against wall time, one curve per knob;"
      echo "* \`contact.parquet\`, \`contact_order.png\`: the single head-on contact against Δt and the"
      echo "  fitted orders."
      echo
      echo "The study runs every variant with fixed windows (the scene's transient bound, 1.5 s, and"
      echo "its 2 s of sampling), so that all variants sample the same stretch of the discharge; its"
      echo "reference W therefore differs from the main job's, whose transient is ended by the"
      echo "steadiness test. Of the per-variant run directories only each \`run.json\` is kept"
      echo "(\`runs/<variant>/\`: its results and steadiness flags); the window variants are the"
      echo "reference's tables cut short, with no run of their own."
    } > "$dest/README.md"
    ;;
  *)
    echo "error: unknown NAME = $name: allowed tiny_R04, main_R06, reduced_sweep_seeds, converge_R06" >&2
    exit 2
    ;;
esac
echo "results/$name remade at $commit in $(( $(date +%s) - start )) s"
