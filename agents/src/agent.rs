//! The interface the harness drives. It depends on no algorithm: the implementations are
//! built by `factory`, and most of their code is the shared `shell`.

use crate::error::Result;
use crate::spec::{Action, Mode, Observation, Transition};
use std::path::Path;

pub use crate::metrics::Metrics;

pub trait Agent {
    /// The action for `obs`. The agent keeps its own recurrent state between calls and resets
    /// it when `obs.is_first`. Explore adds the configured noise; Eval does not.
    fn act(&mut self, obs: &Observation, mode: Mode) -> Result<Action>;

    /// [`Agent::act`] for several episodes side by side (an evaluation's), one recurrent
    /// state per observation, in one pass through the networks. The observations start their
    /// episodes together (all `is_first`) or continue them together; a batch of one is `act`.
    /// Replaces the recurrent state `act` keeps: training acting starts a new episode after.
    fn act_batch(&mut self, obs: &[Observation], mode: Mode) -> Result<Vec<Action>>;

    /// Starts an evaluation: the evaluation episodes that follow draw from a generator of
    /// their own, seeded from the agent's seed and `point` (the env step the evaluation is
    /// made at), never from the acting one. So evaluating does not change training, and
    /// re-evaluating a checkpoint made at `point` reproduces the run's own evaluation.
    fn begin_evaluation(&mut self, point: u64);

    /// Records one environment step in the agent's replay.
    fn observe(&mut self, transition: &Transition) -> Result<()>;

    /// `n_updates` gradient updates on replayed data.
    fn train(&mut self, n_updates: usize) -> Result<Metrics>;

    /// Updates that only fit the world model (pretraining on the prefill data).
    fn train_model(&mut self, n_updates: usize) -> Result<Metrics>;

    /// Steps stored in the replay.
    fn replay_len(&self) -> usize;

    /// Writes weights, optimiser state, RNG states, the replay and the config into `dir`.
    /// (`&mut`: the same named parts serve saving and loading; saving changes nothing.)
    fn save(&mut self, dir: &Path) -> Result<()>;

    /// Restores what `save` wrote; the agent must have been built from the same config.
    fn load(&mut self, dir: &Path) -> Result<()>;

    /// The parts whose losses and gradients are guarded, the model first (as `inject_nan` and
    /// non-finite errors name them).
    fn components(&self) -> Vec<&'static str>;

    /// Test hook for the numerical guards: makes the loss of `component` NaN in the update
    /// `after` updates from now (0: the next). An unknown component is an error that lists
    /// the agent's components. `train` then fails with [`crate::AgentError::NonFinite`].
    fn inject_nan(&mut self, after: usize, component: &str) -> Result<()>;

    /// For figures (the paper's Fig. 5): filters the first `context` frames of one sequence
    /// through the model, then predicts the rest open loop from the actions alone. Uses
    /// posterior and prior means, so it draws no random numbers and leaves the agent as it was.
    /// `images` T×H×W×C u8, `actions` T×A normalised (`actions[t]` led to `images[t]`).
    /// `None` when the agent has no such model.
    fn reconstruct(
        &mut self,
        _images: &[u8],
        _actions: &[f32],
        _context: usize,
    ) -> Result<Option<Reconstruction>> {
        Ok(None)
    }
}

/// What [`Agent::reconstruct`] returns: T frames each, HWC u8 like the input.
#[derive(Clone, Debug, PartialEq)]
pub struct Reconstruction {
    /// The decoder's image of every frame's posterior state.
    pub posterior: Vec<u8>,
    /// Posterior images for the context frames, then the prior's open-loop predictions.
    pub open_loop: Vec<u8>,
}
