//! Stepping the simulator on behalf of an agent: observation conversion, action repeat, and
//! the per-episode figures that `curve.csv` and `eval.csv` report.

use super::plan::ObsMode;
use super::state::TimeSplit;
use anyhow::{Context, Result};
use sim::env::{Env, Obs};
use std::time::Instant;

/// What the agent sees of an observation: the camera image only (the paper's setting; the
/// ground-truth state vector stays in the harness), or with `run.obs = "state"` the state
/// vector only.
pub fn observation(obs: Obs, mode: ObsMode) -> agents::Observation {
    let (image, state) = match mode {
        ObsMode::Image => (obs.image, Vec::new()),
        ObsMode::State => (Vec::new(), obs.state),
    };
    agents::Observation {
        image,
        state,
        is_first: obs.is_first,
    }
}

/// One agent decision applied for `repeat` env steps (fewer if the episode ends).
pub struct Repeated {
    pub obs: Obs,
    /// Sum of the env rewards.
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    /// Ended by the stall rule (too slow for too long), not by leaving the road.
    pub stalled: bool,
    /// The hour of day at the first of those steps (the light the camera saw).
    pub hour: f64,
    /// Env steps taken.
    pub steps: u64,
    /// Σ |lateral error| over those steps (m).
    pub abs_lateral_sum: f64,
    /// Σ forward speed over those steps (m/s).
    pub speed_sum: f64,
}

pub fn step_repeated(
    env: &mut impl Env,
    action: &sim::Action,
    repeat: u32,
    time: &mut TimeSplit,
) -> Result<Repeated> {
    let t0 = Instant::now();
    let mut out = Repeated {
        obs: Obs::default(),
        reward: 0.0,
        terminated: false,
        truncated: false,
        stalled: false,
        hour: f64::NAN,
        steps: 0,
        abs_lateral_sum: 0.0,
        speed_sum: 0.0,
    };
    for _ in 0..repeat.max(1) {
        let step = env.step_unrendered(action).context("env step")?;
        out.reward += step.reward;
        out.steps += 1;
        out.abs_lateral_sum += step.info.lateral_error_m.abs();
        out.speed_sum += step.info.speed_mps;
        out.terminated = step.terminated;
        out.truncated = step.truncated;
        out.stalled = step.info.stalled;
        if out.steps == 1 {
            out.hour = step.info.hour;
        }
        if step.terminated || step.truncated {
            break;
        }
    }
    // Only the frame the decision ends on is drawn: the agent never sees the others.
    out.obs = env.observe().context("env render")?;
    time.env_s += t0.elapsed().as_secs_f64();
    Ok(out)
}

/// Figures of one finished episode.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpisodeStats {
    pub episode_return: f64,
    /// Env steps.
    pub length: u64,
    pub abs_lateral_sum: f64,
    pub speed_sum: f64,
    pub terminated: bool,
    /// Terminated by the stall rule rather than by leaving the road or a collision.
    pub stalled: bool,
    /// Hour of day at the episode's first step.
    pub start_hour: f64,
}

impl EpisodeStats {
    pub fn add(&mut self, r: &Repeated) {
        if self.length == 0 {
            self.start_hour = r.hour;
        }
        self.episode_return += r.reward;
        self.length += r.steps;
        self.abs_lateral_sum += r.abs_lateral_sum;
        self.speed_sum += r.speed_sum;
        self.terminated = r.terminated;
        self.stalled = r.stalled;
    }

    pub fn mean_abs_lateral_m(&self) -> f64 {
        self.abs_lateral_sum / self.length.max(1) as f64
    }

    /// Mean forward speed: a policy can keep its lane by standing still, and this tells.
    pub fn mean_speed_mps(&self) -> f64 {
        self.speed_sum / self.length.max(1) as f64
    }
}
