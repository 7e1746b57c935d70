//! Free-motion data collection for the torque-sensor calibration: every joint swept both ways
//! at several speeds about one or more centres, an optional scripted tour (e.g. the approach and
//! lift of every benchmark scene, [`ExcitationPlan::covering`]), then random multi-joint
//! motions, with no contact.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

use crate::coverage::{joint_distance, medoids, GraspPhase, SceneConfiguration};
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
    /// shortened (at least 0.05 rad each way), so list the fast speeds first. When the sweeps'
    /// time cannot hold even the shortest sweeps about every centre, only the first centres are
    /// swept (at least `center`), as many as it holds.
    pub speeds: Vec<f64>,
    /// Acceleration of the trapezoidal speed profiles, rad/s^2.
    pub acceleration: f64,
    /// Pause at each waypoint, s (static samples).
    pub dwell: f64,
    /// Smallest distance between the arm and the table along every path, m.
    pub min_clearance: f64,
    /// Seed of the random multi-joint waypoints and of the sensor noise.
    pub seed: u64,
    /// Further sweep centres after `center`, rad (empty by default): the single-joint sweeps
    /// run about each centre in turn, with a move between them, and the random moves go about
    /// a centre drawn among all. A centre that cannot be reached clear of the table is skipped
    /// (counted in [`FreeMotionLog::skipped_moves`]).
    pub extra_centers: Vec<[f64; 6]>,
    /// Fraction of `duration` given to the single-joint sweeps, shared equally among the
    /// centres (default 0.7).
    pub sweep_fraction: f64,
    /// Scripted moves after the sweeps, in order (empty by default). A move whose straight
    /// path would come closer than `min_clearance` to the table goes through a centre, or rolls
    /// the last joint first or last, whichever makes both legs clear, or is skipped.
    pub tour: Vec<Waypoint>,
    /// Whether the time left after the sweeps and the tour goes to random multi-joint moves
    /// (default `true`) or to repeating the sweeps (`false`: single-joint motion only).
    pub multi_joint: bool,
}

/// One scripted move of [`ExcitationPlan::tour`]: a straight joint-space move to `q`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Waypoint {
    /// Target configuration, rad.
    pub q: [f64; 6],
    /// Speed of the largest joint move, rad/s (clamped to the joint velocity limits).
    pub speed: f64,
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
            extra_centers: Vec::new(),
            sweep_fraction: 0.7,
            tour: Vec::new(),
            multi_joint: true,
        }
    }
}

/// Joint speeds of the scripted approaches and lifts of [`ExcitationPlan::covering`], rad/s:
/// the controller's approach at v_dz = 5.5 mm/s moves the Mico's joints at about 0.005-0.02
/// rad/s, inside the tanh(qd / 0.01) transition of the direction feature, so the data must
/// hold such speeds; 0.05 adds the faster end of the lift.
pub const APPROACH_SPEEDS: [f64; 4] = [0.005, 0.01, 0.02, 0.05];

impl ExcitationPlan {
    /// The paper's data: every joint swept alone, both ways, at each speed, about the grasp
    /// pose ([`GRASP_WORKSPACE_CENTER`]), repeated for `duration`; no multi-joint motion, so
    /// that the bias of each joint depends on its own angle and direction only, the assumption
    /// of the per-joint model (`paper-mlp`).
    ///
    /// ```
    /// let plan = tg_sim::ExcitationPlan::single_joint_sweeps(90.0);
    /// assert!(!plan.multi_joint && plan.sweep_fraction == 1.0);
    /// ```
    pub fn single_joint_sweeps(duration: f64) -> Self {
        ExcitationPlan {
            duration,
            sweep_fraction: 1.0,
            multi_joint: false,
            ..Default::default()
        }
    }

    /// A plan that covers the given scene configurations ([`crate::scene_configurations`]):
    /// single-joint sweeps about `k` representative centres (k-medoids of the configurations,
    /// `k` the smallest, at most 8, that puts every configuration within 0.3 rad of a centre;
    /// each centre moved to its grasp's highest configuration, the lift, to stay clear of the
    /// table), then a tour of grasps chosen so that every configuration is within 0.05 rad of
    /// a toured one of the same phase: each entered from its lift configuration, then replayed
    /// start -> contact -> lift at the controller's slow joint speeds ([`APPROACH_SPEEDS`],
    /// cycled) as far as the tour fits in 55 % of `duration` (the others at 0.3 rad/s), then random
    /// multi-joint moves about the centres. The sweeps (at 0.2 rad/s) get 20 % of `duration`,
    /// about as many centres as that holds (one for `bench.toml` at 120 s, all eight at 600 s);
    /// with many scenes the tour needs minutes: for `bench.toml` use about 600 s (measured: every
    /// configuration but two off-branch ball episodes within 0.105 rad, `tests/coverage.rs`).
    /// A 120 s recording reaches 114 of its 184 waypoints, the demo's 300 s sessions 176.
    ///
    /// ```
    /// use tg_sim::{scene_configurations, ExcitationPlan, ObjectSpec};
    /// let can = ObjectSpec::bundled("soda_can").unwrap();
    /// let configs = scene_configurations(&[can], 0, 0).unwrap();
    /// let plan = ExcitationPlan::covering(&configs, 240.0).unwrap();
    /// assert!(plan.tour.iter().all(|w| configs.iter().any(|c| c.q == w.q)));
    /// assert!(plan.tour.iter().any(|w| w.speed <= 0.01));
    /// ```
    ///
    /// # Errors
    /// [`SimError::InvalidConfig`] for no configurations or a non-positive duration.
    pub fn covering(configs: &[SceneConfiguration], duration: f64) -> Result<Self, SimError> {
        if configs.is_empty() {
            return Err(bad("excitation.covering", "no configurations".into()));
        }
        if !(duration > 0.0 && duration.is_finite()) {
            return Err(bad(
                "excitation.duration",
                format!("{duration} must be > 0"),
            ));
        }
        let points: Vec<[f64; 6]> = configs.iter().map(|c| c.q).collect();
        let (centres, radius) = covering_medoids(&points);
        let grasps = group_grasps(configs);
        let grasp_of = |i: usize| grasps.iter().position(|g| g.contains(&i)).unwrap_or(0);
        // Centres at the highest configuration of the medoid's grasp (its lift): sweeps and
        // moves about it keep farther from the table than about a start at table height.
        let centre_q: Vec<[f64; 6]> = centres
            .iter()
            .map(|&c| points[highest(configs, &grasps[grasp_of(c)])])
            .collect();
        let chosen = tour_grasps(&points, &grasps);
        let (mut tour, replays) = tour_of(configs, &points, &grasps, chosen, centre_q[0]);
        slow_replays(&mut tour, &replays, centre_q[0], duration);
        let min_clearance = configs
            .iter()
            .map(|c| c.clearance)
            .fold(f64::INFINITY, f64::min);
        Ok(ExcitationPlan {
            duration,
            center: centre_q[0],
            extra_centers: centre_q[1..].to_vec(),
            // The sweeps' ceiling: over each cluster and a little beyond. Their time share
            // usually binds first: with bench.toml's 8 centres, 120 s holds the shortest sweeps
            // (0.05 rad each way) about one centre, 600 s about all eight; the tour and the
            // random moves bring the range.
            range: [radius.max(0.15) + 0.1; 6],
            // One sweep speed: with up to 8 centres even the shortest sweeps (0.05 rad each
            // way) at several speeds would take the whole duration; the tour brings the slow
            // speeds.
            speeds: vec![0.2],
            sweep_fraction: 0.2,
            tour,
            // Within 1 mm of the lowest scene configuration, never below MIN_CLEARANCE.
            min_clearance: (min_clearance - 0.001).clamp(MIN_CLEARANCE, 0.015),
            ..Default::default()
        })
    }
}

/// The medoids of `points` (indices) and their cluster radius: enough centres that each
/// cluster fits in the sweep half-range (0.3 rad), at most 8 so that each centre's sweeps keep
/// a useful share of the time.
fn covering_medoids(points: &[[f64; 6]]) -> (Vec<usize>, f64) {
    let mut k = 1;
    let mut centres = medoids(points, k);
    while k < 8 && cluster_radius(points, &centres) > 0.3 {
        k += 1;
        centres = medoids(points, k);
    }
    let radius = cluster_radius(points, &centres);
    (centres, radius)
}

/// The grasps: start -> contact -> lift of one sample each, as indices into `configs`.
fn group_grasps(configs: &[SceneConfiguration]) -> Vec<Vec<usize>> {
    let mut grasps: Vec<Vec<usize>> = Vec::new();
    for (i, c) in configs.iter().enumerate() {
        let same = grasps.last().is_some_and(|g: &Vec<usize>| {
            let first = &configs[g[0]];
            first.scene == c.scene && first.sample_index == c.sample_index
        });
        if same && c.phase != GraspPhase::Start {
            if let Some(g) = grasps.last_mut() {
                g.push(i);
            }
        } else {
            grasps.push(vec![i]);
        }
    }
    grasps
}

/// The configuration of grasp `g` farthest from the table (its lift).
fn highest(configs: &[SceneConfiguration], g: &[usize]) -> usize {
    g.iter()
        .copied()
        .max_by(|&a, &b| configs[a].clearance.total_cmp(&configs[b].clearance))
        .unwrap_or(g[0])
}

/// The grasps the tour visits: enough that every configuration is within TOUR_RADIUS of a
/// visited one of the same phase, chosen farthest first.
fn tour_grasps(points: &[[f64; 6]], grasps: &[Vec<usize>]) -> Vec<usize> {
    const TOUR_RADIUS: f64 = 0.05;
    let phase_distance = |g: usize, h: usize| {
        grasps[g]
            .iter()
            .zip(&grasps[h])
            .map(|(&a, &b)| joint_distance(&points[a], &points[b]))
            .fold(0.0, f64::max)
    };
    let mut chosen: Vec<usize> = vec![0];
    let mut gap: Vec<f64> = (0..grasps.len()).map(|g| phase_distance(0, g)).collect();
    while let Some((far, d)) = gap
        .iter()
        .copied()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))
    {
        if d <= TOUR_RADIUS {
            break;
        }
        chosen.push(far);
        for (g, x) in gap.iter_mut().enumerate() {
            *x = x.min(phase_distance(far, g));
        }
    }
    chosen
}

/// Joint speed of the tour's moves but the slowed replays, rad/s.
const TOUR_TRANSFER_SPEED: f64 = 0.3;

/// The tour through the `chosen` grasps from `start`, in nearest-neighbour order, all at
/// transfer speed: each grasp entered from above (its lift configuration) and replayed
/// start -> contact -> lift. Also the indices into the tour of the approach and lift moves,
/// which may go slow.
fn tour_of(
    configs: &[SceneConfiguration],
    points: &[[f64; 6]],
    grasps: &[Vec<usize>],
    mut chosen: Vec<usize>,
    start: [f64; 6],
) -> (Vec<Waypoint>, Vec<usize>) {
    let mut at = start;
    let mut tour = Vec::new();
    let mut replays = Vec::new();
    while !chosen.is_empty() {
        let (pos, _) = chosen
            .iter()
            .enumerate()
            .map(|(p, &g)| {
                (
                    p,
                    joint_distance(&at, &points[highest(configs, &grasps[g])]),
                )
            })
            .fold((0, f64::INFINITY), |b, x| if x.1 < b.1 { x } else { b });
        let g = chosen.swap_remove(pos);
        for (n, &i) in std::iter::once(&highest(configs, &grasps[g]))
            .chain(&grasps[g])
            .enumerate()
        {
            if n >= 2 {
                replays.push(tour.len());
            }
            tour.push(Waypoint {
                q: points[i],
                speed: TOUR_TRANSFER_SPEED,
            });
        }
        at = points[grasps[g][grasps[g].len() - 1]];
    }
    (tour, replays)
}

/// Slows down as many `replays` of the tour from `start` as fit in the 55 % of `duration` left
/// to the tour (20 % sweeps, 25 % random moves), the whole tour at transfer speed counted first.
fn slow_replays(tour: &mut [Waypoint], replays: &[usize], start: [f64; 6], duration: f64) {
    let transfer = TOUR_TRANSFER_SPEED;
    let dwell = ExcitationPlan::default().dwell;
    let step = |from: &[f64; 6], w: &Waypoint| joint_distance(from, &w.q) / w.speed + dwell;
    let mut from = start;
    let mut used = 0.0;
    let mut lengths = Vec::with_capacity(tour.len());
    for w in tour.iter() {
        used += step(&from, w);
        lengths.push(joint_distance(&from, &w.q));
        from = w.q;
    }
    let budget = 0.55 * duration;
    for (n, &i) in replays.iter().enumerate() {
        let v = APPROACH_SPEEDS[n % APPROACH_SPEEDS.len()];
        let extra = lengths[i] / v - lengths[i] / transfer;
        if used + extra <= budget {
            tour[i].speed = v;
            used += extra;
        }
    }
}

/// The largest distance from a point to its nearest centre.
fn cluster_radius(points: &[[f64; 6]], centres: &[usize]) -> f64 {
    points
        .iter()
        .map(|p| {
            centres
                .iter()
                .map(|&c| joint_distance(&points[c], p))
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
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
    /// Centres and tour moves skipped because no path to them stays clear of the table.
    pub skipped_moves: usize,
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
#[allow(clippy::too_many_arguments)]
fn sweep_end(
    sim: &Sim,
    plan: &ExcitationPlan,
    center: &[f64; 6],
    i: usize,
    sign: f64,
    lo: f64,
    hi: f64,
    range: f64,
) -> f64 {
    let mut reach = center[i];
    let step = 0.01;
    let mut x = 0.0;
    while x + step <= range + 1e-12 {
        x += step;
        let qi = center[i] + sign * x;
        if qi < lo || qi > hi {
            break;
        }
        let mut q = *center;
        q[i] = qi;
        if sim.clearance(&q) < plan.min_clearance {
            break;
        }
        reach = qi;
    }
    reach
}

/// The shortest single-joint sweep, rad each way: one that its share of the time cannot hold
/// is taken this long, or not at all ([`ExcitationPlan::speeds`]).
const MIN_SWEEP: f64 = 0.05;

/// Longest free-motion collection, s (30 min). The log holds about 200 bytes per 1 kHz sample,
/// so this is about 360 MB; the default plan collects 240 s.
pub const MAX_COLLECT_DURATION: f64 = 1800.0;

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
    collect_free_motion_until(config, plan, &|| false)
}

/// Control ticks between two looks at the stop request of [`collect_free_motion_until`]: 0.1 s
/// of simulated time at 1 kHz, a few milliseconds of wall time.
const STOP_CHECK_TICKS: usize = 100;

/// [`collect_free_motion`] that ends early when `stop` returns true (asked every
/// `STOP_CHECK_TICKS` control ticks, so a Ctrl-C handler or a Python signal check can end a
/// long collection within milliseconds). With a `stop` that never fires the log is bit for bit
/// that of `collect_free_motion`.
///
/// ```
/// use tg_sim::{collect_free_motion_until, ExcitationPlan, SimConfig, SimError};
/// let plan = ExcitationPlan { duration: 60.0, ..Default::default() };
/// let err = collect_free_motion_until(&SimConfig::default(), &plan, &|| true).unwrap_err();
/// assert!(matches!(err, SimError::Cancelled { .. }));
/// ```
///
/// # Errors
/// As [`collect_free_motion`], and [`SimError::Cancelled`] (with the simulated time reached)
/// when `stop` fired.
pub fn collect_free_motion_until(
    config: &SimConfig,
    plan: &ExcitationPlan,
    stop: &dyn Fn() -> bool,
) -> Result<FreeMotionLog, SimError> {
    collect_free_motion_streamed(config, plan, stop, &mut |_, _| Ok(()))
}

/// Where [`collect_free_motion_streamed`] hands the rows: the log so far and the range of its
/// rows that are new.
pub type RowSink<'a, E> = dyn FnMut(&FreeMotionLog, std::ops::Range<usize>) -> Result<(), E> + 'a;

/// [`collect_free_motion_until`] that also hands the rows to `sink` as they are made: every
/// `STOP_CHECK_TICKS` control ticks (0.1 s of simulated time at 1 kHz) `sink(log, rows)` gets
/// the log so far and the range of its rows that are new, and once more with the last rows
/// before the collection ends, whether it completed or `stop` fired. A caller that writes them
/// out (the command line's `collect`) keeps, on a kill, everything but the last batch, and on a
/// stop, everything. An error from `sink` ends the collection with that error.
///
/// ```
/// use tg_sim::{collect_free_motion_streamed, ExcitationPlan, SimConfig, SimError};
/// let plan = ExcitationPlan { duration: 0.25, ..Default::default() };
/// let mut seen = 0;
/// let log = collect_free_motion_streamed(&SimConfig::default(), &plan, &|| false, &mut |log, rows| {
///     assert_eq!(rows.start, seen);
///     seen = rows.end;
///     assert_eq!(log.t.len(), rows.end);
///     Ok::<(), SimError>(())
/// })?;
/// assert_eq!(seen, log.rows);
/// # Ok::<(), SimError>(())
/// ```
///
/// # Errors
/// As [`collect_free_motion_until`] (converted into `E`), and `sink`'s own errors.
pub fn collect_free_motion_streamed<E: From<SimError>>(
    config: &SimConfig,
    plan: &ExcitationPlan,
    stop: &dyn Fn() -> bool,
    sink: &mut RowSink<'_, E>,
) -> Result<FreeMotionLog, E> {
    validate_plan(plan)?;
    let mut sim = Sim::new(config.clone(), Scene::FreeSpace { start: plan.center })?;
    sim.reset(plan.seed)?;
    let script = Script::new(&sim, plan)?.build();
    record(config, plan, &mut sim, script, stop, sink)
}

/// The [`SimError::InvalidConfig`] of an excitation setting.
fn bad(setting: &'static str, message: String) -> SimError {
    SimError::InvalidConfig { setting, message }
}

/// The checks of a plan that need no simulation, in the order their errors take precedence.
fn validate_plan(plan: &ExcitationPlan) -> Result<(), SimError> {
    if !(plan.duration > 0.0 && plan.duration <= MAX_COLLECT_DURATION) {
        return Err(bad(
            "excitation.duration",
            format!(
                "{} s must be in (0, {MAX_COLLECT_DURATION}] s",
                plan.duration
            ),
        ));
    }
    // The slowest URDF joint speed limit (joints 1-3, 36 deg/s): faster sweeps would be
    // clamped by the drives and log another speed than planned.
    const MAX_SWEEP_SPEED: f64 = 0.6283;
    if plan.speeds.is_empty()
        || plan.speeds.len() > 64
        || plan
            .speeds
            .iter()
            .any(|v| !(*v > 0.0 && *v <= MAX_SWEEP_SPEED))
    {
        return Err(bad(
            "excitation.speeds",
            format!(
                "{:?} must hold 1 to 64 speeds in (0, {MAX_SWEEP_SPEED}] rad/s",
                plan.speeds
            ),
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
    if !(plan.sweep_fraction > 0.0 && plan.sweep_fraction <= 1.0) {
        return Err(bad(
            "excitation.sweep_fraction",
            format!("{} must be in (0, 1]", plan.sweep_fraction),
        ));
    }
    if plan.extra_centers.iter().flatten().any(|v| !v.is_finite()) {
        return Err(bad(
            "excitation.extra_centers",
            "centres must be finite".into(),
        ));
    }
    if plan
        .tour
        .iter()
        .any(|w| !(w.speed > 0.0 && w.speed.is_finite()) || w.q.iter().any(|v| !v.is_finite()))
    {
        return Err(bad(
            "excitation.tour",
            "waypoints must be finite with speeds > 0".into(),
        ));
    }
    Ok(())
}

/// The scripted part of a collection, planned before the first tick, and what the random
/// moves after it need.
struct Planned<'a> {
    /// The sweeps, the tour and (single-joint plans) the way back to the centre.
    segments: Vec<Segment>,
    /// What repeats once `segments` ran out: a copy of them, or empty for random moves.
    cycle: Vec<Segment>,
    /// The random moves after the script.
    random: RandomMoves<'a>,
    /// Centres and tour moves with no clear path.
    skipped: usize,
}

/// Plans the scripted moves of a collection on the reset simulation: the sweeps about each
/// centre, the tour and the way back, each leg checked clear of the table.
struct Script<'s, 'p> {
    sim: &'s Sim,
    plan: &'p ExcitationPlan,
    min_clearance: f64,
    /// Lower limit, upper limit and velocity limit of each joint.
    limits: Vec<(f64, f64, f64)>,
    /// The lowest joint velocity limit.
    vmax_all: f64,
    /// The plan's centre and its extra centres that are clear of the table.
    centres: Vec<[f64; 6]>,
    segments: Vec<Segment>,
    /// Where the script has brought the arm so far.
    at: [f64; 6],
    skipped: usize,
}

impl<'s, 'p> Script<'s, 'p> {
    /// Checks the centre's clearance and gathers the limits and the clear centres.
    fn new(sim: &'s Sim, plan: &'p ExcitationPlan) -> Result<Self, SimError> {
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
        let vmax_all = limits.iter().fold(f64::INFINITY, |m, l| m.min(l.2));
        let mut skipped = 0;
        let centres: Vec<[f64; 6]> = std::iter::once(plan.center)
            .chain(
                plan.extra_centers
                    .iter()
                    .copied()
                    .filter(|c| sim.clearance(c) >= min_clearance),
            )
            .collect();
        skipped += plan.extra_centers.len() + 1 - centres.len();
        Ok(Script {
            sim,
            plan,
            min_clearance,
            limits,
            vmax_all,
            centres,
            segments: Vec::new(),
            at: plan.center,
            skipped,
        })
    }

    /// The sweeps, then the tour, then the way back; the random moves about the centres.
    fn build(mut self) -> Planned<'p> {
        let move_centres = self.sweeps();
        self.tour();
        let cycle = self.cycle();
        let random = RandomMoves {
            rng: Pcg64::seed_from_u64(self.plan.seed),
            centres: move_centres,
            limits: self.limits,
            plan: self.plan,
            vmax_all: self.vmax_all,
            min_clearance: self.min_clearance,
        };
        Planned {
            segments: self.segments,
            cycle,
            random,
            skipped: self.skipped,
        }
    }

    /// A clear way from `a` to `b`: straight, else through a centre with both legs clear.
    fn route(&self, a: [f64; 6], b: [f64; 6], speed: f64) -> Option<Vec<Segment>> {
        let (sim, min_clearance) = (self.sim, self.min_clearance);
        if path_clear(sim, &a, &b, min_clearance) {
            return Some(vec![Segment {
                from: a,
                to: b,
                speed,
            }]);
        }
        // Through a centre, or rolling the hand first (or last) where it is: the other IK
        // branch of a scene differs mostly in the last joint, and rolling at table height
        // sweeps the fingers through the table where rolling higher up does not.
        let mut roll_first = a;
        roll_first[5] = b[5];
        let mut roll_last = b;
        roll_last[5] = a[5];
        self.centres
            .iter()
            .copied()
            .chain([roll_first, roll_last])
            .find(|c| {
                path_clear(sim, &a, c, min_clearance) && path_clear(sim, c, &b, min_clearance)
            })
            .map(|c| {
                vec![
                    Segment {
                        from: a,
                        to: c,
                        speed,
                    },
                    Segment {
                        from: c,
                        to: b,
                        speed,
                    },
                ]
            })
    }

    /// Single-joint sweeps about each centre, both ways, at every speed, each within its share
    /// of the time; about the first centres only, as many as the share holds at the shortest
    /// sweep (at least one). Returns the centres the random moves go about: every centre the
    /// sweeps reached or did not try.
    fn sweeps(&mut self) -> Vec<[f64; 6]> {
        let plan = self.plan;
        // A sweep that does not fit still takes MIN_SWEEP each way and its dwells, so
        // sweeping every centre regardless overran the share: with bench.toml's 8 centres,
        // the sweeps and their moves filled the demo's 120 s sessions, and the tour and the
        // random moves never ran (`docs/BENCH.md`, 2026-12-24).
        let budget = plan.sweep_fraction * plan.duration;
        let shortest: f64 = plan
            .speeds
            .iter()
            .flat_map(|&speed| {
                self.limits.iter().map(move |l| {
                    let v = speed.min(0.95 * l.2);
                    3.0 * plan.dwell + 6.0 * v / plan.acceleration + 4.0 * MIN_SWEEP / v
                })
            })
            .sum();
        // A share that holds a whole number of centres exactly (8 at 600 s) must not lose one
        // to the last bit of the division.
        let swept_centres =
            ((budget / shortest * (1.0 + 1e-9)).floor() as usize).clamp(1, self.centres.len());
        let share = budget / (6 * plan.speeds.len() * swept_centres) as f64;
        let mut swept = Vec::new();
        for n in 0..swept_centres {
            let center = self.centres[n];
            if center != self.at {
                match self.route(self.at, center, plan.speeds[0].min(0.95 * self.vmax_all)) {
                    Some(r) => self.segments.extend(r),
                    None => {
                        self.skipped += 1;
                        continue;
                    }
                }
                self.at = center;
            }
            swept.push(center);
            self.sweep_about(&center, share);
        }
        swept
            .iter()
            .chain(self.centres.iter().skip(swept_centres))
            .copied()
            .collect()
    }

    /// Every joint swept centre -> low -> high -> centre at every speed, within `share` s each.
    fn sweep_about(&mut self, center: &[f64; 6], share: f64) {
        let plan = self.plan;
        for &speed in &plan.speeds {
            for i in 0..6 {
                let (lo, hi, vmax) = self.limits[i];
                let v = speed.min(0.95 * vmax);
                // centre -> low -> high -> centre covers 4 x the amplitude.
                let moving = (share - 3.0 * plan.dwell - 6.0 * v / plan.acceleration).max(0.0);
                let amplitude = plan.range[i].min((v * moving / 4.0).max(MIN_SWEEP));
                let low = sweep_end(self.sim, plan, center, i, -1.0, lo, hi, amplitude);
                let high = sweep_end(self.sim, plan, center, i, 1.0, lo, hi, amplitude);
                let mut a = *center;
                a[i] = low;
                let mut b = *center;
                b[i] = high;
                for (from, to) in [(*center, a), (a, b), (b, *center)] {
                    self.segments.push(Segment { from, to, speed: v });
                }
            }
        }
    }

    /// The plan's tour, skipping waypoints too close to the table or with no clear way.
    fn tour(&mut self) {
        for w in &self.plan.tour {
            if self.sim.clearance(&w.q) < self.min_clearance {
                self.skipped += 1;
                continue;
            }
            match self.route(self.at, w.q, w.speed.min(0.95 * self.vmax_all)) {
                Some(r) => {
                    self.segments.extend(r);
                    self.at = w.q;
                }
                None => self.skipped += 1,
            }
        }
    }

    /// What repeats after the script: single-joint only, since the script repeats, so it must
    /// end where it starts (the way back is added here).
    fn cycle(&mut self) -> Vec<Segment> {
        if self.plan.multi_joint {
            Vec::new()
        } else {
            if self.at != self.plan.center {
                if let Some(r) = self.route(
                    self.at,
                    self.plan.center,
                    self.plan.speeds[0].min(0.95 * self.vmax_all),
                ) {
                    self.segments.extend(r);
                }
            }
            self.segments.clone()
        }
    }
}

/// The random multi-joint moves after the script, about the centres the sweeps left.
struct RandomMoves<'a> {
    rng: Pcg64,
    /// The centres the moves go about.
    centres: Vec<[f64; 6]>,
    limits: Vec<(f64, f64, f64)>,
    plan: &'a ExcitationPlan,
    vmax_all: f64,
    min_clearance: f64,
}

impl RandomMoves<'_> {
    /// The next move from `from`: a clear one within the range of a centre, else back to the
    /// plan's centre.
    fn next(&mut self, from: [f64; 6], sim: &Sim) -> Segment {
        let plan = self.plan;
        let rng = &mut self.rng;
        let move_centres = &self.centres;
        for _ in 0..200 {
            // One centre: no draw, so that a one-centre plan keeps its historical waypoints.
            let center = if move_centres.len() > 1 {
                move_centres[rng.random_range(0..move_centres.len())]
            } else {
                plan.center
            };
            let mut to = center;
            for i in 0..6 {
                let (lo, hi, _) = self.limits[i];
                to[i] = (center[i] + plan.range[i] * rng.random_range(-1.0..=1.0)).clamp(lo, hi);
            }
            if path_clear(sim, &from, &to, self.min_clearance) {
                let speed =
                    plan.speeds[rng.random_range(0..plan.speeds.len())].min(0.95 * self.vmax_all);
                return Segment { from, to, speed };
            }
        }
        Segment {
            from,
            to: plan.center,
            speed: plan.speeds[0].min(0.95 * self.vmax_all),
        }
    }
}

/// Runs the planned moves, then the cycle or random moves, for the plan's duration and logs
/// every control tick, handing each batch of rows to `sink`.
fn record<E: From<SimError>>(
    config: &SimConfig,
    plan: &ExcitationPlan,
    sim: &mut Sim,
    planned: Planned<'_>,
    stop: &dyn Fn() -> bool,
    sink: &mut RowSink<'_, E>,
) -> Result<FreeMotionLog, E> {
    let Planned {
        segments,
        cycle,
        mut random,
        skipped,
    } = planned;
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
        skipped_moves: skipped,
    };
    let mut scripted = segments.into_iter();
    let mut segment = scripted.next().unwrap_or(Segment {
        from: plan.center,
        to: plan.center,
        speed: 0.1,
    });
    let mut t0 = 0.0;
    let mut cmd = JointCommand::default();
    let mut handed = 0;
    for row in 0..rows {
        if row % STOP_CHECK_TICKS == 0 {
            if row > handed {
                sink(&log, handed..row)?;
                handed = row;
            }
            if stop() {
                return Err(SimError::Cancelled {
                    after_s: sim.time(),
                    of_s: plan.duration,
                }
                .into());
            }
        }
        let mut t = sim.time() + period - t0;
        if t > segment.profile(t, plan.acceleration).2 + plan.dwell {
            segment = match scripted.next() {
                Some(seg) => seg,
                None if !cycle.is_empty() => {
                    scripted = cycle.clone().into_iter();
                    scripted.next().unwrap_or(segment)
                }
                None => random.next(segment.to, sim),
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
    if rows > handed {
        sink(&log, handed..rows)?;
    }
    Ok(log)
}
