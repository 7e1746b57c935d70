//! The run pipeline: collect free-motion data in the simulation, train and evaluate the bias
//! models, grasp with the tactile controller (optionally recording), and benchmark over object
//! sets. Every step is a plain function of data, so the command line, the tests and the Python
//! module share it.

use std::cell::Cell;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use rayon::prelude::*;
use serde::Serialize;
use tg_calibration::{
    evaluate, train, AnyBiasModel, BiasKind, BiasModel, EpochReport, Evaluation, FreeMotionDataset,
    TrainConfig, TrainReport,
};
use tg_controller::{
    ClosingRule, ControllerParams, ControllerState, TactileController, ZRotationLaw,
};
use tg_kinematics::Robot;
use tg_sim::{
    collect_free_motion_until, run_episode_with, EpisodeReport, ExcitationPlan, FreeMotionLog,
    GroundTruth, JointCommand, ObjectSet, ObjectSpec, Observation, Policy, Sim, SimConfig,
};

use crate::cancel::Cancel;
use crate::oracle::Calibration;
use crate::policy::ControllerPolicy;
use crate::recording::{RecordedRun, RecordingError, RunRecorder};

/// Everything that can stop a run, each naming what it was working on.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// A file could not be read or written.
    #[error("{action} {path}: {source}")]
    Io {
        /// What was being done ("create", "write", ...).
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// Robot model.
    #[error(transparent)]
    Kinematics(#[from] tg_kinematics::KinematicsError),
    /// Data set, training or model file.
    #[error(transparent)]
    Calibration(#[from] tg_calibration::CalibrationError),
    /// Controller parameters.
    #[error(transparent)]
    Controller(#[from] tg_controller::ControllerError),
    /// Simulation, object file.
    #[error(transparent)]
    Sim(#[from] tg_sim::SimError),
    /// Recording.
    #[error(transparent)]
    Recorder(#[from] tg_recorder::RecorderError),
    /// The run was cancelled ([`Cancel`]) before it ended.
    #[error("interrupted: the run was cancelled before it ended")]
    Cancelled,
    /// An argument combination that cannot work.
    #[error("{0}")]
    Invalid(String),
}

impl From<RecordingError> for PipelineError {
    fn from(e: RecordingError) -> Self {
        match e {
            RecordingError::Recorder(e) => PipelineError::Recorder(e),
            RecordingError::Kinematics(e) => PipelineError::Kinematics(e),
        }
    }
}

/// Free-motion data for calibration: the simulation's excitation routine, turned into the
/// calibration crate's data set (measured torques only; the truth stays in the log). `cancel`
/// ends it within 0.1 s of simulated time.
///
/// # Errors
/// Simulation or data set errors; [`PipelineError::Cancelled`] when `cancel` fired.
pub fn collect(
    config: &SimConfig,
    plan: &ExcitationPlan,
    cancel: &Cancel,
) -> Result<(FreeMotionDataset, FreeMotionLog), PipelineError> {
    let log =
        collect_free_motion_until(config, plan, &|| cancel.is_cancelled()).map_err(
            |e| match e {
                tg_sim::SimError::Cancelled { .. } => PipelineError::Cancelled,
                other => PipelineError::Sim(other),
            },
        )?;
    let dataset = dataset_from_log(&log)?;
    Ok((dataset, log))
}

/// How many recording sessions the demo and the benchmark collect their calibration data in
/// ([`collect_sessions`]).
pub const CALIBRATION_SESSIONS: usize = 4;

/// How long each of the demo's and the benchmark's [`CALIBRATION_SESSIONS`] records, s: long
/// enough for the covering plan of `bench.toml` to run most of its tour (`tests/coverage.rs`),
/// and 2.5 drift time constants, so that a session's mean drift is smaller than at 120 s.
pub const CALIBRATION_SESSION_SECONDS: f64 = 300.0;

/// The most samples [`collect_sessions`] keeps: 120 000, what one 120 s recording at 1 kHz
/// has. Longer recordings are thinned to it, so that training time does not grow with them.
pub const CALIBRATION_SAMPLES: usize = 120_000;

/// Free-motion data from `sessions` recordings of `plan` (seeds `plan.seed`, `plan.seed + 1`,
/// ...), each keeping every n-th sample (n at least `sessions`, and enough that the data set
/// holds at most [`CALIBRATION_SAMPLES`]), session k from its k-th sample on. The recordings
/// run in parallel.
///
/// A joint torque sensor's offset drifts, and differs from one session to the next (the
/// simulation draws each episode's drift afresh). A calibration fitted to one recording learns
/// that recording's drift as part of its offsets and carries it into every later episode, on
/// top of the episode's own drift: measured on the benchmark's backstop and large-can scenes
/// without a tare, that made every learned model feel a contact before the touch. Several
/// sessions average the drift out of the offsets (its error falls as 1/sqrt(sessions)). The
/// sessions are laid end to end in time with a 1 s gap, so that nothing differentiates across
/// them ([`FreeMotionDataset::without_inertia`]).
///
/// # Errors
/// Simulation or data set errors; `sessions = 0`.
pub fn collect_sessions(
    config: &SimConfig,
    plan: &ExcitationPlan,
    sessions: usize,
    cancel: &Cancel,
) -> Result<FreeMotionDataset, PipelineError> {
    if sessions == 0 {
        return Err(PipelineError::Invalid(
            "at least one recording session is needed".into(),
        ));
    }
    let parts: Vec<FreeMotionDataset> = (0..sessions)
        .into_par_iter()
        .map(|k| {
            let session = ExcitationPlan {
                seed: plan.seed.wrapping_add(k as u64),
                ..plan.clone()
            };
            let (data, _) = collect(config, &session, cancel)?;
            let stride = sessions.max((sessions * data.len()).div_ceil(CALIBRATION_SAMPLES));
            let kept: Vec<usize> = (k..data.len()).step_by(stride).collect();
            Ok(data.select(&kept)?)
        })
        .collect::<Result<_, PipelineError>>()?;
    let (mut t, mut q, mut qd, mut tau) = (vec![], vec![], vec![], vec![]);
    let mut offset = 0.0;
    for part in &parts {
        t.extend(part.t().iter().map(|v| v + offset));
        q.extend_from_slice(part.q());
        qd.extend_from_slice(part.qd());
        tau.extend_from_slice(part.tau());
        offset = t.last().copied().unwrap_or(0.0) + 1.0;
    }
    let data = FreeMotionDataset::from_columns(parts[0].dof(), t, q, qd, tau)?;
    Ok(match parts[0].joint_names() {
        Some(names) => data.with_joint_names(names.to_vec())?,
        None => data,
    })
}

/// The free-motion excitation of the demo and the benchmark: sweeps about, and a tour through,
/// the start, contact and lift configurations of every scene of `objects` (four draws of each
/// scene's ranges besides their corners), so that a calibration has seen the configurations
/// the grasps use (`tg_sim::ExcitationPlan::covering`).
///
/// # Errors
/// A scene whose start pose cannot be solved, or a bad duration.
pub fn covering_plan(
    objects: &[ObjectSpec],
    duration: f64,
    seed: u64,
) -> Result<ExcitationPlan, PipelineError> {
    let configs = tg_sim::scene_configurations(objects, 4, seed)?;
    Ok(ExcitationPlan {
        seed,
        ..ExcitationPlan::covering(&configs, duration)?
    })
}

/// The calibration data of the demo and the benchmark: [`CALIBRATION_SESSIONS`] recordings
/// ([`collect_sessions`]) of the excitation that covers every scene of `set`
/// ([`covering_plan`]), `duration` s each.
///
/// # Errors
/// As [`covering_plan`] and [`collect_sessions`].
pub fn collect_covering(
    config: &SimConfig,
    set: &ObjectSet,
    duration: f64,
    seed: u64,
    cancel: &Cancel,
) -> Result<FreeMotionDataset, PipelineError> {
    let objects: Vec<ObjectSpec> = set.entries.iter().map(|e| e.object.clone()).collect();
    let plan = covering_plan(&objects, duration, seed)?;
    collect_sessions(config, &plan, CALIBRATION_SESSIONS, cancel)
}

/// The calibration data set of a simulation log, with the Mico's joint names.
///
/// # Errors
/// An inconsistent log.
pub fn dataset_from_log(log: &FreeMotionLog) -> Result<FreeMotionDataset, PipelineError> {
    let names = Robot::mico()
        .joints()
        .iter()
        .map(|j| j.name.clone())
        .collect();
    Ok(FreeMotionDataset::from_columns(
        6,
        log.t.clone(),
        log.q.clone(),
        log.qd.clone(),
        log.tau_measured.clone(),
    )?
    .with_joint_names(names)?)
}

/// One trained and evaluated bias model.
#[derive(Debug, Clone)]
pub struct CalibrationRun {
    /// The model.
    pub model: AnyBiasModel,
    /// Training figures (none for [`BiasKind::None`]).
    pub train: Option<TrainReport>,
    /// Held-out evaluation.
    pub evaluation: Evaluation,
}

/// Trains each requested kind on `train_set`, evaluates it on `val_set` (without the inertial
/// torque when `cfg.remove_inertia`, as the models were trained: see
/// [`tg_calibration::FreeMotionDataset::without_inertia`]). `progress` sees every epoch of
/// every kind.
///
/// # Errors
/// Training or evaluation errors.
pub fn calibrate(
    kinds: &[BiasKind],
    train_set: &FreeMotionDataset,
    val_set: &FreeMotionDataset,
    cfg: &TrainConfig,
    robot: &Robot,
    progress: &mut dyn FnMut(&EpochReport),
) -> Result<Vec<CalibrationRun>, PipelineError> {
    // The inertia comes out once here, for training and scoring alike, rather than once more
    // inside every `train` call.
    let quasi_static;
    let (fit_set, scored, cfg) = if cfg.remove_inertia {
        quasi_static = (
            train_set.without_inertia(robot)?,
            val_set.without_inertia(robot)?,
            TrainConfig {
                remove_inertia: false,
                ..cfg.clone()
            },
        );
        (&quasi_static.0, &quasi_static.1, &quasi_static.2)
    } else {
        (train_set, val_set, cfg)
    };
    kinds
        .iter()
        .map(|&kind| {
            let (model, report) = if kind == BiasKind::None {
                let raw = evaluate(
                    &tg_calibration::NoBias::new(vec![0.0; train_set.dof()]),
                    train_set,
                    None,
                )?;
                let model = AnyBiasModel::None(tg_calibration::NoBias::new(raw.raw_rmse.clone()));
                (model, None)
            } else {
                let (m, r) = train(kind, fit_set, scored, cfg, Some(robot), &mut |e| {
                    progress(e);
                    ControlFlow::Continue(())
                })?;
                (m, Some(r))
            };
            let evaluation = evaluate(model.as_dyn(), scored, Some(robot))?;
            Ok(CalibrationRun {
                model,
                train: report,
                evaluation,
            })
        })
        .collect()
}

/// How to play one grasp episode.
#[derive(Debug, Clone)]
pub struct GraspSetup {
    /// The object scene.
    pub object: ObjectSpec,
    /// Seed of the start pose and the sensor noise.
    pub seed: u64,
    /// Simulation settings (control rate, sensor bias model, ...).
    pub sim: SimConfig,
    /// Controller parameters.
    pub params: ControllerParams,
    /// Longest episode, s of simulated time.
    pub max_time: f64,
}

impl GraspSetup {
    /// The defaults: seed 0, the default simulation (1 kHz), the default parameters, 60 s.
    pub fn new(object: ObjectSpec) -> Self {
        GraspSetup {
            object,
            seed: 0,
            sim: SimConfig::default(),
            params: ControllerParams::default(),
            max_time: 60.0,
        }
    }

    /// What a recording of this episode says about it.
    pub fn recorded_run(&self) -> RecordedRun<'_> {
        RecordedRun {
            object: &self.object,
            seed: self.seed,
            sim: &self.sim,
            params: &self.params,
        }
    }
}

/// Per-tick record of an episode, at the control rate: what the controller estimated beside
/// what the simulation knows.
#[derive(Debug, Clone, Default, Serialize)]
pub struct GraspTrace {
    /// Time, s.
    pub t: Vec<f64>,
    /// Estimated hand wrench [f; tau] (hand frame, reaction on the hand), N and N m.
    pub wrench_estimated: Vec<[f64; 6]>,
    /// The same before the threshold filter (low-passed only): what the regulated rule and the
    /// force limits watch, and the honest value of a component the deadband reads as zero.
    pub wrench_filtered: Vec<[f64; 6]>,
    /// Its propagated standard deviation.
    pub wrench_sigma: Vec<[f64; 6]>,
    /// True contact wrench on the hand, same frame and sign.
    pub wrench_true: Vec<[f64; 6]>,
    /// Controller status name.
    pub status: Vec<&'static str>,
    /// Finger target closure.
    pub finger_target: Vec<f64>,
    /// Measured finger closure (mean of both fingers).
    pub finger_closure: Vec<f64>,
    /// Object height of its frame above its start, m (0 without object).
    pub object_rise: Vec<f64>,
    /// Manipulability of the arm.
    pub manipulability: Vec<f64>,
    /// Whether any robot link touched the object at the end of the period (the truth).
    pub contact_true: Vec<bool>,
    /// Whether any robot link touches the table or the backstop (simulation truth).
    pub fixture_true: Vec<bool>,
}

impl GraspTrace {
    /// Index of the first sample at or after `t`.
    pub fn index_at(&self, t: f64) -> usize {
        self.t.partition_point(|x| *x < t)
    }

    /// When the controller first detected contact (status left `approaching`).
    pub fn contact_time(&self) -> Option<f64> {
        self.status
            .iter()
            .position(|s| *s != "approaching")
            .map(|i| self.t[i])
    }

    /// When the finger target first rose (closing started).
    pub fn closing_time(&self) -> Option<f64> {
        self.finger_target
            .iter()
            .position(|f| *f > 1e-3)
            .map(|i| self.t[i])
    }

    /// The paper's "final" regulation values: the mean estimated and true hand wrench over the
    /// last `window` seconds before the fingers started closing (or before the end, when they
    /// never closed), and not before the first contact. `None` without contact.
    pub fn regulation_window(&self, window: f64) -> Option<(f64, f64, [f64; 6], [f64; 6])> {
        let contact = self.contact_time()?;
        let end = self.closing_time().unwrap_or(*self.t.last()?);
        let start = (end - window).max(contact);
        let (i0, i1) = (
            self.index_at(start),
            self.index_at(end).max(self.index_at(start) + 1),
        );
        let i1 = i1.min(self.t.len());
        if i0 >= i1 {
            return None;
        }
        let mean = |rows: &[[f64; 6]]| {
            let mut m = [0.0; 6];
            for r in &rows[i0..i1] {
                for k in 0..6 {
                    m[k] += r[k];
                }
            }
            m.map(|v| v / (i1 - i0) as f64)
        };
        Some((
            start,
            end,
            mean(&self.wrench_estimated),
            mean(&self.wrench_true),
        ))
    }

    /// Whether any of the per-sample `flags` (one of the trace's truth columns) is set in the
    /// `window` s up to and including the sample at `t`.
    pub fn any_before(&self, flags: &[bool], t: f64, window: f64) -> bool {
        flags[self.window_before(t, window, flags.len())]
            .iter()
            .any(|f| *f)
    }

    /// The largest |f| (the force part of `rows`, one of the trace's wrench columns) in the
    /// `window` s up to and including the sample at `t`, N (0 with no sample).
    pub fn max_force_before(&self, rows: &[[f64; 6]], t: f64, window: f64) -> f64 {
        rows[self.window_before(t, window, rows.len())]
            .iter()
            .map(force_norm)
            .fold(0.0, f64::max)
    }

    /// The samples of the `window` s up to and including the one at `t`, within a column of
    /// `len` samples.
    fn window_before(&self, t: f64, window: f64, len: usize) -> std::ops::Range<usize> {
        let i1 = (self.index_at(t) + 1).min(len);
        let i0 = self.index_at(t - window).min(i1);
        i0..i1
    }

    /// The mean of `rows` over the samples with `start <= t <= end`; `None` if there are none.
    pub fn mean_between(&self, rows: &[[f64; 6]], start: f64, end: f64) -> Option<[f64; 6]> {
        let i0 = self.index_at(start);
        let i1 = self.t.partition_point(|x| *x <= end).min(rows.len());
        if i0 >= i1 {
            return None;
        }
        let mut m = [0.0; 6];
        for r in &rows[i0..i1] {
            for k in 0..6 {
                m[k] += r[k];
            }
        }
        Some(m.map(|v| v / (i1 - i0) as f64))
    }

    /// RMS of |f_estimated - f_true| (force part, N) from the detected contact to the end.
    pub fn force_estimate_rms(&self) -> Option<f64> {
        self.force_estimate_rms_since(self.contact_time())
    }

    /// RMS of |f_estimated - f_true| (force part, N) from `start` to the end.
    pub fn force_estimate_rms_since(&self, start: Option<f64>) -> Option<f64> {
        let i0 = self.index_at(start?);
        let n = self.t.len() - i0;
        if n == 0 {
            return None;
        }
        let sum: f64 = (i0..self.t.len())
            .map(|i| {
                (0..3)
                    .map(|k| (self.wrench_estimated[i][k] - self.wrench_true[i][k]).powi(2))
                    .sum::<f64>()
            })
            .sum();
        Some((sum / n as f64).sqrt())
    }
}

/// |f| of a traced wrench `[f; tau]`, N.
fn force_norm(w: &[f64; 6]) -> f64 {
    w[..3].iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// The outcome of [`grasp`].
#[derive(Debug, Clone)]
pub struct GraspRun {
    /// The simulation's verdict and metrics.
    pub report: EpisodeReport,
    /// Per-tick trace.
    pub trace: GraspTrace,
    /// The controller's last status.
    pub final_status: String,
    /// Recording statistics, when recorded.
    pub recording: Option<tg_recorder::RecordingStats>,
    /// What the controller felt and did, graded against the simulation's truth.
    pub outcome: GraspOutcome,
}

/// A detected contact counts as false when it comes more than this before the true first
/// contact (or with no true contact at all), s: two 100 Hz periods, so a detection in the
/// period of the touch is never false.
pub const FALSE_CONTACT_TOLERANCE: f64 = 0.02;

/// What the controller's contact detection answers to, s before it: the detection's hold time
/// and the low-pass's lag, with margin. A false contact counts as a collision with a fixture
/// when a robot link touched the table or the backstop in this window; a detection after the
/// touch counts as felt when the true force in this window was there to feel
/// ([`UNFELT_FORCE_FRACTION`]).
pub const DETECTION_WINDOW: f64 = 0.2;

/// A detection after the true contact is "unfelt" when the true contact force on the hand
/// stayed below this fraction of `closing.contact_force` throughout the [`DETECTION_WINDOW`]
/// before it: more than half of what the estimator reported was its own error. A light object
/// pushed across the table (0.07 N of friction for the empty can) is touched but cannot be
/// felt; a detection there is the estimate swinging while the hand happens to touch.
pub const UNFELT_FORCE_FRACTION: f64 = 0.5;

/// The fingers closed "on air" when no robot link touched the object during this long before
/// the finger target started to grow, s (a bounce off the object is not air).
pub const CLOSING_ON_AIR_WINDOW: f64 = 0.05;

/// One episode graded against the truth: contact detection, closing, the regulation and the
/// weighing. Times are seconds since the reset.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct GraspOutcome {
    /// The simulation's verdict: lifted 5 cm and held 2 s.
    pub success: bool,
    /// `success`, and the contact was real and felt, and the fingers closed on the object: the
    /// headline. A success that began with a false or an unfelt contact is luck, not touch.
    pub tactile_success: bool,
    /// First robot-object contact in the simulation.
    pub true_contact_time_s: Option<f64>,
    /// The controller's contact detection.
    pub detected_contact_time_s: Option<f64>,
    /// detected - true, when both happened and the detection is not false.
    pub detection_latency_s: Option<f64>,
    /// Detected while nothing touched: more than [`FALSE_CONTACT_TOLERANCE`] before the true
    /// contact, or with no true contact at all.
    pub false_contact: bool,
    /// A false contact while a robot link touched the table or the backstop (within
    /// [`DETECTION_WINDOW`] before the detection): the estimator felt a real force, on
    /// the wrong thing, not a phantom of its calibration.
    pub false_contact_on_fixture: bool,
    /// The largest true contact force on the hand, |f| in N, in the [`DETECTION_WINDOW`]
    /// before the detected contact: what there was to feel.
    pub true_force_at_detection_n: Option<f64>,
    /// Detected after the touch (not a false contact), but the true force in the
    /// [`DETECTION_WINDOW`] before stayed below [`UNFELT_FORCE_FRACTION`] of
    /// `closing.contact_force`: the estimate's error crossed the threshold while the hand
    /// touched too lightly to feel. Not a tactile success, whatever follows.
    pub unfelt_contact: bool,
    /// The controller refused a contact it sensed before the hand had moved
    /// `closing.contact_min_travel` (failed: sensed at start): the estimate was off at rest.
    /// Not a detection (nothing was approached or closed on), not a success either.
    pub refused_at_start: bool,
    /// When the finger target started to grow.
    pub closing_time_s: Option<f64>,
    /// closing - detected contact.
    pub closing_after_contact_s: Option<f64>,
    /// The fingers started closing with no robot-object contact in the last
    /// [`CLOSING_ON_AIR_WINDOW`].
    pub closing_on_air: bool,
    /// The regulated rule's settled window `[start, end]` that released the fingers.
    pub settled_window_s: Option<[f64; 2]>,
    /// The regulated rule closed on its timeout.
    pub regulation_timed_out: bool,
    /// The window before closing: the regulated rule's settled window, or the last second
    /// before closing and after contact for the other rules, s.
    pub window_s: Option<[f64; 2]>,
    /// Mean estimated hand wrench over that window (low-passed, before the threshold
    /// filter), hand frame.
    pub window_estimated: Option<[f64; 6]>,
    /// Mean true contact wrench on the hand over the same window.
    pub window_true: Option<[f64; 6]>,
    /// RMS |f_estimated - f_true| from the true contact on, N.
    pub force_estimate_rms_n: Option<f64>,
    /// The controller's estimate of the held object's mass, kg.
    pub mass_estimate_kg: Option<f64>,
    /// The object's true mass, kg.
    pub mass_true_kg: Option<f64>,
    /// The true contact force on the hand exceeded `safety.force_limit` at some physics step
    /// (1 kHz), whatever the estimator reported.
    pub force_limit_exceeded: bool,
    /// ... at a control sample where the estimate (low-passed |f|, what the limit watches) was
    /// at or below the limit: the safety stop could not have tripped. An unsafe run the
    /// controller did not see.
    pub force_limit_unseen: bool,
}

impl GraspOutcome {
    /// Grades an episode: its report, its trace and the controller's last state, against the
    /// parameters it ran with (the contact threshold and the force limit).
    pub fn grade(
        report: &EpisodeReport,
        trace: &GraspTrace,
        state: &ControllerState,
        mass_true_kg: Option<f64>,
        params: &ControllerParams,
    ) -> Self {
        let force_limit = params.safety.force_limit;
        let truth = report.metrics.time_to_first_contact;
        let detected = state.t_contact;
        let false_contact = match (detected, truth) {
            (Some(d), Some(t)) => d < t - FALSE_CONTACT_TOLERANCE,
            (Some(_), None) => true,
            (None, _) => false,
        };
        let detection_latency_s = match (detected, truth) {
            (Some(d), Some(t)) if !false_contact => Some(d - t),
            _ => None,
        };
        let false_contact_on_fixture = false_contact
            && detected.is_some_and(|d| trace.any_before(&trace.fixture_true, d, DETECTION_WINDOW));
        let true_force_at_detection_n =
            detected.map(|d| trace.max_force_before(&trace.wrench_true, d, DETECTION_WINDOW));
        let unfelt_contact = !false_contact
            && true_force_at_detection_n
                .is_some_and(|f| f < UNFELT_FORCE_FRACTION * params.closing.contact_force);
        let closing = state.t_closing;
        let closing_on_air = closing
            .is_some_and(|tc| !trace.any_before(&trace.contact_true, tc, CLOSING_ON_AIR_WINDOW));
        let window = match state.settled_window {
            Some((a, b)) => Some((a, b)),
            None => trace.regulation_window(1.0).map(|(a, b, _, _)| (a, b)),
        };
        let (window_estimated, window_true) = match window {
            Some((a, b)) => (
                trace.mean_between(&trace.wrench_filtered, a, b),
                trace.mean_between(&trace.wrench_true, a, b),
            ),
            None => (None, None),
        };
        let success = report.metrics.success;
        GraspOutcome {
            success,
            tactile_success: success && !false_contact && !unfelt_contact && !closing_on_air,
            true_contact_time_s: truth,
            detected_contact_time_s: detected,
            detection_latency_s,
            false_contact,
            false_contact_on_fixture,
            true_force_at_detection_n,
            unfelt_contact,
            refused_at_start: state.status.is_refused_at_start(),
            closing_time_s: closing,
            closing_after_contact_s: closing.zip(detected).map(|(c, d)| c - d),
            closing_on_air,
            settled_window_s: state.settled_window.map(|(a, b)| [a, b]),
            regulation_timed_out: state.regulation_timed_out,
            window_s: window.map(|(a, b)| [a, b]),
            window_estimated,
            window_true,
            force_estimate_rms_n: trace.force_estimate_rms_since(truth),
            mass_estimate_kg: state.mass_estimate,
            mass_true_kg,
            force_limit_exceeded: report.metrics.peak_contact_force > force_limit,
            force_limit_unseen: trace.wrench_true.iter().zip(&trace.wrench_filtered).any(
                |(truth, estimate)| {
                    force_norm(truth) > force_limit && force_norm(estimate) <= force_limit
                },
            ),
        }
    }

    /// |estimated - true| mass, g.
    pub fn mass_error_g(&self) -> Option<f64> {
        self.mass_estimate_kg
            .zip(self.mass_true_kg)
            .map(|(e, t)| 1000.0 * (e - t).abs())
    }
}

/// Wraps the controller policy to trace every tick and hand it to the recorder. The ground
/// truth of the observation being acted on arrives through `truth`, set after each step.
struct TracingPolicy<B: BiasModel> {
    inner: ControllerPolicy<B>,
    truth: Rc<Cell<GroundTruth>>,
    object_start_z: f64,
    trace: GraspTrace,
    recorder: Option<RunRecorder>,
    record_error: Option<PipelineError>,
    cancel: Cancel,
}

impl<B: BiasModel> Policy for TracingPolicy<B> {
    fn act(&mut self, obs: &Observation, cmd: &mut JointCommand) {
        self.inner.act(obs, cmd);
        let truth = self.truth.get();
        let state = self.inner.state();
        let t = &mut self.trace;
        t.t.push(obs.t);
        t.wrench_estimated.push(to_array(&state.wrench.hand));
        t.wrench_filtered
            .push(to_array(&state.wrench.hand_filtered));
        t.wrench_sigma.push(to_array(&state.wrench.sigma_hand));
        t.wrench_true.push(to_array(&truth.contact_wrench_hand));
        t.status.push(state.status.name());
        t.finger_target.push(state.finger_target);
        t.finger_closure
            .push(0.5 * (obs.finger_closure[0] + obs.finger_closure[1]));
        t.object_rise.push(
            truth
                .object_pose
                .map_or(0.0, |p| p.translation.vector.z - self.object_start_z),
        );
        t.manipulability
            .push(state.wrench.conditioning.manipulability);
        t.contact_true.push(truth.contacts.robot_object);
        t.fixture_true.push(truth.contacts.robot_fixture);
        if let Some(rec) = self.recorder.as_mut() {
            if let Err(e) = rec.record(obs, &truth, state, self.inner.command()) {
                // Keep the episode running; the error is reported at the end.
                self.record_error.get_or_insert(e.into());
                self.recorder = None;
            }
        }
    }

    fn done(&self) -> bool {
        self.inner.done() || self.cancel.is_cancelled()
    }
}

fn to_array(v: &nalgebra::Vector6<f64>) -> [f64; 6] {
    [v[0], v[1], v[2], v[3], v[4], v[5]]
}

/// Plays one grasp episode with the tactile controller and `model` as its calibration, and
/// records it to `record` (MCAP) if given.
///
/// # Errors
/// Simulation, controller or recording errors.
pub fn grasp<B: BiasModel>(
    setup: &GraspSetup,
    model: B,
    record: Option<&Path>,
) -> Result<GraspRun, PipelineError> {
    grasp_with_run_info(setup, model, record, &[], &Cancel::new())
}

/// [`grasp`] with extra `run_info` metadata for the recording (calibration identity, ...), and
/// a `cancel` token: once cancelled, the episode ends at its next control period and the run
/// returns what was played (the recording finished properly).
///
/// # Errors
/// As [`grasp`].
pub fn grasp_with_run_info<B: BiasModel>(
    setup: &GraspSetup,
    model: B,
    record: Option<&Path>,
    run_info: &[(String, String)],
    cancel: &Cancel,
) -> Result<GraspRun, PipelineError> {
    let mut sim = Sim::with_object(setup.sim.clone(), setup.object.clone())?;
    sim.reset(setup.seed)?;
    let controller = TactileController::new(
        Robot::mico(),
        model,
        setup.params.clone(),
        setup.sim.control_rate_hz as f64,
    )?;
    let recorder = match record {
        Some(path) => Some(RunRecorder::create(path, &setup.recorded_run(), run_info)?),
        None => None,
    };
    let truth = Rc::new(Cell::new(*sim.ground_truth()));
    let object_start_z = sim
        .start()
        .object_pose
        .map_or(0.0, |p| p.translation.vector.z);
    let mut policy = TracingPolicy {
        inner: ControllerPolicy::new(controller),
        truth: truth.clone(),
        object_start_z,
        trace: GraspTrace::default(),
        recorder,
        record_error: None,
        cancel: cancel.clone(),
    };
    let report = run_episode_with(&mut sim, &mut policy, setup.max_time, |sim| {
        truth.set(*sim.ground_truth())
    })?;
    if let Some(e) = policy.record_error.take() {
        return Err(e);
    }
    let final_status = policy.inner.state().status.to_string();
    let outcome = GraspOutcome::grade(
        &report,
        &policy.trace,
        policy.inner.state(),
        Some(setup.object.mass),
        &setup.params,
    );
    let recording = match policy.recorder.take() {
        Some(mut rec) => {
            rec.event_final(&report, &final_status)?;
            Some(rec.finish()?)
        }
        None => None,
    };
    Ok(GraspRun {
        report,
        trace: policy.trace,
        final_status,
        recording,
        outcome,
    })
}

/// The conditions a grasp starts under. A real arm does not start 3 cm from the object with a
/// fresh tare: it comes from a pre-grasp pose, its tare ages, and the paper uses none.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Condition {
    /// The scene's own start (palm 2.5-3.5 cm from the object for most scenes) with the
    /// parameters' tare of the free-space joint torques there.
    Near,
    /// The paper's setup: the same start, and the estimator zeroes nothing (no tare, no zero
    /// tracking: `estimator.tare_time = 0`, `estimator.zero_tracking_time = 0`).
    NoTare,
    /// From a pre-grasp pose [`FAR_EXTRA_GAP`] farther out, tared there before the arm moves:
    /// a ~20 s approach over which the arm's configuration changes and the sensors drift (what
    /// the parameters' zero tracking follows, when it is on).
    Far,
}

/// How much farther out the [`Condition::Far`] approach starts, m.
pub const FAR_EXTRA_GAP: f64 = 0.09;

impl Condition {
    /// Every condition, in the tables' order.
    pub const ALL: [Condition; 3] = [Condition::Near, Condition::NoTare, Condition::Far];

    /// The stable name: "near", "no-tare", "far".
    pub fn name(self) -> &'static str {
        match self {
            Condition::Near => "near",
            Condition::NoTare => "no-tare",
            Condition::Far => "far",
        }
    }

    /// The scene and parameters of this condition, from the scene's own.
    pub fn apply(self, object: &mut ObjectSpec, params: &mut ControllerParams) {
        match self {
            Condition::Near => {}
            Condition::NoTare => {
                params.estimator.tare_time = 0.0;
                params.estimator.zero_tracking_time = 0.0;
            }
            Condition::Far => {
                object.approach.gap.lo += FAR_EXTRA_GAP;
                object.approach.gap.hi += FAR_EXTRA_GAP;
            }
        }
    }
}

impl std::str::FromStr for Condition {
    type Err = PipelineError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Condition::ALL
            .into_iter()
            .find(|c| c.name() == s)
            .ok_or_else(|| {
                PipelineError::Invalid(format!("unknown condition '{s}' (near, no-tare, far)"))
            })
    }
}

/// One benchmark configuration to play over the set.
#[derive(Debug, Clone)]
pub struct BenchCell {
    /// The calibration.
    pub calibration: Calibration,
    /// z-rotation law.
    pub z_law: ZRotationLaw,
    /// Control rate, Hz.
    pub rate_hz: u32,
    /// Closing rule.
    pub rule: ClosingRule,
    /// Start condition.
    pub condition: Condition,
}

impl BenchCell {
    /// "calibration / rule / condition / z law / rate".
    pub fn label(&self) -> String {
        format!(
            "{} / {} / {} / {} / {} Hz",
            self.calibration.name(),
            rule_name(self.rule),
            self.condition.name(),
            z_law_name(self.z_law),
            self.rate_hz
        )
    }
}

/// The closing rule's name as in the parameter files.
pub fn rule_name(rule: ClosingRule) -> &'static str {
    match rule {
        ClosingRule::Latched => "latched",
        ClosingRule::Regulated => "regulated",
        ClosingRule::Convergence => "convergence",
        ClosingRule::Disabled => "disabled",
    }
}

/// The z-rotation law's name as in the parameter files.
pub fn z_law_name(law: ZRotationLaw) -> &'static str {
    match law {
        ZRotationLaw::Corrected => "corrected",
        ZRotationLaw::Published => "published",
    }
}

/// One benchmark episode: which cell, which scene and seed, and its graded outcome.
#[derive(Debug, Clone, Serialize)]
pub struct BenchEpisode {
    /// Index of the cell in the `cells` argument.
    pub cell: usize,
    /// Object scene.
    pub object: String,
    /// "attainable" or "hard".
    pub category: String,
    /// Episode seed.
    pub seed: u64,
    /// The controller's final status.
    pub final_status: String,
    /// The graded outcome.
    pub outcome: GraspOutcome,
}

/// The aggregate of a group of benchmark episodes.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    /// Object scene ("all" for a summary over scenes).
    pub object: String,
    /// "attainable", "hard" or "all".
    pub category: String,
    /// Calibration kind.
    pub calibration: String,
    /// z-rotation law.
    pub z_law: String,
    /// Control rate, Hz.
    pub rate_hz: u32,
    /// Closing rule.
    pub rule: String,
    /// Start condition.
    pub condition: String,
    /// Episodes played.
    pub trials: usize,
    /// Lifted and held (the simulation's verdict).
    pub successes: usize,
    /// Successes that began with a real, felt contact and closed on the object: the headline.
    pub tactile_successes: usize,
    /// Contacts detected before anything touched.
    pub false_contacts: usize,
    /// ... of which while the arm struck the table or the backstop (a real force).
    pub false_contacts_on_fixture: usize,
    /// Contacts detected after the touch with too little true force to feel
    /// ([`GraspOutcome::unfelt_contact`]).
    pub unfelt_contacts: usize,
    /// Episodes the controller refused at the start: it sensed a contact before the hand had
    /// moved (the estimate off at rest). Failures, counted apart from the false contacts.
    pub refused_at_start: usize,
    /// Fingers that started closing with nothing touching.
    pub closings_on_air: usize,
    /// Episodes that ended in a controller fault.
    pub faults: usize,
    /// Median detection latency over the real detections, s.
    pub median_latency_s: Option<f64>,
    /// Median true first-contact time, s.
    pub median_true_contact_s: Option<f64>,
    /// Median closing time after the detected contact, s.
    pub median_closing_after_contact_s: Option<f64>,
    /// Episodes whose regulated rule found a settled window.
    pub settled: usize,
    /// Episodes whose regulated rule closed on its timeout.
    pub timed_out: usize,
    /// Episodes whose window f_z (estimated) is within 5 % of the set force.
    pub fz_estimated_within_5pct: usize,
    /// Episodes whose window f_z (true) is within 10 % of the set force.
    pub fz_true_within_10pct: usize,
    /// Median window f_z, estimated and true, N.
    pub median_window_fz: Option<[f64; 2]>,
    /// Median window |f_x, f_y|, estimated and true, N.
    pub median_window_lateral: Option<[f64; 2]>,
    /// Median window |tau_x, tau_y|, estimated and true, N m.
    pub median_window_tilt: Option<[f64; 2]>,
    /// Median RMS |f_est - f_true| after the true contact, N.
    #[serde(rename = "median_estimate_error_N")]
    pub median_estimate_error_n: Option<f64>,
    /// Median |mass estimate - true mass| over the lifted episodes, g.
    pub median_mass_error_g: Option<f64>,
}

/// The median of `v` (`None` when empty).
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

impl BenchRow {
    /// Aggregates `episodes` (all of one cell) under the given object and category labels.
    pub fn aggregate(
        cell: &BenchCell,
        object: &str,
        category: &str,
        episodes: &[&BenchEpisode],
        set_force: f64,
    ) -> Self {
        let o = |f: &dyn Fn(&GraspOutcome) -> Option<f64>| {
            median(episodes.iter().filter_map(|e| f(&e.outcome)).collect())
        };
        let count = |f: &dyn Fn(&BenchEpisode) -> bool| episodes.iter().filter(|e| f(e)).count();
        let pair = |f: &dyn Fn(&[f64; 6]) -> f64| -> Option<[f64; 2]> {
            let est = o(&|g| g.window_estimated.as_ref().map(f))?;
            let tru = o(&|g| g.window_true.as_ref().map(f))?;
            Some([est, tru])
        };
        let within = |w: &Option<[f64; 6]>, tol: f64| {
            w.is_some_and(|w| (w[2] - set_force).abs() <= tol * set_force.abs())
        };
        BenchRow {
            object: object.to_string(),
            category: category.to_string(),
            calibration: cell.calibration.name().to_string(),
            z_law: z_law_name(cell.z_law).to_string(),
            rate_hz: cell.rate_hz,
            rule: rule_name(cell.rule).to_string(),
            condition: cell.condition.name().to_string(),
            trials: episodes.len(),
            successes: count(&|e| e.outcome.success),
            tactile_successes: count(&|e| e.outcome.tactile_success),
            false_contacts: count(&|e| e.outcome.false_contact),
            false_contacts_on_fixture: count(&|e| e.outcome.false_contact_on_fixture),
            unfelt_contacts: count(&|e| e.outcome.unfelt_contact),
            refused_at_start: count(&|e| e.outcome.refused_at_start),
            closings_on_air: count(&|e| e.outcome.closing_on_air),
            faults: count(&|e| e.final_status.starts_with("fault")),
            median_latency_s: o(&|g| g.detection_latency_s),
            median_true_contact_s: o(&|g| g.true_contact_time_s),
            median_closing_after_contact_s: o(&|g| g.closing_after_contact_s),
            settled: count(&|e| e.outcome.settled_window_s.is_some()),
            timed_out: count(&|e| e.outcome.regulation_timed_out),
            fz_estimated_within_5pct: count(&|e| within(&e.outcome.window_estimated, 0.05)),
            fz_true_within_10pct: count(&|e| within(&e.outcome.window_true, 0.10)),
            median_window_fz: pair(&|w| w[2]),
            median_window_lateral: pair(&|w| w[0].hypot(w[1])),
            median_window_tilt: pair(&|w| w[3].hypot(w[4])),
            median_estimate_error_n: o(&|g| g.force_estimate_rms_n),
            median_mass_error_g: o(&|g| if g.success { g.mass_error_g() } else { None }),
        }
    }
}

/// Plays every episode of `episodes` for every cell, in parallel on all cores. `on_done` is
/// called after each episode (progress bars). Returns every episode's graded outcome, in
/// (cell, episode) order.
///
/// # Errors
/// The first simulation or controller error; [`PipelineError::Cancelled`] once `cancel` is
/// cancelled (the running episodes end at their next control period, no other starts, and no
/// partly played episode is graded).
pub fn bench(
    episodes: &[(&ObjectSpec, u64)],
    cells: &[BenchCell],
    base_sim: &SimConfig,
    base_params: &ControllerParams,
    max_time: f64,
    on_done: &(dyn Fn() + Sync),
    cancel: &Cancel,
) -> Result<Vec<BenchEpisode>, PipelineError> {
    let jobs: Vec<(usize, usize)> = (0..cells.len())
        .flat_map(|c| (0..episodes.len()).map(move |e| (c, e)))
        .collect();
    let results: Vec<Result<BenchEpisode, PipelineError>> = jobs
        .par_iter()
        .map(|&(c, e)| {
            if cancel.is_cancelled() {
                return Err(PipelineError::Cancelled);
            }
            let (object, seed) = episodes[e];
            let played = bench_episode(
                &cells[c],
                c,
                object,
                seed,
                base_sim,
                base_params,
                max_time,
                cancel,
            );
            on_done();
            played
        })
        .collect();
    if cancel.is_cancelled() {
        return Err(PipelineError::Cancelled);
    }
    results.into_iter().collect()
}

/// One episode of [`bench`]: `cell` (its index `c` is recorded) on `object` with `seed`. The
/// Python package's sweeps call this per episode, so their results equal the command line's.
///
/// # Errors
/// A simulation or controller error; [`PipelineError::Cancelled`] if `cancel` was cancelled
/// before the episode ended (a partly played episode is not graded).
pub fn bench_episode(
    cell: &BenchCell,
    c: usize,
    object: &ObjectSpec,
    seed: u64,
    base_sim: &SimConfig,
    base_params: &ControllerParams,
    max_time: f64,
    cancel: &Cancel,
) -> Result<BenchEpisode, PipelineError> {
    let mut params = base_params.clone();
    params.laws.z_rotation = cell.z_law;
    params.closing.rule = cell.rule;
    let mut object = object.clone();
    cell.condition.apply(&mut object, &mut params);
    let setup = GraspSetup {
        object,
        seed,
        sim: SimConfig {
            control_rate_hz: cell.rate_hz,
            ..base_sim.clone()
        },
        params,
        max_time,
    };
    let run = grasp_with_run_info(&setup, cell.calibration.clone(), None, &[], cancel)?;
    if cancel.is_cancelled() {
        return Err(PipelineError::Cancelled);
    }
    Ok(BenchEpisode {
        cell: c,
        object: setup.object.name.clone(),
        category: format!("{:?}", setup.object.category).to_lowercase(),
        seed,
        final_status: run.final_status,
        outcome: run.outcome,
    })
}

/// Aggregates benchmark episodes per (cell, object), in cell order and then object order.
pub fn bench_rows(cells: &[BenchCell], episodes: &[BenchEpisode], set_force: f64) -> Vec<BenchRow> {
    let mut rows = Vec::new();
    for (c, cell) in cells.iter().enumerate() {
        let mut objects: Vec<(&str, &str)> = Vec::new();
        for e in episodes.iter().filter(|e| e.cell == c) {
            if !objects.iter().any(|(o, _)| *o == e.object) {
                objects.push((&e.object, &e.category));
            }
        }
        for (object, category) in objects {
            let group: Vec<&BenchEpisode> = episodes
                .iter()
                .filter(|e| e.cell == c && e.object == object)
                .collect();
            rows.push(BenchRow::aggregate(
                cell, object, category, &group, set_force,
            ));
        }
    }
    rows
}
