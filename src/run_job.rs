//! `bench run-job DIR --index I`: exactly job I of the run in DIR, in this process, resuming
//! from its checkpoint when it has one. Slurm array tasks call it (`slurm/array.sbatch`),
//! and so can anything else, by hand or from another scheduler. A finished job is a no-op
//! that says so; a job another process is running is refused (the job's lock). SIGTERM
//! stops the job at its next episode boundary with a checkpoint (`run::stop`).

use crate::run::plan::{RunFile, RUN_FILE};
use crate::run::{job, progress, state, stop};
use anyhow::{bail, Result};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct RunJobArgs {
    /// A run directory (`bench run ... --emit slurm` or `bench run` made it).
    pub dir: PathBuf,
    /// The job's index in the run's plan, from 0 (`bench run --dry-run` and
    /// `slurm/README.md` list them).
    #[arg(long)]
    pub index: usize,
}

/// The run file of `dir`, with errors that say what `dir` is instead.
pub fn read_run(dir: &Path) -> Result<RunFile> {
    if !dir.is_dir() {
        bail!("{}: no such run directory", dir.display());
    }
    if !dir.join(RUN_FILE).is_file() {
        bail!(
            "{} is not a bench run: it has no {RUN_FILE} (`bench run ... --emit slurm` or \
             `bench run` makes one)",
            dir.display()
        );
    }
    RunFile::read(dir)
}

/// Whether the job in `job_dir` has finished (its checkpoint says so).
pub fn finished(job_dir: &Path) -> Result<bool> {
    match state::find(job_dir)? {
        Some(checkpoint) => checkpoint_says_finished(&checkpoint),
        None => Ok(false),
    }
}

fn checkpoint_says_finished(checkpoint: &Path) -> Result<bool> {
    Ok(state::read(checkpoint)?.counters.finished)
}

/// Whether the job in `job_dir` has finished, as far as its folder shows. Its checkpoint says
/// so where it has one. A committed run has none (checkpoints are never committed), so a
/// folder without any is judged by its evaluations: see [`final_evaluation_written`].
pub fn finished_as_shown(job_dir: &Path, steps: u64) -> Result<bool> {
    // One `find`: it verifies the checkpoint's CRCs, which reads every file of it.
    match state::find(job_dir)? {
        Some(checkpoint) => checkpoint_says_finished(&checkpoint),
        None => final_evaluation_written(job_dir, steps),
    }
}

/// Whether `eval.csv` ends with the final evaluation: the only one taken at or past `steps`
/// env steps.
pub fn final_evaluation_written(job_dir: &Path, steps: u64) -> Result<bool> {
    let path = job_dir.join("eval.csv");
    if !path.is_file() {
        return Ok(false);
    }
    let evals = crate::records::read::<crate::records::EvalRow>(&path)?;
    Ok(evals.rows.last().is_some_and(|row| row.env_step >= steps))
}

pub fn run(args: RunJobArgs) -> Result<()> {
    // One Mesa rasteriser thread, as `bench run` gives its workers (`run::pool`), unless set:
    // the job then renders and trains the same wherever it runs. Set before any thread starts.
    if std::env::var_os("LP_NUM_THREADS").is_none() {
        std::env::set_var("LP_NUM_THREADS", "1");
    }
    let file = read_run(&args.dir)?;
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
    if finished(&args.dir.join(&job.dir))? {
        println!(
            "job {} ({}) is already finished: nothing to do",
            args.index, job.dir
        );
        return Ok(());
    }
    stop::install_sigterm_handler()?;
    progress::silence();
    log::info!(
        "{}: job {} of {} in {}",
        job.dir,
        args.index,
        jobs.len(),
        args.dir.display()
    );
    job::run(&args.dir, &file.plan, args.index)
}
