//! Collecting free-motion data for calibration in the simulation.

use rayon::prelude::*;
use tg_calibration::FreeMotionDataset;
use tg_kinematics::Robot;
use tg_sim::{
    collect_free_motion_until, ExcitationPlan, FreeMotionLog, ObjectSet, ObjectSpec, SimConfig,
};

use crate::cancel::Cancel;
use crate::error::PipelineError;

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
