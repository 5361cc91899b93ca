//! The settings of a resolved config that every algorithm shares, in the form the shell and
//! the learners read them: they need not know the config's other algorithms.

use crate::device::DeviceChoice;
use crate::pixels::PixelScaling;
use crate::precision::Precision;
use serde::{Deserialize, Serialize};

/// Replay and update schedule, shared by all algorithms (the harness reads the schedule).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// B: sequences per model update.
    pub batch: usize,
    /// L: steps per sequence.
    pub seq_len: usize,
    pub replay_capacity: usize,
    /// Random-policy steps collected before learning starts.
    pub prefill_steps: usize,
    /// Model updates on the prefill data before the main loop (the paper's pretraining).
    pub pretrain_updates: usize,
    /// Every `train_every` env steps, `updates_per_train` updates.
    pub train_every: usize,
    pub updates_per_train: usize,
}

/// What an agent takes from its config besides its algorithm's own sections.
#[derive(Clone, Debug, PartialEq)]
pub struct Shared {
    pub seed: u64,
    pub device: DeviceChoice,
    pub pixels: PixelScaling,
    pub precision: Precision,
    pub train: TrainConfig,
}
