//! One grasp episode with the tactile controller in the simulation, traced, graded and optionally recorded.

use std::path::Path;

use tg_calibration::BiasModel;
use tg_controller::{ControllerParams, ControllerState, TactileController};
use tg_kinematics::Robot;
use tg_plant::{Observer, ObserverList, Stop};
use tg_sim::{run_episode_with, EpisodeReport, ObjectSpec, Sim, SimConfig, SimTruth};

use crate::cancel::Cancel;
use crate::error::PipelineError;
use crate::grade::GraspOutcome;
use crate::recording::{RecordedRun, Recording, RunRecorder};
use crate::trace::{GraspTrace, GraspTracer};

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
    /// Simulated time, s, at which the cancellation token (Ctrl-C) ended the episode; `None`
    /// when it ended by itself (success, failure or `max_time`). An interrupted episode's
    /// verdict is not the controller's: it was stopped before it could finish.
    pub interrupted_at_s: Option<f64>,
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
    grasp_observed(setup, model, record, run_info, cancel, &mut [])
}

/// [`grasp_with_run_info`] with more `observers` of every tick (a Python callback, a live
/// plot), which see each tick after the grader, the trace and the recording. An observer's
/// [`tg_plant::Flow::Stop`] ends the episode there.
///
/// # Errors
/// As [`grasp`].
pub fn grasp_observed<B: BiasModel>(
    setup: &GraspSetup,
    model: B,
    record: Option<&Path>,
    run_info: &[(String, String)],
    cancel: &Cancel,
    observers: &mut [&mut dyn Observer<ControllerState, SimTruth>],
) -> Result<GraspRun, PipelineError> {
    // A negative, zero or NaN time limit would end the episode before its first tick (or never)
    // and grade nothing.
    if !(setup.max_time.is_finite() && setup.max_time > 0.0) {
        return Err(PipelineError::Invalid(format!(
            "max_time must be finite and > 0 s, got {} s",
            setup.max_time
        )));
    }
    let mut sim = Sim::with_object(setup.sim.clone(), setup.object.clone())?;
    sim.reset(setup.seed)?;
    let mut controller = TactileController::new(
        Robot::mico(),
        model,
        setup.params.clone(),
        setup.sim.control_rate_hz as f64,
    )?;
    let mut recording = match record {
        Some(path) => Some(Recording::new(RunRecorder::create(
            path,
            &setup.recorded_run(),
            run_info,
        )?)),
        None => None,
    };
    let object_start_z = sim
        .start()
        .object_pose
        .map_or(0.0, |p| p.translation.vector.z);
    let mut tracer = GraspTracer::new(object_start_z);
    // Whether the token, not the episode's own end, stopped it.
    let stopped_by_cancel = std::cell::Cell::new(false);
    let cancelled = || {
        let c = cancel.is_cancelled();
        stopped_by_cancel.set(c);
        c
    };
    let report = run_episode_with(
        &mut sim,
        &mut controller,
        &mut [&mut tracer, &mut recording, &mut ObserverList(observers)],
        &Stop::at(setup.max_time).or_when(&cancelled),
    )?;
    let recorder = recording.map(Recording::finish).transpose()?;
    let trace = tracer.into_trace();
    let final_status = controller.state().status.to_string();
    let outcome = GraspOutcome::grade(
        &report,
        &trace,
        controller.state(),
        Some(setup.object.mass),
        &setup.params,
    );
    let recording = match recorder {
        Some(mut rec) => {
            rec.event_final(&report, &final_status)?;
            Some(rec.finish()?)
        }
        None => None,
    };
    let interrupted_at_s = stopped_by_cancel.get().then_some(report.metrics.duration);
    Ok(GraspRun {
        report,
        trace,
        final_status,
        recording,
        outcome,
        interrupted_at_s,
    })
}
