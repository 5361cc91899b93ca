//! `bench perf train`: world-model and imagination update timings.
//! Owned by the agents work (issue 3); placeholder until it lands.

#[derive(clap::Args, Debug)]
pub struct PerfTrainArgs {
    #[arg(long = "B", default_value_t = 16)]
    pub batch: usize,
    #[arg(long = "T", default_value_t = 50)]
    pub seq_len: usize,
    #[arg(long)]
    pub json: bool,
}

pub fn run(_args: PerfTrainArgs) -> anyhow::Result<()> {
    anyhow::bail!("`bench perf train` is not implemented yet (issue 3)")
}
