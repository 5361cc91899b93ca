//! The evaluation protocol (README, "Evaluation protocol"): `eval_episodes` episodes with
//! fixed seeds disjoint from the training seeds ([`crate::run::plan::scenario_eval_seed`]), noise
//! off (`Mode::Eval`), the same action repeat as training; reported as the mean and the population standard
//! deviation (ddof 0) over episodes of the return and of the mean absolute lateral error.

use crate::records::EvalRow;
use crate::run::actions::ActionMap;
use crate::run::episode::{observation, step_repeated, EpisodeStats};
use crate::run::plan::{scenario_eval_seed, ObsMode};
use crate::run::state::TimeSplit;
use anyhow::{Context, Result};
use sim::env::Env;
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

/// Evaluates `agent` at env step `point` (which seeds its evaluation generator).
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    env: &mut impl Env,
    scenario: &sim::Scenario,
    agent: &mut dyn agents::Agent,
    map: &ActionMap,
    repeat: u32,
    obs_mode: ObsMode,
    episodes: u32,
    record_frames: usize,
    time: &mut TimeSplit,
    point: u64,
) -> Result<EvalResult> {
    agent.begin_evaluation(point);
    let mut result = EvalResult {
        episodes: Vec::new(),
        recording: Recording::default(),
    };
    for i in 0..episodes {
        let t0 = Instant::now();
        let (obs, _) = env
            .reset(scenario_eval_seed(scenario, i as u64))
            .context("env reset")?;
        time.env_s += t0.elapsed().as_secs_f64();
        let record = i == 0 && record_frames > 0;
        if record {
            result.recording.images.extend_from_slice(&obs.image);
            result.recording.actions.extend([0.0, 0.0]);
            result.recording.frames = 1;
        }
        let mut obs = observation(obs, obs_mode);
        let mut stats = EpisodeStats::default();
        loop {
            let t0 = Instant::now();
            let action = agent.act(&obs, agents::Mode::Eval).context("agent act")?;
            time.act_s += t0.elapsed().as_secs_f64();
            let r = step_repeated(env, &map.to_physical(&action), repeat, time)?;
            stats.add(&r);
            if record && result.recording.frames < record_frames {
                result.recording.images.extend_from_slice(&r.obs.image);
                result
                    .recording
                    .actions
                    .extend(action.0.iter().map(|a| a.clamp(-1.0, 1.0)));
                result.recording.frames += 1;
            }
            if r.terminated || r.truncated {
                break;
            }
            obs = observation(r.obs, obs_mode);
        }
        result.episodes.push(stats);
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
