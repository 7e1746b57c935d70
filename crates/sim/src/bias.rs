//! The joint torque sensor bias model: what a real Kinova torque sensor adds to the transmitted
//! torque.
//!
//! For joint i, with q, q̇ the joint state, τ the true transmitted torque and t the time,
//!
//! ```text
//! b_i = c_i                                     constant offset
//!     + k_i τ_i                                 gain error (pose dependent through gravity)
//!     + a_i sin(q_i + φ_i)                      once-per-turn (eccentricity) offset
//!     + ½(F⁺_i + F⁻_i) s_i + ½(F⁺_i − F⁻_i)|s_i|   Coulomb friction, s_i = tanh(q̇_i / ε)
//!     + β_i q̇_i                                 viscous friction
//!     + d_i(t)                                  slow drift: Ornstein-Uhlenbeck, std σ_d, time constant T
//!     + r_i sin(n_i q_i + ψ_i)                  angle-dependent ripple (gear meshing)
//!     + v_i tanh(|q̇_i| / ε) sin(2π f_i t + θ_i)  vibration while moving
//!     + σ_i w                                   Gaussian noise, w ~ N(0, 1)
//! ```
//!
//! The first six terms are a deterministic function of (q, q̇, τ): they belong to the "unit"
//! (the physical robot) and are the same in every episode, so a calibration learned from free
//! motion applies to the grasp episodes. The drift, vibration phases and noise are drawn from
//! the episode seed. Defaults and their justification: `docs/SIMULATION.md`.
//!
//! ```
//! use tg_sim::SensorBias;
//! let off = SensorBias::off();
//! assert!(off.is_off());
//! assert!(!SensorBias::default().is_off());
//! ```

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64;

/// Parameters of the sensor bias model, per joint (N m, rad, s). See the module docs.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorBias {
    /// Constant offset c, N m.
    pub offset: [f64; 6],
    /// Relative gain error k (dimensionless).
    pub gain_error: [f64; 6],
    /// Once-per-turn offset amplitude a, N m.
    pub eccentricity: [f64; 6],
    /// Once-per-turn phase φ, rad.
    pub eccentricity_phase: [f64; 6],
    /// Coulomb friction when moving in +q̇, F⁺, N m.
    pub coulomb_positive: [f64; 6],
    /// Coulomb friction when moving in −q̇, F⁻, N m.
    pub coulomb_negative: [f64; 6],
    /// Velocity scale ε of the smooth sign tanh(q̇/ε), rad/s.
    pub sign_velocity: f64,
    /// Viscous coefficient β, N m s/rad.
    pub viscous: [f64; 6],
    /// Stationary standard deviation of the drift σ_d, N m.
    pub drift_std: [f64; 6],
    /// Drift time constant T, s.
    pub drift_time_constant: f64,
    /// Ripple amplitude r, N m.
    pub ripple: [f64; 6],
    /// Ripple order n, cycles per radian of joint angle.
    pub ripple_order: [f64; 6],
    /// Ripple phase ψ, rad.
    pub ripple_phase: [f64; 6],
    /// Vibration amplitude v at full speed, N m.
    pub vibration: [f64; 6],
    /// Vibration frequency f, Hz.
    pub vibration_frequency: [f64; 6],
    /// White-noise standard deviation σ per sample, N m.
    pub noise_std: [f64; 6],
}

impl Default for SensorBias {
    /// A plausible Mico: 1-3 N of uncalibrated bias at the hand in the grasp poses (measured in
    /// `docs/SIMULATION.md`), the same order as the paper's 2.5 N contact force.
    fn default() -> Self {
        SensorBias {
            offset: [0.35, -0.60, 0.45, -0.12, 0.10, -0.06],
            gain_error: [0.02, 0.03, -0.025, 0.02, -0.02, 0.015],
            eccentricity: [0.12, 0.25, 0.18, 0.05, 0.05, 0.03],
            eccentricity_phase: [0.3, 1.9, -0.8, 2.4, -2.0, 0.9],
            coulomb_positive: [0.40, 0.55, 0.35, 0.12, 0.12, 0.09],
            coulomb_negative: [0.32, 0.45, 0.30, 0.10, 0.09, 0.08],
            sign_velocity: 0.01,
            viscous: [0.5, 0.6, 0.4, 0.1, 0.1, 0.08],
            drift_std: [0.05, 0.08, 0.06, 0.02, 0.02, 0.015],
            drift_time_constant: 120.0,
            ripple: [0.05, 0.08, 0.06, 0.02, 0.02, 0.015],
            ripple_order: [4.0, 6.0, 5.0, 8.0, 8.0, 9.0],
            ripple_phase: [0.0, 1.1, 2.2, 0.4, 1.7, 2.9],
            vibration: [0.08, 0.10, 0.08, 0.03, 0.03, 0.02],
            vibration_frequency: [18.0, 22.0, 27.0, 35.0, 40.0, 45.0],
            noise_std: [0.04, 0.05, 0.04, 0.015, 0.015, 0.01],
        }
    }
}

impl SensorBias {
    /// No bias at all: the measured torque is the true one (for tests).
    pub fn off() -> Self {
        SensorBias {
            offset: [0.0; 6],
            gain_error: [0.0; 6],
            eccentricity: [0.0; 6],
            eccentricity_phase: [0.0; 6],
            coulomb_positive: [0.0; 6],
            coulomb_negative: [0.0; 6],
            sign_velocity: 0.01,
            viscous: [0.0; 6],
            drift_std: [0.0; 6],
            drift_time_constant: 120.0,
            ripple: [0.0; 6],
            ripple_order: [1.0; 6],
            ripple_phase: [0.0; 6],
            vibration: [0.0; 6],
            vibration_frequency: [20.0; 6],
            noise_std: [0.0; 6],
        }
    }

    /// Only the deterministic part (no drift, vibration or noise): what an ideal calibration
    /// from (q, q̇) could learn.
    pub fn deterministic_part(&self) -> Self {
        SensorBias {
            drift_std: [0.0; 6],
            vibration: [0.0; 6],
            noise_std: [0.0; 6],
            ..self.clone()
        }
    }

    /// Every term scaled by `factor` (amplitudes only; phases, orders and frequencies kept).
    pub fn scaled(&self, factor: f64) -> Self {
        let s = |a: [f64; 6]| a.map(|v| v * factor);
        SensorBias {
            offset: s(self.offset),
            gain_error: s(self.gain_error),
            eccentricity: s(self.eccentricity),
            coulomb_positive: s(self.coulomb_positive),
            coulomb_negative: s(self.coulomb_negative),
            viscous: s(self.viscous),
            drift_std: s(self.drift_std),
            ripple: s(self.ripple),
            vibration: s(self.vibration),
            noise_std: s(self.noise_std),
            ..self.clone()
        }
    }

    /// True when every amplitude is zero.
    pub fn is_off(&self) -> bool {
        let zero = |a: &[f64; 6]| a.iter().all(|v| *v == 0.0);
        zero(&self.offset)
            && zero(&self.gain_error)
            && zero(&self.eccentricity)
            && zero(&self.coulomb_positive)
            && zero(&self.coulomb_negative)
            && zero(&self.viscous)
            && zero(&self.drift_std)
            && zero(&self.ripple)
            && zero(&self.vibration)
            && zero(&self.noise_std)
    }

    /// Checks the parameters (finite, non-negative amplitudes where a sign makes no sense).
    pub(crate) fn validate(&self) -> Result<(), crate::SimError> {
        let bad = |setting: &'static str, message: String| crate::SimError::InvalidConfig {
            setting,
            message,
        };
        let all: [(&'static str, &[f64; 6]); 14] = [
            ("bias.offset", &self.offset),
            ("bias.gain_error", &self.gain_error),
            ("bias.eccentricity", &self.eccentricity),
            ("bias.eccentricity_phase", &self.eccentricity_phase),
            ("bias.coulomb_positive", &self.coulomb_positive),
            ("bias.coulomb_negative", &self.coulomb_negative),
            ("bias.viscous", &self.viscous),
            ("bias.drift_std", &self.drift_std),
            ("bias.ripple", &self.ripple),
            ("bias.ripple_order", &self.ripple_order),
            ("bias.ripple_phase", &self.ripple_phase),
            ("bias.vibration", &self.vibration),
            ("bias.vibration_frequency", &self.vibration_frequency),
            ("bias.noise_std", &self.noise_std),
        ];
        for (name, values) in all {
            if values.iter().any(|v| !v.is_finite()) {
                return Err(bad(name, format!("{values:?} holds a non-finite value")));
            }
        }
        for (name, values) in [
            ("bias.drift_std", &self.drift_std),
            ("bias.noise_std", &self.noise_std),
            ("bias.vibration", &self.vibration),
        ] {
            if values.iter().any(|v| *v < 0.0) {
                return Err(bad(name, format!("{values:?} must be >= 0")));
            }
        }
        if !(self.sign_velocity > 0.0 && self.sign_velocity.is_finite()) {
            return Err(bad(
                "bias.sign_velocity",
                format!("{} must be > 0", self.sign_velocity),
            ));
        }
        if !(self.drift_time_constant > 0.0 && self.drift_time_constant.is_finite()) {
            return Err(bad(
                "bias.drift_time_constant",
                format!("{} must be > 0", self.drift_time_constant),
            ));
        }
        Ok(())
    }

    /// The deterministic part of the bias at one joint state (no drift, vibration, noise).
    pub fn deterministic(&self, i: usize, q: f64, qd: f64, tau: f64) -> f64 {
        let s = (qd / self.sign_velocity).tanh();
        self.offset[i]
            + self.gain_error[i] * tau
            + self.eccentricity[i] * (q + self.eccentricity_phase[i]).sin()
            + 0.5 * (self.coulomb_positive[i] + self.coulomb_negative[i]) * s
            + 0.5 * (self.coulomb_positive[i] - self.coulomb_negative[i]) * s.abs()
            + self.viscous[i] * qd
            + self.ripple[i] * (self.ripple_order[i] * q + self.ripple_phase[i]).sin()
    }
}

/// The random state of the bias model in one episode: drift, vibration phases, noise stream.
#[derive(Clone, Debug)]
pub(crate) struct BiasState {
    rng: Pcg64,
    drift: [f64; 6],
    vibration_phase: [f64; 6],
}

impl BiasState {
    /// Seeded from the episode seed (a stream distinct from the scene's).
    pub(crate) fn new(params: &SensorBias, seed: u64) -> Self {
        let mut rng = Pcg64::seed_from_u64(seed ^ 0x5e45_0b1a_5000_0000);
        let mut drift = [0.0; 6];
        let mut vibration_phase = [0.0; 6];
        for i in 0..6 {
            let w: f64 = StandardNormal.sample(&mut rng);
            drift[i] = params.drift_std[i] * w;
            let u: f64 = StandardNormal.sample(&mut rng);
            vibration_phase[i] = u * std::f64::consts::PI;
        }
        BiasState {
            rng,
            drift,
            vibration_phase,
        }
    }

    /// The bias of one sample at time `t`, `dt` after the previous one; advances the drift and
    /// the noise stream. Writes `bias[i]`.
    pub(crate) fn sample(
        &mut self,
        params: &SensorBias,
        t: f64,
        dt: f64,
        q: &[f64; 6],
        qd: &[f64; 6],
        tau: &[f64; 6],
        bias: &mut [f64; 6],
    ) {
        let decay = (-dt / params.drift_time_constant).exp();
        let spread = (1.0 - decay * decay).sqrt();
        for i in 0..6 {
            let w: f64 = StandardNormal.sample(&mut self.rng);
            self.drift[i] = self.drift[i] * decay + params.drift_std[i] * spread * w;
            let n: f64 = StandardNormal.sample(&mut self.rng);
            let moving = (qd[i].abs() / params.sign_velocity).tanh();
            let vibration = params.vibration[i]
                * moving
                * (2.0 * std::f64::consts::PI * params.vibration_frequency[i] * t
                    + self.vibration_phase[i])
                    .sin();
            bias[i] = params.deterministic(i, q[i], qd[i], tau[i])
                + self.drift[i]
                + vibration
                + params.noise_std[i] * n;
        }
    }
}
