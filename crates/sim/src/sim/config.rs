//! What to simulate: the settings ([`SimConfig`]) and the scene ([`Scene`]), and the solver
//! settings they give rapier.

use rapier3d::prelude::{FrictionModel, IntegrationParameters, SpringCoefficients};

use crate::bias::SensorBias;
use crate::error::SimError;
use crate::model::DriveConfig;
use crate::object::ObjectSpec;

/// Physics time step, s (1 kHz).
pub const PHYSICS_DT: f64 = 1e-3;

/// Settings of a simulation.
///
/// ```
/// let config = tg_sim::SimConfig { control_rate_hz: 100, ..Default::default() };
/// assert_eq!(config.substeps().unwrap(), 10);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Control (and sensor sampling) rate: 1000 (the paper) or 100 (the real Mico API). Physics
    /// always runs at 1 kHz; one [`Sim::step`](crate::Sim::step) advances one control period.
    pub control_rate_hz: u32,
    /// Rapier solver iterations per physics step: each is a substep that rebuilds the
    /// multibody's mass matrix, the dominant cost (see `docs/perf/sim.md`).
    pub solver_iterations: usize,
    /// Projected Gauss-Seidel passes per substep: nearly free, they converge the joint motors
    /// and contacts within a substep.
    pub pgs_iterations: usize,
    /// Contact stiffness as a natural frequency, Hz (rapier's default is 30; 300 keeps the
    /// penetration well under a millimetre).
    pub contact_frequency_hz: f64,
    /// Distance below which two shapes get contact constraints before they touch, m. Rapier's
    /// default (2 cm) is sized for game scenes; here the fastest surface moves about 0.1 mm per
    /// 1 ms step, and at 2 cm every link near the can or a neighbouring link carries idle
    /// speculative contacts that cost solver rows (a third of a free-motion step).
    pub prediction_distance: f64,
    /// Arm and gripper drives.
    pub drive: DriveConfig,
    /// Torque sensor bias model.
    pub bias: SensorBias,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            control_rate_hz: 1000,
            solver_iterations: 1,
            pgs_iterations: 4,
            contact_frequency_hz: 300.0,
            prediction_distance: 1e-3,
            drive: DriveConfig::default(),
            bias: SensorBias::default(),
        }
    }
}

impl SimConfig {
    /// Physics steps per control period.
    ///
    /// # Errors
    /// [`SimError::InvalidConfig`] unless the rate divides 1000 Hz (1000 and 100 are the two
    /// rates the project uses; any divisor of 1000 works).
    pub fn substeps(&self) -> Result<usize, SimError> {
        let r = self.control_rate_hz;
        if r == 0 || r > 1000 || 1000 % r != 0 {
            return Err(SimError::InvalidConfig {
                setting: "control_rate_hz",
                message: format!(
                    "{r} Hz does not divide the 1000 Hz physics rate (use 1000 or 100)"
                ),
            });
        }
        Ok((1000 / r) as usize)
    }

    pub(super) fn validate(&self) -> Result<(), SimError> {
        self.substeps()?;
        if !(1..=16).contains(&self.solver_iterations) {
            return Err(SimError::InvalidConfig {
                setting: "solver_iterations",
                message: format!("{} must be in 1..=16", self.solver_iterations),
            });
        }
        if !(1..=16).contains(&self.pgs_iterations) {
            return Err(SimError::InvalidConfig {
                setting: "pgs_iterations",
                message: format!("{} must be in 1..=16", self.pgs_iterations),
            });
        }
        if !(self.contact_frequency_hz > 0.0 && self.contact_frequency_hz.is_finite()) {
            return Err(SimError::InvalidConfig {
                setting: "contact_frequency_hz",
                message: format!("{} must be > 0", self.contact_frequency_hz),
            });
        }
        if !(self.prediction_distance > 0.0 && self.prediction_distance <= 0.1) {
            return Err(SimError::InvalidConfig {
                setting: "prediction_distance",
                message: format!("{} m must be in (0, 0.1]", self.prediction_distance),
            });
        }
        self.drive.validate()?;
        self.bias.validate()
    }
}

/// What the scene holds besides the arm and the table.
#[derive(Clone, Debug, PartialEq)]
pub enum Scene {
    /// No object: free motion from the given arm configuration (excitation, calibration data).
    FreeSpace {
        /// Arm joint angles at reset, rad.
        start: [f64; 6],
    },
    /// An object scene from a file; the start pose is drawn from it by the reset seed.
    Object(Box<ObjectSpec>),
}

/// The solver settings of the rapier-notes: 1 ms, Coulomb friction (per-point friction
/// read-back), no contact recycling (current points and distances), stiff contacts.
pub(super) fn integration_parameters(config: &SimConfig) -> IntegrationParameters {
    let mut ip = IntegrationParameters {
        num_solver_iterations: config.solver_iterations,
        friction_model: FrictionModel::Coulomb,
        contact_recycling: false,
        ..IntegrationParameters::default()
    };
    ip.dt = PHYSICS_DT as f32;
    ip.num_internal_pgs_iterations = config.pgs_iterations;
    // `length_unit` stays 1 (metres), so the normalised distance is in metres.
    ip.normalized_prediction_distance = config.prediction_distance as f32;
    let defaults = SpringCoefficients::<f32>::contact_defaults();
    ip.contact_softness =
        SpringCoefficients::new(config.contact_frequency_hz as f32, defaults.damping_ratio);
    let static_defaults = SpringCoefficients::<f32>::contact_static_defaults();
    ip.static_contact_softness = SpringCoefficients::new(
        2.0 * config.contact_frequency_hz as f32,
        static_defaults.damping_ratio,
    );
    ip
}
