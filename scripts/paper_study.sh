#!/usr/bin/env bash
# The paper's study at its own scale (131 072 spheres, k_n = 1e8; docs/physics.md §11), run from
# one pinned build, in the background, resumable at every step.
#
#   bash scripts/paper_study.sh pin COMMIT     build COMMIT's binary and wheel into runs/pinned-<short>/
#                                              (a git worktree, a venv of its own; the work tree's
#                                              own build is not touched)
#   bash scripts/paper_study.sh fill           the paper sweep's fill (one thread), as the sweep's
#                                              own fill task: runs/paper/fills/<key>/
#   bash scripts/paper_study.sh dt SEED...     the time-step measurement: stiff_R06_tc20 and
#                                              stiff_R06_dt1e-6, one fill per seed, into runs/dt_kn1e8/
#   bash scripts/paper_study.sh dt40 SEED...   the next finer step: stiff_R06_tc40 and
#                                              stiff_R06_dt1e-6 (done already by `dt` for a seed:
#                                              skipped), on the same fills
#   bash scripts/paper_study.sh dt-step STEP SEED...
#                                              one time step's scene alone (STEP = tc20, tc40 or
#                                              1e-6), on the same fills: for seeds whose other
#                                              runs are known only from an earlier pairs table
#   bash scripts/paper_study.sh dt-report DIR [TEST]
#                                              publishes the finished time-step runs into DIR/runs/
#                                              and writes their paired differences, TEST
#                                              (stiff_R06_tc20, the default, or stiff_R06_tc40)
#                                              against stiff_R06_dt1e-6, into DIR (tc20) or
#                                              DIR/tc40 (with the work tree's installed package;
#                                              for tc40, seeds without a reference run take its
#                                              values from DIR/pairs.parquet)
#   bash scripts/paper_study.sh paper STEP [WORKERS [THREADS]]
#                                              the paper's radii, R = 7, 9, 11, 13 r_p, at the
#                                              time step the measurement accepted: STEP = tc20,
#                                              tc40 or 1e-6 (scenes/paper_R*_tc20.toml,
#                                              paper_R*_tc40.toml or paper_R*.toml, frozen on the
#                                              first call into runs/paper/scenes/ with the commit
#                                              they came from), seed 1, each opened on the fill
#                                              above: runs/paper/runs/scene=*/seed=1/. WORKERS
#                                              runs side by side of THREADS threads each (default
#                                              2 and 1, the faster on two cores:
#                                              benches/workers_vs_threads.sh)
#   bash scripts/paper_study.sh paper-seed SEED R...
#                                              item 4's stages: seed SEED at radii R (05 07 09 11
#                                              13 15; 05 and 15 frozen from the work tree on first
#                                              use), one sweep into runs/paper with its own fill
#   bash scripts/paper_study.sh paper-report DIR
#                                              publishes the finished paper runs into DIR/runs/,
#                                              with DIR/runs.parquet, the report (DIR/report/) and
#                                              the README's tables (DIR/tables.md), from the work
#                                              tree's installed package
#   bash scripts/paper_study.sh backup         mirrors runs/ outside the work tree (paper and
#                                              paper-seed do it every 10 min while they run)
#   bash scripts/paper_study.sh restore        brings runs/ back from that mirror
#   bash scripts/paper_study.sh status [ROOT...]
#                                              where each run and fill of the sweep roots stands
#                                              (default: every runs/*/ holding runs)
#
# Every command but pin, dt-report, paper-report, backup, restore and status runs the newest runs/pinned-* build (or
# PINNED=runs/pinned-<short>). fill, dt, dt40 and dt-step take their scenes from that commit
# where it has them; a scene that came after it (the t_c/40 one), and paper's scenes, are frozen
# from the work tree on the first call (with the commit they came from). Rerun a command to
# continue it: fills and runs resume from their checkpoints (written every 0.5 s of simulated
# time and every 10 min of wall time). Run a command in the background with nohup; its console
# goes to runs/logs/.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)

pinned() {
    local p=${PINNED:-$(ls -d runs/pinned-* 2>/dev/null | sort | tail -1)}
    [ -n "$p" ] && [ -x "$p/bin/siloflow" ] || { echo "no pinned build: run 'bash scripts/paper_study.sh pin COMMIT' first" >&2; exit 2; }
    echo "$ROOT/$p"
}

activate() {
    local p; p=$(pinned)
    export PATH="$p/venv/bin:$p/bin:$PATH" VIRTUAL_ENV="$p/venv"
    SCENES="$p/src/scenes"
}

# One line per command that simulates, appended to DIR/machines.log: when, the command, and the
# CPU it ran on (/proc/cpuinfo), so that every wall time in DIR can be put beside its machine
# (a run resumed in another session may have run on several).
log_machine() {
    mkdir -p "$1"
    local model family cpu_model mhz
    model=$(grep -m1 '^model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//')
    family=$(grep -m1 '^cpu family' /proc/cpuinfo | cut -d: -f2 | tr -d ' ')
    cpu_model=$(grep -m1 '^model[[:space:]]*:' /proc/cpuinfo | cut -d: -f2 | tr -d ' ')
    mhz=$(grep -m1 '^cpu MHz' /proc/cpuinfo | cut -d: -f2 | tr -d ' ')
    printf '%s\t%s\tcpu="%s" family %s model %s, %s MHz, %s logical CPUs\n' \
        "$(date -u +%Y-%m-%dT%H:%M:%SZ)" "$CMDLINE" "$model" "$family" "$cpu_model" "$mhz" "$(nproc)" >> "$1/machines.log"
}
CMDLINE="$*"

# The reduced silo at the paper's stiffness for one time step (tc20, tc40 or 1e-6): the pinned
# commit's scene, or for a scene that came after it the work tree's copy, frozen into
# runs/dt_kn1e8/scenes/ on the first call with the commit it came from (<name>.commit; the
# pinned binary runs it, and each run's scene.toml keeps its copy).
dt_scene() {
    local name
    case "$1" in
    tc20 | tc40) name="stiff_R06_$1" ;;
    1e-6) name=stiff_R06_dt1e-6 ;;
    *) echo "unknown time step '$1': tc20, tc40 or 1e-6" >&2; exit 2 ;;
    esac
    if [ -f "$SCENES/$name.toml" ]; then echo "$SCENES/$name.toml"; return; fi
    local f="runs/dt_kn1e8/scenes/$name.toml"
    if [ ! -f "$f" ]; then
        mkdir -p runs/dt_kn1e8/scenes
        cp "scenes/$name.toml" "$f"
        git log -1 --format=%H -- "scenes/$name.toml" > "runs/dt_kn1e8/scenes/$name.commit"
    fi
    echo "$f"
}

# A mirror of runs/ outside the work tree (SILOFLOW_RUNS_BACKUP, default ~/.cache/siloflow/runs),
# for a work tree laid anew on the same machine: `restore` brings back what it holds. Files are
# copied when newer than the mirror's (cp -u); checkpoints are written to a temporary name and
# renamed, so a copy made while a run writes one is the old checkpoint or the new one, whole.
BACKUP=${SILOFLOW_RUNS_BACKUP:-$HOME/.cache/siloflow/runs}
backup() {
    mkdir -p "$BACKUP"
    cp -a -u runs/. "$BACKUP/"
}
# Mirrors runs/ every 10 minutes while the calling command runs (a background loop that ends
# with it).
backup_while_running() {
    local parent=$$
    ( while kill -0 "$parent" 2>/dev/null; do sleep 600; kill -0 "$parent" 2>/dev/null && backup; done ) &
}

# Copies every complete run's small outputs from the sweep root $1 into $2/runs/ (run.json,
# scene.toml, task.json, the profiles, flow, packing and crossings tables; paths made relative
# to the repository), and $1's machines.log. Runs not yet complete are left out.
publish_runs() {
    local d dst f
    for d in "$1"/runs/scene=*/seed=*; do
        [ -f "$d/run.json" ] || continue
        python3 -c "import json, sys; sys.exit(0 if json.load(open(sys.argv[1])).get('complete') else 1)" "$d/run.json" || continue
        dst="$2/${d#"$1"/}"
        mkdir -p "$dst"
        for f in run.json scene.toml task.json profiles.parquet flow.parquet packing.parquet crossings.parquet; do
            [ -f "$d/$f" ] && cp "$d/$f" "$dst/$f"
        done
        sed -i "s#$ROOT/##g" "$dst/run.json" "$dst/task.json"
    done
    if [ -f "$1/machines.log" ]; then cp "$1/machines.log" "$2/machines.log"; fi
}

case "${1:-}" in
pin)
    commit=$(git rev-parse --verify "${2:?pin needs a commit}^{commit}")
    p="runs/pinned-${commit:0:7}"
    [ -e "$p/src" ] || git worktree add -q "$p/src" "$commit"
    (cd "$p/src" && cargo build --release -p siloflow)
    mkdir -p "$p/bin"
    cp "$p/src/target/release/siloflow" "$p/bin/siloflow" 2>/dev/null || cp "${CARGO_TARGET_DIR:-$p/src/target}/release/siloflow" "$p/bin/siloflow"
    [ -d "$p/venv" ] || python3 -m venv --system-site-packages "$p/venv"
    (cd "$p/src" && "$ROOT/$p/venv/bin/pip" install --quiet --no-deps --no-build-isolation .)
    "$p/venv/bin/python" -m pip freeze > "$p/pip-freeze.txt"
    echo "pinned $commit in $p"
    ;;
fill)
    activate
    mkdir -p runs/logs
    log_machine runs/paper
    python - "$SCENES/paper_R09.toml" <<'PY'
import json, sys, time
from siloflow.sweep import make_tasks, fill_task
t = make_tasks([sys.argv[1]], None)[0]
print("fill key", t.fill_key, flush=True)
t0 = time.time()
print(json.dumps(fill_task("runs/paper", t, 1)), "wall", time.time() - t0, flush=True)
PY
    ;;
dt | dt40 | dt-step)
    cmd=$1
    shift
    case "$cmd" in
    dt) steps=(tc20 1e-6) ;;
    dt40) steps=(tc40 1e-6) ;;
    dt-step)
        [ $# -gt 0 ] || { echo "dt-step needs a time step (tc20, tc40 or 1e-6) and seeds" >&2; exit 2; }
        steps=("$1")
        shift
        ;;
    esac
    [ $# -gt 0 ] || { echo "$cmd needs seeds" >&2; exit 2; }
    activate
    scenes=()
    for s in "${steps[@]}"; do scenes+=("$(dt_scene "$s")"); done
    log_machine runs/dt_kn1e8
    siloflow sweep "${scenes[@]}" --out runs/dt_kn1e8 --seed-list "$@" --workers 1 --threads-per-worker 1
    ;;
paper)
    case "${2:-}" in
    tc20 | tc40) suffix="_$2" ;;
    1e-6) suffix="" ;;
    *) echo "paper needs the time step: tc20, tc40 or 1e-6" >&2; exit 2 ;;
    esac
    workers=${3:-2}
    threads=${4:-1}
    activate
    mkdir -p runs/paper/scenes
    if [ ! -e runs/paper/scenes/COMMIT ]; then
        if [ -f "$SCENES/paper_R09$suffix.toml" ]; then
            # The pinned commit has these scenes: run its own copies.
            for r in 07 09 11 13; do cp "$SCENES/paper_R$r$suffix.toml" runs/paper/scenes/; done
            git -C "$SCENES/.." rev-parse HEAD > runs/paper/scenes/COMMIT
        else
            for r in 07 09 11 13; do cp "scenes/paper_R$r$suffix.toml" runs/paper/scenes/; done
            git log -1 --format=%H -- "scenes/paper_R09$suffix.toml" > runs/paper/scenes/COMMIT
        fi
    fi
    log_machine runs/paper
    backup_while_running
    paper_scenes=()
    for r in 07 09 11 13; do paper_scenes+=("runs/paper/scenes/paper_R$r$suffix.toml"); done
    siloflow sweep "${paper_scenes[@]}" --out runs/paper --seed-list 1 \
        --workers "$workers" --threads-per-worker "$threads"
    ;;
paper-seed)
    # Item 4's stages: seed SEED at the radii given (05 07 09 11 13 15), as one sweep into
    # runs/paper (its own fill for a new seed, shared by its radii; a finished run is skipped). A
    # radius whose scene is not frozen yet (05 and 15) is frozen from the work tree, with the
    # commit it came from (runs/paper/scenes/paper_R<r>.commit). At the time step `paper` chose.
    seed=${2:?paper-seed needs a seed and radii, e.g. paper-seed 2 13}
    shift 2
    [ $# -gt 0 ] || { echo "paper-seed needs radii (05 07 09 11 13 15)" >&2; exit 2; }
    [ -e runs/paper/scenes/COMMIT ] || { echo "run 'paper STEP' first: it freezes the time step's scenes" >&2; exit 2; }
    activate
    suffix=$(ls runs/paper/scenes/paper_R09*.toml | sed 's#.*/paper_R09##; s#\.toml$##')
    scenes=()
    for r in "$@"; do
        f="runs/paper/scenes/paper_R$r$suffix.toml"
        if [ ! -f "$f" ]; then
            [ -f "scenes/paper_R$r$suffix.toml" ] || { echo "no scene scenes/paper_R$r$suffix.toml" >&2; exit 2; }
            cp "scenes/paper_R$r$suffix.toml" "$f"
            git log -1 --format=%H -- "scenes/paper_R$r$suffix.toml" > "runs/paper/scenes/paper_R$r$suffix.commit"
        fi
        scenes+=("$f")
    done
    workers=$(( $# < 2 ? $# : 2 ))
    log_machine runs/paper
    backup_while_running
    siloflow sweep "${scenes[@]}" --out runs/paper --seed-list "$seed" --workers "$workers" --threads-per-worker 1
    ;;
dt-report)
    # Publishes every finished run's small outputs into DIR/runs/ (run.json, scene.toml, task.json,
    # the profiles, flow, packing and crossings tables; paths made relative to the repository),
    # then computes the paired differences from DIR itself, so that the published study does not
    # depend on runs/. Seeds of DIR's earlier pairs.parquet whose run folders are not in DIR
    # (seeds 1-4, whose folders were lost with an earlier runs/) are kept from that table.
    # The analysis runs from the work tree's installed package (pip install .), which may be newer
    # than the pinned build: the runs' own run.json name the commit that simulated them.
    out=${2:?dt-report needs an output directory}
    publish_runs runs/dt_kn1e8 "$out"
    test=${3:-stiff_R06_tc20}
    earlier=()
    res="$out"
    if [ "$test" = stiff_R06_tc20 ]; then
        [ -f "$out/pairs.parquet" ] && earlier=(--with-pairs "$out/pairs.parquet")
    else
        res="$out/${test#stiff_R06_}"
        mkdir -p "$res"
        # Seeds whose reference runs are gone (1-4) take their reference values from the t_c/20
        # study's table, which paired the same fills with the same reference runs (checked
        # against every reference run that is still there).
        [ -f "$out/pairs.parquet" ] && earlier=(--ref-from "$out/pairs.parquet")
    fi
    python3 -m siloflow.converge.paired "$out" --ref stiff_R06_dt1e-6 --test "$test" --out "$res" "${earlier[@]}"
    # Every published run as one sweep root, reported: its report's se_calibration tests each
    # quoted SE (W, v(0), phi(0), the profile bins) against the scatter across seeds.
    python3 -c "import sys; from siloflow.sweep import index_runs; index_runs(sys.argv[1])" "$out"
    mkdir -p "$out/report"
    python3 -m siloflow.report "$out" > "$out/report/summary.txt"
    ;;
paper-report)
    # Publishes the paper runs that are complete (all four radii, or a stage's part of them)
    # into DIR/runs/, indexes them as a sweep root (DIR/runs.parquet: siloflow.sweep.index_runs),
    # runs the report on DIR (DIR/report/: fits.json, sweep.parquet, verdicts.parquet, the
    # figures) and prints the README's tables (scripts/readme_tables.py DIR --paper) into
    # DIR/tables.md. Like dt-report, the analysis runs from the work tree's installed package.
    # PAPER_RUNS names another sweep root to publish from (the test suite's).
    out=${2:?paper-report needs an output directory}
    src=${PAPER_RUNS:-runs/paper}
    mkdir -p "$out"
    publish_runs "$src" "$out"
    if [ -f "$src/scenes/COMMIT" ]; then cp "$src/scenes/COMMIT" "$out/SCENES_COMMIT"; fi
    python3 -c "import sys; from siloflow.sweep import index_runs; print(index_runs(sys.argv[1]).select('scene', 'seed', 'status'))" "$out"
    python3 -m siloflow.report "$out" > "$out/report.log"
    python3 scripts/readme_tables.py "$out" --paper > "$out/tables.md"
    echo "published $(find "$out/runs" -name run.json | wc -l) run(s) into $out; tables in $out/tables.md"
    ;;
backup)
    backup
    echo "runs/ mirrored into $BACKUP ($(du -sh "$BACKUP" | cut -f1))"
    ;;
restore)
    [ -d "$BACKUP" ] || { echo "no mirror at $BACKUP" >&2; exit 2; }
    mkdir -p runs
    cp -a -u "$BACKUP/." runs/
    echo "restored runs/ from $BACKUP (files newer there than here, or missing here)"
    ;;
status)
    # Sweep roots to look into (default: every one under runs/); only the Python of the work tree
    # is needed (msgpack comes with dask's distributed).
    shift
    python3 - "$@" <<'PY'
import json, math, pathlib, sys, tomllib
roots = [pathlib.Path(a) for a in sys.argv[1:]] or sorted(p.parent for p in pathlib.Path("runs").glob("*/runs"))
for d in [d for r in roots for d in sorted(r.glob("runs/scene=*/seed=*")) + sorted(r.glob("fills/*"))]:
    j = d / ("run.json" if (d / "run.json").is_file() else "fill.json")
    # A run stopped early (run --until) has a run.json that is not complete beside its checkpoint.
    s = json.loads(j.read_text()) if j.is_file() else None
    if s is not None and (s.get("complete", True) or not (d / "checkpoint.bin").is_file()):
        print(f"{d}: {s.get('status')}, t = {s.get('simulated_time_s'):.3f} s simulated, {s.get('wall_time_s'):.0f} s wall")
    elif (d / "checkpoint.bin").is_file():
        # The checkpoint: the magic, the format (u32), one MessagePack document {driver, engine}.
        import msgpack
        doc = msgpack.unpackb((d / "checkpoint.bin").read_bytes()[23:], raw=False, strict_map_key=False)
        dr = doc["driver"]
        print(f"{d}: checkpoint at t = {dr['last_checkpoint']:.3f} s simulated ({dr['phase']}), "
              f"{dr['wall_time']:.0f} s wall, {dr['particle_steps']:.3e} particle-steps")
        # What is left, at the pace so far: the transient runs until the steadiness test passes
        # (at the earliest after its 10 flow intervals, docs/physics.md §9) or its bound; the
        # sampling at least sampling.min_configurations - 1 snapshot intervals, at most
        # discharge.duration.
        scene = tomllib.loads((d / "scene.toml").read_text()) if (d / "scene.toml").is_file() else None
        t, t0 = dr["last_checkpoint"], dr["t_open"]
        # The discharge's own wall time: a run that made its own fill counts it in wall_time.
        wall = dr["log"]["wall_transient_s"] + dr["log"]["wall_sampling_s"]
        if scene and t > t0 and wall > 0:
            dis, smp = scene["discharge"], scene["sampling"]
            pace = wall / (t - t0)  # wall seconds per simulated second of discharge
            t_sample = dr["t_sample"]
            earliest_sample = max(t, t0 + 10 * smp["flow_interval"])
            least = (t_sample if t_sample is not None else earliest_sample) + (smp["min_configurations"] - 1) * smp["snapshot_interval"]
            most = (t_sample if t_sample is not None else t0 + dis["transient"]) + dis["duration"]
            print(f"    {pace / 3600:.1f} h wall per simulated second; left: {max(least - t, 0):.2f} to {max(most - t, 0):.2f} s "
                  f"simulated ({max(least - t, 0) * pace / 3600:.0f} to {max(most - t, 0) * pace / 3600:.0f} h at this pace)")
            # The flow so far: the net mass through the outlet plane (downward crossings minus
            # upward ones, each a grain's mass) in every complete flow interval since the opening.
            dt_f = smp["flow_interval"]
            m = scene["material"]["density"] * 4.0 / 3.0 * math.pi * scene["particles"]["radius"] ** 3
            n = int((t - t0) / dt_f + 1e-9)
            w = [0.0] * n
            for c in dr["crossings"]:  # [time, id, x, y, r, vx, vy, vz, direction]
                k = int((c[0] - t0) / dt_f)
                if k < n:
                    w[k] += c[8] * m / dt_f
            if n:
                print(f"    flow so far, kg/s per {dt_f:g} s interval since the opening: " + " ".join(f"{x:.1f}" for x in w))
            # How the transient ended (the online steadiness test or its bound), and the packing
            # snapshots taken since, against the sampling's minimum.
            if dr["log"]["transient"] is not None:
                print(f"    transient: {dr['log']['transient']}; {len(dr['snapshots'])} packing snapshot(s) "
                      f"of at least {smp['min_configurations']}")
    else:
        print(f"{d}: started, no checkpoint yet")
PY
    ;;
*)
    sed -n '2,40p' "$0"
    exit 2
    ;;
esac
