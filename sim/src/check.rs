//! The library's env checker, after Gymnasium's `check_env`: determinism from the seed,
//! sensitivity to the seed, finite values, observations within the spec, invalid actions
//! rejected.

use crate::env::{Action, Env, EnvError, Obs, Step};
use crate::policy::{Policy, RandomPolicy};

#[derive(Debug, Clone, PartialEq)]
pub struct CheckReport {
    pub steps: usize,
    pub episodes: usize,
}

#[derive(Debug, Clone, thiserror::Error)]
#[error("check_env: {0}")]
pub struct CheckError(pub String);

impl From<EnvError> for CheckError {
    fn from(e: EnvError) -> Self {
        CheckError(e.to_string())
    }
}

fn fail<T>(msg: String) -> Result<T, CheckError> {
    Err(CheckError(msg))
}

/// One rollout of `steps` steps under a seeded random policy, resetting with `seed + k` after
/// each episode; returns every observation and reward.
fn rollout(
    env: &mut impl Env,
    seed: u64,
    steps: usize,
) -> Result<(Vec<Obs>, Vec<f64>, usize), CheckError> {
    let spec = env.spec();
    let mut policy = RandomPolicy::new(&spec, seed ^ 0x5eed);
    let (obs, mut info) = env.reset(seed)?;
    let mut observations = vec![obs];
    let mut rewards = Vec::new();
    let mut episodes = 1;
    for _ in 0..steps {
        let Step {
            obs,
            reward,
            terminated,
            truncated,
            info: next,
        } = env.step(&policy.act(&info))?;
        check_step(&spec, &obs, reward, &next)?;
        observations.push(obs);
        rewards.push(reward);
        info = next;
        if terminated || truncated {
            let (obs, next) = env.reset(seed + episodes as u64)?;
            if !obs.is_first {
                return fail("reset() returned an observation without is_first".into());
            }
            observations.push(obs);
            info = next;
            episodes += 1;
        }
    }
    Ok((observations, rewards, episodes))
}

fn check_step(
    spec: &crate::env::EnvSpec,
    obs: &Obs,
    reward: f64,
    info: &crate::env::Info,
) -> Result<(), CheckError> {
    let [h, w, c] = spec.image_shape;
    if obs.image.len() != h * w * c {
        return fail(format!(
            "image has {} bytes, spec says {}",
            obs.image.len(),
            h * w * c
        ));
    }
    if obs.state.len() != spec.state_dim {
        return fail(format!(
            "state has {} values, spec says {}",
            obs.state.len(),
            spec.state_dim
        ));
    }
    if let Some(x) = obs.state.iter().find(|x| !x.is_finite()) {
        return fail(format!("state holds a non-finite value {x}"));
    }
    if !reward.is_finite() {
        return fail(format!("reward {reward} is not finite"));
    }
    if let Some((name, x)) = info.numbers().into_iter().find(|(_, x)| !x.is_finite()) {
        return fail(format!("info.{name} = {x} is not finite"));
    }
    let a = [info.applied_accel_mps2, info.applied_steer_rad];
    for k in 0..2 {
        if a[k] < spec.action_low[k] - 1e-9 || a[k] > spec.action_high[k] + 1e-9 {
            return fail(format!("applied action {a:?} outside the bounds"));
        }
    }
    Ok(())
}

/// Runs the checks over `steps` steps (200 is the usual figure).
pub fn check_env(env: &mut impl Env, steps: usize) -> Result<CheckReport, CheckError> {
    let seed = 12345;
    let (obs_a, rew_a, episodes) = rollout(env, seed, steps)?;
    let (obs_b, rew_b, _) = rollout(env, seed, steps)?;
    if obs_a.len() != obs_b.len() {
        return fail("the same seed gave episodes of different lengths".into());
    }
    if let Some(t) = (0..obs_a.len()).find(|&t| obs_a[t] != obs_b[t]) {
        return fail(format!(
            "the same seed gave different observations at step {t}"
        ));
    }
    if rew_a
        .iter()
        .map(|r| r.to_bits())
        .ne(rew_b.iter().map(|r| r.to_bits()))
    {
        return fail("the same seed gave different rewards".into());
    }
    let (obs_c, rew_c, _) = rollout(env, seed + 1000, steps.min(20))?;
    if obs_c[0] == obs_a[0] && rew_c[..] == rew_a[..rew_c.len()] {
        return fail("a different seed gave the same first observation and rewards".into());
    }
    let first = &obs_a[0].image;
    if first.iter().all(|&b| b == first[0]) {
        return fail("the first camera frame is a constant image".into());
    }
    env.reset(seed)?;
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        match env.step(&Action {
            accel: bad,
            steer: 0.0,
        }) {
            Err(EnvError::InvalidAction { .. }) => {}
            other => return fail(format!("a non-finite action was not rejected: {other:?}")),
        }
    }
    Ok(CheckReport { steps, episodes })
}
