//! `sim`: a physics-grounded driving simulator for lane keeping from a 64×64 camera.
//!
//! The crate knows nothing of learning. It loads a scenario ([`scenario`]), builds the road
//! ([`road`]) and the city beside it ([`world`]), steps a vehicle ([`vehicle`]), scores it
//! ([`reward`]), lights ([`lighting`]) and renders ([`render`]) the front camera, and exposes
//! a seeded, Gymnasium-shaped [`env::Env`], a batched [`vec_env::VecEnv`], scripted
//! [`policy`] baselines, the env checker [`check::check_env`], the map between normalised
//! and physical actions ([`action_scale`]) and the env protocol that the harness and the
//! Python binding share ([`protocol`]: observation mode, action units, action repeat,
//! episode statistics).

pub mod action_scale;
pub mod check;
pub mod env;
pub mod lighting;
pub mod policy;
pub mod protocol;
pub mod render;
pub mod reward;
pub mod road;
pub mod scenario;
pub mod vec_env;
pub mod vehicle;
pub mod world;

pub use action_scale::ActionScale;
pub use check::check_env;
pub use env::{Action, DrivingEnv, Env, EnvError, EnvSpec, Info, Obs, Step};
pub use protocol::{ActionMap, ActionUnits, Decision, EpisodeStats, ObsMode};
pub use scenario::{LoadedScenario, Scenario, ScenarioError};
pub use vec_env::VecEnv;
