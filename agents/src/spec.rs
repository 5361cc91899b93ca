//! What an agent sees of the environment: observation and action specs, and the values that
//! travel between the harness and the agent. Nothing here knows about physics or rendering.

use crate::error::{AgentError, Result};
use serde::{Deserialize, Serialize};

/// An RGB camera image, stored height × width × channels (HWC), u8, as renderers produce it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ImageSpec {
    pub height: usize,
    pub width: usize,
    pub channels: usize,
}

impl ImageSpec {
    /// The paper's observation: 64×64 RGB.
    pub const RGB64: ImageSpec = ImageSpec {
        height: 64,
        width: 64,
        channels: 3,
    };

    pub fn len(&self) -> usize {
        self.height * self.width * self.channels
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The observation: an image, and optionally a state vector (ground truth, for ablations);
/// or the state vector alone (an empty image), which LVM and Dreamer learn from with an MLP
/// encoder and decoder.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ObsSpec {
    pub image: ImageSpec,
    /// Length of the optional f32 state vector; 0 when absent.
    pub state_dim: usize,
}

impl ObsSpec {
    /// State observations of `dim` values and no image.
    pub fn state_only(dim: usize) -> ObsSpec {
        ObsSpec {
            image: ImageSpec {
                height: 0,
                width: 0,
                channels: 0,
            },
            state_dim: dim,
        }
    }
}

impl Default for ObsSpec {
    fn default() -> Self {
        ObsSpec {
            image: ImageSpec::RGB64,
            state_dim: 0,
        }
    }
}

/// A continuous action in normalised units: every component in [low, high] (the harness maps
/// them to physical units, e.g. acceleration in m/s² and steering angle in rad).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionSpec {
    pub dim: usize,
    pub low: f32,
    pub high: f32,
}

impl Default for ActionSpec {
    /// The paper's action: longitudinal acceleration and steering angle, normalised to [-1, 1].
    fn default() -> Self {
        ActionSpec {
            dim: 2,
            low: -1.0,
            high: 1.0,
        }
    }
}

impl ActionSpec {
    /// From the networks' [-1, 1] to the spec's [low, high].
    pub fn denormalise(&self, a: &[f32]) -> Action {
        Action(
            a.iter()
                .map(|x| self.low + (x + 1.0) * 0.5 * (self.high - self.low))
                .collect(),
        )
    }

    /// From the spec's [low, high] to [-1, 1], the range the models see and store.
    pub fn normalise(&self, a: &Action) -> Action {
        Action(
            a.0.iter()
                .map(|x| (x - self.low) / (self.high - self.low) * 2.0 - 1.0)
                .collect(),
        )
    }

    /// Clamps every component into the bounds.
    pub fn clip(&self, action: &mut Action) {
        for a in &mut action.0 {
            *a = a.clamp(self.low, self.high);
        }
    }
}

/// One observation. `is_first` marks the first observation of an episode (after a reset).
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    /// HWC u8, `ObsSpec::image.len()` bytes.
    pub image: Vec<u8>,
    /// `ObsSpec::state_dim` values (empty when the spec has none).
    pub state: Vec<f32>,
    pub is_first: bool,
}

impl Observation {
    pub fn check(&self, spec: &ObsSpec) -> Result<()> {
        if self.image.len() != spec.image.len() {
            return Err(AgentError::Spec(format!(
                "image has {} bytes, spec {:?} needs {}",
                self.image.len(),
                spec.image,
                spec.image.len()
            )));
        }
        if self.state.len() != spec.state_dim {
            return Err(AgentError::Spec(format!(
                "state has {} values, spec needs {}",
                self.state.len(),
                spec.state_dim
            )));
        }
        Ok(())
    }
}

/// A normalised action, `ActionSpec::dim` components.
#[derive(Clone, Debug, PartialEq)]
pub struct Action(pub Vec<f32>);

/// How to act: exploring (noise on) while collecting data, or evaluating (noise off).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Explore,
    Eval,
}

/// One environment step as the agent records it, in the Dreamer convention: the observation
/// reached, the action that led to it (zeros on the first step), the reward received on
/// arriving, and whether it ends the episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    pub obs: Observation,
    /// The action taken before `obs`; all zeros when `obs.is_first`.
    pub action: Action,
    /// Reward received for the step that reached `obs`; 0 when `obs.is_first`.
    pub reward: f32,
    /// The episode ended inside the task (e.g. the car left the road): no bootstrap past it.
    pub terminated: bool,
    /// The episode was cut by a time limit: the next transition starts a new episode.
    pub truncated: bool,
}

impl Transition {
    /// The first transition of an episode, from the reset observation.
    pub fn first(obs: Observation, action_dim: usize) -> Transition {
        Transition {
            obs: Observation {
                is_first: true,
                ..obs
            },
            action: Action(vec![0.0; action_dim]),
            reward: 0.0,
            terminated: false,
            truncated: false,
        }
    }

    pub fn is_last(&self) -> bool {
        self.terminated || self.truncated
    }
}
