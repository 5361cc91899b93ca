//! `bench run`: resolves the plan (algorithms × scenarios × seeds), writes `run.toml`, and
//! runs every job in a worker process (`bench worker`, hidden), `--jobs` at a time.
//!
//! In one-way stages, each a folder, each above the last: `plan` (the command line → a
//! [`plan::Plan`], every setting through one route), `job` (a plan and a job index → the
//! job's context, shared by the worker, `bench run-job` and `bench eval`, and the Algorithm 1
//! loop), `launch` (the worker pool, `--resume`, the job lock, `--dry-run`, Slurm). Under
//! them all: a job's checkpoint (`state`, `fault`) and the env protocol (`episode`,
//! `actions`). This file is the two subcommands, a leaf.

pub mod actions;
pub mod episode;
pub mod fault;
pub mod job;
pub mod launch;
pub mod plan;
pub mod state;

use crate::logging::LogLevel;
use anyhow::Result;
pub use plan::args::RunArgs;
pub use plan::resolve::resolve_plan;
use plan::RunFile;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct WorkerArgs {
    #[arg(long)]
    pub run: PathBuf,
    #[arg(long)]
    pub job: usize,
}

/// `bench run`.
pub fn run(args: RunArgs, log_level: LogLevel) -> Result<()> {
    let plan = resolve_plan(&args)?;
    launch::start(&args, &plan, log_level)
}

/// `bench worker`: one job, in its own process.
pub fn worker(args: WorkerArgs) -> Result<()> {
    launch::pool::exit_when_parent_dies();
    job::stop::install_stop_handlers()?;
    let file = RunFile::read(&args.run)?;
    match launch::run_job(&args.run, &file.plan, args.job) {
        Err(err) if job::stop::is_stop(&err) => {
            // Said as the job's news, not as an error: `bench run` counts it as stopped.
            log::warn!("{err}");
            std::process::exit(job::stop::STOPPED_EXIT)
        }
        other => other,
    }
}
