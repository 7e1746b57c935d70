//! The physics baseline: its parameters ([`PhysicalParams`], their rules and the gear ripple's
//! harmonic) and the model that evaluates them ([`ModelBasedBias`]).

use serde::{Deserialize, Serialize};
use tg_kinematics::Robot;

use super::check_residual_std;
use crate::bias::{refuse, BiasModel, BiasWorkspace, WorkspaceShape};
use crate::direction::Direction;
use crate::error::CalibrationError;
use crate::robot_source::RobotSource;

/// Parameters of the model-based baseline, one value per joint:
///
/// ```text
/// tau_bias_i = gravity_scale_i g_i(q) + offset_i
///            + coulomb_i dir(qd_i) + coulomb_asymmetry_i |dir(qd_i)| + viscous_i qd_i
///            + eccentricity_sin_i sin(q_i) + eccentricity_cos_i cos(q_i)
///            + ripple_sin_i sin(n_i q_i) + ripple_cos_i cos(n_i q_i),  n_i = ripple_order_i
/// ```
///
/// The gravity scale absorbs a sensor gain error and wrong URDF masses; offset, Coulomb and
/// viscous friction are the classic friction model; the asymmetry is the difference between the
/// friction in the two directions (F+ != F-, which no odd function of qd expresses); the
/// eccentricity terms are a once-per-turn sensor error a sin(q + phi) = a cos(phi) sin(q) +
/// a sin(phi) cos(q), which strain-gauge joint torque sensors on a strain-wave gear show; the
/// ripple is the gear meshing's error, n_i cycles per turn of the joint (an integer for an error
/// that repeats every turn; 0 = none). Given the orders, every term enters linearly, so they are
/// fitted by (regularised) least squares; the orders are chosen on held-out data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhysicalParams {
    /// Scale of the URDF gravity torque (1 = the URDF's masses are right), dimensionless.
    pub gravity_scale: Vec<f64>,
    /// Constant sensor offset, N m.
    pub offset: Vec<f64>,
    /// Coulomb friction, N m.
    pub coulomb: Vec<f64>,
    /// Viscous friction, N m s / rad.
    pub viscous: Vec<f64>,
    /// Half the difference of the Coulomb friction moving up and down (F+ - F-) / 2, N m.
    #[serde(default)]
    pub coulomb_asymmetry: Vec<f64>,
    /// Once-per-turn sensor error, the coefficient of sin(q_i), N m.
    #[serde(default)]
    pub eccentricity_sin: Vec<f64>,
    /// Once-per-turn sensor error, the coefficient of cos(q_i), N m.
    #[serde(default)]
    pub eccentricity_cos: Vec<f64>,
    /// Order n of the gear ripple: cycles per turn of the joint, 0 for none.
    #[serde(default)]
    pub ripple_order: Vec<f64>,
    /// Gear ripple, the coefficient of sin(n_i q_i), N m.
    #[serde(default)]
    pub ripple_sin: Vec<f64>,
    /// Gear ripple, the coefficient of cos(n_i q_i), N m.
    #[serde(default)]
    pub ripple_cos: Vec<f64>,
}

impl PhysicalParams {
    /// Nominal parameters: the URDF gravity exactly, no offset, no friction.
    pub fn nominal(dof: usize) -> Self {
        PhysicalParams {
            gravity_scale: vec![1.0; dof],
            offset: vec![0.0; dof],
            coulomb: vec![0.0; dof],
            viscous: vec![0.0; dof],
            coulomb_asymmetry: vec![0.0; dof],
            eccentricity_sin: vec![0.0; dof],
            eccentricity_cos: vec![0.0; dof],
            ripple_order: vec![0.0; dof],
            ripple_sin: vec![0.0; dof],
            ripple_cos: vec![0.0; dof],
        }
    }

    /// The classic four-term model (gravity scale, offset, Coulomb, viscous), the other terms
    /// zero: what model files of format 1 without the extended baseline hold.
    pub fn classic(
        gravity_scale: Vec<f64>,
        offset: Vec<f64>,
        coulomb: Vec<f64>,
        viscous: Vec<f64>,
    ) -> Self {
        let n = gravity_scale.len();
        PhysicalParams {
            gravity_scale,
            offset,
            coulomb,
            viscous,
            ..PhysicalParams::nominal(n)
        }
    }

    /// The baseline torque of joint `j` from its regressors: the URDF gravity torque `g`,
    /// `sin q`, `cos q`, the direction feature `dir(qd)` and `qd`. One function serves the
    /// model-based model and the residual model's inline baseline, so both compute it with the
    /// same operations in the same order.
    #[inline]
    pub(crate) fn torque(
        &self,
        j: usize,
        g: f64,
        sin_q: f64,
        cos_q: f64,
        dir: f64,
        qd: f64,
    ) -> f64 {
        let ripple = if self.ripple_order[j] == 0.0 {
            0.0
        } else {
            // validate() admits only integer orders up to MAX_RIPPLE_ORDER_IN_FILE.
            let (s, c) = harmonic(self.ripple_order[j] as u32, sin_q, cos_q);
            self.ripple_sin[j] * s + self.ripple_cos[j] * c
        };
        self.gravity_scale[j] * g
            + self.offset[j]
            + self.coulomb[j] * dir
            + self.coulomb_asymmetry[j] * dir.abs()
            + self.viscous[j] * qd
            + self.eccentricity_sin[j] * sin_q
            + self.eccentricity_cos[j] * cos_q
            + ripple
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.gravity_scale.len()
    }

    fn validate(&self) -> Result<(), CalibrationError> {
        let n = self.dof();
        for (argument, v) in [
            ("offset", &self.offset),
            ("coulomb", &self.coulomb),
            ("viscous", &self.viscous),
            ("coulomb_asymmetry", &self.coulomb_asymmetry),
            ("eccentricity_sin", &self.eccentricity_sin),
            ("eccentricity_cos", &self.eccentricity_cos),
            ("ripple_order", &self.ripple_order),
            ("ripple_sin", &self.ripple_sin),
            ("ripple_cos", &self.ripple_cos),
        ] {
            if v.len() != n {
                return Err(CalibrationError::DimensionMismatch {
                    argument,
                    expected: n,
                    actual: v.len(),
                });
            }
        }
        for (field, v) in [
            ("gravity_scale", &self.gravity_scale),
            ("offset", &self.offset),
            ("coulomb", &self.coulomb),
            ("viscous", &self.viscous),
            ("coulomb_asymmetry", &self.coulomb_asymmetry),
            ("eccentricity_sin", &self.eccentricity_sin),
            ("eccentricity_cos", &self.eccentricity_cos),
            ("ripple_order", &self.ripple_order),
            ("ripple_sin", &self.ripple_sin),
            ("ripple_cos", &self.ripple_cos),
        ] {
            if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                return Err(CalibrationError::NonFiniteData {
                    field,
                    sample: 0,
                    joint: j,
                });
            }
        }
        if let Some(fault) = self.ripple_fault() {
            return Err(CalibrationError::InvalidConfig {
                field: fault.field,
                message: format!(
                    "joint {}: {} = {}: {}",
                    fault.joint + 1,
                    fault.field,
                    fault.value,
                    fault.message
                ),
            });
        }
        Ok(())
    }
}

/// A ripple entry of [`PhysicalParams`] that breaks the rules ([`PhysicalParams::ripple_fault`]).
pub(crate) struct RippleFault {
    /// `ripple_order`, `ripple_sin` or `ripple_cos`.
    pub(crate) field: &'static str,
    /// 0-based joint.
    pub(crate) joint: usize,
    pub(crate) value: f64,
    /// Why it is refused.
    pub(crate) message: &'static str,
}

impl PhysicalParams {
    /// The first ripple entry that breaks the rules: an order that is not a whole number in
    /// 0..=[`MAX_RIPPLE_ORDER_IN_FILE`], or a coefficient where the order is 0 (no ripple;
    /// cos(0 q) would be a second offset, which the baseline's evaluation skips). One check
    /// serves [`PhysicalParams`]'s validation and the file reader, which names the tensor.
    pub(crate) fn ripple_fault(&self) -> Option<RippleFault> {
        for (joint, &order) in self.ripple_order.iter().enumerate() {
            if !valid_ripple_order(order) {
                return Some(RippleFault {
                    field: "ripple_order",
                    joint,
                    value: order,
                    message:
                        "a ripple order is a whole number of cycles per turn, 0 (no ripple) to 4096",
                });
            }
            if order == 0.0 {
                for (field, value) in [
                    ("ripple_sin", self.ripple_sin[joint]),
                    ("ripple_cos", self.ripple_cos[joint]),
                ] {
                    if value != 0.0 {
                        return Some(RippleFault {
                            field,
                            joint,
                            value,
                            message: "must be 0 where ripple_order is 0 (no ripple)",
                        });
                    }
                }
            }
        }
        None
    }
}

/// The highest gear-ripple order a model may hold, cycles per turn: far above what a calibration
/// resolves (the fit tries up to [`crate::limits::MAX_RIPPLE_ORDER`]), and it bounds the cost of
/// `harmonic` at 12 squarings.
pub const MAX_RIPPLE_ORDER_IN_FILE: f64 = 4096.0;

/// Whether `n` is a ripple order a model may hold: a whole number in
/// 0..=[`MAX_RIPPLE_ORDER_IN_FILE`]. A sensor error that repeats every turn of the joint has
/// whole orders, and they let [`harmonic`] evaluate the ripple from sin q and cos q.
pub(crate) fn valid_ripple_order(n: f64) -> bool {
    (0.0..=MAX_RIPPLE_ORDER_IN_FILE).contains(&n) && n.fract() == 0.0
}

/// (sin n q, cos n q) from (sin q, cos q): (cos q + i sin q)^n by squaring, a few multiplications
/// instead of a second `sin_cos` per joint and tick (the tick's budget is 2 µs for the whole
/// model). Exact to a few ulp times log2 n.
#[inline]
pub(crate) fn harmonic(n: u32, sin_q: f64, cos_q: f64) -> (f64, f64) {
    let (mut s, mut c) = (0.0, 1.0);
    let (mut bs, mut bc) = (sin_q, cos_q);
    let mut n = n;
    while n > 0 {
        if n & 1 == 1 {
            (s, c) = (s * bc + c * bs, c * bc - s * bs);
        }
        n >>= 1;
        if n > 0 {
            (bs, bc) = (2.0 * bs * bc, bc * bc - bs * bs);
        }
    }
    (s, c)
}

/// The physics baseline the paper does not have: URDF gravity plus per-joint offset, Coulomb
/// friction and its asymmetry, viscous friction, a once-per-turn sensor error and the gear ripple
/// ([`PhysicalParams`]), fitted by regularised linear least squares. Holds a [`Robot`]; its
/// [`BiasModel::workspace`] holds the robot's kinematics
/// [`Workspace`](tg_kinematics::Workspace) and the gravity torques, so that
/// [`BiasModel::predict`] does not allocate.
#[derive(Clone, Debug)]
pub struct ModelBasedBias {
    pub(super) robot: Robot,
    source: RobotSource,
    pub(super) params: PhysicalParams,
    pub(super) direction: Direction,
    pub(super) residual_std: Vec<f64>,
    pub(super) joint_names: Option<Vec<String>>,
    shape: WorkspaceShape,
}

impl ModelBasedBias {
    /// A model-based bias for `robot` with the given parameters. The robot source is detected
    /// ([`RobotSource::BundledMico`] when `robot` equals [`Robot::mico`], else
    /// [`RobotSource::External`]); set a URDF with [`ModelBasedBias::with_source`].
    ///
    /// # Errors
    /// Parameter vectors or `residual_std` whose length is not the robot's dof, non-finite
    /// parameters, a bad `direction`.
    pub fn new(
        robot: &Robot,
        params: PhysicalParams,
        direction: Direction,
        residual_std: Vec<f64>,
    ) -> Result<Self, CalibrationError> {
        direction.validate()?;
        params.validate()?;
        let n = robot.dof();
        if params.dof() != n {
            return Err(CalibrationError::RobotMismatch {
                message: format!(
                    "parameters for {} joints, robot '{}' has {n}",
                    params.dof(),
                    robot.name()
                ),
            });
        }
        check_residual_std(&residual_std, n)?;
        Ok(ModelBasedBias {
            // The gravity torques g(q), and the kinematics workspace they are computed in.
            shape: WorkspaceShape::new("model-based", n)
                .with_buffer(n)
                .with_kinematics(),
            source: RobotSource::detect(robot),
            robot: robot.clone(),
            params,
            direction,
            residual_std,
            joint_names: Some(robot.joints().iter().map(|j| j.name.clone()).collect()),
        })
    }

    /// Records where the robot came from (stored in the model file).
    pub fn with_source(mut self, source: RobotSource) -> Self {
        self.source = source;
        self
    }

    /// The fitted parameters.
    pub fn params(&self) -> &PhysicalParams {
        &self.params
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// Where the robot came from.
    pub fn source(&self) -> &RobotSource {
        &self.source
    }

    /// The direction convention.
    pub fn direction(&self) -> Direction {
        self.direction
    }
}

impl BiasModel for ModelBasedBias {
    fn dof(&self) -> usize {
        self.params.dof()
    }

    fn workspace_shape(&self) -> &WorkspaceShape {
        &self.shape
    }

    fn workspace(&self) -> BiasWorkspace {
        BiasWorkspace::new(self.shape.clone(), Some(&self.robot))
    }

    fn predict(&self, q: &[f64], qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]) {
        let Some((g, Some(kin))) = ws.parts_for(&self.shape) else {
            return refuse(tau_bias);
        };
        // The caller validated q, so this cannot fail; NaN makes a violated contract visible.
        if self.robot.gravity_torques(q, kin, g).is_err() {
            tau_bias.fill(f64::NAN);
            return;
        }
        let p = &self.params;
        for j in 0..tau_bias.len() {
            let (s, c) = q[j].sin_cos();
            tau_bias[j] = p.torque(j, g[j], s, c, self.direction.apply(qd[j]), qd[j]);
        }
    }

    fn residual_std(&self) -> &[f64] {
        &self.residual_std
    }

    fn kind_name(&self) -> &'static str {
        "model-based"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_harmonic_is_sin_and_cos_of_the_multiple_angle() {
        for n in [1u32, 2, 3, 4, 5, 8, 9, 16, 17, 255, 4096] {
            for q in [-3.1, -1.0, -0.2, 0.0, 0.3, 1.57, 2.9, 6.0] {
                let (s, c) = harmonic(n, f64::sin(q), f64::cos(q));
                let (ws, wc) = (f64::from(n) * q).sin_cos();
                // Squaring multiplies the input's rounding error by up to n.
                let tol = 1e-15 * f64::from(n).max(4.0) * 4.0;
                assert!(
                    (s - ws).abs() < tol && (c - wc).abs() < tol,
                    "n {n}, q {q}: {s} {c} vs {ws} {wc}"
                );
            }
        }
        assert_eq!(harmonic(0, 0.3, 0.9), (0.0, 1.0));
        assert!(valid_ripple_order(0.0) && valid_ripple_order(9.0) && valid_ripple_order(4096.0));
        for bad in [-1.0, 2.5, 4097.0, f64::NAN, f64::INFINITY] {
            assert!(!valid_ripple_order(bad), "{bad}");
        }
    }
}
