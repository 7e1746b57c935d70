//! Offline estimation from a log: the calibration (bias model) and the controller's estimator
//! replayed over a recorded session, giving the hand wrench with its sigma and the contact
//! events, written as an MCAP recording that Foxglove plots and as a CSV.
//!
//! The log is a ROS 2 bag of `sensor_msgs/msg/JointState` (a real Kinova arm's driver) or a
//! recording of this project ([`read_joint_log`]). The estimator is
//! [`tg_controller::TactileEstimator`] with the controller's parameters, run at the log's rate
//! (the median sample interval, which must be plausible for an arm: 10 Hz to 10 kHz): bias model, interaction torque, damped wrench solve, hand
//! frame, low-pass, threshold. Its tare averages the first `estimator.tare_time` seconds of the
//! log, so the log should start with the arm free of contact (the hand reads zero meanwhile).
//! The contact test is the controller's own ([`tg_controller::ContactDetector`]: its evidence
//! threshold, held for `closing.contact_hold_time`): a `contact` event where it is confirmed,
//! `released` where it stops holding.
//!
//! ```no_run
//! use tg_app::estimate::{estimate, read_joint_log};
//! use tg_calibration::AnyBiasModel;
//! use tg_controller::ControllerParams;
//! use tg_kinematics::Robot;
//! let log = read_joint_log("session.mcap".as_ref(), None, tg_ros::TimeSource::Header)?;
//! let model = AnyBiasModel::load_with_robot("model.safetensors", &Robot::mico())?;
//! let run = estimate(&log, model, Robot::mico(), &ControllerParams::default())?;
//! println!("{} contacts", run.events.len());
//! # Ok::<(), tg_app::PipelineError>(())
//! ```

use std::io::Write as _;
use std::path::Path;

use tg_calibration::BiasModel;
use tg_controller::{
    ClosingParams, Command, ContactDetector, ControllerError, ControllerParams, SensorSample,
    TactileEstimator, WrenchReading,
};
use tg_kinematics::Robot;
use tg_plant::{ControlLoop, Flow, Policy, Replay, Stop, Tick};
use tg_recorder::{
    GraspEvent, GraspEventKind, JointStatesSample, JointTorquesSample, JointVector, Recorder,
    WrenchSample,
};
use tg_ros::{JointLog, JointLogOptions, TimeSource};

use crate::error::PipelineError;

/// A change of the contact test's verdict.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactEvent {
    /// Time since the log's first sample, s.
    pub t: f64,
    /// [`GraspEventKind::Contact`] when contact starts, [`GraspEventKind::Released`] when it
    /// ends.
    pub kind: GraspEventKind,
}

/// The estimate over a log, one row per sample.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimateRun {
    /// Time since the first sample, s.
    pub t: Vec<f64>,
    /// Absolute time of the first sample, ns (the log's clock).
    pub start_ns: u64,
    /// Hand wrench `[f; tau]` (hand frame, reaction on the hand, N and N m) as the controller
    /// sees it: tared, low-passed, thresholded. Zero during the tare.
    pub wrench_hand: Vec<[f64; 6]>,
    /// The same before the threshold.
    pub wrench_filtered: Vec<[f64; 6]>,
    /// Standard deviation of each component from the bias model's uncertainty.
    pub sigma_hand: Vec<[f64; 6]>,
    /// Predicted bias torques per sample, row-major, N m.
    pub tau_bias: Vec<f64>,
    /// Interaction torques tau_s - tau_bias per sample, row-major, N m.
    pub tau_int: Vec<f64>,
    /// The contact test per sample.
    pub contact: Vec<bool>,
    /// Where the contact test changes.
    pub events: Vec<ContactEvent>,
    /// The rate the estimator ran at (from the median sample interval), Hz: within
    /// [`tg_ros::joint_log::PLAUSIBLE_RATE_HZ`].
    pub rate_hz: f64,
    /// The hand wrench the tare removed, at the pose of the tare.
    pub tare: [f64; 6],
    /// The zero per joint at the end of the log, N m: the tare, as the zero tracking moved it
    /// until the first contact (what the later samples' external torques had subtracted).
    pub tare_torques: Vec<f64>,
    /// Samples the tare averaged.
    pub tare_samples: usize,
}

/// Controller parameters by bundled set name (`default`, `table1`, ...) or TOML file.
///
/// # Errors
/// An unknown name, an unreadable or invalid file.
pub fn load_params(name_or_file: &str) -> Result<ControllerParams, PipelineError> {
    let path = Path::new(name_or_file);
    if path.extension().is_some_and(|e| e == "toml") || path.exists() {
        Ok(ControllerParams::from_toml_file(path)?)
    } else {
        Ok(ControllerParams::named(name_or_file)?)
    }
}

/// The Mico's joint samples from a log (ROS 2 bag or recording), by the URDF's joint names.
///
/// # Errors
/// The log reader's typed errors (see [`tg_ros::JointLog::from_recording`]).
pub fn read_joint_log(
    path: &Path,
    topic: Option<&str>,
    time: TimeSource,
) -> Result<JointLog, PipelineError> {
    read_joint_log_cancellable(path, topic, time, &crate::Cancel::new())
}

/// [`read_joint_log`] with `cancel` (Ctrl-C) polled while the log is read.
///
/// # Errors
/// As [`read_joint_log`], and
/// [`RecorderError::Cancelled`](tg_recorder::RecorderError::Cancelled) once `cancel` is.
pub fn read_joint_log_cancellable(
    path: &Path,
    topic: Option<&str>,
    time: TimeSource,
    cancel: &crate::Cancel,
) -> Result<JointLog, PipelineError> {
    read_robot_joint_log(path, topic, time, &Robot::mico(), cancel)
}

/// [`read_joint_log_cancellable`] for any arm: the joints of `robot`, by its URDF's joint
/// names, in its chain's order.
///
/// # Errors
/// As [`read_joint_log_cancellable`].
pub fn read_robot_joint_log(
    path: &Path,
    topic: Option<&str>,
    time: TimeSource,
    robot: &Robot,
    cancel: &crate::Cancel,
) -> Result<JointLog, PipelineError> {
    let joints = robot.joints().iter().map(|j| j.name.clone()).collect();
    Ok(JointLog::read_cancellable(
        path,
        &JointLogOptions {
            topic: topic.map(str::to_string),
            time,
            joints,
        },
        &|| cancel.is_cancelled(),
    )?)
}

/// Replays `log` through the controller's estimator with `model` and `params`.
///
/// Before anything runs, the log is checked as `train` checks its data: times strictly
/// increasing at a rate within [`tg_ros::joint_log::PLAUSIBLE_RATE_HZ`] (the rate is the median
/// interval, [`EstimateRun::rate_hz`]), and values a real arm's sensors can give
/// ([`tg_calibration::plausibility::check_joint_samples`]: no effort constant on a joint, the
/// ranges of [`tg_calibration::limits`]).
///
/// # Errors
/// [`PipelineError::Invalid`] for a log whose joints are not the robot's;
/// [`tg_ros::RosError::Stamps`] for fewer than two samples, times that do not increase or an
/// implausible rate, naming the topic and the `--time` option;
/// [`tg_calibration::CalibrationError::Implausible`] for implausible values, naming the joint
/// and what fixes it; the estimator's errors (a model that does not fit the robot, a
/// non-finite prediction).
pub fn estimate<B: BiasModel>(
    log: &JointLog,
    model: B,
    robot: Robot,
    params: &ControllerParams,
) -> Result<EstimateRun, PipelineError> {
    let s = &log.samples;
    let n = robot.dof();
    if s.dof() != n {
        return Err(PipelineError::Invalid(format!(
            "topic {} gives {} joints, robot '{}' has {n}",
            log.topic,
            s.dof(),
            robot.name()
        )));
    }
    let rate_hz = log.checked_rate_hz()?;
    tg_calibration::plausibility::check_joint_samples(
        &format!("topic {} of {}", log.topic, log.path.display()),
        &s.joint_names,
        &s.q,
        &s.qd,
        &s.tau,
    )
    .map_err(tg_calibration::CalibrationError::from)?;
    let mut policy = EstimatorPolicy::new(robot, model, params, rate_hz)?;
    let rows = s.len();
    let mut run = EstimateRun {
        t: s.t.clone(),
        start_ns: log.start_ns,
        wrench_hand: Vec::with_capacity(rows),
        wrench_filtered: Vec::with_capacity(rows),
        sigma_hand: Vec::with_capacity(rows),
        tau_bias: Vec::with_capacity(rows * n),
        tau_int: Vec::with_capacity(rows * n),
        contact: Vec::with_capacity(rows),
        events: Vec::new(),
        rate_hz,
        tare: [0.0; 6],
        tare_torques: vec![0.0; n],
        tare_samples: 0,
    };
    // The log is the plant (its samples out, the commands going nowhere), the estimator the
    // policy, and the run's columns its observer.
    let mut replay = Replay::new(&s.t, &s.q, &s.qd, &s.tau, n, 1.0 / rate_hz)
        .map_err(|e| PipelineError::Invalid(format!("topic {}: {e}", log.topic)))?;
    let mut control = ControlLoop::for_plant(&replay);
    let mut in_contact = false;
    let mut rows_out = |tick: &Tick<'_, EstimatorPolicy<B>, ()>| {
        let p = tick.state;
        if p.taring {
            run.tare_samples += 1;
        }
        if p.contact != in_contact {
            run.events.push(ContactEvent {
                t: tick.sample.t,
                kind: if p.contact {
                    GraspEventKind::Contact
                } else {
                    GraspEventKind::Released
                },
            });
            in_contact = p.contact;
        }
        run.wrench_hand.push(p.reading.hand.into());
        run.wrench_filtered.push(p.reading.hand_filtered.into());
        run.sigma_hand.push(p.reading.sigma_hand.into());
        run.tau_bias.extend_from_slice(p.est.tau_bias());
        run.tau_int.extend_from_slice(p.est.tau_int());
        run.contact.push(p.contact);
        Flow::Continue
    };
    // A replay cannot refuse a command: the error type is `Infallible`.
    let Ok(_) = control.run(
        &mut replay,
        &mut policy,
        &mut [&mut rows_out],
        &Stop::never(),
    );
    if let Some(e) = policy.error {
        return Err(e.into());
    }
    run.tare = (*policy.est.tare()).into();
    run.tare_torques.copy_from_slice(policy.est.tare_torques());
    Ok(run)
}

/// The controller's estimator and contact test as the loop's policy over a log (offline) or over
/// the newest joint state ([`LiveEstimator`]): it commands nothing, and its state (itself) is
/// the reading of the last sample, whether it was taring then, and the contact test's verdict.
/// An estimator error ends an offline run (the policy is done) and is kept for the caller.
struct EstimatorPolicy<B: BiasModel> {
    est: TactileEstimator<B>,
    detector: ContactDetector,
    closing: ClosingParams,
    reading: WrenchReading,
    taring: bool,
    contact: bool,
    error: Option<ControllerError>,
}

impl<B: BiasModel> EstimatorPolicy<B> {
    fn new(
        robot: Robot,
        model: B,
        params: &ControllerParams,
        rate_hz: f64,
    ) -> Result<Self, ControllerError> {
        Ok(EstimatorPolicy {
            est: TactileEstimator::new(robot, model, params, rate_hz)?,
            detector: ContactDetector::default(),
            closing: params.closing.clone(),
            reading: WrenchReading::default(),
            taring: false,
            contact: false,
            error: None,
        })
    }
}

impl<B: BiasModel> Policy for EstimatorPolicy<B> {
    type State = Self;

    fn act(&mut self, sample: &SensorSample<'_>, _command: &mut Command) {
        self.taring = self.est.taring();
        match self.est.update(sample.q, sample.qd, sample.tau_s) {
            Ok(reading) => self.reading = reading,
            Err(e) => {
                self.error = Some(e);
                return;
            }
        }
        self.contact = self.detector.update(&self.closing, &self.reading, sample.t);
        if self.contact {
            // As the controller: the zero is tracked until the first contact, then held.
            self.est.hold_zero();
        }
    }

    fn state(&self) -> &Self {
        self
    }

    fn done(&self) -> bool {
        self.error.is_some()
    }
}

/// One joint state's estimate, as [`LiveEstimator::update`] returns it: the columns of one row
/// of [`EstimateRun`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiveReading {
    /// Time since the first sample, s.
    pub t: f64,
    /// Hand wrench as the controller sees it (tared, low-passed, thresholded), N and N m.
    pub wrench_hand: [f64; 6],
    /// The same before the threshold.
    pub wrench_filtered: [f64; 6],
    /// Base frame, straight from the tared torques (no low-pass), N and N m.
    pub wrench_base: [f64; 6],
    /// Standard deviation of each hand component from the bias model's uncertainty.
    pub sigma_hand: [f64; 6],
    /// The contact test's verdict on this sample.
    pub contact: bool,
    /// Where the verdict changed on this sample: [`GraspEventKind::Contact`] or
    /// [`GraspEventKind::Released`].
    pub event: Option<GraspEventKind>,
    /// The tare was averaging on this sample (the hand reads zero).
    pub taring: bool,
}

/// [`estimate`] one joint state at a time, for a live node: the same policy (bias model,
/// estimator, contact test) ticked by the same [`ControlLoop`] on a one-sample [`Replay`] of each
/// new sample, so that on the same samples it gives the same rows as the offline run, bit for
/// bit (`tests/python/test_live_estimator.py`). The rate is the caller's: the nominal rate of
/// the joint states (offline, the log's median interval).
///
/// After construction an accepted update allocates nothing; the per-joint torques are borrowed
/// through [`LiveEstimator::tau_int`] and [`LiveEstimator::tau_bias`].
pub struct LiveEstimator<B: BiasModel> {
    policy: EstimatorPolicy<B>,
    control: ControlLoop,
    dof: usize,
    period: f64,
    first_ns: Option<i128>,
    last_ns: Option<i128>,
    samples: u64,
}

impl<B: BiasModel> std::fmt::Debug for LiveEstimator<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveEstimator")
            .field("dof", &self.dof)
            .field("rate_hz", &(1.0 / self.period))
            .field("samples", &self.samples)
            .finish_non_exhaustive()
    }
}

impl<B: BiasModel> LiveEstimator<B> {
    /// An estimator for `robot` with `model` and `params`, for joint states at `rate_hz`.
    ///
    /// # Errors
    /// As [`tg_controller::TactileEstimator::new`]: invalid parameters or rate, a model that
    /// does not fit the robot.
    pub fn new(
        robot: Robot,
        model: B,
        params: &ControllerParams,
        rate_hz: f64,
    ) -> Result<Self, PipelineError> {
        let dof = robot.dof();
        Ok(LiveEstimator {
            policy: EstimatorPolicy::new(robot, model, params, rate_hz)?,
            control: ControlLoop::new(dof),
            dof,
            period: 1.0 / rate_hz,
            first_ns: None,
            last_ns: None,
            samples: 0,
        })
    }

    /// Estimates one joint state stamped `stamp_ns` (ns of any clock, the same for every
    /// sample), with `q` (rad), `qd` (rad/s) and `tau_s` (N m) in the robot's joint order.
    /// Time is counted from the first accepted sample, in whole nanoseconds as
    /// [`tg_ros::JointLog`] counts it.
    ///
    /// # Errors
    /// [`PipelineError::Invalid`] naming `stamp` for a stamp not after the previous accepted
    /// one (the estimator's state is untouched); the estimator's input error (a slice of the
    /// wrong length or holding a non-finite value, named) with the state untouched too.
    pub fn update(
        &mut self,
        stamp_ns: i128,
        q: &[f64],
        qd: &[f64],
        tau_s: &[f64],
    ) -> Result<LiveReading, PipelineError> {
        if let Some(last) = self.last_ns {
            if stamp_ns <= last {
                return Err(PipelineError::Invalid(format!(
                    "stamp {stamp_ns} ns: not after the previous joint state's {last} ns"
                )));
            }
        }
        let first = self.first_ns.unwrap_or(stamp_ns);
        // As tg_ros::JointLog counts a log's time, so that both give the same t.
        let t = (stamp_ns - first) as f64 * 1e-9;
        let was_contact = self.policy.contact;
        // Refused before the tick, so that a bad sample leaves the filter and the contact test
        // as they were (the policy would record the error and stop an offline run).
        let dof = self.dof;
        for (field, values) in [("q", q), ("qd", qd), ("tau_s", tau_s)] {
            if values.len() != dof {
                return Err(PipelineError::Invalid(format!(
                    "{field}: {} values for {dof} joints",
                    values.len()
                )));
            }
        }
        let times = [t];
        let mut one = Replay::new(&times, q, qd, tau_s, dof, self.period)
            .map_err(|e| PipelineError::Invalid(e.to_string()))?;
        let Ok(_) = self.control.tick(&mut one, &mut self.policy, &mut []);
        if let Some(e) = self.policy.error.take() {
            return Err(e.into());
        }
        self.first_ns = Some(first);
        self.last_ns = Some(stamp_ns);
        self.samples += 1;
        let p = &self.policy;
        let event = (p.contact != was_contact).then_some(if p.contact {
            GraspEventKind::Contact
        } else {
            GraspEventKind::Released
        });
        Ok(LiveReading {
            t,
            wrench_hand: p.reading.hand.into(),
            wrench_filtered: p.reading.hand_filtered.into(),
            wrench_base: p.reading.base.into(),
            sigma_hand: p.reading.sigma_hand.into(),
            contact: p.contact,
            event,
            taring: p.taring,
        })
    }

    /// Bias torques of the last accepted sample, N m (robot joint order).
    pub fn tau_bias(&self) -> &[f64] {
        self.policy.est.tau_bias()
    }

    /// Interaction (external) torques of the last accepted sample, N m (robot joint order), as
    /// [`EstimateRun::tau_int`] has them.
    pub fn tau_int(&self) -> &[f64] {
        self.policy.est.tau_int()
    }

    /// Samples accepted so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The nominal period of the joint states, s.
    pub fn period(&self) -> f64 {
        self.period
    }
}

impl EstimateRun {
    /// Absolute time of row `k`, ns.
    pub fn t_ns(&self, k: usize) -> u64 {
        self.start_ns + tg_recorder::secs_to_ns(self.t[k])
    }

    /// Writes the estimate as an MCAP recording with the grasp recordings' topics and schemas:
    /// `/joint_states` (the log's q, qd, tau_s), `/joint_torques` (measured, bias,
    /// interaction; the truth unknown), `/wrench/estimated` (hand wrench and sigma), `/events`
    /// (contact, released). Times are the log's (a UNIX wall clock for a ROS bag).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write_mcap(
        &self,
        path: &Path,
        log: &JointLog,
        robot: &Robot,
        run_info: &[(String, String)],
    ) -> Result<(), PipelineError> {
        let s = &log.samples;
        let n = s.dof();
        let wall = self.start_ns >= 1_000_000_000_000_000_000;
        let mut builder = Recorder::builder(s.joint_names.iter().map(String::as_str))
            .hand_frame(robot.tip_link())
            .run_info("program", "tactile-grasp estimate")
            .run_info("program_version", crate::VERSION)
            .run_info(
                "time_base",
                if wall {
                    "wall clock (UNIX), ns"
                } else {
                    "log time, ns"
                },
            )
            .run_info("source_topic", log.topic.clone())
            .run_info("source_time", log.time_used.name())
            .run_info("estimator_rate_hz", format!("{:.3}", self.rate_hz))
            .run_info("tare_samples", self.tare_samples.to_string());
        if let Some(note) = &log.time_note {
            builder = builder.run_info("source_time_note", note.clone());
        }
        for (k, v) in run_info {
            builder = builder.run_info(k.clone(), v.clone());
        }
        let mut rec = builder.create(path)?;
        let row = |buf: &[f64], k: usize| -> Vec<f64> { buf[k * n..(k + 1) * n].to_vec() };
        let mut events = self.events.iter().peekable();
        for k in 0..self.t.len() {
            let t_ns = self.t_ns(k);
            rec.record_joint_states(&JointStatesSample::new(
                t_ns,
                &row(&s.q, k),
                &row(&s.qd, k),
                &row(&s.tau, k),
            )?)?;
            rec.record_joint_torques(&JointTorquesSample {
                t_ns,
                measured: JointVector::from_slice("measured", &row(&s.tau, k))?,
                bias: JointVector::from_slice("bias", &row(&self.tau_bias, k))?,
                interaction: JointVector::from_slice("interaction", &row(&self.tau_int, k))?,
                true_transmitted: JointVector::unknown(n),
                true_external: JointVector::unknown(n),
            })?;
            rec.record_wrench_estimated(&WrenchSample {
                t_ns,
                wrench_hand: self.wrench_hand[k],
                sigma_hand: Some(self.sigma_hand[k]),
            })?;
            while let Some(e) = events.next_if(|e| e.t <= self.t[k]) {
                rec.record_event(&GraspEvent {
                    t_ns,
                    kind: e.kind,
                    detail: "".into(),
                })?;
            }
        }
        rec.finish()?;
        Ok(())
    }

    /// Writes the estimate as CSV: `t,t_ns,force_x..torque_z,sigma_force_x..sigma_torque_z,
    /// contact` (s, ns, N, N m, 0/1), the thresholded hand wrench as the controller sees it.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write_csv(&self, path: &Path) -> Result<(), PipelineError> {
        let io = |source| PipelineError::Io {
            action: "write",
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::create(path).map_err(io)?;
        let mut w = std::io::BufWriter::new(file);
        let axes = [
            "force_x", "force_y", "force_z", "torque_x", "torque_y", "torque_z",
        ];
        let sigma: Vec<String> = axes.iter().map(|a| format!("sigma_{a}")).collect();
        writeln!(w, "t,t_ns,{},{},contact", axes.join(","), sigma.join(",")).map_err(io)?;
        for k in 0..self.t.len() {
            let mut line = format!("{},{}", self.t[k], self.t_ns(k));
            for v in self.wrench_hand[k].iter().chain(&self.sigma_hand[k]) {
                line.push(',');
                line.push_str(&v.to_string());
            }
            writeln!(w, "{line},{}", u8::from(self.contact[k])).map_err(io)?;
        }
        w.flush().map_err(io)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tg_recorder::FreeMotionColumns;

    fn log(t: Vec<f64>, tau: impl Fn(usize, usize) -> f64) -> JointLog {
        let n = t.len();
        JointLog {
            path: "session.mcap".into(),
            samples: FreeMotionColumns {
                joint_names: Robot::mico()
                    .joints()
                    .iter()
                    .map(|j| j.name.clone())
                    .collect(),
                q: (0..n * 6).map(|k| 0.01 * k as f64).collect(),
                qd: vec![0.0; n * 6],
                tau: (0..n * 6).map(|k| tau(k / 6, k % 6)).collect(),
                t,
                skipped: 0,
            },
            start_ns: 0,
            topic: "/js".into(),
            schema_name: tg_ros::msg::SCHEMA_JOINT_STATE.into(),
            time_used: TimeSource::Header,
            time_note: None,
            warnings: Vec::new(),
        }
    }

    fn run(log: &JointLog) -> Result<EstimateRun, PipelineError> {
        estimate(
            log,
            tg_calibration::NoBias::new(vec![0.0; 6]),
            Robot::mico(),
            &ControllerParams::default(),
        )
    }

    #[test]
    fn a_log_that_cannot_be_measured_is_refused_before_estimating() {
        let t100 = |n: usize| (0..n).map(|k| k as f64 * 0.01).collect::<Vec<_>>();
        let varied = |k: usize, j: usize| 0.1 * ((k + j) % 7) as f64;
        let ok = run(&log(t100(50), varied)).unwrap();
        assert!((ok.rate_hz - 100.0).abs() < 1e-6);
        // Equal times: not "increasing times" (the old message said it had them).
        let e = run(&log(vec![0.0; 30], varied)).unwrap_err().to_string();
        assert!(
            e.contains("not strictly increasing") && e.contains("29 of the 29"),
            "{e}"
        );
        // One sample.
        let e = run(&log(vec![0.0], varied)).unwrap_err().to_string();
        assert!(e.contains("1 sample(s)"), "{e}");
        // 1 MHz (us read as ns) and 1 Hz (ms written as s).
        for scale in [1e-6, 1.0] {
            let t = (0..50).map(|k| k as f64 * scale).collect();
            let e = run(&log(t, varied)).unwrap_err().to_string();
            assert!(
                e.contains("sampling rate") && e.contains("--time log"),
                "{e}"
            );
        }
        // All-zero efforts, 1e6 N m.
        let e = run(&log(t100(50), |_, _| 0.0)).unwrap_err().to_string();
        assert!(
            e.contains("topic /js of session.mcap") && e.contains("kinova-ros"),
            "{e}"
        );
        let e = run(&log(
            t100(50),
            |k, j| if k == 7 { 1e6 } else { varied(k, j) },
        ))
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("tau of joint") && e.contains("at sample 7"),
            "{e}"
        );
    }
}
