//! The `siloflow` binary: the command line of [`siloflow::cli`].
//!
//! Ctrl-C during `run` or `fill` stops the run at its next step with a checkpoint of that moment
//! (exit code 130; continue with `--resume`). A second Ctrl-C, or one during any other command,
//! ends the process at once.

use std::ffi::OsString;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

fn main() -> std::process::ExitCode {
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
