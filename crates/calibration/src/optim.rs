//! Mini-batch training of one [`Mlp`]: MSE loss, Adam or SGD, seeded shuffling.

use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

use crate::error::CalibrationError;
use crate::kernels::{self, Simd};
use crate::limits;
use crate::mlp::Mlp;
use crate::rng;

/// The optimiser and its hyper-parameters. Defaults are PyTorch's (`torch.optim.Adam` with
/// lr = 1e-3; `torch.optim.SGD` without momentum).
///
/// In TOML: `optimizer = { kind = "adam", lr = 1e-3 }` or
/// `optimizer = { kind = "sgd", lr = 0.01, momentum = 0.9 }`; omitted fields take the defaults.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Optimizer {
    /// Adam (Kingma and Ba), with PyTorch's bias-corrected update.
    Adam {
        /// Learning rate.
        #[serde(default = "default_adam_lr")]
        lr: f64,
        /// First-moment decay.
        #[serde(default = "default_beta1")]
        beta1: f64,
        /// Second-moment decay.
        #[serde(default = "default_beta2")]
        beta2: f64,
        /// Denominator floor.
        #[serde(default = "default_adam_eps")]
        eps: f64,
    },
    /// Plain stochastic gradient descent with optional (heavy-ball) momentum.
    Sgd {
        /// Learning rate.
        #[serde(default = "default_sgd_lr")]
        lr: f64,
        /// Momentum in [0, 1).
        #[serde(default)]
        momentum: f64,
    },
}

fn default_adam_lr() -> f64 {
    1e-3
}
fn default_beta1() -> f64 {
    0.9
}
fn default_beta2() -> f64 {
    0.999
}
fn default_adam_eps() -> f64 {
    1e-8
}
fn default_sgd_lr() -> f64 {
    1e-2
}

impl Default for Optimizer {
    fn default() -> Self {
        Optimizer::adam(default_adam_lr())
    }
}

impl Optimizer {
    /// Adam with the given learning rate and PyTorch's other defaults.
    pub fn adam(lr: f64) -> Self {
        Optimizer::Adam {
            lr,
            beta1: default_beta1(),
            beta2: default_beta2(),
            eps: default_adam_eps(),
        }
    }

    /// SGD with the given learning rate and momentum.
    pub fn sgd(lr: f64, momentum: f64) -> Self {
        Optimizer::Sgd { lr, momentum }
    }

    /// Checks the hyper-parameter ranges (the learning rate in (0,
    /// [`crate::limits::MAX_LEARNING_RATE`]]).
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] naming the field.
    pub fn validate(&self) -> Result<(), CalibrationError> {
        let bad = |field: &'static str, v: f64, range: &str| CalibrationError::InvalidConfig {
            field,
            message: format!("{v} is out of range ({range})"),
        };
        match *self {
            Optimizer::Adam {
                lr,
                beta1,
                beta2,
                eps,
            } => {
                if !(lr.is_finite() && lr > 0.0 && lr <= limits::MAX_LEARNING_RATE) {
                    return Err(bad("optimizer.lr", lr, "(0, 1]"));
                }
                if !(0.0..1.0).contains(&beta1) {
                    return Err(bad("optimizer.beta1", beta1, "[0, 1)"));
                }
                if !(0.0..1.0).contains(&beta2) {
                    return Err(bad("optimizer.beta2", beta2, "[0, 1)"));
                }
                if !(eps.is_finite() && eps > 0.0) {
                    return Err(bad("optimizer.eps", eps, "> 0"));
                }
            }
            Optimizer::Sgd { lr, momentum } => {
                if !(lr.is_finite() && lr > 0.0 && lr <= limits::MAX_LEARNING_RATE) {
                    return Err(bad("optimizer.lr", lr, "(0, 1]"));
                }
                if !(0.0..1.0).contains(&momentum) {
                    return Err(bad("optimizer.momentum", momentum, "[0, 1)"));
                }
            }
        }
        Ok(())
    }
}

/// Trains one [`Mlp`] by mini-batch gradient descent on the mean squared error (PyTorch's
/// `MSELoss()` with mean reduction over every output element).
///
/// All buffers (activations, gradients, optimiser moments, the batch and the permutation) are
/// allocated by [`Trainer::new`] and on the first epoch, so [`Trainer::step`] and
/// [`Trainer::epoch`] allocate nothing. An epoch visits the samples in an order drawn from the
/// trainer's own seeded generator, so two trainers with the same seed, network and data produce
/// bit-identical weights.
///
/// ```
/// use tg_calibration::{Mlp, Optimizer, Trainer};
/// // Learn y = 2 x on 100 points.
/// let x: Vec<f64> = (0..100).map(|k| k as f64 / 50.0 - 1.0).collect();
/// let y: Vec<f64> = x.iter().map(|v| 2.0 * v).collect();
/// let mut mlp = Mlp::new(&[1, 16, 1], 1).unwrap();
/// let mut trainer = Trainer::new(&mlp, Optimizer::adam(1e-2), 20, 1).unwrap();
/// let first = trainer.epoch(&mut mlp, &x, &y).unwrap();
/// let mut last = first;
/// for _ in 0..100 {
///     last = trainer.epoch(&mut mlp, &x, &y).unwrap();
/// }
/// assert!(last < 0.01 * first);
/// ```
#[derive(Clone, Debug)]
pub struct Trainer {
    optimizer: Optimizer,
    batch_size: usize,
    sizes: Vec<usize>,
    /// Activations of every layer for a full batch; region l starts at `act_off[l]`.
    acts: Vec<f64>,
    act_off: Vec<usize>,
    target: Vec<f64>,
    dz_a: Vec<f64>,
    dz_b: Vec<f64>,
    grads: Vec<f64>,
    /// Packed row panels for the matrix products.
    pack: Vec<f64>,
    /// Adam's first moment, or SGD's momentum buffer.
    m: Vec<f64>,
    /// Adam's second moment.
    v: Vec<f64>,
    steps: u64,
    beta1_t: f64,
    beta2_t: f64,
    perm: Vec<usize>,
    simd: Simd,
    rng: Pcg64,
}

impl Trainer {
    /// A trainer for networks shaped like `mlp`, with batches of `batch_size` samples and
    /// shuffling seeded by `seed`.
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] for `batch_size = 0`, a batch past
    /// [`crate::limits::MAX_BATCH_SIZE`] or [`crate::limits::MAX_BATCH_VALUES`], or bad
    /// optimiser parameters.
    pub fn new(
        mlp: &Mlp,
        optimizer: Optimizer,
        batch_size: usize,
        seed: u64,
    ) -> Result<Self, CalibrationError> {
        optimizer.validate()?;
        if batch_size == 0 {
            return Err(CalibrationError::InvalidConfig {
                field: "batch_size",
                message: "must be at least 1".into(),
            });
        }
        if batch_size > limits::MAX_BATCH_SIZE {
            return Err(CalibrationError::InvalidConfig {
                field: "batch_size",
                message: format!(
                    "{batch_size} is over the limit of {}",
                    limits::MAX_BATCH_SIZE
                ),
            });
        }
        let width_sum: usize = mlp.sizes().iter().sum();
        let values = batch_size.saturating_mul(width_sum);
        if values > limits::MAX_BATCH_VALUES {
            return Err(CalibrationError::InvalidConfig {
                field: "batch_size",
                message: format!(
                    "{batch_size} samples x {width_sum} activations = {values} values per batch, over the limit of {}",
                    limits::MAX_BATCH_VALUES
                ),
            });
        }
        let sizes = mlp.sizes().to_vec();
        let mut act_off = Vec::with_capacity(sizes.len() + 1);
        let mut off = 0;
        for &s in &sizes {
            act_off.push(off);
            off += batch_size * s;
        }
        act_off.push(off);
        let widest = sizes.iter().copied().max().unwrap_or(1);
        let n = mlp.params().len();
        Ok(Trainer {
            optimizer,
            batch_size,
            acts: vec![0.0; off],
            act_off,
            target: vec![0.0; batch_size * mlp.n_outputs()],
            dz_a: vec![0.0; batch_size * widest],
            dz_b: vec![0.0; batch_size * widest],
            grads: vec![0.0; n],
            pack: vec![0.0; kernels::PANEL_ROWS * widest],
            m: vec![0.0; n],
            v: vec![0.0; n],
            steps: 0,
            beta1_t: 1.0,
            beta2_t: 1.0,
            perm: Vec::new(),
            simd: Simd::Auto,
            rng: rng::generator(seed, 0x7368_7566),
            sizes,
        })
    }

    /// The same trainer running the kernels compiled for `simd` ([`Simd::Auto`] by default).
    /// The results are bit-identical for every setting; benchmarks compare their speeds.
    pub fn with_simd(mut self, simd: Simd) -> Self {
        self.simd = simd;
        self
    }

    /// The kernels this trainer runs.
    pub fn simd(&self) -> Simd {
        self.simd
    }

    /// The batch size.
    pub fn batch_size(&self) -> usize {
        self.batch_size
    }

    /// The optimiser.
    pub fn optimizer(&self) -> &Optimizer {
        &self.optimizer
    }

    /// Optimiser steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    fn check(&self, mlp: &Mlp, x: &[f64], y: &[f64]) -> Result<usize, CalibrationError> {
        if mlp.sizes() != self.sizes.as_slice() {
            return Err(CalibrationError::InvalidConfig {
                field: "mlp",
                message: format!(
                    "network has layers {:?}, the trainer was made for {:?}",
                    mlp.sizes(),
                    self.sizes
                ),
            });
        }
        let (ni, no) = (mlp.n_inputs(), mlp.n_outputs());
        let rows = x.len() / ni;
        if x.len() != rows * ni || rows == 0 {
            return Err(CalibrationError::DimensionMismatch {
                argument: "x",
                expected: rows.max(1) * ni,
                actual: x.len(),
            });
        }
        if y.len() != rows * no {
            return Err(CalibrationError::DimensionMismatch {
                argument: "y",
                expected: rows * no,
                actual: y.len(),
            });
        }
        Ok(rows)
    }

    /// Loss and gradient of one batch (`x` `[rows, inputs]`, `y` `[rows, outputs]`,
    /// rows <= batch size) without updating the network. The gradient has the layout of
    /// [`Mlp::params`].
    ///
    /// # Errors
    /// Wrong lengths, more rows than the batch size, or a network of another shape.
    pub fn loss_and_gradient(
        &mut self,
        mlp: &Mlp,
        x: &[f64],
        y: &[f64],
    ) -> Result<(f64, &[f64]), CalibrationError> {
        let rows = self.load_batch(mlp, x, y)?;
        let loss = self.backprop(mlp, rows);
        Ok((loss, &self.grads))
    }

    /// One optimiser step on one batch; returns the batch loss before the update.
    ///
    /// # Errors
    /// As [`Trainer::loss_and_gradient`].
    pub fn step(&mut self, mlp: &mut Mlp, x: &[f64], y: &[f64]) -> Result<f64, CalibrationError> {
        let rows = self.load_batch(mlp, x, y)?;
        let loss = self.backprop(mlp, rows);
        self.update(mlp);
        Ok(loss)
    }

    fn load_batch(&mut self, mlp: &Mlp, x: &[f64], y: &[f64]) -> Result<usize, CalibrationError> {
        let rows = self.check(mlp, x, y)?;
        if rows > self.batch_size {
            return Err(CalibrationError::DimensionMismatch {
                argument: "batch rows",
                expected: self.batch_size,
                actual: rows,
            });
        }
        self.acts[..x.len()].copy_from_slice(x);
        self.target[..y.len()].copy_from_slice(y);
        Ok(rows)
    }

    fn backprop(&mut self, mlp: &Mlp, rows: usize) -> f64 {
        kernels::forward_backward(
            self.simd,
            mlp.layers(),
            mlp.params(),
            &mut self.acts,
            &self.act_off,
            &self.target[..rows * mlp.n_outputs()],
            rows,
            &mut self.dz_a,
            &mut self.dz_b,
            &mut self.grads,
            &mut self.pack,
        )
    }

    fn update(&mut self, mlp: &mut Mlp) {
        self.steps += 1;
        match self.optimizer {
            Optimizer::Adam {
                lr,
                beta1,
                beta2,
                eps,
            } => {
                self.beta1_t *= beta1;
                self.beta2_t *= beta2;
                kernels::adam(
                    self.simd,
                    mlp.params_mut(),
                    &self.grads,
                    &mut self.m,
                    &mut self.v,
                    lr,
                    beta1,
                    beta2,
                    eps,
                    1.0 - self.beta1_t,
                    1.0 - self.beta2_t,
                );
            }
            Optimizer::Sgd { lr, momentum } => {
                kernels::sgd(
                    self.simd,
                    mlp.params_mut(),
                    &self.grads,
                    &mut self.m,
                    lr,
                    momentum,
                );
            }
        }
    }

    /// One pass over the data set (`x` `[n, inputs]`, `y` `[n, outputs]`) in a freshly shuffled
    /// order, in batches of the batch size (the last one may be smaller, as with a PyTorch
    /// `DataLoader` without `drop_last`). Returns the mean training loss over the samples.
    ///
    /// # Errors
    /// Wrong lengths or a network of another shape.
    pub fn epoch(&mut self, mlp: &mut Mlp, x: &[f64], y: &[f64]) -> Result<f64, CalibrationError> {
        let rows = self.check(mlp, x, y)?;
        let (ni, no) = (mlp.n_inputs(), mlp.n_outputs());
        // Every epoch shuffles the identity, so its order depends only on the generator state.
        self.perm.clear();
        self.perm.extend(0..rows);
        rng::shuffle(&mut self.rng, &mut self.perm);
        let mut total = 0.0;
        let mut start = 0;
        while start < rows {
            let end = (start + self.batch_size).min(rows);
            let b = end - start;
            for (k, &s) in self.perm[start..end].iter().enumerate() {
                self.acts[k * ni..(k + 1) * ni].copy_from_slice(&x[s * ni..(s + 1) * ni]);
                self.target[k * no..(k + 1) * no].copy_from_slice(&y[s * no..(s + 1) * no]);
            }
            total += self.backprop(mlp, b) * b as f64;
            self.update(mlp);
            start = end;
        }
        Ok(total / rows as f64)
    }
}
