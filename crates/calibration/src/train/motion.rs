//! Training the motion-aware kinds: the identification of the inertial parameters and friction
//! ([`fit_identified`]) and the ensemble on what the identified dynamics leave
//! ([`MotionJob`]), with the fallback support and the calibration of the sigma.

use std::ops::ControlFlow;
use std::time::Instant;

use tg_kinematics::nalgebra::{DMatrix, DVector};
use tg_kinematics::{Robot, PARAMS_PER_BODY};

use super::epochs::{sizes_with, EpochLog, EpochTrainer};
use super::{EpochReport, TrainConfig, TrainReport};
use crate::accel::with_qdd_or_estimated;
use crate::bias::BiasModel;
use crate::dataset::FreeMotionDataset;
use crate::error::CalibrationError;
use crate::mlp::{Mlp, Normalization};
use crate::models::{
    motion_features, AnyBiasModel, BiasKind, IdentifiedBias, ModelBasedBias, MotionResidualBias,
    PhysicalParams, Support, MOTION_FEATURES_PER_JOINT,
};
use crate::optim::Trainer;
use crate::rng;

/// The ridge towards the URDF's inertial parameters, per sample, in N² m² per squared prior
/// scale ([`PRIOR_SCALE`]): a parameter the excitation leaves undetermined stays at the URDF's
/// value, one it determines moves freely. On the Franka log any value from 1e-3 to 0.1 gives
/// the same held-out error within 3 %; 10 times more starts to cost on joints 2 and 6.
pub const IDENTIFICATION_RIDGE: f64 = 0.01;

/// The scale of each inertial parameter of a body, for the ridge: 1 kg, 0.1 kg m, 0.01 kg m².
const PRIOR_SCALE: [f64; PARAMS_PER_BODY] =
    [1.0, 0.1, 0.1, 0.1, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01];

/// Columns per joint besides the dynamics: offset, Coulomb friction, its asymmetry, viscous
/// friction, and the sensor's once-per-turn error (sin q, cos q; on the KUKA log's wrist it is
/// most of what the URDF leaves).
const FRICTION_TERMS: usize = 6;

/// Most samples the identification accumulates (evenly strided beyond): the normal equations
/// of 16 n unknowns do not need more, and a 1 kHz log of minutes would cost seconds.
const MAX_IDENTIFICATION_SAMPLES: usize = 20_000;

/// The width of the fallback, in scales of the training data beyond their range
/// ([`Support::width`]).
pub const SUPPORT_WIDTH: f64 = 1.0;

/// Weighted least squares of tau = Y(q, qd, qdd) theta + friction over `train` (which must
/// carry qdd), with the ridge [`IDENTIFICATION_RIDGE`] pulling theta towards the robot's URDF
/// values. Two passes: the second weights each joint's rows by the inverse of the first pass's
/// residual RMS on that joint, as identification does (Gaz et al. Sec. IV; Khalil and Dombre
/// 12.6): the bodies near the hand act on every joint, and unweighted the large torques of the
/// shoulder would decide the wrist's parameters.
pub(super) fn fit_identified(
    robot: &Robot,
    train: &FreeMotionDataset,
    cfg: &TrainConfig,
) -> Result<IdentifiedBias, CalibrationError> {
    let n = train.dof();
    let first = solve_identified(robot, train, cfg, &vec![1.0; n])?;
    let mut ws = first.workspace();
    let mut tau = vec![0.0; n];
    let mut r2 = vec![0.0; n];
    let qdd = train.qdd().unwrap_or_default();
    for k in 0..train.len() {
        first.predict_torques(
            train.q_row(k),
            train.qd_row(k),
            &qdd[k * n..(k + 1) * n],
            &mut ws,
            &mut tau,
        );
        for j in 0..n {
            r2[j] += (train.tau_row(k)[j] - tau[j]).powi(2);
        }
    }
    let len = train.len().max(1) as f64;
    let weights: Vec<f64> = r2
        .iter()
        .map(|v| 1.0 / (v / len).sqrt().max(1e-3))
        .collect();
    solve_identified(robot, train, cfg, &weights)
}

/// One weighted, ridge-regularised least-squares pass of [`fit_identified`]; `weights` per
/// joint (N m^-1). The ridge is scaled by the mean squared weight so that its strength
/// relative to the data does not depend on the weights' units.
fn solve_identified(
    robot: &Robot,
    train: &FreeMotionDataset,
    cfg: &TrainConfig,
    weights: &[f64],
) -> Result<IdentifiedBias, CalibrationError> {
    let n = train.dof();
    let Some(qdd) = train.qdd() else {
        return Err(CalibrationError::InvalidConfig {
            field: "qdd",
            message: "the identification needs the data's accelerations".into(),
        });
    };
    let nt = PARAMS_PER_BODY * n;
    let p = nt + FRICTION_TERMS * n;
    let theta0 = robot.inertial_parameters();
    let mut ata = DMatrix::<f64>::zeros(p, p);
    let mut atb = DVector::<f64>::zeros(p);
    let mut y = vec![0.0; n * nt];
    let mut ws = robot.workspace();
    let stride = train.len().div_ceil(MAX_IDENTIFICATION_SAMPLES).max(1);
    let mut rows = 0usize;
    let mut row = vec![0.0; p];
    let mut nz: Vec<usize> = Vec::with_capacity(p);
    for k in (0..train.len()).step_by(stride) {
        let (q, qd) = (train.q_row(k), train.qd_row(k));
        robot.dynamics_regressor(q, qd, &qdd[k * n..(k + 1) * n], &mut ws, &mut y)?;
        for j in 0..n {
            let w = weights[j];
            row.fill(0.0);
            for (r, v) in row[..nt].iter_mut().zip(&y[j * nt..(j + 1) * nt]) {
                *r = w * v;
            }
            let d = cfg.direction.apply(qd[j]);
            let f = nt + FRICTION_TERMS * j;
            row[f] = w;
            row[f + 1] = w * d;
            row[f + 2] = w * d.abs();
            row[f + 3] = w * qd[j];
            let (sn, cs) = q[j].sin_cos();
            row[f + 4] = w * sn;
            row[f + 5] = w * cs;
            let b = w * train.tau_row(k)[j];
            // Only the body columns of joints >= j and joint j's friction are non-zero.
            nz.clear();
            nz.extend((PARAMS_PER_BODY * j..nt).chain(f..f + FRICTION_TERMS));
            for &a in &nz {
                atb[a] += row[a] * b;
                for &c in &nz {
                    ata[(a, c)] += row[a] * row[c];
                }
            }
        }
        rows += 1;
    }
    let mean_w2 = weights.iter().map(|w| w * w).sum::<f64>() / n as f64;
    let weight = IDENTIFICATION_RIDGE * rows as f64 * mean_w2;
    let mut rhs_prior = DVector::<f64>::zeros(p);
    for i in 0..nt {
        let w = weight / PRIOR_SCALE[i % PARAMS_PER_BODY].powi(2);
        ata[(i, i)] += w;
        rhs_prior[i] = w * theta0[i];
    }
    // The friction terms are free; a whisper of ridge keeps a joint that never moved solvable.
    for i in nt..p {
        ata[(i, i)] += (1e-9 * rows as f64 + 1e-12) * mean_w2;
    }
    let rhs = atb + rhs_prior;
    let solution = match ata.clone().cholesky() {
        Some(c) => c.solve(&rhs),
        None => {
            ata.svd(true, true)
                .solve(&rhs, 1e-12)
                .map_err(|e| CalibrationError::FitFailed {
                    joint: 0,
                    message: format!("identification: {e}"),
                })?
        }
    };
    if let Some(i) = solution.iter().position(|v| !v.is_finite()) {
        return Err(CalibrationError::FitFailed {
            joint: if i < nt {
                i / PARAMS_PER_BODY
            } else {
                (i - nt) / FRICTION_TERMS
            },
            message: "identification: non-finite parameter".into(),
        });
    }
    let theta: Vec<f64> = solution.iter().take(nt).copied().collect();
    let fr = |c: usize| -> Vec<f64> {
        (0..n)
            .map(|j| solution[nt + FRICTION_TERMS * j + c])
            .collect()
    };
    let params = PhysicalParams {
        offset: fr(0),
        coulomb: fr(1),
        coulomb_asymmetry: fr(2),
        viscous: fr(3),
        eccentricity_sin: fr(4),
        eccentricity_cos: fr(5),
        ..PhysicalParams::nominal(n)
    };
    let friction = ModelBasedBias::new(robot, params, cfg.direction, vec![0.0; n])?;
    IdentifiedBias::new(friction, theta, vec![0.0; n])
}

/// The floor of the ensemble's input stds: a quarter of the range of sin, cos, dir, |dir|,
/// 0.1 rad/s for qd, 0.5 rad/s² for qdd.
fn motion_feature_floor(n: usize) -> Vec<f64> {
    let mut floor = vec![0.25; MOTION_FEATURES_PER_JOINT * n];
    floor[4 * n..5 * n].fill(0.1);
    floor[5 * n..].fill(0.5);
    floor
}

/// The raw features and targets tau - baseline of every sample of `set` (with qdd).
fn motion_inputs(baseline: &IdentifiedBias, set: &FreeMotionDataset) -> (Vec<f64>, Vec<f64>) {
    let n = set.dof();
    let f = MOTION_FEATURES_PER_JOINT * n;
    let mut ws = baseline.workspace();
    let mut x = vec![0.0; set.len() * f];
    let mut y = set.tau().to_vec();
    let mut b = vec![0.0; n];
    let zeros = vec![0.0; n];
    for k in 0..set.len() {
        let (q, qd) = (set.q_row(k), set.qd_row(k));
        let qdd = set.qdd_row(k).unwrap_or(&zeros);
        motion_features(
            q,
            qd,
            qdd,
            &baseline.direction(),
            &mut x[k * f..(k + 1) * f],
        );
        baseline.predict_torques(q, qd, qdd, &mut ws, &mut b);
        for j in 0..n {
            y[k * n + j] -= b[j];
        }
    }
    (x, y)
}

/// The training ranges of (q, qd, qdd) and their stds (floored at 0.05 rad, 0.05 rad/s,
/// 0.2 rad/s²).
fn support_of(set: &FreeMotionDataset) -> Support {
    let n = set.dof();
    let mut lo = vec![f64::INFINITY; 3 * n];
    let mut hi = vec![f64::NEG_INFINITY; 3 * n];
    let mut raw = Vec::with_capacity(set.len() * 3 * n);
    let zeros = vec![0.0; n];
    for k in 0..set.len() {
        let qdd = set.qdd_row(k).unwrap_or(&zeros);
        for (b, x) in [set.q_row(k), set.qd_row(k), qdd].into_iter().enumerate() {
            for j in 0..n {
                let i = b * n + j;
                lo[i] = lo[i].min(x[j]);
                hi[i] = hi[i].max(x[j]);
            }
        }
        raw.extend_from_slice(set.q_row(k));
        raw.extend_from_slice(set.qd_row(k));
        raw.extend_from_slice(qdd);
    }
    let mut floor = vec![0.05; 3 * n];
    floor[2 * n..].fill(0.2);
    let scale = Normalization::fit_floored(&raw, 3 * n, &floor).std;
    Support {
        lo,
        hi,
        scale,
        width: SUPPORT_WIDTH,
    }
}

/// The ensemble on the identified baseline's residual.
pub(super) struct MotionJob {
    baseline: IdentifiedBias,
    members: Vec<Mlp>,
    trainers: Vec<Trainer>,
    input: Normalization,
    output: Normalization,
    support: Support,
    x: Vec<f64>,
    y: Vec<f64>,
    x_val: Vec<f64>,
    y_val: Vec<f64>,
}

impl MotionJob {
    pub(super) fn new(
        baseline: IdentifiedBias,
        train: &FreeMotionDataset,
        val: &FreeMotionDataset,
        cfg: &TrainConfig,
    ) -> Result<Self, CalibrationError> {
        let n = train.dof();
        let f = MOTION_FEATURES_PER_JOINT * n;
        let sizes = sizes_with(f, &cfg.residual_hidden, n);
        let (mut x, mut y) = motion_inputs(&baseline, train);
        let (mut x_val, y_val) = motion_inputs(&baseline, val);
        let input = Normalization::fit_floored(&x, f, &motion_feature_floor(n));
        let output = Normalization::fit(&y, n);
        for row in x.chunks_exact_mut(f).chain(x_val.chunks_exact_mut(f)) {
            input.normalize(row);
        }
        for row in y.chunks_exact_mut(n) {
            output.normalize(row);
        }
        let mut members = Vec::with_capacity(cfg.residual_members);
        let mut trainers = Vec::with_capacity(cfg.residual_members);
        for k in 0..cfg.residual_members {
            let seed = rng::derive(cfg.seed.wrapping_add(k as u64), 3 << 32);
            let mlp = Mlp::new(&sizes, seed)?;
            trainers.push(Trainer::new(
                &mlp,
                cfg.optimizer,
                cfg.residual_batch_size,
                seed,
            )?);
            members.push(mlp);
        }
        Ok(MotionJob {
            support: support_of(train),
            baseline,
            members,
            trainers,
            input,
            output,
            x,
            y,
            x_val,
            y_val,
        })
    }

    fn mean_correction(&self, x: &[f64]) -> Result<Vec<f64>, CalibrationError> {
        let n = self.output.dim();
        let rows = x.len() / self.input.dim();
        let mut sum = vec![0.0; rows * n];
        let mut pred = vec![0.0; rows * n];
        for m in &self.members {
            m.forward_batch(x, &mut pred)?;
            for (s, p) in sum.iter_mut().zip(&pred) {
                *s += p;
            }
        }
        let k = self.members.len() as f64;
        for row in sum.chunks_exact_mut(n) {
            for j in 0..n {
                row[j] = row[j] / k * self.output.std[j] + self.output.mean[j];
            }
        }
        Ok(sum)
    }

    pub(super) fn into_model(self) -> Result<MotionResidualBias, CalibrationError> {
        let n = self.output.dim();
        MotionResidualBias::new(
            self.baseline,
            self.members,
            self.input,
            self.output,
            vec![0.0; n],
            vec![0.0; n],
            self.support,
            vec![0.0; n],
        )
    }
}

impl EpochTrainer for MotionJob {
    fn epoch(&mut self) -> Result<f64, CalibrationError> {
        let mut loss = 0.0;
        for (m, t) in self.members.iter_mut().zip(&mut self.trainers) {
            loss += t.epoch(m, &self.x, &self.y)?;
        }
        Ok(loss / self.members.len() as f64)
    }

    fn steps(&self) -> u64 {
        self.trainers.iter().map(Trainer::steps).sum()
    }

    fn rows(&self) -> usize {
        self.y.len() / self.output.dim()
    }

    fn validate(&self) -> Result<Vec<f64>, CalibrationError> {
        let n = self.output.dim();
        let rows = self.y_val.len() / n;
        let correction = self.mean_correction(&self.x_val)?;
        let mut sq = vec![0.0; n];
        for (c, y) in correction.chunks_exact(n).zip(self.y_val.chunks_exact(n)) {
            for j in 0..n {
                sq[j] += (y[j] - c[j]).powi(2);
            }
        }
        Ok(sq.iter().map(|s| (s / rows.max(1) as f64).sqrt()).collect())
    }

    fn check_finite(&self) -> Result<(), CalibrationError> {
        if self.members.iter().any(|m| m.first_non_finite().is_some()) {
            return Err(CalibrationError::FitFailed {
                joint: 0,
                message: "motion-residual training diverged (non-finite weights); lower the \
                          learning rate"
                    .into(),
            });
        }
        Ok(())
    }
}

/// The fraction of held-out residuals the 1-sigma band of a calibrated Gaussian holds.
const ONE_SIGMA_COVERAGE: f64 = 0.6827;

/// Per joint, the aleatoric std a that makes the model's 1-sigma band hold
/// [`ONE_SIGMA_COVERAGE`] of `set`'s residuals. The sigma is
/// sqrt(w^2 (a^2 + spread^2) + (1 - w^2) b^2 (1 + d^2)^2), w the support's weight: the members'
/// spread where the data were, the baseline's error b (`base_rms`) away from them. Matching the
/// mean variance to the mean squared residual instead lets the few samples far from the data,
/// whose sigma is large, take the whole budget: on the Franka log's last 20 % that left the
/// band around a quarter of the residuals. The coverage is monotone in a, so a bisection finds
/// it; 0 when the spread alone covers enough.
fn calibrate_aleatoric(
    m: &mut MotionResidualBias,
    base_rms: &[f64],
    set: &FreeMotionDataset,
) -> Vec<f64> {
    let n = set.dof();
    // sigma^2(a) = var0 + w2 a^2: two probes, at a = 0 and a = 1, give var0 and w2 per sample.
    let mut probe = |a: f64| {
        m.set_uncertainty(vec![a; n], base_rms.to_vec(), vec![0.0; n]);
        let model: AnyBiasModel = m.clone().into();
        motion_residuals(&model, set)
            .into_iter()
            .map(|(r, v)| (r.abs(), v))
            .collect::<Vec<_>>()
    };
    let at0 = probe(0.0);
    let at1 = probe(1.0);
    let len = set.len().max(1) as f64;
    (0..n)
        .map(|j| {
            let samples = || (0..set.len()).map(|k| (at0[k * n + j], at1[k * n + j].1));
            let coverage = |a: f64| {
                samples()
                    .filter(|((r, v0), v1)| *r * *r <= v0 + (v1 - v0).max(0.0) * a * a)
                    .count() as f64
                    / len
            };
            if coverage(0.0) >= ONE_SIGMA_COVERAGE {
                return 0.0;
            }
            let mut hi = samples()
                .map(|((r, _), _)| r)
                .fold(0.0f64, f64::max)
                .max(1e-9);
            if coverage(hi) < ONE_SIGMA_COVERAGE {
                // Too few samples near the data to reach it: the largest residual.
                return hi;
            }
            let mut lo = 0.0;
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if coverage(mid) >= ONE_SIGMA_COVERAGE {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            hi
        })
        .collect()
}

/// For every sample and joint of `set` (row-major), tau minus the model's torque of motion and
/// the square of its predicted sigma.
fn motion_residuals(model: &AnyBiasModel, set: &FreeMotionDataset) -> Vec<(f64, f64)> {
    let n = set.dof();
    let mut ws = model.workspace();
    let (mut tau, mut std) = (vec![0.0; n], vec![0.0; n]);
    let zeros = vec![0.0; n];
    let mut rows = Vec::with_capacity(set.len() * n);
    for k in 0..set.len() {
        let qdd = set.qdd_row(k).unwrap_or(&zeros);
        model.predict_torques_with_std(
            set.q_row(k),
            set.qd_row(k),
            qdd,
            &mut ws,
            None,
            &mut tau,
            &mut std,
        );
        for j in 0..n {
            rows.push((set.tau_row(k)[j] - tau[j], std[j] * std[j]));
        }
    }
    rows
}

/// Per joint, the RMS over `set` of tau minus the model's torque of motion, and the mean
/// square of its predicted sigma.
fn motion_rms(model: &AnyBiasModel, set: &FreeMotionDataset) -> (Vec<f64>, Vec<f64>) {
    let n = set.dof();
    let (mut r2, mut s2) = (vec![0.0; n], vec![0.0; n]);
    for (i, (r, v)) in motion_residuals(model, set).into_iter().enumerate() {
        r2[i % n] += r * r;
        s2[i % n] += v;
    }
    let len = set.len().max(1) as f64;
    (
        r2.iter().map(|v| (v / len).sqrt()).collect(),
        s2.iter().map(|v| v / len).collect(),
    )
}

/// Per joint, the RMS over `set` of Y (theta - theta_urdf): the torque the identified
/// parameters add to the URDF's.
fn identification_shift(
    model: &IdentifiedBias,
    robot: &Robot,
    set: &FreeMotionDataset,
) -> Result<Vec<f64>, CalibrationError> {
    let n = set.dof();
    let delta: Vec<f64> = model
        .theta()
        .iter()
        .zip(robot.inertial_parameters())
        .map(|(a, b)| a - b)
        .collect();
    let mut ws = robot.workspace();
    let mut out = vec![0.0; n];
    let mut r2 = vec![0.0; n];
    let zeros = vec![0.0; n];
    for k in 0..set.len() {
        let qdd = set.qdd_row(k).unwrap_or(&zeros);
        robot.inverse_dynamics_with_parameters(
            set.q_row(k),
            set.qd_row(k),
            qdd,
            &delta,
            &mut ws,
            &mut out,
        )?;
        for j in 0..n {
            r2[j] += out[j] * out[j];
        }
    }
    let len = set.len().max(1) as f64;
    Ok(r2.iter().map(|v| (v / len).sqrt()).collect())
}

/// Trains a motion-aware kind on the sensed torques and the data's accelerations (estimated
/// from qd when the data do not carry them).
pub(super) fn train_motion(
    kind: BiasKind,
    train: &FreeMotionDataset,
    val: &FreeMotionDataset,
    cfg: &TrainConfig,
    robot: &Robot,
    mut warnings: Vec<String>,
    progress: &mut dyn FnMut(&EpochReport) -> ControlFlow<()>,
) -> Result<(AnyBiasModel, TrainReport), CalibrationError> {
    let started = Instant::now();
    for (what, set) in [("training", train), ("validation", val)] {
        if set.qdd().is_none() {
            warnings.push(format!(
                "the {what} data carry no accelerations; qdd estimated from qd (±{} ms)",
                crate::accel::DEFAULT_QDD_HALF_WINDOW_S * 1e3
            ));
        }
    }
    let train = with_qdd_or_estimated(train)?;
    let val = with_qdd_or_estimated(val)?;
    let n = train.dof();
    let t0 = Instant::now();
    let baseline = fit_identified(robot, &train, cfg)?;
    let mut train_seconds = t0.elapsed().as_secs_f64();
    let mut history = Vec::new();
    let mut cancelled = false;
    let mut steps = 0;
    let mut rows = train.len();
    let mut model: AnyBiasModel = match kind {
        BiasKind::Identified => baseline.into(),
        _ => {
            let mut job = MotionJob::new(baseline, &train, &val, cfg)?;
            let mut log = EpochLog::new(started, cfg.residual_epochs, train_seconds);
            cancelled = log.run(&mut job, kind, cfg.residual_epochs, &val, progress)?;
            train_seconds = log.train_seconds;
            history = log.history;
            steps = log.steps;
            rows = log.rows;
            job.into_model()?.into()
        }
    };
    // The sigma: the held-out RMS for the identified kind; for the motion-residual kind the
    // baseline's held-out RMS (the sigma far from the data) and the aleatoric part that the
    // members' spread does not explain on held-out data.
    let (rms, residual_std) = match &mut model {
        AnyBiasModel::MotionResidual(m) => {
            let base: AnyBiasModel = m.baseline().clone().into();
            let (held_out, _) = motion_rms(&base, &val);
            // Far from the data the baseline's error is not its held-out error: what the
            // excitation confounded with the identified parameters (a sensor error that looks
            // like gravity over part of a joint's range) is wrong elsewhere. The sigma there
            // also carries the size of what the identification moved away from the URDF.
            let shift = identification_shift(m.baseline(), robot, &val)?;
            let base_rms: Vec<f64> = (0..n).map(|j| held_out[j].hypot(shift[j])).collect();
            let aleatoric = calibrate_aleatoric(m, &base_rms, &val);
            m.set_uncertainty(aleatoric.clone(), base_rms.clone(), vec![0.0; n]);
            let probe: AnyBiasModel = m.clone().into();
            let (rms, mean_var) = motion_rms(&probe, &val);
            let total: Vec<f64> = mean_var.iter().map(|v| v.sqrt()).collect();
            m.set_uncertainty(aleatoric, base_rms, total.clone());
            (rms, total)
        }
        other => {
            let (rms, _) = motion_rms(other, &val);
            other.set_residual_std(rms.clone());
            (rms.clone(), rms)
        }
    };
    let names = train
        .joint_names()
        .map(<[String]>::to_vec)
        .or_else(|| Some(robot.joints().iter().map(|j| j.name.clone()).collect()));
    model.set_joint_names(names)?;
    if history.is_empty() {
        let report = EpochReport {
            kind,
            epoch: 1,
            epochs: 1,
            train_loss: 0.0,
            val_mse: rms.iter().map(|r| r * r).sum::<f64>() / n as f64,
            val_rmse: rms.clone(),
            optimizer_steps: 0,
            elapsed_s: started.elapsed().as_secs_f64(),
        };
        let _ = progress(&report);
        history.push(report);
    }
    let report = TrainReport {
        kind,
        epochs_run: history.len(),
        cancelled,
        train_samples: train.len(),
        val_samples: val.len(),
        optimizer_steps: steps,
        train_seconds,
        total_seconds: started.elapsed().as_secs_f64(),
        samples_per_second: if train_seconds > 0.0 {
            rows as f64 / train_seconds
        } else {
            0.0
        },
        val_rmse: rms,
        residual_std,
        residual_gain: None,
        history,
        warnings,
    };
    Ok((model, report))
}
