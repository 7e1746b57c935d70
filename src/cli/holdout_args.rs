//! `--validation`, `--holdout` and `--block-seconds`: the held-out time of `train` and
//! `evaluate --subset`, a function of the time stamps alone (no seed moves it).

use clap::{Args, ValueEnum};
use tg_calibration::{HoldoutPlacement, TimeBlockHoldout, DEFAULT_BLOCK_S};

/// Where the held-out time goes (`--holdout`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, ValueEnum)]
pub(crate) enum Placement {
    /// Blocks of --block-seconds spread evenly over the log, ending with the last.
    #[default]
    Spread,
    /// The last --validation fraction of the log's time (Franka's published split: last 20 %).
    Last,
}

#[derive(Clone, Copy, Debug, Args)]
pub(crate) struct HoldoutArgs {
    /// Held-out fraction of the log's time for validation.
    #[arg(long, default_value_t = 0.2)]
    pub(crate) validation: f64,
    /// Which time is held out: blocks spread over the log, or its last part. The same rows for
    /// every --seed (docs/CALIBRATION.md, "Held-out data").
    #[arg(long, value_enum, default_value = "spread")]
    pub(crate) holdout: Placement,
    /// Length of a held-out block of --holdout spread, s.
    #[arg(long, default_value_t = DEFAULT_BLOCK_S)]
    pub(crate) block_seconds: f64,
}

impl HoldoutArgs {
    pub(crate) fn holdout(&self) -> TimeBlockHoldout {
        TimeBlockHoldout {
            validation_fraction: self.validation,
            block_s: self.block_seconds,
            placement: match self.holdout {
                Placement::Spread => HoldoutPlacement::Spread,
                Placement::Last => HoldoutPlacement::Last,
            },
        }
    }
}
