//! `bench eval --run DIR`: re-evaluates every job's saved checkpoint under the evaluation
//! protocol (design §7) and writes `ALGO/seed-K/reeval.csv` (the `eval.csv` columns, one
//! row: the checkpoint's env step) and `ALGO/seed-K/reeval-episodes.csv` (one row per
//! episode: how it ended and under which light, to tell a policy that fails on some
//! conditions from one that fails at random), printing a table.

use crate::run::actions::ActionMap;
use crate::run::csv_log::EVAL_COLUMNS;
use crate::run::episode::EpisodeStats;
use crate::run::eval::evaluate;
use crate::run::plan::RunFile;
use crate::run::state::{self, TimeSplit};
use anyhow::{bail, Context, Result};
use sim::env::Env;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// A `bench run` output directory.
    #[arg(long)]
    pub run: PathBuf,
    /// Episodes per checkpoint (design §7: 20).
    #[arg(long, default_value_t = 20)]
    pub episodes: u32,
}

pub fn run(args: EvalArgs) -> Result<()> {
    if args.episodes == 0 {
        bail!("--episodes must be >= 1");
    }
    let file = RunFile::read(&args.run)?;
    let plan = &file.plan;
    println!(
        "{:<28} {:>9} {:>9} {:>12} {:>10} {:>14}",
        "job", "env_step", "episodes", "return_mean", "return_std", "lateral_mean_m"
    );
    let mut evaluated = 0;
    for job in &plan.jobs {
        let dir = args.run.join(&job.dir);
        let Some(ckpt) = state::find(&dir)? else {
            log::warn!("{}: no checkpoint yet; skipped", job.dir);
            continue;
        };
        let st = state::read(&ckpt)?;
        let cfg = plan.agent_config(job)?;
        let scenario = plan.scenario(job)?;
        let mut env = sim::DrivingEnv::new(&scenario).context("creating the env")?;
        let map = ActionMap::new(&env.spec());
        let mut agent = agents::build(
            &cfg,
            &plan.harness.obs.spec(),
            &agents::ActionSpec::default(),
        )?;
        agent
            .load(&state::agent_dir(&ckpt))
            .with_context(|| format!("loading {}", ckpt.display()))?;
        let result = evaluate(
            &mut env,
            &scenario,
            agent.as_mut(),
            &map,
            plan.harness.action_repeat,
            plan.harness.obs,
            args.episodes,
            0,
            &mut TimeSplit::default(),
            st.counters.env_step,
        )?;
        let mut row = vec![st.counters.env_step.to_string()];
        row.extend(result.row());
        let text = format!("{}\n{}\n", EVAL_COLUMNS.join(","), row.join(","));
        crate::io::write_text_atomically(&dir.join("reeval.csv"), &text)?;
        crate::io::write_text_atomically(
            &dir.join("reeval-episodes.csv"),
            &episode_rows(&result.episodes),
        )?;
        println!(
            "{:<28} {:>9} {:>9} {:>12.3} {:>10.3} {:>14.4}",
            job.dir,
            st.counters.env_step,
            args.episodes,
            row[2].parse::<f64>().unwrap_or(f64::NAN),
            row[3].parse::<f64>().unwrap_or(f64::NAN),
            row[4].parse::<f64>().unwrap_or(f64::NAN),
        );
        evaluated += 1;
    }
    if evaluated == 0 {
        bail!(
            "{}: no job has a checkpoint to evaluate",
            args.run.display()
        );
    }
    Ok(())
}

/// `reeval-episodes.csv`: one row per evaluation episode, in evaluation-seed order.
fn episode_rows(episodes: &[EpisodeStats]) -> String {
    use crate::run::csv_log::num;
    let mut text = String::from(
        "episode,length,return,lateral_error_mean_m,speed_mean_mps,start_hour,ended_by\n",
    );
    for (i, e) in episodes.iter().enumerate() {
        let ended_by = match (e.terminated, e.stalled) {
            (false, _) => "time_limit",
            (true, true) => "stall",
            (true, false) => "road_edge_or_collision",
        };
        text.push_str(&format!(
            "{i},{},{},{},{},{},{ended_by}\n",
            e.length,
            num(e.episode_return),
            num(e.mean_abs_lateral_m()),
            num(e.mean_speed_mps()),
            num(e.start_hour),
        ));
    }
    text
}
