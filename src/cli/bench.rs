//! `tactile-grasp bench`: randomised grasp trials for every calibration mode, z-rotation law and
//! control rate, over an object set.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::Context;
use clap::Args;
use tactile_grasp::pipeline::{self, BenchCell, BenchRow};
use tactile_grasp::{plots, progress};
use tg_calibration::{AnyBiasModel, BiasKind, TrainConfig};
use tg_controller::ZRotationLaw;
use tg_kinematics::Robot;
use tg_sim::{ExcitationPlan, ObjectSet, SimConfig};

use super::shared::{self, Kind, Rate};

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Object set file (TOML listing object files and trial counts).
    #[arg(long)]
    pub objects: Option<PathBuf>,
    /// Trials per object (overrides the counts in the set file).
    #[arg(long)]
    pub trials: Option<usize>,
    /// Directory holding `model_<kind>.safetensors` (e.g. a demo's output); without it, the
    /// bench collects data and trains every kind first.
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Calibration modes to compare.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "none,model-based,paper-mlp,full-state-mlp"
    )]
    pub calibration: Vec<Kind>,
    /// z-rotation laws to compare.
    #[arg(long, value_delimiter = ',', default_value = "corrected,published", value_parser = ["corrected", "published"])]
    pub z_law: Vec<String>,
    /// Control rates to compare.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "1000,100")]
    pub rate: Vec<Rate>,
    /// Controller parameter set name or TOML file.
    #[arg(long, default_value = "default")]
    pub params: String,
    /// Longest episode, s.
    #[arg(long, default_value_t = 45.0)]
    pub max_time: f64,
    /// Simulated seconds of free-motion data when training here.
    #[arg(long, default_value_t = 60.0)]
    pub collect_seconds: f64,
    /// Training epochs when training here.
    #[arg(long, default_value_t = 50)]
    pub epochs: usize,
    /// Output directory (bench.md, bench.json, success_rates.svg).
    #[arg(long, default_value = "tactile-grasp-bench")]
    pub out: PathBuf,
}

pub fn run(args: BenchArgs, quiet: bool) -> anyhow::Result<()> {
    let wall = std::time::Instant::now();
    shared::ensure_dir(&args.out)?;
    let set_path = args
        .objects
        .clone()
        .unwrap_or_else(|| shared::data_file("objects/bench.toml"));
    let set = ObjectSet::from_file(&set_path)?;
    let params = shared::load_params(&args.params)?;
    let kinds: Vec<BiasKind> = args
        .calibration
        .iter()
        .map(|k| BiasKind::from(*k))
        .collect();
    let models = load_or_train(&args, &kinds, quiet)?;
    let laws: Vec<ZRotationLaw> = args
        .z_law
        .iter()
        .map(|l| {
            if l == "published" {
                ZRotationLaw::Published
            } else {
                ZRotationLaw::Corrected
            }
        })
        .collect();
    let mut cells = Vec::new();
    for model in &models {
        for &z_law in &laws {
            for rate in &args.rate {
                cells.push(BenchCell {
                    model: model.clone(),
                    z_law,
                    rate_hz: rate.hz(),
                });
            }
        }
    }
    let episodes: Vec<_> = match args.trials {
        Some(n) => set
            .entries
            .iter()
            .flat_map(|e| (0..n as u64).map(move |k| (&e.object, e.first_seed + k)))
            .collect(),
        None => set.episodes(),
    };
    let total = (episodes.len() * cells.len()) as u64;
    let bar = progress::bar(total, "grasp trials", quiet);
    let done = AtomicU64::new(0);
    let rows = pipeline::bench(
        &episodes,
        &cells,
        &SimConfig::default(),
        &params,
        args.max_time,
        &|| {
            bar.set_position(done.fetch_add(1, Ordering::Relaxed) + 1);
        },
    )?;
    bar.finish_and_clear();
    let json = args.out.join("bench.json");
    std::fs::write(&json, serde_json::to_string_pretty(&rows)?)
        .with_context(|| format!("cannot write {}", json.display()))?;
    let md = args.out.join("bench.md");
    let table = markdown(
        &rows,
        &set.name,
        episodes.len(),
        wall.elapsed().as_secs_f64(),
    );
    std::fs::write(&md, &table).with_context(|| format!("cannot write {}", md.display()))?;
    let (row_labels, col_labels, values) = success_matrix(&rows);
    plots::success_rates(
        &args.out.join("success_rates.svg"),
        "Grasp success rate per object",
        &row_labels,
        &col_labels,
        &values,
    )?;
    print!("{table}");
    Ok(())
}

fn load_or_train(
    args: &BenchArgs,
    kinds: &[BiasKind],
    quiet: bool,
) -> anyhow::Result<Vec<AnyBiasModel>> {
    let robot = Robot::mico();
    if let Some(dir) = &args.models {
        return kinds
            .iter()
            .map(|&k| {
                if k == BiasKind::None {
                    return Ok(AnyBiasModel::None(tg_calibration::NoBias::new(vec![
                        0.0;
                        6
                    ])));
                }
                let path = dir.join(format!("model_{}.safetensors", k.name()));
                AnyBiasModel::load_with_robot(&path, &robot)
                    .with_context(|| format!("loading {}", path.display()))
            })
            .collect();
    }
    if !quiet {
        eprintln!(
            "collecting {:.0} s of free motion and training {} model kinds...",
            args.collect_seconds,
            kinds.len()
        );
    }
    let plan = ExcitationPlan {
        duration: args.collect_seconds,
        ..Default::default()
    };
    let (dataset, _) = pipeline::collect(&SimConfig::default(), &plan)?;
    let (train_set, val_set) = dataset.split(0.2, shared::SPLIT_BLOCK, 0)?;
    let cfg = TrainConfig {
        epochs: args.epochs,
        ..Default::default()
    };
    Ok(
        shared::train_with_progress(kinds, &train_set, &val_set, &cfg, quiet)?
            .into_iter()
            .map(|r| r.model)
            .collect(),
    )
}

fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".into(), |v| format!("{v:.digits$}"))
}

fn markdown(rows: &[BenchRow], set: &str, episodes: usize, wall: f64) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "# Grasp benchmark: `{set}`\n\n{episodes} episodes per configuration, {wall:.0} s wall time.\n");
    let _ = writeln!(s, "| object | category | calibration | z law | rate [Hz] | success | contact [s] | grasp [s] | estimate error [N] | f_z set-point error [N] | faults |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {}/{} | {} | {} | {} | {} | {} |",
            r.object,
            r.category,
            r.calibration,
            r.z_law,
            r.rate_hz,
            r.successes,
            r.trials,
            fmt(r.mean_contact_time_s, 2),
            fmt(r.mean_grasp_time_s, 2),
            fmt(r.mean_estimate_error_n, 3),
            fmt(r.mean_setpoint_error_n, 3),
            r.faults
        );
    }
    s
}

/// Success rate per object (rows) and configuration (columns).
fn success_matrix(rows: &[BenchRow]) -> (Vec<String>, Vec<String>, Vec<Vec<f64>>) {
    let mut objects: Vec<String> = Vec::new();
    let mut configs: Vec<String> = Vec::new();
    for r in rows {
        if !objects.contains(&r.object) {
            objects.push(r.object.clone());
        }
        let c = format!("{} / {} / {} Hz", r.calibration, r.z_law, r.rate_hz);
        if !configs.contains(&c) {
            configs.push(c);
        }
    }
    let mut values = vec![vec![0.0; configs.len()]; objects.len()];
    for r in rows {
        let o = objects.iter().position(|x| *x == r.object).unwrap_or(0);
        let c = configs
            .iter()
            .position(|x| *x == format!("{} / {} / {} Hz", r.calibration, r.z_law, r.rate_hz))
            .unwrap_or(0);
        values[o][c] = r.successes as f64 / r.trials.max(1) as f64;
    }
    (objects, configs, values)
}
