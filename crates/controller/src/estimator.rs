//! The tactile estimator: joint torques -> bias-corrected torques -> hand-frame wrench, with a
//! low-pass, the paper's threshold filter, the Jacobian's conditioning and a per-axis uncertainty.

use tg_calibration::{BiasModel, BiasWorkspace};
use tg_kinematics::nalgebra::{Isometry3, Matrix6xX, Vector6};
use tg_kinematics::{rotate6, Conditioning, Damping, KinematicsError, Robot, Workspace};

use crate::error::{ControllerError, FaultReason};
use crate::momentum::MomentumObserver;
use crate::params::{ClosingParams, ControllerParams, EstimatorParams, MotionModel};

/// One tick's wrench estimate. Wrenches are `[f; tau]` about the hand origin (N, N m); the sensed
/// wrench is the reaction of the environment on the hand (pushing along hand +z gives f_z < 0).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct WrenchReading {
    /// The wrench the laws use: hand frame, low-passed, then thresholded per axis.
    pub hand: Vector6<f64>,
    /// Hand frame, low-passed, before the threshold (what the force limits watch).
    pub hand_filtered: Vector6<f64>,
    /// Hand frame, straight from the tared torques (no low-pass, no threshold; untared while
    /// the tare averages).
    pub hand_raw: Vector6<f64>,
    /// Base frame, straight from the tared torques.
    pub base: Vector6<f64>,
    /// Standard deviation of each component of `hand_raw` from the bias model's predictive
    /// uncertainty at this tick's (q, qd) ([`BiasModel::predict_with_std`]),
    /// sqrt(diag(R6 M diag(sigma^2) M^T R6^T)), N and N m. It ignores the low-pass (conservative
    /// for white noise, exact for a slowly varying calibration error).
    pub sigma_hand: Vector6<f64>,
    /// The part of `sigma_hand` beyond the model's typical held-out residual: the same
    /// propagation of max(0, sigma_tick^2 - residual_std^2) per joint. Zero for models whose
    /// uncertainty does not depend on the input; an ensemble reports its members' disagreement
    /// here where it extrapolates. The contact detector's evidence threshold grows with it.
    pub sigma_excess_hand: Vector6<f64>,
    /// How well-posed the wrench solve was.
    pub conditioning: Conditioning,
    /// The reading is relative to a zero taken in free space (`estimator.tare_time` or
    /// `estimator.zero_tracking_time` non-zero): a force that stays on is then something new,
    /// not the sensors' drift since the start. Without one, the drift is itself a steady force.
    pub zeroed: bool,
}

impl WrenchReading {
    /// The controller's contact test: the thresholded hand force or torque is above
    /// `closing.contact_force` / `contact_torque`, each raised by `contact_sigma` times the
    /// norm of the excess sigma of its three components. Evidence, not a fixed number: where
    /// the calibration is less sure than usual (an ensemble extrapolating), the reading must
    /// stand further above its uncertainty. Offline estimation of a log uses the same test.
    pub fn contact(&self, closing: &ClosingParams) -> bool {
        self.hand.fixed_rows::<3>(0).norm() > self.force_threshold(closing)
            || self.hand.fixed_rows::<3>(3).norm() > self.torque_threshold(closing)
    }

    /// The force the steady-push test needs, for a touch too light for
    /// [`contact`](Self::contact): [`FREE_SPACE_FRACTION`] of the contact test's force
    /// threshold (its evidence term included), N; `None` where the test does not apply (the
    /// reading is not [`zeroed`](Self::zeroed), or `closing.contact_sustained_time` is 0).
    /// In free space the zero tracking pulls the reading below that same fraction, so a force
    /// that stays above it is not drift: a light object that slides under the push (0.9 N of
    /// friction for the slim can, under the 1.5 N contact force) is felt by it.
    /// [`ContactDetector`](crate::ContactDetector) holds it against the force smoothed over a
    /// fifth of the sustained time.
    pub fn steady_push_threshold(&self, closing: &ClosingParams) -> Option<f64> {
        (self.zeroed && closing.contact_sustained_time > 0.0)
            .then(|| FREE_SPACE_FRACTION * self.force_threshold(closing))
    }

    /// |f| the contact test needs: `contact_force` raised by `contact_sigma` times the norm of
    /// the excess sigma of the force components, N.
    fn force_threshold(&self, c: &ClosingParams) -> f64 {
        c.contact_force + c.contact_sigma * self.sigma_excess_hand.fixed_rows::<3>(0).norm()
    }

    /// |tau| the contact test needs, likewise, N m.
    fn torque_threshold(&self, c: &ClosingParams) -> f64 {
        c.contact_torque + c.contact_sigma * self.sigma_excess_hand.fixed_rows::<3>(3).norm()
    }
}

/// The fraction of the contact thresholds below which the hand counts as in free space: the
/// zero tracking follows the reading under it and may move the zero by at most that much, and
/// a reading held above it for `closing.contact_sustained_time` is a steady push
/// ([`WrenchReading::steady_push_threshold`]).
pub const FREE_SPACE_FRACTION: f64 = 0.5;

/// The gain a of the exact discretisation y += a (x - y) of a first-order low-pass at
/// `cutoff_hz` sampled every `dt` s (1: no filtering, for a cutoff of 0), so that its time
/// constant is the same at every rate.
pub fn low_pass_gain(cutoff_hz: f64, dt: f64) -> f64 {
    if cutoff_hz > 0.0 {
        1.0 - (-2.0 * std::f64::consts::PI * cutoff_hz * dt).exp()
    } else {
        1.0
    }
}

/// The gain 1 - exp(-dt / T) of a first-order follower y += a (x - y) of time constant
/// `time_constant` > 0 s, over a step of `dt` s: the zero tracking's, and the steady-push
/// test's smoothing.
pub(crate) fn time_constant_gain(time_constant: f64, dt: f64) -> f64 {
    1.0 - (-dt / time_constant).exp()
}

/// The estimator on its own, for replaying logged data from a real arm: one [`update`] per tick.
///
/// Pipeline: tau_bias = bias(q, qd); tau_int = tau_s - tau_bias (the paper's eq.);
/// tau_ext = -tau_int - tau_tare; F_base = (J J^T + lambda^2 I)^-1 J tau_ext (eq. 9, damped near
/// singularities); F_hand = blkdiag(R^T, R^T) F_base (eq. 10); a first-order low-pass
/// (`estimator.low_pass_hz`, exact discretisation, so its time constant is the same at every
/// rate); then the threshold filter: a component below its deadband reads 0, one above passes
/// unchanged. Nothing here allocates after [`TactileEstimator::new`].
///
/// With `estimator.motion = "momentum-observer"` the external torque is the
/// [`MomentumObserver`]'s residual instead: tau_ext = r - tau_tare, r following
/// M(q) qdd + tau_bias - tau_s at the bandwidth `estimator.observer_gain`, with M of the
/// estimator's robot and no acceleration measured. The bias holds the rest of the free-motion
/// torque, C(q, qd) qd + g(q) + friction (training takes only M(q) qdd out of the sensed torque,
/// and the motion-aware kinds predict tau(q, qd, 0)); a kind that cannot express C qd (the
/// model-based regressors) leaves it in the observer's reading as in the quasi-static one. The
/// solve, the low-pass, the threshold, the tare, the zero tracking and the sigma are the same.
///
/// The tare tau_tare is the mean of tau_ext over the first `estimator.tare_time` seconds,
/// per joint: a torque sensor's zero drifts in its own joint, so a zero taken there stays
/// right when the arm moves on to another configuration, where a hand-frame zero would be
/// mapped through the wrong Jacobian (the benchmark's `far` start, `docs/BENCH.md`). The
/// readings are zero while it averages. After it, the zero is tracked in free space
/// (`estimator.zero_tracking_time`) until the caller says the hand may touch something
/// ([`TactileEstimator::hold_zero`]).
///
/// The estimator owns the bias model's [`BiasWorkspace`] (made by the model once, in `new`, and
/// checked against it there) as it owns the kinematics [`Workspace`]: the model itself is only
/// read.
///
/// [`update`]: TactileEstimator::update
///
/// ```
/// use tg_calibration::NoBias;
/// use tg_controller::{ControllerParams, TactileEstimator};
/// use tg_kinematics::Robot;
///
/// let robot = Robot::mico();
/// let q = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
/// let mut g = [0.0; 6];
/// robot.gravity_torques(&q, &mut robot.workspace(), &mut g).unwrap();
/// let bias = NoBias::new(vec![0.05; 6]);
/// let mut est = TactileEstimator::new(robot, bias, &ControllerParams::default(), 1000.0).unwrap();
/// // No bias model: the raw torques (here pure gravity) read as a large wrench.
/// let reading = est.update(&q, &[0.0; 6], &g).unwrap();
/// assert!(reading.hand_raw.fixed_rows::<3>(0).norm() > 1.0);
/// assert!(reading.sigma_hand.iter().all(|s| *s > 0.0));
/// ```
#[derive(Debug)]
pub struct TactileEstimator<B: BiasModel> {
    robot: Robot,
    ws: Workspace,
    bias: B,
    bias_ws: BiasWorkspace,
    damping: Damping,
    deadband: Vector6<f64>,
    /// Low-pass gain per tick, 1 - exp(-2 pi f_c dt); 1 = off.
    low_pass_gain: f64,
    tau_bias: Vec<f64>,
    tau_int: Vec<f64>,
    tau_ext: Vec<f64>,
    tau_std: Vec<f64>,
    filtered: Option<Vector6<f64>>,
    /// Ticks the tare averages over (0 = no tare), ticks seen, and the sums and results of the
    /// averages: per joint of tau_ext (what is subtracted) and of the hand wrench (reported).
    tare_ticks: usize,
    tare_seen: usize,
    tare_tau_sum: Vec<f64>,
    tare_tau: Vec<f64>,
    tare_sum: Vector6<f64>,
    tare: Vector6<f64>,
    /// The tare when it completed: how far tracking has moved the zero is measured from it.
    tare_tau_start: Vec<f64>,
    zero_tracking: ZeroTracking,
    /// Until [`TactileEstimator::hold_zero`]: the hand is in free space as far as the caller knows.
    zero_tracking_armed: bool,
    last: WrenchReading,
    /// The hand pose at the last update's q, from that update's wrench solve.
    hand_pose: Isometry3<f64>,
    /// The momentum observer and its buffers (`estimator.motion = "momentum-observer"`).
    motion: Option<MotionState>,
}

/// What the momentum observer needs besides its own state: M(q) of this tick and its input,
/// the quasi-static external torque tau_bias - tau_s.
#[derive(Debug)]
struct MotionState {
    observer: MomentumObserver,
    mass: Vec<f64>,
    quasi_static: Vec<f64>,
}

/// What one estimator tick computed, for the controller: the reading, and the hand pose and
/// damped wrench map M = (J J^T + lambda^2 I)^-1 J (base frame) of the solve at this tick's q.
/// The map borrows the estimator's workspace: it is this call's, not whatever ran last.
pub(crate) struct Estimate<'e> {
    pub(crate) reading: WrenchReading,
    pub(crate) hand_pose: Isometry3<f64>,
    pub(crate) wrench_map: &'e Matrix6xX<f64>,
}

impl<B: BiasModel> TactileEstimator<B> {
    /// An estimator for `robot` with a bias model, using `params.estimator` and `params.damping`,
    /// run at `rate_hz`.
    ///
    /// # Errors
    /// Invalid parameters or rate, a bias model whose `dof` or `residual_std` does not match the
    /// robot, a negative or non-finite residual std, or a bias model whose
    /// [`BiasModel::workspace`] does not fit its own [`BiasModel::workspace_shape`].
    pub fn new(
        robot: Robot,
        bias: B,
        params: &ControllerParams,
        rate_hz: f64,
    ) -> Result<Self, ControllerError> {
        params.validate()?;
        check_rate(rate_hz)?;
        let n = robot.dof();
        let kind = bias.kind_name();
        let mismatch = |what, actual| ControllerError::BiasModelDimension {
            kind,
            what,
            expected: n,
            actual,
        };
        if bias.dof() != n {
            return Err(mismatch("dof", bias.dof()));
        }
        let std = bias.residual_std();
        if std.len() != n {
            return Err(mismatch("residual_std", std.len()));
        }
        if let Some(i) = std.iter().position(|s| !(s.is_finite() && *s >= 0.0)) {
            return Err(ControllerError::InvalidResidualStd {
                kind,
                joint: robot.joints()[i].name.clone(),
                value: std[i],
            });
        }
        // The one check of the bias workspace: made here by the model itself, so the unchecked
        // per-tick prediction always gets a workspace of its shape.
        let bias_ws = bias.workspace();
        bias.check_workspace(&bias_ws)
            .map_err(|source| ControllerError::BiasWorkspace { kind, source })?;
        let e: &EstimatorParams = &params.estimator;
        let deadband = Vector6::from(e.deadband());
        let dt = 1.0 / rate_hz;
        let low_pass_gain = low_pass_gain(e.low_pass_hz, dt);
        let motion = match e.motion {
            MotionModel::QuasiStatic => None,
            MotionModel::MomentumObserver => Some(MotionState {
                observer: MomentumObserver::new(n, e.observer_gain, rate_hz)?,
                mass: vec![0.0; n * n],
                quasi_static: vec![0.0; n],
            }),
        };
        Ok(TactileEstimator {
            ws: robot.workspace(),
            robot,
            bias,
            bias_ws,
            damping: params.damping.damping(),
            deadband,
            low_pass_gain,
            tau_bias: vec![0.0; n],
            tau_int: vec![0.0; n],
            tau_ext: vec![0.0; n],
            tau_std: vec![0.0; n],
            filtered: None,
            tare_ticks: (e.tare_time * rate_hz).round() as usize,
            tare_seen: 0,
            tare_tau_sum: vec![0.0; n],
            tare_tau: vec![0.0; n],
            tare_sum: Vector6::zeros(),
            tare: Vector6::zeros(),
            tare_tau_start: vec![0.0; n],
            zero_tracking: ZeroTracking {
                gain: if e.zero_tracking_time > 0.0 {
                    time_constant_gain(e.zero_tracking_time, dt)
                } else {
                    0.0
                },
                force_limit: FREE_SPACE_FRACTION * params.closing.contact_force,
                torque_limit: FREE_SPACE_FRACTION * params.closing.contact_torque,
            },
            zero_tracking_armed: true,
            last: WrenchReading::default(),
            hand_pose: Isometry3::identity(),
            motion,
        })
    }

    /// Estimates this tick's wrench from the joint angles `q` (rad), velocities `qd` (rad/s) and
    /// measured joint torques `tau_s` (N m, output-side sensors: at rest tau_s = g(q)).
    ///
    /// # Errors
    /// [`ControllerError::Input`]: a slice of the wrong length or holding a non-finite value, or
    /// a non-finite bias prediction. The filter state is left untouched.
    pub fn update(
        &mut self,
        q: &[f64],
        qd: &[f64],
        tau_s: &[f64],
    ) -> Result<WrenchReading, ControllerError> {
        self.estimate(q, qd, tau_s)
            .map(|e| e.reading)
            .map_err(|reason| ControllerError::Input { reason })
    }

    /// One tick. Only fields are touched after the solve (no `&self` method), so that the
    /// returned map can borrow the workspace while the filter state is updated.
    pub(crate) fn estimate(
        &mut self,
        q: &[f64],
        qd: &[f64],
        tau_s: &[f64],
    ) -> Result<Estimate<'_>, FaultReason> {
        let n = self.robot.dof();
        check_slice("q", q, n)?;
        check_slice("qd", qd, n)?;
        check_slice("tau_s", tau_s, n)?;
        self.bias.predict_with_std(
            q,
            qd,
            &mut self.bias_ws,
            &mut self.tau_bias,
            &mut self.tau_std,
        );
        check_slice("tau_bias", &self.tau_bias, n)?;
        check_slice("tau_std", &self.tau_std, n)?;
        for i in 0..n {
            self.tau_int[i] = tau_s[i] - self.tau_bias[i];
            // The tare is subtracted where the sensors drift, per joint, so it stays right as
            // the configuration changes between the tare and the touch (zero while taring).
            self.tau_ext[i] = -self.tau_int[i] - self.tare_tau[i];
        }
        if let Some(m) = &mut self.motion {
            self.robot
                .mass_matrix(q, &mut self.ws, &mut m.mass)
                .map_err(kinematics_fault)?;
            for i in 0..n {
                m.quasi_static[i] = -self.tau_int[i];
            }
            let r = m.observer.update(&m.mass, qd, &m.quasi_static)?;
            for i in 0..n {
                self.tau_ext[i] = r[i] - self.tare_tau[i];
            }
        }
        let solve = self
            .robot
            .wrench_from_torques_with_uncertainty(
                q,
                &self.tau_ext,
                &self.tau_std,
                &self.damping,
                &mut self.ws,
            )
            .map_err(kinematics_fault)?;
        let (est, sigma_hand) = (solve.estimate, solve.std_hand);
        let hand_pose = solve.hand_pose();
        let sigma_excess_hand = excess_sigma(
            self.bias.residual_std(),
            &self.tau_std,
            &hand_pose,
            solve.wrench_map,
        )?;
        self.hand_pose = hand_pose;
        let zeroed = self.tare_ticks > 0 || self.zero_tracking.gain > 0.0;
        // This tick's reading, given the hand wrench the contact test sees and its filtered one
        // (both zero while taring).
        let reading = |hand: Vector6<f64>, hand_filtered: Vector6<f64>| WrenchReading {
            hand,
            hand_filtered,
            hand_raw: est.hand,
            base: est.base,
            sigma_hand,
            sigma_excess_hand,
            conditioning: est.conditioning,
            zeroed,
        };
        let taring = |seen: usize, ticks: usize| seen < ticks;
        if taring(self.tare_seen, self.tare_ticks) {
            self.tare_sum += est.hand;
            for (sum, tau) in self.tare_tau_sum.iter_mut().zip(&self.tau_ext) {
                *sum += tau;
            }
            self.tare_seen += 1;
            if !taring(self.tare_seen, self.tare_ticks) {
                let count = self.tare_seen as f64;
                self.tare = self.tare_sum / count;
                for (tare, sum) in self.tare_tau.iter_mut().zip(&self.tare_tau_sum) {
                    *tare = sum / count;
                }
                self.tare_tau_start.copy_from_slice(&self.tare_tau);
            }
            self.last = reading(Vector6::zeros(), Vector6::zeros());
            return Ok(Estimate {
                reading: self.last,
                hand_pose,
                wrench_map: solve.wrench_map,
            });
        }
        let filtered = match self.filtered {
            Some(prev) => prev + (est.hand - prev) * self.low_pass_gain,
            // Start from the first sample rather than from zero: no start-up transient.
            None => est.hand,
        };
        self.filtered = Some(filtered);
        if self.zero_tracking_armed {
            self.zero_tracking.step(
                &filtered,
                &self.tau_ext,
                &self.tare_tau_start,
                &mut self.tare_tau,
                solve.wrench_map,
                &hand_pose,
            );
        }
        let mut hand = filtered;
        for k in 0..6 {
            if hand[k].abs() < self.deadband[k] {
                hand[k] = 0.0;
            }
        }
        self.last = reading(hand, filtered);
        Ok(Estimate {
            reading: self.last,
            hand_pose,
            wrench_map: solve.wrench_map,
        })
    }

    /// Writes or reads what changes from tick to tick (not the configuration), for
    /// [`crate::TactileController::snapshot`].
    pub(crate) fn visit_state(&mut self, io: &mut crate::snapshot::StateIo<'_>) {
        io.words(&mut self.tau_bias);
        io.words(&mut self.tau_int);
        io.words(&mut self.tau_ext);
        io.words(&mut self.tau_std);
        io.option(&mut self.filtered, |io, v| io.vec6(v));
        io.count_usize(&mut self.tare_seen);
        io.words(&mut self.tare_tau_sum);
        io.words(&mut self.tare_tau);
        io.vec6(&mut self.tare_sum);
        io.vec6(&mut self.tare);
        io.words(&mut self.tare_tau_start);
        io.flag(&mut self.zero_tracking_armed);
        io.reading_of(&mut self.last);
        io.isometry(&mut self.hand_pose);
        if let Some(m) = &mut self.motion {
            m.observer.visit_state(io);
        }
    }

    /// Forgets the low-pass state and the tare (the next samples start both afresh).
    pub fn reset(&mut self) {
        self.filtered = None;
        self.tare_seen = 0;
        self.tare_tau_sum.fill(0.0);
        self.tare_tau.fill(0.0);
        self.tare_tau_start.fill(0.0);
        self.zero_tracking_armed = true;
        self.tare_sum = Vector6::zeros();
        self.tare = Vector6::zeros();
        self.last = WrenchReading::default();
        if let Some(m) = &mut self.motion {
            m.observer.reset();
        }
    }

    /// How the estimator treats the arm's motion (`estimator.motion`).
    pub fn motion(&self) -> MotionModel {
        match self.motion {
            Some(_) => MotionModel::MomentumObserver,
            None => MotionModel::QuasiStatic,
        }
    }

    /// The momentum observer, with `estimator.motion = "momentum-observer"`: its
    /// [`MomentumObserver::residual`] is the last tick's external joint torque before the tare.
    pub fn observer(&self) -> Option<&MomentumObserver> {
        self.motion.as_ref().map(|m| &m.observer)
    }

    /// Stops the zero tracking until the next [`TactileEstimator::reset`]: from now on the hand
    /// may touch something. The controller calls it at the confirmed contact (and whenever it
    /// leaves the approach), the offline estimator at its first contact event; a loop of your
    /// own that drives the estimator should do the same.
    pub fn hold_zero(&mut self) {
        self.zero_tracking_armed = false;
    }

    /// Whether the zero is still tracked in free space (tracking on, not yet held).
    pub fn tracking_zero(&self) -> bool {
        self.zero_tracking_armed && self.zero_tracking.gain > 0.0
    }

    /// Whether the estimator is still averaging its tare (its readings are zero meanwhile).
    pub fn taring(&self) -> bool {
        self.tare_seen < self.tare_ticks
    }

    /// The hand wrench the tare removed, at the pose where it was taken (zero until the tare is
    /// complete or without one). Elsewhere the tare removes [`TactileEstimator::tare_torques`].
    pub fn tare(&self) -> &Vector6<f64> {
        &self.tare
    }

    /// The zero per joint, N m, subtracted from every tick's tau_ext: the tare (the mean of
    /// tau_ext over it), as the zero tracking has moved it since (zero while taring, or with
    /// neither).
    pub fn tare_torques(&self) -> &[f64] {
        &self.tare_tau
    }

    /// The last reading.
    pub fn last(&self) -> &WrenchReading {
        &self.last
    }

    /// tau_bias of the last update, N m.
    pub fn tau_bias(&self) -> &[f64] {
        &self.tau_bias
    }

    /// The bias model's predictive standard deviation per joint at the last update, N m.
    pub fn tau_std(&self) -> &[f64] {
        &self.tau_std
    }

    /// tau_int = tau_s - tau_bias of the last update, N m.
    pub fn tau_int(&self) -> &[f64] {
        &self.tau_int
    }

    /// Pose of the hand frame in the base frame at the last update's q (the identity before the
    /// first), as that update's wrench solve computed it.
    pub fn hand_pose(&self) -> Isometry3<f64> {
        self.hand_pose
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The bias model.
    pub fn bias(&self) -> &B {
        &self.bias
    }

    /// The bias model, mutably (for example to swap its weights between episodes). The
    /// estimator keeps the workspace it made for the model in [`TactileEstimator::new`]: a
    /// replacement of another [`tg_calibration::WorkspaceShape`] (kind, widths, ensemble size)
    /// makes every following update fail with a non-finite `tau_bias`
    /// ([`FaultReason::NonFinite`]), never a panic; call
    /// [`TactileEstimator::refresh_bias_workspace`] after such a swap.
    pub fn bias_mut(&mut self) -> &mut B {
        &mut self.bias
    }

    /// Makes a new bias workspace for the current model if the one held no longer fits it
    /// (after [`TactileEstimator::bias_mut`] replaced the model by one of another shape).
    /// Allocates only then; a no-op otherwise.
    ///
    /// # Errors
    /// [`ControllerError::BiasWorkspace`] when the model's own workspace does not fit it.
    pub fn refresh_bias_workspace(&mut self) -> Result<(), ControllerError> {
        if self.bias_ws.fits(self.bias.workspace_shape()) {
            return Ok(());
        }
        let ws = self.bias.workspace();
        self.bias
            .check_workspace(&ws)
            .map_err(|source| ControllerError::BiasWorkspace {
                kind: self.bias.kind_name(),
                source,
            })?;
        self.bias_ws = ws;
        Ok(())
    }

    /// The bias model's workspace (its buffers hold the last update's intermediate values).
    pub fn bias_workspace(&self) -> &BiasWorkspace {
        &self.bias_ws
    }
}

/// Zero tracking (`estimator.zero_tracking_time`). While the caller has not held the zero and
/// the low-passed reading is under half of both contact thresholds, the hand is taken to be in
/// free space: the per-joint zero then follows this tick's tau_ext with a first-order time
/// constant, removing the sensors' drift since the tare and the calibration's slowly varying
/// error along the approach. Below half the threshold no contact can be pending, so a touch
/// stops the tracking before it is confirmed. The change since the tare is capped: it may never
/// hide more than half a contact threshold at the hand, so a contact that builds too slowly to
/// tell from drift (a very soft object) is still felt, at most that much late.
#[derive(Clone, Copy, Debug)]
struct ZeroTracking {
    /// Per-tick gain 1 - exp(-dt / T) (0 = off).
    gain: f64,
    /// Half the contact thresholds, N and N m: the gate and the cap.
    force_limit: f64,
    torque_limit: f64,
}

impl ZeroTracking {
    fn step(
        &self,
        filtered: &Vector6<f64>,
        tau_ext: &[f64],
        tare_start: &[f64],
        tare: &mut [f64],
        wrench_map: &Matrix6xX<f64>,
        hand_pose: &Isometry3<f64>,
    ) {
        let under = |w: &Vector6<f64>| {
            w.fixed_rows::<3>(0).norm() < self.force_limit
                && w.fixed_rows::<3>(3).norm() < self.torque_limit
        };
        if self.gain == 0.0 || !under(filtered) {
            return;
        }
        // The change the step would make since the tare, mapped to the hand as tau_ext is.
        let mut base = Vector6::zeros();
        for (i, col) in wrench_map.column_iter().enumerate() {
            let moved = tare[i] + self.gain * tau_ext[i] - tare_start[i];
            base += col.fixed_rows::<6>(0) * moved;
        }
        let to_hand = hand_pose.rotation.to_rotation_matrix().transpose();
        if !under(&rotate6(to_hand.matrix(), &base)) {
            return;
        }
        for (zero, tau) in tare.iter_mut().zip(tau_ext) {
            *zero += self.gain * tau;
        }
    }
}

/// The fault of a kinematics call on the estimator's own robot and workspace.
fn kinematics_fault(e: KinematicsError) -> FaultReason {
    match e {
        KinematicsError::DimensionMismatch {
            argument,
            expected,
            actual,
        } => FaultReason::WrongLength {
            argument,
            expected,
            actual,
        },
        KinematicsError::NonFiniteInput { argument, index } => {
            FaultReason::NonFinite { argument, index }
        }
        // Nothing else can come out of a checked call on a valid robot and workspace.
        _ => FaultReason::NumericalFailure,
    }
}

/// The hand-frame sigma of the predictive uncertainty beyond the typical residual, from the
/// wrench map of this tick's solve (column i = the base wrench per unit torque at joint i) and
/// the hand pose of the same solve.
fn excess_sigma(
    typical: &[f64],
    tau_std: &[f64],
    hand_pose: &Isometry3<f64>,
    wrench_map: &Matrix6xX<f64>,
) -> Result<Vector6<f64>, FaultReason> {
    let n = tau_std.len();
    check_slice("residual_std", typical, n)?;
    let excess = |i: usize| (tau_std[i].powi(2) - typical[i].powi(2)).max(0.0);
    // Models whose sigma does not depend on the input (all but an ensemble) end here, so
    // the 1 kHz tick pays nothing for them.
    if (0..n).all(|i| excess(i) == 0.0) {
        return Ok(Vector6::zeros());
    }
    let to_hand = hand_pose.rotation.to_rotation_matrix().transpose();
    let mut variance = Vector6::zeros();
    for (i, col) in wrench_map.column_iter().enumerate() {
        let hand = rotate6(to_hand.matrix(), &Vector6::from(col.fixed_rows::<6>(0)));
        variance += hand.component_mul(&hand) * excess(i);
    }
    Ok(variance.map(f64::sqrt))
}

pub(crate) fn check_rate(rate_hz: f64) -> Result<(), ControllerError> {
    if rate_hz.is_finite() && rate_hz > 0.0 {
        Ok(())
    } else {
        Err(ControllerError::InvalidRate { rate_hz })
    }
}

pub(crate) fn check_slice(
    argument: &'static str,
    values: &[f64],
    expected: usize,
) -> Result<(), FaultReason> {
    if values.len() != expected {
        return Err(FaultReason::WrongLength {
            argument,
            expected,
            actual: values.len(),
        });
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(FaultReason::NonFinite { argument, index }),
        None => Ok(()),
    }
}
