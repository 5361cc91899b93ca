//! `bench config show`: prints an algorithm's resolved configuration (preset, then `--set`
//! overrides) as TOML.

use agents::config::{AgentConfig, Algo, Preset};

#[derive(clap::Subcommand, Debug)]
pub enum ConfigCmd {
    /// Print the resolved configuration of an algorithm and preset as TOML.
    Show {
        /// lvm, dreamer or slac.
        #[arg(long)]
        algo: String,
        /// paper, cpu or smoke.
        #[arg(long, default_value = "cpu")]
        preset: String,
        /// Dotted overrides, e.g. `--set lvm.traj_num=8` (repeatable).
        #[arg(long = "set")]
        overrides: Vec<String>,
        /// cpu or cuda (same as `--set device=...`).
        #[arg(long)]
        device: Option<String>,
    },
}

/// The config `bench` would run with; shared with other commands that take the same flags.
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
    let mut all: Vec<String> = device
        .map(|d| format!("device=\"{d}\""))
        .into_iter()
        .collect();
    all.extend(overrides.iter().cloned());
    AgentConfig::preset(algo, preset)
        .with_overrides(&all)
        .map_err(|e| anyhow::anyhow!("--set: {e}"))
}

pub fn run(cmd: ConfigCmd) -> anyhow::Result<()> {
    match cmd {
        ConfigCmd::Show {
            algo,
            preset,
            overrides,
            device,
        } => {
            let cfg = resolve(&algo, &preset, device.as_deref(), &overrides)?;
            print!("{}", cfg.to_toml()?);
            Ok(())
        }
    }
}
