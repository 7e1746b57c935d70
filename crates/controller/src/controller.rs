//! The whole controller: estimator, feedback laws, finger closing, grasp status, safety, and the
//! joint velocity command.

use std::fmt;

use tg_calibration::BiasModel;
use tg_kinematics::nalgebra::{Isometry3, Matrix6xX, Vector3, Vector6};
use tg_kinematics::{Robot, STANDARD_GRAVITY};
use tg_plant::{Command, SensorSample};

use crate::closing::{
    closing_rate, convergence_measure, ContactDetector, FingerEvent, FingerMonitor,
    RegulationMonitor,
};
use crate::error::{ControllerError, FailureReason, FaultReason};
use crate::estimator::{TactileEstimator, WrenchReading};
use crate::laws::TactileLaws;
use crate::mapping::{speed_cap_scale, JointVelocityMapper, MappingReport};
use crate::params::{ClosingRule, ControllerParams};

/// The measured finger closure a sample may have: 0 open .. 1 = 6800 Kinova units; the
/// simulated fingers reach 1.08 at their joint limit and may read slightly below 0 at rest. A
/// value outside (raw counts, percent, degrees) is in other units: the controller faults rather
/// than decide a grasp on it.
pub const FINGER_CLOSURE_RANGE: (f64, f64) = (-0.1, 1.5);

/// Where the grasp stands, derived from the tactile state and the measured finger closure.
///
/// A successful attempt runs Approaching -> (InContact) -> Closing -> Grasped -> Lifting -> Lifted.
/// `Failed` and `Fault` hold the hand still until [`TactileController::reset`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GraspStatus {
    /// No contact yet: the approach law moves the hand along its z axis at v_dz.
    Approaching,
    /// Contact detected (latched), the finger target has not started to grow (the convergence
    /// rule with errors far from converged, or closing disabled).
    InContact,
    /// The finger target grows.
    Closing,
    /// The fingers stalled short of full closure while in contact: the object is inside the hand.
    /// The hand holds still for `closing.settle_time`.
    Grasped,
    /// Lifting at `lift.speed` along base +z.
    Lifting,
    /// Lifted by `lift.height`; holding.
    Lifted,
    /// The force or torque limit tripped: backing off along the sensed reaction.
    Retreating {
        /// |f| when the limit tripped, N.
        force: f64,
        /// |tau| when the limit tripped, N m.
        torque: f64,
    },
    /// The attempt ended without a lifted object.
    Failed {
        /// Why.
        reason: FailureReason,
    },
    /// The input could not be trusted: zero joint velocity.
    Fault {
        /// Why.
        reason: FaultReason,
    },
}

impl GraspStatus {
    /// A short stable name: `approaching`, `in_contact`, `closing`, `grasped`, `lifting`,
    /// `lifted`, `retreating`, `failed`, `fault`.
    pub fn name(&self) -> &'static str {
        match self {
            GraspStatus::Approaching => "approaching",
            GraspStatus::InContact => "in_contact",
            GraspStatus::Closing => "closing",
            GraspStatus::Grasped => "grasped",
            GraspStatus::Lifting => "lifting",
            GraspStatus::Lifted => "lifted",
            GraspStatus::Retreating { .. } => "retreating",
            GraspStatus::Failed { .. } => "failed",
            GraspStatus::Fault { .. } => "fault",
        }
    }

    /// Whether the object is held (Grasped, Lifting or Lifted).
    pub fn is_holding(&self) -> bool {
        matches!(
            self,
            GraspStatus::Grasped | GraspStatus::Lifting | GraspStatus::Lifted
        )
    }

    /// Whether the attempt was refused at its start (`Failed { SensedAtStart }`): a contact
    /// sensed before the hand had moved `closing.contact_min_travel`.
    pub fn is_refused_at_start(&self) -> bool {
        matches!(
            self,
            GraspStatus::Failed {
                reason: FailureReason::SensedAtStart { .. }
            }
        )
    }

    /// Whether the attempt is over: Lifted, Failed or Fault.
    pub fn is_final(&self) -> bool {
        matches!(
            self,
            GraspStatus::Lifted | GraspStatus::Failed { .. } | GraspStatus::Fault { .. }
        )
    }
}

impl fmt::Display for GraspStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GraspStatus::Retreating { force, torque } => {
                write!(
                    f,
                    "retreating (|f| = {force:.3} N, |tau| = {torque:.4} N m)"
                )
            }
            GraspStatus::Failed { reason } => write!(f, "failed: {reason}"),
            GraspStatus::Fault { reason } => write!(f, "fault: {reason}"),
            other => f.write_str(other.name()),
        }
    }
}

/// Everything the controller knows after a tick, for logging and for the caller's decisions.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerState {
    /// Time of the last accepted sample, s.
    pub t: f64,
    /// The grasp status.
    pub status: GraspStatus,
    /// The wrench estimate (hand wrench, its sigma, conditioning, base wrench).
    pub wrench: WrenchReading,
    /// Predicted bias torques, N m.
    pub tau_bias: Vec<f64>,
    /// tau_int = tau_s - tau_bias, N m.
    pub tau_int: Vec<f64>,
    /// The laws' velocity state `[v; omega]`, hand frame.
    pub velocity_hand: Vector6<f64>,
    /// The commanded hand twist `[v; omega]` after the command stage's scaling, hand frame.
    pub twist_hand: Vector6<f64>,
    /// What the command stage did (scales, conditioning).
    pub mapping: MappingReport,
    /// The finger target closure sent.
    pub finger_target: f64,
    /// The convergence measure of the closing rule, [0, 1].
    pub convergence: f64,
    /// The finger target's rate this tick, full range per second.
    pub closing_rate: f64,
    /// Time contact was detected, s: the tick on which the contact test had held for
    /// `closing.contact_hold_time` (the touch itself began that long before).
    pub t_contact: Option<f64>,
    /// Time the grasp was detected, s.
    pub t_grasped: Option<f64>,
    /// Time the finger target started to grow, s.
    pub t_closing: Option<f64>,
    /// The regulated rule's settled window `[start, end]` that released the fingers, s.
    pub settled_window: Option<(f64, f64)>,
    /// Whether the regulated rule closed on its timeout instead of a settled window.
    pub regulation_timed_out: bool,
    /// Height the hand rose since the lift began, m.
    pub lift_height: f64,
    /// The held object's mass from the calibrated wrench while lifted and holding still, kg:
    /// -mean(f_z base) / g over the hold after `lift.weigh_delay`, updated every tick.
    pub mass_estimate: Option<f64>,
}

impl ControllerState {
    fn new(dof: usize) -> Self {
        ControllerState {
            t: 0.0,
            status: GraspStatus::Approaching,
            wrench: WrenchReading::default(),
            tau_bias: vec![0.0; dof],
            tau_int: vec![0.0; dof],
            velocity_hand: Vector6::zeros(),
            twist_hand: Vector6::zeros(),
            mapping: MappingReport::default(),
            finger_target: 0.0,
            convergence: 0.0,
            closing_rate: 0.0,
            t_contact: None,
            t_grasped: None,
            t_closing: None,
            settled_window: None,
            regulation_timed_out: false,
            lift_height: 0.0,
            mass_estimate: None,
        }
    }
}

/// The paper's tactile grasp controller, one [`step`](TactileController::step) per control tick.
///
/// Per tick: check the sample (lengths, finiteness, time advancing, no gap beyond
/// `safety.input_timeout`) -> [`TactileEstimator`] (bias model, wrench, low-pass, threshold)
/// -> force/torque limit -> contact detection and finger closing ([`ClosingRule`]) -> the
/// feedback laws ([`TactileLaws`]) or the lift, back-off or hold twist -> [`JointVelocityMapper`]
/// (speed caps, singularity slow-down, joint velocity and position limits). Nothing allocates
/// after [`TactileController::new`]. It runs at 1 kHz and at 100 Hz with the same parameters:
/// every parameter is in SI time units and the integrators are exact for any tick length.
///
/// The bias model `B` is generic: the command line uses the calibration crate's `AnyBiasModel`.
///
/// ```
/// use tg_calibration::NoBias;
/// use tg_controller::{Command, ControllerParams, GraspStatus, SensorSample, TactileController};
/// use tg_kinematics::Robot;
///
/// let robot = Robot::mico();
/// let q = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
/// let mut g = [0.0; 6];
/// robot.gravity_torques(&q, &mut robot.workspace(), &mut g).unwrap();
/// // A bias model that knows gravity would go here; with NoBias, feed gravity-free torques.
/// let mut ctrl = TactileController::new(robot, NoBias::new(vec![0.02; 6]), ControllerParams::default(), 1000.0).unwrap();
/// let mut cmd = Command::new(6);
/// let sample = SensorSample { t: 0.0, q: &q, qd: &[0.0; 6], tau_s: &[0.0; 6], finger_closure: 0.0 };
/// let state = ctrl.step(&sample, &mut cmd);
/// assert_eq!(state.status, GraspStatus::Approaching);
/// assert!(state.twist_hand[2] > 0.0); // starting to move along hand +z
///
/// let bad = SensorSample { t: 0.001, q: &[f64::NAN; 6], ..sample };
/// let state = ctrl.step(&bad, &mut cmd);
/// assert_eq!(state.status.name(), "fault");
/// assert!(cmd.joint_velocity.iter().all(|v| *v == 0.0));
/// ```
#[derive(Debug)]
pub struct TactileController<B: BiasModel> {
    params: ControllerParams,
    rate_hz: f64,
    dt: f64,
    estimator: TactileEstimator<B>,
    laws: TactileLaws,
    mapper: JointVelocityMapper,
    state: ControllerState,
    t_prev: Option<f64>,
    t_start: Option<f64>,
    /// Where the hand was (base frame) on the attempt's first tick, for `contact_min_travel`.
    start_position: Option<Vector3<f64>>,
    contact: ContactDetector,
    fingers: FingerMonitor,
    regulation: RegulationMonitor,
    retreat_twist: Vector6<f64>,
    retreat_until: f64,
    lift_start_z: f64,
    /// When the hand reached the lift height, and the running sum and count of the base-frame
    /// vertical force since `lift.weigh_delay` after it.
    t_lifted: Option<f64>,
    weigh: (f64, u64),
    /// This tick's damped wrench map from the estimator's solve, copied (6 x n, no allocation)
    /// so that the phases between the estimate and the mapping may borrow `self` mutably.
    wrench_map: Matrix6xX<f64>,
}

impl<B: BiasModel> TactileController<B> {
    /// A controller for `robot` (base frame = its base link, hand frame = its tip link) with a bias
    /// model and parameters, run at `rate_hz` (1000 in the paper, 100 on a real Mico).
    ///
    /// # Errors
    /// Invalid parameters or rate; a bias model that does not fit the robot.
    pub fn new(
        robot: Robot,
        bias: B,
        params: ControllerParams,
        rate_hz: f64,
    ) -> Result<Self, ControllerError> {
        let estimator = TactileEstimator::new(robot.clone(), bias, &params, rate_hz)?;
        let laws = TactileLaws::new(&params.laws, rate_hz)?;
        let mapper = JointVelocityMapper::new(robot.clone(), &params, rate_hz)?;
        let regulation = RegulationMonitor::new(&params.closing, 1.0 / rate_hz);
        Ok(TactileController {
            state: ControllerState::new(robot.dof()),
            params,
            rate_hz,
            dt: 1.0 / rate_hz,
            estimator,
            laws,
            mapper,
            t_prev: None,
            t_start: None,
            start_position: None,
            contact: ContactDetector::default(),
            fingers: FingerMonitor::default(),
            regulation,
            retreat_twist: Vector6::zeros(),
            retreat_until: 0.0,
            lift_start_z: 0.0,
            t_lifted: None,
            weigh: (0.0, 0),
            wrench_map: Matrix6xX::zeros(robot.dof()),
        })
    }

    /// One control tick: reads `sample`, writes `cmd`, returns the new state. Never fails and
    /// never writes a non-finite command: bad input gives [`GraspStatus::Fault`] and zero joint
    /// velocities (the finger target holds).
    pub fn step(&mut self, sample: &SensorSample<'_>, cmd: &mut Command) -> &ControllerState {
        if matches!(self.state.status, GraspStatus::Fault { .. }) {
            // Also rewrite the finger target: a caller that builds a fresh command each tick
            // must not open the hand (and drop the object) because of a fault.
            cmd.joint_velocity.fill(0.0);
            cmd.finger = self.state.finger_target;
            return &self.state;
        }
        if let Err(reason) = self.tick(sample, cmd) {
            self.state.status = GraspStatus::Fault { reason };
            self.stop_command(cmd);
        }
        &self.state
    }

    /// Back to the start of an attempt: status Approaching, fingers open, filters and velocity
    /// state cleared, faults and failures forgotten. Does not allocate.
    pub fn reset(&mut self) {
        self.estimator.reset();
        self.laws.reset();
        self.fingers.reset();
        self.regulation.reset();
        self.t_lifted = None;
        self.weigh = (0.0, 0);
        // Reuse the torque buffers: reset() may run inside a real-time loop too.
        let mut tau_bias = std::mem::take(&mut self.state.tau_bias);
        let mut tau_int = std::mem::take(&mut self.state.tau_int);
        tau_bias.fill(0.0);
        tau_int.fill(0.0);
        self.state = ControllerState {
            tau_bias,
            tau_int,
            ..ControllerState::new(0)
        };
        self.t_prev = None;
        self.t_start = None;
        self.start_position = None;
        self.contact.reset();
        self.retreat_twist = Vector6::zeros();
    }

    /// Everything that changes from tick to tick, as bytes: the estimator's filters and tare,
    /// the laws' velocity, the contact, finger and regulation monitors, the phase machine and
    /// its timers, and the last state. With the same configuration (robot, bias model,
    /// parameters, rate), [`TactileController::restore`] continues bit-identically from it.
    /// Its size depends on the number of joints only (2,272 bytes for 6), not on how long the
    /// controller ran: what a pickled controller carries.
    ///
    /// Takes `&mut self` because one routine per part both writes and reads the state (so the
    /// two directions cannot disagree); writing changes nothing.
    pub fn snapshot(&mut self) -> Vec<u8> {
        let dof = self.estimator.robot().dof();
        crate::snapshot::write(dof, |io| self.visit_state(io))
    }

    /// Continues from a [`TactileController::snapshot`] of a controller with the same
    /// configuration.
    ///
    /// # Errors
    /// [`ControllerError::Snapshot`]: bytes that are not a snapshot, of another version or
    /// number of joints, cut short or too long, or with a value out of its domain (a flag that
    /// is not 0 or 1, an unknown status). The controller is then reset: never half restored.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), ControllerError> {
        let dof = self.estimator.robot().dof();
        let restored = crate::snapshot::read(bytes, dof, |io| self.visit_state(io));
        if restored.is_err() {
            self.reset();
        }
        restored
    }

    fn visit_state(&mut self, io: &mut crate::snapshot::StateIo<'_>) {
        self.estimator.visit_state(io);
        self.laws.visit_state(io);
        let st = &mut self.state;
        io.word(&mut st.t);
        io.status(&mut st.status);
        io.reading_of(&mut st.wrench);
        io.words(&mut st.tau_bias);
        io.words(&mut st.tau_int);
        io.vec6(&mut st.velocity_hand);
        io.vec6(&mut st.twist_hand);
        io.mapping(&mut st.mapping);
        io.word(&mut st.finger_target);
        io.word(&mut st.convergence);
        io.word(&mut st.closing_rate);
        io.opt_f64(&mut st.t_contact);
        io.opt_f64(&mut st.t_grasped);
        io.opt_f64(&mut st.t_closing);
        io.option(&mut st.settled_window, |io, (a, b)| {
            io.word(a);
            io.word(b);
        });
        io.flag(&mut st.regulation_timed_out);
        io.word(&mut st.lift_height);
        io.opt_f64(&mut st.mass_estimate);
        io.opt_f64(&mut self.t_prev);
        io.opt_f64(&mut self.t_start);
        io.option(&mut self.start_position, |io, p| io.vec3(p));
        self.contact.visit_state(io);
        self.fingers.visit_state(io);
        self.regulation.visit_state(io);
        io.vec6(&mut self.retreat_twist);
        io.word(&mut self.retreat_until);
        io.word(&mut self.lift_start_z);
        io.opt_f64(&mut self.t_lifted);
        io.word(&mut self.weigh.0);
        io.count(&mut self.weigh.1);
        io.matrix(&mut self.wrench_map);
    }

    /// The state after the last tick.
    pub fn state(&self) -> &ControllerState {
        &self.state
    }

    /// The parameters.
    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    /// The control rate, Hz.
    pub fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        self.estimator.robot()
    }

    /// The estimator (its bias model, last reading and hand pose).
    pub fn estimator(&self) -> &TactileEstimator<B> {
        &self.estimator
    }

    /// The estimator, mutably (for example to reach the bias model).
    pub fn estimator_mut(&mut self) -> &mut TactileEstimator<B> {
        &mut self.estimator
    }

    fn stop_command(&mut self, cmd: &mut Command) {
        cmd.joint_velocity.fill(0.0);
        cmd.finger = self.state.finger_target;
        self.laws.reset();
        self.state.velocity_hand = Vector6::zeros();
        self.state.twist_hand = Vector6::zeros();
        self.state.closing_rate = 0.0;
    }

    fn tick(&mut self, s: &SensorSample<'_>, cmd: &mut Command) -> Result<(), FaultReason> {
        let n = self.estimator.robot().dof();
        if cmd.joint_velocity.len() != n {
            return Err(FaultReason::WrongLength {
                argument: "command.joint_velocity",
                expected: n,
                actual: cmd.joint_velocity.len(),
            });
        }
        if !s.t.is_finite() {
            return Err(FaultReason::NonFinite {
                argument: "t",
                index: 0,
            });
        }
        if !s.finger_closure.is_finite() {
            return Err(FaultReason::NonFinite {
                argument: "finger_closure",
                index: 0,
            });
        }
        let (min, max) = FINGER_CLOSURE_RANGE;
        if !(min..=max).contains(&s.finger_closure) {
            return Err(FaultReason::OutOfRange {
                argument: "finger_closure",
                value: s.finger_closure,
                min,
                max,
            });
        }
        if let Some(previous) = self.t_prev {
            if s.t <= previous {
                return Err(FaultReason::TimeNotAdvancing { t: s.t, previous });
            }
            let timeout = self.params.safety.input_timeout;
            if s.t - previous > timeout {
                return Err(FaultReason::InputTimeout {
                    gap: s.t - previous,
                    timeout,
                });
            }
        }
        let estimate = self.estimator.estimate(s.q, s.qd, s.tau_s)?;
        let (reading, hand_pose) = (estimate.reading, estimate.hand_pose);
        self.wrench_map.copy_from(estimate.wrench_map);
        self.t_prev = Some(s.t);
        let t_start = *self.t_start.get_or_insert(s.t);
        let st = &mut self.state;
        st.t = s.t;
        st.wrench = reading;
        st.tau_bias.copy_from_slice(self.estimator.tau_bias());
        st.tau_int.copy_from_slice(self.estimator.tau_int());

        self.check_force_limits(&reading);
        let w = reading.hand;
        let start_position = *self
            .start_position
            .get_or_insert(hand_pose.translation.vector);
        if self.state.t_contact.is_none()
            && !self.state.status.is_refused_at_start()
            && self.contact.update(&self.params.closing, &reading, s.t)
        {
            let travel = (hand_pose.translation.vector - start_position).norm();
            if self.state.status == GraspStatus::Approaching
                && travel < self.params.closing.contact_min_travel
            {
                let force = reading.hand_filtered.fixed_rows::<3>(0).norm();
                self.state.status = GraspStatus::Failed {
                    reason: FailureReason::SensedAtStart { force, travel },
                };
            } else {
                self.state.t_contact = Some(s.t);
            }
        }

        // The zero is tracked only in free space: from the touch on (or any other state) it holds.
        if self.state.t_contact.is_some() || self.state.status != GraspStatus::Approaching {
            self.estimator.hold_zero();
        }

        let twist = match self.state.status {
            GraspStatus::Approaching | GraspStatus::InContact | GraspStatus::Closing => {
                self.grasp_phase(s, t_start, &w)
            }
            GraspStatus::Grasped | GraspStatus::Lifting | GraspStatus::Lifted => {
                self.holding_phase(s, &hand_pose)
            }
            GraspStatus::Retreating { force, torque } => {
                if s.t >= self.retreat_until {
                    self.state.status = GraspStatus::Failed {
                        reason: FailureReason::ForceLimit { force, torque },
                    };
                    Vector6::zeros()
                } else {
                    self.retreat_twist
                }
            }
            GraspStatus::Failed { .. } | GraspStatus::Fault { .. } => Vector6::zeros(),
        };
        if matches!(self.state.status, GraspStatus::Failed { .. }) {
            self.laws.reset();
        }

        let report = self.mapper.map_with_wrench_map(
            s.q,
            &twist,
            &hand_pose,
            &self.wrench_map,
            reading.conditioning,
            &mut cmd.joint_velocity,
        );
        if cmd.joint_velocity.iter().any(|v| !v.is_finite()) {
            return Err(FaultReason::NumericalFailure);
        }
        cmd.finger = self.state.finger_target;
        let st = &mut self.state;
        st.mapping = report;
        st.twist_hand = report.twist_hand;
        st.velocity_hand = self.laws.velocity();
        Ok(())
    }

    /// The force and torque limits watch the low-passed wrench before the threshold.
    fn check_force_limits(&mut self, reading: &WrenchReading) {
        if matches!(
            self.state.status,
            GraspStatus::Retreating { .. } | GraspStatus::Failed { .. } | GraspStatus::Fault { .. }
        ) {
            return;
        }
        let s = &self.params.safety;
        let f: Vector3<f64> = reading.hand_filtered.fixed_rows::<3>(0).into_owned();
        let tau: Vector3<f64> = reading.hand_filtered.fixed_rows::<3>(3).into_owned();
        let (fn_, tn) = (f.norm(), tau.norm());
        if fn_ <= s.force_limit && tn <= s.torque_limit {
            return;
        }
        // Moving along the reaction relieves it; each part at full speed when its own limit
        // tripped, proportionally less otherwise, and fixed for the whole back-off.
        let lin = if fn_ > 0.0 {
            f * (s.retreat_speed * (fn_ / s.force_limit).min(1.0) / fn_)
        } else {
            Vector3::zeros()
        };
        let ang = if tn > 0.0 {
            tau * (s.retreat_angular_speed * (tn / s.torque_limit).min(1.0) / tn)
        } else {
            Vector3::zeros()
        };
        self.retreat_twist = Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z);
        self.retreat_until = self.state.t + s.retreat_time;
        self.state.status = GraspStatus::Retreating {
            force: fn_,
            torque: tn,
        };
        self.laws.reset();
    }

    /// Approaching, InContact, Closing: the laws move the hand, the closing rule drives the
    /// finger target, the measured closure tells a grasp from a miss.
    fn grasp_phase(
        &mut self,
        s: &SensorSample<'_>,
        t_start: f64,
        w: &Vector6<f64>,
    ) -> Vector6<f64> {
        let c = &self.params.closing;
        let Some(t_contact) = self.state.t_contact else {
            self.state.status = GraspStatus::Approaching;
            if s.t - t_start > c.approach_timeout {
                self.state.status = GraspStatus::Failed {
                    reason: FailureReason::NoContact,
                };
                return Vector6::zeros();
            }
            if self.params.laws.align_before_contact {
                return self.run_laws(w);
            }
            // Nothing to align with yet: only the approach law acts, so that the estimate's
            // error in free space does not steer the hand.
            return self.run_laws(&Vector6::new(0.0, 0.0, w[2], 0.0, 0.0, 0.0));
        };
        let set_force = self.params.laws.set_force();
        let convergence = convergence_measure(c, set_force, w);
        let rate = if c.rule == ClosingRule::Regulated && self.state.t_closing.is_none() {
            let filtered = self.estimator.last().hand_filtered;
            let z_error = self.params.laws.z_rotation_error(&filtered);
            if let Some(window) = self
                .regulation
                .update(c, set_force, z_error, s.t, &filtered)
            {
                self.state.settled_window = Some(window);
                c.speed
            } else if s.t - t_contact >= c.regulation_timeout {
                self.state.regulation_timed_out = true;
                c.speed
            } else {
                0.0
            }
        } else {
            closing_rate(c, convergence)
        };
        if rate > 0.0 && self.state.t_closing.is_none() {
            self.state.t_closing = Some(s.t);
        }
        self.state.convergence = convergence;
        self.state.closing_rate = rate;
        self.state.finger_target = (self.state.finger_target + rate * self.dt).min(c.max_closure);
        self.state.status = if self.state.finger_target > 0.0 {
            GraspStatus::Closing
        } else {
            GraspStatus::InContact
        };
        if c.rule != ClosingRule::Disabled && s.t - t_contact > c.grasp_timeout {
            self.state.status = GraspStatus::Failed {
                reason: FailureReason::GraspTimeout,
            };
            return Vector6::zeros();
        }
        if self.state.finger_target > 0.0 {
            match self
                .fingers
                .update(c, s.t, self.state.finger_target, s.finger_closure)
            {
                FingerEvent::FullyClosed => {
                    self.state.status = GraspStatus::Failed {
                        reason: FailureReason::Missed,
                    };
                    return Vector6::zeros();
                }
                FingerEvent::Stalled if s.finger_closure >= c.min_grasp_closure => {
                    self.state.status = GraspStatus::Grasped;
                    self.state.t_grasped = Some(s.t);
                    self.laws.reset();
                    return Vector6::zeros();
                }
                _ => {}
            }
            if !c.approach_while_closing {
                self.laws.reset();
                return Vector6::zeros();
            }
        }
        self.run_laws(w)
    }

    /// Grasped, Lifting, Lifted: the laws are frozen, the fingers keep squeezing, the hand
    /// settles, lifts along base +z, then holds. Fully closed fingers mean the object is gone.
    fn holding_phase(&mut self, s: &SensorSample<'_>, pose: &Isometry3<f64>) -> Vector6<f64> {
        let c = &self.params.closing;
        self.state.closing_rate = c.speed;
        self.state.finger_target =
            (self.state.finger_target + c.speed * self.dt).min(c.max_closure);
        if s.finger_closure >= c.full_closure {
            self.state.status = GraspStatus::Failed {
                reason: FailureReason::Dropped,
            };
            return Vector6::zeros();
        }
        match self.state.status {
            GraspStatus::Grasped => {
                let t_grasped = self.state.t_grasped.unwrap_or(s.t);
                if s.t - t_grasped >= c.settle_time {
                    self.state.status = GraspStatus::Lifting;
                    self.lift_start_z = pose.translation.vector.z;
                }
                Vector6::zeros()
            }
            GraspStatus::Lifting => {
                let lift = &self.params.lift;
                self.state.lift_height = pose.translation.vector.z - self.lift_start_z;
                if self.state.lift_height >= lift.height {
                    self.state.status = GraspStatus::Lifted;
                    self.t_lifted = Some(s.t);
                    return Vector6::zeros();
                }
                // The second half of the lift is at constant speed, the object clear of the
                // table: no inertial force, so it weighs as well as holding still does, and an
                // episode that ends soon after the lift still gets its weight.
                let (height, speed) = (lift.height, lift.speed);
                if self.state.lift_height >= 0.5 * height {
                    self.weigh_tick(pose);
                }
                let v_hand = pose
                    .rotation
                    .inverse_transform_vector(&Vector3::new(0.0, 0.0, speed));
                Vector6::new(v_hand.x, v_hand.y, v_hand.z, 0.0, 0.0, 0.0)
            }
            _ => {
                self.state.lift_height = pose.translation.vector.z - self.lift_start_z;
                let t_lifted = *self.t_lifted.get_or_insert(s.t);
                if s.t - t_lifted >= self.params.lift.weigh_delay {
                    self.weigh_tick(pose);
                }
                Vector6::zeros()
            }
        }
    }

    /// Adds this tick's base-frame vertical force to the mass estimate. The sensed force is the
    /// reaction on the hand: a held mass m reads f_z = -m g in the base frame (z up).
    fn weigh_tick(&mut self, pose: &Isometry3<f64>) {
        let f_hand = self
            .estimator
            .last()
            .hand_filtered
            .fixed_rows::<3>(0)
            .into_owned();
        let f_base = pose.rotation * f_hand;
        self.weigh.0 += f_base.z;
        self.weigh.1 += 1;
        self.state.mass_estimate = Some(-self.weigh.0 / self.weigh.1 as f64 / STANDARD_GRAVITY);
    }

    /// One tick of the laws; the velocity state obeys the hand speed caps too, so it does not
    /// wind up beyond what the command stage lets through.
    fn run_laws(&mut self, w: &Vector6<f64>) -> Vector6<f64> {
        let v = self.laws.step(w);
        let s = &self.params.safety;
        let scale = speed_cap_scale(&v, s.max_linear_speed, s.max_angular_speed);
        if scale < 1.0 {
            self.laws.scale_velocity(scale);
        }
        self.laws.velocity()
    }
}
