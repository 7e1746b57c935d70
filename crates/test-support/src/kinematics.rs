//! Inputs for the kinematics' tests and benchmarks.

use tg_kinematics::Robot;

/// `n` joint configurations inside the robot's limits (±3 rad for a continuous joint), from a
/// fixed LCG: the same on every run and every machine.
///
/// ```
/// let robot = tg_kinematics::Robot::mico();
/// let qs = tg_test_support::kinematics::configurations(&robot, 64);
/// assert_eq!(qs.len(), 64);
/// assert!(qs.iter().all(|q| q.len() == robot.dof()));
/// ```
pub fn configurations(robot: &Robot, n: usize) -> Vec<Vec<f64>> {
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    (0..n)
        .map(|_| {
            robot
                .joints()
                .iter()
                .map(|joint| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    let u = (state >> 11) as f64 / (1u64 << 53) as f64;
                    let (lo, hi) = if joint.limits.lower.is_finite() {
                        (joint.limits.lower, joint.limits.upper)
                    } else {
                        (-3.0, 3.0)
                    };
                    lo + u * (hi - lo)
                })
                .collect()
        })
        .collect()
}

/// The URDF text without its `<collision>` elements: the `k` crate's urdf-rs 0.9 has no capsule
/// geometry, and kinematics do not need collisions.
///
/// ```
/// let text = "<link><visual/><collision><capsule/></collision></link>";
/// assert_eq!(tg_test_support::kinematics::urdf_without_collisions(text), "<link><visual/></link>");
/// ```
pub fn urdf_without_collisions(urdf: &str) -> String {
    let mut out = String::with_capacity(urdf.len());
    let mut rest = urdf;
    while let Some(start) = rest.find("<collision>") {
        out.push_str(&rest[..start]);
        match rest[start..].find("</collision>") {
            Some(len) => rest = &rest[start + len + "</collision>".len()..],
            None => {
                rest = "";
                break;
            }
        }
    }
    out.push_str(rest);
    out
}
