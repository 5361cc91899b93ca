//! The order in which the pool starts a run's jobs: longest first, as a short calibration of
//! each algorithm here estimates them ([`estimate`]). Started in plan order, a run of LVM,
//! Dreamer and SLAC ends with SLAC's longer jobs, the last of them alone while the other
//! workers idle; longest first, the jobs left at the end are the short ones. Results do not
//! depend on the order: each job is a process of its own with its own seed.

use crate::run::job::estimate::{self, human};
use crate::run::plan::Plan;
use std::collections::BTreeMap;

/// `pending` in the order the pool should start them. Plan order where the order cannot
/// matter (no more jobs than workers, or one label only) or the timing fails (said).
pub fn longest_first(plan: &Plan, pending: &[usize], workers: usize) -> Vec<usize> {
    let labels: Vec<String> = pending.iter().map(|&i| plan.jobs[i].label()).collect();
    let distinct = labels
        .iter()
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    if workers < 2 || pending.len() <= workers || distinct < 2 {
        return pending.to_vec();
    }
    log::info!("timing each algorithm here, to start the longest jobs first...");
    let calibration = match estimate::calibrate(plan, workers) {
        Ok(c) => c,
        Err(e) => {
            log::warn!("the jobs start in plan order: timing them failed ({e:#})");
            return pending.to_vec();
        }
    };
    let secs: Vec<f64> = pending
        .iter()
        .map(|&i| estimate::estimate_job_seconds(plan, &plan.jobs[i], &calibration).unwrap_or(0.0))
        .collect();
    let mut each: BTreeMap<&str, f64> = BTreeMap::new();
    for (label, s) in labels.iter().zip(&secs) {
        each.entry(label).or_insert(*s);
    }
    let mut said: Vec<(&str, f64)> = each.into_iter().collect();
    said.sort_by(|a, b| b.1.total_cmp(&a.1));
    let said: Vec<String> = said
        .iter()
        .map(|(label, s)| format!("{label} ~{}", human(*s)))
        .collect();
    log::info!("longest jobs first: {}", said.join(", "));
    by_length(pending, &secs)
}

/// `jobs` by `secs`, longest first; jobs of equal length keep their order.
pub fn by_length(jobs: &[usize], secs: &[f64]) -> Vec<usize> {
    let mut at: Vec<usize> = (0..jobs.len()).collect();
    at.sort_by(|&a, &b| secs[b].total_cmp(&secs[a]));
    at.into_iter().map(|k| jobs[k]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn longest_first_keeps_the_order_of_equals_and_shortens_the_run() {
        let jobs = [0, 1, 2, 3, 4];
        let secs = [15.0, 15.0, 23.0, 12.0, 23.0];
        assert_eq!(by_length(&jobs, &secs), [2, 4, 0, 1, 3]);
        // The reference run's shape, on two workers: 5 × 15, 5 × 12, 5 × 23 minutes.
        let plan_order: Vec<f64> = [15.0; 5]
            .into_iter()
            .chain([12.0; 5])
            .chain([23.0; 5])
            .collect();
        let idx: Vec<usize> = (0..15).collect();
        let sorted: Vec<f64> = by_length(&idx, &plan_order)
            .into_iter()
            .map(|i| plan_order[i])
            .collect();
        let (before, after) = (
            estimate::makespan(&plan_order, 2),
            estimate::makespan(&sorted, 2),
        );
        assert!(after < before, "{after} against {before}");
        assert!(
            after - 250.0 / 2.0 <= 12.0,
            "{after}: more than the shortest job over the mean"
        );
    }
}
