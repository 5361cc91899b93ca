//! Stepping the simulator on behalf of an agent, through the env protocol of
//! [`sim::protocol`] (the Python binding's too): observation conversion, action repeat, and
//! the per-episode figures that `curve.csv` and `eval.csv` report.

use super::state::TimeSplit;
use anyhow::Result;
use sim::env::{Env, Obs};
use sim::ObsMode;
use std::time::Instant;

pub use sim::protocol::EpisodeStats;

/// What the agent sees of an observation: the camera image only (the paper's setting; the
/// ground-truth state vector stays in the harness), or with `run.obs = "state"` the state
/// vector only.
pub fn observation(obs: Obs, mode: ObsMode) -> agents::Observation {
    let Obs {
        image,
        state,
        is_first,
    } = mode.select(obs);
    agents::Observation {
        image,
        state,
        is_first,
    }
}

/// One agent decision applied for `repeat` env steps (fewer if the episode ends), timed
/// into `time.env_s`.
pub fn step_repeated(
    env: &mut impl Env,
    action: &sim::Action,
    repeat: u32,
    time: &mut TimeSplit,
) -> Result<sim::Decision> {
    let t0 = Instant::now();
    let out = sim::protocol::step_repeated(env, action, repeat)?;
    time.env_s += t0.elapsed().as_secs_f64();
    Ok(out)
}
