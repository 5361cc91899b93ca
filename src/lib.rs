//! `bench`: the command-line front end, as a library so that fuzz targets (`fuzz/`) drive the
//! very argument parsing and plan resolution the binary uses. `src/main.rs` only calls
//! [`execute`].

mod config_cmd;
mod eval_cmd;
mod io;
pub mod logging;
pub mod machine;
mod perf_peak;
mod perf_sim;
mod perf_train;
pub mod process;
pub mod records;
mod report;
pub mod run;
mod run_job;
mod scenarios_cmd;
mod sim_cmd;
mod status_cmd;

use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "bench",
    version,
    about = "LVM / Dreamer / DreamerV3 / SLAC driving benchmark"
)]
pub struct Cli {
    /// How much to log on stderr.
    #[arg(long, global = true, value_enum, default_value_t = logging::LogLevel::Info)]
    pub log_level: logging::LogLevel,
    /// Which adapter draws the camera: `software` (Mesa lavapipe, the default: the same
    /// pixels on every machine) or `hardware` (a GPU where there is one: other pixels). Also
    /// BENCH_RENDER_ADAPTER; a run records its choice as `run.render_adapter`.
    #[arg(long, global = true)]
    pub render_adapter: Option<sim::render::AdapterChoice>,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Train algorithms × scenarios × seeds, one worker process per job.
    Run(run::RunArgs),
    /// Re-evaluate the saved checkpoints of a run.
    Eval(eval_cmd::EvalArgs),
    /// Summarise a run: summary.csv, summary.md, curves.png, curves.svg.
    Report(report::ReportArgs),
    /// One job of a run (started by `bench run`).
    #[command(hide = true)]
    Worker(run::WorkerArgs),
    /// Run exactly one job of a run directory, resuming from its checkpoint (Slurm array
    /// tasks call this).
    RunJob(run_job::RunJobArgs),
    /// Where each job of a run stands: done, running, failed or not started.
    Status(status_cmd::StatusArgs),
    /// Run the simulator with a scripted policy; optionally write a filmstrip of camera frames.
    Sim(sim_cmd::SimArgs),
    /// List, show or validate scenario files.
    Scenarios {
        #[command(subcommand)]
        cmd: scenarios_cmd::ScenariosCmd,
    },
    /// Throughput benchmarks.
    Perf {
        #[command(subcommand)]
        what: PerfCmd,
    },
    /// Agent configurations (presets and overrides).
    Config {
        #[command(subcommand)]
        cmd: config_cmd::ConfigCmd,
    },
    /// Check that headless rendering works and print the adapter.
    Doctor,
}

#[derive(Subcommand, Debug)]
pub enum PerfCmd {
    /// Env-steps/s with and without the camera.
    Sim(perf_sim::PerfSimArgs),
    /// Seconds per world-model and imagination update.
    Train(perf_train::PerfTrainArgs),
    /// The machine's achievable GFLOP/s: large fp32 and bf16 matmuls and convs.
    Peak(perf_peak::PerfPeakArgs),
}

/// The environment variable that chooses the render adapter when `--render-adapter` is not given.
pub const RENDER_ADAPTER_VAR: &str = "BENCH_RENDER_ADAPTER";

/// `--render-adapter`, else `BENCH_RENDER_ADAPTER`, else none (the command's own default).
fn requested_adapter(cli: &Cli) -> anyhow::Result<Option<sim::render::AdapterChoice>> {
    if cli.render_adapter.is_some() {
        return Ok(cli.render_adapter);
    }
    match std::env::var(RENDER_ADAPTER_VAR) {
        Ok(v) if !v.trim().is_empty() => v
            .parse()
            .map(Some)
            .map_err(|e| anyhow::anyhow!("{RENDER_ADAPTER_VAR}: {e}")),
        _ => Ok(None),
    }
}

/// Runs one parsed command line.
pub fn execute(cli: Cli) -> anyhow::Result<()> {
    let adapter = requested_adapter(&cli)?;
    if !matches!(
        cli.command,
        Command::Worker(_) | Command::Run(_) | Command::Eval(_)
    ) {
        // Run and eval take the run's own choice (`run.render_adapter`).
        sim::render::set_adapter_choice(adapter.unwrap_or_default())?;
    }
    match cli.command {
        Command::Run(mut args) => {
            args.render_adapter = adapter;
            run::run(args, cli.log_level)
        }
        Command::Eval(args) => eval_cmd::run(args, adapter),
        Command::Report(args) => report::run(args),
        Command::Worker(args) => run::worker(args),
        Command::RunJob(args) => run_job::run(args),
        Command::Status(args) => status_cmd::run(args),
        Command::Sim(args) => sim_cmd::run(args),
        Command::Scenarios { cmd } => scenarios_cmd::run(cmd),
        Command::Perf { what } => match what {
            PerfCmd::Sim(args) => perf_sim::run(args),
            PerfCmd::Train(args) => perf_train::run(args),
            PerfCmd::Peak(args) => perf_peak::run(args),
        },
        Command::Config { cmd } => config_cmd::run(cmd),
        Command::Doctor => sim_cmd::doctor(),
    }
}

#[cfg(test)]
mod tests {
    use super::Cli;
    use clap::CommandFactory;

    /// The `--algo` help of `run` and `config show` names every registered algorithm (the
    /// help is text clap takes at compile time, so this keeps it in step with the registry).
    #[test]
    fn the_algo_help_names_every_registered_algorithm() {
        let mut cli = Cli::command();
        for path in [&["run"][..], &["config", "show"]] {
            let mut cmd = &mut cli;
            for name in path {
                cmd = cmd
                    .find_subcommand_mut(name)
                    .expect("the subcommand exists");
            }
            let help = cmd.render_long_help().to_string();
            let words: Vec<&str> = help.split(|c: char| !c.is_ascii_alphanumeric()).collect();
            for algo in agents::config::Algo::ALL {
                let name = algo.to_string();
                assert!(
                    words.contains(&name.as_str()),
                    "`bench {}` --algo help leaves out {name}:\n{help}",
                    path.join(" ")
                );
            }
        }
    }
}
