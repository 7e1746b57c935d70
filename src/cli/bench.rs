//! `tactile-grasp bench`: randomised grasp trials for every calibration mode, closing rule, start
//! condition, z-rotation law and control rate, over an object set, graded against the
//! simulation's truth.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

use super::progress;
use anyhow::Context;
use clap::Args;
use tg_app::oracle::{Calibration, OracleBias};
use tg_app::plots;
use tg_app::{bench::BenchCell, bench::BenchEpisode, bench::BenchRow, bench::Condition};
use tg_calibration::{AnyBiasModel, BiasKind, TrainConfig};
use tg_controller::{ClosingRule, ZRotationLaw};
use tg_kinematics::Robot;
use tg_sim::{ObjectSet, SimConfig};

use super::shared::{self, Kind, Rate};

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Object set: a bundled set's name (`bench`, the default, or `bench_small`) or a set file
    /// (TOML listing object files and trial counts).
    #[arg(long)]
    pub objects: Option<PathBuf>,
    /// Trials per object (overrides the counts in the set file).
    #[arg(long)]
    pub trials: Option<usize>,
    /// Directory holding `model_<kind>.safetensors` (e.g. a demo's output); without it, the
    /// bench collects data and trains every kind first.
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Calibration modes to compare (`oracle`: the simulated sensor's exact deterministic bias,
    /// the physical floor).
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "none,model-based,paper-mlp,full-state-mlp,residual-mlp,oracle"
    )]
    pub calibration: Vec<Kind>,
    /// Start conditions: `near` (the scene's start, tared), `no-tare` (the paper's setup: no
    /// tare, no zero tracking), `far` (9 cm farther out, tared before the arm moves).
    #[arg(long, value_delimiter = ',', default_value = "near,no-tare,far", value_parser = ["near", "no-tare", "far"])]
    pub condition: Vec<String>,
    /// Closing rules to compare: `regulated` (the paper's: close once the force regulation
    /// has settled) and `latched` (close on the first contact).
    #[arg(long, value_delimiter = ',', default_value = "regulated,latched", value_parser = ["regulated", "latched"])]
    pub rule: Vec<String>,
    /// z-rotation laws to compare.
    #[arg(long, value_delimiter = ',', default_value = "corrected", value_parser = ["corrected", "published"])]
    pub z_law: Vec<String>,
    /// Control rates to compare.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "1000,100")]
    pub rate: Vec<Rate>,
    /// Controller parameter set name or TOML file.
    #[arg(long, default_value = "default")]
    pub params: String,
    /// Longest episode, s.
    #[arg(long, default_value_t = 70.0)]
    pub max_time: f64,
    /// Simulated seconds of free-motion data per session when training here (as the demo).
    #[arg(long, default_value_t = tg_app::collect::CALIBRATION_SESSION_SECONDS)]
    pub collect_seconds: f64,
    /// Training epochs when training here.
    #[arg(long, default_value_t = 50)]
    pub epochs: usize,
    /// Output directory (bench.md, bench.json, tactile_success.svg, success_rates.svg); git
    /// ignores the default.
    #[arg(long, default_value = "tactile-grasp-bench")]
    pub out: PathBuf,
}

pub fn run(args: BenchArgs, quiet: bool, cancel: &tg_app::Cancel) -> anyhow::Result<()> {
    let wall = std::time::Instant::now();
    let out = args.out.clone();
    shared::claim_out_dir(&out, "bench")?;
    let set = shared::object_set(args.objects.as_deref())?;
    let params = shared::load_params(&args.params)?;
    let calibrations = load_or_train(&args, &set, quiet, cancel)?;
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
    let rules: Vec<ClosingRule> = args
        .rule
        .iter()
        .map(|r| {
            if r == "latched" {
                ClosingRule::Latched
            } else {
                ClosingRule::Regulated
            }
        })
        .collect();
    let conditions: Vec<Condition> = args
        .condition
        .iter()
        .map(|c| c.parse())
        .collect::<Result<_, _>>()?;
    let mut cells = Vec::new();
    for calibration in &calibrations {
        for &rule in &rules {
            for &condition in &conditions {
                for &z_law in &laws {
                    for rate in &args.rate {
                        cells.push(BenchCell {
                            calibration: calibration.clone(),
                            z_law,
                            rate_hz: rate.hz(),
                            rule,
                            condition,
                        });
                    }
                }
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
    let played = tg_app::bench::bench(
        &episodes,
        &cells,
        &SimConfig::default(),
        &params,
        args.max_time,
        &|| {
            bar.set_position(done.fetch_add(1, Ordering::Relaxed) + 1);
        },
        cancel,
    )?;
    bar.finish_and_clear();
    let set_force = params.laws.set_force();
    let rows = tg_app::bench::bench_rows(&cells, &played, set_force);
    let summary = summary_rows(&cells, &played, set_force);
    let json = out.join("bench.json");
    let doc = serde_json::json!({
        "set": set.name,
        "episodes_per_cell": episodes.len(),
        "summary": summary,
        "rows": rows,
        "episodes": played,
    });
    std::fs::write(&json, serde_json::to_string_pretty(&doc)?)
        .with_context(|| format!("cannot write {}", json.display()))?;
    let md = out.join("bench.md");
    let table = markdown(
        &summary,
        &rows,
        &set.name,
        episodes.len(),
        wall.elapsed().as_secs_f64(),
    );
    std::fs::write(&md, &table).with_context(|| format!("cannot write {}", md.display()))?;
    let (row_labels, col_labels, values) = tactile_matrix(&summary);
    plots::success_rates(
        &out.join("tactile_success.svg"),
        "Tactile success on the attainable scenes (a real contact, closed on the object, lifted and held)",
        &row_labels,
        &col_labels,
        &values,
    )?;
    let (row_labels, col_labels, values) = success_matrix(&rows);
    plots::success_rates(
        &out.join("success_rates.svg"),
        "Tactile success rate per object",
        &row_labels,
        &col_labels,
        &values,
    )?;
    print!("{table}");
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

/// Per cell, aggregated over the attainable scenes and over the hard ones.
fn summary_rows(cells: &[BenchCell], played: &[BenchEpisode], set_force: f64) -> Vec<BenchRow> {
    let mut rows = Vec::new();
    for (c, cell) in cells.iter().enumerate() {
        for category in ["attainable", "hard"] {
            let group: Vec<&BenchEpisode> = played
                .iter()
                .filter(|e| e.cell == c && e.category == category)
                .collect();
            if !group.is_empty() {
                rows.push(BenchRow::aggregate(
                    cell, "all", category, &group, set_force,
                ));
            }
        }
    }
    rows
}

fn load_or_train(
    args: &BenchArgs,
    set: &ObjectSet,
    quiet: bool,
    cancel: &tg_app::Cancel,
) -> anyhow::Result<Vec<Calibration>> {
    let robot = Robot::mico();
    let trained: Vec<BiasKind> = args
        .calibration
        .iter()
        .filter_map(|k| k.bias_kind())
        .collect();
    let mut models: Vec<AnyBiasModel> = Vec::new();
    if let Some(dir) = &args.models {
        for &k in &trained {
            if k == BiasKind::None {
                models.push(AnyBiasModel::None(tg_calibration::NoBias::new(vec![
                    0.0;
                    6
                ])));
                continue;
            }
            let path = dir.join(format!("model_{}.safetensors", k.name()));
            models.push(
                AnyBiasModel::load_with_robot(&path, &robot)
                    .with_context(|| format!("loading {}", path.display()))?,
            );
        }
    } else if !trained.is_empty() {
        if !quiet {
            eprintln!(
                "collecting {:.0} s of free motion and training {} model kinds...",
                args.collect_seconds,
                trained.len()
            );
        }
        let dataset = tg_app::collect::collect_covering(
            &SimConfig::default(),
            set,
            args.collect_seconds,
            0,
            cancel,
        )?;
        let (train_set, val_set) = dataset.split(0.2, shared::SPLIT_BLOCK, 0)?;
        let cfg = TrainConfig {
            epochs: args.epochs,
            ..Default::default()
        };
        models = shared::train_with_progress(&trained, &train_set, &val_set, &cfg, quiet)?
            .into_iter()
            .map(|r| r.model)
            .collect();
    }
    let mut models = models.into_iter();
    args.calibration
        .iter()
        .map(|k| match k.bias_kind() {
            Some(_) => Ok(Calibration::Model(
                models.next().context("a model for every kind")?,
            )),
            None => Ok(Calibration::Oracle(OracleBias::new(
                robot.clone(),
                SimConfig::default().bias,
            )?)),
        })
        .collect()
}

fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".into(), |v| format!("{v:.digits$}"))
}

/// "3" or "3 (1 on a fixture)".
fn false_contacts(all: usize, on_fixture: usize) -> String {
    if on_fixture == 0 {
        all.to_string()
    } else {
        format!("{all} ({on_fixture} on a fixture)")
    }
}

fn pair(v: Option<[f64; 2]>, digits: usize) -> String {
    v.map_or("—".into(), |[a, b]| {
        format!("{a:.digits$} / {b:.digits$}")
    })
}

fn markdown(
    summary: &[BenchRow],
    rows: &[BenchRow],
    set: &str,
    episodes: usize,
    wall: f64,
) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Grasp benchmark: `{set}`\n\n{episodes} episodes per configuration, {wall:.0} s wall time.\n\n\
         **tactile success** = lifted 5 cm and held 2 s (the simulation's verdict) *and* the contact \
         was real (detected no more than {tol:.0} ms before the true first contact) *and* the fingers \
         closed on the object (a robot-object contact within {air:.0} ms before closing). Latency = \
         detected − true first contact. False contacts marked \"(k on a fixture)\" came while a robot \
         link struck the table or the backstop: a real force, felt on the wrong thing. Refused at start = \
         the controller sensed a contact before the hand had moved `closing.contact_min_travel` and \
         refused it (the estimate was off at rest): a failure, not a detection. Window = the settled window before closing (regulated rule) \
         or the last second before closing; values are estimated / true.\n",
        tol = 1000.0 * tg_app::grade::FALSE_CONTACT_TOLERANCE,
        air = 1000.0 * tg_app::grade::CLOSING_ON_AIR_WINDOW,
    );
    // The headline: per calibration, over every configuration played, attainable scenes.
    let _ = writeln!(
        s,
        "## Per calibration (attainable scenes, every rule, condition and rate played)\n\n\
         | calibration | tactile success | success | false contacts | unfelt contacts | refused at start | closings on air | median latency [s] | median estimate error [N] | median mass error [g] |\n\
         |---|---|---|---|---|---|---|---|---|---|"
    );
    let mut names: Vec<&str> = Vec::new();
    for r in summary {
        if !names.contains(&r.calibration.as_str()) {
            names.push(&r.calibration);
        }
    }
    for name in names {
        let rows: Vec<&BenchRow> = summary
            .iter()
            .filter(|r| r.calibration == name && r.category == "attainable")
            .collect();
        let sum = |f: fn(&BenchRow) -> usize| rows.iter().map(|r| f(r)).sum::<usize>();
        let med = |f: fn(&BenchRow) -> Option<f64>| {
            tg_app::bench::median(rows.iter().filter_map(|r| f(r)).collect())
        };
        let trials = sum(|r| r.trials);
        let _ = writeln!(
            s,
            "| {name} | **{}/{trials}** | {}/{trials} | {} | {} | {} | {} | {} | {} | {} |",
            sum(|r| r.tactile_successes),
            sum(|r| r.successes),
            false_contacts(
                sum(|r| r.false_contacts),
                sum(|r| r.false_contacts_on_fixture)
            ),
            sum(|r| r.unfelt_contacts),
            sum(|r| r.refused_at_start),
            sum(|r| r.closings_on_air),
            fmt(med(|r| r.median_latency_s), 3),
            fmt(med(|r| r.median_estimate_error_n), 2),
            fmt(med(|r| r.median_mass_error_g), 0),
        );
    }
    let _ = writeln!(s);
    let header = "| calibration | rule | condition | z law | rate [Hz] | tactile success | success | false contacts | unfelt contacts | refused at start | closings on air | latency [s] | settled / timed out | f_z ±5 % est / ±10 % true | window f_z [N] | window \\|f_xy\\| [N] | window \\|τ_xy\\| [N m] | estimate error [N] | mass error [g] | faults |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|";
    for category in ["attainable", "hard"] {
        let _ = writeln!(s, "## Summary: {category} scenes\n\n{header}");
        for r in summary.iter().filter(|r| r.category == category) {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | **{}/{}** | {}/{} | {} | {} | {} | {} | {} | {} / {} | {} / {} | {} | {} | {} | {} | {} | {} |",
                r.calibration, r.rule, r.condition, r.z_law, r.rate_hz,
                r.tactile_successes, r.trials, r.successes, r.trials,
                false_contacts(r.false_contacts, r.false_contacts_on_fixture), r.unfelt_contacts,
                r.refused_at_start,
                r.closings_on_air,
                fmt(r.median_latency_s, 3),
                r.settled, r.timed_out,
                r.fz_estimated_within_5pct, r.fz_true_within_10pct,
                pair(r.median_window_fz, 2),
                pair(r.median_window_lateral, 2),
                pair(r.median_window_tilt, 3),
                fmt(r.median_estimate_error_n, 2),
                fmt(r.median_mass_error_g, 0),
                r.faults
            );
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "## Per object\n\n| object | category | calibration | rule | condition | z law | rate [Hz] | tactile success | success | false contacts | unfelt contacts | closings on air | latency [s] | true contact [s] | closing after contact [s] | window f_z [N] | estimate error [N] | mass error [g] | faults |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {}/{} | {}/{} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.object, r.category, r.calibration, r.rule, r.condition, r.z_law, r.rate_hz,
            r.tactile_successes, r.trials, r.successes, r.trials,
            r.false_contacts, r.unfelt_contacts, r.closings_on_air,
            fmt(r.median_latency_s, 3),
            fmt(r.median_true_contact_s, 2),
            fmt(r.median_closing_after_contact_s, 2),
            pair(r.median_window_fz, 2),
            fmt(r.median_estimate_error_n, 2),
            fmt(r.median_mass_error_g, 0),
            r.faults
        );
    }
    s
}

fn rate(n: usize, of: usize) -> f64 {
    n as f64 / of.max(1) as f64
}

/// Tactile success rate on the attainable scenes per calibration (rows) and configuration
/// (columns).
fn tactile_matrix(summary: &[BenchRow]) -> (Vec<String>, Vec<String>, Vec<Vec<f64>>) {
    let attainable: Vec<&BenchRow> = summary
        .iter()
        .filter(|r| r.category == "attainable")
        .collect();
    matrix(
        &attainable,
        |r| r.calibration.clone(),
        |r| format!("{} / {} / {} Hz", r.condition, r.rule, r.rate_hz),
    )
}

/// Tactile success rate per object (rows) and configuration (columns).
fn success_matrix(rows: &[BenchRow]) -> (Vec<String>, Vec<String>, Vec<Vec<f64>>) {
    let all: Vec<&BenchRow> = rows.iter().collect();
    matrix(
        &all,
        |r| r.object.clone(),
        |r| {
            format!(
                "{} / {} / {} / {} Hz",
                r.calibration, r.condition, r.rule, r.rate_hz
            )
        },
    )
}

fn matrix(
    rows: &[&BenchRow],
    row_key: impl Fn(&BenchRow) -> String,
    col_key: impl Fn(&BenchRow) -> String,
) -> (Vec<String>, Vec<String>, Vec<Vec<f64>>) {
    let mut row_labels: Vec<String> = Vec::new();
    let mut col_labels: Vec<String> = Vec::new();
    for r in rows {
        let (a, b) = (row_key(r), col_key(r));
        if !row_labels.contains(&a) {
            row_labels.push(a);
        }
        if !col_labels.contains(&b) {
            col_labels.push(b);
        }
    }
    let mut values = vec![vec![0.0; col_labels.len()]; row_labels.len()];
    for r in rows {
        let i = row_labels
            .iter()
            .position(|x| *x == row_key(r))
            .unwrap_or(0);
        let j = col_labels
            .iter()
            .position(|x| *x == col_key(r))
            .unwrap_or(0);
        values[i][j] = rate(r.tactile_successes, r.trials);
    }
    (row_labels, col_labels, values)
}
