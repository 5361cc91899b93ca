//! What an algorithm tells the registry (`crate::algos`): its own config sections, their
//! presets, its part of the replay and update schedule, its validation, and how its agent is
//! built. One implementation per algorithm, in the algorithm's own file.

use crate::agent::Agent;
use crate::checkpoint::SavedConfig;
use crate::error::Result;
use crate::imagination::ImaginationConfig;
use crate::rssm::RssmConfig;
use crate::shared::{Shared, TrainConfig};
use crate::spec::{ActionSpec, ObsSpec};
use std::fmt::Debug;

/// An algorithm's sections of the config: the TOML tables beside the shared settings
/// (`[model]` and `[lvm]` for LVM). The type must refuse fields it lacks
/// (`#[serde(deny_unknown_fields)]`), so that a section of another algorithm is an error.
pub trait Algorithm: Debug + Send + Sync {
    /// The paper-size sections (LVM's table; the other algorithms' own papers' defaults).
    fn paper() -> Self
    where
        Self: Sized;

    /// The paper's replay and update schedule for this algorithm.
    fn paper_schedule(&self) -> TrainConfig;

    /// The `cpu` preset's changes to the paper's sections and schedule (the `cpu` preset's
    /// shared settings are set by the config itself).
    fn shrink_cpu(&mut self, train: &mut TrainConfig);

    /// The `smoke` preset's changes, applied after the schedule was set to the smoke one.
    fn shrink_smoke(&mut self, train: &mut TrainConfig);

    /// The most sequences one update samples (the replay must hold that many).
    fn largest_batch(&self, train: &TrainConfig) -> usize {
        train.batch
    }

    /// The documented range of every numeric setting of the sections, by section
    /// (`("model", RANGES)`, keys within it such as `lr` or `actor.units`): the config checks
    /// them in one place (`crate::ranges::check`) and `bench config show` prints them. A
    /// numeric setting without one fails `config`'s tests.
    fn ranges(&self) -> Vec<crate::ranges::Section>;

    /// Checks what the ranges cannot: how settings fit each other and the schedule; errors
    /// name the field.
    fn validate(&self, train: &TrainConfig) -> Result<()>;

    /// The agent these sections describe; `record` is the whole config, as its checkpoints
    /// are to hold it.
    fn build(
        &self,
        shared: &Shared,
        record: Box<dyn SavedConfig>,
        obs: &ObsSpec,
        action: &ActionSpec,
    ) -> Result<Box<dyn Agent>>;

    /// Why the algorithm cannot learn from the state vector alone (`run.obs = "state"`), or
    /// `None` when it can.
    fn needs_images(&self) -> Option<&'static str> {
        None
    }

    /// The RSSM and imagination settings, for an algorithm built on the imagination learner.
    fn world_model(&self) -> Option<(&RssmConfig, &ImaginationConfig)> {
        None
    }
}

/// `Display` and `FromStr` for a field-less enum from its variants' names; an unknown name is
/// an error listing the known ones.
macro_rules! name_enum {
    ($t:ty, $($(#[$attr:meta])* $v:ident => $s:literal),+ $(,)?) => {
        impl std::fmt::Display for $t {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(match self { $($(#[$attr])* Self::$v => $s),+ })
            }
        }
        impl std::str::FromStr for $t {
            type Err = $crate::error::AgentError;
            fn from_str(s: &str) -> $crate::error::Result<Self> {
                match s {
                    $($(#[$attr])* $s => Ok(Self::$v),)+
                    other => Err($crate::error::AgentError::Config(format!(
                        "`{other}` is not one of: {}",
                        [$($(#[$attr])* $s),+].join(", ")
                    ))),
                }
            }
        }
    };
}
pub(crate) use name_enum;
