//! The joint configurations the grasps of a set of object scenes use, and how close a
//! free-motion log comes to each: a learned bias model is only trusted where its training data
//! went, so the calibration data must pass near every configuration a grasp visits.

use nalgebra::{Isometry3, Translation3, Vector3};
use tg_kinematics::{Description, IkOptions, Robot, Workspace};

use crate::error::SimError;
use crate::model::RobotLayout;
use crate::object::{ObjectSpec, Range, StartSample};
use crate::scene::{solve_start, wrap_continuous, TABLE_TOP};

/// How far the hand is raised above the contact pose for the lift configuration, m: the
/// controller's lift (a little above [`crate::grading::criteria::LIFT_HEIGHT`], the success threshold).
pub const SCENE_LIFT: f64 = 0.06;

/// The moment of a grasp a [`SceneConfiguration`] stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GraspPhase {
    /// The start pose: the open hand `gap` in front of the object.
    Start,
    /// The hand moved along its z (the approach axis) by the gap: at the object's surface.
    Contact,
    /// The contact pose raised by [`SCENE_LIFT`] along the base z.
    Lift,
}

/// One arm configuration of a grasp of an object scene.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneConfiguration {
    /// The object scene's name.
    pub scene: String,
    /// Index of the start sample within this scene's list (the three phases share it).
    pub sample_index: usize,
    /// The drawn start offsets.
    pub sample: StartSample,
    /// Start, contact or lift.
    pub phase: GraspPhase,
    /// Joint angles, rad (continuous joints wrapped as the start poses are).
    pub q: [f64; 6],
    /// Lowest point of the arm above the table, m.
    pub clearance: f64,
}

/// The start samples [`scene_configurations`] uses for one object: the nominal start, every
/// corner of the box of its ranges (the extremes the benchmark can draw; fixed ranges add no
/// corner), then `random` draws with `sample_start(seed + i)`.
///
/// ```
/// let can = tg_sim::ObjectSpec::bundled("soda_can").unwrap();
/// // gap, lateral, vertical and approach_yaw vary: 1 nominal + 2^4 corners + 3 draws.
/// assert_eq!(tg_sim::scene_samples(&can, 3, 0).len(), 20);
/// ```
pub fn scene_samples(spec: &ObjectSpec, random: usize, seed: u64) -> Vec<StartSample> {
    let a = &spec.approach;
    let ranges: [Range; 5] = [a.gap, a.lateral, a.vertical, a.yaw, a.approach_yaw];
    let varying: Vec<usize> = (0..5).filter(|&i| ranges[i].hi > ranges[i].lo).collect();
    let mut out = vec![spec.nominal_start()];
    for mask in 0..(1usize << varying.len()) {
        let mut v = [
            a.gap.lo,
            a.lateral.lo,
            a.vertical.lo,
            a.yaw.lo,
            a.approach_yaw.lo,
        ];
        for (bit, &i) in varying.iter().enumerate() {
            if mask & (1 << bit) != 0 {
                v[i] = ranges[i].hi;
            }
        }
        out.push(StartSample {
            gap: v[0],
            lateral: v[1],
            vertical: v[2],
            yaw: v[3],
            approach_yaw: v[4],
        });
    }
    out.extend((0..random as u64).map(|i| spec.sample_start(seed.wrapping_add(i))));
    out
}

/// The start, contact and lift configurations of every object over its approach ranges (the
/// samples of [`scene_samples`]), in the order object, sample, phase.
///
/// ```
/// use tg_sim::{scene_configurations, GraspPhase, ObjectSpec};
/// let can = ObjectSpec::bundled("soda_can").unwrap();
/// let configs = scene_configurations(&[can], 0, 0).unwrap();
/// assert_eq!(configs.len(), 3 * 17);
/// assert_eq!(configs[1].phase, GraspPhase::Contact);
/// assert!(configs.iter().all(|c| c.clearance > 0.0));
/// ```
///
/// # Errors
/// [`SimError::Unreachable`] when a start, contact or lift pose has no configuration clear of
/// the table.
pub fn scene_configurations(
    objects: &[ObjectSpec],
    samples_per_object: usize,
    seed: u64,
) -> Result<Vec<SceneConfiguration>, SimError> {
    let mut out = Vec::new();
    let mut solver = Solver::new()?;
    for spec in objects {
        let samples = scene_samples(spec, samples_per_object, seed);
        out.extend(solver.configurations(spec, &samples)?);
    }
    Ok(out)
}

/// The start, contact and lift configurations of given start samples of one object (e.g. the
/// exact draws of a benchmark: `spec.sample_start(seed)` for each episode seed).
///
/// # Errors
/// As [`scene_configurations`].
pub fn sample_configurations(
    spec: &ObjectSpec,
    samples: &[StartSample],
) -> Result<Vec<SceneConfiguration>, SimError> {
    Solver::new()?.configurations(spec, samples)
}

struct Solver {
    robot: Robot,
    layout: RobotLayout,
    ws: Workspace,
}

impl Solver {
    fn new() -> Result<Self, SimError> {
        let robot = Robot::mico();
        let layout = RobotLayout::new(&Description::mico_sim(), &robot)?;
        let ws = robot.workspace();
        Ok(Solver { robot, layout, ws })
    }

    fn configurations(
        &mut self,
        spec: &ObjectSpec,
        samples: &[StartSample],
    ) -> Result<Vec<SceneConfiguration>, SimError> {
        let options = IkOptions {
            max_iterations: 300,
            position_tolerance: 1e-7,
            rotation_tolerance: 1e-7,
            ..IkOptions::default()
        };
        let mut out = Vec::with_capacity(3 * samples.len());
        for (index, sample) in samples.iter().enumerate() {
            let start = solve_start(spec, sample, &self.layout, &self.robot, &mut self.ws)?;
            let contact = start.hand_pose * Translation3::new(0.0, 0.0, sample.gap);
            let lift = Isometry3::from_parts(
                Translation3::from(contact.translation.vector + Vector3::new(0.0, 0.0, SCENE_LIFT)),
                contact.rotation,
            );
            let mut push = |phase, q: [f64; 6], clearance| {
                out.push(SceneConfiguration {
                    scene: spec.name.clone(),
                    sample_index: index,
                    sample: *sample,
                    phase,
                    q,
                    clearance,
                })
            };
            push(GraspPhase::Start, start.q, start.clearance);
            // Each later pose from the previous one: the same IK branch the controller's small
            // Cartesian moves stay on.
            let mut from = start.q;
            for (phase, target) in [(GraspPhase::Contact, contact), (GraspPhase::Lift, lift)] {
                let mut q = [0.0; 6];
                self.robot
                    .inverse_kinematics(&target, &from, &options, &mut self.ws, &mut q)
                    .map_err(|e| SimError::Unreachable {
                        scene: spec.name.clone(),
                        message: format!("{phase:?} pose: {e}"),
                    })?;
                wrap_continuous(&self.robot, &mut q, &from);
                let clearance = self.layout.lowest_point(&q) - TABLE_TOP;
                if clearance <= 0.0 {
                    return Err(SimError::Unreachable {
                        scene: spec.name.clone(),
                        message: format!(
                            "{phase:?} pose: the arm would be {:.1} mm into the table",
                            -clearance * 1e3
                        ),
                    });
                }
                push(phase, q, clearance);
                from = q;
            }
        }
        Ok(out)
    }
}

/// The distance between two configurations in the coverage metric: the largest joint-angle
/// difference, rad (all six joints are revolute, so radians weigh them alike; a sample within
/// `d` of a configuration has every joint within `d` of it).
#[inline]
pub fn joint_distance(a: &[f64; 6], b: &[f64]) -> f64 {
    (0..6).fold(0.0_f64, |m, j| m.max((a[j] - b[j]).abs()))
}

/// For each configuration, the [`joint_distance`] to the nearest row of `q` (row-major
/// `rows x 6`, e.g. [`crate::FreeMotionLog::q`]), rad; infinite when `q` is empty.
///
/// ```
/// let log_q = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0];
/// let d = tg_sim::coverage_distances(&log_q, &[[0.9; 6], [0.1, 0.0, 0.0, 0.0, 0.0, -0.2]]);
/// assert!((d[0] - 0.1).abs() < 1e-12 && (d[1] - 0.2).abs() < 1e-12);
/// ```
pub fn coverage_distances(q: &[f64], configs: &[[f64; 6]]) -> Vec<f64> {
    configs
        .iter()
        .map(|c| {
            q.chunks_exact(6)
                .fold(f64::INFINITY, |m, row| m.min(joint_distance(c, row)))
        })
        .collect()
}

/// Representative centres of `points`: `k` medoids (each an input point, so that a centre is a
/// configuration known to be clear of the table), from a farthest-point start refined by a few
/// k-means-like rounds in the [`joint_distance`] metric. Deterministic for a given input.
pub(crate) fn medoids(points: &[[f64; 6]], k: usize) -> Vec<usize> {
    if points.is_empty() || k == 0 {
        return Vec::new();
    }
    let k = k.min(points.len());
    let mut centres = vec![0usize];
    while centres.len() < k {
        let far = (0..points.len())
            .max_by(|&a, &b| {
                let d = |i: usize| {
                    centres
                        .iter()
                        .map(|&c| joint_distance(&points[c], &points[i]))
                        .fold(f64::INFINITY, f64::min)
                };
                d(a).total_cmp(&d(b))
            })
            .unwrap_or(0);
        centres.push(far);
    }
    for _ in 0..10 {
        let assign: Vec<usize> = points
            .iter()
            .map(|p| {
                (0..centres.len())
                    .min_by(|&a, &b| {
                        joint_distance(&points[centres[a]], p)
                            .total_cmp(&joint_distance(&points[centres[b]], p))
                    })
                    .unwrap_or(0)
            })
            .collect();
        let mut changed = false;
        for (c, centre) in centres.iter_mut().enumerate() {
            let members: Vec<usize> = (0..points.len()).filter(|&i| assign[i] == c).collect();
            // The member minimising the largest distance to the others: the cluster's medoid
            // in the max metric, which bounds the sweep range the cluster needs.
            let best = members.iter().copied().min_by(|&a, &b| {
                let r = |i: usize| {
                    members
                        .iter()
                        .map(|&m| joint_distance(&points[i], &points[m]))
                        .fold(0.0, f64::max)
                };
                r(a).total_cmp(&r(b))
            });
            if let Some(b) = best {
                if b != *centre {
                    *centre = b;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    centres
}
