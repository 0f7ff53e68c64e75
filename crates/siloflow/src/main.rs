//! The `siloflow` binary: the command line of [`siloflow::cli`].
//!
//! Ctrl-C during `run` or `fill` stops the run at its next step with a checkpoint of that moment
//! (exit code 130; continue with `--resume`). A second Ctrl-C, or one during any other command,
//! ends the process at once. A closed output pipe (`siloflow check scene.toml | head -3`) ends
//! it quietly, as it does any Unix tool.

use std::ffi::OsString;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Restores the default action of SIGPIPE. The Rust runtime ignores it, so that a write to a
/// pipe whose reader has gone is an error, which `println!` turns into a panic; with the default
/// the process ends at that write, silently.
#[cfg(unix)]
fn default_sigpipe() {
    // SAFETY: signal(2) with a valid signal number and SIG_DFL, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(unix))]
fn default_sigpipe() {}

fn main() -> std::process::ExitCode {
    default_sigpipe();
    let args: Vec<OsString> = std::env::args_os().collect();
    let checkpoints = matches!(args.get(1).and_then(|a| a.to_str()), Some("run" | "fill"));
    let interrupt = if checkpoints {
        let flag = Arc::new(AtomicBool::new(false));
        let raised = flag.clone();
        let installed = ctrlc::set_handler(move || {
            if raised.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
            eprintln!("interrupted: stopping at the next step with a checkpoint (Ctrl-C again to quit at once)");
        });
        match installed {
            Ok(()) => Some(flag),
            Err(e) => {
                eprintln!("warning: no Ctrl-C handler ({e}); an interrupted run keeps only its last periodic checkpoint");
                None
            }
        }
    } else {
        None
    };
    let code = siloflow::cli::main_from(args, interrupt);
    std::process::ExitCode::from(code.clamp(0, 255) as u8)
}
