//! The plan's precision: each config's `precision` (`auto`, `fp32`, `bf16`) is resolved once,
//! where the run is planned ([`super::settings::Settings::agents`]), said at the start of the
//! run and recorded in `run.toml` beside what was asked; a resumed run keeps the recorded
//! resolution, wherever it resumes.

use super::Plan;
use agents::config::AgentConfig;
use agents::precision::Precision;
use anyhow::{bail, Result};

/// One line per distinct (asked, resolved) among the plan's configs, e.g. `precision auto ->
/// bf16: the CPU has AMX-BF16`, with the labels when the configs differ.
pub fn summary(plan: &Plan) -> Vec<String> {
    let mut lines: Vec<(String, Vec<&str>)> = Vec::new();
    for (label, cfg) in &plan.agents {
        let line = describe(cfg);
        match lines.iter_mut().find(|(l, _)| *l == line) {
            Some((_, labels)) => labels.push(label),
            None => lines.push((line, vec![label])),
        }
    }
    if lines.len() == 1 {
        return lines.into_iter().map(|(l, _)| l).collect();
    }
    lines
        .into_iter()
        .map(|(l, labels)| format!("{l} ({})", labels.join(", ")))
        .collect()
}

fn describe(cfg: &AgentConfig) -> String {
    match &cfg.precision_resolved {
        Some(r) => format!("precision {} -> {}: {}", cfg.precision, r.precision, r.why),
        None => format!("precision {}", cfg.effective_precision()),
    }
}

/// `plan` (this command's, resolved on this machine) with the precision `saved` (run.toml's)
/// recorded for each config, so that a resumed run never changes precision mid-run. The
/// command must ask what the run asked; a config written before `auto` existed (no
/// resolution recorded) matches a command that asks `auto`, and keeps its own precision.
/// Returns the plan to compare with `saved`, and a warning for each config whose precision
/// this machine would have resolved differently.
pub fn keep_recorded(plan: &Plan, saved: &Plan) -> Result<(Plan, Vec<String>)> {
    let mut kept = plan.clone();
    let mut warnings = Vec::new();
    for (label, cfg) in &mut kept.agents {
        let Some(old) = saved.agents.get(label) else {
            continue;
        };
        let same_ask = cfg.precision == old.precision
            || (cfg.precision == Precision::Auto && old.precision_resolved.is_none());
        if !same_ask {
            bail!(
                "--resume: {label} asks precision `{}`, but the run was started with `{}` \
                 (run.toml); repeat the original command with --resume",
                cfg.precision,
                old.precision
            );
        }
        let (here, there) = (cfg.effective_precision(), old.effective_precision());
        if here != there {
            warnings.push(format!(
                "{label}: this machine would resolve precision {} to {here} ({}), but the run \
                 keeps {there}, as its run.toml records{}",
                cfg.precision,
                cfg.precision_resolved
                    .as_ref()
                    .map_or("", |r| r.why.as_str()),
                if there == Precision::Bf16 {
                    " (bf16 without native hardware is emulated: slower than fp32)"
                } else {
                    ""
                }
            ));
        }
        cfg.precision = old.precision;
        cfg.precision_resolved = old.precision_resolved.clone();
    }
    Ok((kept, warnings))
}
