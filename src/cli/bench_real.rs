//! `tactile-grasp bench-real`: every bias kind trained and scored on the real arms' free-motion
//! logs, beside the published anchors, with a learning curve ([`tg_app::bench_real`]); this
//! module parses its arguments, finds the real logs' folder and prints the table.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use tg_app::bench_real::{run_bench_real, RealBenchConfig, BENCH_REAL_FILE, DEFAULT_KINDS};
use tg_calibration::BiasKind;

#[derive(Debug, Args)]
pub(crate) struct BenchRealArgs {
    /// Output folder: bench_real.json and the SVG figures.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// The real logs' folder (holding franka-panda-gaz2019/ and kuka-lwr4-flobaroid/); default
    /// $TG_REAL_DATA, else the first shared/data/real in an ancestor of the current directory
    /// or of the executable's folder.
    #[arg(long)]
    pub(crate) data: Option<PathBuf>,
    /// The Panda URDF the Franka log is scored with; default the bundled one
    /// (data/panda/panda_dynamics.urdf of the repository).
    #[arg(long)]
    pub(crate) panda_urdf: Option<PathBuf>,
    /// The kinds to train, comma-separated (the physics baseline `identified` is always
    /// trained); default identified, model-based, paper-mlp, full-state-mlp, residual-mlp,
    /// motion-residual.
    #[arg(long, value_delimiter = ',')]
    pub(crate) kinds: Vec<String>,
    /// Every 4th sample, small networks and few epochs, a two-point learning curve: seconds
    /// instead of a minute (for tests; the figures are not the benchmark's).
    #[arg(long)]
    pub(crate) quick: bool,
    /// lambda of the hand wrench (J J^T + lambda^2 I)^-1 J r of the torque residual r.
    #[arg(long, default_value_t = tg_app::evaluate::DEFAULT_DAMPING)]
    pub(crate) damping: f64,
    /// Seed of every training (an ensemble's member k takes seed + k).
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
}

pub(crate) fn run(args: BenchRealArgs, quiet: bool, cancel: &tg_app::Cancel) -> anyhow::Result<()> {
    let data = tg_logs::real_data::locate(args.data.as_deref())?;
    let kinds: Vec<BiasKind> = if args.kinds.is_empty() {
        DEFAULT_KINDS.to_vec()
    } else {
        args.kinds
            .iter()
            .map(|k| k.parse())
            .collect::<Result<_, _>>()
            .context("--kinds")?
    };
    if let Some(k) = kinds.iter().find(|k| **k == BiasKind::None) {
        anyhow::bail!("--kinds: '{k}' is no model to benchmark");
    }
    if !(args.damping.is_finite() && args.damping >= 0.0) {
        anyhow::bail!("--damping {} is not a finite number >= 0", args.damping);
    }
    let mut cfg = RealBenchConfig::new(data, args.out.clone());
    cfg.panda_urdf = args.panda_urdf;
    cfg.kinds = kinds;
    cfg.quick = args.quick;
    cfg.damping = args.damping;
    cfg.seed = args.seed;
    cfg.command = std::env::args().collect::<Vec<_>>().join(" ");
    if !quiet {
        eprintln!("real logs: {}", cfg.data.display());
    }
    let report = run_bench_real(
        &cfg,
        &|line| {
            if !quiet {
                eprintln!("{line}");
            }
        },
        cancel,
    )?;
    print!("{}", report.table());
    if !quiet {
        eprintln!("wrote {}", args.out.join(BENCH_REAL_FILE).display());
    }
    Ok(())
}
