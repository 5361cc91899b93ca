//! `bench status DIR`: where each job of a run stands, read from the run directory alone,
//! so it is the same for a local `bench run` and a Slurm array: done (its checkpoint says
//! finished, or, in a run committed without checkpoints, its final evaluation is written), running (a process holds its lock), failed (started, neither done nor running:
//! its last log line says why) or not started; the env steps done and the run's share.

use crate::run::job::JOB_LOG;
use crate::run::launch::{lock, resume, run_dir};
use crate::run::state;
use anyhow::Result;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct StatusArgs {
    /// A run directory.
    pub dir: PathBuf,
}

#[derive(Clone, Debug, PartialEq)]
pub enum State {
    Done,
    /// Who holds the lock.
    Running(String),
    /// The job log's last line.
    Failed(String),
    NotStarted,
}

#[derive(Clone, Debug, PartialEq)]
pub struct JobStatus {
    pub state: State,
    /// Env steps done: the last `curve.csv` row's (a finished job: all of them).
    pub env_steps: u64,
    /// Env step of the checkpoint the job would resume from.
    pub checkpoint_step: Option<u64>,
}

/// The env step of the last complete row of a job's `curve.csv` (0 without one).
fn last_curve_step(job_dir: &Path) -> u64 {
    let Ok(text) = std::fs::read_to_string(job_dir.join("curve.csv")) else {
        return 0;
    };
    let complete = match text.rfind('\n') {
        Some(end) => &text[..end],
        None => return 0,
    };
    complete
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next()?.parse::<u64>().ok())
        .last()
        .unwrap_or(0)
}

fn last_log_line(job_dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(job_dir.join(JOB_LOG)).ok()?;
    text.lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .map(str::to_string)
}

pub fn job_status(job_dir: &Path, total_steps: u64) -> Result<JobStatus> {
    let running = lock::holder(job_dir)?;
    // A job being written may show a checkpoint mid-rename; the lock holder is the truth then.
    let ckpt = match state::find(job_dir) {
        Ok(found) => found.map(|c| state::read(&c)).transpose().ok().flatten(),
        Err(_) if running.is_some() => None,
        Err(e) => return Err(e),
    };
    let checkpoint_step = ckpt.as_ref().map(|s| s.counters.env_step);
    if ckpt.as_ref().is_some_and(|s| s.counters.finished) {
        return Ok(JobStatus {
            state: State::Done,
            env_steps: total_steps,
            checkpoint_step,
        });
    }
    // A committed run has no checkpoints: its evaluations show which jobs ended.
    if ckpt.is_none()
        && running.is_none()
        && resume::final_evaluation_written(job_dir, total_steps)?
    {
        return Ok(JobStatus {
            state: State::Done,
            env_steps: total_steps,
            checkpoint_step,
        });
    }
    let env_steps = last_curve_step(job_dir).max(checkpoint_step.unwrap_or(0));
    let state = match (running, last_log_line(job_dir)) {
        (Some(who), _) => State::Running(who),
        (None, Some(line)) => State::Failed(line),
        (None, None) if checkpoint_step.is_some() || env_steps > 0 => {
            State::Failed("(no job.log)".into())
        }
        (None, None) => State::NotStarted,
    };
    Ok(JobStatus {
        state,
        env_steps,
        checkpoint_step,
    })
}

pub fn run(args: StatusArgs) -> Result<()> {
    let file = run_dir::read(&args.dir)?;
    // Shown all the same (status only reads), with why the other commands refuse the run.
    let edited = crate::run::plan::recorded::read_checked(&args.dir).err();
    if let Some(e) = &edited {
        log::warn!(
            "{e:#}\nbench run-job, --resume and eval refuse this run; its jobs below are \
             judged against the plan as it reads now"
        );
    }
    let plan = &file.plan;
    let total = plan.harness.steps;
    println!(
        "{}: {} jobs of {total} env steps",
        args.dir.display(),
        plan.jobs.len()
    );
    let width = plan.jobs.iter().map(|j| j.dir.len()).max().unwrap_or(0);
    let (mut done, mut running, mut failed, mut waiting, mut steps) = (0, 0, 0, 0, 0u64);
    for (i, job) in plan.jobs.iter().enumerate() {
        let s = job_status(&args.dir.join(&job.dir), total)?;
        steps += s.env_steps.min(total);
        let resumes = s.checkpoint_step.map_or("no checkpoint".to_string(), |c| {
            format!("checkpoint at {c}")
        });
        let (name, detail) = match &s.state {
            State::Done => {
                done += 1;
                ("done", String::new())
            }
            State::Running(who) => {
                running += 1;
                ("running", format!("{resumes}; {who}"))
            }
            State::Failed(_) if edited.is_some() && s.env_steps >= total => {
                failed += 1;
                (
                    "edited",
                    format!("{resumes}; trained past the plan's {total} steps: run.toml changed"),
                )
            }
            State::Failed(line) => {
                failed += 1;
                ("failed", format!("{resumes}; last log line: {line}"))
            }
            State::NotStarted => {
                waiting += 1;
                ("not started", String::new())
            }
        };
        println!(
            "  {i:>3}  {:<width$}  {name:<11}  {:>8}/{total}  {detail}",
            job.dir, s.env_steps
        );
    }
    let all = total * plan.jobs.len() as u64;
    println!(
        "{done} done, {running} running, {failed} failed, {waiting} not started; \
         {steps} of {all} env steps ({:.1} %)",
        100.0 * steps as f64 / all.max(1) as f64
    );
    Ok(())
}
