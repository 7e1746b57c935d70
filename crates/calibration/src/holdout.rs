//! Held-out data by time blocks that no seed moves: [`TimeBlockHoldout`] and
//! [`FreeMotionDataset::split_time_blocks`].
//!
//! A seeded shuffle of blocks ([`FreeMotionDataset::split`]) redraws the validation set with
//! the training seed, so two seeds score two models on two different sets: the spread of the
//! figures over seeds is then mostly the spread of the sets (on the demo's data the residual
//! model's hand force read 0.997, 0.811 and 0.876 N for seeds 1-3). Here the validation rows
//! are a function of the time stamps alone: every seed, every model kind and a later
//! `evaluate` of the same log see the same rows.

use serde::{Deserialize, Serialize};

use crate::dataset::FreeMotionDataset;
use crate::error::CalibrationError;

/// How close to a block boundary a stamp counts as on it, s: far below any sample interval
/// (10 kHz at most), far above the round-off between a log's stamp formats.
const STAMP_TOLERANCE_S: f64 = 1e-6;

/// Length of a time block of [`HoldoutPlacement::Spread`], s: long against the correlation of
/// neighbouring samples (a 1 kHz log's samples 1 ms apart are nearly equal, and a velocity
/// filter spans tens of ms), short against a log, so that a fifth of a 60 s log is twelve blocks
/// from all of its parts.
pub const DEFAULT_BLOCK_S: f64 = 1.0;

/// Default fraction of a log held out.
pub const DEFAULT_VALIDATION_FRACTION: f64 = 0.2;

/// Where the held-out time goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum HoldoutPlacement {
    /// Contiguous blocks of `block_s` seconds from the first stamp (`b = floor((t - t0) /
    /// block_s)`, the last one possibly shorter); of the `B` blocks, `n = round(B f)` (at least
    /// 1, at most `B - 1`) are held out, spread evenly: block `b` is held out when
    /// `floor((b + 1) n / B) > floor(b n / B)`, so every `B / n`-th block, ending with the last.
    /// The validation set samples the whole log (every session, every part of a trajectory).
    #[default]
    Spread,
    /// The last fraction `f` of the log's time span: `t >= t0 + (1 - f) (t_end - t0)`, the
    /// split the Franka log's published figures use (first 80 % / last 20 %). It measures
    /// extrapolation in time: drift, and states the first part did not visit.
    Last,
}

impl HoldoutPlacement {
    /// `spread` or `last`.
    pub fn name(self) -> &'static str {
        match self {
            HoldoutPlacement::Spread => "spread",
            HoldoutPlacement::Last => "last",
        }
    }
}

/// A holdout by time that the training seed does not move (see the module's documentation).
///
/// ```
/// use tg_calibration::{FreeMotionDataset, HoldoutPlacement, TimeBlockHoldout};
/// // 10 s at 100 Hz.
/// let t: Vec<f64> = (0..1000).map(|k| k as f64 / 100.0).collect();
/// let data = FreeMotionDataset::from_columns(1, t.clone(), t.clone(), vec![0.1; 1000], vec![0.0; 1000]).unwrap();
/// let spread = TimeBlockHoldout { validation_fraction: 0.2, block_s: 1.0, placement: HoldoutPlacement::Spread };
/// let (train, val) = spread.split(&data).unwrap();
/// assert_eq!((train.len(), val.len()), (800, 200));
/// // Every fifth one-second block: 4-5 s and 9-10 s.
/// assert_eq!((val.t()[0], val.t()[100]), (4.0, 9.0));
/// let last = TimeBlockHoldout { placement: HoldoutPlacement::Last, ..spread };
/// let (_, val) = last.split(&data).unwrap();
/// assert!(val.t().iter().all(|t| *t >= 0.8 * 9.99));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimeBlockHoldout {
    /// Fraction held out, in (0, 1).
    pub validation_fraction: f64,
    /// Block length of [`HoldoutPlacement::Spread`], s (unused by `Last`).
    pub block_s: f64,
    /// Which time is held out.
    pub placement: HoldoutPlacement,
}

impl Default for TimeBlockHoldout {
    fn default() -> Self {
        TimeBlockHoldout {
            validation_fraction: DEFAULT_VALIDATION_FRACTION,
            block_s: DEFAULT_BLOCK_S,
            placement: HoldoutPlacement::Spread,
        }
    }
}

impl TimeBlockHoldout {
    /// One line for reports: `spread: 20 % in blocks of 1 s` or `last 20 % of the time`.
    pub fn describe(&self) -> String {
        let pct = 100.0 * self.validation_fraction;
        match self.placement {
            HoldoutPlacement::Spread => {
                format!("{pct:.0} % in blocks of {} s, spread evenly", self.block_s)
            }
            HoldoutPlacement::Last => format!("the last {pct:.0} % of the time"),
        }
    }

    /// The (training, validation) sets, each in time order.
    ///
    /// # Errors
    /// As [`Self::indices`].
    pub fn split(
        &self,
        data: &FreeMotionDataset,
    ) -> Result<(FreeMotionDataset, FreeMotionDataset), CalibrationError> {
        let (train, val) = self.indices(data)?;
        Ok((data.select(&train)?, data.select(&val)?))
    }

    /// The sample indices of the (training, validation) sets, each ascending.
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] for a fraction outside (0, 1) or a block length that
    /// is not a positive number; [`CalibrationError::TimeNotIncreasing`] for stamps that do not
    /// strictly increase (blocks of time need time order);
    /// [`CalibrationError::NotEnoughData`] when either set would be empty (fewer than two
    /// blocks, or a log too short for the fraction).
    pub fn indices(
        &self,
        data: &FreeMotionDataset,
    ) -> Result<(Vec<usize>, Vec<usize>), CalibrationError> {
        let f = self.validation_fraction;
        if !(f > 0.0 && f < 1.0) {
            return Err(CalibrationError::InvalidConfig {
                field: "validation_fraction",
                message: format!("{f} is not in (0, 1)"),
            });
        }
        if self.placement == HoldoutPlacement::Spread
            && !(self.block_s.is_finite() && self.block_s > 0.0)
        {
            return Err(CalibrationError::InvalidConfig {
                field: "block_s",
                message: format!("{} s is not a positive block length", self.block_s),
            });
        }
        data.check_time_order("data set")?;
        let t = data.t();
        let len = t.len();
        if len < 2 {
            return Err(CalibrationError::NotEnoughData {
                what: "time-block holdout (samples)",
                needed: 2,
                actual: len,
            });
        }
        let (t0, span) = (t[0], t[len - 1] - t[0]);
        let is_val: Vec<bool> = match self.placement {
            HoldoutPlacement::Last => {
                // Within a microsecond of the boundary counts as past it: the same log's stamps
                // as integer nanoseconds (a bag) and as decimal text (a CSV) then split alike.
                let from = t0 + (1.0 - f) * span - STAMP_TOLERANCE_S;
                t.iter().map(|&s| s >= from).collect()
            }
            HoldoutPlacement::Spread => {
                // A stamp within a microsecond of a block's start is in that block (see Last).
                let block_of =
                    |s: f64| ((s - t0 + STAMP_TOLERANCE_S) / self.block_s).floor() as usize;
                let blocks = block_of(t[len - 1]) + 1;
                if blocks < 2 {
                    return Err(CalibrationError::NotEnoughData {
                        what: "time-block holdout (blocks: the log is shorter than two blocks)",
                        needed: 2,
                        actual: blocks,
                    });
                }
                let n_val = ((blocks as f64 * f).round() as usize).clamp(1, blocks - 1);
                let held = |b: usize| (b + 1) * n_val / blocks > b * n_val / blocks;
                t.iter().map(|&s| held(block_of(s))).collect()
            }
        };
        let (val, train): (Vec<usize>, Vec<usize>) = (0..len).partition(|&k| is_val[k]);
        for (what, set) in [
            ("time-block holdout (training samples)", &train),
            ("time-block holdout (validation samples)", &val),
        ] {
            if set.is_empty() {
                return Err(CalibrationError::NotEnoughData {
                    what,
                    needed: 1,
                    actual: 0,
                });
            }
        }
        Ok((train, val))
    }
}

impl FreeMotionDataset {
    /// Splits into (training, validation) sets by [`HoldoutPlacement::Spread`] time blocks of
    /// `block_s` seconds, `validation_fraction` of them held out: the same rows for every seed
    /// ([`TimeBlockHoldout`]).
    ///
    /// # Errors
    /// As [`TimeBlockHoldout::indices`].
    pub fn split_time_blocks(
        &self,
        validation_fraction: f64,
        block_s: f64,
    ) -> Result<(Self, Self), CalibrationError> {
        TimeBlockHoldout {
            validation_fraction,
            block_s,
            placement: HoldoutPlacement::Spread,
        }
        .split(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(t: Vec<f64>) -> FreeMotionDataset {
        let n = t.len();
        FreeMotionDataset::from_columns(1, t, vec![0.0; n], vec![0.1; n], vec![0.0; n]).unwrap()
    }

    #[test]
    fn spread_blocks_are_even_and_end_with_the_last() {
        // 10.5 s at 10 Hz: 11 blocks (the last half), round(2.2) = 2 held out: blocks 5 and 10.
        let t: Vec<f64> = (0..105).map(|k| k as f64 * 0.1).collect();
        let d = data(t);
        let h = TimeBlockHoldout::default();
        let (train, val) = h.indices(&d).unwrap();
        assert_eq!(train.len() + val.len(), 105);
        let blocks: std::collections::BTreeSet<usize> = val
            .iter()
            .map(|&k| (d.t()[k] / 1.0).floor() as usize)
            .collect();
        assert_eq!(blocks.into_iter().collect::<Vec<_>>(), vec![5, 10]);
    }

    #[test]
    fn gaps_between_sessions_do_not_move_blocks_and_bad_settings_are_refused() {
        // Two sessions of 3 s with a 100 s gap: blocks are counted in time from the first stamp.
        let mut t: Vec<f64> = (0..30).map(|k| k as f64 * 0.1).collect();
        t.extend((0..30).map(|k| 103.0 + k as f64 * 0.1));
        let d = data(t);
        let (train, val) = d.split_time_blocks(0.2, 1.0).unwrap();
        assert!(!train.is_empty() && !val.is_empty());
        for bad in [0.0, 1.0, f64::NAN] {
            assert!(matches!(
                d.split_time_blocks(bad, 1.0),
                Err(CalibrationError::InvalidConfig {
                    field: "validation_fraction",
                    ..
                })
            ));
        }
        assert!(matches!(
            d.split_time_blocks(0.2, 0.0),
            Err(CalibrationError::InvalidConfig {
                field: "block_s",
                ..
            })
        ));
        assert!(matches!(
            d.split_time_blocks(0.2, 1e6),
            Err(CalibrationError::NotEnoughData { .. })
        ));
        let shuffled = data(vec![0.0, 2.0, 1.0]);
        assert!(matches!(
            shuffled.split_time_blocks(0.2, 1.0),
            Err(CalibrationError::TimeNotIncreasing { .. })
        ));
    }

    #[test]
    fn last_is_the_tail_of_the_time_span() {
        // Uneven stamps: the split is by time, not by count.
        let mut t: Vec<f64> = (0..80).map(|k| k as f64 * 0.1).collect();
        t.extend((0..100).map(|k| 8.0 + k as f64 * 0.02));
        let d = data(t);
        let h = TimeBlockHoldout {
            placement: HoldoutPlacement::Last,
            ..TimeBlockHoldout::default()
        };
        let (train, val) = h.split(&d).unwrap();
        assert!(train.t().iter().all(|&s| s < 7.996));
        assert!(val.t().iter().all(|&s| s >= 7.996));
        assert_eq!(val.t()[0], 8.0);
    }
}
