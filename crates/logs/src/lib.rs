//! Readers for free-motion torque logs of real arms written by other people's tools, into the
//! project's [`FreeMotionDataset`] (with joint names, and joint accelerations where the log has
//! them or they are estimated):
//!
//! - [`franka_gaz2019`]: the Franka Emika Panda's exciting trajectory of Gaz et al. (RA-L 2019):
//!   a folder of text files, one value a line, no accelerations logged (they are estimated by a
//!   Savitzky-Golay derivative of q̇, [`AccelerationEstimate`]);
//! - [`kuka_flobaroid`]: a KUKA LWR4+ measurement of FloBaRoID: a `.npz` archive of `.npy`
//!   arrays with the logged accelerations;
//! - [`load_any`]: a CSV data set, a Franka folder or a KUKA `.npz`, told from the path
//!   ([`detect`]);
//! - [`real_data`]: where the real logs' folder is (`TG_REAL_DATA`, else a search of the
//!   ancestor folders).
//!
//! Every malformed input is a [`LogError`] naming the file and the field (array, line, sample,
//! joint): a missing file, a wrong number of values, a value that is not a number or not
//! finite, time stamps that do not increase, an `.npy` array of another dtype or shape. Nothing
//! panics on bad input.
//!
//! ```no_run
//! let franka = tg_logs::franka_gaz2019("../shared/data/real/franka-panda-gaz2019")?;
//! assert_eq!(franka.joint_names().unwrap()[0], "panda_joint1");
//! assert!(franka.qdd().is_some());
//! let kuka = tg_logs::load_any("../shared/data/real/kuka-lwr4-flobaroid/measurements_1.npz")?;
//! assert_eq!(kuka.dof(), 7);
//! # Ok::<(), tg_logs::LogError>(())
//! ```
#![warn(missing_docs, unreachable_pub)]

mod error;
mod franka;
mod kuka;
mod npy;
pub mod real_data;
mod savgol;
#[cfg(test)]
mod tests;

use std::path::Path;

pub use error::LogError;
pub use franka::{franka_gaz2019, franka_gaz2019_with, FRANKA_FILES, FRANKA_JOINTS};
pub use kuka::{kuka_flobaroid, KUKA_ARRAYS, KUKA_JOINTS};
pub use savgol::AccelerationEstimate;
use tg_calibration::FreeMotionDataset;

/// The formats [`load_any`] reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum LogFormat {
    /// The project's CSV data set (`t,q1..qN,qd1..qdN,tau1..tauN[,qdd1..qddN]`).
    Csv,
    /// A folder of Gaz et al.'s Franka text files ([`franka_gaz2019`]).
    FrankaGaz2019,
    /// A FloBaRoID `.npz` measurement ([`kuka_flobaroid`]).
    KukaFlobaroid,
}

impl LogFormat {
    /// A short name for messages and reports.
    pub fn name(self) -> &'static str {
        match self {
            LogFormat::Csv => "csv",
            LogFormat::FrankaGaz2019 => "franka-gaz2019",
            LogFormat::KukaFlobaroid => "kuka-flobaroid",
        }
    }
}

/// The format of `path`, from the path alone: a directory is a Franka folder (it must hold
/// `exciting_traj_time.txt`), a file ending in `.npz` a FloBaRoID measurement, any other file a
/// CSV data set.
///
/// # Errors
/// [`LogError::Input`] when the path does not exist; [`LogError::UnknownFormat`] for a
/// directory without the Franka files.
pub fn detect(path: impl AsRef<Path>) -> Result<LogFormat, LogError> {
    let path = path.as_ref();
    let meta = std::fs::metadata(path).map_err(|source| {
        LogError::Input(tg_input::InputFileError::Io {
            path: path.to_path_buf(),
            what: "a free-motion log",
            source,
        })
    })?;
    if meta.is_dir() {
        if path.join(FRANKA_FILES[0]).exists() {
            Ok(LogFormat::FrankaGaz2019)
        } else {
            Err(LogError::UnknownFormat {
                path: path.to_path_buf(),
                message: format!(
                    "a folder is read as a Franka log of Gaz et al. 2019, and this one has no {}",
                    FRANKA_FILES[0]
                ),
            })
        }
    } else if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npz"))
    {
        Ok(LogFormat::KukaFlobaroid)
    } else {
        Ok(LogFormat::Csv)
    }
}

/// Reads a free-motion log of any supported format ([`detect`]): a CSV data set, a Franka
/// folder ([`franka_gaz2019`]) or a FloBaRoID `.npz` ([`kuka_flobaroid`]).
///
/// # Errors
/// As [`detect`] and the format's reader; a CSV's errors come as [`LogError::Dataset`].
pub fn load_any(path: impl AsRef<Path>) -> Result<FreeMotionDataset, LogError> {
    let path = path.as_ref();
    match detect(path)? {
        LogFormat::Csv => FreeMotionDataset::load_csv(path).map_err(|source| LogError::Dataset {
            path: path.to_path_buf(),
            source: Box::new(source),
        }),
        LogFormat::FrankaGaz2019 => franka_gaz2019(path),
        LogFormat::KukaFlobaroid => kuka_flobaroid(path),
    }
}

/// Checks that the (finite) stamps `t` strictly increase; `path` and `field` name them in the
/// error.
pub(crate) fn check_increasing(path: &Path, field: &str, t: &[f64]) -> Result<(), LogError> {
    match t.windows(2).position(|w| w[1] <= w[0]) {
        Some(k) => Err(LogError::TimeNotIncreasing {
            path: path.to_path_buf(),
            field: field.to_string(),
            sample: k + 1,
            t: t[k + 1],
            previous: t[k],
        }),
        None => Ok(()),
    }
}
