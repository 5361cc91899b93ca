//! Statistics across runs, as rliable defines them (Agarwal et al., 2021): the interquartile
//! mean (IQM, the 25 % trimmed mean: `scipy.stats.trim_mean(x, 0.25)`, which cuts
//! ⌊0.25·n⌋ runs from each end) and percentile confidence intervals from a stratified
//! bootstrap (runs are resampled with replacement within each stratum, here each scenario,
//! and the statistic is computed on the pooled resample).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    x.iter().sum::<f64>() / x.len() as f64
}

/// Sample standard deviation (ddof 1); undefined (NaN) for fewer than two runs, which the
/// report shows as "–" and leaves empty in `summary.csv` (a one-seed "± 0.0" would claim a
/// spread that was never measured).
pub fn std(x: &[f64]) -> f64 {
    if x.len() < 2 {
        return f64::NAN;
    }
    let m = mean(x);
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}

/// Interquartile mean: the mean after cutting ⌊n/4⌋ values from each end of the sorted data.
pub fn iqm(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    let cut = s.len() / 4;
    mean(&s[cut..s.len() - cut])
}

/// `q`-quantile with linear interpolation between order statistics (numpy's default).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// Percentile bootstrap CI at level `1 − alpha` of `statistic` over the pooled strata.
pub fn stratified_bootstrap_ci(
    strata: &[Vec<f64>],
    statistic: fn(&[f64]) -> f64,
    reps: usize,
    alpha: f64,
    seed: u64,
) -> (f64, f64) {
    if strata.iter().all(|s| s.is_empty()) {
        return (f64::NAN, f64::NAN);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut stats = Vec::with_capacity(reps);
    let mut pooled = Vec::new();
    for _ in 0..reps {
        pooled.clear();
        for s in strata.iter().filter(|s| !s.is_empty()) {
            for _ in 0..s.len() {
                pooled.push(s[rng.random_range(0..s.len())]);
            }
        }
        stats.push(statistic(&pooled));
    }
    stats.sort_by(f64::total_cmp);
    (
        quantile(&stats, alpha / 2.0),
        quantile(&stats, 1.0 - alpha / 2.0),
    )
}

/// Bootstrap resamples behind each CI of `summary.md`/`summary.csv` (rliable's default);
/// `summary.md` quotes this figure.
pub const BOOTSTRAP_REPS: usize = 50_000;

/// Bootstrap resamples behind each point of the curves' CI bands: one bootstrap per
/// evaluation point and per curve, so fewer than [`BOOTSTRAP_REPS`]; `summary.md` quotes
/// this figure too.
pub const CURVE_BOOTSTRAP_REPS: usize = 2_000;

/// 1 − the CIs' level (95 %).
pub const ALPHA: f64 = 0.05;

/// The mean's CI is drawn from `seed ^ MEAN_CI_SEED_XOR`, the IQM's from `seed`, so the two
/// intervals of one metric do not reuse one stream of resamples.
pub const MEAN_CI_SEED_XOR: u64 = 1;

/// Everything the report says about one metric across runs.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub n: usize,
    pub mean: f64,
    pub std: f64,
    pub iqm: f64,
    /// 95 % CI of the IQM.
    pub iqm_ci: (f64, f64),
    /// 95 % CI of the mean.
    pub mean_ci: (f64, f64),
}

/// The [`Summary`] of the pooled strata; the CIs from [`BOOTSTRAP_REPS`] resamples each.
pub fn summarise(strata: &[Vec<f64>], seed: u64) -> Summary {
    let pooled: Vec<f64> = strata.iter().flatten().copied().collect();
    Summary {
        n: pooled.len(),
        mean: mean(&pooled),
        std: std(&pooled),
        iqm: iqm(&pooled),
        iqm_ci: stratified_bootstrap_ci(strata, iqm, BOOTSTRAP_REPS, ALPHA, seed),
        mean_ci: stratified_bootstrap_ci(
            strata,
            mean,
            BOOTSTRAP_REPS,
            ALPHA,
            seed ^ MEAN_CI_SEED_XOR,
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iqm_of_five_runs_drops_the_lowest_and_highest() {
        // Sorted 1, 2, 3, 4, 100: ⌊5/4⌋ = 1 cut each end -> mean(2, 3, 4) = 3.
        assert_eq!(iqm(&[4.0, 100.0, 1.0, 3.0, 2.0]), 3.0);
        // n = 8: cut 2 each end -> mean of the middle four.
        assert_eq!(iqm(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]), 4.5);
        assert_eq!(std(&[1.0, 2.0, 3.0, 4.0, 5.0]), 2.5f64.sqrt());
        assert!(std(&[3.0]).is_nan(), "one run has no spread to measure");
    }

    #[test]
    fn bootstrap_ci_contains_the_mean_and_narrows_with_more_runs() {
        let few = vec![vec![1.0, 2.0, 3.0, 4.0, 5.0]];
        let (lo, hi) = stratified_bootstrap_ci(&few, mean, 10_000, 0.05, 7);
        assert!(lo < 3.0 && 3.0 < hi, "({lo}, {hi})");
        assert!(lo >= 1.0 && hi <= 5.0);
        let many = vec![(0..100).map(|i| 1.0 + (i % 5) as f64).collect::<Vec<_>>()];
        let (lo2, hi2) = stratified_bootstrap_ci(&many, mean, 10_000, 0.05, 7);
        assert!(hi2 - lo2 < hi - lo);
        // A constant sample has a zero-width interval.
        assert_eq!(
            stratified_bootstrap_ci(&[vec![2.0; 4]], iqm, 100, 0.05, 1),
            (2.0, 2.0)
        );
    }
}
