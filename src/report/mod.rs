//! `bench report DIR`: per algorithm (and scenario), across seeds, the final evaluation's
//! return and lateral error (mean, std, IQM, 95 % stratified bootstrap CIs), steps to reach
//! a return threshold, the reference policies, and the paper's Table II beside ours;
//! `summary.csv`, `summary.md`, `curves.png`, `curves.svg`.

mod adapters;
mod load;
mod plot;
mod reference;
pub mod stats;

use crate::run::plan::RunFile;
use agents::config::Algo;
use anyhow::{bail, Context, Result};
use load::EvalPoint;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// A `bench run` output directory.
    pub dir: PathBuf,
    /// Return threshold for "steps to threshold" (default: 90 % of the lane-follow
    /// controller's mean evaluation return on the scenario).
    #[arg(long)]
    pub threshold: Option<f64>,
}

/// The paper's Table II: mean lateral position error over 20 random tests (m).
const PAPER_TABLE_II: [(Algo, f64); 3] = [
    (Algo::Lvm, 0.196),
    (Algo::Dreamer, 0.316),
    (Algo::Slac, 0.872),
];

/// The runs of one (scenario, algorithm): each seed's evaluation curve.
struct Group {
    scenario: String,
    algo: Algo,
    curves: Vec<(u64, Vec<EvalPoint>)>,
    throughput: Vec<load::Throughput>,
}

impl Group {
    /// Each seed's final mean speed (empty for an `eval.csv` older than the column).
    fn final_speeds(&self) -> Vec<f64> {
        self.curves
            .iter()
            .filter_map(|(_, c)| c.last().and_then(|p| p.speed_mean_mps))
            .collect()
    }

    /// Each seed's standard deviation (ddof 1) of its evaluation return over the evaluations
    /// at or after two thirds of `steps`: how steady the learned policy is late in training.
    fn late_return_std(&self, steps: u64) -> Vec<f64> {
        self.curves
            .iter()
            .map(|(_, c)| {
                let late: Vec<f64> = c
                    .iter()
                    .filter(|p| 3 * p.env_step >= 2 * steps)
                    .map(|p| p.return_mean)
                    .collect();
                stats::std(&late)
            })
            .collect()
    }

    /// The fewest completed episodes in any seed's final evaluation, and the episodes
    /// evaluated (`None` if an `eval.csv` predates the column).
    fn worst_final_completed(&self) -> Option<(u64, u64)> {
        let finals: Vec<&EvalPoint> = self.curves.iter().filter_map(|(_, c)| c.last()).collect();
        let worst = finals
            .iter()
            .map(|p| p.completed)
            .collect::<Option<Vec<u64>>>()?
            .into_iter()
            .min()?;
        Some((worst, finals.iter().map(|p| p.episodes).max()?))
    }

    fn finals(&self, f: fn(&EvalPoint) -> f64) -> Vec<f64> {
        self.curves
            .iter()
            .filter_map(|(_, c)| c.last().map(f))
            .collect()
    }

    /// Env steps at which each seed's evaluation return first reached `threshold`.
    fn steps_to(&self, threshold: f64) -> Vec<Option<u64>> {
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
    /// each multiple of `eval_every`, so the k-th points are comparable), with a 95 % CI.
    fn curve(&self, f: fn(&EvalPoint) -> f64, seed: u64) -> Vec<(f64, f64, f64, f64)> {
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
                    2_000,
                    0.05,
                    seed + k as u64,
                );
                (stats::mean(&xs), stats::mean(&ys), lo, hi)
            })
            .collect()
    }
}

/// One row per seed: its final evaluation, so that a target every seed must meet can be read
/// off without opening the CSVs.
fn write_per_seed_finals<'a>(
    md: &mut String,
    groups: impl Iterator<Item = &'a Group>,
) -> std::fmt::Result {
    writeln!(md, "\nEach seed's final evaluation:\n")?;
    writeln!(
        md,
        "| algorithm | seed | env step | return | lateral error (m) | episodes completed | of the rest, stalled | speed (m/s) |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|")?;
    for g in groups {
        for (seed, curve) in &g.curves {
            let Some(p) = curve.last() else { continue };
            writeln!(
                md,
                "| {} | {seed} | {} | {} | {} | {} | {} | {} |",
                g.algo,
                p.env_step,
                fmt(p.return_mean, 1),
                fmt(p.lateral_error_mean_m, 3),
                p.completed
                    .map_or("–".into(), |c| format!("{c}/{}", p.episodes)),
                p.stalled.map_or("–".into(), |c| c.to_string()),
                p.speed_mean_mps.map_or("–".into(), |v| fmt(v, 2)),
            )?;
        }
    }
    Ok(())
}

fn fmt(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "–".into()
    }
}

pub fn run(args: ReportArgs) -> Result<()> {
    let dir = &args.dir;
    let file = RunFile::read(dir)?;
    let plan = &file.plan;
    let mut groups: BTreeMap<(String, String), Group> = BTreeMap::new();
    let mut missing = Vec::new();
    for job in &plan.jobs {
        let path = dir.join(&job.dir).join("eval.csv");
        if !path.is_file() {
            missing.push(job.dir.clone());
            continue;
        }
        let points = load::eval_points(&path)?;
        if points.is_empty() {
            missing.push(job.dir.clone());
            continue;
        }
        let throughput = load::throughput(&dir.join(&job.dir))?;
        let group = groups
            .entry((job.scenario.clone(), job.algo.to_string()))
            .or_insert_with(|| Group {
                scenario: job.scenario.clone(),
                algo: job.algo,
                curves: Vec::new(),
                throughput: Vec::new(),
            });
        group.curves.push((job.seed, points));
        group.throughput.extend(throughput);
    }
    if groups.is_empty() {
        bail!(
            "{}: no job has evaluations yet (no eval.csv rows)",
            dir.display()
        );
    }
    if !missing.is_empty() {
        log::warn!("no evaluations yet for: {}", missing.join(", "));
    }

    let mut references = BTreeMap::new();
    for (name, entry) in &plan.scenarios {
        let sc = sim::Scenario::from_toml(&entry.text, &entry.source)
            .with_context(|| format!("scenario `{name}` in run.toml"))?;
        references.insert(
            name.clone(),
            reference::references(&sc, plan.harness.eval_episodes)?,
        );
    }

    let mut csv = String::from(
        "scenario,algo,metric,seeds,mean,std,iqm,iqm_ci_low,iqm_ci_high,mean_ci_low,mean_ci_high,\
         threshold,seeds_reaching_threshold,median_steps_to_threshold\n",
    );
    let mut md = String::new();
    let p = &plan.harness;
    writeln!(md, "# Benchmark summary: {}\n", dir.display())?;
    if let Some(warning) = adapters::adapter_warning(dir, &file) {
        log::warn!("{warning}");
        writeln!(md, "**Warning:** {warning}.\n")?;
    }
    writeln!(
        md,
        "**Evaluation protocol.** Every {} env steps (at the first episode end after each \
         multiple) and at the end of training, {} episodes with fixed evaluation seeds \
         (the scenario's `[seeds] eval_seeds`, which its validation keeps disjoint from `train_seeds`), exploration noise off, action repeat {}; \
         an evaluation point is the mean over its episodes of the return and of the mean \
         absolute lateral error. Below, *final* is each seed's last evaluation (at {} env \
         steps); statistics are across seeds: mean, sample std, IQM (25 % trimmed mean) and \
         95 % percentile CIs from a stratified bootstrap ({} resamples, strata = scenarios), \
         as rliable. Preset `{}`; see `run.toml` for every setting.\n",
        p.eval_every,
        p.eval_episodes,
        p.action_repeat,
        p.steps,
        stats::BOOTSTRAP_REPS,
        plan.preset,
    )?;

    let mut lateral_iqm: BTreeMap<(String, String), f64> = BTreeMap::new();
    let mut panels_by_scenario: BTreeMap<String, (Vec<plot::Series>, Vec<plot::Series>)> =
        BTreeMap::new();
    for (si, (name, refs)) in references.iter().enumerate() {
        let lane = &refs[0];
        let threshold = args.threshold.unwrap_or(0.9 * lane.return_mean);
        writeln!(md, "## Scenario `{name}` ({})\n", plan.scenarios[name].id)?;
        writeln!(
            md,
            "| algorithm | seeds | final return: mean ± std | IQM [95 % CI] | final lateral error (m): mean ± std | IQM [95 % CI] | final episodes completed, worst seed | final speed (m/s): mean | steps to return ≥ {} |",
            fmt(threshold, 1)
        )?;
        writeln!(md, "|---|---|---|---|---|---|---|---|---|")?;
        for (gi, g) in groups.values().filter(|g| &g.scenario == name).enumerate() {
            let seed = 1000 * si as u64 + 10 * gi as u64;
            let ret = stats::summarise(&[g.finals(|p| p.return_mean)], seed);
            let lat = stats::summarise(&[g.finals(|p| p.lateral_error_mean_m)], seed + 5);
            lateral_iqm.insert((name.clone(), g.algo.to_string()), lat.iqm);
            let reached: Vec<f64> = g
                .steps_to(threshold)
                .into_iter()
                .flatten()
                .map(|s| s as f64)
                .collect();
            let median_steps = if reached.is_empty() {
                f64::NAN
            } else {
                let mut s = reached.clone();
                s.sort_by(f64::total_cmp);
                stats::quantile(&s, 0.5)
            };
            for (metric, s) in [("final_return", &ret), ("final_lateral_error_m", &lat)] {
                writeln!(
                    csv,
                    "{name},{},{metric},{},{},{},{},{},{},{},{},{},{},{}",
                    g.algo,
                    s.n,
                    s.mean,
                    s.std,
                    s.iqm,
                    s.iqm_ci.0,
                    s.iqm_ci.1,
                    s.mean_ci.0,
                    s.mean_ci.1,
                    threshold,
                    reached.len(),
                    if median_steps.is_finite() {
                        median_steps.to_string()
                    } else {
                        String::new()
                    },
                )?;
            }
            let steps_text = if reached.is_empty() {
                format!("not reached (0/{})", g.curves.len())
            } else {
                format!(
                    "median {} ({}/{} seeds)",
                    fmt(median_steps, 0),
                    reached.len(),
                    g.curves.len()
                )
            };
            let completed = g
                .worst_final_completed()
                .map_or("–".into(), |(c, n)| format!("{c}/{n}"));
            writeln!(
                md,
                "| {} | {} | {} ± {} | {} [{}, {}] | {} ± {} | {} [{}, {}] | {} | {} | {} |",
                g.algo,
                ret.n,
                fmt(ret.mean, 1),
                fmt(ret.std, 1),
                fmt(ret.iqm, 1),
                fmt(ret.iqm_ci.0, 1),
                fmt(ret.iqm_ci.1, 1),
                fmt(lat.mean, 3),
                fmt(lat.std, 3),
                fmt(lat.iqm, 3),
                fmt(lat.iqm_ci.0, 3),
                fmt(lat.iqm_ci.1, 3),
                completed,
                fmt(stats::mean(&g.final_speeds()), 2),
                steps_text
            )?;
            let entry = panels_by_scenario.entry(name.clone()).or_default();
            entry.0.push(plot::Series {
                label: g.algo.to_string(),
                points: g.curve(|p| p.return_mean, seed),
            });
            entry.1.push(plot::Series {
                label: g.algo.to_string(),
                points: g.curve(|p| p.lateral_error_mean_m, seed + 7),
            });
        }
        write_per_seed_finals(&mut md, groups.values().filter(|g| &g.scenario == name))?;
        writeln!(
            md,
            "\nReference policies on ground truth, same seeds and episodes:\n"
        )?;
        writeln!(
            md,
            "| reference | return: mean ± std | lateral error (m): mean ± std |"
        )?;
        writeln!(md, "|---|---|---|")?;
        for r in refs {
            writeln!(
                md,
                "| {} | {} ± {} | {} ± {} |",
                r.name,
                fmt(r.return_mean, 1),
                fmt(r.return_std, 1),
                fmt(r.lateral_mean_m, 3),
                fmt(r.lateral_std_m, 3)
            )?;
            for (metric, m, s) in [
                ("final_return", r.return_mean, r.return_std),
                ("final_lateral_error_m", r.lateral_mean_m, r.lateral_std_m),
            ] {
                writeln!(
                    csv,
                    "{name},{},{metric},,{m},{s},,,,,,,,",
                    r.name.replace(' ', "-")
                )?;
            }
        }
        writeln!(md)?;
    }

    writeln!(md, "## Steadiness and throughput\n")?;
    writeln!(
        md,
        "*Late std*: each seed's standard deviation of its evaluation return over the \
         evaluations at or after {} env steps (the last third), then the mean over seeds; \
         lower is steadier. *Throughput*: each seed's env steps and updates divided by its \
         wall time (evaluations and checkpoints included; the machine's cores shared by \
         `--jobs` workers), then the mean over seeds.\n",
        2 * p.steps / 3
    )?;
    writeln!(
        md,
        "| scenario | algorithm | late std of return: mean over seeds | per seed | env steps/s | updates/s | wall h per job |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|")?;
    for g in groups.values() {
        let late = g.late_return_std(p.steps);
        let t = &g.throughput;
        let per =
            |f: fn(&load::Throughput) -> f64| stats::mean(&t.iter().map(f).collect::<Vec<_>>());
        let steps_s = per(|t| t.env_steps as f64 / t.wall_s);
        let updates_s = per(|t| t.updates as f64 / t.wall_s);
        let hours = per(|t| t.wall_s / 3600.0);
        writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            g.scenario,
            g.algo,
            fmt(stats::mean(&late), 1),
            late.iter()
                .map(|v| fmt(*v, 1))
                .collect::<Vec<_>>()
                .join(", "),
            fmt(steps_s, 1),
            fmt(updates_s, 2),
            fmt(hours, 2)
        )?;
        for (metric, v) in [
            ("late_return_std", stats::mean(&late)),
            ("env_steps_per_s", steps_s),
            ("updates_per_s", updates_s),
        ] {
            writeln!(
                csv,
                "{},{},{metric},{},{v},,,,,,,,,",
                g.scenario,
                g.algo,
                late.len()
            )?;
        }
    }
    writeln!(md)?;

    writeln!(md, "## The paper's Table II beside ours\n")?;
    writeln!(md, "Average lateral position error [m] over 20 random tests (paper), and the IQM across our seeds of each seed's final evaluation:\n")?;
    writeln!(md, "| | LVM | Dreamer | SLAC |")?;
    writeln!(md, "|---|---|---|---|")?;
    writeln!(
        md,
        "| Error [m], paper (Webots ring) | {} |",
        PAPER_TABLE_II
            .iter()
            .map(|(_, e)| format!("{e:.3}"))
            .collect::<Vec<_>>()
            .join(" | ")
    )?;
    for name in references.keys() {
        let cells: Vec<String> = PAPER_TABLE_II
            .iter()
            .map(|(a, _)| {
                lateral_iqm
                    .get(&(name.clone(), a.to_string()))
                    .map_or("–".into(), |e| fmt(*e, 3))
            })
            .collect();
        writeln!(
            md,
            "| Error [m], this run (`{name}`) | {} |",
            cells.join(" | ")
        )?;
    }
    writeln!(
        md,
        "\nCurves: `curves.png`, `curves.svg` (mean over seeds, 95 % bootstrap CI band)."
    )?;

    crate::io::write_text_atomically(&dir.join("summary.csv"), &csv)?;
    crate::io::write_text_atomically(&dir.join("summary.md"), &md)?;

    let mut panels = Vec::new();
    for (name, (ret, lat)) in panels_by_scenario {
        let refs = &references[&name];
        panels.push(plot::Panel {
            title: format!("{name}: evaluation return"),
            y_label: "return".into(),
            series: ret,
            references: refs
                .iter()
                .map(|r| (r.name.to_string(), r.return_mean))
                .collect(),
        });
        panels.push(plot::Panel {
            title: format!("{name}: mean |lateral error|"),
            y_label: "m".into(),
            series: lat,
            references: refs
                .iter()
                .map(|r| (r.name.to_string(), r.lateral_mean_m))
                .collect(),
        });
    }
    // The bitmap backend picks the format from the extension, so the temporary file keeps it.
    let png = dir.join("curves.png");
    let partial = dir.join(".curves.partial.png");
    plot::write_png(&partial, &panels)?;
    std::fs::rename(&partial, &png).with_context(|| format!("renaming into {}", png.display()))?;
    let svg = dir.join("curves.svg");
    crate::io::write_atomically(&svg, |tmp| plot::write_svg(tmp, &panels))?;
    println!(
        "wrote {}/summary.csv, summary.md, curves.png, curves.svg",
        dir.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(env_step: u64, return_mean: f64, completed: Option<u64>) -> EvalPoint {
        EvalPoint {
            env_step,
            return_mean,
            lateral_error_mean_m: 0.0,
            episodes: 20,
            completed,
            speed_mean_mps: None,
            stalled: None,
        }
    }

    fn group(curves: Vec<Vec<EvalPoint>>) -> Group {
        Group {
            scenario: "ring".into(),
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
    fn late_std_uses_only_the_last_third_of_training() {
        // steps = 300: evaluations at 200 and later count. Seed 0: 10, 14 -> std √8;
        // the early 1000 is ignored. Seed 1: one late point -> 0.
        let g = group(vec![
            vec![
                point(100, 1000.0, None),
                point(200, 10.0, None),
                point(300, 14.0, None),
            ],
            vec![point(100, -50.0, None), point(300, 7.0, None)],
        ]);
        let late = g.late_return_std(300);
        assert!((late[0] - 8f64.sqrt()).abs() < 1e-12, "{late:?}");
        assert_eq!(late[1], 0.0);
    }

    #[test]
    fn worst_completed_is_the_minimum_over_seeds_final_evaluations() {
        let g = group(vec![
            vec![point(100, 0.0, Some(0)), point(200, 0.0, Some(20))],
            vec![point(100, 0.0, Some(20)), point(200, 0.0, Some(17))],
        ]);
        assert_eq!(g.worst_final_completed(), Some((17, 20)));
        let old = group(vec![vec![point(100, 0.0, None)]]);
        assert_eq!(old.worst_final_completed(), None);
    }
}
