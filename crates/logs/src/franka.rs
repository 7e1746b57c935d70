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
/// estimated the way training and `evaluate` estimate them for any log without them
/// ([`tg_calibration::estimate_qdd`] over ±40 ms on the stamps as logged; the log has none).
///
/// The time stamps start at 0 and jitter (0.7-8.8 ms between samples); they must strictly
/// increase. The data set keeps them as logged (no resampling). The data README's estimate, a
/// Savitzky-Golay derivative on a 1 ms grid, is [`franka_gaz2019_with`]: interpolating the
/// jittered samples onto the grid makes it noisier (0.4-0.6 rad/s² RMS from the ±40 ms slope,
/// against signals of 1.0-1.6 rad/s²), and that noise enters every model through M(q) q̈: the
/// identified physics baseline leaves 3.8 N at the hand with it on the last 20 %, 2.6 N with
/// the slope.
///
/// # Errors
/// [`LogError::Input`] for a missing or unreadable file; [`LogError::Number`] for a line that
/// is not a number; [`LogError::Count`] when a file's values are not 7 per time stamp;
/// [`LogError::NonFinite`] naming the file, sample and joint of a NaN or infinity;
/// [`LogError::TimeNotIncreasing`]; [`LogError::Dataset`] for values outside the data set's
/// physical ranges.
pub fn franka_gaz2019(dir: impl AsRef<Path>) -> Result<FreeMotionDataset, LogError> {
    let dir = dir.as_ref();
    let data = read_franka(dir)?;
    tg_calibration::estimate_qdd(&data, tg_calibration::DEFAULT_QDD_HALF_WINDOW_S)
        .and_then(|qdd| data.with_qdd(qdd))
        .map_err(|source| LogError::Dataset {
            path: dir.to_path_buf(),
            source: Box::new(source),
        })
}

/// [`franka_gaz2019`] with q̈ by a Savitzky-Golay derivative of q̇ on a uniform grid
/// ([`AccelerationEstimate`]; its default is the data README's 41 samples at 1 ms).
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
    let data = read_franka(dir)?;
    let qdd = savgol_derivative(data.t(), data.qd(), data.dof(), estimate);
    data.with_qdd(qdd).map_err(|source| LogError::Dataset {
        path: dir.to_path_buf(),
        source: Box::new(source),
    })
}

/// The log's samples, without accelerations.
fn read_franka(dir: &Path) -> Result<FreeMotionDataset, LogError> {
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
    FreeMotionDataset::from_columns(dof, t, q, qd, tau)
        .and_then(|d| d.with_joint_names(FRANKA_JOINTS.iter().map(|s| s.to_string()).collect()))
        .map_err(|source| LogError::Dataset {
            path: dir.to_path_buf(),
            source: Box::new(source),
        })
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
