//! Loop timing in constant memory: a log-spaced histogram per measure, so a day-long run at
//! 100 Hz (8.6 million ticks) costs the same few kilobytes as a minute.

/// Smallest value a bin resolves, s (1 µs): below it every value falls into the first bin.
const FLOOR: f64 = 1e-6;
/// Bins per decade: neighbouring bin edges differ by 10^(1/40), 5.9 %.
const PER_DECADE: f64 = 40.0;
/// Decades covered above [`FLOOR`]: up to 100 s.
const DECADES: usize = 8;
const BINS: usize = 1 + DECADES * PER_DECADE as usize;

/// p50, p99 and max of a measure, s; `None` before the first value.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Quantiles {
    /// How many values.
    pub count: u64,
    /// Median, s (the mean of its bin's values: within 6 % of the exact median).
    pub p50: Option<f64>,
    /// 99th percentile, s.
    pub p99: Option<f64>,
    /// Largest value, s (exact).
    pub max: Option<f64>,
}

/// A histogram of non-negative durations with log-spaced bins from 1 µs to 100 s (values
/// beyond go to the last bin; the maximum is kept exactly). A quantile is the mean of the
/// values in its bin: within one bin's width (6 %) of the exact quantile whatever the run's
/// length, and the value itself (to rounding) when the bin's values are equal (a steady 10 ms
/// period reads 10 ms).
#[derive(Clone, PartialEq)]
pub struct Histogram {
    bins: [u64; BINS],
    sums: [f64; BINS],
    count: u64,
    max: f64,
}

impl std::fmt::Debug for Histogram {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Histogram")
            .field("count", &self.count)
            .field("max", &self.max)
            .finish_non_exhaustive()
    }
}

impl Default for Histogram {
    fn default() -> Self {
        Histogram {
            bins: [0; BINS],
            sums: [0.0; BINS],
            count: 0,
            max: 0.0,
        }
    }
}

impl Histogram {
    /// Adds a value, s. A negative value (a clock step) counts as 0; a NaN is ignored.
    pub fn add(&mut self, value: f64) {
        if value.is_nan() {
            return;
        }
        let v = value.max(0.0);
        let bin = if v < FLOOR {
            0
        } else {
            // Clamped before the cast: infinity lands in the last bin.
            (1.0 + (v / FLOOR).log10() * PER_DECADE).min((BINS - 1) as f64) as usize
        };
        self.bins[bin] += 1;
        self.sums[bin] += v.min(f64::MAX);
        self.count += 1;
        if self.count == 1 || v > self.max {
            self.max = v;
        }
    }

    /// How many values were added.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The value below which a fraction `q` of the values lie, s; `None` when empty.
    pub fn quantile(&self, q: f64) -> Option<f64> {
        if self.count == 0 {
            return None;
        }
        // The rank of the value, 1-based: the smallest k with k >= q * count.
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return Some((self.sums[i] / *n as f64).min(self.max));
            }
        }
        Some(self.max)
    }

    /// p50, p99 and max.
    pub fn quantiles(&self) -> Quantiles {
        Quantiles {
            count: self.count,
            p50: self.quantile(0.5),
            p99: self.quantile(0.99),
            max: (self.count > 0).then_some(self.max),
        }
    }
}

/// The loop's timing: one histogram per measure, all in s.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoopTiming {
    /// Time between consecutive ticks.
    pub period: Histogram,
    /// |period - nominal period|.
    pub jitter: Histogram,
    /// From the stamp of a sample to the moment the command computed from it was sent.
    pub latency: Histogram,
    /// From the stamp of the newest sample to the tick, at each tick that has one.
    pub sample_age: Histogram,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_steady_value_reads_exactly_and_the_maximum_is_exact() {
        let mut h = Histogram::default();
        assert_eq!(h.quantiles().p50, None);
        for _ in 0..1000 {
            h.add(0.01);
        }
        h.add(0.0173);
        let q = h.quantiles();
        assert_eq!((q.count, q.max), (1001, Some(0.0173)));
        for p in [q.p50, q.p99] {
            assert!((p.unwrap() - 0.01).abs() < 1e-15, "{p:?}");
        }
    }

    #[test]
    fn quantiles_of_a_spread_are_within_a_bin() {
        let mut h = Histogram::default();
        // 1 .. 10 000 µs uniformly: p50 = 5 ms, p99 = 9.9 ms.
        for k in 1..=10_000 {
            h.add(k as f64 * 1e-6);
        }
        let (p50, p99) = (h.quantile(0.5).unwrap(), h.quantile(0.99).unwrap());
        assert!((p50 / 5e-3 - 1.0).abs() < 0.06, "{p50}");
        assert!((p99 / 9.9e-3 - 1.0).abs() < 0.06, "{p99}");
        // Negative values (a clock step) count as 0, NaN is ignored, infinity is the max.
        h.add(-1.0);
        h.add(f64::NAN);
        assert_eq!(h.count(), 10_001);
        h.add(f64::INFINITY);
        assert_eq!(h.quantiles().max, Some(f64::INFINITY));
        assert_eq!(h.quantile(0.0), Some(0.0));
    }

    #[test]
    fn memory_does_not_grow_with_the_values() {
        let size = std::mem::size_of::<LoopTiming>();
        assert!(size < 64 * 1024, "{size} bytes");
        let mut h = Histogram::default();
        for k in 0..1_000_000 {
            h.add((k % 977) as f64 * 1e-5);
        }
        assert_eq!(h.count(), 1_000_000);
    }
}
