//! Tests for paired seeds (the same seed of two algorithms): an exact two-sided sign test on
//! who is the steadier, and a paired permutation test of the mean difference, exact over
//! every sign flip for the few seeds a benchmark has, and from a fixed-seed sample beyond.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Two-sided exact sign test: the probability, under a fair coin per untied seed, of a split
/// at least as uneven as `wins` against `losses` (ties are left out beforehand). NaN with no
/// untied seed, since nothing was tested.
pub fn sign_test_p(wins: u64, losses: u64) -> f64 {
    let n = wins + losses;
    if n == 0 {
        return f64::NAN;
    }
    let k = wins.min(losses);
    // Σ_{i ≤ k} C(n, i) / 2^n, the binomial coefficients built up term by term.
    let mut term = 1.0f64;
    let mut tail = 1.0f64;
    for i in 1..=k {
        term *= (n - i + 1) as f64 / i as f64;
        tail += term;
    }
    (2.0 * tail / 2f64.powi(n as i32)).min(1.0)
}

/// Seeds up to which [`sign_flip_p`] enumerates every sign flip (2^n of them).
pub const EXACT_UP_TO: usize = 16;
/// Sign flips drawn beyond [`EXACT_UP_TO`] seeds, from [`PERMUTATION_SEED`].
pub const PERMUTATION_DRAWS: usize = 100_000;
pub const PERMUTATION_SEED: u64 = 33;

/// Two-sided paired permutation test of a zero mean difference: the share of sign flips of
/// `differences` whose mean is at least as far from zero as the observed one (the observed
/// flip included, so never 0). NaN for no pairs.
pub fn sign_flip_p(differences: &[f64]) -> f64 {
    let n = differences.len();
    if n == 0 {
        return f64::NAN;
    }
    let observed = differences.iter().sum::<f64>().abs();
    // Float sums of the same magnitudes in another order differ in the last bits.
    let tolerance = 1e-9 * differences.iter().map(|d| d.abs()).sum::<f64>();
    let at_least = |sum: f64| sum.abs() >= observed - tolerance;
    let flipped = |mask: u64| -> f64 {
        differences
            .iter()
            .enumerate()
            .map(|(i, d)| if mask >> i & 1 == 1 { -d } else { *d })
            .sum()
    };
    if n <= EXACT_UP_TO {
        let all = 1u64 << n;
        let hits = (0..all).filter(|m| at_least(flipped(*m))).count();
        return hits as f64 / all as f64;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(PERMUTATION_SEED);
    let hits = (0..PERMUTATION_DRAWS)
        .filter(|_| {
            let sum: f64 = differences
                .iter()
                .map(|d| if rng.random_bool(0.5) { -d } else { *d })
                .sum();
            at_least(sum)
        })
        .count();
    (hits + 1) as f64 / (PERMUTATION_DRAWS + 1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_test_p_values_are_the_binomial_tails() {
        // 5 of 5: 2 · 1/32. 4 of 5: 2 · (1 + 5)/32. 3 of 5: capped at 1.
        assert_eq!(sign_test_p(5, 0), 0.0625);
        assert_eq!(sign_test_p(1, 4), 0.375);
        assert_eq!(sign_test_p(3, 2), 1.0);
        // 9 of 10: 2 · (1 + 10)/1024.
        assert_eq!(sign_test_p(9, 1), 22.0 / 1024.0);
        assert!(sign_test_p(0, 0).is_nan());
    }

    #[test]
    fn sign_flip_p_values_count_the_flips_at_least_as_extreme() {
        // 1, 2, 3: of the 8 flips only all-plus and all-minus reach |sum| 6.
        assert_eq!(sign_flip_p(&[1.0, 2.0, 3.0]), 0.25);
        // 1, 1, −0.5 (sum 1.5): the flips' |sums| are 2.5, 1.5, 0.5, 0.5 and their
        // mirror images, so 4 of 8 reach 1.5.
        assert_eq!(sign_flip_p(&[1.0, 1.0, -0.5]), 0.5);
        // A zero mean: every flip is at least as far from zero.
        assert_eq!(sign_flip_p(&[1.0, -1.0]), 1.0);
        assert!(sign_flip_p(&[]).is_nan());
        // Beyond the exact range, a fixed sample: the same p twice, near the exact value
        // for 20 equal differences (2 / 2^20, so the floor 1/(draws + 1)).
        let many = vec![1.0; 20];
        let p = sign_flip_p(&many);
        assert_eq!(p, sign_flip_p(&many));
        assert!(p < 1e-3, "{p}");
    }
}
