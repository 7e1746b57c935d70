//! `tactile-grasp bench`: randomised grasp trials for every calibration mode, closing rule, start
//! condition, z-rotation law and control rate, over an object set, graded against the
//! simulation's truth ([`tg_app::bench::run_bench`]); this module parses its arguments, shows
//! its progress and prints its tables.

use std::path::PathBuf;
use std::sync::OnceLock;

use super::progress;
use clap::Args;
use tg_app::bench::{run_bench, BenchConfig, BenchProgress};
use tg_controller::{ClosingRule, ZRotationLaw};

use super::shared::{self, Kind, Rate};

#[derive(Debug, Args)]
pub(crate) struct BenchArgs {
    /// Object set: a bundled set's name (`bench`, the default, or `bench_small`) or a set file
    /// (TOML listing object files and trial counts).
    #[arg(long)]
    pub(crate) objects: Option<PathBuf>,
    /// Trials per object (overrides the counts in the set file).
    #[arg(long)]
    pub(crate) trials: Option<usize>,
    /// Directory holding `model_<kind>.safetensors` (e.g. a demo's output); without it, the
    /// bench collects data and trains every kind first.
    #[arg(long)]
    pub(crate) models: Option<PathBuf>,
    /// Calibration modes to compare (`oracle`: the simulated sensor's exact deterministic bias,
    /// the physical floor).
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "none,model-based,paper-mlp,full-state-mlp,residual-mlp,oracle"
    )]
    pub(crate) calibration: Vec<Kind>,
    /// Start conditions: `near` (the scene's start, tared), `no-tare` (the paper's setup: no
    /// tare, no zero tracking), `far` (9 cm farther out, tared before the arm moves).
    #[arg(long, value_delimiter = ',', default_value = "near,no-tare,far", value_parser = ["near", "no-tare", "far"])]
    pub(crate) condition: Vec<String>,
    /// Closing rules to compare: `regulated` (the paper's: close once the force regulation
    /// has settled) and `latched` (close on the first contact).
    #[arg(long, value_delimiter = ',', default_value = "regulated,latched", value_parser = ["regulated", "latched"])]
    pub(crate) rule: Vec<String>,
    /// z-rotation laws to compare.
    #[arg(long, value_delimiter = ',', default_value = "corrected", value_parser = ["corrected", "published"])]
    pub(crate) z_law: Vec<String>,
    /// Control rates to compare.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "1000,100")]
    pub(crate) rate: Vec<Rate>,
    /// Controller parameter set name or TOML file.
    #[arg(long, default_value = "default")]
    pub(crate) params: String,
    /// Longest episode, s.
    #[arg(long, default_value_t = 70.0)]
    pub(crate) max_time: f64,
    /// Simulated seconds of free-motion data per session when training here (as the demo).
    #[arg(long, default_value_t = tg_app::collect::CALIBRATION_SESSION_SECONDS)]
    pub(crate) collect_seconds: f64,
    /// Training epochs when training here.
    #[arg(long, default_value_t = 50)]
    pub(crate) epochs: usize,
    /// Output directory (bench.md, bench.json, tactile_success.svg, success_rates.svg); git
    /// ignores the default.
    #[arg(long, default_value = "tactile-grasp-bench")]
    pub(crate) out: PathBuf,
}

pub(crate) fn run(args: BenchArgs, quiet: bool, cancel: &tg_app::Cancel) -> anyhow::Result<()> {
    let config = BenchConfig {
        out: Some(args.out.clone()),
        set: shared::object_set(args.objects.as_deref())?,
        trials: args.trials,
        calibrations: args.calibration.iter().map(|k| k.choice()).collect(),
        models: args.models.clone(),
        rules: args
            .rule
            .iter()
            .map(|r| match r.as_str() {
                "latched" => ClosingRule::Latched,
                _ => ClosingRule::Regulated,
            })
            .collect(),
        conditions: args
            .condition
            .iter()
            .map(|c| c.parse())
            .collect::<Result<_, _>>()?,
        z_laws: args
            .z_law
            .iter()
            .map(|l| match l.as_str() {
                "published" => ZRotationLaw::Published,
                _ => ZRotationLaw::Corrected,
            })
            .collect(),
        rates_hz: args.rate.iter().map(|r| r.hz()).collect(),
        params: shared::load_params(&args.params)?,
        max_time: args.max_time,
        collect_seconds: args.collect_seconds,
        epochs: args.epochs,
    };
    let train_bars = shared::TrainBars::new(quiet);
    let bar: OnceLock<indicatif::ProgressBar> = OnceLock::new();
    let results = run_bench(
        &config,
        &|event| match event {
            BenchProgress::Note(line) if !quiet => eprintln!("{line}"),
            BenchProgress::Note(_) => {}
            // Said even with --quiet: it changes what the tables count.
            BenchProgress::CannotStart(u) => eprintln!(
                "note: '{}' seed {} cannot start under the {} condition, not played: {}",
                u.object,
                u.seed,
                u.condition.name(),
                u.reason
            ),
            BenchProgress::Training(event) => train_bars.update(event),
            BenchProgress::Playing { total } => {
                let _ = bar.set(progress::bar(total as u64, "grasp trials", quiet));
            }
            BenchProgress::Played { done } => {
                if let Some(bar) = bar.get() {
                    bar.set_position(done as u64);
                }
            }
        },
        cancel,
    )?;
    if let Some(bar) = bar.get() {
        bar.finish_and_clear();
    }
    print!("{}", results.markdown());
    if !quiet {
        eprintln!("wrote {}", args.out.display());
    }
    Ok(())
}
