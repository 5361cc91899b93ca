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

#[cfg(test)]
mod tests {
    use super::*;
    use agents::config::{Algo, Preset};
    use agents::precision::Resolution;

    fn plan_with(asked: Precision, resolved: Option<(Precision, &str)>) -> Plan {
        let mut cfg = AgentConfig::preset(Algo::Slac, Preset::Smoke);
        cfg.precision = asked;
        cfg.precision_resolved = resolved.map(|(precision, why)| Resolution {
            precision,
            why: why.into(),
        });
        Plan {
            preset: Preset::Smoke,
            harness: super::super::HarnessConfig::preset(Preset::Smoke),
            threads_per_job: 1,
            agents: [("slac".to_string(), cfg)].into_iter().collect(),
            scenarios: Default::default(),
            variants: Vec::new(),
            jobs: Vec::new(),
        }
    }

    const AMX: Option<(Precision, &str)> = Some((Precision::Bf16, "the CPU has AMX-BF16"));
    const NONE: Option<(Precision, &str)> = Some((Precision::Fp32, "the CPU has neither"));

    #[test]
    fn a_resume_keeps_the_recorded_resolution_and_says_when_this_machine_would_differ() {
        let saved = plan_with(Precision::Auto, AMX);
        let here = plan_with(Precision::Auto, NONE);
        let (kept, warnings) = keep_recorded(&here, &saved).unwrap();
        assert_eq!(kept, saved, "the resumed plan is not the recorded one");
        assert_eq!(kept.agents["slac"].effective_precision(), Precision::Bf16);
        assert_eq!(warnings.len(), 1, "{warnings:?}");
        assert!(
            warnings[0].contains("fp32") && warnings[0].contains("keeps bf16"),
            "{}",
            warnings[0]
        );
        // The same machine: nothing to say.
        let (_, warnings) = keep_recorded(&saved, &saved).unwrap();
        assert!(warnings.is_empty(), "{warnings:?}");
    }

    #[test]
    fn a_resume_that_asks_another_precision_is_refused() {
        let saved = plan_with(Precision::Auto, AMX);
        let forced = plan_with(Precision::Fp32, Some((Precision::Fp32, "set")));
        let err = keep_recorded(&forced, &saved).unwrap_err().to_string();
        assert!(err.contains("`fp32`") && err.contains("`auto`"), "{err}");
    }

    #[test]
    fn a_run_from_before_auto_resumes_at_its_own_precision() {
        let before_auto = plan_with(Precision::Fp32, None);
        let here = plan_with(Precision::Auto, AMX);
        let (kept, warnings) = keep_recorded(&here, &before_auto).unwrap();
        assert_eq!(kept, before_auto);
        assert_eq!(kept.agents["slac"].effective_precision(), Precision::Fp32);
        assert_eq!(warnings.len(), 1, "{warnings:?}");
    }

    #[test]
    fn the_summary_is_one_line_with_what_was_asked_what_it_became_and_why() {
        assert_eq!(
            summary(&plan_with(Precision::Auto, AMX)),
            ["precision auto -> bf16: the CPU has AMX-BF16"]
        );
        let mut two = plan_with(Precision::Auto, AMX);
        let mut fp32 = two.agents["slac"].clone();
        fp32.precision = Precision::Fp32;
        fp32.precision_resolved = Some(Resolution {
            precision: Precision::Fp32,
            why: "set".into(),
        });
        two.agents.insert("slac-fp32".into(), fp32);
        let lines = summary(&two);
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert!(lines[1].ends_with("(slac-fp32)"), "{lines:?}");
    }
}
