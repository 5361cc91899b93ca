//! The third stage of `bench run`: launching a plan's jobs, above the plan and the job: the
//! pool of worker processes (`pool`), what `--resume` does with each job (`resume`), the
//! per-job lock that every way of running a job takes (`lock`, in [`run_job`]), the job list
//! with time estimates of `--dry-run` (`dry_run`), the sbatch array of `--emit slurm`
//! (`slurm`), and the run directory itself (`run_dir`).

pub mod dry_run;
pub mod lock;
pub mod order;
pub mod pool;
pub mod resume;
pub mod run_dir;
pub mod slurm;

use super::job::{self, JOB_LOG};
use super::plan::args::RunArgs;
use super::plan::{Plan, RunFile, RUN_FILE};
use crate::logging::LogLevel;
use crate::machine::Machine;
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// Runs job `index` of the plan in `run_dir`, holding the job's lock throughout: every way
/// of running a job (a `bench run` worker, `bench run-job`) comes through here.
pub fn run_job(run_dir: &Path, plan: &Plan, index: usize) -> Result<()> {
    let job = plan.job(index)?;
    let dir = run_dir.join(&job.dir);
    let _lock = lock::acquire(&dir, &job.dir)?;
    crate::logging::also_to_file(&dir.join(JOB_LOG))?;
    let result = job::run(run_dir, plan, index);
    if let Err(e) = &result {
        crate::logging::to_file_only(&format!("ERROR job failed: {e:#}"));
    }
    result
}

fn default_out(args: &RunArgs) -> PathBuf {
    let mut names: Vec<String> = args.algo.iter().map(|a| a.trim().to_string()).collect();
    if names.is_empty() {
        // A run of variants alone is named after them.
        names = args
            .variants
            .iter()
            .map(|v| v.split('=').next().unwrap_or_default().trim().to_string())
            .collect();
    }
    PathBuf::from("results").join(format!("{}-{}", names.join("-"), args.preset))
}

/// What can be checked before the output directory is made: the device the networks run on
/// and the adapter that draws the camera. Returns the machine, for run.toml.
fn preflight(plan: &Plan) -> Result<Machine> {
    if let Some(cfg) = plan.agents.values().next() {
        cfg.device
            .resolve()
            .map_err(|e| anyhow::anyhow!("--device {}: {e}", plan.torch_device()))?;
    }
    sim::render::set_adapter_choice(plan.harness.render_adapter)?;
    let machine = Machine::probe(plan.threads_per_job, &plan.torch_device(), true);
    if let Some(e) = &machine.render_error {
        bail!("the camera cannot be drawn: {e}");
    }
    Ok(machine)
}

/// Launches the jobs of `plan`, as `args` asks: lists them (`--dry-run`), writes them out for
/// Slurm (`--emit`), or runs them here in worker processes, new or resumed.
pub fn start(args: &RunArgs, plan: &Plan, log_level: LogLevel) -> Result<()> {
    let out = args.out.clone().unwrap_or_else(|| default_out(args));
    let fit = (crate::machine::cores() / plan.threads_per_job.max(1) as usize).max(1);
    let workers = args.jobs.unwrap_or(fit).clamp(1, plan.jobs.len());
    if args.jobs == Some(0) {
        bail!("--jobs must be >= 1");
    }
    if !args.slurm_opts.is_empty() && args.emit.is_none() {
        bail!("--slurm-opt only applies with --emit slurm");
    }
    if args.dry_run {
        let pending = if args.resume {
            Some(resume_preview(&out, plan)?)
        } else {
            None
        };
        return dry_run::print(plan, &out, workers, pending.as_deref());
    }
    if let Some(emit) = args.emit {
        return slurm::emit(emit, args, plan, &out);
    }
    if workers * plan.threads_per_job as usize > crate::machine::cores() {
        log::warn!(
            "{workers} jobs × {} threads exceed the {} cores: expect contention",
            plan.threads_per_job,
            crate::machine::cores()
        );
    }
    let machine = preflight(plan)?;
    // Held until every worker has ended: the directory is this process's meanwhile.
    let (_run_lock, pending, refused) = if args.resume {
        prepare_resume(&out, plan, &args.restart)?
    } else {
        let lock = claim_new(&out, plan, machine)?;
        (lock, (0..plan.jobs.len()).collect(), Vec::new())
    };
    for why in &refused {
        log::error!("not resumed: {why}");
    }
    log::info!(
        "{} of {} jobs to run into {}, {workers} at a time",
        pending.len(),
        plan.jobs.len(),
        out.display()
    );
    let settings = pool::PoolSettings {
        workers,
        log_level,
        progress_every: std::time::Duration::from_secs(args.progress_every),
    };
    let pending = order::longest_first(plan, &pending, workers);
    let result = pool::run_all(&out, plan, &pending, &settings);
    if let Err(e) = result {
        if resume::no_progress(&out, plan) {
            bail!(
                "{e:#}\nNo job got as far as its first checkpoint, so nothing in {} would be \
                 kept: fix the cause and run the corrected command again (without --resume: it \
                 replaces the folder), or this one with --resume.",
                out.display()
            );
        }
        return Err(with_refused(e, &refused));
    }
    if !refused.is_empty() {
        bail!(
            "{} of {} jobs were not resumed (the others ran):\n  {}",
            refused.len(),
            plan.jobs.len(),
            refused.join("\n  ")
        );
    }
    Ok(())
}

fn with_refused(e: anyhow::Error, refused: &[String]) -> anyhow::Error {
    if refused.is_empty() {
        return e;
    }
    anyhow::anyhow!(
        "{e:#}\nand {} job(s) were not resumed:\n  {}",
        refused.len(),
        refused.join("\n  ")
    )
}

/// Makes `out` for a new run and takes its lock. An existing run there is replaced only when
/// no job of it wrote a checkpoint and no process is writing it (its run lock and every job
/// lock free, taken first so that none starts meanwhile); anything else there is refused.
fn claim_new(out: &Path, plan: &Plan, machine: Machine) -> Result<lock::JobLock> {
    if out.exists() && !out.is_dir() {
        bail!(
            "--out {}: that is a file or device, not a directory: a run needs a folder of \
             its own (a new path, or an empty directory)",
            out.display()
        );
    }
    // An empty directory (made for the run, or by a scheduler) holds nothing to lose.
    let empty = std::fs::read_dir(out).is_ok_and(|mut entries| entries.next().is_none());
    if empty {
        log::info!("{} is empty: the run is made in it", out.display());
    } else if out.exists() && replaceable(out) {
        let saved = RunFile::read(out)?;
        let _old = lock::acquire_run(out).map_err(|e| live_refusal(out, &e.to_string()))?;
        if let Some(who) = lock::job_owner(out, &saved.plan)? {
            return Err(live_refusal(out, &who));
        }
        // A run none of whose jobs wrote a checkpoint (it failed at start): a resume
        // would restart every job anyway, so the corrected command takes its place.
        log::warn!(
            "replacing the run in {} (made by `{}`): no job of it wrote a checkpoint and no \
             process is writing it",
            out.display(),
            saved.provenance.command.join(" ")
        );
        std::fs::remove_dir_all(out).with_context(|| format!("removing {}", out.display()))?;
    }
    if out.exists() && !empty {
        bail!(
            "output directory {} already exists and is not empty: pass --resume to continue \
             the run in it, or choose another --out (it is never overwritten)",
            out.display()
        );
    }
    run_dir::create(out, plan, Some(machine))?;
    lock::acquire_run(out)
}

fn live_refusal(out: &Path, who: &str) -> anyhow::Error {
    anyhow::anyhow!(
        "output directory {} is being written by a live process ({who}): a running run is \
         never replaced; wait for it to end or stop it, or choose another --out",
        out.display()
    )
}

/// Whether `out` holds a run (its run.toml readable) of which no job wrote a checkpoint.
fn replaceable(out: &Path) -> bool {
    RunFile::read(out).is_ok_and(|saved| resume::no_progress(out, &saved.plan))
}

/// For an existing output folder whose jobs never reached a checkpoint: how to start over.
fn start_over_hint(out: &Path) -> String {
    if replaceable(out) {
        ". No job in it has written a checkpoint, so it holds nothing a resume would keep: \
         run the corrected command without --resume, which replaces it"
            .to_string()
    } else {
        String::new()
    }
}

/// `--resume`'s refusal of a plan other than the one in `out`'s run.toml, naming what differs.
fn check_same_plan(out: &Path, plan: &Plan) -> Result<()> {
    let saved = super::plan::recorded::read_checked(out).context("--resume")?;
    let (plan, precision_notes) = super::plan::precision::keep_recorded(plan, &saved.plan)?;
    for note in &precision_notes {
        log::warn!("{note}");
    }
    let plan = &plan;
    if saved.plan != *plan {
        let what = [
            ("preset", saved.plan.preset != plan.preset),
            (
                "harness schedule (run.*)",
                saved.plan.harness != plan.harness,
            ),
            (
                "thread count",
                saved.plan.threads_per_job != plan.threads_per_job,
            ),
            ("agent configs", saved.plan.agents != plan.agents),
            ("scenarios", saved.plan.scenarios != plan.scenarios),
            ("variants (--variant)", saved.plan.variants != plan.variants),
            ("jobs", saved.plan.jobs != plan.jobs),
        ]
        .iter()
        .filter(|(_, differs)| *differs)
        .map(|(w, _)| *w)
        .collect::<Vec<_>>()
        .join(", ");
        bail!(
            "--resume: this command's plan differs from {}/run.toml in: {what}; repeat the \
             original command with --resume (it was `{}`){}",
            out.display(),
            saved.provenance.command.join(" "),
            start_over_hint(out)
        );
    }
    Ok(())
}

/// `--dry-run --resume`: the plan checked as `--resume` checks it, and the jobs a resume would
/// run (those not finished as their folders show); reads only.
fn resume_preview(out: &Path, plan: &Plan) -> Result<Vec<usize>> {
    if !out.join(RUN_FILE).is_file() {
        bail!(
            "--resume: {} has no {RUN_FILE}: nothing to resume",
            out.display()
        );
    }
    check_same_plan(out, plan)?;
    let mut pending = Vec::new();
    for (i, job) in plan.jobs.iter().enumerate() {
        if !resume::finished_as_shown(&out.join(&job.dir), plan.harness.steps)? {
            pending.push(i);
        }
    }
    Ok(pending)
}

/// The run's lock and the jobs of `out` still to run, after checking that `plan` is the one
/// in its run.toml and restarting the `restart` jobs; and the jobs refused, each with its
/// reason and fix.
fn prepare_resume(
    out: &Path,
    plan: &Plan,
    restart: &[String],
) -> Result<(lock::JobLock, Vec<usize>, Vec<String>)> {
    if !out.join(RUN_FILE).is_file() {
        bail!(
            "--resume: {} has no {}: nothing to resume",
            out.display(),
            RUN_FILE
        );
    }
    let run_lock = lock::acquire_run(out).map_err(|e| anyhow::anyhow!("--resume: {e:#}"))?;
    check_same_plan(out, plan)?;
    resume::restart(out, plan, restart)?;
    let mut pending = Vec::new();
    let mut refused = Vec::new();
    for (i, job) in plan.jobs.iter().enumerate() {
        match resume::standing(out, job, plan.harness.steps) {
            resume::Standing::Finished => {}
            resume::Standing::Pending => {
                // Refused here, before any worker starts, for one clear message; the lock
                // each worker takes (`lock::acquire`) is what guarantees it.
                if let Some(who) = lock::holder(&out.join(&job.dir))? {
                    bail!(
                        "--resume: {} is already running ({who}); one process per job at a time",
                        job.dir
                    );
                }
                pending.push(i)
            }
            resume::Standing::Refused(why) => refused.push(why),
        }
    }
    Ok((run_lock, pending, refused))
}
