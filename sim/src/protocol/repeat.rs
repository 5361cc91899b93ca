//! Action repeat: one decision applied for several env steps, rewards summed, and only the
//! frame the decision ends on drawn (the agent never sees the others, and the camera is most
//! of a step's cost).

use crate::env::{Action, Env, EnvError, Info, Obs};

/// The action repeat a user gets unless they choose one: that of `bench run`'s default
/// preset (`cpu`) and of the committed reference runs (Dreamer's action repeat 2), so a
/// Python user trains on the task the harness trains on.
pub const DEFAULT_ACTION_REPEAT: u32 = 2;

/// An action repeat is a whole number of env steps, at least one.
pub fn check_action_repeat(repeat: u64) -> Result<u32, String> {
    match u32::try_from(repeat) {
        Ok(r) if r >= 1 => Ok(r),
        _ => Err(format!(
            "action_repeat must be from 1 to {}, not {repeat}",
            u32::MAX
        )),
    }
}

/// One decision applied for up to `repeat` env steps (fewer if the episode ends).
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// The observation the decision ends on (the only frame drawn).
    pub obs: Obs,
    /// Sum of the env rewards, in step order from 0.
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
    /// The last step's diagnostics.
    pub info: Info,
}

impl Default for Decision {
    fn default() -> Decision {
        Decision {
            obs: Obs::default(),
            reward: 0.0,
            terminated: false,
            truncated: false,
            stalled: false,
            hour: f64::NAN,
            steps: 0,
            abs_lateral_sum: 0.0,
            speed_sum: 0.0,
            info: Info::default(),
        }
    }
}

impl Decision {
    /// Adds one env step; true when it ended the episode.
    pub fn add(&mut self, reward: f64, terminated: bool, truncated: bool, info: &Info) -> bool {
        self.reward += reward;
        self.steps += 1;
        self.abs_lateral_sum += info.lateral_error_m.abs();
        self.speed_sum += info.speed_mps;
        self.terminated = terminated;
        self.truncated = truncated;
        self.stalled = info.stalled;
        if self.steps == 1 {
            self.hour = info.hour;
        }
        self.info = *info;
        terminated || truncated
    }

    pub fn ended(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// Where a decision failed: one of its steps, or drawing the frame it ends on.
#[derive(Debug, Clone, thiserror::Error)]
pub enum DecisionError {
    #[error("env step")]
    Step(#[source] EnvError),
    #[error("env render")]
    Observe(#[source] EnvError),
}

impl DecisionError {
    pub fn into_env_error(self) -> EnvError {
        match self {
            DecisionError::Step(e) | DecisionError::Observe(e) => e,
        }
    }
}

/// Applies `action` for `repeat` env steps (at least one; fewer if the episode ends) with
/// [`Env::step_unrendered`], then draws the state it ends in with [`Env::observe`].
pub fn step_repeated(
    env: &mut impl Env,
    action: &Action,
    repeat: u32,
) -> Result<Decision, DecisionError> {
    let mut out = Decision::default();
    for _ in 0..repeat.max(1) {
        let step = env.step_unrendered(action).map_err(DecisionError::Step)?;
        if out.add(step.reward, step.terminated, step.truncated, &step.info) {
            break;
        }
    }
    out.obs = env.observe().map_err(DecisionError::Observe)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DrivingEnv, Scenario};

    #[test]
    fn a_decision_sums_its_steps_and_draws_the_frame_it_ends_on() {
        let sc = Scenario::ring();
        let action = Action {
            accel: 1.0,
            steer: 0.05,
        };
        let mut single = DrivingEnv::new(&sc).unwrap();
        single.reset(3).unwrap();
        let steps: Vec<_> = (0..3).map(|_| single.step(&action).unwrap()).collect();
        let mut repeated = DrivingEnv::new(&sc).unwrap();
        repeated.reset(3).unwrap();
        let d = step_repeated(&mut repeated, &action, 3).unwrap();
        assert_eq!(d.steps, 3);
        assert_eq!(
            d.reward,
            0.0 + steps[0].reward + steps[1].reward + steps[2].reward
        );
        assert_eq!(d.hour, steps[0].info.hour);
        assert_eq!(d.info, steps[2].info);
        assert_eq!(d.obs, steps[2].obs);
        let lat: f64 = steps.iter().map(|s| s.info.lateral_error_m.abs()).sum();
        assert_eq!(d.abs_lateral_sum, lat);
    }

    #[test]
    fn a_decision_stops_at_the_episode_end() {
        let mut sc = Scenario::ring();
        sc.task.max_steps = 5;
        let mut env = DrivingEnv::new(&sc).unwrap();
        env.reset(0).unwrap();
        let a = Action::default();
        assert_eq!(step_repeated(&mut env, &a, 3).unwrap().steps, 3);
        let last = step_repeated(&mut env, &a, 3).unwrap();
        assert_eq!((last.steps, last.truncated, last.info.step), (2, true, 5));
        assert!(matches!(
            step_repeated(&mut env, &a, 3),
            Err(DecisionError::Step(EnvError::EpisodeOver))
        ));
        assert_eq!(
            check_action_repeat(0).unwrap_err(),
            format!("action_repeat must be from 1 to {}, not 0", u32::MAX)
        );
        assert_eq!(check_action_repeat(4), Ok(4));
        assert!(check_action_repeat(1 << 32).is_err());
    }
}
