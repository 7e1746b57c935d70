//! Writes a synthetic recording with every topic (the test fixture's smooth signals), to try
//! Foxglove, Python or `tactile-grasp inspect` without running the simulation. With
//! `--abort-at S` the process aborts after S seconds of simulated time, without finishing the
//! file, as a crash would.
//!
//! ```text
//! cargo run -p tg-recorder --example diag_synthetic_run -- out.mcap [seconds=5] [--abort-at S]
//! ```

#[path = "../tests/common/mod.rs"]
mod common;

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        eprintln!("usage: synthetic_run OUT.mcap [SECONDS] [--abort-at SECONDS]");
        return ExitCode::from(2);
    };
    let parse = |s: &str| s.parse::<f64>().ok().filter(|v| v.is_finite() && *v >= 0.0);
    let seconds = match args.get(1).filter(|a| !a.starts_with("--")) {
        Some(s) => match parse(s) {
            Some(v) => v,
            None => {
                eprintln!("SECONDS must be a non-negative number, got '{s}'");
                return ExitCode::from(2);
            }
        },
        None => 5.0,
    };
    let abort_at = match args.iter().position(|a| a == "--abort-at") {
        Some(i) => match args.get(i + 1).and_then(|s| parse(s)) {
            Some(v) => Some(v),
            None => {
                eprintln!("--abort-at needs a number of seconds");
                return ExitCode::from(2);
            }
        },
        None => None,
    };
    let mut rec = match common::builder().create(path) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let ticks = (seconds * 1000.0).round() as u64;
    for k in 0..ticks {
        if abort_at.is_some_and(|a| k as f64 * 1e-3 >= a) {
            // Give the logger time to write what it has, as a real run would have had.
            while rec.queued() > 0 {
                std::thread::yield_now();
            }
            eprintln!(
                "aborting at {:.3} s without finishing {path}",
                k as f64 * 1e-3
            );
            std::process::abort();
        }
        if let Err(e) = common::record(&mut rec, k) {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    }
    match rec.finish() {
        Ok(s) => {
            println!(
                "wrote {path}: {} messages, {} chunks, {:.2} MB",
                s.messages,
                s.chunks,
                s.bytes as f64 / 1e6
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
