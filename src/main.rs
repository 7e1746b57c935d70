//! `tactile-grasp`: the command line. `main` only parses, dispatches and turns the outcome into
//! an exit code (0 success, 1 error, 2 bad arguments); the work is in `cli/` and the library.
#![warn(unreachable_pub)]

mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    // A bug must not print a raw panic trace at a user: one line, and the exit code of an error.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("tactile-grasp: internal error: {info}");
        eprintln!("please report this with the command you ran");
    }));
    // Ctrl-C ends the running episode at its next control period, so the recording is finished
    // (summary and index written) and the partial results are reported; a second Ctrl-C kills.
    let cancel = tg_app::Cancel::new();
    let handler = cancel.clone();
    let _ = ctrlc::set_handler(move || {
        if handler.is_cancelled() {
            std::process::exit(130);
        }
        eprintln!("tactile-grasp: interrupted, finishing what was written (Ctrl-C again to kill)");
        handler.cancel();
    });
    let args = cli::Args::parse();
    match cli::run(args, &cancel) {
        // The files were finished, but the run did not complete.
        Ok(()) if cancel.is_cancelled() => ExitCode::from(130),
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            let mut source = e.source();
            while let Some(s) = source {
                eprintln!("  caused by: {s}");
                source = s.source();
            }
            // A run that Ctrl-C stopped before it had anything to finish (a collection) ends
            // with the interrupt's code, like one that finished its files.
            if cancel.is_cancelled() {
                ExitCode::from(130)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
