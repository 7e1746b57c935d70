//! One grasp episode with the tactile controller in the simulation, traced, graded and optionally recorded.

use std::cell::Cell;
use std::path::Path;
use std::rc::Rc;

use tg_calibration::BiasModel;
use tg_controller::{ControllerParams, TactileController};
use tg_kinematics::Robot;
use tg_sim::{
    run_episode_with, EpisodeReport, GroundTruth, JointCommand, ObjectSpec, Observation, Policy,
    Sim, SimConfig,
};

use crate::cancel::Cancel;
use crate::error::PipelineError;
use crate::grade::GraspOutcome;
use crate::policy::ControllerPolicy;
use crate::recording::{RecordedRun, RunRecorder};
use crate::trace::GraspTrace;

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
