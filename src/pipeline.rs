//! The run pipeline: collect free-motion data in the simulation, train and evaluate the bias
//! models, grasp with the tactile controller (optionally recording), and benchmark over object
//! sets. Every step is a plain function of data, so the command line, the tests and the Python
//! module share it.

use std::cell::Cell;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;
use serde::Serialize;
use tg_calibration::{
    evaluate, train, AnyBiasModel, BiasKind, BiasModel, EpochReport, Evaluation, FreeMotionDataset,
    TrainConfig, TrainReport,
};
use tg_controller::{ControllerParams, TactileController, ZRotationLaw};
use tg_kinematics::Robot;
use tg_sim::{
    collect_free_motion, run_episode_with, EpisodeReport, ExcitationPlan, FreeMotionLog,
    GroundTruth, JointCommand, ObjectSpec, Observation, Policy, Sim, SimConfig,
};

use crate::policy::ControllerPolicy;
use crate::recording::RunRecorder;

/// Set by [`request_stop`] (the command line's Ctrl-C handler): running episodes end at their next
/// control period, so their recordings are finished properly.
static STOP_REQUESTED: AtomicBool = AtomicBool::new(false);

/// Asks every running episode to end at its next control period.
pub fn request_stop() {
    STOP_REQUESTED.store(true, Ordering::SeqCst);
}

/// Whether [`request_stop`] was called.
pub fn stop_requested() -> bool {
    STOP_REQUESTED.load(Ordering::SeqCst)
}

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
    /// A figure.
    #[error(transparent)]
    Plot(#[from] crate::plots::PlotError),
    /// An argument combination that cannot work.
    #[error("{0}")]
    Invalid(String),
}

/// Free-motion data for calibration: the simulation's excitation routine, turned into the
/// calibration crate's data set (measured torques only; the truth stays in the log).
///
/// # Errors
/// Simulation or data set errors.
pub fn collect(
    config: &SimConfig,
    plan: &ExcitationPlan,
) -> Result<(FreeMotionDataset, FreeMotionLog), PipelineError> {
    let log = collect_free_motion(config, plan)?;
    let dataset = dataset_from_log(&log)?;
    Ok((dataset, log))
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

/// Trains each requested kind on `train_set`, evaluates it on `val_set`. `progress` sees every
/// epoch of every kind.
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
    kinds
        .iter()
        .map(|&kind| {
            let (mut model, report) = if kind == BiasKind::None {
                let raw = evaluate(
                    &mut tg_calibration::NoBias::new(vec![0.0; train_set.dof()]),
                    train_set,
                    None,
                )?;
                let model = AnyBiasModel::None(tg_calibration::NoBias::new(raw.raw_rmse.clone()));
                (model, None)
            } else {
                let (m, r) = train(kind, train_set, val_set, cfg, Some(robot), &mut |e| {
                    progress(e);
                    ControlFlow::Continue(())
                })?;
                (m, Some(r))
            };
            let evaluation = evaluate(model.as_dyn_mut(), val_set, Some(robot))?;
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
}

/// Per-tick record of an episode, at the control rate: what the controller estimated beside
/// what the simulation knows.
#[derive(Debug, Clone, Default, Serialize)]
pub struct GraspTrace {
    /// Time, s.
    pub t: Vec<f64>,
    /// Estimated hand wrench [f; tau] (hand frame, reaction on the hand), N and N m.
    pub wrench_estimated: Vec<[f64; 6]>,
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

    /// RMS of |f_estimated - f_true| (force part, N) from the first contact to the end.
    pub fn force_estimate_rms(&self) -> Option<f64> {
        let i0 = self.index_at(self.contact_time()?);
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
}

impl<B: BiasModel> Policy for TracingPolicy<B> {
    fn act(&mut self, obs: &Observation, cmd: &mut JointCommand) {
        self.inner.act(obs, cmd);
        let truth = self.truth.get();
        let state = self.inner.state();
        let t = &mut self.trace;
        t.t.push(obs.t);
        t.wrench_estimated.push(to_array(&state.wrench.hand));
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
        if let Some(rec) = self.recorder.as_mut() {
            if let Err(e) = rec.record(obs, &truth, state, self.inner.command()) {
                // Keep the episode running; the error is reported at the end.
                self.record_error.get_or_insert(e);
                self.recorder = None;
            }
        }
    }

    fn done(&self) -> bool {
        self.inner.done() || stop_requested()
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
    grasp_with_run_info(setup, model, record, &[])
}

/// [`grasp`] with extra `run_info` metadata for the recording (calibration identity, ...).
///
/// # Errors
/// As [`grasp`].
pub fn grasp_with_run_info<B: BiasModel>(
    setup: &GraspSetup,
    model: B,
    record: Option<&Path>,
    run_info: &[(String, String)],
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
        Some(path) => Some(RunRecorder::create(path, setup, run_info)?),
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
    };
    let report = run_episode_with(&mut sim, &mut policy, setup.max_time, |sim| {
        truth.set(*sim.ground_truth())
    })?;
    if let Some(e) = policy.record_error.take() {
        return Err(e);
    }
    let final_status = policy.inner.state().status.to_string();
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
    })
}

/// One benchmark cell: a calibration model, a z-rotation law and a control rate over every
/// episode of an object set.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    /// Object scene.
    pub object: String,
    /// "attainable" or "hard".
    pub category: String,
    /// Calibration kind.
    pub calibration: String,
    /// z-rotation law.
    pub z_law: String,
    /// Control rate, Hz.
    pub rate_hz: u32,
    /// Episodes played.
    pub trials: usize,
    /// Successful grasps (lifted and held).
    pub successes: usize,
    /// Mean time to first contact over the episodes that touched, s.
    pub mean_contact_time_s: Option<f64>,
    /// Mean time to grasp over the successes, s.
    pub mean_grasp_time_s: Option<f64>,
    /// Mean RMS |f_est - f_true| after contact, N.
    #[serde(rename = "mean_estimate_error_N")]
    pub mean_estimate_error_n: Option<f64>,
    /// Mean |f_z - (-1/alpha_vz)| of the estimated force in the regulation window, N.
    #[serde(rename = "mean_setpoint_error_N")]
    pub mean_setpoint_error_n: Option<f64>,
    /// Episodes that ended in a controller fault.
    pub faults: usize,
}

/// One benchmark configuration to play over the set.
#[derive(Debug, Clone)]
pub struct BenchCell {
    /// The calibration model.
    pub model: AnyBiasModel,
    /// z-rotation law.
    pub z_law: ZRotationLaw,
    /// Control rate, Hz.
    pub rate_hz: u32,
}

/// Plays every episode of `episodes` for every cell, in parallel on all cores, and aggregates
/// per (object, cell). `on_done` is called after each episode (progress bars).
///
/// # Errors
/// The first simulation or controller error.
pub fn bench(
    episodes: &[(&ObjectSpec, u64)],
    cells: &[BenchCell],
    base_sim: &SimConfig,
    base_params: &ControllerParams,
    max_time: f64,
    on_done: &(dyn Fn() + Sync),
) -> Result<Vec<BenchRow>, PipelineError> {
    let jobs: Vec<(usize, usize)> = (0..cells.len())
        .flat_map(|c| (0..episodes.len()).map(move |e| (c, e)))
        .collect();
    let results: Vec<Result<(usize, usize, GraspRun), PipelineError>> = jobs
        .par_iter()
        .map(|&(c, e)| {
            let cell = &cells[c];
            let (object, seed) = episodes[e];
            let mut params = base_params.clone();
            params.laws.z_rotation = cell.z_law;
            let setup = GraspSetup {
                object: object.clone(),
                seed,
                sim: SimConfig {
                    control_rate_hz: cell.rate_hz,
                    ..base_sim.clone()
                },
                params,
                max_time,
            };
            let run = grasp(&setup, cell.model.clone(), None)?;
            on_done();
            Ok((c, e, run))
        })
        .collect();
    let mut runs = Vec::with_capacity(results.len());
    for r in results {
        runs.push(r?);
    }
    let setpoint = -1.0 / base_params.laws.alpha_vz;
    let mut rows = Vec::new();
    for (c, cell) in cells.iter().enumerate() {
        let mut objects: Vec<&str> = episodes.iter().map(|(o, _)| o.name.as_str()).collect();
        objects.dedup();
        for name in objects {
            let group: Vec<&GraspRun> = runs
                .iter()
                .filter(|(rc, e, _)| *rc == c && episodes[*e].0.name == name)
                .map(|(_, _, run)| run)
                .collect();
            let spec = episodes
                .iter()
                .find(|(o, _)| o.name == name)
                .map(|(o, _)| *o);
            let mean =
                |v: Vec<f64>| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
            rows.push(BenchRow {
                object: name.to_string(),
                category: spec.map_or(String::new(), |s| {
                    format!("{:?}", s.category).to_lowercase()
                }),
                calibration: cell.model.kind().name().to_string(),
                z_law: format!("{:?}", cell.z_law).to_lowercase(),
                rate_hz: cell.rate_hz,
                trials: group.len(),
                successes: group.iter().filter(|r| r.report.metrics.success).count(),
                mean_contact_time_s: mean(
                    group
                        .iter()
                        .filter_map(|r| r.report.metrics.time_to_first_contact)
                        .collect(),
                ),
                mean_grasp_time_s: mean(
                    group
                        .iter()
                        .filter(|r| r.report.metrics.success)
                        .filter_map(|r| r.report.metrics.time_to_grasp)
                        .collect(),
                ),
                mean_estimate_error_n: mean(
                    group
                        .iter()
                        .filter_map(|r| r.trace.force_estimate_rms())
                        .collect(),
                ),
                mean_setpoint_error_n: mean(
                    group
                        .iter()
                        .filter_map(|r| r.trace.regulation_window(1.0))
                        .map(|(_, _, est, _)| (est[2] - setpoint).abs())
                        .collect(),
                ),
                faults: group
                    .iter()
                    .filter(|r| r.final_status.starts_with("fault"))
                    .count(),
            });
        }
    }
    Ok(rows)
}
