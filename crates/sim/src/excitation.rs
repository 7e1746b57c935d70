//! Free-motion data collection for the torque-sensor calibration: every joint swept both ways
//! at several speeds, then random multi-joint motions, with no contact.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

use crate::error::SimError;
use crate::scene::MIN_CLEARANCE;
use crate::sim::{JointCommand, Scene, Sim, SimConfig};

/// The nominal start of the default object scenes (the horizontal approach to the soda can),
/// the centre of the default excitation so that calibration covers the grasp workspace.
pub const GRASP_WORKSPACE_CENTER: [f64; 6] = [1.415, 1.564, 4.263, 0.859, 1.818, 2.134];

/// What to excite and for how long.
#[derive(Clone, Debug, PartialEq)]
pub struct ExcitationPlan {
    /// Simulated duration, s (20-30x faster in wall time at the default settings). About 70 %
    /// goes to the single-joint sweeps, the rest to random multi-joint motions.
    pub duration: f64,
    /// Centre configuration of the sweeps, rad.
    pub center: [f64; 6],
    /// Half range of the sweep of each joint about the centre, rad (shortened where the arm
    /// would come closer than `min_clearance` to the table).
    pub range: [f64; 6],
    /// Sweep speeds, rad/s (clamped to the joint velocity limits), in the order swept. Each
    /// (joint, speed) sweep gets an equal share of the time: a sweep that would not fit is
    /// shortened (at least 0.05 rad each way), so list the fast speeds first.
    pub speeds: Vec<f64>,
    /// Acceleration of the trapezoidal speed profiles, rad/s^2.
    pub acceleration: f64,
    /// Pause at each waypoint, s (static samples).
    pub dwell: f64,
    /// Smallest distance between the arm and the table along every path, m.
    pub min_clearance: f64,
    /// Seed of the random multi-joint waypoints and of the sensor noise.
    pub seed: u64,
}

impl Default for ExcitationPlan {
    fn default() -> Self {
        ExcitationPlan {
            duration: 240.0,
            center: GRASP_WORKSPACE_CENTER,
            range: [0.5, 0.35, 0.5, 0.8, 0.6, 0.8],
            speeds: vec![0.4, 0.15, 0.05],
            acceleration: 2.0,
            dwell: 0.3,
            min_clearance: 0.015,
            seed: 0,
        }
    }
}

/// Logged free motion, one row per control period; matrices are row-major `rows x 6`.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct FreeMotionLog {
    /// Sample rate, Hz.
    pub rate_hz: u32,
    /// Number of rows.
    pub rows: usize,
    /// Time, s.
    pub t: Vec<f64>,
    /// Joint angles, rad.
    pub q: Vec<f64>,
    /// Joint velocities, rad/s.
    pub qd: Vec<f64>,
    /// Measured torques (true + bias), N m.
    pub tau_measured: Vec<f64>,
    /// True transmitted torques, N m.
    pub tau_true: Vec<f64>,
    /// Rows during which any part of the arm touched the table (should be 0).
    pub contact_rows: usize,
}

impl FreeMotionLog {
    /// Row `i` of a `rows x 6` matrix of this log.
    pub fn row(matrix: &[f64], i: usize) -> &[f64] {
        &matrix[6 * i..6 * i + 6]
    }
}

/// One straight joint-space move with a trapezoidal speed profile, then a dwell.
#[derive(Clone, Copy, Debug)]
struct Segment {
    from: [f64; 6],
    to: [f64; 6],
    speed: f64,
}

impl Segment {
    /// Path parameter (distance along the largest joint move) and its rate at time `t`.
    fn profile(&self, t: f64, accel: f64) -> (f64, f64, f64) {
        let d = self.distance();
        let v = self.speed;
        let (t_acc, total) = if d > v * v / accel {
            (v / accel, d / v + v / accel)
        } else {
            let ta = (d / accel).sqrt();
            (ta, 2.0 * ta)
        };
        let peak = accel * t_acc;
        let s = if t <= 0.0 {
            (0.0, 0.0)
        } else if t < t_acc {
            (0.5 * accel * t * t, accel * t)
        } else if t < total - t_acc {
            (0.5 * accel * t_acc * t_acc + peak * (t - t_acc), peak)
        } else if t < total {
            let r = total - t;
            (d - 0.5 * accel * r * r, accel * r)
        } else {
            (d, 0.0)
        };
        (s.0, s.1, total)
    }

    fn distance(&self) -> f64 {
        (0..6).fold(0.0_f64, |m, i| m.max((self.to[i] - self.from[i]).abs()))
    }

    fn at(&self, s: f64) -> [f64; 6] {
        let d = self.distance().max(1e-12);
        let mut q = self.from;
        for i in 0..6 {
            q[i] += (self.to[i] - self.from[i]) * (s / d);
        }
        q
    }
}

fn path_clear(sim: &Sim, a: &[f64; 6], b: &[f64; 6], min_clearance: f64) -> bool {
    let seg = Segment {
        from: *a,
        to: *b,
        speed: 1.0,
    };
    let d = seg.distance();
    let n = ((d / 0.02).ceil() as usize).max(1);
    (0..=n).all(|k| sim.clearance(&seg.at(d * k as f64 / n as f64)) >= min_clearance)
}

/// The farthest point from `center` along joint `i` in direction `sign` within `range` whose
/// whole path stays clear of the table.
fn sweep_end(
    sim: &Sim,
    plan: &ExcitationPlan,
    i: usize,
    sign: f64,
    lo: f64,
    hi: f64,
    range: f64,
) -> f64 {
    let mut reach = plan.center[i];
    let step = 0.01;
    let mut x = 0.0;
    while x + step <= range + 1e-12 {
        x += step;
        let qi = plan.center[i] + sign * x;
        if qi < lo || qi > hi {
            break;
        }
        let mut q = plan.center;
        q[i] = qi;
        if sim.clearance(&q) < plan.min_clearance {
            break;
        }
        reach = qi;
    }
    reach
}

/// Runs the excitation and logs it.
///
/// ```
/// use tg_sim::{collect_free_motion, ExcitationPlan, SimConfig};
/// let plan = ExcitationPlan { duration: 0.2, ..Default::default() };
/// let log = collect_free_motion(&SimConfig::default(), &plan).unwrap();
/// assert_eq!(log.rows, 200);
/// assert_eq!(log.q.len(), 6 * log.rows);
/// assert_eq!(log.contact_rows, 0);
/// ```
///
/// # Errors
/// An invalid plan (non-finite values, non-positive speeds or duration, a centre that touches
/// the table) or configuration.
pub fn collect_free_motion(
    config: &SimConfig,
    plan: &ExcitationPlan,
) -> Result<FreeMotionLog, SimError> {
    let bad = |setting: &'static str, message: String| SimError::InvalidConfig { setting, message };
    if !(plan.duration > 0.0 && plan.duration.is_finite()) {
        return Err(bad(
            "excitation.duration",
            format!("{} must be > 0", plan.duration),
        ));
    }
    if plan.speeds.is_empty() || plan.speeds.iter().any(|v| !(*v > 0.0 && v.is_finite())) {
        return Err(bad(
            "excitation.speeds",
            format!("{:?} must be non-empty and > 0", plan.speeds),
        ));
    }
    if !(plan.acceleration > 0.0 && plan.acceleration.is_finite()) {
        return Err(bad(
            "excitation.acceleration",
            format!("{} must be > 0", plan.acceleration),
        ));
    }
    if plan
        .range
        .iter()
        .chain(&plan.center)
        .any(|v| !v.is_finite())
        || plan.range.iter().any(|r| *r < 0.0)
    {
        return Err(bad(
            "excitation.range",
            "centre and range must be finite, range >= 0".into(),
        ));
    }
    if !(plan.dwell >= 0.0 && plan.dwell.is_finite()) {
        return Err(bad(
            "excitation.dwell",
            format!("{} must be >= 0", plan.dwell),
        ));
    }
    let mut sim = Sim::new(config.clone(), Scene::FreeSpace { start: plan.center })?;
    sim.reset(plan.seed)?;
    let min_clearance = plan.min_clearance.max(MIN_CLEARANCE);
    if sim.clearance(&plan.center) < min_clearance {
        return Err(bad(
            "excitation.center",
            format!(
                "the centre pose is {:.1} mm from the table",
                sim.clearance(&plan.center) * 1e3
            ),
        ));
    }
    let limits: Vec<(f64, f64, f64)> = sim
        .robot()
        .joints()
        .iter()
        .map(|j| (j.limits.lower, j.limits.upper, j.limits.velocity))
        .collect();

    // Single-joint sweeps, both ways, at every speed, each within its share of the time.
    let share = 0.7 * plan.duration / (6 * plan.speeds.len()) as f64;
    let mut segments = Vec::new();
    for &speed in &plan.speeds {
        for i in 0..6 {
            let (lo, hi, vmax) = limits[i];
            let v = speed.min(0.95 * vmax);
            // centre -> low -> high -> centre covers 4 x the amplitude.
            let moving = (share - 3.0 * plan.dwell - 6.0 * v / plan.acceleration).max(0.0);
            let amplitude = plan.range[i].min((v * moving / 4.0).max(0.05));
            let low = sweep_end(&sim, plan, i, -1.0, lo, hi, amplitude);
            let high = sweep_end(&sim, plan, i, 1.0, lo, hi, amplitude);
            let mut a = plan.center;
            a[i] = low;
            let mut b = plan.center;
            b[i] = high;
            for (from, to) in [(plan.center, a), (a, b), (b, plan.center)] {
                segments.push(Segment { from, to, speed: v });
            }
        }
    }
    let vmax_all = limits.iter().fold(f64::INFINITY, |m, l| m.min(l.2));
    let mut rng = Pcg64::seed_from_u64(plan.seed);
    let mut next_random = |from: [f64; 6], sim: &Sim| -> Segment {
        for _ in 0..200 {
            let mut to = plan.center;
            for i in 0..6 {
                let (lo, hi, _) = limits[i];
                to[i] =
                    (plan.center[i] + plan.range[i] * rng.random_range(-1.0..=1.0)).clamp(lo, hi);
            }
            if path_clear(sim, &from, &to, min_clearance) {
                let speed =
                    plan.speeds[rng.random_range(0..plan.speeds.len())].min(0.95 * vmax_all);
                return Segment { from, to, speed };
            }
        }
        Segment {
            from,
            to: plan.center,
            speed: plan.speeds[0].min(0.95 * vmax_all),
        }
    };

    let rate = config.control_rate_hz;
    let period = 1.0 / rate as f64;
    let rows = (plan.duration / period).round() as usize;
    let mut log = FreeMotionLog {
        rate_hz: rate,
        rows,
        t: Vec::with_capacity(rows),
        q: Vec::with_capacity(6 * rows),
        qd: Vec::with_capacity(6 * rows),
        tau_measured: Vec::with_capacity(6 * rows),
        tau_true: Vec::with_capacity(6 * rows),
        contact_rows: 0,
    };
    let mut scripted = segments.into_iter();
    let mut segment = scripted.next().unwrap_or(Segment {
        from: plan.center,
        to: plan.center,
        speed: 0.1,
    });
    let mut t0 = 0.0;
    let mut cmd = JointCommand::default();
    for _ in 0..rows {
        let mut t = sim.time() + period - t0;
        if t > segment.profile(t, plan.acceleration).2 + plan.dwell {
            segment = match scripted.next() {
                Some(seg) => seg,
                None => next_random(segment.to, &sim),
            };
            t0 = sim.time();
            t = period;
        }
        // Track the moving reference point of the path, with a little feedback on q.
        let (s, sd, _) = segment.profile(t, plan.acceleration);
        let q_des = segment.at(s);
        let d = segment.distance().max(1e-12);
        let q = sim.observation().q;
        for i in 0..6 {
            cmd.joint_velocity[i] =
                (segment.to[i] - segment.from[i]) / d * sd + 4.0 * (q_des[i] - q[i]);
        }
        sim.step(&cmd)?;
        let obs = sim.observation();
        let truth = sim.ground_truth();
        log.t.push(obs.t);
        log.q.extend_from_slice(&obs.q);
        log.qd.extend_from_slice(&obs.qd);
        log.tau_measured.extend_from_slice(&obs.tau_measured);
        log.tau_true.extend_from_slice(&truth.tau_true);
        if truth.contacts.robot_fixture {
            log.contact_rows += 1;
        }
    }
    Ok(log)
}
