//! Seeded randomness with a fixed, documented algorithm.
//!
//! Everything random in this crate (weight initialisation, shuffles, splits) draws 64-bit words
//! from `rand_pcg::Pcg64` (PCG XSL RR 128/64, a published and stable generator) seeded with
//! `SeedableRng::seed_from_u64`, and turns them into numbers with the two functions below rather
//! than with `rand`'s distributions, whose algorithms may change between `rand` releases. So a
//! seed gives the same model for as long as `rand_pcg` keeps its stream.
//!
//! [`generator`] and [`uniform`] are public so that code outside the crate that must draw the
//! same documented streams (the workspace's synthetic test data, a reproduction in another
//! language) does not re-implement them.
//!
//! ```
//! let mut g = tg_calibration::rng::generator(0, 1);
//! let u = tg_calibration::rng::uniform(&mut g);
//! assert!((0.0..1.0).contains(&u));
//! ```

use rand::{RngCore, SeedableRng};
use rand_pcg::Pcg64;

/// A 64-bit seed derived from (`seed`, `stream`) by SplitMix64, so that nearby seeds and
/// streams give unrelated generators.
pub(crate) fn derive(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The generator for `seed`, with `stream` selecting an independent sequence (for example one
/// per joint network).
pub fn generator(seed: u64, stream: u64) -> Pcg64 {
    Pcg64::seed_from_u64(derive(seed, stream))
}

/// Uniform in [0, 1) with 53 random bits.
pub fn uniform(rng: &mut Pcg64) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Uniform integer in [0, n) by Lemire's multiply-and-reject method (unbiased).
pub(crate) fn below(rng: &mut Pcg64, n: usize) -> usize {
    let n = n as u64;
    let mut m = u128::from(rng.next_u64()) * u128::from(n);
    if (m as u64) < n {
        let threshold = n.wrapping_neg() % n;
        while (m as u64) < threshold {
            m = u128::from(rng.next_u64()) * u128::from(n);
        }
    }
    (m >> 64) as usize
}

/// Fisher-Yates shuffle in place.
pub(crate) fn shuffle<T>(rng: &mut Pcg64, items: &mut [T]) {
    for i in (1..items.len()).rev() {
        let j = below(rng, i + 1);
        items.swap(i, j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn below_stays_in_range_and_covers_it() {
        let mut rng = generator(7, 0);
        let mut seen = [0usize; 5];
        for _ in 0..5000 {
            seen[below(&mut rng, 5)] += 1;
        }
        assert!(seen.iter().all(|&c| c > 800 && c < 1200), "{seen:?}");
    }

    #[test]
    fn streams_differ_and_repeat() {
        let a: Vec<u64> = (0..4).map(|_| generator(1, 0).next_u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        assert_ne!(generator(1, 0).next_u64(), generator(1, 1).next_u64());
        assert_ne!(generator(1, 0).next_u64(), generator(2, 0).next_u64());
    }
}
