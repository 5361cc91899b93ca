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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::actions::{ActionMap, GaussianPolicy};
    use crate::run::plan::HarnessConfig;

    /// The fixture python/tests/test_harness_rewards.py replays through the Python binding.
    const FIXTURE: &str = "python/tests/data/harness_episode.json";

    /// One training episode as the harness's job loop steps it (`job.rs`, under `bench run`'s
    /// default preset): prefill actions through the harness's action map and action repeat.
    fn harness_episode(seed: u64, decisions: usize) -> serde_json::Value {
        let repeat = HarnessConfig::preset(agents::config::Preset::Cpu).action_repeat;
        let mut env = sim::DrivingEnv::new(&sim::Scenario::ring()).unwrap();
        let map = ActionMap::new(&env.spec());
        let mut policy = GaussianPolicy::new(seed ^ 0x9a55);
        env.reset(seed).unwrap();
        let (mut actions, mut rewards, mut steps) = (Vec::new(), Vec::new(), Vec::new());
        let mut time = TimeSplit::default();
        for _ in 0..decisions {
            let a = policy.act();
            let r = step_repeated(&mut env, &map.to_physical(&a), repeat, &mut time).unwrap();
            actions.push(a.0.iter().map(|&x| x as f64).collect::<Vec<_>>());
            rewards.push(r.reward);
            steps.push(r.info.step);
            if r.terminated || r.truncated {
                break;
            }
        }
        serde_json::json!({
            "scenario": "ring",
            "seed": seed,
            "action_repeat": repeat,
            "actions": actions,
            "rewards": rewards,
            "steps": steps,
        })
    }

    /// The harness's rewards for fixed actions are pinned in a fixture that the Python test
    /// suite replays (`LVMDRIVE_WRITE_FIXTURE=1` writes it anew after a deliberate change).
    #[test]
    fn the_harness_episode_matches_the_python_fixture() {
        let text = serde_json::to_string_pretty(&harness_episode(11, 120)).unwrap() + "\n";
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(FIXTURE);
        if std::env::var_os("LVMDRIVE_WRITE_FIXTURE").is_some() {
            std::fs::write(&path, &text).unwrap();
        }
        let fixture = std::fs::read_to_string(&path).expect("the fixture exists");
        assert_eq!(text, fixture, "the harness's episode changed: {FIXTURE}");
    }
}
