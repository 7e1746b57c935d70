//! Free-motion data sets: samples of (t, q, qd, tau_s) recorded without contact.

use std::fmt::Write as _;
use std::io::{BufReader, Read, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::CalibrationError;
use crate::limits;
use crate::rng;

/// Samples of a free (contact-free) motion: time t (s), joint angles q (rad), velocities qd
/// (rad/s) and sensed torques tau_s (N m), all row-major `[len, dof]` f64 buffers.
///
/// In free motion the whole sensed torque is bias, so the data set is what the bias models are
/// fitted to and evaluated on. The constructor checks lengths and finiteness once, so every
/// consumer can trust the buffers.
///
/// CSV files have the header `t,q1..qn,qd1..qn,tau1..taun` (any column order), one sample per
/// line, and are read with [`FreeMotionDataset::load_csv`].
///
/// ```
/// use tg_calibration::FreeMotionDataset;
/// let data = FreeMotionDataset::from_columns(
///     2,
///     vec![0.0, 0.001],
///     vec![0.1, 0.2, 0.11, 0.2],
///     vec![10.0, 0.0, 10.0, 0.0],
///     vec![0.5, -1.0, 0.51, -1.0],
/// ).unwrap();
/// assert_eq!((data.len(), data.dof()), (2, 2));
/// assert_eq!(data.q_row(1), &[0.11, 0.2]);
/// let mut csv = Vec::new();
/// data.write_csv(&mut csv).unwrap();
/// assert!(String::from_utf8(csv).unwrap().starts_with("t,q1,q2,qd1,qd2,tau1,tau2\n"));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct FreeMotionDataset {
    dof: usize,
    t: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    tau: Vec<f64>,
    joint_names: Option<Vec<String>>,
    /// Joint accelerations (rad/s², `len * dof`), when logged or estimated.
    qdd: Option<Vec<f64>>,
}

/// Summary statistics of one channel.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChannelStats {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Mean.
    pub mean: f64,
    /// Population standard deviation.
    pub std: f64,
}

/// Per-joint summary statistics of a data set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetSummary {
    /// Number of samples.
    pub samples: usize,
    /// Number of joints.
    pub dof: usize,
    /// Last minus first time stamp, s.
    pub duration: f64,
    /// Joint angles per joint, rad.
    pub q: Vec<ChannelStats>,
    /// Joint velocities per joint, rad/s.
    pub qd: Vec<ChannelStats>,
    /// Sensed torques per joint, N m.
    pub tau: Vec<ChannelStats>,
    /// Fraction of samples per joint with |qd| below 0.01 rad/s (where the direction is
    /// ill-defined).
    pub standstill_fraction: Vec<f64>,
}

impl FreeMotionDataset {
    /// Builds a data set from its buffers: `t` has `len` values, `q`, `qd` and `tau` are
    /// row-major `[len, dof]` (sample k, joint j at `k * dof + j`). This is the constructor the
    /// recorder uses for recordings.
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] for `dof` outside `1..=`[`crate::limits::MAX_DOF`],
    /// [`CalibrationError::DimensionMismatch`] for inconsistent lengths,
    /// [`CalibrationError::NonFiniteData`] naming the buffer, sample and joint of the first NaN
    /// or infinity, [`CalibrationError::OutOfRange`] for the first value past its physical
    /// range ([`crate::limits::MAX_ABS_Q`], `MAX_ABS_QD`, `MAX_ABS_TAU`, `MAX_ABS_T`).
    pub fn from_columns(
        dof: usize,
        t: Vec<f64>,
        q: Vec<f64>,
        qd: Vec<f64>,
        tau: Vec<f64>,
    ) -> Result<Self, CalibrationError> {
        limits::check_dof("dof", dof)?;
        let len = t.len();
        for (argument, buf) in [("q", &q), ("qd", &qd), ("tau", &tau)] {
            if buf.len() != len * dof {
                return Err(CalibrationError::DimensionMismatch {
                    argument,
                    expected: len * dof,
                    actual: buf.len(),
                });
            }
        }
        if let Some(k) = t.iter().position(|v| !v.is_finite()) {
            return Err(CalibrationError::NonFiniteData {
                field: "t",
                sample: k,
                joint: 0,
            });
        }
        for (field, buf) in [("q", &q), ("qd", &qd), ("tau", &tau)] {
            if let Some(k) = buf.iter().position(|v| !v.is_finite()) {
                return Err(CalibrationError::NonFiniteData {
                    field,
                    sample: k / dof,
                    joint: k % dof,
                });
            }
        }
        for (field, buf, per_row) in [
            ("t", &t, 1),
            ("q", &q, dof),
            ("qd", &qd, dof),
            ("tau", &tau, dof),
        ] {
            let limit = limits::data_limit(field);
            if let Some(k) = buf.iter().position(|v| v.abs() > limit) {
                return Err(CalibrationError::OutOfRange {
                    field,
                    sample: k / per_row,
                    joint: k % per_row,
                    value: buf[k],
                    limit,
                });
            }
        }
        Ok(FreeMotionDataset {
            dof,
            t,
            q,
            qd,
            tau,
            joint_names: None,
            qdd: None,
        })
    }

    /// Attaches joint accelerations (rad/s², `len * dof`, sample-major), as logged or as
    /// estimated from q̇ ([`crate::estimate_qdd`]).
    ///
    /// # Errors
    /// [`CalibrationError::DimensionMismatch`] for another length,
    /// [`CalibrationError::NonFiniteData`] naming the sample and joint of the first NaN.
    pub fn with_qdd(mut self, qdd: Vec<f64>) -> Result<Self, CalibrationError> {
        let n = self.dof;
        if qdd.len() != self.t.len() * n {
            return Err(CalibrationError::DimensionMismatch {
                argument: "qdd",
                expected: self.t.len() * n,
                actual: qdd.len(),
            });
        }
        if let Some(k) = qdd.iter().position(|v| !v.is_finite()) {
            return Err(CalibrationError::NonFiniteData {
                field: "qdd",
                sample: k / n,
                joint: k % n,
            });
        }
        self.qdd = Some(qdd);
        Ok(self)
    }

    /// The joint accelerations, sample-major, if the data carry them.
    pub fn qdd(&self) -> Option<&[f64]> {
        self.qdd.as_deref()
    }

    /// The joint accelerations of sample `k`, if the data carry them.
    pub fn qdd_row(&self, k: usize) -> Option<&[f64]> {
        self.qdd
            .as_deref()
            .map(|a| &a[k * self.dof..(k + 1) * self.dof])
    }

    /// Attaches joint names (stored into trained model files).
    ///
    /// # Errors
    /// [`CalibrationError::DimensionMismatch`] when the number of names is not `dof`.
    pub fn with_joint_names(mut self, names: Vec<String>) -> Result<Self, CalibrationError> {
        if names.len() != self.dof {
            return Err(CalibrationError::DimensionMismatch {
                argument: "joint_names",
                expected: self.dof,
                actual: names.len(),
            });
        }
        self.joint_names = Some(names);
        Ok(self)
    }

    /// Joint names, when known.
    pub fn joint_names(&self) -> Option<&[String]> {
        self.joint_names.as_deref()
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True without samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Time stamps, s.
    pub fn t(&self) -> &[f64] {
        &self.t
    }

    /// Joint angles, row-major `[len, dof]`, rad.
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Joint velocities, row-major `[len, dof]`, rad/s.
    pub fn qd(&self) -> &[f64] {
        &self.qd
    }

    /// Sensed torques, row-major `[len, dof]`, N m.
    pub fn tau(&self) -> &[f64] {
        &self.tau
    }

    /// Joint angles of sample `k`.
    pub fn q_row(&self, k: usize) -> &[f64] {
        &self.q[k * self.dof..(k + 1) * self.dof]
    }

    /// Joint velocities of sample `k`.
    pub fn qd_row(&self, k: usize) -> &[f64] {
        &self.qd[k * self.dof..(k + 1) * self.dof]
    }

    /// Sensed torques of sample `k`.
    pub fn tau_row(&self, k: usize) -> &[f64] {
        &self.tau[k * self.dof..(k + 1) * self.dof]
    }

    /// The samples at `indices`, in that order (indices may repeat).
    ///
    /// # Errors
    /// [`CalibrationError::DimensionMismatch`] for an index past the end.
    pub fn select(&self, indices: &[usize]) -> Result<Self, CalibrationError> {
        if let Some(&bad) = indices.iter().find(|&&k| k >= self.len()) {
            return Err(CalibrationError::DimensionMismatch {
                argument: "sample index",
                expected: self.len(),
                actual: bad,
            });
        }
        let n = self.dof;
        let gather = |buf: &[f64]| -> Vec<f64> {
            let mut out = Vec::with_capacity(indices.len() * n);
            for &k in indices {
                out.extend_from_slice(&buf[k * n..(k + 1) * n]);
            }
            out
        };
        Ok(FreeMotionDataset {
            dof: n,
            t: indices.iter().map(|&k| self.t[k]).collect(),
            q: gather(&self.q),
            qd: gather(&self.qd),
            tau: gather(&self.tau),
            joint_names: self.joint_names.clone(),
            qdd: self.qdd.as_deref().map(gather),
        })
    }

    /// The same samples with the rigid-body inertial torque `M(q) q̈` of `robot` taken out of
    /// the sensed torques: the quasi-static bias that a calibration from (q, q̇) can learn.
    ///
    /// A calibration predicts the torque at zero acceleration (in a grasp the arm moves at a
    /// few millimetres per second), but free-motion data accelerate by up to 2 rad/s²; the
    /// inertial torque is then a trajectory-dependent part of the target. A network can absorb it
    /// along trajectories that repeat, and that does not carry to configurations the data did
    /// not visit. q̈ is the central difference of q̇ over about ±5 ms, within runs of samples
    /// evenly spaced in time (a gap larger than 1.5 median steps starts a new run; at a run's
    /// ends the difference is one-sided, and a run of one sample keeps q̈ = 0). The masses and inertias are the URDF's; a real arm's
    /// URDF errors stay in the target, as they would without this.
    ///
    /// ```
    /// use tg_calibration::FreeMotionDataset;
    /// use tg_kinematics::Robot;
    /// let robot = Robot::mico();
    /// let t: Vec<f64> = (0..100).map(|k| k as f64 * 0.001).collect();
    /// // Joint 1 accelerating at 1 rad/s², every other joint at rest.
    /// let q: Vec<f64> = t.iter().flat_map(|t| [0.5 * t * t, 2.9, 1.3, -2.1, 1.4, 0.0]).collect();
    /// let qd: Vec<f64> = t.iter().flat_map(|t| [*t, 0.0, 0.0, 0.0, 0.0, 0.0]).collect();
    /// let tau = vec![0.0; 600];
    /// let data = FreeMotionDataset::from_columns(6, t, q, qd, tau).unwrap();
    /// let quasi_static = data.without_inertia(&robot).unwrap();
    /// // Joint 1's own inertia about its axis is removed: a negative torque at k = 50.
    /// assert!(quasi_static.tau_row(50)[0] < 0.0);
    /// ```
    ///
    /// # Errors
    /// [`CalibrationError::RobotMismatch`] when `robot` has another number of joints;
    /// [`CalibrationError::Kinematics`] when the dynamics fail (non-finite output).
    pub fn without_inertia(&self, robot: &tg_kinematics::Robot) -> Result<Self, CalibrationError> {
        let n = self.dof;
        if robot.dof() != n {
            return Err(CalibrationError::RobotMismatch {
                message: format!(
                    "the data have {n} joints, robot '{}' has {}",
                    robot.name(),
                    robot.dof()
                ),
            });
        }
        let len = self.len();
        let mut steps: Vec<f64> = self.t.windows(2).map(|w| w[1] - w[0]).collect();
        let dt = if steps.is_empty() {
            0.0
        } else {
            let mid = steps.len() / 2;
            *steps.select_nth_unstable_by(mid, f64::total_cmp).1
        };
        // Run boundaries: run[k] is the first sample of the run holding sample k.
        let mut start = vec![0usize; len];
        for k in 1..len {
            let gap = self.t[k] - self.t[k - 1];
            start[k] = if dt > 0.0 && gap > 0.0 && gap <= 1.5 * dt {
                start[k - 1]
            } else {
                k
            };
        }
        let mut end = vec![len; len];
        for k in (0..len).rev() {
            end[k] = if k + 1 < len && start[k + 1] == start[k] {
                end[k + 1]
            } else {
                k + 1
            };
        }
        let half = if dt > 0.0 {
            ((0.005 / dt).round() as usize).max(1)
        } else {
            1
        };
        let mut out = self.clone();
        let mut ws = robot.workspace();
        let (mut qdd, mut with, mut without) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let zero = vec![0.0; n];
        for k in 0..len {
            // Central where the run allows, one-sided at its ends.
            let (back, ahead) = (half.min(k - start[k]), half.min(end[k] - 1 - k));
            if back + ahead == 0 {
                continue;
            }
            let (a, b) = (k - back, k + ahead);
            let span = self.t[b] - self.t[a];
            for j in 0..n {
                qdd[j] = (self.qd[b * n + j] - self.qd[a * n + j]) / span;
            }
            let (q, qd) = (self.q_row(k), self.qd_row(k));
            robot.inverse_dynamics(q, qd, &qdd, &mut ws, &mut with)?;
            robot.inverse_dynamics(q, qd, &zero, &mut ws, &mut without)?;
            for j in 0..n {
                out.tau[k * n + j] -= with[j] - without[j];
            }
        }
        Ok(out)
    }

    /// Checks that the time stamps strictly increase; `set` names the data in the error.
    ///
    /// Training needs the samples in time order twice: q̈ for the inertial torque
    /// ([`Self::without_inertia`]) is a difference over neighbouring stamps, and
    /// [`Self::split`] holds out contiguous blocks so that neighbouring samples do not leak
    /// across the split. Shuffled rows would silently give q̈ = 0 and a validation set made of
    /// the training set's neighbours; a repeated stamp is a repeated row of the log. Both are
    /// refused rather than worked around.
    ///
    /// ```
    /// use tg_calibration::FreeMotionDataset;
    /// let data = FreeMotionDataset::from_columns(1, vec![0.0, 0.002, 0.001], vec![0.0; 3], vec![0.0; 3], vec![0.0; 3]).unwrap();
    /// let err = data.check_time_order("data set").unwrap_err();
    /// assert!(err.to_string().contains("sample 2 (t = 0.001 s after 0.002 s)"));
    /// ```
    ///
    /// # Errors
    /// [`CalibrationError::TimeNotIncreasing`] naming the first sample whose stamp is not
    /// above the one before it.
    pub fn check_time_order(&self, set: &'static str) -> Result<(), CalibrationError> {
        match self.t.windows(2).position(|w| w[1] <= w[0]) {
            Some(k) => Err(CalibrationError::TimeNotIncreasing {
                set,
                sample: k + 1,
                t: self.t[k + 1],
                previous: self.t[k],
            }),
            None => Ok(()),
        }
    }

    /// Splits into (training, validation) sets with a seeded shuffle: `validation_fraction`
    /// of the samples (rounded, at least one of each) go to validation.
    ///
    /// Consecutive samples of a 1 kHz recording are almost identical, so a per-sample split
    /// lets the validation set leak into training. `block_len` > 1 shuffles contiguous blocks
    /// of that many samples instead (for example 1000 = one second at 1 kHz); both sets keep
    /// their samples in time order.
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] for a fraction outside (0, 1) or `block_len = 0`,
    /// [`CalibrationError::NotEnoughData`] for fewer than two blocks, that is for at most
    /// `block_len` samples (the message says `block_len + 1` are needed, which is the check).
    pub fn split(
        &self,
        validation_fraction: f64,
        block_len: usize,
        seed: u64,
    ) -> Result<(Self, Self), CalibrationError> {
        let (train, val) = self.split_indices(validation_fraction, block_len, seed)?;
        Ok((self.select(&train)?, self.select(&val)?))
    }

    /// The sample indices of [`Self::split`]'s (training, validation) sets, each in time order.
    pub(crate) fn split_indices(
        &self,
        validation_fraction: f64,
        block_len: usize,
        seed: u64,
    ) -> Result<(Vec<usize>, Vec<usize>), CalibrationError> {
        if !(validation_fraction > 0.0 && validation_fraction < 1.0) {
            return Err(CalibrationError::InvalidConfig {
                field: "validation_fraction",
                message: format!("{validation_fraction} is not in (0, 1)"),
            });
        }
        if block_len == 0 {
            return Err(CalibrationError::InvalidConfig {
                field: "block_len",
                message: "must be at least 1".into(),
            });
        }
        let blocks = self.len().div_ceil(block_len);
        if blocks < 2 {
            // Two blocks, the second possibly partial: one sample more than a block.
            return Err(CalibrationError::NotEnoughData {
                what: "train/validation split (more samples than one block)",
                needed: block_len.saturating_add(1),
                actual: self.len(),
            });
        }
        let n_val = ((blocks as f64 * validation_fraction).round() as usize).clamp(1, blocks - 1);
        let mut order: Vec<usize> = (0..blocks).collect();
        rng::shuffle(&mut rng::generator(seed, 0x73706c74), &mut order);
        let mut is_val = vec![false; blocks];
        for &b in &order[..n_val] {
            is_val[b] = true;
        }
        let (mut train, mut val) = (Vec::new(), Vec::new());
        for k in 0..self.len() {
            if is_val[k / block_len] {
                val.push(k);
            } else {
                train.push(k);
            }
        }
        Ok((train, val))
    }

    /// Splits into (training, validation) sets where validation is the `validation_fraction`
    /// of the samples farthest in configuration from the bulk of the data, so that evaluating
    /// on it measures extrapolation rather than interpolation between interleaved blocks.
    ///
    /// The distance of sample k is `score_k = max_j |q_kj - median_j| / spread_j` with
    /// `spread_j = 1.4826 * median_k |q_kj - median_j|` (the median absolute deviation, scaled
    /// to equal the std of a Gaussian; robust to the far tail that is being held out). Joints
    /// with spread 0 (still, or at one angle for more than half of the samples) are left out of
    /// the max. The `round(len * fraction)`
    /// highest scores (at least 1, at most len - 1) go to validation, ties broken by the later
    /// sample, so every validation score is >= every training score ([`Self::far_scores`]).
    /// Both sets keep their samples in time order.
    ///
    /// ```
    /// use tg_calibration::FreeMotionDataset;
    /// let q: Vec<f64> = (0..100).map(|k| k as f64 * 0.01).collect();
    /// let data = FreeMotionDataset::from_columns(1, q.clone(), q, vec![0.1; 100], vec![0.0; 100]).unwrap();
    /// let (train, val) = data.split_far(0.1).unwrap();
    /// assert_eq!((train.len(), val.len()), (90, 10));
    /// // The two ends of the sweep are held out.
    /// assert!(val.q().iter().all(|q| *q < 0.06 || *q > 0.93));
    /// ```
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] for a fraction outside (0, 1),
    /// [`CalibrationError::NotEnoughData`] for fewer than two samples.
    pub fn split_far(&self, validation_fraction: f64) -> Result<(Self, Self), CalibrationError> {
        if !(validation_fraction > 0.0 && validation_fraction < 1.0) {
            return Err(CalibrationError::InvalidConfig {
                field: "validation_fraction",
                message: format!("{validation_fraction} is not in (0, 1)"),
            });
        }
        let len = self.len();
        if len < 2 {
            return Err(CalibrationError::NotEnoughData {
                what: "far train/validation split",
                needed: 2,
                actual: len,
            });
        }
        let score = self.far_scores();
        let n_val = ((len as f64 * validation_fraction).round() as usize).clamp(1, len - 1);
        let mut order: Vec<usize> = (0..len).collect();
        // Highest score first; equal scores: the later sample first (a stable, documented rule).
        order.sort_by(|&a, &b| score[b].total_cmp(&score[a]).then(b.cmp(&a)));
        let mut is_val = vec![false; len];
        for &k in &order[..n_val] {
            is_val[k] = true;
        }
        let (val, train): (Vec<usize>, Vec<usize>) = (0..len).partition(|&k| is_val[k]);
        Ok((self.select(&train)?, self.select(&val)?))
    }

    /// The configuration distance of every sample that [`Self::split_far`] ranks by:
    /// `max_j |q_kj - median_j| / (1.4826 MAD_j)` over the joints that move.
    pub fn far_scores(&self) -> Vec<f64> {
        let (n, len) = (self.dof, self.len());
        let mut score = vec![0.0f64; len];
        let mut col = vec![0.0; len];
        let median = |v: &mut [f64]| -> f64 {
            v.sort_by(f64::total_cmp);
            let m = v.len() / 2;
            if v.len() % 2 == 1 {
                v[m]
            } else {
                0.5 * (v[m - 1] + v[m])
            }
        };
        for j in 0..n {
            for k in 0..len {
                col[k] = self.q[k * n + j];
            }
            let med = median(&mut col);
            for k in 0..len {
                col[k] = (self.q[k * n + j] - med).abs();
            }
            let spread = 1.4826 * median(&mut col);
            if spread.is_nan() || spread <= 0.0 {
                continue;
            }
            for k in 0..len {
                score[k] = score[k].max((self.q[k * n + j] - med).abs() / spread);
            }
        }
        score
    }

    /// Per-joint summary statistics.
    pub fn summary(&self) -> DatasetSummary {
        let stats = |buf: &[f64]| -> Vec<ChannelStats> {
            (0..self.dof)
                .map(|j| {
                    let mut s = ChannelStats {
                        min: f64::INFINITY,
                        max: f64::NEG_INFINITY,
                        mean: 0.0,
                        std: 0.0,
                    };
                    let mut m2 = 0.0;
                    for (k, row) in buf.chunks_exact(self.dof).enumerate() {
                        let v = row[j];
                        s.min = s.min.min(v);
                        s.max = s.max.max(v);
                        let d = v - s.mean;
                        s.mean += d / (k + 1) as f64;
                        m2 += d * (v - s.mean);
                    }
                    if !self.is_empty() {
                        s.std = (m2 / self.len() as f64).sqrt();
                    } else {
                        s.min = f64::NAN;
                        s.max = f64::NAN;
                        s.mean = f64::NAN;
                        s.std = f64::NAN;
                    }
                    s
                })
                .collect()
        };
        let standstill_fraction = (0..self.dof)
            .map(|j| {
                let still = self
                    .qd
                    .chunks_exact(self.dof)
                    .filter(|r| r[j].abs() < 0.01)
                    .count();
                still as f64 / self.len().max(1) as f64
            })
            .collect();
        DatasetSummary {
            samples: self.len(),
            dof: self.dof,
            duration: match (self.t.first(), self.t.last()) {
                (Some(a), Some(b)) => b - a,
                _ => 0.0,
            },
            q: stats(&self.q),
            qd: stats(&self.qd),
            tau: stats(&self.tau),
            standstill_fraction,
        }
    }

    /// The CSV header for `dof` joints: `t,q1..qn,qd1..qn,tau1..taun`.
    pub fn csv_header(dof: usize) -> String {
        let mut h = String::from("t");
        for prefix in ["q", "qd", "tau"] {
            for j in 1..=dof {
                let _ = write!(h, ",{prefix}{j}");
            }
        }
        h
    }

    /// Writes the data set as CSV. Numbers use Rust's shortest round-trip formatting, so
    /// reading the file back gives bit-identical values.
    ///
    /// # Errors
    /// Whatever the writer returns.
    pub fn write_csv(&self, mut out: impl Write) -> std::io::Result<()> {
        writeln!(out, "{}", Self::csv_header(self.dof))?;
        let mut line = String::new();
        for k in 0..self.len() {
            line.clear();
            let _ = write!(line, "{}", self.t[k]);
            for buf in [self.q_row(k), self.qd_row(k), self.tau_row(k)] {
                for v in buf {
                    let _ = write!(line, ",{v}");
                }
            }
            writeln!(out, "{line}")?;
        }
        Ok(())
    }

    /// Saves the data set as a CSV file.
    ///
    /// # Errors
    /// [`CalibrationError::Io`] naming the file.
    pub fn save_csv(&self, path: impl AsRef<Path>) -> Result<(), CalibrationError> {
        let path = path.as_ref();
        let io = |source| CalibrationError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::create(path).map_err(io)?;
        let mut w = std::io::BufWriter::new(file);
        self.write_csv(&mut w).map_err(io)?;
        w.flush().map_err(io)
    }

    /// Loads a CSV file (see [`FreeMotionDataset::read_csv`]).
    ///
    /// # Errors
    /// [`CalibrationError::Io`] or [`CalibrationError::Csv`] naming the file, line and column.
    pub fn load_csv(path: impl AsRef<Path>) -> Result<Self, CalibrationError> {
        Self::load_csv_with_warnings(path).map(|(data, _)| data)
    }

    /// [`FreeMotionDataset::load_csv`] that also returns what was accepted with a warning (see
    /// [`FreeMotionDataset::read_csv_with_warnings`]), for the caller to show: the command line
    /// prints each on stderr.
    ///
    /// # Errors
    /// As [`FreeMotionDataset::load_csv`].
    pub fn load_csv_with_warnings(
        path: impl AsRef<Path>,
    ) -> Result<(Self, Vec<CsvWarning>), CalibrationError> {
        let path = path.as_ref();
        let (file, _) =
            tg_input::open_bounded(path, tg_input::limits::MAX_CSV_BYTES, "CSV dataset")?;
        Self::read_csv_with_warnings(file, path)
    }

    /// Reads CSV text with the header `t,q1..qn,qd1..qn,tau1..taun` in any column order; `n`
    /// is inferred from the header. Blank lines are skipped; fields may carry surrounding
    /// spaces. `source` names the input in errors.
    ///
    /// # Errors
    /// [`CalibrationError::Csv`] naming `source`, the 1-based line and the column for: a
    /// missing, duplicate or unknown header column, more than [`crate::limits::MAX_DOF`]
    /// joints, a row with the wrong number of fields, a number that does not parse, is not
    /// finite or is outside its physical range ([`crate::limits::MAX_ABS_Q`] and the others). [`CalibrationError::Io`] for read errors.
    ///
    /// A last line cut short by a killed writer (no line break after it, and too few fields or
    /// a field that is not a number) is dropped; [`FreeMotionDataset::read_csv_with_warnings`]
    /// says so.
    pub fn read_csv(input: impl Read, source: impl AsRef<Path>) -> Result<Self, CalibrationError> {
        Self::read_csv_with_warnings(input, source).map(|(data, _)| data)
    }

    /// [`FreeMotionDataset::read_csv`], with what it accepted but a reader should hear about.
    ///
    /// A writer killed mid-line (`collect` under `kill -9`, a logger that lost power) leaves a
    /// last line without its line break, cut in a number or before its last fields. Refusing the
    /// whole file for it would lose every complete sample before it, so that line alone is
    /// dropped, with a [`CsvWarning`] naming the file and the line. The same fault on any other
    /// line, or on a last line that does end with a line break, is still an error: it is not a
    /// cut, it is bad data. A complete last line without a line break is kept as it is (many
    /// tools write no final line break).
    ///
    /// ```
    /// use tg_calibration::FreeMotionDataset;
    /// let text = "t,q1,qd1,tau1\n0.0,0.1,0.0,0.5\n0.001,0.1,0.0,0.5\n0.002,0.1";
    /// let (data, warnings) = FreeMotionDataset::read_csv_with_warnings(text.as_bytes(), "cut.csv")?;
    /// assert_eq!(data.len(), 2);
    /// assert_eq!(warnings[0].line, 4);
    /// assert!(warnings[0].to_string().starts_with("cut.csv:4: "));
    /// // With its line break, the same line is bad data.
    /// assert!(FreeMotionDataset::read_csv(format!("{text}\n").as_bytes(), "bad.csv").is_err());
    /// # Ok::<(), tg_calibration::CalibrationError>(())
    /// ```
    ///
    /// # Errors
    /// As [`FreeMotionDataset::read_csv`].
    pub fn read_csv_with_warnings(
        input: impl Read,
        source: impl AsRef<Path>,
    ) -> Result<(Self, Vec<CsvWarning>), CalibrationError> {
        let path: PathBuf = source.as_ref().to_path_buf();
        let last_byte = std::rc::Rc::new(std::cell::Cell::new(None));
        let input = LastByte {
            inner: input,
            last: std::rc::Rc::clone(&last_byte),
        };
        let csv_err = |line: usize, column: String, message: String| CalibrationError::Csv {
            path: path.clone(),
            line,
            column,
            message,
        };
        let mut lines = tg_input::BoundedLines::new(
            BufReader::new(input),
            tg_input::limits::MAX_CSV_LINE_BYTES,
        )
        .enumerate();
        // Bad bytes and overlong lines are the data's fault, at that line; the rest is I/O.
        let read_err = |line: usize, source: std::io::Error| {
            if source.kind() == std::io::ErrorKind::InvalidData {
                csv_err(line, "*".into(), source.to_string())
            } else {
                CalibrationError::Io {
                    path: path.clone(),
                    source,
                }
            }
        };
        let header = loop {
            match lines.next() {
                Some((_, Ok(l))) if l.trim().is_empty() => continue,
                Some((i, Ok(l))) => break (i + 1, l),
                Some((i, Err(source))) => return Err(read_err(i + 1, source)),
                None => return Err(csv_err(1, "1".into(), "empty file: no header".into())),
            }
        };
        let (header_line, header) = header;
        let names: Vec<String> = header
            .trim_start_matches('\u{feff}')
            .split(',')
            .map(|s| s.trim().to_string())
            .collect();
        // Column k of the file goes to (buffer, joint): 0 = t, 1 = q, 2 = qd, 3 = tau.
        let dof = names
            .iter()
            .filter(|n| parse_name(n).is_some_and(|(b, _)| b == 1))
            .count();
        if dof == 0 {
            return Err(csv_err(
                header_line,
                "q1".into(),
                "header has no joint-angle column q1..qn".into(),
            ));
        }
        if dof > limits::MAX_DOF {
            return Err(csv_err(
                header_line,
                "q1".into(),
                format!(
                    "header has {dof} joint-angle columns, at most {} joints are read",
                    limits::MAX_DOF
                ),
            ));
        }
        const FIELDS: [&str; 4] = ["t", "q", "qd", "tau"];
        let field_of_slot = |slot: usize| FIELDS[if slot == 0 { 0 } else { 1 + (slot - 1) / dof }];
        let mut slot_of_col = Vec::with_capacity(names.len());
        let mut seen = vec![false; 1 + 3 * dof];
        for (k, name) in names.iter().enumerate() {
            let slot = match parse_name(name) {
                Some((0, _)) => 0,
                Some((b, j)) if j >= 1 && j <= dof => 1 + (b - 1) * dof + (j - 1),
                _ => {
                    return Err(csv_err(
                        header_line,
                        format!("{}", k + 1),
                        format!("unknown column '{name}' (expected t, q1..q{dof}, qd1..qd{dof}, tau1..tau{dof})"),
                    ))
                }
            };
            if seen[slot] {
                return Err(csv_err(
                    header_line,
                    name.clone(),
                    "duplicate column".into(),
                ));
            }
            seen[slot] = true;
            slot_of_col.push(slot);
        }
        if let Some(missing) = seen.iter().position(|s| !s) {
            let name = match missing {
                0 => "t".to_string(),
                s => format!("{}{}", ["q", "qd", "tau"][(s - 1) / dof], (s - 1) % dof + 1),
            };
            return Err(csv_err(header_line, name, "missing column".into()));
        }
        // A field that does not parse, or a row with too few fields: what a cut leaves.
        let parse_row = |line: &str, line_no: usize, row: &mut [f64]| {
            let mut count = 0;
            for (k, field) in line.split(',').enumerate() {
                count += 1;
                let Some(&slot) = slot_of_col.get(k) else {
                    continue;
                };
                let v: f64 = field.trim().parse().map_err(|_| {
                    let message = format!("'{}' is not a number", field.trim());
                    (
                        Box::new(csv_err(line_no, names[k].clone(), message.clone())),
                        Some(message),
                    )
                })?;
                if !v.is_finite() {
                    return Err((
                        Box::new(csv_err(
                            line_no,
                            names[k].clone(),
                            format!("'{}' is not finite", field.trim()),
                        )),
                        None,
                    ));
                }
                let limit = limits::data_limit(field_of_slot(slot));
                if v.abs() > limit {
                    return Err((
                        Box::new(csv_err(
                            line_no,
                            names[k].clone(),
                            format!("{v} is outside the physical range |value| <= {limit}"),
                        )),
                        None,
                    ));
                }
                row[slot] = v;
            }
            if count != names.len() {
                let column = names
                    .get(count)
                    .cloned()
                    .unwrap_or_else(|| format!("{}", count));
                let message = format!("row has {count} fields, the header has {}", names.len());
                let cut = (count < names.len()).then(|| message.clone());
                return Err((Box::new(csv_err(line_no, column, message)), cut));
            }
            Ok(())
        };
        let (mut t, mut q, mut qd, mut tau) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut row = vec![0.0; 1 + 3 * dof];
        let mut warnings = Vec::new();
        let mut lines = lines.peekable();
        while let Some((i, line)) = lines.next() {
            let line_no = i + 1;
            let line = line.map_err(|source| read_err(line_no, source))?;
            if line.trim().is_empty() {
                continue;
            }
            if let Err((err, cut)) = parse_row(&line, line_no, &mut row) {
                // The last line, and the stream did not end with its line break.
                match cut {
                    Some(why) if lines.peek().is_none() && last_byte.get() != Some(b'\n') => {
                        warnings.push(CsvWarning {
                            path: path.clone(),
                            line: line_no,
                            message: format!(
                                "the last line is cut short ({why}, no line break after it), as \
                                 a writer killed mid-line leaves it: dropped, the {} complete \
                                 rows before it are used",
                                t.len()
                            ),
                        });
                        break;
                    }
                    _ => return Err(*err),
                }
            }
            t.push(row[0]);
            q.extend_from_slice(&row[1..1 + dof]);
            qd.extend_from_slice(&row[1 + dof..1 + 2 * dof]);
            tau.extend_from_slice(&row[1 + 2 * dof..]);
        }
        Ok((Self::from_columns(dof, t, q, qd, tau)?, warnings))
    }
}

/// Something a CSV reader accepted but a reader of the data should hear about
/// ([`FreeMotionDataset::read_csv_with_warnings`]); shown as `FILE:LINE: message`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CsvWarning {
    /// The file (or the name given to the reader).
    pub path: PathBuf,
    /// 1-based line number.
    pub line: usize,
    /// What was accepted, and how.
    pub message: String,
}

impl std::fmt::Display for CsvWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}: {}", self.path.display(), self.line, self.message)
    }
}

/// A reader that remembers the last byte it returned: whether a stream ended with a line break.
struct LastByte<R> {
    inner: R,
    last: std::rc::Rc<std::cell::Cell<Option<u8>>>,
}

impl<R: Read> Read for LastByte<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        if n > 0 {
            self.last.set(Some(buf[n - 1]));
        }
        Ok(n)
    }
}

/// `t` -> (0, 0), `q3` -> (1, 3), `qd3` -> (2, 3), `tau3` -> (3, 3).
fn parse_name(name: &str) -> Option<(usize, usize)> {
    if name == "t" {
        return Some((0, 0));
    }
    let (buffer, digits) = if let Some(d) = name.strip_prefix("tau") {
        (3, d)
    } else if let Some(d) = name.strip_prefix("qd") {
        (2, d)
    } else if let Some(d) = name.strip_prefix('q') {
        (1, d)
    } else {
        return None;
    };
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok().map(|j| (buffer, j))
}
