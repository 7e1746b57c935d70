//! Collecting free-motion data for calibration in the simulation.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use tg_calibration::FreeMotionDataset;
use tg_kinematics::Robot;
use tg_recorder::{JointStatesSample, JointTorquesSample, JointVector, Recorder, RecorderOptions};
use tg_sim::{
    collect_free_motion_streamed, collect_free_motion_until, ExcitationPlan, FreeMotionLog,
    ObjectSet, ObjectSpec, SimConfig,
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

/// Refuses an arm the simulation cannot collect on: it models the bundled Kinova Mico only (its
/// multibody, gripper, 6-joint commands and sensor model are the Mico's), so `robot` must be the
/// Mico's chain ([`tg_calibration::same_robot`], gravity aside).
///
/// # Errors
/// [`PipelineError::Invalid`] naming the arm and saying what to do instead.
pub fn check_simulated_arm(robot: &Robot) -> Result<(), PipelineError> {
    let mico = Robot::mico();
    if tg_calibration::same_robot(&mico, robot) {
        return Ok(());
    }
    Err(PipelineError::Invalid(format!(
        "the simulation models only the bundled Kinova Mico ({} joints, '{}' -> '{}'), not \
         the arm '{}' ({} joints, '{}' -> '{}'): collect cannot simulate it. Record free \
         motion on that arm and give it to `train --data LOG --urdf ... --tip ...`",
        mico.dof(),
        mico.base_link(),
        mico.tip_link(),
        robot.name(),
        robot.dof(),
        robot.base_link(),
        robot.tip_link()
    )))
}

/// The calibration data set of a simulation log, with the Mico's joint names.
///
/// # Errors
/// An inconsistent log.
pub fn dataset_from_log(log: &FreeMotionLog) -> Result<FreeMotionDataset, PipelineError> {
    mico_dataset(
        log.t.clone(),
        log.q.clone(),
        log.qd.clone(),
        log.tau_measured.clone(),
    )
}

/// [`dataset_from_log`] that takes the log's columns instead of copying them: a long
/// collection then holds one copy of its samples, not two (an 1800 s collection's log is
/// 360 MB, its data set 274 MB more).
///
/// # Errors
/// An inconsistent log.
pub fn dataset_from_log_owned(log: FreeMotionLog) -> Result<FreeMotionDataset, PipelineError> {
    mico_dataset(log.t, log.q, log.qd, log.tau_measured)
}

fn mico_dataset(
    t: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    tau: Vec<f64>,
) -> Result<FreeMotionDataset, PipelineError> {
    let names = Robot::mico()
        .joints()
        .iter()
        .map(|j| j.name.clone())
        .collect();
    Ok(FreeMotionDataset::from_columns(6, t, q, qd, tau)?.with_joint_names(names)?)
}

/// The file format of a collection written as it runs ([`collect_to_file`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CollectFormat {
    /// `t,q1..q6,qd1..qd6,tau1..tau6` (measured torques), SI units: what
    /// [`FreeMotionDataset::save_csv`] writes, byte for byte.
    Csv,
    /// A recording with `/joint_states` (q, qd, measured torque) and `/joint_torques` (measured
    /// and true transmitted torques), which `train --data` reads and Foxglove opens.
    Mcap,
}

impl CollectFormat {
    /// The format `path` names by its extension (`.csv` or `.mcap`).
    ///
    /// # Errors
    /// [`PipelineError::Invalid`] for any other extension, naming it.
    pub fn of(path: &Path) -> Result<Self, PipelineError> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("csv") => Ok(Self::Csv),
            Some("mcap") => Ok(Self::Mcap),
            other => Err(PipelineError::Invalid(format!(
                "--out {}: the extension {} is neither .csv nor .mcap; name the file for the \
                 format wanted",
                path.display(),
                other.map_or("(none)".to_string(), |e| format!(".{e}"))
            ))),
        }
    }
}

/// How many samples a collection written by [`collect_to_file`] holds back at most: the most a
/// `kill -9` can lose (0.1 s of motion at 1 kHz, 1 s at 100 Hz). The collection hands its rows
/// over in batches of this many control ticks (`tg_sim::collect_free_motion_streamed`), and
/// both writers pass each batch to the operating system at once (the CSV is flushed; the MCAP
/// recorder writes inline, with no queue, and closes its chunk at the end of each batch), so
/// what a killed process wrote stays on disk.
pub const COLLECT_FLUSH_SAMPLES: usize = 100;

/// The metadata record that an interrupted [`collect_to_file`] adds to its MCAP file: `signal`
/// (`SIGINT`: Ctrl-C, or the cancellation token that Python's Ctrl-C sets), `samples`,
/// `at_sim_time_s` (the last sample's time) and `of_s` (the planned duration). A complete
/// collection has no such record.
pub const INTERRUPTED_METADATA: &str = "interrupted";

/// What [`collect_to_file`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct Collected {
    /// The file.
    pub path: PathBuf,
    /// Samples in it.
    pub samples: usize,
    /// Time of the last sample, s (the motion it holds).
    pub seconds: f64,
    /// Whether the cancellation token stopped the collection before its planned duration (the
    /// file is complete up to the stop, and an MCAP file says so in [`INTERRUPTED_METADATA`]).
    pub interrupted: bool,
    /// Planned duration, s.
    pub planned_s: f64,
    /// The whole log (the truth included) of a collection that completed; `None` when
    /// interrupted.
    pub log: Option<FreeMotionLog>,
}

/// Runs the excitation like [`collect`] and writes each sample to `path` while it runs, so that
/// an interruption keeps what was done: a stop through `cancel` (Ctrl-C) leaves a complete,
/// readable file up to the stop (an MCAP file adds the [`INTERRUPTED_METADATA`] record and its
/// index); a `kill -9` leaves everything but at most the last [`COLLECT_FLUSH_SAMPLES`] samples
/// (a CSV whose last line may be cut, which the CSV reader drops with a warning; an MCAP file
/// without its index, which the reader reads up to the last whole chunk).
///
/// One session, one writer, in time order: the command line's collection is a single
/// recording (the demo's parallel sessions stay in memory, [`collect_sessions`]), so there is
/// no interleaving to order. `run_info` goes into an MCAP file's `run_info` record.
///
/// # Errors
/// Simulation errors (the partial file is removed: it would pass for data), and I/O or
/// recorder errors naming the file. A stop is not an error: see [`Collected::interrupted`].
pub fn collect_to_file(
    config: &SimConfig,
    plan: &ExcitationPlan,
    cancel: &Cancel,
    path: &Path,
    format: CollectFormat,
    run_info: &[(&str, String)],
) -> Result<Collected, PipelineError> {
    let mut writer = SampleWriter::create(path, format, config.control_rate_hz, run_info)?;
    let result = collect_free_motion_streamed(
        config,
        plan,
        &|| cancel.is_cancelled(),
        &mut |log: &FreeMotionLog, rows: Range<usize>| writer.write_rows(log, rows),
    );
    let (samples, seconds) = (writer.samples, writer.last_t);
    let done = |log, interrupted| Collected {
        path: path.to_path_buf(),
        samples,
        seconds,
        interrupted,
        planned_s: plan.duration,
        log,
    };
    match result {
        Ok(log) => {
            writer.finish(None)?;
            Ok(done(Some(log), false))
        }
        Err(PipelineError::Sim(tg_sim::SimError::Cancelled { of_s, .. })) => {
            let mut info = BTreeMap::new();
            info.insert("signal".to_string(), "SIGINT".to_string());
            info.insert("samples".to_string(), samples.to_string());
            info.insert("at_sim_time_s".to_string(), format!("{seconds:.6}"));
            info.insert("of_s".to_string(), of_s.to_string());
            writer.finish(Some(info))?;
            Ok(done(None, true))
        }
        Err(e) => {
            drop(writer);
            let _ = std::fs::remove_file(path);
            Err(e)
        }
    }
}

/// The open file of [`collect_to_file`].
enum Sink {
    Csv(std::io::BufWriter<std::fs::File>),
    Mcap(Box<Recorder>),
}

/// Writes the rows of a collection as they come, in either format.
struct SampleWriter {
    path: PathBuf,
    sink: Sink,
    samples: usize,
    last_t: f64,
    /// A row's CSV text, reused.
    line: String,
}

impl SampleWriter {
    fn create(
        path: &Path,
        format: CollectFormat,
        rate_hz: u32,
        run_info: &[(&str, String)],
    ) -> Result<Self, PipelineError> {
        let sink = match format {
            CollectFormat::Csv => {
                let file = std::fs::File::create(path).map_err(|source| PipelineError::Io {
                    action: "create",
                    path: path.to_path_buf(),
                    source,
                })?;
                let mut w = std::io::BufWriter::new(file);
                writeln!(w, "{}", FreeMotionDataset::csv_header(6)).map_err(|source| {
                    PipelineError::Io {
                        action: "write",
                        path: path.to_path_buf(),
                        source,
                    }
                })?;
                Sink::Csv(w)
            }
            CollectFormat::Mcap => {
                let robot = Robot::mico();
                let names: Vec<String> = robot.joints().iter().map(|j| j.name.clone()).collect();
                // Written inline, a chunk closed at the end of each batch (and at least every
                // 0.1 s of simulated time): no queue of samples that a kill would lose, whatever
                // the simulation's speed.
                let options = RecorderOptions {
                    threaded: false,
                    flush_interval_sim_ns: 100_000_000,
                    ..Default::default()
                };
                let mut builder = Recorder::builder(names)
                    .hand_frame(robot.tip_link())
                    .options(options)
                    .run_info("control_rate_hz", rate_hz.to_string());
                for (k, v) in run_info {
                    builder = builder.run_info(*k, v.clone());
                }
                Sink::Mcap(Box::new(builder.create(path)?))
            }
        };
        Ok(Self {
            path: path.to_path_buf(),
            sink,
            samples: 0,
            last_t: 0.0,
            line: String::new(),
        })
    }

    /// Writes `rows` of `log` and hands them to the operating system.
    fn write_rows(&mut self, log: &FreeMotionLog, rows: Range<usize>) -> Result<(), PipelineError> {
        let n = rows.len();
        match &mut self.sink {
            Sink::Csv(w) => {
                let io = |source| PipelineError::Io {
                    action: "write",
                    path: self.path.clone(),
                    source,
                };
                for k in rows.clone() {
                    // The format of FreeMotionDataset::write_csv (tests/collect_stream.rs
                    // checks the bytes are the same).
                    self.line.clear();
                    let _ = write!(self.line, "{}", log.t[k]);
                    for m in [&log.q, &log.qd, &log.tau_measured] {
                        for v in FreeMotionLog::row(m, k) {
                            let _ = write!(self.line, ",{v}");
                        }
                    }
                    writeln!(w, "{}", self.line).map_err(io)?;
                }
                w.flush().map_err(io)?;
            }
            Sink::Mcap(rec) => {
                let n_joints = 6;
                for k in rows.clone() {
                    let t_ns = tg_recorder::secs_to_ns(log.t[k]);
                    let tau = FreeMotionLog::row(&log.tau_measured, k);
                    rec.record_joint_states(&JointStatesSample::new(
                        t_ns,
                        FreeMotionLog::row(&log.q, k),
                        FreeMotionLog::row(&log.qd, k),
                        tau,
                    )?)?;
                    rec.record_joint_torques(&JointTorquesSample {
                        t_ns,
                        measured: JointVector::from_slice("measured", tau)?,
                        bias: JointVector::unknown(n_joints),
                        interaction: JointVector::unknown(n_joints),
                        true_transmitted: JointVector::from_slice(
                            "true_transmitted",
                            FreeMotionLog::row(&log.tau_true, k),
                        )?,
                        true_external: JointVector::unknown(n_joints),
                    })?;
                }
                // The batch's chunk goes to the file now, not with the next batch.
                rec.flush()?;
            }
        }
        self.samples += n;
        if let Some(k) = rows.last() {
            self.last_t = log.t[k];
        }
        Ok(())
    }

    /// Finishes the file: a last flush (CSV) or the summary and index (MCAP), after the
    /// `interrupted` record when given.
    fn finish(self, interrupted: Option<BTreeMap<String, String>>) -> Result<(), PipelineError> {
        match self.sink {
            Sink::Csv(mut w) => w.flush().map_err(|source| PipelineError::Io {
                action: "write",
                path: self.path.clone(),
                source,
            }),
            Sink::Mcap(mut rec) => {
                if let Some(info) = interrupted {
                    rec.add_metadata(INTERRUPTED_METADATA, info)?;
                }
                rec.finish()?;
                Ok(())
            }
        }
    }
}
