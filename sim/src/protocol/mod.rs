//! The env protocol every user of the simulator shares, so that the harness's agents and a
//! Python user train on the same task: which observations an agent sees ([`ObsMode`]),
//! actions in physical or normalised units ([`ActionMap`]), one decision applied for several
//! env steps ([`step_repeated`], and [`crate::VecEnv::step_repeated`] for a batch), and the
//! figures of a finished episode ([`EpisodeStats`]).

mod actions;
mod observation;
mod repeat;
mod stats;

pub use actions::{ActionMap, ActionUnits};
pub use observation::ObsMode;
pub use repeat::{
    check_action_repeat, step_repeated, Decision, DecisionError, DEFAULT_ACTION_REPEAT,
};
pub use stats::EpisodeStats;
