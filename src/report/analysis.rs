//! Stage 3, statistics: per scenario and algorithm, across seeds, everything `summary.*`
//! and the plots show, computed once. Every bootstrap draws from its own fixed seed (see
//! [`seeds`]), so a report is reproducible bit for bit.

use super::group::{Group, Groups};
use super::reference::{Reference, ReferencePolicy};
use super::stats::{self, Summary};
use crate::records::EvalRow;
use agents::config::Algo;

/// The bootstrap seed of a statistic: `PER_SCENARIO · scenario index + PER_ALGORITHM ·
/// algorithm index (within its scenario) + the statistic's offset`; a curve's k-th point
/// adds k, and a mean's CI is drawn from `seed ^ stats::MEAN_CI_SEED_XOR`.
pub mod seeds {
    pub const PER_SCENARIO: u64 = 1000;
    pub const PER_ALGORITHM: u64 = 10;
    pub const FINAL_RETURN: u64 = 0;
    pub const FINAL_LATERAL: u64 = 5;
    pub const RETURN_CURVE: u64 = 0;
    pub const LATERAL_CURVE: u64 = 7;
}

/// The paper's Table II: mean lateral position error over 20 random tests (m).
pub const PAPER_TABLE_II: [(Algo, f64); 3] = [
    (Algo::Lvm, 0.196),
    (Algo::Dreamer, 0.316),
    (Algo::Slac, 0.872),
];

/// A curve over evaluation indices: (x, mean, CI low, CI high).
pub type Curve = Vec<(f64, f64, f64, f64)>;

/// Everything the report says about one (scenario, label: an algorithm or a variant).
#[derive(Clone, Debug, PartialEq)]
pub struct AlgoStats {
    /// What the tables and legends show: the algorithm's name, or the variant's.
    pub label: String,
    pub algo: Algo,
    pub seeds: usize,
    pub final_return: Summary,
    pub final_lateral: Summary,
    /// Seeds whose evaluation return reached the threshold, and the median env step at
    /// which they first did (`None` when none did).
    pub reached: usize,
    pub median_steps: Option<f64>,
    pub worst_completed: Option<(u64, u64)>,
    pub mean_final_speed: f64,
    /// (seed, its final evaluation).
    pub finals: Vec<(u64, EvalRow)>,
    /// Each seed's late std of its evaluation return (the steadiness section's: over the
    /// last quarter), and the throughput means over seeds.
    pub late_std: Vec<f64>,
    pub env_steps_per_s: f64,
    pub updates_per_s: f64,
    pub wall_h: f64,
    /// (x, mean, CI low, CI high) per evaluation index.
    pub return_curve: Curve,
    pub lateral_curve: Curve,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioStats {
    pub name: String,
    pub id: String,
    pub threshold: f64,
    pub algos: Vec<AlgoStats>,
    pub references: Vec<Reference>,
}

impl ScenarioStats {
    /// The IQM of the final lateral error of `algo` as `--algo` ran it (never one of its
    /// variants), if it ran here.
    pub fn lateral_iqm(&self, algo: Algo) -> Option<f64> {
        self.algos
            .iter()
            .find(|a| a.algo == algo && a.label == algo.to_string())
            .map(|a| a.final_lateral.iqm)
    }
}

/// One scenario of the run: its name, id and reference figures.
pub struct ScenarioInput<'a> {
    pub name: &'a str,
    pub id: &'a str,
    pub references: Vec<Reference>,
}

/// Statistics of every scenario (all of the plan's, in name order, so a scenario whose jobs
/// have no evaluations yet still shows its references). `threshold`: the return for "steps
/// to threshold" (default: 90 % of the lane-follow controller's mean return); `steps`: the
/// jobs' length, whose last quarter the late std covers.
pub fn analyse(
    groups: &Groups,
    scenarios: Vec<ScenarioInput>,
    threshold: Option<f64>,
    steps: u64,
) -> Vec<ScenarioStats> {
    scenarios
        .into_iter()
        .enumerate()
        .map(|(si, sc)| {
            let lane = sc
                .references
                .iter()
                .find(|r| r.policy == ReferencePolicy::LaneFollow)
                .map_or(f64::NAN, |r| r.return_mean);
            let threshold = threshold.unwrap_or(0.9 * lane);
            let algos = groups
                .values()
                .filter(|g| g.scenario == sc.name)
                .enumerate()
                .map(|(gi, g)| {
                    let seed = seeds::PER_SCENARIO * si as u64 + seeds::PER_ALGORITHM * gi as u64;
                    algo_stats(g, threshold, steps, seed)
                })
                .collect();
            ScenarioStats {
                name: sc.name.to_string(),
                id: sc.id.to_string(),
                threshold,
                algos,
                references: sc.references,
            }
        })
        .collect()
}

fn algo_stats(g: &Group, threshold: f64, steps: u64, seed: u64) -> AlgoStats {
    let reached: Vec<f64> = g
        .steps_to(threshold)
        .into_iter()
        .flatten()
        .map(|s| s as f64)
        .collect();
    let median_steps = (!reached.is_empty()).then(|| {
        let mut s = reached.clone();
        s.sort_by(f64::total_cmp);
        stats::quantile(&s, 0.5)
    });
    let per = |f: fn(&super::load::Throughput) -> f64| {
        stats::mean(&g.throughput.iter().map(f).collect::<Vec<_>>())
    };
    AlgoStats {
        label: g.label.clone(),
        algo: g.algo,
        seeds: g.curves.len(),
        final_return: stats::summarise(&[g.finals(|p| p.return_mean)], seed + seeds::FINAL_RETURN),
        final_lateral: stats::summarise(
            &[g.finals(|p| p.lateral_error_mean_m)],
            seed + seeds::FINAL_LATERAL,
        ),
        reached: reached.len(),
        median_steps,
        worst_completed: g.worst_final_completed(),
        mean_final_speed: stats::mean(&g.final_speeds()),
        finals: g
            .curves
            .iter()
            .filter_map(|(s, c)| c.last().map(|p| (*s, p.clone())))
            .collect(),
        late_std: g
            .curves
            .iter()
            .map(|(seed, c)| super::steadiness::SeedMeasures::of(*seed, c, steps).late_std)
            .collect(),
        env_steps_per_s: per(|t| t.env_steps as f64 / t.wall_s),
        updates_per_s: per(|t| t.updates as f64 / t.wall_s),
        wall_h: per(|t| t.wall_s / 3600.0),
        return_curve: g.curve(|p| p.return_mean, seed + seeds::RETURN_CURVE),
        lateral_curve: g.curve(|p| p.lateral_error_mean_m, seed + seeds::LATERAL_CURVE),
    }
}

#[cfg(test)]
mod tests {
    use super::super::group::tests::{group_of, point};
    use super::super::load::Throughput;
    use super::*;

    fn reference(policy: ReferencePolicy, return_mean: f64) -> Reference {
        Reference {
            policy,
            return_mean,
            return_std: 0.0,
            lateral_mean_m: 0.1,
            lateral_std_m: 0.0,
        }
    }

    #[test]
    fn statistics_match_hand_computed_values() {
        // Final returns 4, 100, 1, 3, 2 at env steps 100 + 100·seed.
        let finals = [4.0, 100.0, 1.0, 3.0, 2.0];
        let mut g = group_of(
            finals
                .iter()
                .enumerate()
                .map(|(s, r)| {
                    vec![
                        point(100, 0.0, Some(1)),
                        point(100 + 100 * s as u64, *r, Some(s as u64 + 2)),
                    ]
                })
                .collect(),
        );
        g.throughput = vec![
            Throughput {
                env_steps: 100,
                updates: 10,
                wall_s: 10.0,
            },
            Throughput {
                env_steps: 300,
                updates: 10,
                wall_s: 10.0,
            },
        ];
        let mut groups = Groups::new();
        groups.insert(("ring".into(), "lvm".into()), g);
        let refs = vec![
            reference(ReferencePolicy::LaneFollow, 5.0),
            reference(ReferencePolicy::Random, -1.0),
        ];
        let out = analyse(
            &groups,
            vec![ScenarioInput {
                name: "ring",
                id: "ring-v1",
                references: refs,
            }],
            None,
            600,
        );
        let sc = &out[0];
        // 90 % of the lane-follow controller's 5.
        assert_eq!(sc.threshold, 4.5);
        let a = &sc.algos[0];
        assert_eq!(a.seeds, 5);
        assert_eq!(a.final_return.mean, 22.0);
        assert_eq!(a.final_return.iqm, 3.0);
        // Only the seed ending at 100 reaches 4.5, at env step 200.
        assert_eq!((a.reached, a.median_steps), (1, Some(200.0)));
        assert_eq!(a.worst_completed, Some((2, 20)));
        assert_eq!(a.env_steps_per_s, 20.0);
        assert_eq!(a.updates_per_s, 1.0);
        assert_eq!(sc.lateral_iqm(Algo::Lvm), Some(0.0));
        assert_eq!(sc.lateral_iqm(Algo::Slac), None);
        // A variant of SLAC is not SLAC: Table II leaves it out.
        let mut with_variant = sc.clone();
        with_variant.algos[0].label = "slac-x".into();
        with_variant.algos[0].algo = Algo::Slac;
        assert_eq!(with_variant.lateral_iqm(Algo::Slac), None);
        assert_eq!(
            sc.references
                .iter()
                .find(|r| r.policy == ReferencePolicy::Random)
                .map(|r| r.return_mean),
            Some(-1.0)
        );
        // The same inputs give the same bootstrap draws.
        let again = analyse(
            &groups,
            vec![ScenarioInput {
                name: "ring",
                id: "ring-v1",
                references: sc.references.clone(),
            }],
            None,
            600,
        );
        // (Debug text: the NaNs of seeds without late evaluations compare unequal.)
        assert_eq!(format!("{again:?}"), format!("{out:?}"));
    }
}
