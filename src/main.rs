//! `bench`: the command-line front end. Wires the `sim` and `agents` crates together.

mod config_cmd;
mod io;
mod perf_sim;
mod perf_train;
mod scenarios_cmd;
mod sim_cmd;

use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "bench",
    version,
    about = "LVM / Dreamer / SLAC driving benchmark"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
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
enum PerfCmd {
    /// Env-steps/s with and without the camera.
    Sim(perf_sim::PerfSimArgs),
    /// Seconds per world-model and imagination update.
    Train(perf_train::PerfTrainArgs),
}

fn main() {
    sim::render::prepare_headless_environment();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Sim(args) => sim_cmd::run(args),
        Command::Scenarios { cmd } => scenarios_cmd::run(cmd),
        Command::Perf { what } => match what {
            PerfCmd::Sim(args) => perf_sim::run(args),
            PerfCmd::Train(args) => perf_train::run(args),
        },
        Command::Config { cmd } => config_cmd::run(cmd),
        Command::Doctor => sim_cmd::doctor(),
    };
    if let Err(err) = result {
        eprintln!("error: {err:#}");
        std::process::exit(1);
    }
}
