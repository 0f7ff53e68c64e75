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

#[test]
fn invalid_scene_exits_2_with_a_one_line_reason() {
    let dir = std::env::temp_dir().join(format!("siloflow-cli-{}", std::process::id()));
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
