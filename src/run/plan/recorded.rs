//! The one check of a recorded plan (`run.toml`), made by every command that runs or
//! evaluates a run's jobs from it: `bench run --resume` (and `--dry-run --resume`), `bench
//! run-job` and `bench eval`. `bench run` writes the plan's digest beside it (`plan_sha256`, [`Plan::digest`]);
//! a plan changed by hand afterwards (a scenario's text under its old sha256, another
//! `eval_episodes`) no longer matches it, and the jobs it would run would mix two plans in
//! one set of CSVs. The settings are checked against their ranges as `bench run` checks a
//! command line's, and each scenario's text against its own sha256 (which runs written
//! before the plan digest also hold).

#[cfg(doc)]
use super::Plan;
use super::{eval_seeds_short, sha256_hex, tree_digest, RunFile, RUN_FILE};
use anyhow::{bail, Context, Result};
use std::path::Path;

/// `run.toml` of `dir`, read and checked ([`check`]).
pub fn read_checked(dir: &Path) -> Result<RunFile> {
    let path = dir.join(RUN_FILE);
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let file: RunFile =
        toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let tree: toml::Table =
        toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    check(&file, tree.get("plan")).with_context(|| format!("{}", path.display()))?;
    Ok(file)
}

/// Refuses a recorded plan that was changed after `bench run` wrote it, or that holds a
/// setting out of its range; `tree` is the plan as the file holds it.
pub fn check(file: &RunFile, tree: Option<&toml::Value>) -> Result<()> {
    let plan = &file.plan;
    let made_by = file.provenance.command.join(" ");
    for (name, entry) in &plan.scenarios {
        let digest = sha256_hex(entry.text.as_bytes());
        if digest != entry.sha256 {
            bail!(
                "scenario `{name}`'s text does not match its sha256 ({} recorded, {digest} for \
                 the text): the text was changed after the run was made, and its jobs would \
                 train on a scenario other than the one their results are labelled with; \
                 restore the text, or start a new run on the changed scenario",
                entry.sha256
            );
        }
        let scenario = sim::Scenario::from_toml(&entry.text, &entry.source)
            .with_context(|| format!("scenario `{name}` stored in {RUN_FILE}"))?;
        if scenario.id != entry.id {
            bail!(
                "scenario `{name}` is recorded as `{}` but its text is `{}`",
                entry.id,
                scenario.id
            );
        }
        if let Some(seeds) = eval_seeds_short(&scenario, plan.harness.eval_episodes) {
            bail!(
                "scenario `{name}` holds {seeds} evaluation seed(s), fewer than \
                 run.eval_episodes = {}",
                plan.harness.eval_episodes
            );
        }
    }
    if let (Some(recorded), Some(tree)) = (&file.plan_sha256, tree) {
        let now = tree_digest(tree);
        if &now != recorded {
            bail!(
                "its [plan] was changed after `bench run` wrote it (it no longer matches \
                 its plan_sha256): the jobs ran so far under the plan as written, \
                 and would go on under another, mixing the two in one set of CSVs. Undo the \
                 edit, or make a new run with the changed settings (this one was made by \
                 `{made_by}`)"
            );
        }
    }
    plan.harness
        .validate()
        .context("[plan.harness] (the run.* settings)")?;
    for (label, cfg) in &plan.agents {
        cfg.validate()
            .map_err(|e| anyhow::anyhow!("[plan.agents.{label}]: {e}"))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::Plan;
    use super::*;
    use agents::config::{AgentConfig, Algo, Preset};

    fn smoke_plan() -> Plan {
        let ring = sim::scenario::load("ring").unwrap();
        let entry = super::super::ScenarioEntry {
            source: ring.source.clone(),
            id: ring.scenario.id.clone(),
            sha256: ring.digest(),
            text: ring.text.clone(),
        };
        Plan {
            preset: Preset::Smoke,
            harness: super::super::HarnessConfig::preset(Preset::Smoke),
            threads_per_job: 1,
            agents: [("lvm".into(), AgentConfig::preset(Algo::Lvm, Preset::Smoke))].into(),
            scenarios: [("ring".into(), entry)].into(),
            variants: Vec::new(),
            jobs: super::super::jobs(&[Algo::Lvm], &[], &["ring".into()], 1),
        }
    }

    /// The digest written with a plan is the digest of the tree read back from the file.
    #[test]
    fn a_written_plan_reads_back_to_its_digest_and_an_edit_does_not() {
        let plan = smoke_plan();
        let file = RunFile {
            provenance: super::super::Provenance {
                command: vec!["bench".into(), "run".into()],
                git_revision: "test".into(),
                bench_version: "0".into(),
                tch_version: "0".into(),
                libtorch_version: "0".into(),
                cores: 1,
            },
            machine: None,
            plan_sha256: None,
            plan: plan.clone(),
        };
        let dir = tempfile::tempdir().unwrap();
        file.write(dir.path()).unwrap();
        let back = read_checked(dir.path()).unwrap();
        assert_eq!(back.plan_sha256, Some(plan.digest().unwrap()));
        let path = dir.path().join(RUN_FILE);
        let text = std::fs::read_to_string(&path).unwrap();
        let edited = text.replace("eval_episodes = 2", "eval_episodes = 3");
        assert_ne!(edited, text);
        std::fs::write(&path, edited).unwrap();
        let e = format!("{:#}", read_checked(dir.path()).unwrap_err());
        assert!(e.contains("changed after `bench run` wrote it"), "{e}");
    }
}
