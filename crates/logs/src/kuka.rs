//! The KUKA LWR4+ measurements of FloBaRoID: a `.npz` archive (zip) of `.npy` float64 arrays.

use std::io::Read;
use std::path::Path;

use tg_calibration::FreeMotionDataset;

use crate::error::LogError;
use crate::npy;

/// The arrays read: the stamps (`times`, `[len]`), then `positions` (rad), `velocities`
/// (rad/s), `accelerations` (rad/s²) and `torques` (N m), each `[len, 7]`. The archive's
/// commanded targets (`target_positions`, ...) are not read.
pub const KUKA_ARRAYS: [&str; 5] = [
    "times",
    "positions",
    "velocities",
    "accelerations",
    "torques",
];

/// The LWR4+'s joints, in the log's order (those of FloBaRoID's `kuka_lwr4*.urdf`).
pub const KUKA_JOINTS: [&str; 7] = [
    "lwr_0_joint",
    "lwr_1_joint",
    "lwr_2_joint",
    "lwr_3_joint",
    "lwr_4_joint",
    "lwr_5_joint",
    "lwr_6_joint",
];

/// Largest archive, and largest array inside it once inflated, bytes (the logs' are 2 MB).
const MAX_NPZ_BYTES: u64 = 1 << 30;

/// Reads a FloBaRoID measurement (`measurements_{1,2}.npz`): the logged accelerations become
/// the data set's q̈ ([`FreeMotionDataset::with_qdd`]).
///
/// The stamps are Unix times; the data set's start at 0 (the first stamp is subtracted, so
/// that they fit the data set's range). They must strictly increase. Stored and deflated
/// archive members are read (`numpy.savez` and `numpy.savez_compressed`).
///
/// # Errors
/// [`LogError::Input`] for a missing or unreadable file; [`LogError::Archive`] for a file that
/// is not a zip archive; [`LogError::MissingArray`] for an array of [`KUKA_ARRAYS`] not in it;
/// [`LogError::Npy`] for an array that is not float64 or not of shape `[len]` / `[len, 7]`;
/// [`LogError::NonFinite`] naming the array, sample and joint of a NaN or infinity;
/// [`LogError::TimeNotIncreasing`]; [`LogError::Dataset`] for values outside the data set's
/// physical ranges.
pub fn kuka_flobaroid(path: impl AsRef<Path>) -> Result<FreeMotionDataset, LogError> {
    let path = path.as_ref();
    let (file, _) = tg_input::open_bounded(path, MAX_NPZ_BYTES, "a FloBaRoID .npz measurement")?;
    let archive_err = |e: zip::result::ZipError| LogError::Archive {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut archive = zip::ZipArchive::new(file).map_err(archive_err)?;
    let present: Vec<String> = archive.file_names().map(str::to_string).collect();
    let dof = KUKA_JOINTS.len();
    let mut arrays = Vec::with_capacity(KUKA_ARRAYS.len());
    for name in KUKA_ARRAYS {
        let member = format!("{name}.npy");
        let npy_err = |message: String| LogError::Npy {
            path: path.to_path_buf(),
            array: name.to_string(),
            message,
        };
        if !present.contains(&member) {
            let mut listed: Vec<&str> = present
                .iter()
                .map(|p| p.strip_suffix(".npy").unwrap_or(p))
                .collect();
            listed.sort_unstable();
            return Err(LogError::MissingArray {
                path: path.to_path_buf(),
                array: name.to_string(),
                present: listed.join(", "),
            });
        }
        let mut entry = archive.by_name(&member).map_err(archive_err)?;
        if entry.size() > MAX_NPZ_BYTES {
            return Err(npy_err(format!(
                "{} bytes inflated, more than the {MAX_NPZ_BYTES} read",
                entry.size()
            )));
        }
        let mut bytes = Vec::new();
        (&mut entry)
            .take(MAX_NPZ_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| npy_err(format!("cannot be read from the archive: {e}")))?;
        if bytes.len() as u64 > MAX_NPZ_BYTES {
            return Err(npy_err(format!("more than the {MAX_NPZ_BYTES} bytes read")));
        }
        let array = npy::parse(&bytes).map_err(npy_err)?;
        arrays.push(array);
    }
    let len = arrays[0].values.len();
    // times: [len] (or [len, 1]); the others [len, 7].
    let t_shape = &arrays[0].shape;
    if !(t_shape.len() == 1 || (t_shape.len() == 2 && t_shape[1] == 1)) {
        return Err(LogError::Npy {
            path: path.to_path_buf(),
            array: "times".into(),
            message: format!("shape {t_shape:?}, expected [samples]"),
        });
    }
    for (name, array) in KUKA_ARRAYS.iter().zip(&arrays).skip(1) {
        if array.shape != [len, dof] {
            return Err(LogError::Npy {
                path: path.to_path_buf(),
                array: name.to_string(),
                message: format!(
                    "shape {:?}, expected [{len}, {dof}] ({len} stamps in 'times', {dof} joints)",
                    array.shape
                ),
            });
        }
    }
    for (name, array) in KUKA_ARRAYS.iter().zip(&arrays) {
        let per_row = if *name == "times" { 1 } else { dof };
        if let Some(k) = array.values.iter().position(|v| !v.is_finite()) {
            return Err(LogError::NonFinite {
                path: path.to_path_buf(),
                field: name.to_string(),
                sample: k / per_row,
                joint: if per_row == 1 { 0 } else { k % per_row + 1 },
                value: array.values[k],
            });
        }
    }
    crate::check_increasing(path, "times", &arrays[0].values)?;
    let mut it = arrays.into_iter().map(|a| a.values);
    let (Some(mut t), Some(q), Some(qd), Some(qdd), Some(tau)) =
        (it.next(), it.next(), it.next(), it.next(), it.next())
    else {
        unreachable!("five arrays were read");
    };
    if let Some(&t0) = t.first() {
        for v in &mut t {
            *v -= t0;
        }
    }
    FreeMotionDataset::from_columns(dof, t, q, qd, tau)
        .and_then(|d| d.with_joint_names(KUKA_JOINTS.iter().map(|s| s.to_string()).collect()))
        .and_then(|d| d.with_qdd(qdd))
        .map_err(|source| LogError::Dataset {
            path: path.to_path_buf(),
            source: Box::new(source),
        })
}
