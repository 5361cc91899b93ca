//! `bench config show`: prints the resolved configuration of one or more algorithms (preset,
//! then `--set` overrides) and the harness's `run.*` settings, as TOML, exactly as `bench run`
//! would resolve them. Each numeric setting carries its documented range as a comment
//! (`lr = 0.001  # > 0`): the ranges `bench run`, `run-job`, `eval` and `config show` check.

use crate::run::plan::settings::Settings;
use crate::run::plan::variant;
use crate::run::plan::HarnessConfig;
use agents::config::{AgentConfig, Algo, Preset};

#[derive(clap::Subcommand, Debug)]
pub enum ConfigCmd {
    /// Print the resolved configuration of algorithms and a preset as TOML.
    Show {
        /// lvm, dreamer, dreamerv3 or slac, or several, comma-separated (one comparison).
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
    Ok(with_ranges(&toml::to_string(&shown)?, configs))
}

/// `text` (the TOML `show` prints) with each numeric setting's range appended as a comment,
/// found by the table it is under: `[run]`, or `[agents.LABEL...]` and that config's ranges.
fn with_ranges(text: &str, configs: &[(String, AgentConfig)]) -> String {
    let run_ranges = [("", HarnessConfig::RANGES)];
    let mut sections: Vec<agents::ranges::Section> = Vec::new();
    let mut prefix = String::new();
    let mut out = String::new();
    for line in text.lines() {
        out.push_str(line);
        if let Some(header) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            (sections, prefix) = table_ranges(header, configs, &run_ranges);
        } else if let Some((key, _)) = line.split_once(" = ") {
            let dotted = format!("{prefix}{}", key.trim());
            if let Some(s) = agents::ranges::range_of(&sections, &dotted) {
                out.push_str(&format!("  # {}", s.describe()));
            }
        }
        out.push('\n');
    }
    out
}

/// The ranges that hold under the table `header`, and the key prefix within them.
fn table_ranges(
    header: &str,
    configs: &[(String, AgentConfig)],
    run_ranges: &[agents::ranges::Section],
) -> (Vec<agents::ranges::Section>, String) {
    if header == "run" {
        return (run_ranges.to_vec(), String::new());
    }
    let Some(rest) = header.strip_prefix("agents.") else {
        return (Vec::new(), String::new());
    };
    // A label TOML had to quote (`"a.b"`) is matched whole; others end at the first dot.
    let found = configs.iter().find_map(|(label, cfg)| {
        let quoted = format!("\"{label}\"");
        [label.as_str(), quoted.as_str()]
            .iter()
            .find_map(|l| rest.strip_prefix(l))
            .filter(|tail| tail.is_empty() || tail.starts_with('.'))
            .map(|tail| (cfg, tail.trim_start_matches('.').to_string()))
    });
    match found {
        Some((cfg, tail)) if tail.is_empty() => (cfg.ranges(), String::new()),
        Some((cfg, tail)) => (cfg.ranges(), format!("{tail}.")),
        None => (Vec::new(), String::new()),
    }
}
