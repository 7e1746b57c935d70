//! `tactile-grasp inspect`: what a recording or a ROS 2 bag holds.

use std::path::PathBuf;

use clap::Args;

#[derive(Debug, Args)]
pub(crate) struct InspectArgs {
    /// The MCAP file (also one cut short by a crash) or rosbag2 directory.
    pub(crate) file: PathBuf,
    /// Print the summary as JSON (for scripts) instead of text.
    #[arg(long)]
    pub(crate) json: bool,
}

pub(crate) fn run(args: InspectArgs, cancel: &tg_app::Cancel) -> anyhow::Result<()> {
    // Only counts, times and schemas: inspecting a long run decodes nothing.
    let options = tg_recorder::ReadOptions {
        decode: false,
        topics: None,
    };
    let (recording, warnings) =
        tg_ros::read_log_with_warnings(&args.file, &options, &|| cancel.is_cancelled())?;
    // The truncation is in the summary too; the split files not read are said only here.
    super::shared::print_log_warnings(&warnings);
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&recording.summary_json())?
        );
    } else {
        print!("{}", recording.describe());
    }
    Ok(())
}
