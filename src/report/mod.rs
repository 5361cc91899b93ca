//! `bench report DIR`: per algorithm (and scenario), across seeds, the final evaluation's
//! return and lateral error (mean, std, IQM, 95 % stratified bootstrap CIs), steps to reach
//! a return threshold, the reference policies, the paper's Table II beside ours, and its
//! steadiness claim measured several ways ([`steadiness`]); `summary.csv`, `steadiness.csv`,
//! `summary.md`, `curves.png`, `curves.svg`, `curves_per_seed.png`.
//!
//! In stages, each testable alone: [`sources`] (the run, and any `--with` runs it borrows
//! algorithms and variants from) → [`load`] (the jobs' CSVs) → [`group`] (per scenario and
//! algorithm) → [`analysis`] (the statistics) → [`summary`] (`summary.csv`, `summary.md`)
//! → [`plot`] (the curves) and [`plot_seeds`] (each seed's curve beside the mean);
//! [`steadiness`] from the groups to its section of `summary.md` and `steadiness.csv`.

mod analysis;
mod group;
mod interim;
mod load;
mod machines;
mod plot;
mod plot_seeds;
mod reference;
mod sources;
pub mod stats;
mod steadiness;
mod summary;
mod tensorboard;

use crate::run::plan::Plan;
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// A `bench run` output directory.
    pub dir: PathBuf,
    /// Return threshold for "steps to threshold" (default: 90 % of the lane-follow
    /// controller's mean evaluation return on the scenario).
    #[arg(long)]
    pub threshold: Option<f64>,
    /// Another run of the same preset, evaluation protocol and scenarios, whose algorithms
    /// and variants that DIR lacks are reported beside DIR's (e.g. an ablation run's
    /// variants beside the reference run's baselines). `TAG=RUN_DIR` reports all of that
    /// run's jobs, labelled `LABEL@TAG` (`--with fp32=OLD_RUN`: `lvm@fp32` beside `lvm`).
    /// Repeatable; the report is written into DIR.
    #[arg(long, value_name = "[TAG=]RUN_DIR", value_parser = sources::With::parse)]
    pub with: Vec<sources::With>,
}

pub fn run(args: ReportArgs) -> Result<()> {
    let dir = &args.dir;
    if let Some(t) = args.threshold.filter(|t| !t.is_finite()) {
        bail!("--threshold {t}: the return threshold must be a finite number");
    }
    let sources = sources::read(dir, &args.with)?;
    let plan = &sources[0].file.plan;
    let loaded = load::load_sources(&sources)?;
    let groups = group::group(&loaded.jobs);
    if groups.is_empty() {
        bail!(
            "{}: no job has evaluations yet (no eval.csv rows)",
            dir.display()
        );
    }
    for (job, why) in &loaded.missing {
        log::warn!("{job}: left out of the report ({why})");
    }
    for w in &loaded.non_finite {
        log::warn!("{w}");
    }
    let interim = interim::Interim::of_sources(&sources)?;
    if !interim.notice().is_empty() {
        eprintln!("warning: {}", interim.notice().trim().replace("**", ""));
    }
    let stats = analysis::analyse(
        &groups,
        scenario_inputs(plan)?,
        args.threshold,
        plan.harness.steps,
    );
    let steadiness = steadiness::analyse(&groups, plan.harness.steps);
    let steadiness_md = steadiness::write::markdown(&steadiness, plan.harness.steps, &interim);
    let machines = machines::JobMachineKeys::of_sources(&sources);
    let adapter_warning = machines.adapter_warning();
    if let Some(warning) = &adapter_warning {
        log::warn!("{warning}");
    }
    if let Some(note) = machines.cpu_note() {
        log::info!("{note}");
    }
    let cx = summary::Context {
        dir: &dir.display().to_string(),
        preset: plan.preset.to_string(),
        eval_every: plan.harness.eval_every,
        eval_episodes: plan.harness.eval_episodes,
        action_repeat: plan.harness.action_repeat,
        steps: plan.harness.steps,
        missing: &loaded.missing,
        non_finite: &loaded.non_finite,
        interim: &interim,
        adapter_warning: adapter_warning.as_deref(),
        machines: &machines,
        variants: &sources
            .iter()
            .flat_map(|s| s.variants())
            .collect::<Vec<_>>(),
        borrowed: &sources[1..]
            .iter()
            .map(|s| summary::Borrowed {
                dir: s.dir.display().to_string(),
                labels: s.labels(),
                tag: s.tag.clone(),
                precision: Some((precisions(&s.file.plan), precisions(plan)))
                    .filter(|(theirs, mine)| theirs != mine),
            })
            .collect::<Vec<_>>(),
        steadiness: &steadiness_md,
    };
    crate::io::write_text_atomically(&dir.join("summary.csv"), &summary::csv(&stats)?)?;
    crate::io::write_text_atomically(
        &dir.join("steadiness.csv"),
        &steadiness::write::csv(&steadiness)?,
    )?;
    crate::io::write_text_atomically(&dir.join("summary.md"), &summary::markdown(&stats, &cx))?;
    write_curves(dir, &plot::panels(&stats))?;
    write_png(dir, "curves_per_seed.png", |p| {
        plot_seeds::write_png(p, &plot_seeds::panels(&groups, &stats))
    })?;
    tensorboard::write(dir, plan, &stats)?;
    println!(
        "wrote {}/summary.csv, steadiness.csv, summary.md, curves.png, curves.svg, \
         curves_per_seed.png",
        dir.display()
    );
    Ok(())
}

/// The precisions a plan's updates run at, e.g. `bf16`, or `fp32 and bf16` for a run whose
/// variants differ in it.
fn precisions(plan: &Plan) -> String {
    let mut seen: Vec<String> = Vec::new();
    for cfg in plan.agents.values() {
        let p = cfg.effective_precision().to_string();
        if !seen.contains(&p) {
            seen.push(p);
        }
    }
    seen.join(" and ")
}

/// Every scenario of the plan with its reference policies' figures, in name order.
fn scenario_inputs(plan: &Plan) -> Result<Vec<analysis::ScenarioInput<'_>>> {
    plan.scenarios
        .iter()
        .map(|(name, entry)| {
            let sc = sim::Scenario::from_toml(&entry.text, &entry.source)
                .with_context(|| format!("scenario `{name}` in run.toml"))?;
            Ok(analysis::ScenarioInput {
                name,
                id: &entry.id,
                references: reference::references(&sc, plan.harness.eval_episodes)?,
            })
        })
        .collect()
}

/// A PNG written beside its final name, then renamed over it.
fn write_png(dir: &Path, name: &str, draw: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    // The bitmap backend picks the format from the extension, so the temporary file keeps it.
    let png = dir.join(name);
    let partial = dir.join(format!(".{}", name.replace(".png", ".partial.png")));
    draw(&partial)?;
    std::fs::rename(&partial, &png).with_context(|| format!("renaming into {}", png.display()))
}

fn write_curves(dir: &Path, panels: &[plot::Panel]) -> Result<()> {
    write_png(dir, "curves.png", |p| plot::write_png(p, panels))?;
    let svg = dir.join("curves.svg");
    crate::io::write_atomically(&svg, |tmp| plot::write_svg(tmp, panels))
}
