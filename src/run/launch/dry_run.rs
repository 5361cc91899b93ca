//! `bench run --dry-run`: the jobs, and how long they will take, from a short calibration of
//! each algorithm on this machine (`estimate.rs`); nothing is written. With `--resume`, only
//! the jobs a resume would run.

use crate::run::job::estimate::{self, human};
use crate::run::plan::Plan;
use anyhow::Result;
use std::path::Path;

/// Lists the jobs of `plan` (only those in `pending`, when given) with their estimates.
pub fn print(plan: &Plan, out: &Path, workers: usize, pending: Option<&[usize]>) -> Result<()> {
    let all: Vec<usize> = (0..plan.jobs.len()).collect();
    let listed = pending.unwrap_or(&all);
    eprintln!(
        "calibrating: timing a few env steps and updates of each algorithm here (seconds per \
         algorithm; about a minute at paper sizes)..."
    );
    let calibration = estimate::calibrate(plan, workers);
    let per_job: Option<Vec<f64>> = calibration.as_ref().ok().and_then(|cal| {
        listed
            .iter()
            .map(|&i| estimate::estimate_job_seconds(plan, &plan.jobs[i], cal).ok())
            .collect()
    });
    if pending.is_some() {
        println!(
            "--resume: {} of {} jobs are finished and left out",
            plan.jobs.len() - listed.len(),
            plan.jobs.len()
        );
    }
    println!(
        "{} jobs into {} ({} at a time, {} libtorch threads each; {} env steps each):",
        listed.len(),
        out.display(),
        workers,
        plan.threads_per_job,
        plan.harness.steps
    );
    let width = plan
        .jobs
        .iter()
        .map(|j| j.label().len())
        .max()
        .unwrap_or(0)
        .max(8);
    for (k, &i) in listed.iter().enumerate() {
        let j = &plan.jobs[i];
        let est = per_job
            .as_ref()
            .map_or_else(String::new, |s| format!("  ~{}", human(s[k])));
        println!(
            "  {i:>3}  {:<width$} seed {:<3} {:<12} -> {}{est}",
            j.label(),
            j.seed,
            j.scenario,
            j.dir
        );
    }
    match (&calibration, &per_job) {
        (Ok(cal), Some(secs)) => {
            let total: f64 = secs.iter().sum();
            // In the order `bench run` starts them: longest first (`order.rs`).
            let started: Vec<f64> =
                super::order::by_length(&(0..secs.len()).collect::<Vec<_>>(), secs)
                    .into_iter()
                    .map(|k| secs[k])
                    .collect();
            println!(
                "estimated time: {} of work in all; about {} wall time at {} job(s) at a time, \
                 the longest started first",
                human(total),
                human(estimate::makespan(&started, workers)),
                workers
            );
            println!(
                "how: each job's schedule (env steps, decisions, pretraining and training \
                 updates, evaluation episodes counted at their full length) times costs \
                 measured just now on this machine ({}, adapter {}):",
                crate::machine::cpu().0,
                plan.harness.render_adapter
            );
            for line in &cal.method {
                println!("  {line}");
            }
            if workers > 1 {
                println!(
                    "  the updates were timed side by side, as the jobs will run; the env \
                     steps and decisions (a few per cent of a job) alone"
                );
            }
        }
        (Err(e), _) => println!("estimated time: unknown (calibration failed: {e:#})"),
        (Ok(_), None) => println!("estimated time: unknown (a job's schedule did not resolve)"),
    }
    Ok(())
}
