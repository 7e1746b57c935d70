//! `tactile-grasp inspect`: what a recording holds.

use std::path::PathBuf;

use clap::Args;

#[derive(Debug, Args)]
pub struct InspectArgs {
    /// The MCAP file (also one cut short by a crash).
    pub file: PathBuf,
}

pub fn run(args: InspectArgs) -> anyhow::Result<()> {
    let recording = tg_recorder::read_recording(&args.file)?;
    print!("{}", recording.describe());
    Ok(())
}
