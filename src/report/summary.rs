//! Stage 4, write: `summary.csv` (one [`SummaryRow`] per metric) and `summary.md` from the
//! statistics, with the jobs left out and the non-finite numbers met named in both stderr
//! (by the caller) and `summary.md`.

use super::analysis::{AlgoStats, ScenarioStats, PAPER_TABLE_II};
use super::load::Missing;
use super::stats;
use crate::records::{self, EvalRow, NonFinite, SummaryMetric, SummaryRow};
use std::fmt::Write as _;

/// What `summary.md` says besides the statistics.
pub struct Context<'a> {
    pub dir: &'a str,
    pub preset: String,
    pub eval_every: u64,
    pub eval_episodes: u32,
    pub action_repeat: u32,
    pub steps: u64,
    pub missing: &'a [(String, Missing)],
    pub non_finite: &'a [NonFinite],
    /// The jobs not yet finished, whose figures are marked interim.
    pub interim: &'a super::interim::Interim,
    /// Set when the jobs were drawn by different render adapters (`machines.rs`).
    pub adapter_warning: Option<&'a str>,
    /// The CPUs each job ran on, for the note on mixed CPUs and the paired table's marks.
    pub machines: &'a super::machines::JobMachineKeys,
    /// The run's `--variant`s (none in most runs, and then nothing is said of them).
    pub variants: &'a [crate::run::plan::variant::Variant],
    /// Each `--with` run and the labels taken from it (none in most reports).
    pub borrowed: &'a [Borrowed],
    /// The steadiness section, written by `steadiness::write`.
    pub steadiness: &'a str,
}

pub fn csv(scenarios: &[ScenarioStats]) -> anyhow::Result<String> {
    let mut rows = Vec::new();
    for sc in scenarios {
        for a in &sc.algos {
            for (metric, s) in [
                (SummaryMetric::FinalReturn, &a.final_return),
                (SummaryMetric::FinalLateralError, &a.final_lateral),
            ] {
                rows.push(SummaryRow {
                    scenario: sc.name.clone(),
                    algo: a.label.clone(),
                    metric,
                    seeds: Some(s.n as u64),
                    mean: s.mean,
                    // Undefined for one seed: left empty.
                    std: Some(s.std).filter(|x| x.is_finite()),
                    iqm: Some(s.iqm),
                    iqm_ci_low: Some(s.iqm_ci.0),
                    iqm_ci_high: Some(s.iqm_ci.1),
                    mean_ci_low: Some(s.mean_ci.0),
                    mean_ci_high: Some(s.mean_ci.1),
                    threshold: Some(sc.threshold),
                    seeds_reaching_threshold: Some(a.reached as u64),
                    median_steps_to_threshold: a.median_steps,
                });
            }
        }
        for r in &sc.references {
            for (metric, mean, std) in [
                (SummaryMetric::FinalReturn, r.return_mean, r.return_std),
                (
                    SummaryMetric::FinalLateralError,
                    r.lateral_mean_m,
                    r.lateral_std_m,
                ),
            ] {
                rows.push(plain_row(
                    &sc.name,
                    r.policy.csv_name(),
                    metric,
                    None,
                    mean,
                    Some(std),
                ));
            }
        }
    }
    for sc in scenarios {
        for a in &sc.algos {
            let late = stats::mean(&a.late_std);
            for (metric, v) in [
                (SummaryMetric::LateReturnStd, late),
                (SummaryMetric::EnvStepsPerS, a.env_steps_per_s),
                (SummaryMetric::UpdatesPerS, a.updates_per_s),
            ] {
                let seeds = Some(a.late_std.len() as u64);
                rows.push(plain_row(&sc.name, &a.label, metric, seeds, v, None));
            }
        }
    }
    records::text(&rows)
}

fn plain_row(
    scenario: &str,
    algo: &str,
    metric: SummaryMetric,
    seeds: Option<u64>,
    mean: f64,
    std: Option<f64>,
) -> SummaryRow {
    SummaryRow {
        scenario: scenario.to_string(),
        algo: algo.to_string(),
        metric,
        seeds,
        mean,
        std,
        iqm: None,
        iqm_ci_low: None,
        iqm_ci_high: None,
        mean_ci_low: None,
        mean_ci_high: None,
        threshold: None,
        seeds_reaching_threshold: None,
        median_steps_to_threshold: None,
    }
}

pub fn markdown(scenarios: &[ScenarioStats], cx: &Context) -> String {
    let mut md = String::new();
    // Writing into a String cannot fail.
    let _ = write_markdown(&mut md, scenarios, cx);
    md
}

fn write_markdown(md: &mut String, scenarios: &[ScenarioStats], cx: &Context) -> std::fmt::Result {
    writeln!(md, "# Benchmark summary: {}\n", cx.dir)?;
    md.push_str(&cx.interim.notice());
    if let Some(warning) = cx.adapter_warning {
        writeln!(md, "**Warning:** {warning}.\n")?;
    }
    if let Some(note) = cx.machines.cpu_note() {
        writeln!(md, "**Machines:** {note}.\n")?;
    }
    writeln!(
        md,
        "**Evaluation protocol.** Every {} env steps (at the first episode end after each \
         multiple) and at the end of training, {} episodes with fixed evaluation seeds \
         (the scenario's `[seeds] eval_seeds`, which its validation keeps disjoint from `train_seeds`), exploration noise off, action repeat {}; \
         an evaluation point is the mean over its episodes of the return and of the mean \
         absolute lateral error. Below, *final* is each seed's last evaluation (at {} env \
         steps); statistics are across seeds: mean, sample std, IQM (25 % trimmed mean) and \
         95 % percentile CIs from a stratified bootstrap ({} resamples, strata = scenarios, \
         fixed seeds), as rliable. Preset `{}`; see `run.toml` for every setting.\n",
        cx.eval_every,
        cx.eval_episodes,
        cx.action_repeat,
        cx.steps,
        stats::BOOTSTRAP_REPS,
        cx.preset,
    )?;
    write_borrowed(md, cx.borrowed)?;
    write_variants(md, cx.variants)?;
    write_left_out(md, cx)?;
    for sc in scenarios {
        write_scenario(md, sc, cx)?;
    }
    md.push_str(cx.steadiness);
    write_throughput(md, scenarios, cx.steps)?;
    write_table_ii(md, scenarios)?;
    writeln!(
        md,
        "\nCurves: `curves.png`, `curves.svg` (mean over seeds, 95 % bootstrap CI band from {} \
         resamples per evaluation point).",
        stats::CURVE_BOOTSTRAP_REPS
    )
}

/// A `--with` run as the report names it.
pub struct Borrowed {
    pub dir: String,
    /// The labels taken from it, as shown.
    pub labels: Vec<String>,
    /// Its `--with TAG=DIR` tag.
    pub tag: Option<String>,
    /// The precision its updates ran at, and this run's, where the two differ.
    pub precision: Option<(String, String)>,
}

/// Where the rows that are not this run's own come from.
fn write_borrowed(md: &mut String, borrowed: &[Borrowed]) -> std::fmt::Result {
    for b in borrowed {
        let labels: Vec<String> = b.labels.iter().map(|l| format!("`{l}`")).collect();
        let how = match &b.tag {
            Some(tag) => format!(
                "every job of `{}` (`bench report --with {tag}={}`), each label tagged \
                 `@{tag}`",
                b.dir, b.dir
            ),
            None => format!("`{}` (`bench report --with`)", b.dir),
        };
        let precision = match &b.precision {
            Some((theirs, mine)) => {
                format!(" It ran its updates in {theirs}, this run in {mine}.")
            }
            None => String::new(),
        };
        writeln!(
            md,
            "**From another run.** {} come from {how}, a run of the same preset, evaluation \
             protocol and scenarios; its `run.toml` holds their settings.{precision}\n",
            labels.join(", ")
        )?;
    }
    Ok(())
}

/// What each variant is, so that a row labelled `lvm-one-critic` can be read without run.toml.
fn write_variants(
    md: &mut String,
    variants: &[crate::run::plan::variant::Variant],
) -> std::fmt::Result {
    if variants.is_empty() {
        return Ok(());
    }
    writeln!(
        md,
        "**Variants.** Each is its algorithm's configuration, with the run's `--set` overrides, \
         then its own (`run.toml` holds the resolved config under `[plan.agents.NAME]`); it has \
         rows and curves of its own, and the paper's Table II below uses the algorithms as \
         `--algo` ran them, never a variant:\n"
    )?;
    for v in variants {
        let sets: Vec<String> = v.overrides.iter().map(|o| format!("`{o}`")).collect();
        writeln!(md, "- `{}`: {} with {}", v.name, v.algo, sets.join(", "))?;
    }
    writeln!(md)
}

/// The jobs without evaluations and the non-finite numbers, before any table, so that a
/// reader of the tables knows what they leave out.
fn write_left_out(md: &mut String, cx: &Context) -> std::fmt::Result {
    if !cx.missing.is_empty() {
        writeln!(
            md,
            "**Jobs left out** ({} of the plan's jobs have no evaluation yet, and appear in no \
             table below):\n",
            cx.missing.len()
        )?;
        for (dir, why) in cx.missing {
            writeln!(md, "- `{dir}`: {why}")?;
        }
        writeln!(md)?;
    }
    if !cx.non_finite.is_empty() {
        writeln!(
            md,
            "**Warning: non-finite numbers.** These values are not summarised; a statistic \
             they enter reads \"–\":\n"
        )?;
        for w in cx.non_finite {
            writeln!(md, "- {w}")?;
        }
        writeln!(md)?;
    }
    Ok(())
}

fn write_scenario(md: &mut String, sc: &ScenarioStats, cx: &Context) -> std::fmt::Result {
    let interim = cx.interim;
    writeln!(md, "## Scenario `{}` ({})\n", sc.name, sc.id)?;
    writeln!(
        md,
        "| algorithm | seeds | final return: mean ± std | IQM [95 % CI] | final lateral error (m): mean ± std | IQM [95 % CI] | final episodes completed, worst seed | final speed (m/s): mean | steps to return ≥ {} |",
        fmt(sc.threshold, 1)
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|---|")?;
    for a in &sc.algos {
        let mark = interim.group_mark(&sc.name, &a.label);
        writeln!(md, "{}", algo_line(a, mark))?;
    }
    write_per_seed_finals(md, sc, interim)?;
    write_against_base(md, sc, interim, cx.machines)?;
    writeln!(
        md,
        "\nReference policies on ground truth, same seeds and episodes:\n"
    )?;
    writeln!(
        md,
        "| reference | return: mean ± std | lateral error (m): mean ± std |"
    )?;
    writeln!(md, "|---|---|---|")?;
    for r in &sc.references {
        writeln!(
            md,
            "| {} | {} ± {} | {} ± {} |",
            r.policy.label(),
            fmt(r.return_mean, 1),
            fmt(r.return_std, 1),
            fmt(r.lateral_mean_m, 3),
            fmt(r.lateral_std_m, 3)
        )?;
    }
    writeln!(md)
}

/// An algorithm's row of the scenario table.
fn algo_line(a: &AlgoStats, mark: &str) -> String {
    let (ret, lat) = (&a.final_return, &a.final_lateral);
    let steps_text = match a.median_steps {
        None => format!("not reached (0/{})", a.seeds),
        Some(m) => format!("median {} ({}/{} seeds)", fmt(m, 0), a.reached, a.seeds),
    };
    let completed = a
        .worst_completed
        .map_or("–".into(), |(c, n)| format!("{c}/{n}"));
    format!(
        "| {}{mark} | {} | {} ± {} | {} [{}, {}] | {} ± {} | {} [{}, {}] | {} | {} | {} |",
        a.label,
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
        fmt(a.mean_final_speed, 2),
        steps_text
    )
}

/// Each variant against its algorithm as `--algo` ran it, seed by seed. A variant's seed k
/// trains on the same episode seeds as its algorithm's seed k, so with 3 seeds the paired
/// difference says more than two rows of means whose spread is mostly seed to seed. Pairs
/// whose jobs ran on different CPUs are marked: there the same seed is a second training.
fn write_against_base(
    md: &mut String,
    sc: &ScenarioStats,
    interim: &super::interim::Interim,
    machines: &super::machines::JobMachineKeys,
) -> std::fmt::Result {
    let pairs: Vec<(&AlgoStats, &AlgoStats)> = sc
        .algos
        .iter()
        .filter(|v| v.label != v.algo.to_string())
        .filter_map(|v| {
            let base = sc.algos.iter().find(|b| b.label == v.algo.to_string())?;
            Some((v, base))
        })
        .collect();
    if pairs.is_empty() {
        return Ok(());
    }
    writeln!(
        md,
        "\nEach variant against its algorithm, on the seeds both have finished: variant minus \
         algorithm, each seed's final evaluation, then the mean over those seeds; how many of \
         those seeds end with a lower lateral error; and the final evaluation's episodes \
         completed, summed over those seeds:\n"
    )?;
    writeln!(
        md,
        "| variant | against | seeds | Δ final return, by seed | mean Δ return | Δ final lateral error (m), by seed | mean Δ lateral error (m) | seeds with lower lateral error | completed, variant / algorithm |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|---|")?;
    let mut any_across_cpus = false;
    for (v, base) in pairs {
        let unfinished = |seed: u64| {
            interim.unfinished(&sc.name, &v.label, seed)
                || interim.unfinished(&sc.name, &base.label, seed)
        };
        let mut left_out = 0;
        let both: Vec<(u64, &EvalRow, &EvalRow)> = v
            .finals
            .iter()
            .filter_map(|(seed, row)| {
                let (_, b) = base.finals.iter().find(|(s, _)| s == seed)?;
                if unfinished(*seed) {
                    left_out += 1;
                    return None;
                }
                Some((*seed, row, b))
            })
            .collect();
        let across_cpus = |seed: u64| machines.cpus_differ(&sc.name, &v.label, &base.label, seed);
        let column = |f: fn(&EvalRow) -> f64, digits: usize| -> (String, f64) {
            let deltas: Vec<(u64, f64)> = both.iter().map(|(s, a, b)| (*s, f(a) - f(b))).collect();
            let text: Vec<String> = deltas
                .iter()
                .map(|(s, d)| {
                    let mark = if across_cpus(*s) { " †" } else { "" };
                    format!("{s}: {}{mark}", signed(*d, digits))
                })
                .collect();
            let mean = deltas.iter().map(|(_, d)| d).sum::<f64>() / deltas.len() as f64;
            (text.join(", "), mean)
        };
        any_across_cpus |= both.iter().any(|(s, _, _)| across_cpus(*s));
        let seeds = match left_out {
            0 => both.len().to_string(),
            n => format!("{} ({n} unfinished left out)", both.len()),
        };
        let (ret, ret_mean) = column(|r| r.return_mean, 1);
        let (lat, lat_mean) = column(|r| r.lateral_error_mean_m, 3);
        let lower = both
            .iter()
            .filter(|(_, a, b)| a.lateral_error_mean_m < b.lateral_error_mean_m)
            .count();
        let completed = |of_variant: bool| -> String {
            let rows: Vec<&EvalRow> = both
                .iter()
                .map(|(_, a, b)| if of_variant { *a } else { *b })
                .collect();
            match rows.iter().map(|r| r.completed).sum::<Option<u64>>() {
                Some(c) => format!("{c}/{}", rows.iter().map(|r| r.episodes).sum::<u64>()),
                None => "–".into(),
            }
        };
        writeln!(
            md,
            "| {} | {} | {seeds} | {ret} | {} | {lat} | {} | {lower} of {} | {} / {} |",
            v.label,
            base.label,
            signed(ret_mean, 1),
            signed(lat_mean, 3),
            both.len(),
            completed(true),
            completed(false),
        )?;
    }
    if any_across_cpus {
        writeln!(
            md,
            "\n† The variant's job and its algorithm's ran on different CPUs (see *Machines* \
             above): the same seed, trained twice, not a paired difference."
        )?;
    }
    Ok(())
}

/// [`fmt`] with the sign shown.
fn signed(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:+.digits$}")
    } else {
        fmt(x, digits)
    }
}

/// One row per seed: its final evaluation, so that a target every seed must meet can be read
/// off without opening the CSVs.
fn write_per_seed_finals(
    md: &mut String,
    sc: &ScenarioStats,
    interim: &super::interim::Interim,
) -> std::fmt::Result {
    writeln!(md, "\nEach seed's final evaluation:\n")?;
    writeln!(
        md,
        "| algorithm | seed | env step | return | lateral error (m) | episodes completed | of the rest, stalled | speed (m/s) |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|")?;
    for a in &sc.algos {
        for (seed, p) in &a.finals {
            writeln!(
                md,
                "| {} | {seed}{} | {} | {} | {} | {} | {} | {} |",
                a.label,
                interim.seed_mark(&sc.name, &a.label, *seed),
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

fn write_throughput(md: &mut String, scenarios: &[ScenarioStats], steps: u64) -> std::fmt::Result {
    writeln!(md, "## Late std per seed, and throughput\n")?;
    writeln!(
        md,
        "*Late std*: each seed's standard deviation of its evaluation return over the \
         evaluations at or after {} env steps (the last quarter, as in the steadiness section), \
         then the mean over seeds; lower is steadier. *Throughput*: each seed's env steps and \
         updates divided by its wall time (evaluations and checkpoints included; the \
         machine's cores shared by `--jobs` workers), then the mean over seeds.\n",
        super::steadiness::Window::late_from(steps)
    )?;
    writeln!(
        md,
        "| scenario | algorithm | late std of return: mean over seeds | per seed | env steps/s | updates/s | wall h per job |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|")?;
    for sc in scenarios {
        for a in &sc.algos {
            writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} |",
                sc.name,
                a.label,
                fmt(stats::mean(&a.late_std), 1),
                a.late_std
                    .iter()
                    .map(|v| fmt(*v, 1))
                    .collect::<Vec<_>>()
                    .join(", "),
                fmt(a.env_steps_per_s, 1),
                fmt(a.updates_per_s, 2),
                fmt(a.wall_h, 2)
            )?;
        }
    }
    writeln!(md)
}

fn write_table_ii(md: &mut String, scenarios: &[ScenarioStats]) -> std::fmt::Result {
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
    for sc in scenarios {
        let cells: Vec<String> = PAPER_TABLE_II
            .iter()
            .map(|(a, _)| sc.lateral_iqm(*a).map_or("–".into(), |e| fmt(e, 3)))
            .collect();
        writeln!(
            md,
            "| Error [m], this run (`{}`) | {} |",
            sc.name,
            cells.join(" | ")
        )?;
    }
    Ok(())
}

/// A figure for the tables: `digits` decimals, "–" for a value that is not finite.
pub fn fmt(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "–".into()
    }
}

#[cfg(test)]
mod tests {
    use super::super::reference::{Reference, ReferencePolicy};
    use super::super::stats::Summary;
    use super::*;
    use crate::records::EvalRow;
    use agents::Algo;

    fn summary(x: f64) -> Summary {
        Summary {
            n: 1,
            mean: x,
            std: 0.0,
            iqm: x,
            iqm_ci: (x, x),
            mean_ci: (x, x),
        }
    }

    fn scenario() -> ScenarioStats {
        let final_row = EvalRow {
            env_step: 200,
            episodes: 2,
            return_mean: 10.0,
            return_std: 0.0,
            lateral_error_mean_m: 0.25,
            lateral_error_std_m: 0.0,
            completed: Some(1),
            speed_mean_mps: Some(3.0),
            stalled: Some(1),
        };
        ScenarioStats {
            name: "ring".into(),
            id: "ring-v1".into(),
            threshold: 9.0,
            algos: vec![AlgoStats {
                label: "lvm".into(),
                algo: Algo::Lvm,
                seeds: 1,
                final_return: summary(10.0),
                final_lateral: summary(0.25),
                reached: 1,
                median_steps: Some(200.0),
                worst_completed: Some((1, 2)),
                mean_final_speed: 3.0,
                finals: vec![(0, final_row)],
                late_std: vec![0.0],
                env_steps_per_s: 50.0,
                updates_per_s: f64::NAN,
                wall_h: 0.5,
                return_curve: Vec::new(),
                lateral_curve: Vec::new(),
            }],
            references: vec![Reference {
                policy: ReferencePolicy::Random,
                return_mean: -1.0,
                return_std: 0.5,
                lateral_mean_m: 1.0,
                lateral_std_m: 0.0,
            }],
        }
    }

    fn context<'a>(missing: &'a [(String, Missing)], bad: &'a [NonFinite]) -> Context<'a> {
        Context {
            dir: "results/x",
            preset: "smoke".into(),
            eval_every: 100,
            eval_episodes: 2,
            action_repeat: 1,
            steps: 300,
            missing,
            non_finite: bad,
            interim: &NO_INTERIM,
            adapter_warning: None,
            machines: &NO_MACHINES,
            variants: &[],
            borrowed: &[],
            steadiness: "",
        }
    }

    static NO_INTERIM: crate::report::interim::Interim = crate::report::interim::Interim::none();
    static NO_MACHINES: std::sync::LazyLock<crate::report::machines::JobMachineKeys> =
        std::sync::LazyLock::new(crate::report::machines::JobMachineKeys::none);

    /// The scenario with an `lvm-k1` variant (seed 0: return 7.5, lateral error 0.3 m, every
    /// episode completed) and an `lvm-one-critic` whose only seed the algorithm lacks.
    fn scenario_with_variants() -> ScenarioStats {
        let mut sc = scenario();
        let mut variant = sc.algos[0].clone();
        variant.label = "lvm-k1".into();
        variant.finals[0].1.return_mean = 7.5;
        variant.finals[0].1.lateral_error_mean_m = 0.3;
        variant.finals[0].1.completed = Some(2);
        let mut unpaired = variant.clone();
        unpaired.finals[0].0 = 4; // a seed the algorithm does not have
        unpaired.label = "lvm-one-critic".into();
        sc.algos.extend([variant, unpaired]);
        sc
    }

    #[test]
    fn variants_are_set_against_their_algorithm_seed_by_seed() {
        let md = markdown(&[scenario_with_variants()], &context(&[], &[]));
        assert!(
            md.contains(
                "| lvm-k1 | lvm | 1 | 0: -2.5 | -2.5 | 0: +0.050 | +0.050 | 0 of 1 | 2/2 / 1/2 |"
            ),
            "{md}"
        );
        assert!(
            md.contains("| lvm-one-critic | lvm | 0 |  | – |  | – | 0 of 0 | 0/0 / 0/0 |"),
            "{md}"
        );
        assert!(!md.contains('†') && !md.contains("**Machines:**"), "{md}");
        let plain = markdown(&[scenario()], &context(&[], &[]));
        assert!(!plain.contains("Each variant against"), "{plain}");
    }

    #[test]
    fn a_pair_trained_on_different_cpus_is_marked_and_the_cpus_are_named() {
        let machines = crate::report::machines::JobMachineKeys::none()
            .with_cpu("ring", "lvm", 0, "Xeon (AVX-512; cpu)")
            .with_cpu("ring", "lvm-k1", 0, "EPYC (no AVX-512; cpu)");
        let cx = Context {
            machines: &machines,
            ..context(&[], &[])
        };
        let md = markdown(&[scenario_with_variants()], &cx);
        assert!(md.contains("| 0: -2.5 † | -2.5 | 0: +0.050 † |"), "{md}");
        assert!(md.contains("† The variant's job and its algorithm's ran on different CPUs"));
        assert!(
            md.contains(
                "EPYC (no AVX-512; cpu): `lvm-k1` (1 job); Xeon (AVX-512; cpu): `lvm` (1 job)"
            ),
            "{md}"
        );
    }

    #[test]
    fn summary_csv_rows_leave_absent_fields_empty() {
        let text = csv(&[scenario()]).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 1 + 2 + 2 + 3, "{text}");
        assert_eq!(
            lines[1],
            "ring,lvm,final_return,1,10,0,10,10,10,10,10,9,1,200"
        );
        assert_eq!(lines[3], "ring,random-policy,final_return,,-1,0.5,,,,,,,,");
        assert_eq!(lines[7], "ring,lvm,updates_per_s,1,NaN,,,,,,,,,");
    }

    #[test]
    fn summary_md_names_left_out_jobs_non_finite_values_and_the_bootstrap_counts() {
        let missing = [("slac/seed-0".to_string(), Missing::NoEvalCsv)];
        let bad = [NonFinite {
            file: "r/lvm/seed-0/eval.csv".into(),
            column: "return_mean".into(),
            lines: vec![3],
        }];
        let md = markdown(&[scenario()], &context(&missing, &bad));
        assert!(md.contains("**Jobs left out** (1 of"), "{md}");
        assert!(md.contains("- `slac/seed-0`: no eval.csv"), "{md}");
        assert!(
            md.contains("- r/lvm/seed-0/eval.csv: column `return_mean` is not a finite number"),
            "{md}"
        );
        assert!(md.contains("(50000 resamples, strata"), "{md}");
        assert!(
            md.contains("from 2000 resamples per evaluation point"),
            "{md}"
        );
        assert!(md.contains("| lvm | 0 | 200 | 10.0 | 0.250 | 1/2 | 1 | 3.00 |"));
        assert!(md.contains("| random policy | -1.0 ± 0.5 | 1.000 ± 0.000 |"));
        assert!(md.contains("| Error [m], this run (`ring`) | 0.250 | – | – |"));
        let clean = markdown(&[scenario()], &context(&[], &[]));
        assert!(!clean.contains("left out") && !clean.contains("non-finite"));
    }
}
