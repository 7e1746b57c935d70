//! The generalized momentum observer (De Luca and Mattone, ICRA 2005; Haddadin, De Luca and
//! Albu-Schäffer, "Robot Collisions: A Survey on Detection, Isolation, and Identification",
//! T-RO 2017, Sec. IV; KDL's `ChainExternalWrenchEstimator`): the external joint torque of an
//! arm in motion, with no joint acceleration measured.
//!
//! With p = M(q) qd and the arm's dynamics M qdd + C(q, qd) qd + g(q) + d = tau_s + tau_ext
//! (tau_s the sensed joint torque, d the friction and the sensors' offsets), the residual
//!   r(t) = K_O [p(t) - p(0) - integral (tau_s - b + C^T qd + r) dt]
//! obeys rdot = K_O (tau_ext - r): r is tau_ext through a first-order low-pass of bandwidth
//! K_O. Here b is the bias model's prediction in the project's convention, which includes the
//! gravity torque (at rest tau_s = b, `TactileEstimator`'s tau_int = tau_s - b): b stands for
//! g + d, and the estimator's quasi-static external torque is b - tau_s.
//!
//! # Discretisation: on momentum differences
//! The observer is written on (p_k, M_k) differences rather than with C^T qd. Over one tick,
//! p_k - p_{k-1} - integral of Mdot qd = (M_k + M_{k-1}) / 2 (qd_k - qd_{k-1}) for the
//! trapezoidal rule on Mdot qd, and Mdot qd - C^T qd = C qd; so the observer's input over the
//! tick is u_k = (M_k + M_{k-1}) / 2 (qd_k - qd_{k-1}) / dt + e_k with
//! e_k = C(q, qd) qd + b - tau_s (the quasi-static estimate plus the velocity product, both
//! at tick k), and r follows u through the exact discretisation of the first-order lag,
//! r_k = r_{k-1} + a (u_k - r_{k-1}), a = 1 - exp(-K_O dt). Why: it needs M and the velocity
//! product C qd, both straight from RNEA (`Robot::mass_matrix`, `Robot::coriolis_torques`),
//! and neither the Coriolis matrix C nor Mdot; it is stable at any gain and rate (the explicit
//! Euler form r_k = r_{k-1} + K_O dt (u_k - r_{k-1}) is not once K_O dt > 2, and differs from
//! this one by O((K_O dt)^2)); and at rest it reads exactly the quasi-static estimate.
//! For a bias that already models the velocity product (the motion-aware kinds, whose
//! prediction at qdd = 0 is C qd + g + d), the caller leaves C qd out of e_k.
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
    /// (rad/s) and `quasi_static` e_k, the external torque the arm would have at rest
    /// (C qd + b - tau_s, see the module's documentation), N m. Returns r_k, the external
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
        let n = self.n;
        check_slice("mass", mass, n * n)?;
        check_slice("qd", qd, n)?;
        check_slice("quasi_static", quasi_static, n)?;
        if self.started {
            let inv_dt = 1.0 / self.dt;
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
                self.next[i] = self.r[i] + self.alpha * (u - self.r[i]);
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
