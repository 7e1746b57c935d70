//! The physical floor of the calibration problem: a bias model that knows the simulated
//! sensor's deterministic bias exactly, and the calibration enum the benchmark plays.
//!
//! A calibration sees only (q, q̇). Everything that is a function of them, the oracle knows: the
//! torque the arm transmits in free motion at zero acceleration (gravity and velocity terms of the
//! same URDF the simulation is built from) plus the sensor model's deterministic part (offset, gain
//! error on that torque, eccentricity, asymmetric Coulomb and viscous friction, ripple). What it
//! cannot know is what no calibration from (q, q̇) can: the episode's drift, the vibration, the
//! noise, the inertial torque M(q) q̈ and the gain error on contact torques. Its residual is the
//! limit every learned model is measured against.

use tg_calibration::{AnyBiasModel, BiasModel, BiasWorkspace, PhysicalParams, WorkspaceShape};
use tg_kinematics::Robot;
use tg_sim::SensorBias;

/// The oracle calibration of a simulation's sensor model ([`tg_sim::SimConfig::bias`]).
///
/// ```
/// use tg_app::oracle::OracleBias;
/// use tg_calibration::BiasModel;
/// use tg_kinematics::Robot;
/// use tg_sim::SensorBias;
///
/// let oracle = OracleBias::new(Robot::mico(), SensorBias::default()).unwrap();
/// let q = [1.415, 1.564, 4.263, 0.859, 1.818, 2.134];
/// let (mut tau_bias, mut std) = ([0.0; 6], [0.0; 6]);
/// let mut ws = oracle.workspace();
/// oracle.predict_with_std(&q, &[0.0; 6], &mut ws, &mut tau_bias, &mut std);
/// // At rest: gravity plus the sensor's static bias, uncertain by the drift and noise only.
/// assert!(tau_bias[1].abs() > 1.0);
/// assert!(std.iter().all(|s| *s > 0.0 && *s < 0.2));
/// ```
#[derive(Clone, Debug)]
pub struct OracleBias {
    robot: Robot,
    sensor: SensorBias,
    /// Stationary std of what remains at full speed, per joint (drift, vibration, noise).
    residual_std: Vec<f64>,
    /// The workspace: zero accelerations and the rigid-body torques (6 each), and the robot's
    /// kinematics workspace for the inverse dynamics.
    shape: WorkspaceShape,
}

impl OracleBias {
    /// The oracle of `sensor` on `robot` (the simulation's own arm: [`Robot::mico`]).
    ///
    /// # Errors
    /// A robot whose dof is not the sensor model's six joints.
    pub fn new(robot: Robot, sensor: SensorBias) -> Result<Self, crate::PipelineError> {
        if robot.dof() != 6 {
            return Err(crate::PipelineError::Invalid(format!(
                "the oracle calibration models the simulated Mico's 6 joint sensors; robot '{}' has {} joints",
                robot.name(),
                robot.dof()
            )));
        }
        let residual_std = (0..6).map(|i| stochastic_std(&sensor, i, 1.0)).collect();
        Ok(OracleBias {
            robot,
            sensor,
            residual_std,
            shape: WorkspaceShape::new("oracle", 6)
                .with_buffer(12)
                .with_kinematics(),
        })
    }

    /// The sensor model it knows.
    pub fn sensor(&self) -> &SensorBias {
        &self.sensor
    }

    /// The model-based baseline's terms as this sensor has them ([`PhysicalParams`]): gravity
    /// scale 1 + k (the URDF's masses are the simulation's), the offset, the Coulomb friction's
    /// mean and half difference, the viscous friction, a sin(q + φ) as its sin q and cos q
    /// coefficients, r sin(n q + ψ) likewise. Given the ripple's order the sensor is linear in
    /// these terms, so a fitted baseline can be compared with them term by term.
    ///
    /// ```
    /// use tg_app::oracle::OracleBias;
    /// use tg_kinematics::Robot;
    /// use tg_sim::SensorBias;
    ///
    /// let sensor = SensorBias::default();
    /// let truth = OracleBias::new(Robot::mico(), sensor.clone()).unwrap().physical_params();
    /// assert_eq!(truth.gravity_scale[1], 1.0 + sensor.gain_error[1]);
    /// ```
    pub fn physical_params(&self) -> PhysicalParams {
        let bias = &self.sensor;
        let mut p = PhysicalParams::nominal(6);
        for j in 0..6 {
            p.gravity_scale[j] = 1.0 + bias.gain_error[j];
            p.offset[j] = bias.offset[j];
            p.coulomb[j] = 0.5 * (bias.coulomb_positive[j] + bias.coulomb_negative[j]);
            p.coulomb_asymmetry[j] = 0.5 * (bias.coulomb_positive[j] - bias.coulomb_negative[j]);
            p.viscous[j] = bias.viscous[j];
            let (s, c) = bias.eccentricity_phase[j].sin_cos();
            p.eccentricity_sin[j] = bias.eccentricity[j] * c;
            p.eccentricity_cos[j] = bias.eccentricity[j] * s;
            let (s, c) = bias.ripple_phase[j].sin_cos();
            p.ripple_order[j] = bias.ripple_order[j];
            p.ripple_sin[j] = bias.ripple[j] * c;
            p.ripple_cos[j] = bias.ripple[j] * s;
        }
        p
    }
}

/// The std of the sensor's stochastic terms at joint `i` when it moves at `moving` =
/// tanh(|q̇| / eps) of full speed: drift and noise always, the vibration (a sine of amplitude v,
/// so std v / sqrt 2) while moving.
fn stochastic_std(sensor: &SensorBias, i: usize, moving: f64) -> f64 {
    let vibration = sensor.vibration[i] * moving / std::f64::consts::SQRT_2;
    (sensor.drift_std[i].powi(2) + vibration.powi(2) + sensor.noise_std[i].powi(2)).sqrt()
}

impl BiasModel for OracleBias {
    fn dof(&self) -> usize {
        6
    }

    fn workspace_shape(&self) -> &WorkspaceShape {
        &self.shape
    }

    fn workspace(&self) -> BiasWorkspace {
        BiasWorkspace::new(self.shape.clone(), Some(&self.robot))
    }

    fn predict(&self, q: &[f64], qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]) {
        // A workspace of another model, or inputs the caller did not validate: NaN makes the
        // violated contract visible (the controller faults on it).
        let Some((buffer, Some(kin))) = ws.parts_for(&self.shape) else {
            tau_bias.fill(f64::NAN);
            return;
        };
        let (zeros, tau_rigid) = buffer.split_at_mut(6);
        // Written every call: the buffer's content between calls is unspecified.
        zeros.fill(0.0);
        if self
            .robot
            .inverse_dynamics(q, qd, zeros, kin, tau_rigid)
            .is_err()
        {
            tau_bias.fill(f64::NAN);
            return;
        }
        for i in 0..6 {
            let tau = tau_rigid[i];
            tau_bias[i] = tau + self.sensor.deterministic(i, q[i], qd[i], tau);
        }
    }

    fn predict_with_std(
        &self,
        q: &[f64],
        qd: &[f64],
        ws: &mut BiasWorkspace,
        tau_bias: &mut [f64],
        tau_std: &mut [f64],
    ) {
        self.predict(q, qd, ws, tau_bias);
        for i in 0..6 {
            let moving = (qd[i].abs() / self.sensor.sign_velocity).tanh();
            tau_std[i] = stochastic_std(&self.sensor, i, moving);
        }
    }

    fn residual_std(&self) -> &[f64] {
        &self.residual_std
    }

    fn kind_name(&self) -> &'static str {
        "oracle"
    }
}

/// A calibration the benchmark and the demo can play: a trained or loaded model, or the oracle
/// of the simulation's sensor.
#[derive(Clone, Debug)]
#[allow(clippy::large_enum_variant)]
pub enum Calibration {
    /// A bias model of the calibration crate (trained, loaded, or none).
    Model(AnyBiasModel),
    /// The simulation's oracle.
    Oracle(OracleBias),
}

impl Calibration {
    /// The kind name ("none", "model-based", ..., "oracle").
    pub fn name(&self) -> &'static str {
        match self {
            Calibration::Model(m) => m.kind_name(),
            Calibration::Oracle(o) => o.kind_name(),
        }
    }
}

impl From<AnyBiasModel> for Calibration {
    fn from(m: AnyBiasModel) -> Self {
        Calibration::Model(m)
    }
}

impl BiasModel for Calibration {
    fn dof(&self) -> usize {
        match self {
            Calibration::Model(m) => m.dof(),
            Calibration::Oracle(o) => o.dof(),
        }
    }

    fn workspace_shape(&self) -> &WorkspaceShape {
        match self {
            Calibration::Model(m) => m.workspace_shape(),
            Calibration::Oracle(o) => o.workspace_shape(),
        }
    }

    fn workspace(&self) -> BiasWorkspace {
        match self {
            Calibration::Model(m) => m.workspace(),
            Calibration::Oracle(o) => o.workspace(),
        }
    }

    #[inline]
    fn predict(&self, q: &[f64], qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]) {
        match self {
            Calibration::Model(m) => m.predict(q, qd, ws, tau_bias),
            Calibration::Oracle(o) => o.predict(q, qd, ws, tau_bias),
        }
    }

    #[inline]
    fn predict_with_std(
        &self,
        q: &[f64],
        qd: &[f64],
        ws: &mut BiasWorkspace,
        tau_bias: &mut [f64],
        tau_std: &mut [f64],
    ) {
        match self {
            Calibration::Model(m) => m.predict_with_std(q, qd, ws, tau_bias, tau_std),
            Calibration::Oracle(o) => o.predict_with_std(q, qd, ws, tau_bias, tau_std),
        }
    }

    fn residual_std(&self) -> &[f64] {
        match self {
            Calibration::Model(m) => m.residual_std(),
            Calibration::Oracle(o) => o.residual_std(),
        }
    }

    fn kind_name(&self) -> &'static str {
        self.name()
    }
}
