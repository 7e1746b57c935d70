//! A live session: the controller as the loop's policy on a [`LiveArm`], the session's events,
//! its recording (the simulation's recorder, without truth or scene) and its summary (the
//! demo's `grasp` keys, with the ones only the simulation knows left `None`, and the loop's
//! timing, input counts, fault, stop and clock).
//!
//! The transport (the ROS node through `tactile_grasp.LiveLoop`) owns the clock: it offers the
//! joint states as they arrive ([`LiveSession::offer`]), calls [`LiveSession::tick`] once per
//! control period with the time, sends [`LiveSession::tick`]'s command and says when
//! ([`LiveSession::mark_sent`]). The controller is lent to each call rather than owned, so that
//! its owner (a Python `TactileController`) can read it between ticks.

use std::path::Path;

use serde::Serialize;
use tg_calibration::BiasModel;
use tg_controller::{Command, ControllerState, GraspStatus, TactileController};
use tg_live::{Ignored, InputCounts, LiveArm, LiveConfig, LiveFault, LiveInputError, Phase};
use tg_live::{Quantiles, TickPlan};
use tg_plant::{ControlLoop, Plant};

use crate::error::PipelineError;
use crate::recording::{transition_events, LiveRecording};

/// A discrete event of the session: a controller transition (`contact`, `closing`, `grasped`,
/// `lifting`, `lifted`, `failed`, `fault`, `info`), a latched `fault` or a `stopped`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiveEvent {
    /// The loop's time, s (stamp less the first stamp).
    pub t: f64,
    /// What happened.
    pub kind: &'static str,
    /// The controller's status with its reason, the fault's message or the stop's reason.
    pub detail: String,
}

/// The mean filtered hand wrench over the window before closing, computed from a fixed ring of
/// the last readings (constant memory however long the session runs).
#[derive(Debug, Clone)]
struct WindowMean {
    ring: Vec<(f64, [f64; 6])>,
    next: usize,
    /// Frozen when the fingers started closing: (window, mean).
    frozen: Option<([f64; 2], Option<[f64; 6]>)>,
}

impl WindowMean {
    fn new(capacity: usize) -> Self {
        WindowMean {
            ring: Vec::with_capacity(capacity.max(2)),
            next: 0,
            frozen: None,
        }
    }

    fn push(&mut self, t: f64, w: [f64; 6]) {
        if self.ring.len() < self.ring.capacity() {
            self.ring.push((t, w));
        } else {
            self.ring[self.next] = (t, w);
            self.next = (self.next + 1) % self.ring.len();
        }
    }

    /// The mean over the readings with `a <= t <= b`, as `GraspTrace::mean_between`.
    fn mean(&self, a: f64, b: f64) -> Option<[f64; 6]> {
        let mut m = [0.0; 6];
        let mut n = 0usize;
        for (t, w) in &self.ring {
            if *t >= a && *t <= b {
                for k in 0..6 {
                    m[k] += w[k];
                }
                n += 1;
            }
        }
        (n > 0).then(|| m.map(|v| v / n as f64))
    }

    /// The window of the grade's rules (`GraspOutcome`): the settled window, else the last
    /// second before `end` and after contact.
    fn window(state: &ControllerState, end: f64) -> Option<[f64; 2]> {
        match state.settled_window {
            Some((a, b)) => Some([a, b]),
            None => state.t_contact.map(|c| [(end - 1.0).max(c), end]),
        }
    }
}

/// A live session; see the module's documentation.
#[derive(Debug)]
pub struct LiveSession {
    arm: LiveArm,
    control: ControlLoop,
    rate_hz: f64,
    events: Vec<LiveEvent>,
    last_status: &'static str,
    /// Whether the latched fault or the stop has been reported as an event.
    fault_reported: bool,
    stop_reported: bool,
    contact_time: Option<f64>,
    closing_time: Option<f64>,
    last_t: f64,
    window: WindowMean,
    object: Option<String>,
    recording: Option<LiveRecording>,
    recording_stats: Option<tg_recorder::RecordingStats>,
}

impl LiveSession {
    /// A session of `controller` on an arm read as `config` says (its period is the
    /// controller's), recorded to `record` (MCAP) when given, with `run_info` in the
    /// recording's metadata (an `object` key names the object in the summary).
    ///
    /// # Errors
    /// A configuration out of range, or a recording that cannot be created.
    pub fn new<B: BiasModel>(
        controller: &TactileController<B>,
        mut config: LiveConfig,
        record: Option<&Path>,
        run_info: &[(String, String)],
    ) -> Result<Self, PipelineError> {
        let rate_hz = controller.rate_hz();
        config.period = 1.0 / rate_hz;
        let dof = controller.robot().dof();
        if config.joint_names.len() != dof {
            return Err(PipelineError::Invalid(format!(
                "{} joint names for an arm of {dof} joints",
                config.joint_names.len()
            )));
        }
        let arm = LiveArm::new(config).map_err(PipelineError::Invalid)?;
        let params = controller.params();
        let hold = params.closing.settle_hold_time.max(1.0);
        let capacity = (hold * rate_hz * 1.5).ceil() as usize + 4;
        let recording = match record {
            Some(path) => Some(LiveRecording::create(
                path,
                controller,
                arm.config(),
                run_info,
            )?),
            None => None,
        };
        Ok(LiveSession {
            control: ControlLoop::new(dof),
            arm,
            rate_hz,
            events: Vec::with_capacity(64),
            last_status: "approaching",
            fault_reported: false,
            stop_reported: false,
            contact_time: None,
            closing_time: None,
            last_t: 0.0,
            window: WindowMean::new(capacity),
            object: run_info
                .iter()
                .find(|(k, _)| k == "object")
                .map(|(_, v)| v.clone()),
            recording,
            recording_stats: None,
        })
    }

    /// The arm.
    pub fn arm(&self) -> &LiveArm {
        &self.arm
    }

    /// The control period, s.
    pub fn period(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// Offers one joint-state message ([`LiveArm::offer`]); a refused one latches the fault
    /// and reports it as an event.
    ///
    /// # Errors
    /// As [`LiveArm::offer`].
    pub fn offer(
        &mut self,
        stamp: f64,
        arrival: f64,
        names: &[&str],
        position: &[f64],
        velocity: &[f64],
        effort: &[f64],
    ) -> Result<Result<(), Ignored>, LiveInputError> {
        let offered = self
            .arm
            .offer(stamp, arrival, names, position, velocity, effort);
        self.report_latches(self.arm.time());
        offered
    }

    /// Refuses a message the transport found malformed before it could offer it (`e`): the
    /// fault is latched and reported as [`LiveSession::offer`] would.
    pub fn refuse(&mut self, e: LiveInputError) {
        self.arm.latch(LiveFault::Input(e));
        self.report_latches(self.arm.time());
    }

    /// [`LiveSession::refuse`] for a message whose field is not numbers at all (`message`
    /// says which).
    pub fn refuse_message(&mut self, message: String) {
        self.arm.latch(LiveFault::Malformed(message));
        self.report_latches(self.arm.time());
    }

    /// The driver's own estimate of the tool wrench, base frame `[f; tau]` (N, N m), stamped:
    /// recorded on `/wrench/driver` beside the controller's estimate.
    pub fn offer_driver_wrench(&mut self, stamp: f64, wrench_base: [f64; 6]) {
        let t = self.arm.t0_stamp().map_or(0.0, |t0| stamp - t0);
        if let Some(rec) = &mut self.recording {
            rec.driver_wrench(t, wrench_base);
        }
    }

    /// One control period at `now` (the stamps' clock, s): the controller's tick on the newest
    /// sample, the last command again when no sample arrived since the last tick, or zero
    /// joint velocity (waiting, checking, fault, stopped). Returns the command to send.
    pub fn tick<B: BiasModel>(
        &mut self,
        controller: &mut TactileController<B>,
        now: f64,
    ) -> &Command {
        // The previous tick's timing is complete (its latency marked) once this one begins.
        if self.arm.ticks() > 0 {
            if let Some(rec) = &mut self.recording {
                let last = *self.arm.last_timing();
                let t = self.arm.t0_stamp().map_or(0.0, |t0| last.now - t0);
                rec.timing(t, &last, self.arm.phase());
            }
        }
        let plan = self.arm.begin_tick(now);
        if plan == TickPlan::Act {
            let recording = &mut self.recording;
            let mut observe = |tick: &tg_plant::Tick<'_, ControllerState, ()>| {
                if let Some(rec) = recording.as_mut() {
                    rec.tick(&tick.sample, tick.state, tick.command);
                }
                tg_plant::Flow::Continue
            };
            // The arm latches its own refusals (a non-finite command); nothing more to do.
            let _ = self
                .control
                .tick(&mut self.arm, controller, &mut [&mut observe]);
            self.after_act(controller.state());
        } else if plan == TickPlan::Zero {
            // The finger target holds where the controller left it: opening would drop what
            // the hand holds.
            let finger = controller.state().finger_target;
            self.arm.hold_finger(finger);
        }
        let t = self.arm.t0_stamp().map_or(0.0, |t0| now - t0);
        self.report_latches(t);
        self.arm.command()
    }

    /// The controller's state after an acting tick: transitions as events, the contact and
    /// closing times, the window's readings, a controller fault latched.
    fn after_act(&mut self, state: &ControllerState) {
        let t = state.t;
        self.last_t = t;
        let status = state.status.name();
        if status != self.last_status {
            for kind in transition_events(self.last_status, status) {
                self.events.push(LiveEvent {
                    t,
                    kind: kind.as_str(),
                    detail: state.status.to_string(),
                });
            }
            self.last_status = status;
        }
        if self.contact_time.is_none() && status != "approaching" {
            self.contact_time = Some(t);
        }
        self.window.push(t, state.wrench.hand_filtered.into());
        if self.closing_time.is_none() && state.finger_target > 1e-3 {
            self.closing_time = Some(t);
            if let Some(w) = WindowMean::window(state, t) {
                self.window.frozen = Some((w, self.window.mean(w[0], w[1])));
            }
        }
        if let GraspStatus::Fault { .. } = state.status {
            self.arm
                .latch(LiveFault::Controller(state.status.to_string()));
            // The controller's transition already said "fault".
            self.fault_reported = true;
        }
    }

    /// A newly latched fault or stop as an event (and in the recording).
    fn report_latches(&mut self, t: f64) {
        if !self.fault_reported {
            if let Some(fault) = self.arm.fault() {
                self.fault_reported = true;
                let detail = fault.to_string();
                if let Some(rec) = &mut self.recording {
                    rec.event(t, tg_recorder::GraspEventKind::Fault, &detail);
                }
                self.events.push(LiveEvent {
                    t,
                    kind: "fault",
                    detail,
                });
            }
        }
        if !self.stop_reported {
            if let Some(reason) = self.arm.stopped() {
                self.stop_reported = true;
                let detail = reason.to_string();
                if let Some(rec) = &mut self.recording {
                    rec.event(
                        t,
                        tg_recorder::GraspEventKind::Info,
                        &format!("stopped: {detail}"),
                    );
                }
                self.events.push(LiveEvent {
                    t,
                    kind: "stopped",
                    detail,
                });
            }
        }
    }

    /// Stops the session from outside: zero from now on, latched.
    pub fn stop(&mut self, reason: &str) {
        self.arm.stop(reason);
        let t = self.last_t;
        self.report_latches(t);
    }

    /// The last tick's command left at `sent` (the stamps' clock, s).
    pub fn mark_sent(&mut self, sent: f64) {
        self.arm.mark_sent(sent);
    }

    /// `waiting`, `checking`, the controller's status name, `fault` or `stopped`.
    pub fn status<B: BiasModel>(&self, controller: &TactileController<B>) -> &'static str {
        match self.arm.phase() {
            Phase::Running => controller.state().status.name(),
            other => other.as_str(),
        }
    }

    /// The controller is final (lifted, failed), or a fault is latched, or the session stopped.
    pub fn done<B: BiasModel>(&self, controller: &TactileController<B>) -> bool {
        controller.state().status.is_final()
            || matches!(self.arm.phase(), Phase::Fault | Phase::Stopped)
    }

    /// The events since the last call.
    pub fn take_events(&mut self) -> Vec<LiveEvent> {
        std::mem::replace(&mut self.events, Vec::with_capacity(64))
    }

    /// The session's summary so far.
    pub fn summary<B: BiasModel>(&self, controller: &TactileController<B>) -> LiveSummary {
        let state = controller.state();
        let params = controller.params();
        let (window, mean) = match self.window.frozen {
            Some((w, m)) => (Some(w), m),
            None => match WindowMean::window(state, self.last_t) {
                Some(w) => (Some(w), self.window.mean(w[0], w[1])),
                None => (None, None),
            },
        };
        let window = window.filter(|_| mean.is_some());
        let timing = self.arm.timing();
        let ms = |q: Quantiles| Spread::ms(&q);
        LiveSummary {
            grasp: LiveGraspSummary {
                object: self.object.clone(),
                rate_hz: self.rate_hz,
                final_status: state.status.to_string(),
                contact_time_s: self.contact_time,
                closing_time_s: self.closing_time,
                regulation_window_s: window,
                final_force_n: mean.map(|m| [m[0], m[1], m[2]]),
                final_torque_nm: mean.map(|m| [m[3], m[4], m[5]]),
                duration_s: self.last_t,
                closing_rule: crate::bench::rule_name(params.closing.rule).to_string(),
                settled_window_s: state.settled_window.map(|(a, b)| [a, b]),
                regulation_timed_out: state.regulation_timed_out,
                closing_after_contact_s: self
                    .closing_time
                    .zip(self.contact_time)
                    .map(|(c, d)| c - d),
                mass_estimate_kg: state.mass_estimate,
                deadband: params.estimator.deadband(),
                ..LiveGraspSummary::default()
            },
            loop_: LoopSummary {
                rate_hz: self.rate_hz,
                ticks: self.arm.ticks(),
                acted: self.control.ticks(),
                period_ms: ms(timing.period.quantiles()),
                jitter_ms: ms(timing.jitter.quantiles()),
                latency_ms: ms(timing.latency.quantiles()),
                sample_age_ms: ms(timing.sample_age.quantiles()),
            },
            input: self.arm.counts().into(),
            fault: self.arm.fault().map(ToString::to_string),
            stopped: self.arm.stopped().map(str::to_string),
            clock: Clock {
                t0_stamp: self.arm.t0_stamp(),
            },
            verdict: crate::grade::ControllerVerdict::of(state),
            recording: self
                .recording_stats
                .as_ref()
                .map(|s| s.path.display().to_string()),
        }
    }

    /// Finishes the recording (idempotent): the final status and the summary's counts in its
    /// metadata.
    ///
    /// # Errors
    /// Writing the recording failed (at any tick, or now).
    pub fn finish<B: BiasModel>(
        &mut self,
        controller: &TactileController<B>,
    ) -> Result<(), PipelineError> {
        if let Some(mut rec) = self.recording.take() {
            if self.arm.ticks() > 0 {
                let last = *self.arm.last_timing();
                let t = self.arm.t0_stamp().map_or(0.0, |t0| last.now - t0);
                rec.timing(t, &last, self.arm.phase());
            }
            let summary = self.summary(controller);
            self.recording_stats = Some(rec.finish(&summary)?);
        }
        Ok(())
    }
}

/// The `grasp` section of a live summary: the keys of the demo's `summary.json`
/// ([`crate::report::GraspSummary`]), those only the simulation knows `None`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LiveGraspSummary {
    /// The object, when the run's information names it.
    pub object: Option<String>,
    /// The scene's note (simulation only).
    pub scene_note: Option<String>,
    /// The simulation's seed (simulation only).
    pub seed: Option<u64>,
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Lifted and held (the simulation's verdict: `grade_live` gives it from the driver's).
    pub success: Option<bool>,
    /// The controller's final status, with its reason.
    pub final_status: String,
    /// First tick whose status was not `approaching`, s.
    pub contact_time_s: Option<f64>,
    /// Truth only.
    pub contact_time_true_s: Option<f64>,
    /// First tick whose finger target rose, s.
    pub closing_time_s: Option<f64>,
    /// Truth only.
    pub grasp_time_s: Option<f64>,
    /// The window the final values average over, s.
    pub regulation_window_s: Option<[f64; 2]>,
    /// Mean filtered estimated hand force in the window, N.
    #[serde(rename = "final_force_N")]
    pub final_force_n: Option<[f64; 3]>,
    /// Mean filtered estimated hand torque in the window, N m.
    #[serde(rename = "final_torque_Nm")]
    pub final_torque_nm: Option<[f64; 3]>,
    /// Truth only.
    #[serde(rename = "final_force_true_N")]
    pub final_force_true_n: Option<[f64; 3]>,
    /// Truth only.
    #[serde(rename = "final_torque_true_Nm")]
    pub final_torque_true_nm: Option<[f64; 3]>,
    /// Truth only.
    #[serde(rename = "estimate_error_rms_N")]
    pub estimate_error_rms_n: Option<f64>,
    /// Truth only.
    #[serde(rename = "peak_force_N")]
    pub peak_force_n: Option<f64>,
    /// Truth only.
    pub max_lift_m: Option<f64>,
    /// The loop's time of the last acting tick, s.
    pub duration_s: f64,
    /// The closing rule played.
    pub closing_rule: String,
    /// Truth only.
    pub true_contact_time_s: Option<f64>,
    /// Truth only.
    pub detection_latency_s: Option<f64>,
    /// Truth only.
    pub false_contact: Option<bool>,
    /// Truth only.
    pub false_contact_on_fixture: Option<bool>,
    /// Truth only.
    pub unfelt_contact: Option<bool>,
    /// Truth only.
    pub true_force_at_detection_n: Option<f64>,
    /// Truth only.
    pub closing_on_air: Option<bool>,
    /// Truth only.
    pub tactile_success: Option<bool>,
    /// The regulated rule's settled window, s.
    pub settled_window_s: Option<[f64; 2]>,
    /// The regulated rule closed on its timeout.
    pub regulation_timed_out: bool,
    /// Closing start - detected contact, s.
    pub closing_after_contact_s: Option<f64>,
    /// The controller's estimate of the held object's mass, kg.
    pub mass_estimate_kg: Option<f64>,
    /// Truth only.
    pub mass_true_kg: Option<f64>,
    /// Deadband of the threshold filter (N, N m).
    pub deadband: [f64; 6],
}

/// p50 / p99 / max of a timing measure, ms (`None` before the first value).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Spread {
    /// Median.
    pub p50: Option<f64>,
    /// 99th percentile.
    pub p99: Option<f64>,
    /// Largest.
    pub max: Option<f64>,
}

impl Spread {
    fn ms(q: &Quantiles) -> Self {
        Spread {
            p50: q.p50.map(|v| v * 1e3),
            p99: q.p99.map(|v| v * 1e3),
            max: q.max.map(|v| v * 1e3),
        }
    }
}

/// The loop's figures.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LoopSummary {
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Ticks played.
    pub ticks: u64,
    /// Ticks that ran the controller on a fresh sample (the others sent zero or the last
    /// command again).
    pub acted: u64,
    /// Time between ticks.
    pub period_ms: Spread,
    /// |period - 1 / rate_hz|.
    pub jitter_ms: Spread,
    /// From a sample's stamp to the command computed from it leaving (`mark_sent`).
    pub latency_ms: Spread,
    /// From the newest sample's stamp to the tick.
    pub sample_age_ms: Spread,
}

/// What became of the offered joint states.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct InputSummary {
    /// Became the newest sample.
    pub accepted: u64,
    /// Ignored: the same stamp again.
    pub duplicate: u64,
    /// Ignored: an older stamp.
    pub out_of_order: u64,
    /// Ignored: arrived more than the watchdog's deadline after its stamp.
    pub stale: u64,
}

impl From<InputCounts> for InputSummary {
    fn from(c: InputCounts) -> Self {
        InputSummary {
            accepted: c.accepted,
            duplicate: c.duplicate,
            out_of_order: c.out_of_order,
            stale: c.stale,
        }
    }
}

/// The loop's clock.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Clock {
    /// The first accepted sample's stamp: the loop's t = 0 (times in the summary and the
    /// recording count from it).
    pub t0_stamp: Option<f64>,
}

/// A live session's summary.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LiveSummary {
    /// The demo's grasp keys.
    pub grasp: LiveGraspSummary,
    /// The loop's timing.
    #[serde(rename = "loop")]
    pub loop_: LoopSummary,
    /// The input counts.
    pub input: InputSummary,
    /// The latched fault's message.
    pub fault: Option<String>,
    /// The stop's reason.
    pub stopped: Option<String>,
    /// The clock.
    pub clock: Clock,
    /// The controller's verdict, in the loop's time: what `grade_live` grades.
    pub verdict: crate::grade::ControllerVerdict,
    /// The recording's file, once finished.
    pub recording: Option<String>,
}
