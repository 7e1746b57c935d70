//! Prints what a recording holds (topics, schemas, counts, rates, metadata, truncation).
//!
//! ```text
//! cargo run -p tg-recorder --example diag_inspect -- run.mcap
//! ```

use std::process::ExitCode;

fn main() -> ExitCode {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: inspect FILE.mcap");
        return ExitCode::from(2);
    };
    let options = tg_recorder::ReadOptions {
        decode: false,
        topics: None,
    };
    match tg_recorder::read_recording_with(&path, &options) {
        Ok(run) => {
            print!("{}", run.describe());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
