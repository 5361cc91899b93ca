//! `bench config show`: prints an algorithm's resolved configuration as TOML.
//! Owned by the agents work (issue 3); placeholder until it lands.

#[derive(clap::Subcommand, Debug)]
pub enum ConfigCmd {
    /// Print the resolved configuration of an algorithm and preset as TOML.
    Show {
        #[arg(long)]
        algo: String,
        #[arg(long, default_value = "cpu")]
        preset: String,
        #[arg(long = "set")]
        overrides: Vec<String>,
    },
}

pub fn run(cmd: ConfigCmd) -> anyhow::Result<()> {
    match cmd {
        ConfigCmd::Show { .. } => anyhow::bail!("`bench config` is not implemented yet (issue 3)"),
    }
}
