//! How long a job takes: a cost model of the job's schedule (Algorithm 1 as `job.rs` runs it),
//! fed either by a short calibration on this machine ([`calibrate`], for `--dry-run` and job
//! schedulers) or by what a running job has measured of itself ([`Costs::measured`], for the
//! progress ETA).
//!
//! seconds = env steps × env cost + agent decisions × act cost + pretraining updates × model
//! update cost + training updates × update cost + evaluation episodes (at most `max_steps`
//! each: an upper bound) × (env + act cost, per episode of the batch that evaluates them side
//! by side). Checkpoints and CSV rows are left out: they cost under 1 % of a job (`time
//! split` in the job's log).

use crate::run::plan::{Job, Plan};
use agents::{Agent, Mode};
use anyhow::{Context, Result};
use sim::env::Env;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Seconds per unit of work of one job.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Costs {
    /// One env step (physics and rendering, replay insert included).
    pub env_step_s: f64,
    /// One agent decision (`act`).
    pub act_s: f64,
    /// One world-model (or latent-model) pretraining update.
    pub model_update_s: f64,
    /// One full update (model and behaviour).
    pub update_s: f64,
    /// One env step of one episode in an evaluation's batch (a `VecEnv` of
    /// `run.eval_episodes`, all cameras drawn at once).
    pub eval_env_step_s: f64,
    /// One decision of one episode in an evaluation's batch (`act_batch`).
    pub eval_act_s: f64,
}

/// What a job's schedule amounts to, from its plan alone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Work {
    pub env_steps: u64,
    pub decisions: u64,
    pub pretrain_updates: u64,
    pub updates: u64,
    /// Evaluation env steps, at most (every episode to the time limit).
    pub eval_steps: u64,
}

/// The work of `job` under `plan`.
pub fn work(plan: &Plan, job: &Job) -> Result<Work> {
    let cfg = plan.agent_config(job)?;
    let sc = plan.scenario(job)?;
    let h = &plan.harness;
    let t = &cfg.train;
    let repeat = h.action_repeat.max(1) as u64;
    let prefill = (t.prefill_steps as u64).min(h.steps);
    let every = t.train_every.max(1) as u64;
    let rounds = h.steps.saturating_sub(prefill) / every;
    let evals = h.steps / h.eval_every.max(1) + 1;
    Ok(Work {
        env_steps: h.steps,
        decisions: h.steps.saturating_sub(prefill) / repeat,
        pretrain_updates: if prefill < h.steps {
            t.pretrain_updates as u64
        } else {
            0
        },
        updates: rounds * t.updates_per_train as u64,
        eval_steps: evals * h.eval_episodes as u64 * sc.task.max_steps as u64,
    })
}

impl Work {
    pub fn seconds(&self, c: &Costs, repeat: u32) -> f64 {
        let eval_decisions = self.eval_steps / repeat.max(1) as u64;
        self.env_steps as f64 * c.env_step_s
            + self.decisions as f64 * c.act_s
            + self.pretrain_updates as f64 * c.model_update_s
            + self.updates as f64 * c.update_s
            + self.eval_steps as f64 * c.eval_env_step_s
            + eval_decisions as f64 * c.eval_act_s
    }
}

/// Per-config costs measured here, and how.
#[derive(Clone, Debug, Default)]
pub struct Calibration {
    /// By label, an algorithm's name or a variant's (the keys of `Plan::agents`): a variant's
    /// own settings (K, the critics) change its cost, so it is timed on its own config.
    pub costs: BTreeMap<String, Costs>,
    /// One line per label: what was timed.
    pub method: Vec<String>,
}

/// The estimated seconds of `job`, alone on this machine, from `cal` (see [`calibrate`]).
pub fn estimate_job_seconds(plan: &Plan, job: &Job, cal: &Calibration) -> Result<f64> {
    let label = job.label();
    let costs = cal
        .costs
        .get(&label)
        .with_context(|| format!("no calibration for {label}"))?;
    Ok(work(plan, job)?.seconds(costs, plan.harness.action_repeat))
}

/// Times each algorithm of `plan` here: env steps on the first job's scenario with its
/// render adapter, then, per algorithm, decisions and a few pretraining and full updates of
/// its networks at the plan's batch, sequence length and thread count, on replay filled with
/// synthetic episodes. The updates, nearly all of a job's time, are timed `workers` copies at
/// once (at most one per job), as the run will make them: jobs side by side share the caches
/// and memory bandwidth, and an update timed alone reads faster than in the run. A few seconds
/// per algorithm at the `cpu` preset; at `paper` sizes one update takes seconds, so about a
/// minute in all.
pub fn calibrate(plan: &Plan, workers: usize) -> Result<Calibration> {
    let side_by_side = workers.clamp(1, plan.jobs.len().max(1));
    let first = plan.jobs.first().context("the plan has no jobs")?;
    let sc = plan.scenario(first)?;
    sim::render::set_adapter_choice(plan.harness.render_adapter)?;
    let mut env = sim::DrivingEnv::new(&sc).context("creating the env")?;
    let (env_step_s, frame) = time_env(&mut env, &sc)?;
    let eval_n = plan.harness.eval_episodes.max(1) as usize;
    let eval_env_step_s = time_eval_envs(&sc, eval_n, plan.harness.action_repeat)?;
    let mut cal = Calibration::default();
    for (name, cfg) in &plan.agents {
        let mut cfg = cfg.clone();
        cfg.threads = plan.threads_per_job;
        let mut agent = agents::build(
            &cfg,
            &agents::ObsSpec::default(),
            &agents::ActionSpec::default(),
        )
        .with_context(|| format!("building the {name} agent"))?;
        fill_replay(agent.as_mut(), &frame, replay_needed(&cfg))?;
        // The untimed first decision starts an episode (SLAC fills its history there).
        let mut first = true;
        let act_s = time_each(Duration::from_millis(300), 50, || {
            let obs = observation(&frame, std::mem::take(&mut first));
            agent.act(&obs, Mode::Explore).map(|_| ())
        })?;
        let batch: Vec<_> = (0..eval_n).map(|_| observation(&frame, false)).collect();
        agent.begin_evaluation(0);
        let mut first = true;
        let eval_act_s = time_each(Duration::from_millis(300), 20, || {
            let mut obs = batch.clone();
            let is_first = std::mem::take(&mut first);
            obs.iter_mut().for_each(|o| o.is_first = is_first);
            agent.act_batch(&obs, Mode::Eval).map(|_| ())
        })? / eval_n as f64;
        drop(agent);
        let (model_update_s, update_s) = time_updates(&cfg, &frame, side_by_side)
            .with_context(|| format!("timing the {name} agent's updates"))?;
        cal.method.push(format!(
            "{name}: {:.3} s per update, {:.3} s per pretraining update ({side_by_side} timed \
             side by side), {:.1} ms per decision ({:.2} ms per episode evaluating {eval_n} \
             side by side) (batch {} × {}, {} libtorch thread(s))",
            update_s,
            model_update_s,
            act_s * 1e3,
            eval_act_s * 1e3,
            cfg.train.batch,
            cfg.train.seq_len,
            plan.threads_per_job
        ));
        cal.costs.insert(
            name.clone(),
            Costs {
                env_step_s,
                act_s,
                model_update_s,
                update_s,
                eval_env_step_s,
                eval_act_s,
            },
        );
    }
    cal.method.insert(
        0,
        format!(
            "env: {:.2} ms per step on `{}` with the camera ({:.2} ms per episode's step \
             evaluating {eval_n} side by side)",
            env_step_s * 1e3,
            first.scenario,
            eval_env_step_s * 1e3
        ),
    );
    Ok(cal)
}

/// Replay steps enough for a batch of `cfg`'s sequences.
fn replay_needed(cfg: &agents::AgentConfig) -> usize {
    (cfg.train.batch * (cfg.train.seq_len + 1)).max(4 * cfg.train.seq_len)
}

/// Seconds per pretraining update and per full update of `cfg`'s agent: the mean over
/// `side_by_side` copies, each in a thread of its own, starting each kind together.
fn time_updates(
    cfg: &agents::AgentConfig,
    frame: &[u8],
    side_by_side: usize,
) -> Result<(f64, f64)> {
    let barrier = std::sync::Barrier::new(side_by_side);
    let copy = || -> Result<(f64, f64)> {
        let built = agents::build(
            cfg,
            &agents::ObsSpec::default(),
            &agents::ActionSpec::default(),
        )
        .map_err(anyhow::Error::from)
        .and_then(|mut agent| {
            fill_replay(agent.as_mut(), frame, replay_needed(cfg))?;
            Ok(agent)
        });
        // Every copy passes both barriers, failed or not, so that none waits for ever.
        barrier.wait();
        let mut agent = match built {
            Ok(agent) => agent,
            Err(e) => {
                barrier.wait();
                return Err(e);
            }
        };
        let budget = Duration::from_secs(2);
        let model = time_each(budget, 4, || agent.train_model(1).map(|_| ()));
        barrier.wait();
        let full = time_each(budget, 4, || agent.train(1).map(|_| ()))?;
        Ok((model?, full))
    };
    let timed: Vec<Result<(f64, f64)>> = std::thread::scope(|s| {
        let threads: Vec<_> = (0..side_by_side).map(|_| s.spawn(copy)).collect();
        threads
            .into_iter()
            .map(|t| {
                t.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("a timing thread panicked")))
            })
            .collect()
    });
    let timed: Vec<(f64, f64)> = timed.into_iter().collect::<Result<_>>()?;
    let n = timed.len() as f64;
    Ok((
        timed.iter().map(|t| t.0).sum::<f64>() / n,
        timed.iter().map(|t| t.1).sum::<f64>() / n,
    ))
}

fn observation(image: &[u8], first: bool) -> agents::Observation {
    agents::Observation {
        image: image.to_vec(),
        state: Vec::new(),
        is_first: first,
    }
}

/// Mean seconds of one env step (lane-following, episodes restarted), and a camera frame.
fn time_env(env: &mut sim::DrivingEnv, sc: &sim::Scenario) -> Result<(f64, Vec<u8>)> {
    let mut policy = sim::policy::LaneFollow::new(sc);
    use sim::policy::Policy;
    let (obs, mut info) = env.reset(0)?;
    let frame = obs.image;
    let (mut n, t0) = (0u32, Instant::now());
    while n < 400 && (n < 50 || t0.elapsed() < Duration::from_millis(500)) {
        let s = env.step(&policy.act(&info))?;
        info = s.info;
        if s.terminated || s.truncated {
            info = env.reset(n as u64 + 1)?.1;
        }
        n += 1;
    }
    Ok((t0.elapsed().as_secs_f64() / n as f64, frame))
}

/// Mean seconds of one env's step in an evaluation batch of `n` envs (decisions of `repeat`
/// steps, episodes restarted by the batch's auto-reset).
fn time_eval_envs(sc: &sim::Scenario, n: usize, repeat: u32) -> Result<f64> {
    let mut envs = sim::VecEnv::new(sc, n).context("creating the evaluation envs")?;
    envs.reset(0)?;
    let actions = vec![
        sim::Action {
            accel: 0.5,
            steer: 0.0
        };
        n
    ];
    let (mut decisions, t0) = (0u32, Instant::now());
    while decisions < 200 && (decisions < 10 || t0.elapsed() < Duration::from_millis(500)) {
        envs.step_repeated(&actions, repeat)?;
        decisions += 1;
    }
    let steps = decisions as f64 * repeat.max(1) as f64 * n as f64;
    Ok(t0.elapsed().as_secs_f64() / steps)
}

/// `steps` transitions in episodes of 100 (or one sequence length), all showing `frame`.
fn fill_replay(agent: &mut dyn Agent, frame: &[u8], steps: usize) -> Result<()> {
    let mut done = 0;
    let mut k = 0u32;
    while done < steps {
        agent.observe(&agents::Transition::first(observation(frame, true), 2))?;
        for t in 1..100 {
            k = k.wrapping_add(1);
            let a = ((k % 17) as f32 / 8.0) - 1.0;
            agent.observe(&agents::Transition {
                obs: observation(frame, false),
                action: agents::Action(vec![a, -a]),
                reward: 1.0,
                terminated: false,
                truncated: t == 99,
            })?;
        }
        done += 100;
    }
    Ok(())
}

/// Mean seconds per call of `f` after one untimed call: at least one timed call, more until
/// `budget` is spent or `max` calls are made.
fn time_each(budget: Duration, max: u32, mut f: impl FnMut() -> agents::Result<()>) -> Result<f64> {
    f()?;
    let t0 = Instant::now();
    let mut n = 0;
    while n < max && (n == 0 || t0.elapsed() < budget) {
        f()?;
        n += 1;
    }
    Ok(t0.elapsed().as_secs_f64() / n as f64)
}

/// Wall time of the whole run: jobs started in order on `workers` slots, each taking its
/// estimate (list scheduling, as the worker pool does).
pub fn makespan(job_seconds: &[f64], workers: usize) -> f64 {
    let mut free = vec![0.0f64; workers.max(1)];
    for &s in job_seconds {
        let slot = free
            .iter_mut()
            .min_by(|a, b| a.total_cmp(b))
            .expect("at least one worker");
        *slot += s;
    }
    free.into_iter().fold(0.0, f64::max)
}

/// `3 h 05 min`, `12 min 30 s`, `45 s`, `2.1 days`.
pub fn human(seconds: f64) -> String {
    if !seconds.is_finite() {
        return "unknown".into();
    }
    let s = seconds.max(0.0).round() as u64;
    match s {
        0..=59 => format!("{s} s"),
        60..=3599 => format!("{} min {:02} s", s / 60, s % 60),
        3600..=172_799 => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
        _ => format!("{:.1} days", seconds / 86_400.0),
    }
}

impl Costs {
    /// A running job's own costs so far: non-update time per env step (rendering, decisions,
    /// replay and the evaluations so far, spread over the steps) and time per update; `None`
    /// until it has both.
    pub fn measured(
        time: &crate::run::state::TimeSplit,
        env_steps: u64,
        updates: u64,
    ) -> Option<Costs> {
        if env_steps == 0 || updates == 0 {
            return None;
        }
        let other = (time.total_s - time.update_s).max(0.0) / env_steps as f64;
        let per_update = time.update_s / updates as f64;
        Some(Costs {
            env_step_s: other,
            act_s: 0.0,
            model_update_s: per_update,
            update_s: per_update,
            eval_env_step_s: other,
            eval_act_s: 0.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn makespan_schedules_in_order_on_the_first_free_worker() {
        assert_eq!(makespan(&[10.0, 10.0, 10.0], 2), 20.0);
        assert_eq!(makespan(&[30.0, 10.0, 10.0, 10.0], 2), 30.0);
        assert_eq!(makespan(&[5.0], 4), 5.0);
    }

    #[test]
    fn human_durations() {
        assert_eq!(human(45.0), "45 s");
        assert_eq!(human(750.0), "12 min 30 s");
        assert_eq!(human(3.0 * 3600.0 + 300.0), "3 h 05 min");
        assert_eq!(human(3.0 * 86_400.0), "3.0 days");
    }
}
