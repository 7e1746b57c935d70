//! Reads a recording with every topic decoded (as `tactile-grasp train` and the Python
//! bindings do) and prints the messages and decoded values per topic. Meant for measuring the
//! reader's time and memory:
//!
//! ```text
//! cargo run -p tg-recorder --example diag_synthetic_run -- long.mcap 300
//! cargo build -p tg-recorder --example diag_read_all
//! /usr/bin/time -v target/debug/examples/diag_read_all long.mcap [--no-decode | --free-motion]
//! ```
//!
//! `--free-motion` reads what `tactile-grasp train` needs, with `FreeMotionColumns::read`.

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        eprintln!("usage: read_all FILE.mcap [--no-decode | --free-motion]");
        return ExitCode::from(2);
    };
    if args.iter().any(|a| a == "--free-motion") {
        return match tg_recorder::FreeMotionColumns::read(path) {
            Ok(c) => {
                println!(
                    "{} samples of {} joints, {} skipped",
                    c.len(),
                    c.dof(),
                    c.skipped
                );
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let options = tg_recorder::ReadOptions {
        decode: !args.iter().any(|a| a == "--no-decode"),
        topics: None,
    };
    match tg_recorder::read_recording_with(path, &options) {
        Ok(run) => {
            for (topic, d) in &run.topics {
                let c = &d.columns;
                let width = c.numeric_names().len() + c.text_names().len();
                println!(
                    "{topic}: {} messages, {} rows x {width} columns",
                    d.info.count,
                    c.len()
                );
            }
            if let Some(t) = &run.truncated {
                println!("truncated: {}", t.reason);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
