//! A fully connected ReLU network in f64, and the input/output normalisation stored with it.

use serde::{Deserialize, Serialize};

use crate::error::{check_len, CalibrationError};
use crate::kernels::{self, Layer};
use crate::limits;
use crate::rng;

/// The number of parameters of a network of widths `sizes`, after checking the sizes against
/// [`limits`]: at most [`limits::MAX_HIDDEN_LAYERS`] hidden layers, widths up to
/// [`limits::MAX_LAYER_WIDTH`] and [`limits::MAX_PARAMETERS`] in all (checked arithmetic, so a
/// claimed width near `usize::MAX` is an error, not an overflow).
pub(crate) fn parameter_count(sizes: &[usize]) -> Result<usize, CalibrationError> {
    let bad = |message: String| CalibrationError::InvalidConfig {
        field: "layers",
        message,
    };
    if sizes.len() > limits::MAX_HIDDEN_LAYERS + 2 {
        return Err(bad(format!(
            "{} hidden layers, at most {} are allowed",
            sizes.len().saturating_sub(2),
            limits::MAX_HIDDEN_LAYERS
        )));
    }
    if let Some(&w) = sizes.iter().find(|&&w| w > limits::MAX_LAYER_WIDTH) {
        return Err(bad(format!(
            "{sizes:?}: width {w} is over the limit of {}",
            limits::MAX_LAYER_WIDTH
        )));
    }
    // Widths are at most 4096 and there are at most 17 layers: no overflow possible.
    let count: usize = sizes.windows(2).map(|p| p[0] * p[1] + p[1]).sum();
    if count > limits::MAX_PARAMETERS {
        return Err(bad(format!(
            "{sizes:?} has {count} parameters, over the limit of {}",
            limits::MAX_PARAMETERS
        )));
    }
    Ok(count)
}

/// A multilayer perceptron `Linear, ReLU, Linear, ..., ReLU, Linear` (no activation after the
/// last layer), the layout of a PyTorch `nn.Sequential` of `nn.Linear` and `nn.ReLU`.
///
/// Numbers are f64 throughout: the sensor API, the kinematics and the controller are f64, a
/// gradient check can be tight, f32 files from PyTorch load exactly, and the networks of this
/// crate are small enough that f64 costs little (see `docs/perf/calibration.md`).
///
/// The model is pure data (weights only). Single-sample inference writes into a caller-owned
/// scratch buffer of [`Mlp::scratch_len`] values, so it never allocates.
///
/// Parameter layout ([`Mlp::params`]): layer after layer, first W^T as `[n_in, n_out]`
/// row-major (the transpose of PyTorch's `[out, in]` weight), then the bias `[n_out]`.
///
/// ```
/// use tg_calibration::Mlp;
/// let mlp = Mlp::new(&[2, 32, 32, 1], 7).unwrap();
/// let mut scratch = vec![0.0; mlp.scratch_len()];
/// let mut y = [0.0];
/// mlp.forward(&[0.3, -1.0], &mut y, &mut scratch).unwrap();
/// assert!(y[0].is_finite());
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp {
    sizes: Vec<usize>,
    layers: Vec<Layer>,
    params: Vec<f64>,
}

impl Mlp {
    /// A network with layer widths `sizes = [inputs, hidden..., outputs]`, initialised as
    /// PyTorch initialises `nn.Linear` (weights and biases uniform in ±1/sqrt(fan_in)) from a
    /// seeded generator, so a seed always gives the same network.
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] for fewer than two sizes, a zero width, or sizes
    /// past [`crate::limits`] (width, hidden layers, parameters).
    pub fn new(sizes: &[usize], seed: u64) -> Result<Self, CalibrationError> {
        let mut mlp = Mlp::zeros(sizes)?;
        let mut g = rng::generator(seed, 0x6d6c70);
        for ly in &mlp.layers {
            let bound = 1.0 / (ly.n_in as f64).sqrt();
            for p in &mut mlp.params[ly.w..ly.b + ly.n_out] {
                *p = bound * (2.0 * rng::uniform(&mut g) - 1.0);
            }
        }
        Ok(mlp)
    }

    /// A network of the given widths with every parameter zero.
    ///
    /// # Errors
    /// As [`Mlp::new`].
    pub fn zeros(sizes: &[usize]) -> Result<Self, CalibrationError> {
        if sizes.len() < 2 {
            return Err(CalibrationError::InvalidConfig {
                field: "layers",
                message: format!("{sizes:?}: needs at least an input and an output width"),
            });
        }
        if let Some(k) = sizes.iter().position(|&s| s == 0) {
            return Err(CalibrationError::InvalidConfig {
                field: "layers",
                message: format!("{sizes:?}: width {k} is zero"),
            });
        }
        parameter_count(sizes)?;
        let mut layers = Vec::with_capacity(sizes.len() - 1);
        let mut off = 0;
        for pair in sizes.windows(2) {
            let (n_in, n_out) = (pair[0], pair[1]);
            layers.push(Layer {
                n_in,
                n_out,
                w: off,
                b: off + n_in * n_out,
            });
            off += n_in * n_out + n_out;
        }
        Ok(Mlp {
            sizes: sizes.to_vec(),
            layers,
            params: vec![0.0; off],
        })
    }

    /// Builds a network from PyTorch-layout layers: for layer `l`, `weights[l]` is the
    /// row-major `[out, in]` matrix of `nn.Linear.weight` and `biases[l]` its bias.
    ///
    /// # Errors
    /// [`CalibrationError::DimensionMismatch`] when a buffer does not fit `sizes`.
    pub fn from_torch_layers(
        sizes: &[usize],
        weights: &[&[f64]],
        biases: &[&[f64]],
    ) -> Result<Self, CalibrationError> {
        let mut mlp = Mlp::zeros(sizes)?;
        let n = mlp.layers.len();
        if weights.len() != n || biases.len() != n {
            return Err(CalibrationError::DimensionMismatch {
                argument: "layers",
                expected: n,
                actual: weights.len().min(biases.len()),
            });
        }
        for l in 0..n {
            mlp.set_torch_layer(l, weights[l], biases[l])?;
        }
        Ok(mlp)
    }

    /// Overwrites layer `l` from PyTorch layout (`weight` row-major `[out, in]`).
    ///
    /// # Errors
    /// [`CalibrationError::DimensionMismatch`] for a wrong layer index or buffer length.
    pub fn set_torch_layer(
        &mut self,
        l: usize,
        weight: &[f64],
        bias: &[f64],
    ) -> Result<(), CalibrationError> {
        let ly = *self
            .layers
            .get(l)
            .ok_or(CalibrationError::DimensionMismatch {
                argument: "layer index",
                expected: self.layers.len(),
                actual: l,
            })?;
        check_len("weight", weight, ly.n_in * ly.n_out)?;
        check_len("bias", bias, ly.n_out)?;
        for o in 0..ly.n_out {
            for i in 0..ly.n_in {
                self.params[ly.w + i * ly.n_out + o] = weight[o * ly.n_in + i];
            }
        }
        self.params[ly.b..ly.b + ly.n_out].copy_from_slice(bias);
        Ok(())
    }

    /// Layer `l`'s weight in PyTorch layout, row-major `[out, in]`.
    pub fn torch_weight(&self, l: usize) -> Vec<f64> {
        let ly = self.layers[l];
        let mut w = vec![0.0; ly.n_in * ly.n_out];
        for o in 0..ly.n_out {
            for i in 0..ly.n_in {
                w[o * ly.n_in + i] = self.params[ly.w + i * ly.n_out + o];
            }
        }
        w
    }

    /// Layer `l`'s bias.
    pub fn bias(&self, l: usize) -> &[f64] {
        let ly = self.layers[l];
        &self.params[ly.b..ly.b + ly.n_out]
    }

    /// The layer widths `[inputs, hidden..., outputs]`.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.sizes[0]
    }

    /// Number of outputs.
    pub fn n_outputs(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Number of `Linear` layers.
    pub fn n_layers(&self) -> usize {
        self.layers.len()
    }

    /// All parameters, in the layout described on [`Mlp`].
    pub fn params(&self) -> &[f64] {
        &self.params
    }

    /// All parameters, mutable (for optimisers and gradient checks).
    pub fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }

    pub(crate) fn layers(&self) -> &[Layer] {
        &self.layers
    }

    /// Widest hidden layer (at least 1).
    pub(crate) fn max_hidden(&self) -> usize {
        self.sizes[1..self.sizes.len() - 1]
            .iter()
            .copied()
            .max()
            .unwrap_or(1)
    }

    /// Length of the scratch buffer that [`Mlp::forward`] needs for one sample.
    pub fn scratch_len(&self) -> usize {
        self.scratch_len_rows(1)
    }

    /// Scratch for `rows` samples at once: two activation buffers and a packed panel.
    pub(crate) fn scratch_len_rows(&self, rows: usize) -> usize {
        let widest = self.sizes.iter().copied().max().unwrap_or(1);
        2 * rows * self.max_hidden() + kernels::PANEL_ROWS * widest
    }

    /// Single-sample inference: `y = net(x)`. Does not allocate.
    ///
    /// # Errors
    /// [`CalibrationError::DimensionMismatch`] for wrong lengths of `x`, `y` or `scratch`.
    pub fn forward(
        &self,
        x: &[f64],
        y: &mut [f64],
        scratch: &mut [f64],
    ) -> Result<(), CalibrationError> {
        check_len("x", x, self.n_inputs())?;
        check_len("y", y, self.n_outputs())?;
        if scratch.len() < self.scratch_len() {
            return Err(CalibrationError::DimensionMismatch {
                argument: "scratch",
                expected: self.scratch_len(),
                actual: scratch.len(),
            });
        }
        self.forward_unchecked(x, 1, y, scratch);
        Ok(())
    }

    /// Inference of `rows` samples; the caller guarantees the lengths
    /// (`scratch` >= `scratch_len_rows(rows)`).
    pub(crate) fn forward_unchecked(
        &self,
        x: &[f64],
        rows: usize,
        y: &mut [f64],
        scratch: &mut [f64],
    ) {
        let (bufs, rest) = scratch.split_at_mut(2 * rows * self.max_hidden());
        let widest = self.sizes.iter().copied().max().unwrap_or(1);
        // Inference follows the CPU; the trainer's choice is its own (`Trainer::with_simd`).
        kernels::infer(
            kernels::Simd::Auto,
            &self.layers,
            &self.params,
            x,
            rows,
            bufs,
            &mut rest[..kernels::PANEL_ROWS * widest],
            y,
        );
    }

    /// Batched inference: `x` is `[n, inputs]` row-major, `y` is `[n, outputs]`. Allocates one
    /// scratch buffer per call (not for the control loop; use [`Mlp::forward`] there).
    ///
    /// # Errors
    /// [`CalibrationError::DimensionMismatch`] when the lengths are not multiples of the widths
    /// or disagree on `n`.
    pub fn forward_batch(&self, x: &[f64], y: &mut [f64]) -> Result<(), CalibrationError> {
        let (ni, no) = (self.n_inputs(), self.n_outputs());
        if x.len() % ni != 0 {
            return Err(CalibrationError::DimensionMismatch {
                argument: "x",
                expected: x.len() / ni * ni,
                actual: x.len(),
            });
        }
        let n = x.len() / ni;
        check_len("y", y, n * no)?;
        // Chunks of 64 rows keep the activations in L1/L2 cache.
        const CHUNK: usize = 64;
        let mut scratch = vec![0.0; self.scratch_len_rows(CHUNK)];
        for (xc, yc) in x.chunks(CHUNK * ni).zip(y.chunks_mut(CHUNK * no)) {
            self.forward_unchecked(xc, xc.len() / ni, yc, &mut scratch);
        }
        Ok(())
    }

    /// Checks that every parameter is finite; returns the first bad flat index.
    pub(crate) fn first_non_finite(&self) -> Option<usize> {
        self.params.iter().position(|p| !p.is_finite())
    }
}

/// Per-feature affine normalisation `(x - mean) / std`, fitted on training data and stored with
/// the model (the file tensors `input_mean`, `input_std`, `output_mean`, `output_std`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    /// Mean of each feature.
    pub mean: Vec<f64>,
    /// Standard deviation of each feature (> 0).
    pub std: Vec<f64>,
}

impl Normalization {
    /// Identity normalisation for `dim` features.
    pub fn identity(dim: usize) -> Self {
        Normalization {
            mean: vec![0.0; dim],
            std: vec![1.0; dim],
        }
    }

    /// Mean and population standard deviation of each column of the row-major `[n, dim]`
    /// buffer. Constant (or nearly constant) columns get std = 1, so that they pass through
    /// unscaled instead of dividing by ~0.
    pub fn fit(data: &[f64], dim: usize) -> Self {
        let n = data.len() / dim;
        let mut mean = vec![0.0; dim];
        let mut m2 = vec![0.0; dim];
        // Welford's update: one pass, numerically stable.
        for (k, row) in data.chunks_exact(dim).enumerate() {
            let c = (k + 1) as f64;
            for j in 0..dim {
                let d = row[j] - mean[j];
                mean[j] += d / c;
                m2[j] += d * (row[j] - mean[j]);
            }
        }
        let std = m2
            .iter()
            .zip(&mean)
            .map(|(&s, &mu)| {
                let sd = if n > 0 { (s / n as f64).sqrt() } else { 0.0 };
                if sd > 1e-9 * mu.abs().max(1.0) {
                    sd
                } else {
                    1.0
                }
            })
            .collect();
        Normalization { mean, std }
    }

    /// As [`Normalization::fit`], with each feature's std raised to at least `floor[j]`.
    ///
    /// For features of a known physical range (sin q, a direction in [-1, 1], a speed under
    /// the joint limit) the floor is a fraction of that range: a feature that the training data
    /// cover only narrowly is then not magnified, so that an input outside the data stays a few
    /// normalised units away instead of tens, and the network's ReLU extrapolation stays small.
    ///
    /// ```
    /// use tg_calibration::Normalization;
    /// // Column 0 spreads by 0.005 and is floored at 0.5; column 1 spreads by 1.0.
    /// let n = Normalization::fit_floored(&[1.0, 0.0, 1.01, 2.0], 2, &[0.5, 0.1]);
    /// assert_eq!(n.std, vec![0.5, 1.0]);
    /// ```
    pub fn fit_floored(data: &[f64], dim: usize, floor: &[f64]) -> Self {
        let mut fitted = Normalization::fit(data, dim);
        for (s, f) in fitted.std.iter_mut().zip(floor) {
            *s = s.max(*f);
        }
        fitted
    }

    /// Number of features.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// (x - mean) / std, in place.
    #[inline]
    pub fn normalize(&self, x: &mut [f64]) {
        for ((v, m), s) in x.iter_mut().zip(&self.mean).zip(&self.std) {
            *v = (*v - m) / s;
        }
    }

    /// y * std + mean, in place.
    #[inline]
    pub fn denormalize(&self, y: &mut [f64]) {
        for ((v, m), s) in y.iter_mut().zip(&self.mean).zip(&self.std) {
            *v = *v * s + m;
        }
    }
}

/// An [`Mlp`] between its input and output normalisations:
/// `y = net((x - input.mean) / input.std) * output.std + output.mean`.
#[derive(Clone, Debug, PartialEq)]
pub struct NormalizedMlp {
    /// The network, in normalised units.
    pub mlp: Mlp,
    /// Input normalisation (dimension = network inputs).
    pub input: Normalization,
    /// Output normalisation (dimension = network outputs).
    pub output: Normalization,
}

impl NormalizedMlp {
    /// Scratch length for [`NormalizedMlp::predict`].
    pub fn scratch_len(&self) -> usize {
        self.mlp.n_inputs() + self.mlp.scratch_len()
    }

    /// Single-sample prediction in physical units. Does not allocate.
    ///
    /// # Errors
    /// [`CalibrationError::DimensionMismatch`] for wrong lengths of `x`, `y` or `scratch`
    /// ([`NormalizedMlp::scratch_len`] values).
    pub fn predict(
        &self,
        x: &[f64],
        y: &mut [f64],
        scratch: &mut [f64],
    ) -> Result<(), CalibrationError> {
        check_len("x", x, self.mlp.n_inputs())?;
        check_len("y", y, self.mlp.n_outputs())?;
        if scratch.len() < self.scratch_len() {
            return Err(CalibrationError::DimensionMismatch {
                argument: "scratch",
                expected: self.scratch_len(),
                actual: scratch.len(),
            });
        }
        self.predict_unchecked(x, y, scratch);
        Ok(())
    }

    /// Single-sample prediction in physical units; `scratch` has [`NormalizedMlp::scratch_len`]
    /// values. The caller guarantees the lengths (checked in debug builds).
    #[inline]
    pub(crate) fn predict_unchecked(&self, x: &[f64], y: &mut [f64], scratch: &mut [f64]) {
        let ni = self.mlp.n_inputs();
        debug_assert!(
            x.len() == ni && y.len() == self.mlp.n_outputs() && scratch.len() >= self.scratch_len()
        );
        let (xn, rest) = scratch.split_at_mut(ni);
        xn.copy_from_slice(x);
        self.input.normalize(xn);
        self.mlp.forward_unchecked(xn, 1, y, rest);
        self.output.denormalize(y);
    }

    /// Batched prediction in physical units (`x` `[n, inputs]`, `y` `[n, outputs]`).
    ///
    /// # Errors
    /// As [`Mlp::forward_batch`].
    pub fn predict_batch(&self, x: &[f64], y: &mut [f64]) -> Result<(), CalibrationError> {
        let ni = self.mlp.n_inputs();
        let mut xn = x.to_vec();
        for row in xn.chunks_exact_mut(ni) {
            self.input.normalize(row);
        }
        self.mlp.forward_batch(&xn, y)?;
        for row in y.chunks_exact_mut(self.mlp.n_outputs()) {
            self.output.denormalize(row);
        }
        Ok(())
    }
}
