//! `bench config show`: prints the resolved configuration of one or more algorithms (preset,
//! then `--set` overrides) and the harness's `run.*` settings, as TOML, exactly as `bench run`
//! would resolve them.

use crate::run::plan::{split_overrides, HarnessConfig};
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
    let mut all: Vec<String> = device
        .map(|d| format!("device=\"{d}\""))
        .into_iter()
        .collect();
    all.extend(overrides.iter().cloned());
    let presets = algos
        .iter()
        .map(|&a| AgentConfig::preset(a, preset))
        .collect();
    agents::config::apply_to_each(presets, &all).map_err(|e| anyhow::anyhow!("--set: {e}"))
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
            let configs = resolve_many(&algos, preset, device.as_deref(), &agent_sets)?;
            print!("{}", show(&harness, &configs)?);
            Ok(())
        }
    }
}

/// The text `config show` prints: `[run]`, then each algorithm's config under
/// `[agents.NAME]`, the layout of run.toml's `[plan]`.
fn show(harness: &HarnessConfig, configs: &[AgentConfig]) -> anyhow::Result<String> {
    #[derive(serde::Serialize)]
    struct Shown<'a> {
        run: &'a HarnessConfig,
        agents: std::collections::BTreeMap<String, &'a AgentConfig>,
    }
    let shown = Shown {
        run: harness,
        agents: configs.iter().map(|c| (c.algo().to_string(), c)).collect(),
    };
    Ok(toml::to_string(&shown)?)
}
