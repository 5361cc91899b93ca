//! `bench`: the command-line front end. Wires the `sim` and `agents` crates together.

mod config_cmd;
mod eval_cmd;
mod io;
mod logging;
mod perf_sim;
mod perf_train;
mod report;
mod run;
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
    /// How much to log on stderr.
    #[arg(long, global = true, value_enum, default_value_t = logging::LogLevel::Info)]
    log_level: logging::LogLevel,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Train algorithms × scenarios × seeds, one worker process per job.
    Run(run::RunArgs),
    /// Re-evaluate the saved checkpoints of a run.
    Eval(eval_cmd::EvalArgs),
    /// Summarise a run: summary.csv, summary.md, curves.png, curves.svg.
    Report(report::ReportArgs),
    /// One job of a run (started by `bench run`).
    #[command(hide = true)]
    Worker(run::WorkerArgs),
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
    logging::init(cli.log_level);
    let result = match cli.command {
        Command::Run(args) => run::run(args, cli.log_level),
        Command::Eval(args) => eval_cmd::run(args),
        Command::Report(args) => report::run(args),
        Command::Worker(args) => run::worker(args),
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
