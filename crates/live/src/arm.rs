//! [`LiveArm`]: the newest joint-state sample of a live arm, the rules that guard it, and the
//! arm as a [`Plant`].

use tg_calibration::limits::{MAX_ABS_Q, MAX_ABS_QD, MAX_ABS_TAU};
use tg_calibration::plausibility::EFFORT_HINT;
use tg_plant::{Command, Plant, SensorSample};

use crate::error::{LiveFault, LiveInputError};
use crate::timing::LoopTiming;

/// Most names a joint-state message may carry (kinova-ros: 6 arm joints, 2 or 3 fingers and
/// as many finger tips), so that a caller can match them from a stack buffer.
pub const MAX_NAMES: usize = 64;

/// How the arm reads its joint states and guards its loop.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveConfig {
    /// The arm's joints, in the controller's order: their position (rad), velocity (rad/s) and
    /// effort (N m) are the sample's q, q̇ and τ_s.
    pub joint_names: Vec<String>,
    /// Joints whose position (rad) over [`LiveConfig::finger_angle_closed`], averaged, is the
    /// finger closure (0 open, 1 closed); none: the closure reads 0.
    pub finger_joints: Vec<String>,
    /// A finger joint's angle when closed, rad (kinova-ros: 6800 units = 80°).
    pub finger_angle_closed: f64,
    /// The control period, s.
    pub period: f64,
    /// A fault when no fresh joint state arrived for this many periods; also the largest
    /// arrival - stamp of a sample that is not stale.
    pub watchdog_periods: f64,
    /// Seconds of samples whose efforts must vary before the first motion (0: no check).
    pub effort_check_time: f64,
    /// Where the measured torques are, for the constant-effort fault (the driver's parameter
    /// or topic); empty: the general hint of `tg_calibration::plausibility`.
    pub effort_hint: String,
    /// Each joint's velocity limit, rad/s (the URDF's): a command beyond is scaled down.
    pub velocity_limits: Vec<f64>,
}

impl LiveConfig {
    /// The defaults for `joint_names` at a control `period`: no finger joints, 80° closed,
    /// a watchdog of 2 periods, 0.5 s of effort check.
    pub fn new(joint_names: Vec<String>, period: f64, velocity_limits: Vec<f64>) -> Self {
        LiveConfig {
            joint_names,
            finger_joints: Vec::new(),
            finger_angle_closed: 80f64.to_radians(),
            period,
            watchdog_periods: 2.0,
            effort_check_time: 0.5,
            effort_hint: String::new(),
            velocity_limits,
        }
    }

    /// The watchdog's deadline, s.
    pub fn deadline(&self) -> f64 {
        self.watchdog_periods * self.period
    }

    fn check(&self) -> Result<(), String> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} must be finite and > 0, got {v}"))
            }
        };
        positive("period", self.period)?;
        positive("watchdog_periods", self.watchdog_periods)?;
        positive("finger_angle_closed", self.finger_angle_closed)?;
        if !(self.effort_check_time.is_finite() && self.effort_check_time >= 0.0) {
            return Err(format!(
                "effort_check_time must be finite and >= 0 s, got {}",
                self.effort_check_time
            ));
        }
        let n = self.joint_names.len();
        if n == 0 || n > MAX_NAMES {
            return Err(format!("{n} joint names, need 1 to {MAX_NAMES}"));
        }
        if self.velocity_limits.len() != n {
            return Err(format!(
                "{} velocity limits for {n} joints",
                self.velocity_limits.len()
            ));
        }
        let all = self.joint_names.iter().chain(&self.finger_joints);
        for (i, name) in all.clone().enumerate() {
            if all.clone().take(i).any(|other| other == name) {
                return Err(format!("joint {name} is named twice"));
            }
        }
        Ok(())
    }
}

/// Why an offered sample was ignored (and counted).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ignored {
    /// Its stamp equals the newest sample's.
    Duplicate,
    /// Its stamp is older than the newest sample's.
    OutOfOrder,
    /// It arrived more than the watchdog's deadline after its stamp.
    Stale,
}

impl Ignored {
    /// `duplicate`, `out_of_order` or `stale`.
    pub fn as_str(self) -> &'static str {
        match self {
            Ignored::Duplicate => "duplicate",
            Ignored::OutOfOrder => "out_of_order",
            Ignored::Stale => "stale",
        }
    }
}

/// What became of the offered samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InputCounts {
    /// Became the newest sample.
    pub accepted: u64,
    /// Ignored: the newest sample's stamp again.
    pub duplicate: u64,
    /// Ignored: older than the newest sample.
    pub out_of_order: u64,
    /// Ignored: arrived too late.
    pub stale: u64,
}

/// Where the live loop stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// No sample yet.
    Waiting,
    /// The first `effort_check_time` s of samples, before any motion.
    Checking,
    /// The controller runs.
    Running,
    /// A fault is latched.
    Fault,
    /// Stopped from outside.
    Stopped,
}

impl Phase {
    /// `waiting`, `checking`, `running`, `fault` or `stopped`.
    pub fn as_str(self) -> &'static str {
        match self {
            Phase::Waiting => "waiting",
            Phase::Checking => "checking",
            Phase::Running => "running",
            Phase::Fault => "fault",
            Phase::Stopped => "stopped",
        }
    }
}

/// What a tick may do, from [`LiveArm::begin_tick`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TickPlan {
    /// Send zero joint velocity (finger target held): waiting, checking, fault or stopped.
    /// [`LiveArm::command`] already holds it.
    #[default]
    Zero,
    /// A fresh sample: run the policy on it (the loop's tick, which applies its command).
    Act,
    /// No sample since the last tick, within the watchdog's deadline: send the last command
    /// again (it was computed from a sample younger than the deadline).
    Hold,
}

impl TickPlan {
    /// `zero`, `act` or `hold`.
    pub fn as_str(self) -> &'static str {
        match self {
            TickPlan::Zero => "zero",
            TickPlan::Act => "act",
            TickPlan::Hold => "hold",
        }
    }
}

/// Where each joint the arm reads is in the message whose names were matched last.
#[derive(Debug, Clone, Default)]
struct NameMatch {
    /// The message's names, as matched.
    names: Vec<String>,
    /// Index in the message of each arm joint.
    arm: Vec<usize>,
    /// Index in the message of each finger joint.
    fingers: Vec<usize>,
}

impl NameMatch {
    fn matches(&self, names: &[&str]) -> bool {
        self.names.len() == names.len() && self.names.iter().zip(names).all(|(a, b)| a == b)
    }
}

/// A live arm as a [`Plant`]: [`Plant::sample`] is the newest accepted sample (its time the
/// stamp less the first stamp), [`Plant::apply`] keeps the command for the transport to send
/// ([`LiveArm::command`]). It knows no truth. See the crate's documentation for the rules.
#[derive(Debug)]
pub struct LiveArm {
    config: LiveConfig,
    matched: NameMatch,
    q: Vec<f64>,
    qd: Vec<f64>,
    tau: Vec<f64>,
    finger_closure: f64,
    /// Stamp and arrival of the newest accepted sample.
    newest: Option<(f64, f64)>,
    t0_stamp: Option<f64>,
    /// Whether the newest sample has not been acted on yet.
    fresh: bool,
    /// Stamp of the sample the last acting tick used, for the latency.
    acted_stamp: Option<f64>,
    /// Whether the last tick acted (its command is one the latency measures).
    last_tick_acted: bool,
    first_effort: Vec<f64>,
    effort_varied: Vec<bool>,
    checked: bool,
    command: Command,
    counts: InputCounts,
    fault: Option<LiveFault>,
    stopped: Option<String>,
    timing: LoopTiming,
    last_tick: Option<f64>,
    ticks: u64,
    last_timing: TickTiming,
}

/// One tick's timing, s: what [`LoopTiming`] adds up.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TickTiming {
    /// The tick's time.
    pub now: f64,
    /// Since the previous tick (none at the first).
    pub period: Option<f64>,
    /// |period - nominal|.
    pub jitter: Option<f64>,
    /// From the stamp of the sample the tick acted on to its command leaving (`mark_sent`):
    /// none when the tick did not act or nothing was marked sent.
    pub latency: Option<f64>,
    /// From the newest sample's stamp to the tick.
    pub sample_age: Option<f64>,
    /// What the tick did.
    pub plan: TickPlan,
}

impl LiveArm {
    /// An arm that reads joint states as `config` says.
    ///
    /// # Errors
    /// A configuration value out of range (non-positive period, duplicate names, ...), named.
    pub fn new(config: LiveConfig) -> Result<Self, String> {
        config.check()?;
        let dof = config.joint_names.len();
        Ok(LiveArm {
            q: vec![0.0; dof],
            qd: vec![0.0; dof],
            tau: vec![0.0; dof],
            first_effort: vec![0.0; dof],
            effort_varied: vec![false; dof],
            checked: config.effort_check_time == 0.0,
            command: Command::new(dof),
            config,
            matched: NameMatch::default(),
            finger_closure: 0.0,
            newest: None,
            t0_stamp: None,
            fresh: false,
            acted_stamp: None,
            last_tick_acted: false,
            counts: InputCounts::default(),
            fault: None,
            stopped: None,
            timing: LoopTiming::default(),
            last_tick: None,
            ticks: 0,
            last_timing: TickTiming::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &LiveConfig {
        &self.config
    }

    /// Offers one joint-state message: `stamp` its header stamp and `arrival` when the
    /// transport received it (the same clock, s); `names` with one `position`, `velocity` and
    /// `effort` value each (rad, rad/s, N m). Returns `Ok(Ok(()))` when it became the newest
    /// sample, `Ok(Err(why))` when it was ignored and counted.
    ///
    /// # Errors
    /// A message that is not a measurement ([`LiveInputError`]): it latches
    /// [`LiveFault::Input`] too.
    pub fn offer(
        &mut self,
        stamp: f64,
        arrival: f64,
        names: &[&str],
        position: &[f64],
        velocity: &[f64],
        effort: &[f64],
    ) -> Result<Result<(), Ignored>, LiveInputError> {
        let checked = self.check_message(stamp, arrival, names, position, velocity, effort);
        if let Err(e) = &checked {
            self.latch(LiveFault::Input(e.clone()));
        }
        checked?;
        if let Some((newest, _)) = self.newest {
            if stamp == newest {
                self.counts.duplicate += 1;
                return Ok(Err(Ignored::Duplicate));
            }
            if stamp < newest {
                self.counts.out_of_order += 1;
                return Ok(Err(Ignored::OutOfOrder));
            }
        }
        if arrival - stamp > self.config.deadline() {
            self.counts.stale += 1;
            return Ok(Err(Ignored::Stale));
        }
        for (j, &i) in self.matched.arm.iter().enumerate() {
            self.q[j] = position[i];
            self.qd[j] = velocity[i];
            self.tau[j] = effort[i];
        }
        self.finger_closure = if self.matched.fingers.is_empty() {
            0.0
        } else {
            let sum: f64 = self.matched.fingers.iter().map(|&i| position[i]).sum();
            sum / self.matched.fingers.len() as f64 / self.config.finger_angle_closed
        };
        self.newest = Some((stamp, arrival));
        let t0 = *self.t0_stamp.get_or_insert(stamp);
        self.fresh = true;
        self.counts.accepted += 1;
        self.effort_check(stamp - t0);
        Ok(Ok(()))
    }

    /// The message's shape and values checked, its names matched (again only when they
    /// differ from the last message's).
    fn check_message(
        &mut self,
        stamp: f64,
        arrival: f64,
        names: &[&str],
        position: &[f64],
        velocity: &[f64],
        effort: &[f64],
    ) -> Result<(), LiveInputError> {
        for (field, value) in [("stamp", stamp), ("arrival", arrival)] {
            if !value.is_finite() {
                return Err(LiveInputError::Time { field, value });
            }
        }
        if !self.matched.matches(names) {
            self.matched = self.match_names(names)?;
        }
        for (field, values) in [
            ("position", position),
            ("velocity", velocity),
            ("effort", effort),
        ] {
            if values.len() != names.len() {
                // The first joint read whose value is missing (or any, for a longer array).
                let joint = self
                    .matched
                    .arm
                    .iter()
                    .find(|&&i| i >= values.len())
                    .unwrap_or(&self.matched.arm[0]);
                return Err(LiveInputError::Length {
                    field,
                    got: values.len(),
                    names: names.len(),
                    joint: names[*joint].to_string(),
                });
            }
        }
        let arm = self.matched.arm.iter().map(|&i| (i, true));
        let fingers = self.matched.fingers.iter().map(|&i| (i, false));
        for (i, is_arm) in arm.chain(fingers) {
            let fields: &[_] = if is_arm {
                &[
                    ("position", "rad", MAX_ABS_Q, position[i]),
                    ("velocity", "rad/s", MAX_ABS_QD, velocity[i]),
                    ("effort", "N m", MAX_ABS_TAU, effort[i]),
                ]
            } else {
                &[("position", "rad", MAX_ABS_Q, position[i])]
            };
            for &(field, unit, limit, value) in fields {
                if !value.is_finite() {
                    return Err(LiveInputError::NonFinite {
                        field,
                        joint: names[i].to_string(),
                        value,
                    });
                }
                if value.abs() > limit {
                    return Err(LiveInputError::OutOfRange {
                        field,
                        unit,
                        joint: names[i].to_string(),
                        value,
                        limit,
                    });
                }
            }
        }
        Ok(())
    }

    /// Where each of the arm's and the fingers' joints is among `names` (allocates: once per
    /// distinct name list).
    fn match_names(&self, names: &[&str]) -> Result<NameMatch, LiveInputError> {
        if names.len() > MAX_NAMES {
            return Err(LiveInputError::TooManyNames {
                names: names.len(),
                max: MAX_NAMES,
            });
        }
        for (i, name) in names.iter().enumerate() {
            if names[..i].contains(name) {
                return Err(LiveInputError::DuplicateName {
                    joint: (*name).to_string(),
                });
            }
        }
        let find = |joint: &String| {
            names
                .iter()
                .position(|n| n == joint)
                .ok_or_else(|| LiveInputError::MissingJoint {
                    joint: joint.clone(),
                    names: names.len(),
                    listed: names
                        .iter()
                        .take(12)
                        .copied()
                        .collect::<Vec<_>>()
                        .join(", "),
                })
        };
        Ok(NameMatch {
            names: names.iter().map(|n| (*n).to_string()).collect(),
            arm: self
                .config
                .joint_names
                .iter()
                .map(find)
                .collect::<Result<_, _>>()?,
            fingers: self
                .config
                .finger_joints
                .iter()
                .map(find)
                .collect::<Result<_, _>>()?,
        })
    }

    /// Tracks whether each joint's effort moved during the check, and judges at its end.
    fn effort_check(&mut self, t: f64) {
        if self.checked {
            return;
        }
        if self.counts.accepted == 1 {
            self.first_effort.copy_from_slice(&self.tau);
        }
        for ((varied, first), tau) in self
            .effort_varied
            .iter_mut()
            .zip(&self.first_effort)
            .zip(&self.tau)
        {
            *varied |= tau != first;
        }
        // 1 µs of slack: a stamp of 1.7e9 s (ROS time) carries 0.24 µs of float rounding, so
        // the sample 50 ms after the first may read 49.99995 ms.
        if t + 1e-6 < self.config.effort_check_time {
            return;
        }
        self.checked = true;
        if let Some(j) = self.effort_varied.iter().position(|v| !v) {
            let hint = if self.config.effort_hint.is_empty() {
                EFFORT_HINT.to_string()
            } else {
                self.config.effort_hint.clone()
            };
            self.latch(LiveFault::ConstantEffort {
                joint: self.config.joint_names[j].clone(),
                value: self.first_effort[j],
                window: self.config.effort_check_time,
                hint,
            });
        }
    }

    /// Starts the tick at `now` (the stamps' clock, s): records its timing, fires the watchdog
    /// when the newest fresh sample arrived more than the deadline ago, and says what the tick
    /// may do. On [`TickPlan::Zero`] the command already is zero joint velocity.
    pub fn begin_tick(&mut self, now: f64) -> TickPlan {
        let mut timing = TickTiming {
            now,
            ..TickTiming::default()
        };
        if let Some(last) = self.last_tick {
            let period = now - last;
            let jitter = (period - self.config.period).abs();
            self.timing.period.add(period);
            self.timing.jitter.add(jitter);
            timing.period = Some(period);
            timing.jitter = Some(jitter);
        }
        self.last_tick = Some(now);
        self.ticks += 1;
        self.last_tick_acted = false;
        if let Some((stamp, arrival)) = self.newest {
            self.timing.sample_age.add(now - stamp);
            timing.sample_age = Some(now - stamp);
            let age = now - arrival;
            // Written as the condition to go on, so that a NaN time fires the watchdog.
            let in_time = age <= self.config.deadline();
            if !in_time && self.phase() != Phase::Stopped {
                self.latch(LiveFault::Watchdog {
                    age,
                    deadline: self.config.deadline(),
                    periods: self.config.watchdog_periods,
                });
            }
        }
        let plan = match self.phase() {
            Phase::Running if self.fresh => {
                self.last_tick_acted = true;
                TickPlan::Act
            }
            Phase::Running => TickPlan::Hold,
            Phase::Waiting | Phase::Checking | Phase::Fault | Phase::Stopped => {
                self.command.joint_velocity.fill(0.0);
                TickPlan::Zero
            }
        };
        timing.plan = plan;
        self.last_timing = timing;
        plan
    }

    /// The last tick's command left at `sent` (the stamps' clock, s): the latency from the
    /// stamp of the sample it was computed from, when it was computed by that tick.
    pub fn mark_sent(&mut self, sent: f64) {
        if self.last_tick_acted {
            if let Some(stamp) = self.acted_stamp {
                self.timing.latency.add(sent - stamp);
                self.last_timing.latency = Some(sent - stamp);
            }
        }
    }

    /// Stops the arm from outside (a stop topic, a signal): latched, zero from the next tick
    /// on (and at once in [`LiveArm::command`]). The first reason is kept.
    pub fn stop(&mut self, reason: &str) {
        if self.stopped.is_none() {
            self.stopped = Some(reason.to_string());
        }
        self.command.joint_velocity.fill(0.0);
    }

    /// Latches `fault` (the first one is kept) and zeroes the command at once.
    pub fn latch(&mut self, fault: LiveFault) {
        if self.fault.is_none() && self.stopped.is_none() {
            self.fault = Some(fault);
        }
        self.command.joint_velocity.fill(0.0);
    }

    /// Where the loop stands.
    pub fn phase(&self) -> Phase {
        if self.stopped.is_some() {
            Phase::Stopped
        } else if self.fault.is_some() {
            Phase::Fault
        } else if self.newest.is_none() {
            Phase::Waiting
        } else if !self.checked {
            Phase::Checking
        } else {
            Phase::Running
        }
    }

    /// The command to send: the last one the loop applied, or zero joint velocity.
    pub fn command(&self) -> &Command {
        &self.command
    }

    /// Sets the finger target of the command (held through a zero command).
    pub fn hold_finger(&mut self, finger: f64) {
        if finger.is_finite() {
            self.command.finger = finger.clamp(0.0, 1.0);
        }
    }

    /// Ticks begun.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The last tick's timing (its latency once [`LiveArm::mark_sent`] was called).
    pub fn last_timing(&self) -> &TickTiming {
        &self.last_timing
    }

    /// The latched fault.
    pub fn fault(&self) -> Option<&LiveFault> {
        self.fault.as_ref()
    }

    /// The stop's reason.
    pub fn stopped(&self) -> Option<&str> {
        self.stopped.as_deref()
    }

    /// What became of the offered samples.
    pub fn counts(&self) -> InputCounts {
        self.counts
    }

    /// The loop's timing so far.
    pub fn timing(&self) -> &LoopTiming {
        &self.timing
    }

    /// The stamp of the first accepted sample: the loop's t = 0.
    pub fn t0_stamp(&self) -> Option<f64> {
        self.t0_stamp
    }

    /// Stamp of the newest accepted sample.
    pub fn newest_stamp(&self) -> Option<f64> {
        self.newest.map(|(s, _)| s)
    }
}

impl Plant for LiveArm {
    type Truth = ();
    type Error = LiveFault;

    fn dof(&self) -> usize {
        self.config.joint_names.len()
    }

    fn period(&self) -> f64 {
        self.config.period
    }

    fn time(&self) -> f64 {
        match (self.newest, self.t0_stamp) {
            (Some((stamp, _)), Some(t0)) => stamp - t0,
            _ => 0.0,
        }
    }

    fn sample(&self) -> SensorSample<'_> {
        SensorSample {
            t: self.time(),
            q: &self.q,
            qd: &self.qd,
            tau_s: &self.tau,
            finger_closure: self.finger_closure,
        }
    }

    /// Keeps `command` for the transport, scaled down uniformly (the direction kept) when a
    /// joint exceeds its velocity limit; the sample counts as acted on.
    ///
    /// # Errors
    /// A non-finite value, or a command of another length: latched as [`LiveFault::Command`],
    /// the command zero.
    fn apply(&mut self, command: &Command) -> Result<(), LiveFault> {
        self.fresh = false;
        self.acted_stamp = self.newest.map(|(s, _)| s);
        let bad =
            command
                .joint_velocity
                .iter()
                .position(|v| !v.is_finite())
                .map(|j| ("joint_velocity", j, command.joint_velocity[j]))
                .or((!command.finger.is_finite()).then_some(("finger", 0, command.finger)))
                .or(
                    (command.joint_velocity.len() != self.command.joint_velocity.len())
                        .then_some(("joint_velocity", command.joint_velocity.len(), f64::NAN)),
                );
        if let Some((field, joint, value)) = bad {
            let fault = LiveFault::Command {
                field,
                joint,
                value,
            };
            self.latch(fault.clone());
            return Err(fault);
        }
        let mut scale: f64 = 1.0;
        for (v, limit) in command
            .joint_velocity
            .iter()
            .zip(&self.config.velocity_limits)
        {
            // A URDF without a usable limit: the physical range of a real arm's joint speed.
            let limit = if limit.is_finite() && *limit > 0.0 {
                *limit
            } else {
                MAX_ABS_QD
            };
            if v.abs() > limit {
                scale = scale.min(limit / v.abs());
            }
        }
        for (out, v) in self
            .command
            .joint_velocity
            .iter_mut()
            .zip(&command.joint_velocity)
        {
            *out = v * scale;
        }
        self.command.finger = command.finger.clamp(0.0, 1.0);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NAMES: [&str; 2] = ["j1", "j2"];
    const P: f64 = 0.01;

    fn config() -> LiveConfig {
        let mut c = LiveConfig::new(
            NAMES.iter().map(|s| s.to_string()).collect(),
            P,
            vec![1.0, 0.5],
        );
        c.effort_check_time = 0.0;
        c
    }

    fn arm() -> LiveArm {
        LiveArm::new(config()).unwrap()
    }

    /// Offers a well-formed message of `NAMES` at `stamp`, arriving 1 ms later.
    fn offer(arm: &mut LiveArm, stamp: f64, q: [f64; 2]) -> Result<(), Ignored> {
        arm.offer(
            stamp,
            stamp + 0.001,
            &NAMES,
            &q,
            &[0.0; 2],
            &[1.0 + stamp, 2.0 - stamp],
        )
        .unwrap()
    }

    #[test]
    fn duplicate_out_of_order_and_stale_stamps_are_ignored_and_counted() {
        let mut a = arm();
        assert_eq!(offer(&mut a, 10.0, [0.1, 0.2]), Ok(()));
        assert_eq!(offer(&mut a, 10.0, [0.3, 0.3]), Err(Ignored::Duplicate));
        assert_eq!(offer(&mut a, 9.99, [0.4, 0.4]), Err(Ignored::OutOfOrder));
        // Arrived 25 ms after its stamp: beyond the 20 ms deadline.
        let stale = a.offer(10.01, 10.035, &NAMES, &[0.5; 2], &[0.0; 2], &[1.0; 2]);
        assert_eq!(stale.unwrap(), Err(Ignored::Stale));
        // None of them replaced the newest sample.
        assert_eq!(a.sample().q, &[0.1, 0.2]);
        assert_eq!(a.newest_stamp(), Some(10.0));
        assert_eq!(
            a.counts(),
            InputCounts {
                accepted: 1,
                duplicate: 1,
                out_of_order: 1,
                stale: 1
            }
        );
        // Just inside the deadline is fresh.
        let fresh = a.offer(10.02, 10.04, &NAMES, &[0.6; 2], &[0.0; 2], &[1.0; 2]);
        assert_eq!(fresh.unwrap(), Ok(()));
        assert_eq!((a.sample().t, a.sample().q[0]), (10.02 - 10.0, 0.6));
        assert!(a.fault().is_none());
        assert_eq!(Ignored::OutOfOrder.as_str(), "out_of_order");
    }

    #[test]
    fn bad_values_are_typed_errors_naming_joint_and_field_and_latch_a_fault() {
        type Case = ([f64; 2], [f64; 2], [f64; 2], &'static str, &'static str);
        let cases: [Case; 5] = [
            ([0.0, f64::NAN], [0.0; 2], [1.0; 2], "position", "j2"),
            ([0.0; 2], [0.0; 2], [f64::INFINITY, 1.0], "effort", "j1"),
            ([0.0; 2], [11.0, 0.0], [1.0; 2], "velocity", "j1"),
            ([0.0, 1.0e4], [0.0; 2], [1.0; 2], "position", "j2"),
            ([0.0; 2], [0.0; 2], [1.0, 600.0], "effort", "j2"),
        ];
        for (q, qd, tau, field, joint) in cases {
            let mut a = arm();
            offer(&mut a, 1.0, [0.1, 0.2]).unwrap();
            assert_eq!(a.begin_tick(1.002), TickPlan::Act);
            a.apply(&Command {
                joint_velocity: vec![0.3, 0.1],
                finger: 0.4,
            })
            .unwrap();
            let e = a.offer(1.01, 1.011, &NAMES, &q, &qd, &tau).unwrap_err();
            assert_eq!((e.field(), e.joint()), (field, Some(joint)), "{e}");
            assert!(e.to_string().contains(&format!("joint {joint}")), "{e}");
            // Latched: zero joint velocity at once, the finger target held, no motion again.
            assert_eq!(a.phase(), Phase::Fault);
            assert_eq!(a.command().joint_velocity, vec![0.0, 0.0]);
            assert_eq!(a.command().finger, 0.4);
            assert!(
                matches!(a.fault(), Some(LiveFault::Input(x)) if x.to_string() == e.to_string())
            );
            offer(&mut a, 1.02, [0.1, 0.2]).unwrap();
            assert_eq!(a.begin_tick(1.022), TickPlan::Zero);
        }
        let mut a = arm();
        let e = a
            .offer(f64::NAN, 1.0, &NAMES, &[0.0; 2], &[0.0; 2], &[1.0; 2])
            .unwrap_err();
        assert_eq!(e.field(), "stamp");
    }

    #[test]
    fn missing_joints_lengths_and_duplicate_names_are_refused() {
        let mut a = arm();
        let e = a
            .offer(1.0, 1.0, &["j1", "x"], &[0.0; 2], &[0.0; 2], &[1.0; 2])
            .unwrap_err();
        assert!(
            matches!(&e, LiveInputError::MissingJoint { joint, .. } if joint == "j2"),
            "{e}"
        );
        assert_eq!(e.field(), "name");
        let mut a = arm();
        let e = a
            .offer(1.0, 1.0, &NAMES, &[0.0; 2], &[0.0; 2], &[])
            .unwrap_err();
        assert!(
            matches!(&e, LiveInputError::Length { field: "effort", got: 0, names: 2, joint } if joint == "j1"),
            "{e}"
        );
        let mut a = arm();
        let e = a
            .offer(
                1.0,
                1.0,
                &["j1", "j2", "j1"],
                &[0.0; 3],
                &[0.0; 3],
                &[1.0; 3],
            )
            .unwrap_err();
        assert!(matches!(&e, LiveInputError::DuplicateName { joint } if joint == "j1"));
        let many: Vec<String> = (0..=MAX_NAMES).map(|i| format!("n{i}")).collect();
        let many: Vec<&str> = many.iter().map(String::as_str).collect();
        let v = vec![0.0; many.len()];
        let e = LiveArm::new(config())
            .unwrap()
            .offer(1.0, 1.0, &many, &v, &v, &v)
            .unwrap_err();
        assert!(matches!(e, LiveInputError::TooManyNames { .. }));
    }

    #[test]
    fn names_in_another_order_and_extra_joints_are_matched_by_name() {
        let mut c = config();
        c.finger_joints = vec!["f1".into(), "f2".into()];
        let mut a = LiveArm::new(c).unwrap();
        let closed = 80f64.to_radians();
        let names = ["f2", "tip", "j2", "f1", "j1"];
        let q = [0.5 * closed, 9.0, 0.2, 0.25 * closed, 0.1];
        let tau = [0.0, 0.0, 2.0, 0.0, 1.0];
        a.offer(1.0, 1.0, &names, &q, &[0.0; 5], &tau)
            .unwrap()
            .unwrap();
        assert_eq!(a.sample().q, &[0.1, 0.2]);
        assert_eq!(a.sample().tau_s, &[1.0, 2.0]);
        assert!((a.sample().finger_closure - 0.375).abs() < 1e-12);
        // Another order later is matched again.
        a.offer(
            1.01,
            1.01,
            &["j1", "j2", "f1", "f2"],
            &[0.3, 0.4, 0.0, 0.0],
            &[0.0; 4],
            &[1.0; 4],
        )
        .unwrap()
        .unwrap();
        assert_eq!((a.sample().q[1], a.sample().finger_closure), (0.4, 0.0));
        // A finger's position is checked too.
        let e = a
            .offer(
                1.02,
                1.02,
                &["j1", "j2", "f1", "f2"],
                &[0.0, 0.0, f64::NAN, 0.0],
                &[0.0; 4],
                &[1.0; 4],
            )
            .unwrap_err();
        assert_eq!((e.field(), e.joint()), ("position", Some("f1")));
    }

    #[test]
    fn the_watchdog_zeroes_the_command_at_the_first_tick_past_its_deadline() {
        let mut a = arm();
        offer(&mut a, 5.0, [0.1, 0.2]).unwrap();
        assert_eq!(a.begin_tick(5.002), TickPlan::Act);
        a.apply(&Command {
            joint_velocity: vec![0.2, 0.1],
            finger: 0.0,
        })
        .unwrap();
        // The sample arrived at 5.001; the deadline is 20 ms: the ticks at 5.012 and 5.021 hold
        // the command, the one at 5.0211 is past it.
        assert_eq!(a.begin_tick(5.012), TickPlan::Hold);
        assert_eq!(a.command().joint_velocity, vec![0.2, 0.1]);
        assert_eq!(a.begin_tick(5.021), TickPlan::Hold);
        assert_eq!(a.begin_tick(5.0211), TickPlan::Zero);
        assert_eq!(a.command().joint_velocity, vec![0.0, 0.0]);
        match a.fault() {
            Some(LiveFault::Watchdog { age, deadline, .. }) => {
                assert!((age - 0.0201).abs() < 1e-9 && (deadline - 0.02).abs() < 1e-12);
            }
            other => panic!("{other:?}"),
        }
        // Latched: a fresh sample does not bring motion back.
        offer(&mut a, 5.03, [0.1, 0.2]).unwrap();
        assert_eq!(a.begin_tick(5.031), TickPlan::Zero);
        // Before a first sample there is nothing to watch: waiting, zero, no fault.
        let mut b = arm();
        for k in 0..10 {
            assert_eq!(b.begin_tick(k as f64), TickPlan::Zero);
        }
        assert_eq!((b.phase(), b.fault()), (Phase::Waiting, None));
    }

    #[test]
    fn a_constant_effort_is_refused_before_any_motion() {
        let mut c = config();
        c.effort_check_time = 0.05;
        c.effort_hint = "set torque_parameters/publish_torque_with_gravity_compensation".into();
        let mut a = LiveArm::new(c.clone()).unwrap();
        for k in 0..=5 {
            let s = 1.0 + k as f64 * P;
            // j2's effort never changes.
            a.offer(s, s, &NAMES, &[0.0; 2], &[0.0; 2], &[k as f64 * 0.01, 3.5])
                .unwrap()
                .unwrap();
            let plan = a.begin_tick(s + 0.001);
            if k < 5 {
                assert_eq!((plan, a.phase()), (TickPlan::Zero, Phase::Checking));
            } else {
                assert_eq!((plan, a.phase()), (TickPlan::Zero, Phase::Fault));
            }
        }
        let message = a.fault().unwrap().to_string();
        assert!(
            message.starts_with("effort of joint j2 constant at 3.5 N m over 0.05 s: ")
                && message.ends_with(&c.effort_hint),
            "{message}"
        );
        // Efforts that vary pass the check and the loop runs.
        let mut a = LiveArm::new(c).unwrap();
        for k in 0..=5 {
            let s = 1.0 + k as f64 * P;
            let tau = [k as f64 * 0.01, 3.5 + k as f64 * 1e-3];
            a.offer(s, s, &NAMES, &[0.0; 2], &[0.0; 2], &tau)
                .unwrap()
                .unwrap();
        }
        assert_eq!(a.begin_tick(1.051), TickPlan::Act);
        assert!(a.fault().is_none());
    }

    #[test]
    fn stop_is_latched_and_keeps_its_first_reason() {
        let mut a = arm();
        offer(&mut a, 1.0, [0.0; 2]).unwrap();
        assert_eq!(a.begin_tick(1.001), TickPlan::Act);
        a.apply(&Command {
            joint_velocity: vec![0.5, 0.2],
            finger: 0.1,
        })
        .unwrap();
        a.stop("SIGINT");
        assert_eq!(a.command().joint_velocity, vec![0.0, 0.0]);
        a.stop("stop topic");
        offer(&mut a, 1.01, [0.0; 2]).unwrap();
        assert_eq!(a.begin_tick(1.011), TickPlan::Zero);
        // No watchdog fault over a stopped loop either.
        assert_eq!(a.begin_tick(2.0), TickPlan::Zero);
        assert_eq!(
            (a.phase(), a.stopped(), a.fault()),
            (Phase::Stopped, Some("SIGINT"), None)
        );
    }

    #[test]
    fn commands_are_scaled_into_the_velocity_limits_and_never_non_finite() {
        let mut a = arm();
        offer(&mut a, 1.0, [0.0; 2]).unwrap();
        a.begin_tick(1.001);
        // j2 asks for twice its 0.5 rad/s: both joints are halved, the direction kept.
        a.apply(&Command {
            joint_velocity: vec![0.4, -1.0],
            finger: 1.7,
        })
        .unwrap();
        assert_eq!(a.command().joint_velocity, vec![0.2, -0.5]);
        assert_eq!(a.command().finger, 1.0);
        let e = a
            .apply(&Command {
                joint_velocity: vec![0.1, f64::NAN],
                finger: 0.0,
            })
            .unwrap_err();
        assert!(
            matches!(e, LiveFault::Command { field: "joint_velocity", joint: 1, value } if value.is_nan()),
            "{e}"
        );
        assert_eq!(a.command().joint_velocity, vec![0.0, 0.0]);
        assert_eq!(a.phase(), Phase::Fault);
    }

    #[test]
    fn the_latency_is_measured_only_for_commands_computed_by_their_tick() {
        let mut a = arm();
        offer(&mut a, 1.0, [0.0; 2]).unwrap();
        a.begin_tick(1.004);
        a.apply(&Command::new(2)).unwrap();
        a.mark_sent(1.005);
        assert_eq!(
            a.last_timing().latency.map(|l| (l * 1e6).round()),
            Some(5000.0)
        );
        // A held command is not the effect of a new sample.
        a.begin_tick(1.014);
        a.mark_sent(1.015);
        assert_eq!(a.last_timing().latency, None);
        assert_eq!(a.timing().latency.count(), 1);
        assert_eq!(a.timing().period.count(), 1);
        assert_eq!(a.ticks(), 2);
        assert!((a.last_timing().sample_age.unwrap() - 0.014).abs() < 1e-12);
        assert!((a.last_timing().jitter.unwrap()).abs() < 1e-12);
    }

    #[test]
    fn configurations_out_of_range_are_refused() {
        let mut c = config();
        c.period = 0.0;
        assert!(LiveArm::new(c).unwrap_err().contains("period"));
        let mut c = config();
        c.velocity_limits.pop();
        assert!(LiveArm::new(c).is_err());
        let mut c = config();
        c.finger_joints = vec!["j1".into()];
        assert!(LiveArm::new(c).unwrap_err().contains("named twice"));
        let mut c = config();
        c.effort_check_time = f64::NAN;
        assert!(LiveArm::new(c).is_err());
    }
}
