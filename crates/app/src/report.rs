//! `summary.json` and `report.md` of a demo or grasp run: the run's numbers beside the paper's.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use crate::error::PipelineError;

/// The calibration part of the summary (held-out data).
#[derive(Debug, Clone, Serialize, Default)]
pub struct CalibrationSummary {
    /// The model the grasp used.
    pub model: String,
    /// Per-joint RMS of the raw measured torque in free motion, N m.
    #[serde(rename = "rmse_raw_Nm")]
    pub rmse_raw_nm: Vec<f64>,
    /// Per-joint RMS of the calibrated residual tau_s - tau_bias, N m.
    #[serde(rename = "rmse_calibrated_Nm")]
    pub rmse_calibrated_nm: Vec<f64>,
    /// The same residual as a hand force error (RMS of |f|), N, raw and calibrated.
    #[serde(rename = "wrench_force_rms_raw_N")]
    pub wrench_force_rms_raw_n: Option<f64>,
    /// Calibrated.
    #[serde(rename = "wrench_force_rms_calibrated_N")]
    pub wrench_force_rms_calibrated_n: Option<f64>,
    /// Every kind trained: name -> per-joint calibrated RMSE.
    pub all_models: Vec<ModelSummary>,
    /// Free-motion samples used for training / validation.
    pub train_samples: usize,
    /// Validation samples.
    pub val_samples: usize,
}

/// One trained model's figures.
#[derive(Debug, Clone, Serialize, Default)]
pub struct ModelSummary {
    /// Kind name.
    pub kind: String,
    /// Per-joint calibrated RMSE on held-out data, N m.
    #[serde(rename = "rmse_calibrated_Nm")]
    pub rmse_calibrated_nm: Vec<f64>,
    /// Hand force error (RMS of |f|), N.
    #[serde(rename = "wrench_force_rms_N")]
    pub wrench_force_rms_n: Option<f64>,
    /// Training time, s.
    pub train_seconds: Option<f64>,
    /// Training throughput, samples per second.
    pub samples_per_second: Option<f64>,
    /// Hand force error as a ratio to the oracle's (the physical floor), when known.
    pub ratio_to_oracle: Option<f64>,
    /// Fraction of held-out samples within ±1 and ±2 predicted sigma, mean over the joints.
    pub coverage_sigma: Option<[f64; 2]>,
}

/// The grasp part of the summary.
#[derive(Debug, Clone, Serialize, Default)]
pub struct GraspSummary {
    /// Object scene name.
    pub object: String,
    /// Why this scene (attainability of the 2.5 N set-point).
    pub scene_note: String,
    /// Seed.
    pub seed: u64,
    /// Control rate, Hz.
    pub rate_hz: u32,
    /// Lifted and held (the simulation's verdict).
    pub success: bool,
    /// The controller's final status.
    pub final_status: String,
    /// First contact (controller's detection), s.
    pub contact_time_s: Option<f64>,
    /// First physical contact (simulation), s.
    pub contact_time_true_s: Option<f64>,
    /// Closing started, s.
    pub closing_time_s: Option<f64>,
    /// Grasp formed (simulation), s.
    pub grasp_time_s: Option<f64>,
    /// The regulation window the final values average over, s.
    pub regulation_window_s: Option<[f64; 2]>,
    /// Mean estimated hand force in the window [f_x, f_y, f_z], N.
    #[serde(rename = "final_force_N")]
    pub final_force_n: Option<[f64; 3]>,
    /// Mean estimated hand torque in the window [tau_x, tau_y, tau_z], N m.
    #[serde(rename = "final_torque_Nm")]
    pub final_torque_nm: Option<[f64; 3]>,
    /// The true values in the same window.
    #[serde(rename = "final_force_true_N")]
    pub final_force_true_n: Option<[f64; 3]>,
    /// True torque.
    #[serde(rename = "final_torque_true_Nm")]
    pub final_torque_true_nm: Option<[f64; 3]>,
    /// RMS of |f_estimated - f_true| after contact, N.
    #[serde(rename = "estimate_error_rms_N")]
    pub estimate_error_rms_n: Option<f64>,
    /// Peak contact force, N.
    #[serde(rename = "peak_force_N")]
    pub peak_force_n: f64,
    /// Largest object rise, m.
    pub max_lift_m: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// The closing rule played.
    pub closing_rule: String,
    /// First robot-object contact in the simulation, s (the same as `contact_time_true_s`).
    pub true_contact_time_s: Option<f64>,
    /// Detected - true first contact, s (none for a false contact).
    pub detection_latency_s: Option<f64>,
    /// Contact detected while nothing touched.
    pub false_contact: bool,
    /// ... while the arm struck the table or the backstop (a real force on the wrong thing).
    pub false_contact_on_fixture: bool,
    /// Detected after the touch, but with too little true force to feel (the estimate's
    /// error crossed the threshold): see [`GraspOutcome::unfelt_contact`].
    ///
    /// [`GraspOutcome::unfelt_contact`]: crate::grade::GraspOutcome::unfelt_contact
    pub unfelt_contact: bool,
    /// The largest true |f| in the window before the detection, N.
    pub true_force_at_detection_n: Option<f64>,
    /// The fingers started closing with nothing touching.
    pub closing_on_air: bool,
    /// Lifted and held, after a real, felt contact and a closing on the object.
    pub tactile_success: bool,
    /// The regulated rule's settled window `[start, end]`, s.
    pub settled_window_s: Option<[f64; 2]>,
    /// The regulated rule closed on its timeout.
    pub regulation_timed_out: bool,
    /// Closing start - detected contact, s.
    pub closing_after_contact_s: Option<f64>,
    /// The controller's estimate of the held object's mass, kg.
    pub mass_estimate_kg: Option<f64>,
    /// The object's true mass, kg.
    pub mass_true_kg: Option<f64>,
    /// Deadband of the threshold filter [f_x, f_y, f_z, tau_x, tau_y, tau_z] (N, N m): the
    /// laws read a component below it as zero.
    pub deadband: [f64; 6],
}

/// Simulation figures.
#[derive(Debug, Clone, Serialize, Default)]
pub struct SimSummary {
    /// Simulated seconds per wall-clock second of the grasp episode.
    pub real_time_factor: f64,
    /// Free-motion data collected, s of simulated time.
    pub collect_sim_seconds: f64,
    /// Wall time of the collection, s.
    pub collect_wall_seconds: f64,
}

/// The paper's values the run is compared with.
#[derive(Debug, Clone, Serialize)]
pub struct PaperValues {
    /// v_dz, m/s.
    pub v_dz: f64,
    /// Contact after about this long at v_dz, s.
    pub contact_time_s: f64,
    /// f_z -> -1/alpha_vz, N.
    pub f_z_setpoint_n: f64,
    /// tau_z -> beta_wz f_z (the paper's sign: torque applied by the hand) with the run's
    /// beta_wz, N m.
    pub tau_z_expected_nm: f64,
    /// The run's beta_wz, m (Table I: 0.025).
    pub beta_wz_m: f64,
}

/// Table I's beta_wz, m: the paper's tau_z = beta_wz f_zf = -0.0625 N m.
pub const TABLE1_BETA_WZ: f64 = 0.025;

/// How a run was interrupted: `summary.json`'s `interrupted` (`null` on a run that completed).
/// An interrupted grasp's verdict (`success: false`, the controller's last status) is where the
/// stop found it, not a failure of the controller: readers and graders check this first.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Interruption {
    /// `SIGINT`: Ctrl-C on the command line, or the cancellation token Python's Ctrl-C sets
    /// (the only ways a run is cancelled).
    pub signal: String,
    /// Wall time from the start of the command to the stop, s.
    pub at_wall_s: f64,
    /// Simulated time of the grasp episode at the stop, s.
    pub at_sim_time_s: f64,
    /// What was running: the stage and the controller's status then, e.g. `grasp (controller
    /// approaching)`.
    pub phase: String,
}

impl Interruption {
    /// The interruption of `run`, if the cancellation token ended it, `at_wall_s` after the
    /// command started.
    pub fn of_grasp(run: &crate::grasp::GraspRun, at_wall_s: f64) -> Option<Self> {
        run.interrupted_at_s.map(|t| Interruption {
            signal: "SIGINT".to_string(),
            at_wall_s,
            at_sim_time_s: t,
            phase: format!("grasp (controller {})", run.final_status),
        })
    }
}

/// Everything `summary.json` holds.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Summary {
    /// Program version.
    pub version: String,
    /// Calibration.
    pub calibration: CalibrationSummary,
    /// Grasp.
    pub grasp: GraspSummary,
    /// Simulation.
    pub sim: SimSummary,
    /// The paper's values.
    pub paper: Option<PaperValues>,
    /// Files written.
    pub files: Vec<String>,
    /// Wall time of the whole command, s.
    pub wall_seconds: f64,
    /// Set when Ctrl-C stopped the run: its results are partial ([`Interruption`]).
    pub interrupted: Option<Interruption>,
}

/// Writes `summary.json`.
///
/// # Errors
/// The file cannot be written.
pub fn write_summary(path: &Path, summary: &Summary) -> Result<(), PipelineError> {
    let text = serde_json::to_string_pretty(summary).expect("plain data always serialises");
    std::fs::write(path, text).map_err(|source| PipelineError::Io {
        action: "write",
        path: path.to_path_buf(),
        source,
    })
}

fn f3(v: Option<[f64; 3]>, digits: usize) -> String {
    match v {
        Some(v) => format!("({:.d$}, {:.d$}, {:.d$})", v[0], v[1], v[2], d = digits),
        None => "—".into(),
    }
}

fn opt(v: Option<f64>, digits: usize, unit: &str) -> String {
    v.map_or("—".into(), |v| format!("{v:.digits$} {unit}"))
}

/// Writes the human-readable `report.md`.
///
/// # Errors
/// The file cannot be written.
pub fn write_report(path: &Path, s: &Summary) -> Result<(), PipelineError> {
    let mut r = String::new();
    report_header(&mut r, s);
    report_calibration(&mut r, &s.calibration);
    report_grasp_beside_paper(&mut r, &s.grasp, s.paper.as_ref());
    report_grasp_events(&mut r, &s.grasp, s.interrupted.is_some());
    report_final_values(&mut r, &s.grasp, s.interrupted.is_some());
    report_simulation_and_files(&mut r, s);
    std::fs::write(path, r).map_err(|source| PipelineError::Io {
        action: "write",
        path: path.to_path_buf(),
        source,
    })
}

/// The title, the run line and the scene.
fn report_header(r: &mut String, s: &Summary) {
    let g = &s.grasp;
    let _ = writeln!(r, "# tactile-grasp run report\n");
    if let Some(i) = &s.interrupted {
        let _ = writeln!(
            r,
            "**Interrupted (Ctrl-C) at t = {:.3} s, during {}: the results below are partial.** \
             The run was stopped {:.1} s after it started; the verdict and the controller's last \
             status are where the stop found them, not a failure of the controller.\n",
            i.at_sim_time_s, i.phase, i.at_wall_s
        );
    }
    let _ = writeln!(
        r,
        "Version {} · object `{}` · seed {} · control rate {} Hz · wall time {:.1} s\n",
        s.version, g.object, g.seed, g.rate_hz, s.wall_seconds
    );
    let _ = writeln!(r, "**Scene.** {}\n", g.scene_note);
}

/// The calibration section: per-joint RMS, the hand force error and every model trained.
fn report_calibration(r: &mut String, c: &CalibrationSummary) {
    let _ = writeln!(r, "## Calibration (held-out free-motion data)\n");
    let _ = writeln!(
        r,
        "{} training and {} validation samples. The grasp used the `{}` model.\n",
        c.train_samples, c.val_samples, c.model
    );
    let _ = writeln!(
        r,
        "| joint | raw RMS [N m] | calibrated RMS [N m] |\n|---|---|---|"
    );
    for (i, (raw, cal)) in c.rmse_raw_nm.iter().zip(&c.rmse_calibrated_nm).enumerate() {
        let _ = writeln!(r, "| {} | {raw:.3} | {cal:.3} |", i + 1);
    }
    let _ = writeln!(
        r,
        "\nAs a force error at the hand (RMS of |f|): raw {}, calibrated {}.\n",
        opt(c.wrench_force_rms_raw_n, 2, "N"),
        opt(c.wrench_force_rms_calibrated_n, 3, "N")
    );
    if !c.all_models.is_empty() {
        let _ = writeln!(r, "| model | mean joint RMS [N m] | hand force RMS [N] | × oracle | ±1σ / ±2σ coverage | training time |\n|---|---|---|---|---|---|");
        for m in &c.all_models {
            let mean =
                m.rmse_calibrated_nm.iter().sum::<f64>() / m.rmse_calibrated_nm.len().max(1) as f64;
            let _ = writeln!(
                r,
                "| {} | {mean:.3} | {} | {} | {} | {} |",
                m.kind,
                opt(m.wrench_force_rms_n, 3, ""),
                opt(m.ratio_to_oracle, 2, ""),
                m.coverage_sigma.map_or("—".into(), |[a, b]| format!(
                    "{:.0} % / {:.0} %",
                    100.0 * a,
                    100.0 * b
                )),
                opt(m.train_seconds, 1, "s")
            );
        }
        let _ = writeln!(
            r,
            "\nThe torques are scored at rest: the arm's inertial torque M(q) q̈ is taken out of the \
             data, as it was for training. The oracle knows the simulated sensor's deterministic \
             bias exactly: what is left is the drift, vibration and noise no calibration from \
             (q, q̇) can learn. A learned model can score below it on data from the recording it \
             was trained on, whose drift its fitted offsets absorbed; a later episode drifts \
             elsewhere. Coverage is the fraction of held-out samples whose residual lies within \
             ±1σ and ±2σ of the model's predicted sigma (68 % and 95 % if calibrated)."
        );
        let _ = writeln!(r);
    }
}

/// The grasp table's rows that the paper reports: contact time and the final wrench.
fn report_grasp_beside_paper(r: &mut String, g: &GraspSummary, paper: Option<&PaperValues>) {
    let _ = writeln!(r, "## Grasp, beside the paper\n");
    let _ = writeln!(r, "| quantity | this run | paper |\n|---|---|---|");
    let _ = writeln!(
        r,
        "| contact detected after | {} | ≈ 6 s at v_dz = {} m/s |",
        opt(g.contact_time_s, 2, "s"),
        paper.map_or(0.0055, |p| p.v_dz)
    );
    let setpoint = paper.map_or(-2.5, |p| p.f_z_setpoint_n);
    let _ = writeln!(
        r,
        "| f_z in the regulation window | {} | → {setpoint:.2} N (−1/α_vz) |",
        g.final_force_n.map_or("—".into(), |f| format!(
            "{:.3} N (true {:.3} N)",
            f[2],
            g.final_force_true_n.map_or(f64::NAN, |t| t[2])
        ))
    );
    let _ = writeln!(
        r,
        "| f_x, f_y | {} | → 0 |",
        g.final_force_n
            .map_or("—".into(), |f| format!("{:.3}, {:.3} N", f[0], f[1]))
    );
    let _ = writeln!(
        r,
        "| τ_x, τ_y | {} | → 0 |",
        g.final_torque_nm
            .map_or("—".into(), |t| format!("{:.4}, {:.4} N m", t[0], t[1]))
    );
    let tau_z_expected = paper.map_or(TABLE1_BETA_WZ * setpoint, |p| p.tau_z_expected_nm);
    let beta = paper.map_or(TABLE1_BETA_WZ, |p| p.beta_wz_m);
    // The defaults turn the paper's lever arm down (docs/CONTROLLER.md): say so beside the
    // paper's own figure rather than call the run's target the paper's.
    let table1 = if (beta - TABLE1_BETA_WZ).abs() > 1e-12 {
        format!(
            "; Table I's β_ωz = {TABLE1_BETA_WZ} m gives {:.4} N m, more than a palm's friction on a round object supplies",
            TABLE1_BETA_WZ * setpoint
        )
    } else {
        String::new()
    };
    let _ = writeln!(
        r,
        "| τ_z (reaction on the hand) | {} | τ_z = β_ωz f_z = {tau_z_expected:.4} N m with β_ωz = {beta} m, in the paper's sign (torque applied by the hand), i.e. {:+.4} N m as a reaction{table1} |",
        g.final_torque_nm.map_or("—".into(), |t| format!("{:.4} N m", t[2])),
        -tau_z_expected
    );
}

/// The grasp table's rows of what happened in this run: the true contact, the closing, the
/// grasp, the weighing and the lift.
fn report_grasp_events(r: &mut String, g: &GraspSummary, interrupted: bool) {
    let _ = writeln!(
        r,
        "| true first contact (simulation) / detection latency | {} / {} | |",
        opt(g.true_contact_time_s, 3, "s"),
        g.detection_latency_s.map_or(
            if g.false_contact_on_fixture {
                "**false contact** (the arm struck a fixture)".to_string()
            } else if g.false_contact {
                "**false contact**".to_string()
            } else {
                "—".to_string()
            },
            |l| if g.unfelt_contact {
                format!(
                    "{:.0} ms, **unfelt** (a true force of {} in the window before)",
                    1e3 * l,
                    opt(g.true_force_at_detection_n, 2, "N")
                )
            } else {
                format!("{:.0} ms", 1e3 * l)
            }
        )
    );
    let _ = writeln!(
        r,
        "| fingers closed after contact | {} ({}) | ≈ 35 s for the whole grasp |",
        opt(g.closing_after_contact_s, 2, "s"),
        match (
            g.closing_rule.as_str(),
            g.settled_window_s,
            g.regulation_timed_out
        ) {
            ("regulated", Some(w), _) =>
                format!("regulated rule: settled {:.2}–{:.2} s", w[0], w[1]),
            ("regulated", None, true) => "regulated rule: closed on its timeout".to_string(),
            (rule, _, _) => format!("{rule} rule"),
        }
    );
    let _ = writeln!(
        r,
        "| grasp formed | {} | ≈ 35 s after contact |",
        opt(g.grasp_time_s, 2, "s")
    );
    let _ = writeln!(
        r,
        "| weighed while holding still | {} (true {}) | — |",
        g.mass_estimate_kg
            .map_or("—".into(), |m| format!("{:.3} kg", m)),
        g.mass_true_kg
            .map_or("—".into(), |m| format!("{:.3} kg", m))
    );
    let _ = writeln!(
        r,
        "| lifted and held 2 s | {} | yes |",
        match (g.success, interrupted) {
            (true, _) => "yes",
            (false, true) => "not judged: interrupted",
            (false, false) => "no",
        }
    );
}

/// What the final values are, their window, and the true values in it.
fn report_final_values(r: &mut String, g: &GraspSummary, interrupted: bool) {
    let _ = writeln!(
        r,
        "\nThe final values are means over the window just before the fingers closed, of the \
         low-passed estimate before the threshold filter. The laws read a component below its \
         deadband ({:.2} N for forces, {:.3} N m for torques) as zero and do not act on it, so \
         lateral forces and tilt torques under those values are where the regulation leaves \
         them, not errors the laws failed to remove.",
        g.deadband[0], g.deadband[3]
    );
    let _ = writeln!(r, "\nWindow for the final values: {}. Estimated vs true force after contact: RMS error {}. Peak contact force {:.2} N; object lifted {:.1} mm; controller {} `{}`.\n",
        g.regulation_window_s.map_or("—".into(), |w| format!("{:.2}–{:.2} s", w[0], w[1])),
        opt(g.estimate_error_rms_n, 3, "N"), g.peak_force_n, g.max_lift_m * 1e3,
        if interrupted { "interrupted while" } else { "ended" }, g.final_status);
    let _ = writeln!(
        r,
        "Final true values in the window: force {}, torque {}.\n",
        f3(g.final_force_true_n, 3),
        f3(g.final_torque_true_nm, 4)
    );
}

/// The simulation's speed and the files written.
fn report_simulation_and_files(r: &mut String, s: &Summary) {
    let _ = writeln!(r, "## Simulation\n\nReal-time factor of the grasp episode: {:.1}×. Free-motion collection: {:.0} s simulated in {:.1} s.\n", s.sim.real_time_factor, s.sim.collect_sim_seconds, s.sim.collect_wall_seconds);
    if !s.files.is_empty() {
        let _ = writeln!(r, "## Files\n");
        for f in &s.files {
            let _ = writeln!(r, "- `{f}`");
        }
    }
}

/// The grasp part of a summary from a run.
pub fn grasp_summary(
    run: &crate::grasp::GraspRun,
    setup: &crate::grasp::GraspSetup,
) -> GraspSummary {
    let m = &run.report.metrics;
    let o = &run.outcome;
    let window = o
        .window_s
        .zip(o.window_estimated)
        .zip(o.window_true)
        .map(|((w, est), tru)| (w[0], w[1], est, tru));
    let split = |w: &[f64; 6]| ([w[0], w[1], w[2]], [w[3], w[4], w[5]]);
    GraspSummary {
        object: setup.object.name.clone(),
        scene_note: setup.object.description.clone(),
        seed: setup.seed,
        rate_hz: setup.sim.control_rate_hz,
        success: m.success,
        final_status: run.final_status.clone(),
        contact_time_s: run.trace.contact_time(),
        contact_time_true_s: m.time_to_first_contact,
        closing_time_s: run.trace.closing_time(),
        grasp_time_s: m.time_to_grasp,
        regulation_window_s: window.map(|w| [w.0, w.1]),
        final_force_n: window.map(|w| split(&w.2).0),
        final_torque_nm: window.map(|w| split(&w.2).1),
        final_force_true_n: window.map(|w| split(&w.3).0),
        final_torque_true_nm: window.map(|w| split(&w.3).1),
        estimate_error_rms_n: run.trace.force_estimate_rms(),
        peak_force_n: m.peak_contact_force,
        max_lift_m: m.max_lift,
        duration_s: m.duration,
        closing_rule: crate::bench::rule_name(setup.params.closing.rule).to_string(),
        true_contact_time_s: o.true_contact_time_s,
        detection_latency_s: o.detection_latency_s,
        false_contact: o.false_contact,
        false_contact_on_fixture: o.false_contact_on_fixture,
        unfelt_contact: o.unfelt_contact,
        true_force_at_detection_n: o.true_force_at_detection_n,
        closing_on_air: o.closing_on_air,
        tactile_success: o.tactile_success,
        settled_window_s: o.settled_window_s,
        regulation_timed_out: o.regulation_timed_out,
        closing_after_contact_s: o.closing_after_contact_s,
        mass_estimate_kg: o.mass_estimate_kg,
        mass_true_kg: o.mass_true_kg,
        deadband: setup.params.estimator.deadband(),
    }
}
