//! One job (scenario × algorithm × seed) from start or from its checkpoint to the end: the
//! paper's Algorithm 1.
//!
//! 1. Prefill: whole episodes under a Gaussian random policy until `train.prefill_steps` env
//!    steps are stored ("initialise D with S episodes with a random policy").
//! 2. Pretraining: `train.pretrain_updates` world-model updates on that data.
//! 3. Rounds: the agent collects data with exploration noise; every `train.train_every` env
//!    steps it makes `train.updates_per_train` updates (each: model learning, then
//!    imagination learning for LVM/Dreamer, or latent-model + SAC updates for SLAC). The
//!    replay ratio is `updates_per_train · batch · seq_len / train_every` replayed steps per
//!    env step. SLAC's own schedule (10k random steps, long model pretraining, then one
//!    update per env step) is the same loop with its config's numbers.
//!
//! Evaluation and checkpoints happen at episode boundaries (see [`super::state`]), except
//! the checkpoint of a stop, which comes at the next update boundary.
//!
//! The second stage of `bench run`, below launching: a plan and a job index give the job's
//! context (`context`, shared with `bench eval`), which this loop trains, evaluating
//! (`eval`), logging (`csv_log`, `progress`), timing (`estimate`), drawing reconstructions
//! (`recon`) and stopping on SIGTERM or SIGINT (`stop`) on the way.

pub mod context;
pub mod csv_log;
pub mod estimate;
pub mod eval;
pub mod progress;
pub mod recon;
pub mod stop;
pub mod tensorboard;

use super::actions::{ActionMap, GaussianPolicy};
use super::episode::{observation, step_repeated, EpisodeStats};
use super::plan::{scenario_train_seed, HarnessConfig, Job, OnNonFinite, Plan};
use super::state::{self, HarnessState};
use crate::records::{CurveRow, EvalRow, TrainRow};
use anyhow::{Context, Result};
use context::JobContext;
use csv_log::CsvLog;
use eval::{evaluate, EvalResult};
use progress::{Report, Reporter};
use sim::env::Env;
use sim::DrivingEnv;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tensorboard::JobBoard;

struct Logs {
    curve: CsvLog<CurveRow>,
    eval: CsvLog<EvalRow>,
    train: CsvLog<TrainRow>,
    /// The same rows as TensorBoard events (`run.tensorboard`).
    board: Option<JobBoard>,
}

/// A row into its CSV, then onto the board.
fn append<R: tensorboard::Plotted>(
    csv: &mut CsvLog<R>,
    board: &mut Option<JobBoard>,
    row: &R,
) -> Result<()> {
    csv.append(row)?;
    board.as_mut().map_or(Ok(()), |b| b.row(row))
}

impl Logs {
    fn sync(&self) -> Result<()> {
        self.curve.sync()?;
        self.eval.sync()?;
        self.train.sync()?;
        self.board.as_ref().map_or(Ok(()), JobBoard::sync)
    }

    fn lengths(&self) -> state::CsvLengths {
        state::CsvLengths {
            curve: self.curve.len_bytes(),
            eval: self.eval.len_bytes(),
            train: self.train.len_bytes(),
        }
    }
}

struct Runner {
    dir: PathBuf,
    job: Job,
    harness: HarnessConfig,
    train: agents::config::TrainConfig,
    /// The job's scenario: its train and eval seed splits choose every episode's seed.
    scenario: sim::Scenario,
    env: DrivingEnv,
    /// One env per evaluation episode, made at the first evaluation.
    eval_envs: Option<sim::VecEnv>,
    agent: Box<dyn agents::Agent>,
    map: ActionMap,
    logs: Logs,
    st: HarnessState,
    reporter: Reporter,
    last_return: Option<f64>,
    /// Wall clock of this process's share, added to `st.wall_time_s`.
    started: Instant,
    wall_at_start: f64,
    total_at_start: f64,
    /// The whole job's schedule, for the ETA in progress reports.
    work: estimate::Work,
}

/// The job's own log, appended to by every process that runs it (`bench status` shows its
/// last line).
pub const JOB_LOG: &str = "job.log";

/// Runs job `index` of the plan in `run_dir` (its caller holds the job's lock:
/// [`crate::run::launch::run_job`]).
pub fn run(run_dir: &Path, plan: &Plan, index: usize) -> Result<()> {
    let ctx = JobContext::new(run_dir, plan, index)?;
    sim::render::set_adapter_choice(plan.harness.render_adapter)?;
    let built = Instant::now();
    let (env, map) = ctx.env()?;
    let build_s = built.elapsed().as_secs_f64();
    let machine = crate::machine::Machine::probe(plan.threads_per_job, &plan.torch_device(), true);
    crate::machine::JobMachines::record(&ctx.dir, &ctx.job.dir, &machine)?;
    let work = estimate::work(plan, &ctx.job)?;
    let mut agent = ctx
        .agent()
        .with_context(|| format!("building the {} agent of {}", ctx.job.algo, ctx.job.dir))?;
    let JobContext {
        job,
        dir,
        cfg,
        scenario,
        ..
    } = ctx;

    let checkpoint = state::find(&dir)?;
    let resumed = checkpoint.is_some();
    let mut st = match checkpoint {
        Some(ckpt) => {
            agent
                .load(&state::agent_dir(&ckpt))
                .with_context(|| format!("loading the agent from {}", ckpt.display()))?;
            let st = state::read(&ckpt)?;
            log::info!(
                "{}: resuming at env step {} (episode {}) from {}",
                job.dir,
                st.counters.env_step,
                st.counters.episode,
                ckpt.display()
            );
            st
        }
        None => {
            let mut st = HarnessState::default();
            st.counters.next_eval_at = plan.harness.eval_every;
            st.counters.next_checkpoint_at = plan.harness.checkpoint_every;
            st.counters.next_log_at = plan.harness.log_every;
            st
        }
    };
    st.time.add_build(build_s);
    let tmp = dir.join("checkpoint.tmp");
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).with_context(|| format!("removing {}", tmp.display()))?;
    }
    if st.counters.finished {
        log::info!("{}: already finished", job.dir);
        return Ok(());
    }
    let logs = Logs {
        curve: CsvLog::open(&dir.join("curve.csv"), st.csv.curve)?,
        eval: CsvLog::open(&dir.join("eval.csv"), st.csv.eval)?,
        train: CsvLog::open(&dir.join("train.csv"), st.csv.train)?,
        board: plan
            .harness
            .tensorboard
            .then(|| JobBoard::open(run_dir, &job.dir, resumed.then_some(st.counters.env_step)))
            .transpose()?,
    };
    let mut runner = Runner {
        dir,
        harness: plan.harness.clone(),
        scenario,
        train: cfg.train,
        job,
        env,
        eval_envs: None,
        agent,
        map,
        logs,
        reporter: Reporter::new(st.counters.episode),
        wall_at_start: st.wall_time_s,
        total_at_start: st.time.total_s,
        st,
        last_return: None,
        started: Instant::now(),
        work,
    };
    runner.run()
}

/// A training episode under way: what the next decision needs, and what a stop inside it
/// records ([`state::MidEpisode`]).
struct Episode {
    /// Prefill episodes act with the Gaussian random policy, the rest with the agent.
    random: bool,
    prefill: GaussianPolicy,
    /// The observation the next decision acts on.
    obs: agents::Observation,
    stats: EpisodeStats,
    start_env_step: u64,
    /// Every decision's physical action so far.
    actions: Vec<sim::Action>,
    /// The last decision ended the episode.
    ended: bool,
    /// A round that a stop cut short, to finish first.
    round: Option<state::RoundSoFar>,
}

impl Episode {
    fn phase(&self) -> &'static str {
        if self.random {
            "prefill"
        } else {
            "train"
        }
    }
}

impl Runner {
    fn run(&mut self) -> Result<()> {
        if self.st.counters.round.is_some() && self.st.counters.mid_episode.is_none() {
            // Stopped in the pretraining, at the episode boundary after the prefill: the
            // boundary's work goes on from there.
            self.at_episode_boundary()?;
        }
        let mut resumed = self.resumed_episode()?;
        while resumed.is_some() || self.st.counters.env_step < self.harness.steps {
            let episode = match resumed.take() {
                Some(episode) => episode,
                None => self.start_episode()?,
            };
            self.play(episode)?;
            self.at_episode_boundary()?;
            if stop::requested() && self.st.counters.env_step < self.harness.steps {
                return self.stop_on_request();
            }
        }
        self.finish()
    }

    /// SIGTERM or SIGINT ([`stop`]): a checkpoint at this episode boundary, then an error
    /// exit, so that the next run continues from here.
    fn stop_on_request(&mut self) -> Result<()> {
        self.checkpoint()?;
        let c = &self.st.counters;
        Err(stop::StoppedWithCheckpoint(format!(
            "{}: stopped by {} at env step {} of {} (episode {}, {} updates) after writing a \
             checkpoint there; running the job again continues from it",
            self.job.dir,
            stop::signal_name(),
            c.env_step,
            self.harness.steps,
            c.episode,
            c.updates
        ))
        .into())
    }

    /// SIGTERM or SIGINT at an update boundary, `left` updates before the end of a round
    /// (inside episode `ep`, or of the pretraining when `ep` is `None`): a checkpoint there
    /// (the round's progress, the episode's decisions, the agent's acting state), then an
    /// error exit. Slurm's grace period then needs to hold one update and one checkpoint,
    /// whatever the round's length.
    fn stop_in_round(
        &mut self,
        ep: Option<&Episode>,
        left: u64,
        so_far: &agents::Metrics,
    ) -> anyhow::Error {
        self.st.counters.round = Some(state::RoundSoFar::new(left, so_far));
        self.st.counters.mid_episode = ep.map(|ep| state::MidEpisode {
            start_env_step: ep.start_env_step,
            actions: ep.actions.iter().map(|a| [a.accel, a.steer]).collect(),
            obs_crc32: state::observation_crc32(&ep.obs),
        });
        let written = self.checkpoint();
        self.st.counters.round = None;
        self.st.counters.mid_episode = None;
        if let Err(e) = written {
            return e;
        }
        let c = &self.st.counters;
        let round = if ep.is_some() {
            format!(
                "in episode {}, {left} update(s) before the end of its round",
                c.episode
            )
        } else {
            format!("{left} update(s) before the end of the pretraining")
        };
        stop::StoppedWithCheckpoint(format!(
            "{}: stopped by {} at env step {} of {} after update {} ({round}) after writing a \
             checkpoint there; running the job again continues from it",
            self.job.dir,
            stop::signal_name(),
            c.env_step,
            self.harness.steps,
            c.updates,
        ))
        .into()
    }

    fn wall_time_s(&self) -> f64 {
        self.wall_at_start + self.started.elapsed().as_secs_f64()
    }

    fn report(&mut self, phase: &str, force: bool) {
        let c = &self.st.counters;
        let mut time = self.st.time.clone();
        time.total_s = self.total_at_start + self.started.elapsed().as_secs_f64();
        let eta_s = estimate::Costs::measured(&time, c.env_step, c.updates).map(|k| {
            let w = &self.work;
            let steps_left = w.env_steps.saturating_sub(c.env_step) as f64;
            let updates_left = (w.pretrain_updates + w.updates).saturating_sub(c.updates) as f64;
            steps_left * k.env_step_s + updates_left * k.update_s
        });
        let r = Report {
            env_step: c.env_step,
            total_steps: self.harness.steps,
            episodes: c.episode,
            episodes_per_s: 0.0,
            last_return: self.last_return,
            phase: phase.to_string(),
            eta_s: if phase == "done" { Some(0.0) } else { eta_s },
            elapsed_s: time.total_s,
        };
        self.reporter.send(r, force);
    }

    /// The env reset for the next training episode, before its first observation reaches
    /// the agent.
    fn reset_episode(&mut self) -> Result<Episode> {
        let c = &self.st.counters;
        let seed = scenario_train_seed(&self.scenario, self.job.seed, c.episode);
        let t0 = Instant::now();
        let (obs, _) = self.env.reset(seed).context("env reset")?;
        self.st.time.env_s += t0.elapsed().as_secs_f64();
        Ok(Episode {
            random: c.env_step < self.train.prefill_steps as u64,
            prefill: GaussianPolicy::new(agents::rng::mix(seed ^ 0x9a55)),
            obs: observation(obs, self.harness.obs),
            stats: EpisodeStats::default(),
            start_env_step: c.env_step,
            actions: Vec::new(),
            ended: false,
            round: None,
        })
    }

    fn start_episode(&mut self) -> Result<Episode> {
        let ep = self.reset_episode()?;
        self.observe(&agents::Transition::first(ep.obs.clone(), 2))?;
        Ok(ep)
    }

    /// The episode a mid-episode checkpoint stopped in, put back: the env replays its
    /// decisions from the same reset (the agent saw them already: its replay and acting
    /// state come from the checkpoint), and must arrive where the checkpoint says.
    fn resumed_episode(&mut self) -> Result<Option<Episode>> {
        let Some(mid) = self.st.counters.mid_episode.take() else {
            return Ok(None);
        };
        let round = self.st.counters.round.take();
        let at = self.st.counters.env_step;
        self.st.counters.env_step = mid.start_env_step;
        let mut ep = self.reset_episode()?;
        for &[accel, steer] in &mid.actions {
            if ep.random {
                ep.prefill.act(); // the draw this decision took
            }
            self.step(&mut ep, sim::Action { accel, steer })?;
        }
        let replayed = state::observation_crc32(&ep.obs);
        if self.st.counters.env_step != at || replayed != mid.obs_crc32 {
            anyhow::bail!(
                "{}: its checkpoint stopped in the middle of episode {}, and replaying that \
                 episode's {} decisions did not arrive where the checkpoint says (env step {} \
                 against {at}, observation CRC-32 {replayed:08x} against {:08x}): the simulator \
                 is not the one that wrote it. `bench run ... --resume --restart {}` reruns the \
                 job from scratch",
                self.job.dir,
                self.st.counters.episode,
                mid.actions.len(),
                self.st.counters.env_step,
                mid.obs_crc32,
                self.job.dir
            );
        }
        log::info!(
            "{}: back in episode {} at env step {at}, {} update(s) of its round to go",
            self.job.dir,
            self.st.counters.episode,
            round.as_ref().map_or(0, |r| r.left)
        );
        ep.round = round;
        Ok(Some(ep))
    }

    /// A training episode to its end, or until the job's step budget is spent (that last,
    /// cut episode gets no `curve.csv` row).
    fn play(&mut self, mut ep: Episode) -> Result<()> {
        if let Some(round) = ep.round.take() {
            self.train_round(&ep, round.left, round.metrics())?;
            if self.after_round(&mut ep)? {
                return Ok(());
            }
        }
        loop {
            let action = if ep.random {
                ep.prefill.act()
            } else {
                let t0 = Instant::now();
                let a = self
                    .agent
                    .act(&ep.obs, agents::Mode::Explore)
                    .context("agent act")?;
                self.st.time.act_s += t0.elapsed().as_secs_f64();
                a
            };
            let physical = self.map.to_physical(&action);
            let (reward, terminated, truncated) = self.step(&mut ep, physical)?;
            self.observe(&agents::Transition {
                obs: ep.obs.clone(),
                // What the env received, in normalised units (clipped like the env clips).
                action: self.map.to_normalised(&physical),
                reward: reward as f32,
                terminated,
                truncated,
            })?;
            self.maybe_train(&ep)?;
            if self.after_round(&mut ep)? {
                return Ok(());
            }
        }
    }

    /// One decision of episode `ep` in the env, recorded in the episode (its figures, its
    /// actions, its next observation); returns the reward, `terminated` and `truncated`.
    fn step(&mut self, ep: &mut Episode, physical: sim::Action) -> Result<(f64, bool, bool)> {
        let r = step_repeated(
            &mut self.env,
            &physical,
            self.harness.action_repeat,
            &mut self.st.time,
        )?;
        ep.stats.add(&r);
        ep.ended = r.terminated || r.truncated;
        ep.actions.push(physical);
        self.st.counters.env_step += r.steps;
        let out = (r.reward, r.terminated, r.truncated);
        ep.obs = observation(r.obs, self.harness.obs);
        Ok(out)
    }

    /// What follows a step's round: the `train.csv` row, progress, and the episode's end.
    /// True when the episode is over (ended, or the step budget spent).
    fn after_round(&mut self, ep: &mut Episode) -> Result<bool> {
        self.maybe_log_train()?;
        self.report(ep.phase(), false);
        if ep.ended {
            let c = &mut self.st.counters;
            let logs = &mut self.logs;
            append(
                &mut logs.curve,
                &mut logs.board,
                &CurveRow {
                    env_step: c.env_step,
                    wall_time_s: self.wall_at_start + self.started.elapsed().as_secs_f64(),
                    episode: c.episode,
                    episode_return: ep.stats.episode_return,
                    length: ep.stats.length,
                    mean_abs_lateral_error_m: ep.stats.mean_abs_lateral_m(),
                    terminated: ep.stats.terminated,
                },
            )?;
            c.episode += 1;
            self.last_return = Some(ep.stats.episode_return);
            return Ok(true);
        }
        Ok(self.st.counters.env_step >= self.harness.steps)
    }

    fn observe(&mut self, t: &agents::Transition) -> Result<()> {
        let t0 = Instant::now();
        self.agent.observe(t).context("agent observe")?;
        self.st.time.observe_s += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Every `train_every` env steps after pretraining: a round of `updates_per_train`
    /// updates. A stop asked for before it ends the job at the round's start.
    fn maybe_train(&mut self, ep: &Episode) -> Result<()> {
        let c = &self.st.counters;
        if !c.pretrained || c.env_step < c.next_train_at {
            return Ok(());
        }
        self.train_round(
            ep,
            self.train.updates_per_train as u64,
            agents::Metrics::default(),
        )
    }

    /// The `left` updates that end the round of episode `ep`, after those whose running
    /// means `so_far` holds.
    fn train_round(&mut self, ep: &Episode, left: u64, so_far: agents::Metrics) -> Result<()> {
        let round = self.round(Some(ep), false, left, so_far)?;
        super::fault::point("update");
        let c = &mut self.st.counters;
        c.pending.add(&round);
        let every = self.train.train_every.max(1) as u64;
        while c.next_train_at <= c.env_step {
            c.next_train_at += every;
        }
        Ok(())
    }

    /// The last `left` updates of a round (`model_only`: of the pretraining; else of a
    /// training round in episode `ep`), after those whose running means `so_far` holds; one
    /// by one, so that a stop ends the job at the next update boundary
    /// ([`Runner::stop_in_round`]). The round's means, its metrics returned, are the same
    /// numbers whether or not it was cut.
    fn round(
        &mut self,
        ep: Option<&Episode>,
        model_only: bool,
        left: u64,
        mut so_far: agents::Metrics,
    ) -> Result<agents::Metrics> {
        for done in 0..left {
            if stop::requested() {
                return Err(self.stop_in_round(ep, left - done, &so_far));
            }
            let t0 = Instant::now();
            let one = self.updates(1, model_only)?;
            self.st.time.update_s += t0.elapsed().as_secs_f64();
            if one.updates > 0 {
                so_far.accumulate(&one);
                self.st.counters.updates += 1;
            }
            // Throttled: a round lasts a minute or more (SLAC's pretraining several), and the
            // parent's ETA needs this job's measured costs before the round ends.
            self.report(if model_only { "pretrain" } else { "train" }, false);
            super::fault::point("round-update");
        }
        Ok(so_far)
    }

    /// `n` agent updates (`model_only`: world-model pretraining) under the numerical guards:
    /// with `run.on_nonfinite = "stop"` the first NaN or ±inf stops the job, naming the
    /// component (no checkpoint is written after it, so the last one on disk is intact); with
    /// "skip" the updates run one by one and a poisoned one is dropped and counted.
    fn updates(&mut self, n: usize, model_only: bool) -> Result<agents::Metrics> {
        let done = self.st.counters.updates + self.st.counters.skipped_updates;
        if let Some(at) = self.harness.inject_nan_at_update {
            if at > done && at <= done + n as u64 {
                // By default the model, which every algorithm names first.
                let model = self.agent.components()[0];
                let into = self.harness.inject_nan_into.as_deref().unwrap_or(model);
                self.agent
                    .inject_nan((at - done - 1) as usize, into)
                    .context("run.inject_nan_into")?;
            }
        }
        let what = if model_only {
            "pretraining update"
        } else {
            "update"
        };
        let call = |agent: &mut dyn agents::Agent, k: usize| {
            if model_only {
                agent.train_model(k)
            } else {
                agent.train(k)
            }
        };
        let stop_hint = |first: u64, last: u64| {
            let which = if first == last {
                format!("{what} {first}")
            } else {
                format!("one of {what}s {first}..={last}")
            };
            format!(
                "{}: {which} failed; the job stops here and keeps its last checkpoint \
                 (`--set run.on_nonfinite=skip` drops such updates instead)",
                self.job.dir
            )
        };
        match self.harness.on_nonfinite {
            OnNonFinite::Stop => {
                call(self.agent.as_mut(), n).with_context(|| stop_hint(done + 1, done + n as u64))
            }
            OnNonFinite::Skip => {
                let mut m = agents::Metrics::default();
                for i in 0..n {
                    match call(self.agent.as_mut(), 1) {
                        Ok(one) => m.accumulate(&one),
                        Err(e @ agents::AgentError::NonFinite { .. }) => {
                            self.st.counters.skipped_updates += 1;
                            log::warn!(
                                "{}: {what} {} skipped: {e}",
                                self.job.dir,
                                done + i as u64 + 1
                            );
                        }
                        Err(e) => {
                            let at = done + i as u64 + 1;
                            return Err(e).context(stop_hint(at, at));
                        }
                    }
                }
                Ok(m)
            }
        }
    }

    /// A `train.csv` row once `log_every` env steps have passed and updates happened.
    fn maybe_log_train(&mut self) -> Result<()> {
        let c = &mut self.st.counters;
        if c.env_step < c.next_log_at {
            return Ok(());
        }
        while c.next_log_at <= c.env_step {
            c.next_log_at += self.harness.log_every;
        }
        self.write_train_row()
    }

    fn write_train_row(&mut self) -> Result<()> {
        let c = &mut self.st.counters;
        if c.pending.updates == 0 {
            return Ok(());
        }
        let row = TrainRow::new(c.updates, c.env_step, c.pending.means());
        c.pending = Default::default();
        append(&mut self.logs.train, &mut self.logs.board, &row)
    }

    fn at_episode_boundary(&mut self) -> Result<()> {
        let c = &self.st.counters;
        if !c.pretrained && c.env_step >= self.train.prefill_steps as u64 && c.env_step > 0 {
            self.pretrain()?;
        }
        if self.st.counters.env_step >= self.harness.steps {
            return Ok(()); // `finish` evaluates and checkpoints.
        }
        if self.st.counters.env_step >= self.st.counters.next_eval_at {
            self.evaluate(false)?;
            let c = &mut self.st.counters;
            while c.next_eval_at <= c.env_step {
                c.next_eval_at += self.harness.eval_every;
            }
        }
        if self.st.counters.env_step >= self.st.counters.next_checkpoint_at {
            let c = &mut self.st.counters;
            while c.next_checkpoint_at <= c.env_step {
                c.next_checkpoint_at += self.harness.checkpoint_every;
            }
            self.checkpoint()?;
        }
        Ok(())
    }

    /// The model's pretraining, or the rest of it after a stop cut it short.
    fn pretrain(&mut self) -> Result<()> {
        self.report("pretrain", true);
        let (left, so_far) = match self.st.counters.round.take() {
            Some(cut) => {
                log::info!(
                    "{}: pretraining goes on: {} of its {} updates to go",
                    self.job.dir,
                    cut.left,
                    self.train.pretrain_updates
                );
                (cut.left, cut.metrics())
            }
            None => {
                log::info!(
                    "{}: pretraining the model: {} updates on {} prefill steps",
                    self.job.dir,
                    self.train.pretrain_updates,
                    self.agent.replay_len()
                );
                (
                    self.train.pretrain_updates as u64,
                    agents::Metrics::default(),
                )
            }
        };
        let m = self.round(None, true, left, so_far)?;
        let c = &mut self.st.counters;
        c.pending.add(&m);
        c.pretrained = true;
        c.next_train_at = c.env_step + self.train.train_every.max(1) as u64;
        // Pretraining gets its own row, so its losses are not mixed with the main loop's.
        self.write_train_row()
    }

    /// An evaluation, and the reconstruction figure of its first episode when `record` (for
    /// `recon.png`) or TensorBoard asks for it.
    fn evaluate(&mut self, record: bool) -> Result<(EvalResult, Option<image::RgbImage>)> {
        self.report("eval", true);
        let figure = record || self.logs.board.is_some();
        let frames = if figure { recon::FRAMES } else { 0 };
        let envs = match &mut self.eval_envs {
            Some(envs) => envs,
            none => none.insert(eval::eval_envs(&self.scenario, self.harness.eval_episodes)?),
        };
        let result = evaluate(
            envs,
            &self.scenario,
            self.agent.as_mut(),
            &self.map,
            self.harness.action_repeat,
            self.harness.obs,
            frames,
            &mut self.st.time,
            self.st.counters.env_step,
        )
        .context("evaluation")?;
        let row = result.record(self.st.counters.env_step);
        let logs = &mut self.logs;
        append(&mut logs.eval, &mut logs.board, &row)?;
        let figure = recon::figure(&result.recording, self.agent.as_mut())?;
        if let (Some(board), Some(img)) = (&mut self.logs.board, &figure) {
            board.image("eval/reconstruction", row.env_step, img)?;
        }
        log::info!(
            "{}: eval at env step {}: return {} lateral error {} m, {}/{} episodes completed",
            self.job.dir,
            row.env_step,
            row.return_mean,
            row.lateral_error_mean_m,
            row.completed.unwrap_or_default(),
            row.episodes
        );
        Ok((result, figure))
    }

    fn checkpoint(&mut self) -> Result<()> {
        self.report("checkpoint", true);
        let t0 = Instant::now();
        self.logs.sync()?;
        self.st.csv = self.logs.lengths();
        self.st.wall_time_s = self.wall_time_s();
        self.st.time.total_s = self.total_at_start + self.started.elapsed().as_secs_f64();
        state::write(&self.dir, self.agent.as_mut(), &self.st)?;
        let secs = t0.elapsed().as_secs_f64();
        self.st.time.checkpoint_s += secs;
        log::debug!(
            "{}: checkpoint at env step {} in {secs:.2} s",
            self.job.dir,
            self.st.counters.env_step
        );
        Ok(())
    }

    fn finish(&mut self) -> Result<()> {
        self.write_train_row()?;
        if let (_, Some(figure)) = self.evaluate(true)? {
            recon::save(&self.dir.join("recon.png"), &figure)?;
        }
        self.st.counters.finished = true;
        self.checkpoint()?;
        state::mark_done(&self.dir, self.st.counters.env_step)?;
        // The checkpoint's own time is only known after it is written.
        self.st.time.total_s = self.total_at_start + self.started.elapsed().as_secs_f64();
        log::info!("{}: done; {}", self.job.dir, self.st.time.summary());
        self.report("done", true);
        Ok(())
    }
}
