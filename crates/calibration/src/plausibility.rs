//! Whether joint samples can be what a real arm's sensors measured, checked before a model is
//! trained on them or an estimate is run over them: efforts that are all zero or constant on
//! a joint (a driver field left unfilled, such as kinova-ros's old `effort` placeholder), and
//! positions, velocities and efforts outside the physical ranges of [`crate::limits`]
//! ([`MAX_ABS_Q`](crate::limits::MAX_ABS_Q), [`MAX_ABS_QD`](crate::limits::MAX_ABS_QD),
//! [`MAX_ABS_TAU`](crate::limits::MAX_ABS_TAU)). Training and estimation call the same
//! [`check_joint_samples`], so a log `train` refuses is refused by `estimate` too.
//!
//! ```
//! use tg_calibration::plausibility::{check_joint_samples, PlausibilityError};
//! let names = ["j1".to_string(), "j2".to_string()];
//! let q = [0.0, 0.1, 0.2, 0.3];
//! let qd = [0.0; 4];
//! // Joint j2's effort is 0 in both samples: not a measurement.
//! let tau = [1.5, 0.0, 1.7, 0.0];
//! let e = check_joint_samples("topic /joint_states", &names, &q, &qd, &tau).unwrap_err();
//! assert!(matches!(e, PlausibilityError::ConstantEffort { ref joint, .. } if joint == "j2"));
//! assert!(e.to_string().contains("kinova-ros"));
//! ```

use crate::limits::{MAX_ABS_Q, MAX_ABS_QD, MAX_ABS_TAU};

/// Where a measured effort comes from on the arms this project meets, for the error that
/// refuses an unfilled one.
pub const EFFORT_HINT: &str = "the driver does not fill JointState.effort with the torque \
     sensors. kinova-ros: use a driver release that fills effort (the old driver's effort is a \
     placeholder; its measured torques are on /<robot>_driver/out/joint_torques, a \
     kinova_msgs/JointTorque that must be republished as a JointState's effort to be read \
     here). franka_ros: the measured torques are franka_msgs/FrankaState's tau_J, which \
     franka_state_controller publishes as its joint_states' effort; record that topic \
     (--topic)";

/// Joint samples that cannot be a real arm's measurements. Each names the data (a topic, a
/// data set), the joint, and what would fix it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlausibilityError {
    /// A joint's effort takes one value in every sample (0 for an unfilled field): torque
    /// sensors always move by more than their resolution, so nothing was measured.
    #[error(
        "{data}: the effort of joint {joint} is {value} N m in every one of its {samples} \
         samples, which no torque sensor reads: {}",
        EFFORT_HINT
    )]
    ConstantEffort {
        /// The data: a topic and file, or a data set.
        data: String,
        /// The joint's name.
        joint: String,
        /// The one value.
        value: f64,
        /// How many samples.
        samples: usize,
    },
    /// A value outside the physical range `train` accepts ([`crate::limits`]).
    #[error(
        "{data}: {field} of joint {joint} at sample {sample} is {value} {unit}, outside the \
         range |{field}| <= {limit} {unit} of a real arm (a unit error, such as degrees for \
         radians, or a field that is not what it claims)"
    )]
    OutOfRange {
        /// The data: a topic and file, or a data set.
        data: String,
        /// `q`, `qd` or `tau`.
        field: &'static str,
        /// Its unit.
        unit: &'static str,
        /// The joint's name.
        joint: String,
        /// The sample (0-based).
        sample: usize,
        /// The value.
        value: f64,
        /// The largest magnitude accepted.
        limit: f64,
    },
}

/// Checks row-major joint samples (`q`, `qd`, `tau`: `[len, names.len()]`): every value finite
/// and within [`MAX_ABS_Q`] rad, [`MAX_ABS_QD`] rad/s, [`MAX_ABS_TAU`] N m, and each joint's
/// effort not one value in all of two or more samples. `data` names the samples in the errors.
/// With no joint names (or lengths that do not divide), nothing is checked: the callers'
/// shape checks say that. This is the check of a log to estimate over: a joint whose sensor
/// reads one value would put its whole torque into the wrench.
///
/// # Errors
/// [`PlausibilityError::OutOfRange`] for the first value out of range (a NaN counts), then
/// [`PlausibilityError::ConstantEffort`] for the first joint whose effort never changes.
pub fn check_joint_samples(
    data: &str,
    names: &[String],
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
) -> Result<(), PlausibilityError> {
    match constant_efforts(data, names, q, qd, tau)?
        .into_iter()
        .next()
    {
        Some(constant) => Err(constant),
        None => Ok(()),
    }
}

/// The check `train` makes before it fits anything, on a data set (its joints named by name
/// when it has them, as `1..=dof` otherwise): the ranges of [`check_joint_samples`], and no
/// effort that is one value on **every** joint (kinova-ros's zero placeholder, a stream that
/// carries no sensor). A joint whose effort alone never changes is returned as a warning
/// instead: exact model torques (a simulation without sensor noise, `g(q)` of a vertical
/// first joint, which is 0 everywhere) are legitimate training data, and a dead sensor on one
/// joint still leaves the others to learn. `train` puts the warnings in its report.
///
/// # Errors
/// [`PlausibilityError::OutOfRange`] for the first value out of range,
/// [`PlausibilityError::ConstantEffort`] (naming the first joint) when every joint's effort
/// is constant.
pub fn check_dataset(
    data: &str,
    set: &crate::FreeMotionDataset,
) -> Result<Vec<String>, PlausibilityError> {
    let names: Vec<String> = match set.joint_names() {
        Some(n) => n.to_vec(),
        None => (1..=set.dof()).map(|j| j.to_string()).collect(),
    };
    let mut constant = constant_efforts(data, &names, set.q(), set.qd(), set.tau())?;
    if !constant.is_empty() && constant.len() == names.len() {
        return Err(constant.swap_remove(0));
    }
    Ok(constant
        .iter()
        .map(|c| match c {
            PlausibilityError::ConstantEffort {
                joint,
                value,
                samples,
                ..
            } => format!(
                "joint {joint}: its effort is {value} N m in every one of its {samples} samples: \
                 exact model torques, or a sensor that reads nothing (then {EFFORT_HINT}); the \
                 model learns that constant for it"
            ),
            other => other.to_string(),
        })
        .collect())
}

/// The range check, then every joint whose effort is one value in all of two or more samples.
fn constant_efforts(
    data: &str,
    names: &[String],
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
) -> Result<Vec<PlausibilityError>, PlausibilityError> {
    let dof = names.len();
    if dof == 0 || tau.len() % dof != 0 || q.len() != tau.len() || qd.len() != tau.len() {
        return Ok(Vec::new());
    }
    for (field, unit, limit, buf) in [
        ("q", "rad", MAX_ABS_Q, q),
        ("qd", "rad/s", MAX_ABS_QD, qd),
        ("tau", "N m", MAX_ABS_TAU, tau),
    ] {
        // A NaN or an infinity is out of range too.
        if let Some(k) = buf.iter().position(|v| !v.is_finite() || v.abs() > limit) {
            return Err(PlausibilityError::OutOfRange {
                data: data.to_string(),
                field,
                unit,
                joint: names[k % dof].clone(),
                sample: k / dof,
                value: buf[k],
                limit,
            });
        }
    }
    let samples = tau.len() / dof;
    if samples < 2 {
        return Ok(Vec::new());
    }
    Ok(names
        .iter()
        .enumerate()
        .filter(|&(j, _)| tau.iter().skip(j).step_by(dof).all(|v| *v == tau[j]))
        .map(|(j, joint)| PlausibilityError::ConstantEffort {
            data: data.to_string(),
            joint: joint.clone(),
            value: tau[j],
            samples,
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: usize) -> Vec<String> {
        (1..=n).map(|j| format!("j{j}")).collect()
    }

    #[test]
    fn zero_constant_and_out_of_range_efforts_are_refused() {
        let n = names(2);
        let (q, qd) = ([0.0, 0.1, 0.2, 0.3], [0.0; 4]);
        assert!(check_joint_samples("d", &n, &q, &qd, &[1.0, 2.0, 1.1, 2.1]).is_ok());
        // All zero, or one constant value, on one joint.
        for tau in [[0.0; 4], [1.0, 3.25, 1.1, 3.25]] {
            let e = check_joint_samples("d", &n, &q, &qd, &tau).unwrap_err();
            assert!(
                matches!(e, PlausibilityError::ConstantEffort { samples: 2, .. }),
                "{e}"
            );
            assert!(e.to_string().contains("tau_J"), "{e}");
        }
        // A data set is refused only when every joint is constant; one joint is a warning.
        let t = vec![0.0, 1e-3];
        let one = crate::FreeMotionDataset::from_columns(
            2,
            t.clone(),
            q.to_vec(),
            qd.to_vec(),
            vec![0.0, 2.0, 0.0, 2.1],
        )
        .unwrap();
        let w = check_dataset("d", &one).unwrap();
        assert!(
            w.len() == 1 && w[0].starts_with("joint 1: its effort is 0 N m"),
            "{w:?}"
        );
        let all =
            crate::FreeMotionDataset::from_columns(2, t, q.to_vec(), qd.to_vec(), vec![0.0; 4])
                .unwrap();
        assert!(matches!(
            check_dataset("d", &all),
            Err(PlausibilityError::ConstantEffort { .. })
        ));
        // One sample cannot be judged constant.
        assert!(check_joint_samples("d", &n, &[0.0; 2], &[0.0; 2], &[0.0; 2]).is_ok());
        // 1e6 N m, q = 1e308, NaN: out of range, naming the field, joint and sample.
        for (q, tau, field, sample) in [
            ([0.0; 4], [1.0, 2.0, 1.0e6, 2.1], "tau", 1),
            ([0.0, 1e308, 0.0, 0.0], [1.0, 2.0, 1.1, 2.1], "q", 0),
            ([0.0, 0.0, f64::NAN, 0.0], [1.0, 2.0, 1.1, 2.1], "q", 1),
        ] {
            let e = check_joint_samples("topic /js", &n, &q, &qd, &tau).unwrap_err();
            match &e {
                PlausibilityError::OutOfRange {
                    field: f,
                    sample: s,
                    ..
                } => assert_eq!((*f, *s), (field, sample), "{e}"),
                other => panic!("{other:?}"),
            }
            assert!(e.to_string().starts_with("topic /js: "), "{e}");
        }
        let qd_bad = [0.0, 11.0, 0.0, 0.0];
        let e = check_joint_samples("d", &n, &q, &qd_bad, &[1.0, 2.0, 1.1, 2.1]).unwrap_err();
        assert!(
            e.to_string()
                .contains("qd of joint j2 at sample 0 is 11 rad/s"),
            "{e}"
        );
    }
}
