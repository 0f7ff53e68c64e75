//! The command line: exit codes and one-line reasons.

use std::process::Command;

fn siloflow(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_siloflow"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

fn scene(name: &str) -> String {
    format!("{}/../../scenes/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn check_prints_derived_quantities() {
    let (code, out, _) = siloflow(&["check", &scene("paper_R09.toml")]);
    assert_eq!(code, 0);
    assert!(
        out.contains("particle-particle 164.3") && out.contains("7.7048e-5 s"),
        "{out}"
    );
    assert!(out.contains("77.0 steps per contact"), "{out}");
}

/// Every scene the repository ships (and the LAMMPS bench's) is valid; the two scenes of the paper-stiffness time-step
/// measurement differ in `run.dt` alone (and in the description that says so), and so does each
/// paper scene from its twin at t_c/20, the setting the paper's study runs at.
#[test]
fn every_shipped_scene_checks() {
    let dir = format!("{}/../../scenes", env!("CARGO_MANIFEST_DIR"));
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let (code, out, err) = siloflow(&["check", p.to_str().unwrap()]);
            assert_eq!(code, 0, "{}: {out}{err}", p.display());
            n += 1;
        }
    }
    assert!(n >= 10, "{n} scenes in {dir}");
    // The benches' scenes too (the LAMMPS comparison fills its state from its own).
    let bench = format!(
        "{}/../../benches/lammps/scene.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let (code, out, err) = siloflow(&["check", &bench]);
    assert_eq!(code, 0, "{bench}: {out}{err}");
    let body = |name: &str| -> Vec<String> {
        let t = std::fs::read_to_string(scene(name)).unwrap();
        let rest = &t[t.find("\n\"\"\"\n").unwrap() + 5..];
        rest.lines().map(String::from).collect()
    };
    // Twins that differ in run.dt alone: t_c/20 = 3.85e-6 s and t_c/40 = 1.925e-6 s against the
    // paper's 1e-6 s.
    let pairs = [
        ("stiff_R06_dt1e-6", "stiff_R06_tc20", "3.85e-6"),
        ("stiff_R06_dt1e-6", "stiff_R06_tc40", "1.925e-6"),
        ("paper_R07", "paper_R07_tc20", "3.85e-6"),
        ("paper_R09", "paper_R09_tc20", "3.85e-6"),
        ("paper_R11", "paper_R11_tc20", "3.85e-6"),
        ("paper_R13", "paper_R13_tc20", "3.85e-6"),
        ("paper_R07", "paper_R07_tc40", "1.925e-6"),
        ("paper_R09", "paper_R09_tc40", "1.925e-6"),
        ("paper_R11", "paper_R11_tc40", "1.925e-6"),
        ("paper_R13", "paper_R13_tc40", "1.925e-6"),
    ];
    for (a, b, dt) in pairs {
        let (fine, coarse) = (body(&format!("{a}.toml")), body(&format!("{b}.toml")));
        assert_eq!(fine.len(), coarse.len(), "{a} / {b}");
        let differ: Vec<_> = fine.iter().zip(&coarse).filter(|(a, b)| a != b).collect();
        assert_eq!(
            differ,
            [(&"dt = 1e-6".to_string(), &format!("dt = {dt}"))],
            "{a} / {b}"
        );
    }
}

/// A reader that goes away (`siloflow check scene.toml | head -1`) ends the command quietly:
/// no panic on the closed pipe.
#[cfg(unix)]
#[test]
fn a_closed_output_pipe_is_not_a_panic() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_siloflow"))
        .args(["check", &scene("paper_R09.toml")])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn invalid_scene_exits_2_with_a_one_line_reason() {
    let tmp = tempfile::Builder::new()
        .prefix("siloflow-cli-")
        .tempdir()
        .unwrap();
    let dir = tmp.path().to_path_buf();
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(scene("tiny_R04.toml")).unwrap();
    for (bad, expect) in [
        (
            text.replace("friction = 0.5", "friction = -1.0"),
            "invalid material.friction = -1: allowed a finite number >= 0",
        ),
        (
            text.replace("dt = 1e-5", "dt = 5e-4"),
            "run.dt: time step dt = 5e-4 s is too large",
        ),
        (
            text.replace("count = 1500", "count = 0"),
            "invalid particles.count = 0",
        ),
        (
            text.replace("count = 1500", "count = 1000000000"),
            "invalid particles.count = 1000000000: allowed 1 <= count <= 224256855 (the engine indexes particles and neighbour-list slots with u32",
        ),
        (
            text.replace("[run]", "[run]\nspeed = 3"),
            "unknown field `speed`",
        ),
    ] {
        let path = dir.join("bad.toml");
        std::fs::write(&path, bad).unwrap();
        for cmd in ["check", "run"] {
            let mut args = vec![cmd, path.to_str().unwrap()];
            if cmd == "run" {
                args.extend(["--out", dir.to_str().unwrap()]);
            }
            let (code, _, err) = siloflow(&args);
            assert_eq!(code, 2, "{cmd}: {err}");
            assert_eq!(err.lines().count(), 1, "{err}");
            assert!(err.contains(expect), "{cmd}: {err}");
        }
    }
    let (code, _, err) = siloflow(&["run", "--resume", dir.join("nowhere").to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn report_points_to_the_python_package() {
    let (code, _, err) = siloflow(&["report", "out"]);
    assert_eq!(code, 2);
    assert!(err.contains("pip install ."), "{err}");
}

/// A scene that needs more memory than the machine has is refused by `check`, `run` and `fill`
/// with exit code 2 and a one-line reason naming both figures; `--memory` checks against another
/// machine's memory, so this test does not depend on the machine: 1 kB is less than any scene
/// needs (at least the 10 MB fixed part), 1 TB more than the tiny scene's estimate. The figure is
/// the estimate of `siloflow::memory` for the tiny scene on its 2 threads (`run.threads`; one
/// with `--threads 1`), three significant digits.
#[test]
fn a_scene_too_big_for_the_memory_exits_2() {
    use siloflow::memory::{format_bytes, Need};
    let path = scene("tiny_R04.toml");
    let s = siloflow::scene::Silo::from_file(std::path::Path::new(&path)).unwrap();
    assert_eq!(s.run.threads, 2);
    let need = format_bytes(Need::of(&s, false, 2).unwrap().bytes);
    let fill_need = format_bytes(Need::of(&s, true, 1).unwrap().bytes);
    let (code, out, err) = siloflow(&["check", &path, "--memory", "1kB"]);
    assert_eq!(code, 2, "{err}");
    assert!(out.contains("Beverloo estimate"), "{out}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains(&format!("the scene needs about {need} "))
            && err.contains("more than --memory = 1.00 kB"),
        "{err}"
    );
    let tmp = tempfile::Builder::new()
        .prefix("siloflow-cli-mem-")
        .tempdir()
        .unwrap();
    let dir = tmp.path().join("out");
    for (cmd, need, threads) in [("run", &need, "2"), ("fill", &fill_need, "1")] {
        let (code, _, err) = siloflow(&[
            cmd,
            &path,
            "--out",
            dir.to_str().unwrap(),
            "--memory",
            "1kB",
            "--threads",
            threads,
        ]);
        assert_eq!(code, 2, "{cmd}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.contains(&format!("the scene needs about {need} "))
                && err.contains(&format!("on {threads} thread(s)")),
            "{cmd}: {err}"
        );
        assert!(
            !dir.exists(),
            "{cmd} started although the scene does not fit"
        );
    }
    let (code, out, err) = siloflow(&["check", &path, "--memory", "1TB"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains(&format!("memory: about {need} ")) && out.contains("--memory = 1.00 TB: fits"),
        "{out}"
    );
    let (code, _, err) = siloflow(&["check", &path, "--memory", "lots"]);
    assert_eq!(code, 2);
    assert!(err.contains("invalid --memory = \"lots\""), "{err}");
    // Without --memory the machine's own memory is used where it can be read.
    let (code, out, _) = siloflow(&["check", &path]);
    assert_eq!(code, 0);
    assert!(
        out.contains("(MemTotal in /proc/meminfo): fits") || out.contains("not checked"),
        "{out}"
    );
}

/// A scene without an outlet (outlet.radius = 0) is a fill only: `check` says so, gives no
/// Beverloo estimate and prices no discharge (the cost is the fill's), and its memory estimate
/// counts no crossings.
#[test]
fn a_scene_without_an_outlet_is_reported_as_a_fill() {
    let tmp = tempfile::Builder::new()
        .prefix("siloflow-cli-noout-")
        .tempdir()
        .unwrap();
    let dir = tmp.path().to_path_buf();
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(scene("tiny_R04.toml")).unwrap();
    let no_outlet = text.replace("[outlet]\nradius = 0.0625", "[outlet]\nradius = 0.0");
    assert_ne!(no_outlet, text);
    let path = dir.join("no_outlet.toml");
    std::fs::write(&path, no_outlet).unwrap();
    let (code, out, err) = siloflow(&["check", path.to_str().unwrap(), "--memory", "1TB"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("no outlet: the scene is a fill only"), "{out}");
    for absent in ["Beverloo", "discharge:", "expected crossings"] {
        assert!(!out.contains(absent), "{absent}: {out}");
    }
    // The cost is the fill's alone: expected = fill's, upper bound = fill.max_time.
    let fill = out
        .lines()
        .find(|l| l.trim_start().starts_with("fill:"))
        .unwrap();
    let cost = out
        .lines()
        .find(|l| l.trim_start().starts_with("cost:"))
        .unwrap();
    let steps = |l: &str, after: &str| {
        l.split(after)
            .nth(1)
            .unwrap()
            .split_whitespace()
            .next()
            .unwrap()
            .to_string()
    };
    assert_eq!(
        steps(fill, "simulated (at most fill.max_time = 3 s), "),
        steps(cost, "expected ")
    );
    assert!(cost.contains("upper bound: 3.00 s simulated"), "{cost}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Ctrl-C (SIGINT) during a run stops it with a checkpoint of that moment and exit code 130, and
/// `--resume` continues from there.
#[cfg(unix)]
#[test]
fn ctrl_c_checkpoints_a_run_that_resumes() {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let tmp = tempfile::Builder::new()
        .prefix("siloflow-cli-sigint-")
        .tempdir()
        .unwrap();
    let dir = tmp.path().to_path_buf();
    let out = dir.to_str().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_siloflow"))
        .args(["run", &scene("tiny_R04.toml"), "--out", out, "--quiet"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    // Interrupt during the discharge, once the outlet has opened.
    for line in lines.by_ref() {
        if line.unwrap().starts_with("outlet open") {
            break;
        }
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let rest: Vec<String> = lines.map(|l| l.unwrap()).collect();
    let code = child.wait().unwrap().code();
    assert_eq!(code, Some(130), "{rest:?}");
    assert!(
        rest.iter()
            .any(|l| l.contains("continue with: siloflow run --resume")),
        "{rest:?}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "interrupted");
    let t_stop = summary["simulated_time_s"].as_f64().unwrap();
    assert!(dir.join("checkpoint.bin").exists());
    let until = format!("{}", t_stop + 0.01);
    let (code, _, err) = siloflow(&["run", "--resume", out, "--until", &until, "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
    let t_resumed = summary["simulated_time_s"].as_f64().unwrap();
    assert!(t_resumed > t_stop + 0.009, "{t_stop} -> {t_resumed}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A fill's state goes out as a LAMMPS data file and comes back in as the start of another fill;
/// a data file that is not the scene's is refused with a one-line reason.
#[test]
fn lammps_data_out_and_back_in() {
    let tmp = tempfile::Builder::new()
        .prefix("siloflow-cli-lammps-")
        .tempdir()
        .unwrap();
    let dir = tmp.path().to_path_buf();
    let (a, b) = (dir.join("a"), dir.join("b"));
    let (a_s, b_s) = (a.to_str().unwrap(), b.to_str().unwrap());
    let tiny = scene("tiny_R04.toml");
    let (code, _, err) = siloflow(&["fill", &tiny, "--out", a_s, "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let (code, out, err) = siloflow(&["write-data", a_s]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("1500 spheres written to"), "{out}");
    let data = a.join("state.data");
    let spheres = siloflow::lammps::read_data(&data).unwrap();
    // The settled positions, bit for bit (17 significant digits in the file).
    let settled = siloflow::files::read_parquet(&a.join("settled.parquet")).unwrap();
    let col = |name: &str| -> Vec<f64> {
        settled
            .iter()
            .flat_map(|b| {
                let c = b.column_by_name(name).unwrap();
                let c = c
                    .as_any()
                    .downcast_ref::<arrow::array::Float64Array>()
                    .unwrap();
                c.values().to_vec()
            })
            .collect()
    };
    let (z, vz) = (col("z"), col("vz"));
    let mut zs: Vec<u64> = z.iter().map(|v| v.to_bits()).collect();
    let mut zd: Vec<u64> = spheres.iter().map(|s| s.position.z.to_bits()).collect();
    zs.sort_unstable();
    zd.sort_unstable();
    assert_eq!(zs, zd);
    assert_eq!(vz.len(), spheres.len());
    let (code, out, err) = siloflow(&[
        "fill",
        &tiny,
        "--out",
        b_s,
        "--initial-data",
        data.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("settled:"), "{out}");
    // The wrong number of spheres: exit 2, one line naming the field.
    // (The last atom and the Velocities section dropped: the spheres then start at rest.)
    let text = std::fs::read_to_string(&data).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines.truncate(
        lines
            .iter()
            .position(|l| l.starts_with("Velocities"))
            .unwrap()
            - 2,
    );
    let short = lines.join("\n").replace("1500 atoms", "1499 atoms");
    let bad = dir.join("short.data");
    std::fs::write(&bad, short).unwrap();
    let c = dir.join("c");
    let (code, _, err) = siloflow(&[
        "fill",
        &tiny,
        "--out",
        c.to_str().unwrap(),
        "--initial-data",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("invalid initial state: 1499 spheres, allowed exactly particles.count = 1500"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
