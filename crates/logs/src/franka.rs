//! The Franka Emika Panda log of Gaz et al. (RA-L 2019): text files, one value a line.

use std::path::{Path, PathBuf};

use tg_calibration::FreeMotionDataset;

use crate::error::LogError;
use crate::savgol::{savgol_derivative, AccelerationEstimate};

/// The files of a Franka log folder: the time stamps (s), then positions (rad), velocities
/// (rad/s) and joint torques (N m), 7 values per sample, sample-major.
pub const FRANKA_FILES: [&str; 4] = [
    "exciting_traj_time.txt",
    "exciting_traj_positions.txt",
    "exciting_traj_velocity.txt",
    "exciting_traj_torques.txt",
];

/// The Panda's joints, in the log's order (those of the Panda URDF of `example-robot-data`).
pub const FRANKA_JOINTS: [&str; 7] = [
    "panda_joint1",
    "panda_joint2",
    "panda_joint3",
    "panda_joint4",
    "panda_joint5",
    "panda_joint6",
    "panda_joint7",
];

/// Largest text file read, bytes (the log's largest is 1.3 MB).
const MAX_TEXT_BYTES: u64 = 1 << 30;

/// Reads the Franka log of Gaz et al. in `dir` ([`FRANKA_FILES`]), with joint accelerations
/// estimated by [`AccelerationEstimate::default`] (the log has none).
///
/// The time stamps start at 0 and jitter (0.7-8.8 ms between samples); they must strictly
/// increase. The data set keeps them as logged (no resampling); only q̈ is computed on a
/// uniform grid.
///
/// # Errors
/// [`LogError::Input`] for a missing or unreadable file; [`LogError::Number`] for a line that
/// is not a number; [`LogError::Count`] when a file's values are not 7 per time stamp;
/// [`LogError::NonFinite`] naming the file, sample and joint of a NaN or infinity;
/// [`LogError::TimeNotIncreasing`]; [`LogError::Dataset`] for values outside the data set's
/// physical ranges.
pub fn franka_gaz2019(dir: impl AsRef<Path>) -> Result<FreeMotionDataset, LogError> {
    franka_gaz2019_with(dir, &AccelerationEstimate::default())
}

/// [`franka_gaz2019`] with another acceleration estimate.
///
/// # Errors
/// As [`franka_gaz2019`], and [`LogError::UnknownFormat`] for settings that cannot work (an
/// even window, a degree not below the window, a step that is not positive).
pub fn franka_gaz2019_with(
    dir: impl AsRef<Path>,
    estimate: &AccelerationEstimate,
) -> Result<FreeMotionDataset, LogError> {
    let dir = dir.as_ref();
    if let Some(problem) = estimate.problem() {
        return Err(LogError::UnknownFormat {
            path: dir.to_path_buf(),
            message: format!("acceleration estimate: {problem}"),
        });
    }
    let dof = FRANKA_JOINTS.len();
    let (t_path, t) = read_column(dir, FRANKA_FILES[0], "time")?;
    let len = t.len();
    if let Some(k) = t.iter().position(|v| !v.is_finite()) {
        return Err(LogError::NonFinite {
            path: t_path,
            field: "time".into(),
            sample: k,
            joint: 0,
            value: t[k],
        });
    }
    crate::check_increasing(&t_path, "time", &t)?;
    let mut columns = Vec::with_capacity(3);
    for (file, field) in FRANKA_FILES[1..]
        .iter()
        .zip(["positions", "velocities", "torques"])
    {
        let (path, values) = read_column(dir, file, field)?;
        if values.len() != len * dof {
            return Err(LogError::Count {
                path,
                field: field.into(),
                expected: len * dof,
                actual: values.len(),
                why: format!(
                    "{dof} joints for each of the {len} stamps of {}",
                    FRANKA_FILES[0]
                ),
            });
        }
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return Err(LogError::NonFinite {
                path,
                field: field.into(),
                sample: k / dof,
                joint: k % dof + 1,
                value: values[k],
            });
        }
        columns.push(values);
    }
    let tau = columns.pop().unwrap_or_default();
    let qd = columns.pop().unwrap_or_default();
    let q = columns.pop().unwrap_or_default();
    let qdd = savgol_derivative(&t, &qd, dof, estimate);
    let dataset = |source| LogError::Dataset {
        path: dir.to_path_buf(),
        source: Box::new(source),
    };
    FreeMotionDataset::from_columns(dof, t, q, qd, tau)
        .and_then(|d| d.with_joint_names(FRANKA_JOINTS.iter().map(|s| s.to_string()).collect()))
        .and_then(|d| d.with_qdd(qdd))
        .map_err(dataset)
}

/// The numbers of `dir/file`, one a line (blank lines skipped), with the file's path.
fn read_column(dir: &Path, file: &str, field: &str) -> Result<(PathBuf, Vec<f64>), LogError> {
    let path = dir.join(file);
    let text = tg_input::read_text(&path, MAX_TEXT_BYTES, "a Franka log file")?;
    let mut values = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let s = line.trim();
        if s.is_empty() {
            continue;
        }
        // Rust's parser reads "NaN" and "inf" too: the caller names non-finite values.
        let v: f64 = s.parse().map_err(|_| LogError::Number {
            path: path.clone(),
            field: field.into(),
            line: i + 1,
            text: s.chars().take(40).collect(),
        })?;
        values.push(v);
    }
    Ok((path, values))
}
