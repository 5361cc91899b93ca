//! Scenario files: strict TOML parsing, validation, and the registry of shipped scenarios.
//!
//! A scenario is data: the road, the vehicle, the task (time step, episode length, start
//! ranges, action bounds), the reward coefficients, the lighting schedule, the roadside
//! buildings, parked obstacles, the camera mount and the train/eval seed split. Units are in
//! the field names. `scenarios/README.md` documents every field.

mod errors;
mod lines;
mod registry;
mod road;
mod schema;
#[cfg(test)]
mod tests;
mod validate;

pub use errors::ScenarioError;
pub use registry::{load, load_file, registered_names, scenarios_dir, DEFAULT_SCENARIO};
pub use road::{
    RoadConfig, RoadFile, RoadKind, RoadShape, SegmentFile, SegmentSpec,
    DEFAULT_CLOSURE_TOLERANCE_M,
};
pub use schema::{
    BuildingsConfig, CameraConfig, DynamicsModel, LightingConfig, LoadedScenario, ObstacleConfig,
    Range, RewardConfig, Scenario, SeedRange, SeedsConfig, TaskConfig, VehicleConfig,
};
