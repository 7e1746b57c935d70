//! The generalized momentum observer (De Luca and Mattone, ICRA 2005; Haddadin, De Luca and
//! Albu-Schäffer, "Robot Collisions: A Survey on Detection, Isolation, and Identification",
//! T-RO 2017, Sec. IV; KDL's `ChainExternalWrenchEstimator`): the external joint torque of an
//! arm in motion, with no joint acceleration measured.
//!
//! With p = M(q) qd and the arm's dynamics M qdd + C(q, qd) qd + g(q) + d = tau_s + tau_ext
//! (tau_s the sensed joint torque, d the friction and the sensors' offsets), the residual
//!   r(t) = K_O [p(t) - p(0) - integral (tau_s - b + C^T qd + r) dt]
//! obeys rdot = K_O (tau_ext - r): r is tau_ext through a first-order low-pass of bandwidth
//! K_O. The formula's b is the friction and offsets d alone. The project's bias models predict
//! more: in its convention tau_int = tau_s - b (`TactileEstimator`; at rest tau_s = b), and
//! training takes only M(q) qdd out of the sensed torque of free motion, so a model's
//! b(q, qd) stands for C(q, qd) qd + g(q) + d (the motion-aware kinds predict tau(q, qd, 0),
//! the same). The estimator's quasi-static external torque is e = b - tau_s, and the observer
//! only has to add M(q) qdd to it: with b in that form the integrand is
//! tau_s - b + Mdot qd (C^T qd = Mdot qd - C qd), and no Coriolis term is computed here.
//!
//! # Discretisation: on momentum differences
//! The observer is written on (p_k, M_k) differences rather than with Mdot or C^T qd. Over one
//! tick, p_k - p_{k-1} - integral of Mdot qd = (M_k + M_{k-1}) / 2 (qd_k - qd_{k-1}) for the
//! trapezoidal rule on Mdot qd; so the observer's input over the tick is
//! u_k = (M_k + M_{k-1}) / 2 (qd_k - qd_{k-1}) / dt + e_k with e_k = b - tau_s at tick k, and
//! r follows u through the exact discretisation of the first-order lag,
//! r_k = r_{k-1} + a (u_k - r_{k-1}), a = 1 - exp(-K_O dt). Why: it needs M alone
//! (`Robot::mass_matrix`, the composite-rigid-body algorithm), neither the Coriolis matrix nor Mdot; it is stable at any
//! gain and rate (the explicit Euler form r_k = r_{k-1} + K_O dt (u_k - r_{k-1}) is not once
//! K_O dt > 2, and differs from this one by O((K_O dt)^2)); and at rest it reads exactly the
//! quasi-static estimate. A bias without the velocity product (a gravity-only model) gets it
//! from `Robot::coriolis_torques`, added to e_k by the caller.
//!
//! The observer is the filtered-acceleration estimate in another form: u_k holds M qdd as a
//! backward difference of qd, applied to the momentum before the low-pass. What it buys over a
//! separately filtered qdd is causality with one tuning knob, K_O, and an input that is the
//! exact change of momentum over the tick.

use crate::error::{ControllerError, FaultReason};
use crate::estimator::{check_rate, check_slice};

/// The momentum observer's state for an arm of n joints: preallocated in
/// [`MomentumObserver::new`], nothing allocates after. One [`MomentumObserver::update`] per tick.
///
/// ```
/// use tg_controller::MomentumObserver;
/// let mut obs = MomentumObserver::new(2, 50.0, 1000.0).unwrap();
/// let mass = [2.0, 0.0, 0.0, 1.0];
/// // At rest the observer reads the quasi-static external torque at once.
/// assert_eq!(obs.update(&mass, &[0.0, 0.0], &[0.5, -0.2]).unwrap(), &[0.5, -0.2]);
/// // A bad input is refused by name, and the state is left as it was.
/// assert!(obs.update(&mass, &[f64::NAN, 0.0], &[0.0, 0.0]).is_err());
/// assert_eq!(obs.residual(), &[0.5, -0.2]);
/// ```
#[derive(Clone, Debug)]
pub struct MomentumObserver {
    n: usize,
    gain: f64,
    dt: f64,
    /// a = 1 - exp(-K_O dt).
    alpha: f64,
    /// M and qd of the previous tick (valid once `started`).
    mass_prev: Vec<f64>,
    qd_prev: Vec<f64>,
    /// The residual r, N m: the external joint torque estimate.
    r: Vec<f64>,
    /// This tick's r, before it is known finite.
    next: Vec<f64>,
    started: bool,
}

impl MomentumObserver {
    /// An observer for `dof` joints of bandwidth `gain` (K_O, 1/s), sampled at `rate_hz`.
    ///
    /// # Errors
    /// [`ControllerError::InvalidParameter`] naming `estimator.observer_gain` for a gain that
    /// is not finite and positive; [`ControllerError::InvalidRate`].
    pub fn new(dof: usize, gain: f64, rate_hz: f64) -> Result<Self, ControllerError> {
        check_rate(rate_hz)?;
        if !(gain.is_finite() && gain > 0.0) {
            return Err(ControllerError::InvalidParameter {
                file: "<observer>".into(),
                field: "estimator.observer_gain".into(),
                value: gain,
                requirement: "finite and > 0 (1/s)".into(),
            });
        }
        let dt = 1.0 / rate_hz;
        Ok(MomentumObserver {
            n: dof,
            gain,
            dt,
            alpha: 1.0 - (-gain * dt).exp(),
            mass_prev: vec![0.0; dof * dof],
            qd_prev: vec![0.0; dof],
            r: vec![0.0; dof],
            next: vec![0.0; dof],
            started: false,
        })
    }

    /// One tick: `mass` is M(q_k) (n^2 values, column-major), `qd` the joint velocities
    /// (rad/s) and `quasi_static` e_k, the external torque the arm would have without
    /// accelerating (b - tau_s, see the module's documentation), N m. Returns r_k, the external
    /// joint torque estimate. The first tick after [`MomentumObserver::new`] or
    /// [`MomentumObserver::reset`] returns e_k (p(0) taken there, the arm assumed not
    /// accelerating), so there is no start-up transient.
    ///
    /// # Errors
    /// A slice of the wrong length or holding a non-finite value
    /// ([`FaultReason::WrongLength`], [`FaultReason::NonFinite`] naming `mass`, `qd` or
    /// `quasi_static`), or a result that overflows ([`FaultReason::NumericalFailure`]). The
    /// state is left untouched: the next good tick continues from the last good one.
    pub fn update(
        &mut self,
        mass: &[f64],
        qd: &[f64],
        quasi_static: &[f64],
    ) -> Result<&[f64], FaultReason> {
        self.update_after(mass, qd, quasi_static, self.dt)
    }

    /// [`MomentumObserver::update`] for a tick `dt` s after the previous one, for logs whose
    /// time stamps jitter (a real arm's): the gain a = 1 - exp(-K_O dt) and the momentum's
    /// rate of change are taken over that `dt`, not the nominal rate's.
    ///
    /// # Errors
    /// As [`MomentumObserver::update`], and [`FaultReason::OutOfRange`] naming `dt` when it
    /// is not finite and positive.
    pub fn update_after(
        &mut self,
        mass: &[f64],
        qd: &[f64],
        quasi_static: &[f64],
        dt: f64,
    ) -> Result<&[f64], FaultReason> {
        let n = self.n;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(FaultReason::OutOfRange {
                argument: "dt",
                value: dt,
                min: 0.0,
                max: f64::INFINITY,
            });
        }
        check_slice("mass", mass, n * n)?;
        check_slice("qd", qd, n)?;
        check_slice("quasi_static", quasi_static, n)?;
        if self.started {
            let inv_dt = 1.0 / dt;
            let alpha = if dt == self.dt {
                self.alpha
            } else {
                1.0 - (-self.gain * dt).exp()
            };
            for i in 0..n {
                // Row i of (M_k + M_{k-1}) / 2 (qd_k - qd_{k-1}); M is symmetric, so its column
                // i is its row i.
                let (now, before) = (
                    &mass[i * n..(i + 1) * n],
                    &self.mass_prev[i * n..(i + 1) * n],
                );
                let mut dp = 0.0;
                for j in 0..n {
                    dp += 0.5 * (now[j] + before[j]) * (qd[j] - self.qd_prev[j]);
                }
                let u = dp * inv_dt + quasi_static[i];
                self.next[i] = self.r[i] + alpha * (u - self.r[i]);
            }
        } else {
            self.next.copy_from_slice(quasi_static);
        }
        if !self.next.iter().all(|v| v.is_finite()) {
            return Err(FaultReason::NumericalFailure);
        }
        self.r.copy_from_slice(&self.next);
        self.mass_prev.copy_from_slice(mass);
        self.qd_prev.copy_from_slice(qd);
        self.started = true;
        Ok(&self.r)
    }

    /// Forgets the state: the next tick takes p(0) afresh (the estimator calls it on its reset,
    /// before its tare).
    pub fn reset(&mut self) {
        self.started = false;
        self.r.fill(0.0);
    }

    /// The last residual r, N m (zeros before the first tick).
    pub fn residual(&self) -> &[f64] {
        &self.r
    }

    /// The bandwidth K_O, 1/s.
    pub fn gain(&self) -> f64 {
        self.gain
    }

    /// The number of joints.
    pub fn dof(&self) -> usize {
        self.n
    }

    /// Writes or reads what changes from tick to tick, for the controller's snapshot.
    pub(crate) fn visit_state(&mut self, io: &mut crate::snapshot::StateIo<'_>) {
        io.words(&mut self.mass_prev);
        io.words(&mut self.qd_prev);
        io.words(&mut self.r);
        io.flag(&mut self.started);
    }
}
