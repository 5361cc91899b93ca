//! The paper's steadiness claim, measured several ways beside each other, per (scenario,
//! label) from each seed's `eval.csv`:
//!
//! - the late return std: the sample std of the evaluation return over the evaluations in
//!   the last quarter of the run (env step ≥ ¾ of `steps`);
//! - that std divided by the same evaluations' mean return;
//! - drops: consecutive evaluations whose return falls by more than 30 % of the earlier one,
//!   counted over the whole run, over its second half and over its last quarter (a drop
//!   belongs to the window its later evaluation lies in);
//! - the late completion rate: episodes completed over episodes evaluated in the last quarter.
//!
//! Each measure is taken per seed, then averaged over seeds with a 95 % percentile bootstrap
//! CI over seeds, from a seed fixed by the scenario, label and measure (so a label's CI is the
//! same in every report it appears in). Every two labels of a scenario are then compared seed
//! by seed on the seeds both have ([`paired`]: an exact two-sided sign test and an exact
//! paired sign-flip permutation test).

pub mod paired;
pub mod write;

use super::group::{Group, Groups};
use super::stats;
use crate::records::EvalRow;

/// A drop is a fall of more than this fraction of the earlier evaluation's return.
pub const DROP_FRACTION: f64 = 0.3;

/// The window of the run a drop is counted in, by its later evaluation's env step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Window {
    All,
    SecondHalf,
    LastQuarter,
}

impl Window {
    /// Whether an evaluation at `env_step` of a `steps`-long run lies in the window.
    pub fn holds(self, env_step: u64, steps: u64) -> bool {
        match self {
            Window::All => true,
            Window::SecondHalf => 2 * env_step >= steps,
            Window::LastQuarter => 4 * env_step >= 3 * steps,
        }
    }

    /// The first env step of the last quarter.
    pub fn late_from(steps: u64) -> u64 {
        (3 * steps).div_ceil(4)
    }
}

/// One seed's measures.
#[derive(Clone, Debug, PartialEq)]
pub struct SeedMeasures {
    pub seed: u64,
    /// Evaluations in the last quarter.
    pub late_evaluations: usize,
    /// Their return's sample std (NaN for fewer than two).
    pub late_std: f64,
    /// Their mean return.
    pub late_mean: f64,
    /// Drops over the whole run, its second half and its last quarter.
    pub drops: [u64; 3],
    /// (completed, evaluated) episodes of the late evaluations; `None` if an `eval.csv`
    /// predates the `completed` column or no evaluation is late.
    pub late_completed: Option<(u64, u64)>,
}

/// Drops of more than [`DROP_FRACTION`] between consecutive evaluations, in `window`.
pub fn drops(curve: &[EvalRow], steps: u64, window: Window) -> u64 {
    curve
        .windows(2)
        .filter(|w| window.holds(w[1].env_step, steps))
        .filter(|w| {
            w[0].return_mean > 0.0 && w[1].return_mean < (1.0 - DROP_FRACTION) * w[0].return_mean
        })
        .count() as u64
}

/// The evaluations in the last quarter of a `steps`-long run.
pub fn late(curve: &[EvalRow], steps: u64) -> Vec<&EvalRow> {
    curve
        .iter()
        .filter(|p| Window::LastQuarter.holds(p.env_step, steps))
        .collect()
}

impl SeedMeasures {
    pub fn of(seed: u64, curve: &[EvalRow], steps: u64) -> SeedMeasures {
        let late = late(curve, steps);
        let returns: Vec<f64> = late.iter().map(|p| p.return_mean).collect();
        let late_completed = (!late.is_empty())
            .then(|| {
                let completed = late.iter().map(|p| p.completed).sum::<Option<u64>>()?;
                Some((completed, late.iter().map(|p| p.episodes).sum()))
            })
            .flatten();
        SeedMeasures {
            seed,
            late_evaluations: late.len(),
            late_std: stats::std(&returns),
            late_mean: stats::mean(&returns),
            drops: [Window::All, Window::SecondHalf, Window::LastQuarter]
                .map(|w| drops(curve, steps, w)),
            late_completed,
        }
    }
}

/// What is measured, in the tables' order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Measure {
    LateStd,
    StdOverMean,
    DropsAll,
    DropsSecondHalf,
    DropsLastQuarter,
    LateCompletion,
}

impl Measure {
    pub const ALL: [Measure; 6] = [
        Measure::LateStd,
        Measure::StdOverMean,
        Measure::DropsAll,
        Measure::DropsSecondHalf,
        Measure::DropsLastQuarter,
        Measure::LateCompletion,
    ];

    /// A seed's value of the measure; NaN where it is undefined (fewer than two late
    /// evaluations, a late mean return that is not positive, no `completed` column).
    pub fn of(self, s: &SeedMeasures) -> f64 {
        match self {
            Measure::LateStd => s.late_std,
            Measure::StdOverMean if s.late_mean > 0.0 => s.late_std / s.late_mean,
            Measure::StdOverMean => f64::NAN,
            Measure::DropsAll => s.drops[0] as f64,
            Measure::DropsSecondHalf => s.drops[1] as f64,
            Measure::DropsLastQuarter => s.drops[2] as f64,
            Measure::LateCompletion => s
                .late_completed
                .filter(|(_, n)| *n > 0)
                .map_or(f64::NAN, |(c, n)| c as f64 / n as f64),
        }
    }

    /// Completion is the one measure where more is steadier.
    pub fn lower_is_steadier(self) -> bool {
        self != Measure::LateCompletion
    }

    pub fn csv_name(self) -> &'static str {
        match self {
            Measure::LateStd => "late_return_std",
            Measure::StdOverMean => "late_std_over_mean",
            Measure::DropsAll => "drops_all",
            Measure::DropsSecondHalf => "drops_second_half",
            Measure::DropsLastQuarter => "drops_last_quarter",
            Measure::LateCompletion => "late_completion_rate",
        }
    }

    /// Offset of the measure's bootstrap seed.
    fn index(self) -> u64 {
        Measure::ALL.iter().position(|m| *m == self).unwrap_or(0) as u64
    }
}

/// A measure's mean over the seeds where it is defined, with its 95 % bootstrap CI.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    pub seeds: usize,
    pub mean: f64,
    pub ci: (f64, f64),
}

impl Estimate {
    fn of(values: &[f64], seed: u64) -> Estimate {
        let defined: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        Estimate {
            seeds: defined.len(),
            mean: stats::mean(&defined),
            ci: stats::stratified_bootstrap_ci(
                std::slice::from_ref(&defined),
                stats::mean,
                stats::BOOTSTRAP_REPS,
                stats::ALPHA,
                seed,
            ),
        }
    }
}

/// Everything the steadiness section says about one label.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelSteadiness {
    pub label: String,
    pub seeds: Vec<SeedMeasures>,
    /// One per [`Measure::ALL`], in its order.
    pub estimates: Vec<Estimate>,
}

impl LabelSteadiness {
    pub fn estimate(&self, m: Measure) -> &Estimate {
        &self.estimates[m.index() as usize]
    }

    /// Drops summed over seeds, in the window of `m` (a drops measure).
    pub fn total_drops(&self, window: usize) -> u64 {
        self.seeds.iter().map(|s| s.drops[window]).sum()
    }

    /// Late episodes completed and evaluated, summed over the seeds that have both.
    pub fn late_completed(&self) -> Option<(u64, u64)> {
        let all: Vec<(u64, u64)> = self.seeds.iter().filter_map(|s| s.late_completed).collect();
        (!all.is_empty()).then(|| (all.iter().map(|c| c.0).sum(), all.iter().map(|c| c.1).sum()))
    }
}

/// Two labels compared on one measure, seed by seed, on the seeds both have it for.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    pub a: String,
    pub b: String,
    pub measure: Measure,
    pub seeds: usize,
    /// Seeds on which `a` is the steadier, `b` is, and neither.
    pub a_steadier: u64,
    pub b_steadier: u64,
    pub tied: u64,
    /// Mean over those seeds of `a`'s value minus `b`'s.
    pub mean_difference: f64,
    pub sign_test_p: f64,
    pub permutation_p: f64,
}

impl Comparison {
    fn of(a: &LabelSteadiness, b: &LabelSteadiness, measure: Measure) -> Comparison {
        let differences: Vec<f64> = a
            .seeds
            .iter()
            .filter_map(|sa| {
                let sb = b.seeds.iter().find(|sb| sb.seed == sa.seed)?;
                let d = measure.of(sa) - measure.of(sb);
                d.is_finite().then_some(d)
            })
            .collect();
        let better = |d: f64| {
            if measure.lower_is_steadier() {
                d < 0.0
            } else {
                d > 0.0
            }
        };
        let a_steadier = differences.iter().filter(|d| better(**d)).count() as u64;
        let tied = differences.iter().filter(|d| **d == 0.0).count() as u64;
        let b_steadier = differences.len() as u64 - a_steadier - tied;
        Comparison {
            a: a.label.clone(),
            b: b.label.clone(),
            measure,
            seeds: differences.len(),
            a_steadier,
            b_steadier,
            tied,
            mean_difference: stats::mean(&differences),
            sign_test_p: paired::sign_test_p(a_steadier, b_steadier),
            permutation_p: paired::sign_flip_p(&differences),
        }
    }
}

/// One scenario's steadiness: its labels in report order and every pair of them.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioSteadiness {
    pub scenario: String,
    pub labels: Vec<LabelSteadiness>,
    /// Each pair (i < j in `labels`' order) on each measure.
    pub comparisons: Vec<Comparison>,
}

impl ScenarioSteadiness {
    #[cfg(test)]
    pub fn label(&self, label: &str) -> Option<&LabelSteadiness> {
        self.labels.iter().find(|l| l.label == label)
    }

    /// The comparison of `a` and `b` on `m`, in whichever order it was made.
    pub fn comparison(&self, a: &str, b: &str, m: Measure) -> Option<&Comparison> {
        self.comparisons
            .iter()
            .find(|c| c.measure == m && ((c.a == a && c.b == b) || (c.a == b && c.b == a)))
    }
}

/// The bootstrap seed of a label's measure: a hash of the scenario and the label, so it does
/// not change with the other labels a report holds.
fn bootstrap_seed(scenario: &str, label: &str, m: Measure) -> u64 {
    // FNV-1a: fixed across platforms and releases, unlike std's hasher.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in scenario.bytes().chain([b'/']).chain(label.bytes()) {
        h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
    }
    h.wrapping_add(m.index())
}

fn label_steadiness(g: &Group, steps: u64) -> LabelSteadiness {
    let seeds: Vec<SeedMeasures> = g
        .curves
        .iter()
        .map(|(seed, curve)| SeedMeasures::of(*seed, curve, steps))
        .collect();
    let estimates = Measure::ALL
        .iter()
        .map(|m| {
            let values: Vec<f64> = seeds.iter().map(|s| m.of(s)).collect();
            Estimate::of(&values, bootstrap_seed(&g.scenario, &g.label, *m))
        })
        .collect();
    LabelSteadiness {
        label: g.label.clone(),
        seeds,
        estimates,
    }
}

/// Per scenario (in name order), every label's measures and every pair's comparisons;
/// `steps`: the jobs' length, whose quarters and halves the measures use.
pub fn analyse(groups: &Groups, steps: u64) -> Vec<ScenarioSteadiness> {
    let mut out: Vec<ScenarioSteadiness> = Vec::new();
    for g in groups.values() {
        if out.last().is_none_or(|s| s.scenario != g.scenario) {
            out.push(ScenarioSteadiness {
                scenario: g.scenario.clone(),
                labels: Vec::new(),
                comparisons: Vec::new(),
            });
        }
        if let Some(sc) = out.last_mut() {
            sc.labels.push(label_steadiness(g, steps));
        }
    }
    for sc in &mut out {
        for (i, a) in sc.labels.iter().enumerate() {
            for b in &sc.labels[i + 1..] {
                for m in Measure::ALL {
                    sc.comparisons.push(Comparison::of(a, b, m));
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::group::tests::{group_of, point};
    use super::*;

    /// A curve of (env step, return, completed of 20).
    fn curve(points: &[(u64, f64, u64)]) -> Vec<EvalRow> {
        points
            .iter()
            .map(|&(s, r, c)| point(s, r, Some(c)))
            .collect()
    }

    #[test]
    fn drops_count_falls_of_more_than_30_percent_in_their_window() {
        // steps 800: second half from 400, last quarter from 600.
        // 100 -> 60 (a 40 % fall) at 200; 60 -> 50 (17 %) no; 50 -> 80 rise; 80 -> 56 is
        // exactly 30 %, not more; 56 -> 20 at 600; 20 -> 13.9 (30.5 %) at 700.
        let c = curve(&[
            (100, 100.0, 0),
            (200, 60.0, 0),
            (300, 50.0, 0),
            (400, 80.0, 0),
            (500, 56.0, 0),
            (600, 20.0, 0),
            (700, 13.9, 0),
        ]);
        assert_eq!(drops(&c, 800, Window::All), 3);
        assert_eq!(drops(&c, 800, Window::SecondHalf), 2);
        assert_eq!(drops(&c, 800, Window::LastQuarter), 2);
        // From zero or below nothing can fall by a fraction.
        let flat = curve(&[(100, 0.0, 0), (200, -5.0, 0)]);
        assert_eq!(drops(&flat, 800, Window::All), 0);
    }

    #[test]
    fn late_measures_use_the_last_quarter_of_the_run() {
        // steps 400: evaluations at 300 and later are late: 10 and 14 (std √8, mean 12),
        // 18 and 19 of 20 episodes completed. The early 1000 is left out.
        let c = curve(&[
            (100, 1000.0, 0),
            (299, 500.0, 0),
            (300, 10.0, 18),
            (400, 14.0, 19),
        ]);
        let s = SeedMeasures::of(7, &c, 400);
        assert_eq!(s.late_evaluations, 2);
        assert!((s.late_std - 8f64.sqrt()).abs() < 1e-12);
        assert_eq!(s.late_mean, 12.0);
        assert!((Measure::StdOverMean.of(&s) - 8f64.sqrt() / 12.0).abs() < 1e-12);
        assert_eq!(s.late_completed, Some((37, 40)));
        assert_eq!(Measure::LateCompletion.of(&s), 37.0 / 40.0);
        // 1000 -> 500 at 299 and 500 -> 10 at 300: two drops, one of them late.
        assert_eq!(s.drops, [2, 2, 1]);
        // One late evaluation has no std; an old eval.csv no completion.
        let one = SeedMeasures::of(0, &[point(400, 5.0, None)], 400);
        assert!(one.late_std.is_nan() && Measure::StdOverMean.of(&one).is_nan());
        assert_eq!(one.late_completed, None);
        assert!(Measure::LateCompletion.of(&one).is_nan());
    }

    #[test]
    fn pairs_are_compared_seed_by_seed_with_their_p_values() {
        // Late std per seed (steps 400, evaluations at 300 and 400): a's 1, 2, 3, 4, 5 (the
        // returns 100 ± half of it) against b's 2, 3, 4, 5, 6 on the same seeds: a steadier
        // on all five. Completion: a 10 of 20 in each evaluation, b 9 except on seed 4,
        // tied there.
        let series = |stds: [f64; 5], completed: [u64; 5]| {
            stds.iter()
                .zip(completed)
                .map(|(sd, c)| {
                    let half = sd / 2f64.sqrt();
                    curve(&[(300, 100.0 - half, c), (400, 100.0 + half, c)])
                })
                .collect::<Vec<_>>()
        };
        let mut groups = Groups::new();
        let mut a = group_of(series([1.0, 2.0, 3.0, 4.0, 5.0], [10; 5]));
        let mut b = group_of(series([2.0, 3.0, 4.0, 5.0, 6.0], [9, 9, 9, 9, 10]));
        a.label = "a".into();
        b.label = "b".into();
        groups.insert(("ring".into(), "a".into()), a);
        groups.insert(("ring".into(), "b".into()), b);
        let out = analyse(&groups, 400);
        let sc = &out[0];
        let std = sc.comparison("a", "b", Measure::LateStd).unwrap();
        assert_eq!(
            (std.seeds, std.a_steadier, std.b_steadier, std.tied),
            (5, 5, 0, 0)
        );
        assert!((std.mean_difference + 1.0).abs() < 1e-9);
        // 5 of 5: 2 · (1/32); every one of the 32 sign flips but the two all-equal ones
        // has a smaller |mean| than 1: 2/32.
        assert_eq!(std.sign_test_p, 0.0625);
        assert_eq!(std.permutation_p, 0.0625);
        let done = sc.comparison("b", "a", Measure::LateCompletion).unwrap();
        assert_eq!((done.a_steadier, done.b_steadier, done.tied), (4, 0, 1));
        // 4 of 4 untied: 2/16.
        assert_eq!(done.sign_test_p, 0.125);
        let drops = sc.comparison("a", "b", Measure::DropsAll).unwrap();
        // Level on every seed: no untied seed, no sign test; every flip of zeros is as far.
        assert_eq!(drops.tied, 5);
        assert!(drops.sign_test_p.is_nan());
        assert_eq!(drops.permutation_p, 1.0);
        assert_eq!(sc.comparisons.len(), Measure::ALL.len());
        // The mean late std over seeds, 3, with a CI inside the seeds' range.
        let est = sc.label("a").unwrap().estimate(Measure::LateStd);
        assert!((est.mean - 3.0).abs() < 1e-9 && est.seeds == 5);
        assert!(1.0 <= est.ci.0 && est.ci.0 < 3.0 && 3.0 < est.ci.1 && est.ci.1 <= 5.0);
        assert_eq!(sc.label("b").unwrap().late_completed(), Some((46 * 2, 200)));
        // (Debug text: the NaN p-values of level comparisons compare unequal.)
        let again = analyse(&groups, 400);
        assert_eq!(
            format!("{again:?}"),
            format!("{out:?}"),
            "the same inputs, the same draws"
        );
    }
}
