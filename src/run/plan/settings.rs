//! The one route every setting of a command line takes: the preset, then the `--set`
//! overrides (`run.*` keys to the harness, every other key to the agents), then the flags
//! that stand for a key (`--render-adapter` for `run.render_adapter`, `--steps` for
//! `run.steps`, `--device` for `device`). `bench run`, `bench config show` and `bench perf
//! train` resolve through it, so that they agree on every setting.

use super::variant::Variant;
use super::{split_overrides, HarnessConfig};
use agents::config::{AgentConfig, Algo, Preset};
use anyhow::{bail, Result};
use sim::render::AdapterChoice;

/// A command line's settings, before they are applied.
pub struct Settings<'a> {
    pub preset: Preset,
    /// `--set KEY=VALUE`, in order (a later one wins).
    pub overrides: &'a [String],
    /// `--steps`: `run.steps`, over any `--set run.steps`.
    pub steps: Option<u64>,
    /// `--render-adapter`: `run.render_adapter`; a `--set` of another value is refused
    /// ([`check_adapter_flag`]).
    pub render_adapter: Option<AdapterChoice>,
    /// `--device`: `device`, before the `--set` overrides.
    pub device: Option<&'a str>,
}

/// Refuses `--render-adapter` beside a `--set run.render_adapter` that names another adapter
/// (checked before anything else of the command line, as the flag is global).
pub fn check_adapter_flag(overrides: &[String], adapter: Option<AdapterChoice>) -> Result<()> {
    let Some(adapter) = adapter else {
        return Ok(());
    };
    let (harness_sets, _) = split_overrides(overrides);
    let given = harness_sets
        .iter()
        .filter_map(|o| o.split_once('='))
        .find(|(k, _)| k.trim() == "run.render_adapter");
    if let Some((_, v)) = given {
        let v = v.trim().trim_matches('"');
        if v.parse::<AdapterChoice>().ok() != Some(adapter) {
            bail!("--render-adapter {adapter} contradicts --set run.render_adapter={v}");
        }
    }
    Ok(())
}

impl Settings<'_> {
    /// The harness schedule, not yet validated (each command words the refusal its own way).
    pub fn harness(&self) -> Result<HarnessConfig> {
        let (harness_sets, _) = split_overrides(self.overrides);
        let mut harness = HarnessConfig::preset(self.preset).with_overrides(&harness_sets)?;
        if let Some(adapter) = self.render_adapter {
            harness.render_adapter = adapter;
        }
        if let Some(steps) = self.steps {
            harness.steps = steps;
        }
        Ok(harness)
    }

    /// The configs of `algos` and then of `variants`, each with its label (an algorithm's
    /// name or a variant's): every one gets the shared overrides aimed at the sections it has
    /// (a key none has is an error that lists each label's sections), then a variant gets its
    /// own.
    pub fn agents(
        &self,
        algos: &[Algo],
        variants: &[Variant],
    ) -> Result<Vec<(String, AgentConfig)>> {
        let (_, agent_sets) = split_overrides(self.overrides);
        refuse_seed(&agent_sets)?;
        let mut all: Vec<String> = self
            .device
            .map(|d| format!("device=\"{d}\""))
            .into_iter()
            .collect();
        all.extend(agent_sets);
        let labels: Vec<String> = algos
            .iter()
            .map(Algo::to_string)
            .chain(variants.iter().map(|v| v.name.clone()))
            .collect();
        let presets = algos
            .iter()
            .chain(variants.iter().map(|v| &v.algo))
            .zip(&labels)
            .map(|(&a, label)| (label.clone(), AgentConfig::preset(a, self.preset)))
            .collect();
        let shared = agents::config::apply_to_each_labelled(presets, &all)
            .map_err(|e| anyhow::anyhow!("--set: {e}"))?;
        let mut out: Vec<(String, AgentConfig)> = labels.into_iter().zip(shared).collect();
        for (v, (_, cfg)) in variants.iter().zip(out.iter_mut().skip(algos.len())) {
            let base = cfg.clone();
            *cfg = cfg.clone().with_overrides(&v.overrides).map_err(|e| {
                let why = match e {
                    agents::AgentError::Config(m) => m,
                    other => other.to_string(),
                };
                anyhow::anyhow!("--variant {} ({}): {why}", v.name, v.algo)
            })?;
            for o in v.overrides.iter().filter(|o| no_op(&base, o)) {
                log::warn!(
                    "--variant {}: `{o}` is {}'s value already (its preset's, after --set): it \
                     changes nothing",
                    v.name,
                    v.algo
                );
            }
        }
        refuse_duplicates(&out, algos.len())?;
        for (label, cfg) in &mut out {
            cfg.resolve_precision()
                .map_err(|e| anyhow::anyhow!("{label}: precision: {e}"))?;
        }
        Ok(out)
    }
}

/// `--set seed=N` would be overwritten by each job's own seed (`Plan::agent_config`), and
/// so would change nothing: refused with the flags that do choose seeds.
fn refuse_seed(agent_sets: &[String]) -> Result<()> {
    let seed = agent_sets
        .iter()
        .find(|o| o.split('=').next().is_some_and(|k| k.trim() == "seed"));
    if let Some(o) = seed {
        bail!(
            "--set {o}: each job's seed is its own, 0 to N-1 for --seeds N (`run.toml` lists \
             them), so a --set seed would change nothing; choose how many seeds with --seeds"
        );
    }
    Ok(())
}

/// Whether the variant override `o` leaves `base` (its algorithm's config) as it is.
fn no_op(base: &AgentConfig, o: &str) -> bool {
    base.clone().with_overrides(&[o]).is_ok_and(|c| &c == base)
}

/// A variant whose config is an `--algo` entry's, or an earlier variant's, would train the
/// same jobs twice under two names: refused, naming both.
fn refuse_duplicates(out: &[(String, AgentConfig)], algos: usize) -> Result<()> {
    for (i, (label, cfg)) in out.iter().enumerate().skip(algos) {
        if let Some((twin, _)) = out[..i].iter().find(|(_, other)| other == cfg) {
            bail!(
                "--variant {label}: its config is {twin}'s, every setting the same (its \
                 overrides are {twin}'s values already), so its jobs would repeat {twin}'s \
                 under another name; give it a value that differs, or leave it out"
            );
        }
    }
    Ok(())
}

/// The config of one algorithm at a preset, by their names (`bench perf train`).
pub fn agent_config(algo: &str, preset: &str) -> Result<AgentConfig> {
    let algo: Algo = algo.parse().map_err(|e| anyhow::anyhow!("--algo: {e}"))?;
    let preset: Preset = preset
        .parse()
        .map_err(|e| anyhow::anyhow!("--preset: {e}"))?;
    let settings = Settings {
        preset,
        overrides: &[],
        steps: None,
        render_adapter: None,
        device: None,
    };
    let mut one = settings.agents(&[algo], &[])?;
    Ok(one.remove(0).1)
}
