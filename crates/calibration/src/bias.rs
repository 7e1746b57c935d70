//! The interface every bias model offers to the controller, called once per control tick.

use crate::error::{check_input, check_len, CalibrationError};

/// A model of the joint torque sensors' motion bias: tau_bias(q, qd) for all joints, so that
/// the interaction torque is tau_int = tau_s - tau_bias.
///
/// Implementations must not allocate in [`BiasModel::predict`]: it runs inside the 1 kHz loop.
/// Callers validate lengths and finiteness before calling.
pub trait BiasModel: Send + std::fmt::Debug {
    /// Number of joints.
    fn dof(&self) -> usize;

    /// Writes the predicted bias (N m) of every joint into `tau_bias`.
    /// `q` (rad), `qd` (rad/s) and `tau_bias` all have length [`BiasModel::dof`].
    fn predict(&mut self, q: &[f64], qd: &[f64], tau_bias: &mut [f64]);

    /// Standard deviation per joint (N m) of the calibrated residual tau_s - tau_bias on held-out
    /// free-motion data: the uncertainty the controller propagates into the wrench estimate.
    fn residual_std(&self) -> &[f64];

    /// A short stable name of the model kind ("none", "model-based", "paper-mlp", "full-state-mlp",
    /// "residual-mlp").
    fn kind_name(&self) -> &'static str;

    /// [`BiasModel::predict`] and, per joint, the predictive standard deviation (N m) of the
    /// calibrated residual at this `(q, qd)`: what the estimator propagates into the hand wrench
    /// and the contact detector's evidence threshold grows with. Models without a per-input
    /// uncertainty return their [`BiasModel::residual_std`] (the default); an ensemble adds its
    /// members' spread, so it reports a larger sigma where it extrapolates. Must not allocate.
    fn predict_with_std(
        &mut self,
        q: &[f64],
        qd: &[f64],
        tau_bias: &mut [f64],
        tau_std: &mut [f64],
    ) {
        self.predict(q, qd, tau_bias);
        tau_std.copy_from_slice(self.residual_std());
    }

    /// [`BiasModel::predict`] with the caller's checks done here: `q` and `qd` must have
    /// [`BiasModel::dof`] finite values and `tau_bias` that length. For callers outside the
    /// control loop (Python, tools); the loop validates its inputs once and calls `predict`.
    ///
    /// # Errors
    /// [`CalibrationError::DimensionMismatch`] or [`CalibrationError::NonFiniteData`] naming
    /// the argument.
    fn predict_checked(
        &mut self,
        q: &[f64],
        qd: &[f64],
        tau_bias: &mut [f64],
    ) -> Result<(), CalibrationError> {
        let n = self.dof();
        check_input("q", q, n)?;
        check_input("qd", qd, n)?;
        check_len("tau_bias", tau_bias, n)?;
        self.predict(q, qd, tau_bias);
        Ok(())
    }
}

/// No calibration at all: tau_bias = 0. The raw sensor torques reach the estimator.
#[derive(Clone, Debug)]
pub struct NoBias {
    residual_std: Vec<f64>,
}

impl NoBias {
    /// A zero bias for `dof` joints whose raw residual is assumed to have `residual_std` (N m).
    pub fn new(residual_std: Vec<f64>) -> Self {
        NoBias { residual_std }
    }

    /// A zero bias for `dof` joints with a residual std of 0, after checking `dof` against
    /// [`crate::limits::MAX_DOF`] (callers taking a joint count from a user should come here
    /// before allocating anything of that size).
    ///
    /// ```
    /// use tg_calibration::{BiasModel, NoBias};
    /// assert_eq!(NoBias::with_dof(6).unwrap().dof(), 6);
    /// assert!(NoBias::with_dof(1 << 40).is_err());
    /// ```
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] for `dof` outside `1..=MAX_DOF`.
    pub fn with_dof(dof: usize) -> Result<Self, CalibrationError> {
        crate::limits::check_dof("dof", dof)?;
        Ok(NoBias::new(vec![0.0; dof]))
    }

    pub(crate) fn set_residual_std(&mut self, residual_std: Vec<f64>) {
        self.residual_std = residual_std;
    }
}

impl BiasModel for NoBias {
    fn dof(&self) -> usize {
        self.residual_std.len()
    }

    fn predict(&mut self, _q: &[f64], _qd: &[f64], tau_bias: &mut [f64]) {
        tau_bias.fill(0.0);
    }

    fn residual_std(&self) -> &[f64] {
        &self.residual_std
    }

    fn kind_name(&self) -> &'static str {
        "none"
    }
}
