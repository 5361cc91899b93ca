//! Agents for the driving benchmark: replay, the RSSM world model, one imagination learner
//! for Dreamer and LVM, and SLAC. The crate knows nothing of physics or rendering: it sees an
//! [`spec::ObsSpec`] (a 64×64 RGB u8 image and optionally a state vector, or the state alone)
//! and an
//! [`spec::ActionSpec`] (normalised continuous actions).

pub mod actor;
pub mod agent;
pub mod algorithm;
pub mod algos;
pub mod checkpoint;
pub mod config;
pub mod device;
pub mod dist;
pub mod elu;
pub mod error;
pub mod factory;
pub mod guard;
pub mod imagination;
pub mod metrics;
pub mod nets;
pub mod optim;
pub mod overrides;
pub mod part_clock;
pub mod perf;
pub mod pixels;
pub mod precision;
pub mod ranges;
pub mod replay;
pub mod returns;
pub mod rng;
pub mod roofline;
pub mod rssm;
pub mod shared;
pub mod shell;
pub mod spec;
pub mod state_codec;
pub mod subnormals;
pub mod world_model_agent;

pub use agent::{Agent, Metrics, Reconstruction};
pub use config::{AgentConfig, Algo, AlgoConfig, Preset};
pub use error::{AgentError, Result};
pub use factory::build;
pub use spec::{Action, ActionSpec, ImageSpec, Mode, ObsSpec, Observation, Transition};
pub use tch;
