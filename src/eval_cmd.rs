//! `bench eval --run DIR`: re-evaluates every job's saved checkpoint under the evaluation
//! protocol (README, "Evaluation protocol") and writes `ALGO/seed-K/reeval.csv` (the `eval.csv` columns, one
//! row: the checkpoint's env step) and `ALGO/seed-K/reeval-episodes.csv` (one row per
//! episode: how it ended and under which light, to tell a policy that fails on some
//! conditions from one that fails at random), printing a table. During a run (a job's lock
//! or the run's held) it says that a job's latest checkpoint is not its final policy.

use crate::records::{self, EndedBy, EpisodeRow};
use crate::run::episode::EpisodeStats;
use crate::run::job::context::JobContext;
use crate::run::job::eval::evaluate;
use crate::run::plan::eval_seeds_short;
use crate::run::state::{self, TimeSplit};
use anyhow::{bail, Context, Result};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// A `bench run` output directory.
    #[arg(long)]
    pub run: PathBuf,
    /// Episodes per checkpoint (the evaluation protocol's 20).
    #[arg(long, default_value_t = 20)]
    pub episodes: u32,
}

pub fn run(args: EvalArgs, adapter: Option<sim::render::AdapterChoice>) -> Result<()> {
    if args.episodes == 0 {
        bail!("--episodes must be >= 1");
    }
    let file = crate::run::launch::run_dir::read_checked(&args.run)?;
    let plan = &file.plan;
    // The run's own adapter, so that the policies see the pixels they were trained on.
    sim::render::set_adapter_choice(adapter.unwrap_or(plan.harness.render_adapter))?;
    println!(
        "{:<28} {:>9} {:>9} {:>12} {:>10} {:>14}",
        "job", "env_step", "episodes", "return_mean", "return_std", "lateral_mean_m"
    );
    for (name, entry) in &plan.scenarios {
        let sc = sim::Scenario::from_toml(&entry.text, &entry.source)
            .with_context(|| format!("scenario `{name}` in run.toml"))?;
        if let Some(seeds) = eval_seeds_short(&sc, args.episodes) {
            bail!(
                "--episodes {}: scenario `{name}` has {seeds} evaluation seed(s) \
                 (`[seeds] eval_seeds`); more episodes would repeat them",
                args.episodes
            );
        }
    }
    let mut evaluated = 0;
    // A damaged job is reported and skipped: the healthy ones are still evaluated.
    let mut damaged = Vec::new();
    for (index, job) in plan.jobs.iter().enumerate() {
        let dir = args.run.join(&job.dir);
        let ckpt = match state::find(&dir) {
            Ok(Some(c)) => c,
            Ok(None) => {
                log::warn!("{}: no checkpoint yet; skipped", job.dir);
                continue;
            }
            Err(e) => {
                log::error!("{}: {e:#}", job.dir);
                damaged.push(format!("{}: {e:#}", job.dir));
                continue;
            }
        };
        let st = state::read(&ckpt)?;
        if let Some(who) = live(&args.run, &dir)? {
            log::warn!(
                "{}: the run is live ({who}): this evaluates the job's latest checkpoint, at env \
                 step {} of {}, not its final policy (reeval.csv's env_step says which); run \
                 bench eval again once the run has ended",
                job.dir,
                st.counters.env_step,
                plan.harness.steps
            );
        }
        let ctx = JobContext::new(&args.run, plan, index)?;
        let (_, map) = ctx.env()?;
        let mut envs = crate::run::job::eval::eval_envs(&ctx.scenario, args.episodes)?;
        let mut agent = ctx.agent()?;
        if let Err(e) = agent.load(&state::agent_dir(&ckpt)) {
            let why = format!("{}: loading {}: {e}", job.dir, ckpt.display());
            log::error!("{why}");
            damaged.push(why);
            continue;
        }
        let result = evaluate(
            &mut envs,
            &ctx.scenario,
            agent.as_mut(),
            &map,
            plan.harness.action_repeat,
            plan.harness.obs,
            0,
            &mut TimeSplit::default(),
            st.counters.env_step,
        )?;
        let row = result.record(st.counters.env_step);
        crate::io::write_text_atomically(
            &dir.join("reeval.csv"),
            &records::text(std::slice::from_ref(&row))?,
        )?;
        crate::io::write_text_atomically(
            &dir.join("reeval-episodes.csv"),
            &records::text(&episode_rows(&result.episodes))?,
        )?;
        println!(
            "{:<28} {:>9} {:>9} {:>12.3} {:>10.3} {:>14.4}",
            job.dir,
            row.env_step,
            row.episodes,
            row.return_mean,
            row.return_std,
            row.lateral_error_mean_m,
        );
        evaluated += 1;
    }
    if !damaged.is_empty() {
        bail!(
            "{} of {} jobs could not be evaluated ({evaluated} were):\n  {}",
            damaged.len(),
            plan.jobs.len(),
            damaged.join("\n  ")
        );
    }
    if evaluated == 0 {
        bail!(
            "{}: no job has a checkpoint to evaluate",
            args.run.display()
        );
    }
    Ok(())
}

/// Who is still writing the job in `job_dir`: its own lock's holder, or the `bench run`
/// that holds the run's lock (between two of its jobs).
fn live(run: &std::path::Path, job_dir: &std::path::Path) -> Result<Option<String>> {
    use crate::run::launch::lock;
    Ok(match lock::holder(job_dir)? {
        Some(who) => Some(who),
        None => lock::run_holder(run)?.map(|who| format!("bench run, {who}")),
    })
}

/// `reeval-episodes.csv`: one row per evaluation episode, in evaluation-seed order.
fn episode_rows(episodes: &[EpisodeStats]) -> Vec<EpisodeRow> {
    episodes
        .iter()
        .enumerate()
        .map(|(i, e)| EpisodeRow {
            episode: i as u64,
            length: e.length,
            episode_return: e.episode_return,
            lateral_error_mean_m: e.mean_abs_lateral_m(),
            speed_mean_mps: e.mean_speed_mps(),
            start_hour: e.start_hour,
            ended_by: match (e.terminated, e.stalled) {
                (false, _) => EndedBy::TimeLimit,
                (true, true) => EndedBy::Stall,
                (true, false) => EndedBy::RoadEdgeOrCollision,
            },
        })
        .collect()
}
