//! The evaluation protocol (README, "Evaluation protocol"): `eval_episodes` episodes with
//! fixed seeds disjoint from the training seeds ([`crate::run::plan::scenario_eval_seed`]), noise
//! off (`Mode::Eval`), the same action repeat as training; reported as the mean and the population standard
//! deviation (ddof 0) over episodes of the return and of the mean absolute lateral error.
//! The episodes run side by side, one env each of a [`VecEnv`], the agent acting for all of
//! them in one pass ([`agents::Agent::act_batch`]): each episode sees what it would alone (its
//! seed, its frames), and the batch renders and infers at once.

use crate::records::EvalRow;
use crate::run::actions::ActionMap;
use crate::run::episode::{observation, EpisodeStats};
use crate::run::plan::{scenario_eval_seed, ObsMode};
use crate::run::state::TimeSplit;
use anyhow::{ensure, Context, Result};
use sim::VecEnv;
use std::time::Instant;

/// Frames and the actions that led to them (normalised, Dreamer convention) of one episode.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    pub images: Vec<u8>,
    pub actions: Vec<f32>,
    pub frames: usize,
}

pub struct EvalResult {
    pub episodes: Vec<EpisodeStats>,
    /// Up to `record_frames` frames of the first episode.
    pub recording: Recording,
}

impl EvalResult {
    pub fn returns(&self) -> Vec<f64> {
        self.episodes.iter().map(|e| e.episode_return).collect()
    }

    pub fn lateral_errors(&self) -> Vec<f64> {
        self.episodes
            .iter()
            .map(|e| e.mean_abs_lateral_m())
            .collect()
    }

    /// Episodes that ended at the time limit, not by leaving the road or a collision.
    pub fn completed(&self) -> usize {
        self.episodes.iter().filter(|e| !e.terminated).count()
    }

    /// Unfinished episodes that the stall rule ended.
    pub fn stalled(&self) -> usize {
        self.episodes.iter().filter(|e| e.stalled).count()
    }

    /// The `eval.csv` row of this evaluation, taken at `env_step`.
    pub fn record(&self, env_step: u64) -> EvalRow {
        let (return_mean, return_std) = mean_std(&self.returns());
        let (lateral_error_mean_m, lateral_error_std_m) = mean_std(&self.lateral_errors());
        let speeds: Vec<f64> = self.episodes.iter().map(|e| e.mean_speed_mps()).collect();
        EvalRow {
            env_step,
            episodes: self.episodes.len() as u64,
            return_mean,
            return_std,
            lateral_error_mean_m,
            lateral_error_std_m,
            completed: Some(self.completed() as u64),
            speed_mean_mps: Some(mean_std(&speeds).0),
            stalled: Some(self.stalled() as u64),
        }
    }
}

/// Mean and population standard deviation.
pub fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len().max(1) as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// The envs of an evaluation of `episodes` episodes on `scenario`: one per episode.
pub fn eval_envs(scenario: &sim::Scenario, episodes: u32) -> Result<VecEnv> {
    VecEnv::new(scenario, episodes.max(1) as usize).context("creating the evaluation envs")
}

/// Evaluates `agent` at env step `point` (which seeds its evaluation generator): one episode
/// per env of `envs`, episode `i` on evaluation seed `i`.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    envs: &mut VecEnv,
    scenario: &sim::Scenario,
    agent: &mut dyn agents::Agent,
    map: &ActionMap,
    repeat: u32,
    obs_mode: ObsMode,
    record_frames: usize,
    time: &mut TimeSplit,
    point: u64,
) -> Result<EvalResult> {
    agent.begin_evaluation(point);
    let n = envs.len();
    let first_seed = scenario_eval_seed(scenario, 0);
    // The batch seeds env i with first_seed + i: the evaluation seeds while they last, which
    // `bench run` and `bench eval` check before an evaluation starts.
    ensure!(
        scenario_eval_seed(scenario, n as u64 - 1) == first_seed + n as u64 - 1,
        "{n} evaluation episodes but the scenario has fewer evaluation seeds"
    );
    let t0 = Instant::now();
    let started = envs.reset(first_seed).context("env reset")?;
    time.env_s += t0.elapsed().as_secs_f64();
    let mut result = EvalResult {
        episodes: vec![EpisodeStats::default(); n],
        recording: Recording::default(),
    };
    if record_frames > 0 {
        result
            .recording
            .images
            .extend_from_slice(&started[0].0.image);
        result.recording.actions.extend([0.0, 0.0]);
        result.recording.frames = 1;
    }
    let mut obs: Vec<agents::Observation> = started
        .into_iter()
        .map(|(o, _)| observation(o, obs_mode))
        .collect();
    let mut running = vec![true; n];
    while running.contains(&true) {
        let t0 = Instant::now();
        let actions = agent
            .act_batch(&obs, agents::Mode::Eval)
            .context("agent act")?;
        time.act_s += t0.elapsed().as_secs_f64();
        let physical: Vec<sim::Action> = actions.iter().map(|a| map.to_physical(a)).collect();
        let t0 = Instant::now();
        let decisions = envs.step_repeated(&physical, repeat)?;
        time.env_s += t0.elapsed().as_secs_f64();
        for (i, d) in decisions.into_iter().enumerate() {
            if running[i] {
                result.episodes[i].add(&d);
                running[i] = !(d.terminated || d.truncated);
                let recording = &mut result.recording;
                if i == 0 && recording.frames > 0 && recording.frames < record_frames {
                    recording.images.extend_from_slice(&d.obs.image);
                    recording
                        .actions
                        .extend(actions[0].0.iter().map(|a| a.clamp(-1.0, 1.0)));
                    recording.frames += 1;
                }
            }
            // An ended episode's env starts another that nobody reads; the batch keeps
            // acting for it, so that the rows stay together (one `is_first` for all).
            obs[i] = observation(d.obs, obs_mode);
            obs[i].is_first = false;
        }
    }
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn completed_counts_episodes_that_ended_at_the_time_limit() {
        let ep = |terminated, stalled| EpisodeStats {
            episode_return: 1.0,
            length: 10,
            abs_lateral_sum: 0.0,
            speed_sum: 20.0 * if terminated { 1.0 } else { 4.0 },
            terminated,
            stalled,
            start_hour: 12.0,
        };
        let result = EvalResult {
            episodes: vec![
                ep(false, false),
                ep(true, true),
                ep(false, false),
                ep(true, false),
            ],
            recording: Recording::default(),
        };
        let row = result.record(300);
        assert_eq!((row.env_step, row.episodes), (300, 4));
        assert_eq!(result.completed(), 2);
        assert_eq!(row.completed, Some(2));
        assert_eq!(result.stalled(), 1);
        assert_eq!(row.stalled, Some(1));
        // Mean speeds 8, 2, 8, 2 m/s (speed sums 80, 20, 80, 20 over 10 steps): mean 5.
        assert_eq!(row.speed_mean_mps, Some(5.0));
    }
}
