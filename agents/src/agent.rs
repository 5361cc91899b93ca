//! The interface the harness drives. It depends on no algorithm: the implementations are
//! built by `factory`, and most of their code is the shared `shell`.

use crate::config::AgentConfig;
use crate::error::Result;
use crate::spec::{Action, Mode, Observation, Transition};
use std::path::Path;

/// Losses and statistics of a `train` call, averaged over its updates. Names match the
/// columns of `train.csv`; an algorithm leaves out what it does not have (`None`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Metrics {
    pub updates: usize,
    pub loss_model: Option<f64>,
    pub loss_recon: Option<f64>,
    pub loss_reward: Option<f64>,
    pub loss_kl: Option<f64>,
    pub loss_actor: Option<f64>,
    pub loss_critic1: Option<f64>,
    pub loss_critic2: Option<f64>,
    pub value_mean: Option<f64>,
    pub entropy: Option<f64>,
}

impl Metrics {
    /// The `train.csv` columns, in order.
    pub const COLUMNS: [&'static str; 9] = [
        "loss_model",
        "loss_recon",
        "loss_reward",
        "loss_kl",
        "loss_actor",
        "loss_critic1",
        "loss_critic2",
        "value_mean",
        "entropy",
    ];

    pub fn values(&self) -> [Option<f64>; 9] {
        [
            self.loss_model,
            self.loss_recon,
            self.loss_reward,
            self.loss_kl,
            self.loss_actor,
            self.loss_critic1,
            self.loss_critic2,
            self.value_mean,
            self.entropy,
        ]
    }

    /// Running mean: folds one update's metrics into `self` (which holds `self.updates`).
    pub fn accumulate(&mut self, one: &Metrics) {
        let n = self.updates as f64;
        let mix = |acc: &mut Option<f64>, x: Option<f64>| {
            if let Some(x) = x {
                *acc = Some(acc.map_or(x, |a| (a * n + x) / (n + 1.0)));
            }
        };
        mix(&mut self.loss_model, one.loss_model);
        mix(&mut self.loss_recon, one.loss_recon);
        mix(&mut self.loss_reward, one.loss_reward);
        mix(&mut self.loss_kl, one.loss_kl);
        mix(&mut self.loss_actor, one.loss_actor);
        mix(&mut self.loss_critic1, one.loss_critic1);
        mix(&mut self.loss_critic2, one.loss_critic2);
        mix(&mut self.value_mean, one.value_mean);
        mix(&mut self.entropy, one.entropy);
        self.updates += 1;
    }
}

pub trait Agent {
    /// The action for `obs`. The agent keeps its own recurrent state between calls and resets
    /// it when `obs.is_first`. Explore adds the configured noise; Eval does not.
    fn act(&mut self, obs: &Observation, mode: Mode) -> Result<Action>;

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

    fn config(&self) -> &AgentConfig;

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
