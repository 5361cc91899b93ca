//! Stage 2, group: the loaded jobs gathered per (scenario, label: an algorithm, or a
//! `--variant` of one, kept apart from it), each seed's evaluation curve kept, and what each
//! group can say about its seeds.

use super::load::{JobData, Throughput};
use super::stats;
use crate::records::EvalRow;
use agents::config::Algo;
use std::collections::BTreeMap;

/// The runs of one (scenario, label): each seed's evaluation curve.
#[derive(Clone, Debug, PartialEq)]
pub struct Group {
    pub scenario: String,
    /// The algorithm's name, or the variant's ([`crate::run::plan::Job::label`]).
    pub label: String,
    pub algo: Algo,
    /// (seed, its `eval.csv` rows), in plan order.
    pub curves: Vec<(u64, Vec<EvalRow>)>,
    pub throughput: Vec<Throughput>,
}

/// Groups keyed by (scenario, label), so they sort by scenario, then label.
pub type Groups = BTreeMap<(String, String), Group>;

pub fn group(jobs: &[JobData]) -> Groups {
    let mut groups = Groups::new();
    for j in jobs {
        let g = groups
            .entry((j.job.scenario.clone(), j.job.label()))
            .or_insert_with(|| Group {
                scenario: j.job.scenario.clone(),
                label: j.job.label(),
                algo: j.job.algo,
                curves: Vec::new(),
                throughput: Vec::new(),
            });
        g.curves.push((j.job.seed, j.evals.clone()));
        g.throughput.extend(j.throughput.clone());
    }
    groups
}

impl Group {
    /// Each seed's final mean speed (empty for an `eval.csv` older than the column).
    pub fn final_speeds(&self) -> Vec<f64> {
        self.curves
            .iter()
            .filter_map(|(_, c)| c.last().and_then(|p| p.speed_mean_mps))
            .collect()
    }

    /// The fewest completed episodes in any seed's final evaluation, and the episodes
    /// evaluated (`None` if an `eval.csv` predates the column).
    pub fn worst_final_completed(&self) -> Option<(u64, u64)> {
        let finals: Vec<&EvalRow> = self.curves.iter().filter_map(|(_, c)| c.last()).collect();
        let worst = finals
            .iter()
            .map(|p| p.completed)
            .collect::<Option<Vec<u64>>>()?
            .into_iter()
            .min()?;
        Some((worst, finals.iter().map(|p| p.episodes).max()?))
    }

    /// `f` of each seed's final evaluation.
    pub fn finals(&self, f: fn(&EvalRow) -> f64) -> Vec<f64> {
        self.curves
            .iter()
            .filter_map(|(_, c)| c.last().map(f))
            .collect()
    }

    /// Env steps at which each seed's evaluation return first reached `threshold`.
    pub fn steps_to(&self, threshold: f64) -> Vec<Option<u64>> {
        self.curves
            .iter()
            .map(|(_, c)| {
                c.iter()
                    .find(|p| p.return_mean >= threshold)
                    .map(|p| p.env_step)
            })
            .collect()
    }

    /// Mean over seeds at each evaluation index (seeds evaluate at the first episode end after
    /// each multiple of `eval_every`, so the k-th points are comparable), with a 95 % CI from
    /// [`stats::CURVE_BOOTSTRAP_REPS`] resamples seeded `seed + k`: (x, mean, CI low, CI high).
    pub fn curve(&self, f: fn(&EvalRow) -> f64, seed: u64) -> Vec<(f64, f64, f64, f64)> {
        let n = self.curves.iter().map(|(_, c)| c.len()).min().unwrap_or(0);
        (0..n)
            .map(|k| {
                let ys: Vec<f64> = self.curves.iter().map(|(_, c)| f(&c[k])).collect();
                let xs: Vec<f64> = self
                    .curves
                    .iter()
                    .map(|(_, c)| c[k].env_step as f64)
                    .collect();
                let (lo, hi) = stats::stratified_bootstrap_ci(
                    std::slice::from_ref(&ys),
                    stats::mean,
                    stats::CURVE_BOOTSTRAP_REPS,
                    stats::ALPHA,
                    seed + k as u64,
                );
                (stats::mean(&xs), stats::mean(&ys), lo, hi)
            })
            .collect()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::run::plan::Job;

    pub fn point(env_step: u64, return_mean: f64, completed: Option<u64>) -> EvalRow {
        EvalRow {
            env_step,
            episodes: 20,
            return_mean,
            return_std: 0.0,
            lateral_error_mean_m: 0.0,
            lateral_error_std_m: 0.0,
            completed,
            speed_mean_mps: None,
            stalled: None,
        }
    }

    pub fn group_of(curves: Vec<Vec<EvalRow>>) -> Group {
        Group {
            scenario: "ring".into(),
            label: "lvm".into(),
            algo: Algo::Lvm,
            curves: curves
                .into_iter()
                .enumerate()
                .map(|(s, c)| (s as u64, c))
                .collect(),
            throughput: Vec::new(),
        }
    }

    #[test]
    fn jobs_gather_per_scenario_and_algorithm_in_seed_order() {
        let data = |algo, variant: Option<&str>, scenario: &str, seed, r| JobData {
            job: Job {
                dir: format!("{scenario}/{algo}/seed-{seed}"),
                algo,
                variant: variant.map(str::to_string),
                seed,
                scenario: scenario.into(),
            },
            evals: vec![point(100, r, None)],
            throughput: None,
        };
        let groups = group(&[
            data(Algo::Slac, None, "ring", 0, 1.0),
            data(Algo::Lvm, None, "ring", 1, 2.0),
            data(Algo::Lvm, None, "oval", 0, 3.0),
            data(Algo::Lvm, None, "ring", 0, 4.0),
            data(Algo::Lvm, Some("lvm-k1"), "ring", 0, 5.0),
        ]);
        let keys: Vec<(&str, &str)> = groups
            .keys()
            .map(|(s, a)| (s.as_str(), a.as_str()))
            .collect();
        assert_eq!(
            keys,
            [
                ("oval", "lvm"),
                ("ring", "lvm"),
                ("ring", "lvm-k1"),
                ("ring", "slac")
            ]
        );
        let variant = &groups[&("ring".to_string(), "lvm-k1".to_string())];
        assert_eq!(
            (variant.algo, variant.label.as_str()),
            (Algo::Lvm, "lvm-k1")
        );
        assert_eq!(
            variant.finals(|p| p.return_mean),
            [5.0],
            "not mixed into lvm"
        );
        let ring_lvm = &groups[&("ring".to_string(), "lvm".to_string())];
        let seeds: Vec<u64> = ring_lvm.curves.iter().map(|(s, _)| *s).collect();
        assert_eq!(seeds, [1, 0], "plan order is kept");
        assert_eq!(ring_lvm.finals(|p| p.return_mean), [2.0, 4.0]);
    }

    #[test]
    fn worst_completed_is_the_minimum_over_seeds_final_evaluations() {
        let g = group_of(vec![
            vec![point(100, 0.0, Some(0)), point(200, 0.0, Some(20))],
            vec![point(100, 0.0, Some(20)), point(200, 0.0, Some(17))],
        ]);
        assert_eq!(g.worst_final_completed(), Some((17, 20)));
        let old = group_of(vec![vec![point(100, 0.0, None)]]);
        assert_eq!(old.worst_final_completed(), None);
    }

    #[test]
    fn steps_to_threshold_and_curve_points_follow_the_evaluations() {
        let g = group_of(vec![
            vec![point(100, 1.0, None), point(200, 5.0, None)],
            vec![point(110, 3.0, None), point(210, 3.0, None)],
        ]);
        assert_eq!(g.steps_to(2.0), [Some(200), Some(110)]);
        assert_eq!(g.steps_to(9.0), [None, None]);
        let c = g.curve(|p| p.return_mean, 0);
        assert_eq!(c.len(), 2);
        assert_eq!((c[0].0, c[0].1), (105.0, 2.0));
        assert_eq!((c[1].0, c[1].1), (205.0, 4.0));
        // Resamples of the two seeds' 5 and 3 have means 3, 4 or 5: the band spans them.
        assert_eq!((c[1].2, c[1].3), (3.0, 5.0));
    }
}
