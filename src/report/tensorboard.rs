//! The report's curves in the run's TensorBoard tree, beside its jobs' live events, so that a
//! report and the live view agree: for each label (an algorithm or a variant) a run
//! `tb/LABEL/report` (`tb/SCENARIO/LABEL/report` when the run has several scenarios) whose
//! `eval/return_mean` and `eval/lateral_error_mean_m` are the curves `curves.png` draws
//! (across seeds, at each evaluation index, at the seeds' mean env step), in the same charts
//! as each seed's, with the 95 % CI bounds as `.../ci_low` and `.../ci_high`. Written only
//! when the run writes TensorBoard events (`run.tensorboard`); each report replaces the last
//! one's file (see [`tb::replace_files`]).

use super::analysis::{Curve, ScenarioStats};
use crate::run::job::tensorboard as tb;
use crate::run::plan::Plan;
use anyhow::Result;
use std::path::Path;

/// The curves of `stats` into the TensorBoard tree of the run in `dir`.
pub fn write(dir: &Path, plan: &Plan, stats: &[ScenarioStats]) -> Result<()> {
    if !plan.harness.tensorboard {
        return Ok(());
    }
    for sc in stats {
        let prefix = if plan.scenarios.len() > 1 {
            format!("{}/", sc.name)
        } else {
            String::new()
        };
        for algo in &sc.algos {
            let run = dir
                .join(tb::TREE)
                .join(format!("{prefix}{}", algo.label))
                .join("report");
            let old = tb::event_files(&run)?;
            let bytes = events(&algo.return_curve, &algo.lateral_curve);
            tb::replace_files(&run, &old, &bytes)?;
        }
    }
    Ok(())
}

/// A label's curves as the bytes of an event file: one event per evaluation index and curve.
fn events(returns: &Curve, lateral: &Curve) -> Vec<u8> {
    let mut out = tb::header();
    for (tag, curve) in [
        ("eval/return_mean", returns),
        ("eval/lateral_error_mean_m", lateral),
    ] {
        for &(x, centre, lo, hi) in curve {
            let values = [
                (tag.to_string(), centre as f32),
                (format!("{tag}/ci_low"), lo as f32),
                (format!("{tag}/ci_high"), hi as f32),
            ];
            out.extend(tb::record(&tb::scalars(x.round() as u64, &values)));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::job::tensorboard::proto;

    /// The curve's points come back at their (rounded) mean env steps, centre and bounds.
    #[test]
    fn a_curve_becomes_one_event_per_point_with_its_bounds() {
        let curve = vec![(100.4, 1.0, 0.5, 1.5), (200.6, 2.0, 1.0, 3.0)];
        let bytes = events(&curve, &curve);
        let summaries: Vec<(i64, Vec<(String, f32)>)> = tb::events(&bytes)
            .into_iter()
            .filter_map(|(e, _)| match e.what {
                Some(proto::What::Summary(s)) => Some((
                    e.step,
                    s.value
                        .into_iter()
                        .map(|v| match v.kind {
                            Some(proto::Kind::SimpleValue(x)) => (v.tag, x),
                            _ => panic!("not a scalar"),
                        })
                        .collect(),
                )),
                _ => None,
            })
            .collect();
        assert_eq!(summaries.len(), 4);
        assert_eq!(summaries[1].0, 201);
        assert_eq!(
            summaries[1].1,
            [
                ("eval/return_mean".to_string(), 2.0),
                ("eval/return_mean/ci_low".into(), 1.0),
                ("eval/return_mean/ci_high".into(), 3.0)
            ]
        );
        assert_eq!(summaries[2].1[0].0, "eval/lateral_error_mean_m");
    }
}
