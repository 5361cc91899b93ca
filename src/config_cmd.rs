//! `bench config show`: prints the resolved configuration of one or more algorithms (preset,
//! then `--set` overrides) and the harness's `run.*` settings, as TOML, exactly as `bench run`
//! would resolve them.

use crate::run::plan::settings::Settings;
use crate::run::plan::variant;
use crate::run::plan::HarnessConfig;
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
            let settings = Settings {
                preset,
                overrides: &overrides,
                steps: None,
                render_adapter: None,
                device: device.as_deref(),
            };
            let harness = settings
                .harness()
                .map_err(|e| anyhow::anyhow!("--set: {e}"))?;
            harness.validate()?;
            let variants = variant::parse_all(&variants)?;
            let configs = settings.agents(&algos, &variants)?;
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
