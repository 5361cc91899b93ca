//! What `--resume` does with each job of an existing run: continue it, leave it (finished), or
//! refuse it with the reason and the fix, so that one damaged job never stops the others and
//! no job with results is ever restarted from scratch without being asked (`--restart`).

use crate::run::plan::{Job, Plan};
use crate::run::state;
use anyhow::{bail, Context, Result};
use std::path::Path;

/// Where one job stands on `--resume`.
#[derive(Debug, PartialEq)]
pub enum Standing {
    Finished,
    /// To run: from its checkpoint, or from scratch when it never wrote one.
    Pending,
    /// Not run, with the reason and what to do (the job is named in the text).
    Refused(String),
}

const CSVS: [&str; 3] = ["curve.csv", "eval.csv", "train.csv"];

/// The standing of `job` in the run folder `out` of a plan of `steps` env steps per job.
pub fn standing(out: &Path, job: &Job, steps: u64) -> Standing {
    let dir = out.join(&job.dir);
    let restart = format!("`--restart {}` reruns it from scratch", job.dir);
    let ckpt = match state::find(&dir) {
        Ok(Some(c)) => c,
        // An unreadable eval.csv shows nothing finished; a rerun rewrites it.
        Ok(None)
            if state::marked_done(&dir)
                || final_evaluation_written(&dir, steps).unwrap_or(false) =>
        {
            return Standing::Refused(format!(
                "{}: the job finished ({}) but its checkpoint is gone, so its results cannot \
                 be checked against it, and restarting it would overwrite them; {restart}",
                job.dir,
                if state::marked_done(&dir) {
                    format!("{} exists", state::DONE_FILE)
                } else {
                    "eval.csv holds its final evaluation".to_string()
                }
            ))
        }
        Ok(None) if state::made_progress(&dir) => {
            return Standing::Refused(format!(
                "{}: its checkpoint is gone ({} exists, so the job had written one), and \
                 restarting it from scratch would overwrite its results; {restart}",
                job.dir,
                state::MADE_FILE
            ))
        }
        Ok(None) => return Standing::Pending,
        Err(e) => return Standing::Refused(format!("{}: {e:#}, or {restart}", job.dir)),
    };
    let st = match state::read(&ckpt) {
        Ok(st) => st,
        Err(e) => return Standing::Refused(format!("{}: {e:#}; {restart}", job.dir)),
    };
    if !st.counters.finished {
        return Standing::Pending;
    }
    match repair_finished_csvs(&dir, &st.csv) {
        Ok(()) => Standing::Finished,
        Err(e) => Standing::Refused(format!("{}: {e:#}; {restart}", job.dir)),
    }
}

/// A finished job's CSVs against the lengths its last checkpoint recorded: bytes past them (a
/// torn or extra line) are cut off; a file shorter than recorded lost rows, which only a
/// rerun brings back.
fn repair_finished_csvs(dir: &Path, lengths: &state::CsvLengths) -> Result<()> {
    for (name, want) in CSVS
        .iter()
        .zip([lengths.curve, lengths.eval, lengths.train])
    {
        let path = dir.join(name);
        let have = std::fs::metadata(&path)
            .with_context(|| format!("{} (of a finished job)", path.display()))?
            .len();
        if have < want {
            bail!(
                "{} has {have} bytes but the job's final checkpoint recorded {want}: it was \
                 cut or damaged after the job finished",
                path.display()
            );
        }
        if have > want {
            std::fs::OpenOptions::new()
                .write(true)
                .open(&path)
                .and_then(|f| f.set_len(want))
                .with_context(|| format!("cutting back {}", path.display()))?;
            log::warn!(
                "{}: cut back from {have} to the {want} bytes the job's final checkpoint \
                 recorded (a torn or extra line after the job finished)",
                path.display()
            );
        }
    }
    Ok(())
}

/// `--restart JOB,...`: checks that every name is a job of the plan, then deletes those job
/// folders so that the jobs run from scratch.
pub fn restart(out: &Path, plan: &Plan, names: &[String]) -> Result<()> {
    for name in names {
        let name = name.trim().trim_end_matches('/');
        if !plan.jobs.iter().any(|j| j.dir == name) {
            let known: Vec<&str> = plan.jobs.iter().take(12).map(|j| j.dir.as_str()).collect();
            bail!(
                "--restart `{name}`: no such job in {}; its jobs are {}{}",
                out.display(),
                known.join(", "),
                if plan.jobs.len() > known.len() {
                    ", ..."
                } else {
                    ""
                }
            );
        }
    }
    for name in names {
        let dir = out.join(name.trim().trim_end_matches('/'));
        if let Some(who) = super::lock::holder(&dir)? {
            bail!(
                "--restart {}: the job is running ({who}); a running job is never deleted: \
                 wait for it to end, or stop it, then run this again",
                name.trim()
            );
        }
    }
    for name in names {
        let dir = out.join(name.trim().trim_end_matches('/'));
        if dir.exists() {
            std::fs::remove_dir_all(&dir)
                .with_context(|| format!("--restart: removing {}", dir.display()))?;
        }
        log::warn!("{}: restarted from scratch (--restart)", name.trim());
    }
    Ok(())
}

/// Whether no job of `plan` in `out` has written a checkpoint: then the folder holds nothing
/// a resume would keep, and the corrected command can start over.
pub fn no_progress(out: &Path, plan: &Plan) -> bool {
    plan.jobs
        .iter()
        .all(|j| !state::made_progress(&out.join(&j.dir)))
}

fn checkpoint_says_finished(checkpoint: &Path) -> Result<bool> {
    Ok(state::read(checkpoint)?.counters.finished)
}

/// Whether the job in `job_dir` has finished, as far as its folder shows. Its checkpoint says
/// so where it has one. A committed run has none (checkpoints are never committed), so a
/// folder without any is judged by its evaluations: see [`final_evaluation_written`] (its
/// done marker alone does not show it finished as a report reads it, but is enough for
/// [`standing`] to refuse rerunning it over its results).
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
