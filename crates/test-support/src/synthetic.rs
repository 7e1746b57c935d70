//! Synthetic free-motion data with a known bias, for tests, benchmarks and demos.
//!
//! The ground truth is the model-based structure plus what it cannot express: a friction that
//! varies around the turn of each joint (a strain-wave gear's friction ripple, which the paper's
//! per-joint, per-direction curves would capture) and white sensor noise.

use std::f64::consts::PI;

use tg_kinematics::Robot;

use tg_calibration::rng;
use tg_calibration::{CalibrationError, Direction, FreeMotionDataset, PhysicalParams};

/// The true bias of a synthetic sensor: the model-based structure ([`PhysicalParams`], with
/// `friction_direction` for its `dir`) plus `friction_ripple_i sin(2 q_i) dir(qd_i) + noise`.
#[derive(Clone, Debug, PartialEq)]
pub struct SyntheticBias {
    /// The model-based terms per joint (`mico_like` sets the classic four).
    pub physical: PhysicalParams,
    /// How the true Coulomb friction switches sign (real friction: a few mrad/s wide).
    pub friction_direction: Direction,
    /// Amplitude of the friction ripple sin(2 q_i) dir(qd_i), N m: a product of angle and
    /// direction, which no term of the baseline (not even its gear ripple) expresses.
    pub friction_ripple: Vec<f64>,
    /// Standard deviation of the white sensor noise, N m.
    pub noise_std: f64,
}

impl SyntheticBias {
    /// A plausible bias for a 6-joint arm like the Mico: gravity mis-scaled by a few percent,
    /// offsets of a few tenths of a N m, Coulomb friction 0.2-0.6 N m (as large as the 2.5 N
    /// contact force seen through a 0.2 m lever), some viscous friction, a 0.05-0.15 N m friction
    /// ripple and 0.05 N m of noise; friction switches sign over about ±2 mrad/s.
    pub fn mico_like() -> Self {
        SyntheticBias {
            physical: PhysicalParams::classic(
                vec![1.0, 1.06, 0.95, 1.04, 0.97, 1.02],
                vec![0.30, -0.45, 0.25, -0.12, 0.08, 0.05],
                vec![0.55, 0.60, 0.45, 0.25, 0.22, 0.20],
                vec![0.40, 0.50, 0.35, 0.15, 0.12, 0.10],
            ),
            friction_direction: Direction::Tanh { eps: 0.002 },
            friction_ripple: vec![0.10, 0.15, 0.12, 0.06, 0.05, 0.05],
            noise_std: 0.05,
        }
    }

    /// The bias (without noise) at one state, written into `out`. `g` is the URDF gravity
    /// torque at `q`.
    pub fn evaluate(&self, q: &[f64], qd: &[f64], g: &[f64], out: &mut [f64]) {
        let p = &self.physical;
        for j in 0..out.len() {
            let d = self.friction_direction.apply(qd[j]);
            let (s, c) = q[j].sin_cos();
            out[j] = p.gravity_scale[j] * g[j]
                + p.offset[j]
                + p.coulomb[j] * d
                + p.coulomb_asymmetry[j] * d.abs()
                + p.viscous[j] * qd[j]
                + p.eccentricity_sin[j] * s
                + p.eccentricity_cos[j] * c
                + p.ripple_sin[j] * (p.ripple_order[j] * q[j]).sin()
                + p.ripple_cos[j] * (p.ripple_order[j] * q[j]).cos()
                + self.friction_ripple[j] * (2.0 * q[j]).sin() * d;
        }
    }
}

/// `samples` samples at `dt` seconds of a smooth free motion of `robot` that sweeps each joint
/// back and forth (two incommensurate sinusoids per joint with seeded phases, inside the joint
/// limits, under 0.6 rad/s), with sensor torques from `bias` plus the arm's inertial torque
/// M(q) q̈ (which [`FreeMotionDataset::without_inertia`] takes out again).
///
/// ```
/// use tg_test_support::synthetic::{free_motion, SyntheticBias};
/// use tg_kinematics::Robot;
/// let data = free_motion(&Robot::mico(), &SyntheticBias::mico_like(), 1000, 0.01, 3).unwrap();
/// assert_eq!((data.len(), data.dof()), (1000, 6));
/// ```
///
/// # Errors
/// [`CalibrationError::RobotMismatch`] when `bias` is not for `robot.dof()` joints.
pub fn free_motion(
    robot: &Robot,
    bias: &SyntheticBias,
    samples: usize,
    dt: f64,
    seed: u64,
) -> Result<FreeMotionDataset, CalibrationError> {
    let n = robot.dof();
    if bias.physical.dof() != n || bias.friction_ripple.len() != n {
        return Err(CalibrationError::RobotMismatch {
            message: format!(
                "synthetic bias for {} joints, robot '{}' has {n}",
                bias.physical.dof(),
                robot.name()
            ),
        });
    }
    let mut g_rng = rng::generator(seed, 0x73796e);
    // Per joint: centre and amplitude inside the limits, two frequencies (rad/s) and phases.
    let motion: Vec<[f64; 6]> = robot
        .joints()
        .iter()
        .map(|j| {
            let (lo, hi) = (j.limits.lower, j.limits.upper);
            let (centre, half) = if lo.is_finite() && hi.is_finite() {
                ((lo + hi) / 2.0, 0.85 * (hi - lo) / 2.0)
            } else {
                (PI, PI)
            };
            let amp = half.min(2.0);
            let w1 = 0.12 + 0.06 * rng::uniform(&mut g_rng);
            let w2 = 0.31 + 0.09 * rng::uniform(&mut g_rng);
            let p1 = 2.0 * PI * rng::uniform(&mut g_rng);
            let p2 = 2.0 * PI * rng::uniform(&mut g_rng);
            [centre, amp, w1, w2, p1, p2]
        })
        .collect();
    let mut ws = robot.workspace();
    let (mut t, mut q, mut qd, mut tau) = (
        Vec::with_capacity(samples),
        Vec::with_capacity(samples * n),
        Vec::with_capacity(samples * n),
        Vec::with_capacity(samples * n),
    );
    let (mut qk, mut qdk, mut qddk) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut g, mut b, mut with, mut without) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let zero = vec![0.0; n];
    for k in 0..samples {
        let s = k as f64 * dt;
        for j in 0..n {
            let [c, a, w1, w2, p1, p2] = motion[j];
            // 0.7 and 0.3 of the amplitude keep the sum inside it.
            let (s1, c1) = (w1 * s + p1).sin_cos();
            let (s2, c2) = (w2 * s + p2).sin_cos();
            qk[j] = c + a * (0.7 * s1 + 0.3 * s2);
            qdk[j] = a * (0.7 * w1 * c1 + 0.3 * w2 * c2);
            qddk[j] = -a * (0.7 * w1 * w1 * s1 + 0.3 * w2 * w2 * s2);
        }
        robot.gravity_torques(&qk, &mut ws, &mut g)?;
        bias.evaluate(&qk, &qdk, &g, &mut b);
        // The arm's own inertial torque M(q) q̈, as a torque sensor in free motion measures it.
        robot.inverse_dynamics(&qk, &qdk, &qddk, &mut ws, &mut with)?;
        robot.inverse_dynamics(&qk, &qdk, &zero, &mut ws, &mut without)?;
        t.push(s);
        q.extend_from_slice(&qk);
        qd.extend_from_slice(&qdk);
        tau.extend(
            (0..n).map(|j| b[j] + with[j] - without[j] + bias.noise_std * gaussian(&mut g_rng)),
        );
    }
    let names = robot.joints().iter().map(|j| j.name.clone()).collect();
    FreeMotionDataset::from_columns(n, t, q, qd, tau)?.with_joint_names(names)
}

/// A standard normal variate (Box-Muller), from the crate's fixed generator.
fn gaussian(g: &mut rand_pcg::Pcg64) -> f64 {
    let u1 = 1.0 - rng::uniform(g);
    let u2 = rng::uniform(g);
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}
