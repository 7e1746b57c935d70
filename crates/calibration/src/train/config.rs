//! [`TrainConfig`]: what a training run does, its defaults (the paper's setup) and its
//! validation.

use serde::{Deserialize, Serialize};

use crate::direction::Direction;
use crate::error::CalibrationError;
use crate::limits;
use crate::models::BiasKind;
use crate::optim::Optimizer;

/// Training settings. `Default` is the paper's setup (Sec. IV-A): 50 epochs, batch size 20,
/// MSE loss, ReLU, "three-layer" networks (three `Linear` layers: 2 -> 32 -> 32 -> 1 per joint
/// for the paper model, 3n -> 64 -> 64 -> n for the full-state model), with Adam at PyTorch's
/// default learning rate (the paper names no optimiser).
///
/// Deserialises from TOML with every field optional:
///
/// ```
/// use tg_calibration::{TrainConfig, Optimizer};
/// let cfg: TrainConfig = toml::from_str("epochs = 10\noptimizer = { kind = \"sgd\", lr = 0.05 }").unwrap();
/// assert_eq!(cfg.epochs, 10);
/// assert_eq!(cfg.batch_size, 20);
/// assert_eq!(cfg.optimizer, Optimizer::sgd(0.05, 0.0));
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Passes over the training set.
    pub epochs: usize,
    /// Samples per optimiser step.
    pub batch_size: usize,
    /// Optimiser and learning rate.
    pub optimizer: Optimizer,
    /// Seed of the weight initialisation and the shuffles: equal seeds give bit-identical
    /// models.
    pub seed: u64,
    /// Direction convention at qd = 0.
    pub direction: Direction,
    /// Hidden widths of each joint's network in the paper model.
    pub paper_hidden: Vec<usize>,
    /// Hidden widths of the full-state network.
    pub full_state_hidden: Vec<usize>,
    /// Hidden widths of each member of the residual ensemble (`5 n -> hidden -> n`).
    pub residual_hidden: Vec<usize>,
    /// Members of the residual ensemble (at least 2: one network has no spread to measure).
    /// Member k is seeded with `seed + k`.
    pub residual_members: usize,
    /// Passes over the training set of each residual member.
    pub residual_epochs: usize,
    /// Samples per optimiser step of the residual members.
    pub residual_batch_size: usize,
    /// Fraction of the training set (in blocks of 500 samples) that the
    /// residual members do not train on and that fits each joint's residual gain in [0, 1]
    /// instead: the ensemble's correction is added only as far as data it has not seen
    /// confirm it (`docs/CALIBRATION.md`, "A residual that must earn its place"). 0 trains on
    /// everything and adds the correction whole (gain 1).
    pub residual_gain_holdout: f64,
    /// Train on the quasi-static torque: take the URDF's inertial torque M(q) q̈ out of the
    /// targets first ([`FreeMotionDataset::without_inertia`]; needs the robot, so the kinds
    /// trained without one ignore it). On by default: the models predict the torque at rest,
    /// and the excitation's accelerations would otherwise be a target they can only memorise.
    ///
    /// [`FreeMotionDataset::without_inertia`]: crate::FreeMotionDataset::without_inertia
    pub remove_inertia: bool,
    /// Fit the gear ripple of the physics baseline (the `model-based` kind and the residual
    /// model's baseline): each joint's order chosen on held-out blocks among those whose period
    /// the data cover ([`crate::limits::MAX_RIPPLE_ORDER`]). Off by default, by measurement: on the simulated
    /// Mico it found the wrist's ripples exactly but left the held-out error where it was and
    /// added false contacts at untared starts in the benchmark (`docs/CALIBRATION.md`, "The gear
    /// ripple in the baseline"). Worth trying on an arm whose calibration sweeps cover whole
    /// periods of its gears' ripple.
    pub gear_ripple: bool,
}

/// Default hidden widths of a residual member, chosen by measurement (`docs/perf/calibration.md`,
/// example `residual_timing`): one hidden layer of 32 reached the noise floor on the synthetic
/// Mico where two layers of 16 did not, and keeps the five members' inference near 1.5 us.
const DEFAULT_RESIDUAL_HIDDEN: [usize; 1] = [32];
/// Default epochs of a residual member (30 x 57,600 samples x 5 members: about 8 s on one
/// loaded core).
const DEFAULT_RESIDUAL_EPOCHS: usize = 30;
/// Default batch of a residual member.
const DEFAULT_RESIDUAL_BATCH: usize = 50;
/// Default [`TrainConfig::residual_gain_holdout`]: the fraction the pipeline also scores on.
const DEFAULT_GAIN_HOLDOUT: f64 = 0.2;
/// Block length of the gain holdout, samples: contiguous blocks, because neighbouring samples
/// of a recording are nearly equal and a per-sample holdout would confirm what was memorised.
pub(super) const GAIN_HOLDOUT_BLOCK: usize = 500;
/// Seed of the gain holdout's block shuffle.
pub(super) const GAIN_HOLDOUT_SEED: u64 = 0x6761_696e;

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            epochs: 50,
            batch_size: 20,
            optimizer: Optimizer::default(),
            seed: 0,
            direction: Direction::default(),
            paper_hidden: vec![32, 32],
            full_state_hidden: vec![64, 64],
            residual_hidden: DEFAULT_RESIDUAL_HIDDEN.to_vec(),
            residual_members: 5,
            residual_epochs: DEFAULT_RESIDUAL_EPOCHS,
            residual_batch_size: DEFAULT_RESIDUAL_BATCH,
            residual_gain_holdout: DEFAULT_GAIN_HOLDOUT,
            remove_inertia: true,
            gear_ripple: false,
        }
    }
}

impl TrainConfig {
    /// Parses and checks a training configuration (TOML, every field optional); `file` names
    /// it in errors.
    ///
    /// ```
    /// use tg_calibration::TrainConfig;
    /// let err = TrainConfig::from_toml_str("batch_size = 1000000000", "big.toml").unwrap_err();
    /// assert!(err.to_string().contains("big.toml") && err.to_string().contains("batch_size"));
    /// ```
    ///
    /// # Errors
    /// [`CalibrationError::ConfigSyntax`] (not TOML, unknown or mistyped field, a negative
    /// count), [`CalibrationError::InvalidConfigFile`] naming the field out of range.
    pub fn from_toml_str(
        text: &str,
        file: impl AsRef<std::path::Path>,
    ) -> Result<Self, CalibrationError> {
        let file = file.as_ref().to_path_buf();
        let cfg: TrainConfig =
            toml::from_str(text).map_err(|e| CalibrationError::ConfigSyntax {
                file: file.clone(),
                message: e.to_string(),
            })?;
        cfg.validate().map_err(|e| match e {
            CalibrationError::InvalidConfig { field, message } => {
                CalibrationError::InvalidConfigFile {
                    file,
                    field,
                    message,
                }
            }
            other => other,
        })?;
        Ok(cfg)
    }

    /// Reads and checks a training configuration file.
    ///
    /// # Errors
    /// [`CalibrationError::Io`], and as [`TrainConfig::from_toml_str`].
    pub fn from_toml_file(path: impl AsRef<std::path::Path>) -> Result<Self, CalibrationError> {
        let path = path.as_ref();
        let text = tg_input::read_text(
            path,
            tg_input::limits::MAX_CONFIG_BYTES,
            "training configuration",
        )?;
        Self::from_toml_str(&text, path)
    }

    /// The epochs that training `kind` runs per ensemble or network: [`Self::residual_epochs`]
    /// for the residual kind, [`Self::epochs`] for the networks, none (0) for the kinds fitted
    /// in one pass. (A residual run with a gain holdout trains a pilot ensemble first, so its
    /// reports count twice this.)
    pub fn epochs_of(&self, kind: BiasKind) -> usize {
        match kind {
            BiasKind::PaperMlp | BiasKind::FullStateMlp => self.epochs,
            BiasKind::ResidualMlp | BiasKind::MotionResidual => self.residual_epochs,
            BiasKind::None | BiasKind::ModelBased | BiasKind::Identified => 0,
        }
    }

    /// The settings that differ from [`TrainConfig::default`] but that training `kind` does not
    /// read, one message each: a setting that is ignored must say so, not pass silently
    /// ([`crate::train()`] puts these into the report's warnings).
    ///
    /// ```
    /// use tg_calibration::{BiasKind, TrainConfig};
    /// let cfg = TrainConfig { epochs: 1, ..TrainConfig::default() };
    /// assert!(cfg.unused_settings(BiasKind::PaperMlp).is_empty());
    /// let unused = cfg.unused_settings(BiasKind::ResidualMlp);
    /// assert!(unused[0].contains("'epochs'") && unused[0].contains("residual_epochs"));
    /// ```
    pub fn unused_settings(&self, kind: BiasKind) -> Vec<String> {
        use BiasKind::{FullStateMlp, ModelBased, MotionResidual, PaperMlp, ResidualMlp};
        let d = TrainConfig::default();
        let networks: &[BiasKind] = &[PaperMlp, FullStateMlp];
        let trained: &[BiasKind] = &[PaperMlp, FullStateMlp, ResidualMlp, MotionResidual];
        let residual: &[BiasKind] = &[ResidualMlp, MotionResidual];
        let gain: &[BiasKind] = &[ResidualMlp];
        let baseline: &[BiasKind] = &[ModelBased, ResidualMlp];
        let fields: [(&str, bool, &[BiasKind], &str); 11] = [
            (
                "epochs",
                self.epochs != d.epochs,
                networks,
                "residual_epochs",
            ),
            (
                "batch_size",
                self.batch_size != d.batch_size,
                networks,
                "residual_batch_size",
            ),
            ("optimizer", self.optimizer != d.optimizer, trained, ""),
            (
                "paper_hidden",
                self.paper_hidden != d.paper_hidden,
                &[PaperMlp],
                "",
            ),
            (
                "full_state_hidden",
                self.full_state_hidden != d.full_state_hidden,
                &[FullStateMlp],
                "",
            ),
            (
                "residual_hidden",
                self.residual_hidden != d.residual_hidden,
                residual,
                "",
            ),
            (
                "residual_members",
                self.residual_members != d.residual_members,
                residual,
                "",
            ),
            (
                "residual_epochs",
                self.residual_epochs != d.residual_epochs,
                residual,
                "",
            ),
            (
                "residual_batch_size",
                self.residual_batch_size != d.residual_batch_size,
                residual,
                "",
            ),
            (
                "residual_gain_holdout",
                self.residual_gain_holdout != d.residual_gain_holdout,
                gain,
                "",
            ),
            (
                "gear_ripple",
                self.gear_ripple != d.gear_ripple,
                baseline,
                "",
            ),
        ];
        fields
            .into_iter()
            .filter(|(_, set, kinds, _)| *set && !kinds.contains(&kind))
            .map(|(field, _, _, instead)| {
                let hint = if residual.contains(&kind) && !instead.is_empty() {
                    format!(" (the residual ensemble uses '{instead}')")
                } else {
                    String::new()
                };
                format!(
                    "setting '{field}' does not apply to the {} kind and is ignored{hint}",
                    kind.name()
                )
            })
            .collect()
    }

    /// Checks every field against its range in [`crate::limits`].
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] naming the field.
    pub fn validate(&self) -> Result<(), CalibrationError> {
        let bad = |field, message: &str| {
            Err(CalibrationError::InvalidConfig {
                field,
                message: message.into(),
            })
        };
        let count = |field, v: usize, max: usize| {
            if (1..=max).contains(&v) {
                Ok(())
            } else {
                bad(field, &format!("{v} is not in 1..={max}"))
            }
        };
        count("epochs", self.epochs, limits::MAX_EPOCHS)?;
        count("batch_size", self.batch_size, limits::MAX_BATCH_SIZE)?;
        for (field, hidden) in [
            ("paper_hidden", &self.paper_hidden),
            ("full_state_hidden", &self.full_state_hidden),
            ("residual_hidden", &self.residual_hidden),
        ] {
            if hidden.len() > limits::MAX_HIDDEN_LAYERS {
                return bad(
                    field,
                    &format!(
                        "{} hidden layers, at most {} are allowed",
                        hidden.len(),
                        limits::MAX_HIDDEN_LAYERS
                    ),
                );
            }
            if let Some(w) = hidden
                .iter()
                .find(|&&w| !(1..=limits::MAX_LAYER_WIDTH).contains(&w))
            {
                return bad(
                    field,
                    &format!("hidden width {w} is not in 1..={}", limits::MAX_LAYER_WIDTH),
                );
            }
        }
        if self.residual_members < 2 {
            return bad(
                "residual_members",
                "must be at least 2 (the ensemble's spread is its uncertainty)",
            );
        }
        count(
            "residual_members",
            self.residual_members,
            limits::MAX_MEMBERS,
        )?;
        count("residual_epochs", self.residual_epochs, limits::MAX_EPOCHS)?;
        count(
            "residual_batch_size",
            self.residual_batch_size,
            limits::MAX_BATCH_SIZE,
        )?;
        if !(0.0..0.9).contains(&self.residual_gain_holdout) {
            return bad(
                "residual_gain_holdout",
                &format!("{} is not in [0, 0.9)", self.residual_gain_holdout),
            );
        }
        self.optimizer.validate()?;
        self.direction.validate()
    }
}
