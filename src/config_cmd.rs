//! `bench config show`: prints the resolved configuration of one or more algorithms (preset,
//! then `--set` overrides) and the harness's `run.*` settings, as TOML, exactly as `bench run`
//! would resolve them.

use crate::run::plan::{split_overrides, HarnessConfig};
use crate::run::variant::{self, Variant};
use agents::config::{AgentConfig, Algo, Preset};

#[derive(clap::Subcommand, Debug)]
pub enum ConfigCmd {
    /// Print the resolved configuration of algorithms and a preset as TOML.
    Show {
        /// lvm, dreamer or slac, or several, comma-separated (one comparison).
        #[arg(long)]
        algo: String,
        /// paper, cpu or smoke.
        #[arg(long, default_value = "cpu")]
        preset: String,
        /// Dotted overrides, e.g. `--set lvm.traj_num=8` or `--set run.steps=5000`
        /// (repeatable). A key goes to every chosen algorithm that has its section.
        #[arg(long = "set")]
        overrides: Vec<String>,
        /// cpu or cuda (same as `--set device=...`).
        #[arg(long)]
        device: Option<String>,
        /// A labelled variant, `NAME=ALGO:KEY=VALUE[,KEY=VALUE...]`, as `bench run` takes it:
        /// printed as `[agents.NAME]`. Repeatable.
        #[arg(long = "variant", value_name = "NAME=ALGO:KEY=VALUE,...")]
        variants: Vec<String>,
    },
}

/// The configs `bench run` would use for `algos`: each algorithm's preset, then the overrides
/// aimed at the sections it has (see [`agents::config::apply_to_each`]).
pub fn resolve_many(
    algos: &[Algo],
    preset: Preset,
    device: Option<&str>,
    overrides: &[String],
) -> anyhow::Result<Vec<AgentConfig>> {
    let labelled = resolve_labelled(algos, &[], preset, device, overrides)?;
    Ok(labelled.into_iter().map(|(_, c)| c).collect())
}

/// The configs of `algos` and then of `variants`, each with its label (an algorithm's name or
/// a variant's): every one gets the shared `overrides` aimed at the sections it has (a key
/// none has is an error that lists each label's sections), then a variant gets its own.
pub fn resolve_labelled(
    algos: &[Algo],
    variants: &[Variant],
    preset: Preset,
    device: Option<&str>,
    overrides: &[String],
) -> anyhow::Result<Vec<(String, AgentConfig)>> {
    let mut all: Vec<String> = device
        .map(|d| format!("device=\"{d}\""))
        .into_iter()
        .collect();
    all.extend(overrides.iter().cloned());
    let labels: Vec<String> = algos
        .iter()
        .map(Algo::to_string)
        .chain(variants.iter().map(|v| v.name.clone()))
        .collect();
    let presets = algos
        .iter()
        .chain(variants.iter().map(|v| &v.algo))
        .zip(&labels)
        .map(|(&a, label)| (label.clone(), AgentConfig::preset(a, preset)))
        .collect();
    let shared = agents::config::apply_to_each_labelled(presets, &all)
        .map_err(|e| anyhow::anyhow!("--set: {e}"))?;
    let mut out: Vec<(String, AgentConfig)> = labels.into_iter().zip(shared).collect();
    for (v, (_, cfg)) in variants.iter().zip(out.iter_mut().skip(algos.len())) {
        *cfg = cfg.clone().with_overrides(&v.overrides).map_err(|e| {
            let why = match e {
                agents::AgentError::Config(m) => m,
                other => other.to_string(),
            };
            anyhow::anyhow!("--variant {} ({}): {why}", v.name, v.algo)
        })?;
    }
    Ok(out)
}

/// The config of one algorithm; shared with other commands that take the same flags.
pub fn resolve(
    algo: &str,
    preset: &str,
    device: Option<&str>,
    overrides: &[String],
) -> anyhow::Result<AgentConfig> {
    let algo: Algo = algo.parse().map_err(|e| anyhow::anyhow!("--algo: {e}"))?;
    let preset: Preset = preset
        .parse()
        .map_err(|e| anyhow::anyhow!("--preset: {e}"))?;
    let mut one = resolve_many(&[algo], preset, device, overrides)?;
    Ok(one.remove(0))
}

pub fn run(cmd: ConfigCmd) -> anyhow::Result<()> {
    match cmd {
        ConfigCmd::Show {
            algo,
            preset,
            overrides,
            device,
            variants,
        } => {
            let algos = algo
                .split(',')
                .map(|a| a.trim().parse::<Algo>())
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| anyhow::anyhow!("--algo: {e}"))?;
            let preset: Preset = preset
                .parse()
                .map_err(|e| anyhow::anyhow!("--preset: {e}"))?;
            let (harness_sets, agent_sets) = split_overrides(&overrides);
            let harness = HarnessConfig::preset(preset)
                .with_overrides(&harness_sets)
                .map_err(|e| anyhow::anyhow!("--set: {e}"))?;
            harness.validate()?;
            let variants = variant::parse_all(&variants)?;
            let configs =
                resolve_labelled(&algos, &variants, preset, device.as_deref(), &agent_sets)?;
            print!("{}", show(&harness, &configs)?);
            Ok(())
        }
    }
}

/// The text `config show` prints: `[run]`, then each algorithm's (or variant's) config under
/// `[agents.NAME]`, the layout of run.toml's `[plan]`.
fn show(harness: &HarnessConfig, configs: &[(String, AgentConfig)]) -> anyhow::Result<String> {
    #[derive(serde::Serialize)]
    struct Shown<'a> {
        run: &'a HarnessConfig,
        agents: std::collections::BTreeMap<String, &'a AgentConfig>,
    }
    let shown = Shown {
        run: harness,
        agents: configs
            .iter()
            .map(|(label, c)| (label.clone(), c))
            .collect(),
    };
    Ok(toml::to_string(&shown)?)
}
