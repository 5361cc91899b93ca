//! `bench run-job DIR --index I`: exactly job I of the run in DIR, in this process, resuming
//! from its checkpoint when it has one. Slurm array tasks call it (`slurm/array.sbatch`),
//! and so can anything else, by hand or from another scheduler. A finished job is a no-op
//! that says so; a job another process is running is refused (the job's lock). SIGTERM or
//! SIGINT stops the job at its next episode boundary with a checkpoint (`run::job::stop`).

use crate::run::job::{progress, stop};
use crate::run::launch::{self, resume, run_dir};
use crate::run::plan::RUN_FILE;
use anyhow::{bail, Result};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct RunJobArgs {
    /// A run directory (`bench run ... --emit slurm` or `bench run` made it).
    pub dir: PathBuf,
    /// The job's index in the run's plan, from 0 (`bench run --dry-run` and
    /// `slurm/README.md` list them).
    #[arg(long)]
    pub index: usize,
}

pub fn run(args: RunJobArgs) -> Result<()> {
    // One Mesa rasteriser thread, as `bench run` gives its workers (`run::pool`), unless set:
    // the job then renders and trains the same wherever it runs. Set before any thread starts.
    if std::env::var_os("LP_NUM_THREADS").is_none() {
        std::env::set_var("LP_NUM_THREADS", "1");
    }
    let file = run_dir::read_checked(&args.dir)?;
    let jobs = &file.plan.jobs;
    let Some(job) = jobs.get(args.index) else {
        bail!(
            "--index {} is out of range: {} has {} jobs, indices 0 to {}",
            args.index,
            args.dir.join(RUN_FILE).display(),
            jobs.len(),
            jobs.len().saturating_sub(1)
        );
    };
    // Judged as `bench run --resume` judges it: a job whose checkpoint is gone after it
    // made progress or finished is refused, never rerun from scratch over its results.
    match resume::standing(&args.dir, job, file.plan.harness.steps) {
        resume::Standing::Finished => {
            println!(
                "job {} ({}) is already finished: nothing to do",
                args.index, job.dir
            );
            return Ok(());
        }
        resume::Standing::Refused(why) => bail!("{why}"),
        resume::Standing::Pending => {}
    }
    stop::install_stop_handlers()?;
    progress::silence();
    log::info!(
        "{}: job {} of {} in {}",
        job.dir,
        args.index,
        jobs.len(),
        args.dir.display()
    );
    launch::run_job(&args.dir, &file.plan, args.index)
}
