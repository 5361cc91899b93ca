//! The scenario's sections as serde types, parsed strictly, and what a loaded file carries.

use super::errors::{self, ScenarioError};
use super::lines;
use super::road::RoadConfig;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// A closed interval `[min, max]` written as a two-element TOML array.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "[f64; 2]", into = "[f64; 2]")]
pub struct Range {
    pub min: f64,
    pub max: f64,
}

impl From<[f64; 2]> for Range {
    fn from(v: [f64; 2]) -> Self {
        Range {
            min: v[0],
            max: v[1],
        }
    }
}

impl From<Range> for [f64; 2] {
    fn from(r: Range) -> Self {
        [r.min, r.max]
    }
}

impl Range {
    pub fn contains(&self, x: f64) -> bool {
        x >= self.min && x <= self.max
    }
    pub fn clamp(&self, x: f64) -> f64 {
        x.clamp(self.min, self.max)
    }
    /// Linear interpolation: `u = 0` gives `min`, `u = 1` gives `max`.
    pub fn lerp(&self, u: f64) -> f64 {
        self.min + (self.max - self.min) * u
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Versioned id, e.g. `ring-v1`: bumped when dynamics, reward or observation change.
    pub id: String,
    /// One line shown by `bench scenarios list`.
    pub description: String,
    pub road: RoadConfig,
    pub vehicle: VehicleConfig,
    pub task: TaskConfig,
    pub reward: RewardConfig,
    pub lighting: LightingConfig,
    pub buildings: BuildingsConfig,
    pub camera: CameraConfig,
    /// Parked cars and other fixed boxes on the road or its shoulder (`[[obstacles]]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<ObstacleConfig>,
    /// Which episode seeds belong to training and which to evaluation.
    #[serde(default)]
    pub seeds: SeedsConfig,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DynamicsModel {
    /// rapier3d rigid-body chassis with a ray-cast vehicle controller (suspension, tyre friction).
    Rapier,
    /// Analytic dynamic bicycle model with linear tyres (the paper's vehicle model).
    Bicycle,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleConfig {
    pub model: DynamicsModel,
    pub mass_kg: f64,
    /// Yaw moment of inertia about the centre of gravity (bicycle model; rapier uses the box's).
    pub yaw_inertia_kgm2: f64,
    /// Distance from the centre of gravity to the front axle.
    pub cg_to_front_m: f64,
    /// Distance from the centre of gravity to the rear axle.
    pub cg_to_rear_m: f64,
    pub track_m: f64,
    pub length_m: f64,
    pub width_m: f64,
    pub height_m: f64,
    pub wheel_radius_m: f64,
    /// Cornering stiffness of the whole front axle (bicycle model).
    pub cornering_stiffness_front_n_per_rad: f64,
    /// Cornering stiffness of the whole rear axle (bicycle model).
    pub cornering_stiffness_rear_n_per_rad: f64,
    /// Suspension rest length (rapier).
    pub suspension_rest_m: f64,
    /// Suspension stiffness per unit chassis mass, as rapier/Bullet define it (1/s²).
    pub suspension_stiffness: f64,
    pub suspension_damping: f64,
    pub max_suspension_force_n: f64,
    /// Tyre friction budget (rapier's `friction_slip`; roughly the friction coefficient).
    pub tyre_friction: f64,
    /// Physics steps inside one control step.
    pub substeps: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    /// Control time step (the paper: 0.05 s).
    pub dt_s: f64,
    pub max_steps: u32,
    /// Desired longitudinal speed.
    pub v0_mps: f64,
    pub start_speed_mps: Range,
    /// Start offset from the target lane's centre (positive to the left).
    pub start_lateral_m: Range,
    pub start_heading_rad: Range,
    pub accel_mps2: Range,
    pub steer_rad: Range,
    /// Actuator rate limits.
    pub accel_rate_mps3: f64,
    pub steer_rate_radps: f64,
    /// The episode ends (`terminated`, like leaving the road) once the car has been slower
    /// than `stall_speed_mps` for `stall_after_s` seconds; both or neither. Without it a
    /// parked car is a safe haven: LVM seeds learned to stop in their lane (0.3 m/s) and
    /// "complete" every episode. Unset: a car may stand still until the time limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stall_speed_mps: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stall_after_s: Option<f64>,
}

/// `r = alive − (lateral y² + heading φ² + yaw_rate ω² + slip β² + speed (v−v0)² + steer δ² + accel a²)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardConfig {
    /// c0, the alive bonus: without it, ending an episode early would pay.
    pub alive: f64,
    /// Pay the alive bonus in proportion to progress along the road, c0 · clamp(v cos φ / v0,
    /// 0, 1), instead of per step. With a flat bonus, slowing down cost only the small
    /// (v − v0)² term and lowered the crash risk, and trained seeds crept to 4 m/s and stalled.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub alive_for_progress: bool,
    /// c1, per m² of lateral error.
    pub lateral: f64,
    /// c2, per rad² of heading error.
    pub heading: f64,
    /// c3, per (rad/s)² of yaw rate.
    pub yaw_rate: f64,
    /// c4, per rad² of side-slip.
    pub slip: f64,
    /// c5, per (m/s)² of speed error.
    pub speed: f64,
    /// c6, per rad² of steering angle.
    pub steer: f64,
    /// c7, per (m/s²)² of acceleration.
    pub accel: f64,
    /// The lowest reward of a step, if set: `r = max(floor, c0 − Σ penalties)`. Leaving the
    /// road ends the episode, so wherever a step's reward is below zero, crashing pays; with
    /// quadratic penalties a car stopped across the road (heading error 90°: 2·φ² ≈ 4.9 per
    /// step) is such a place, and agents trained on it learned to drive off the road at once.
    /// A floor of 0 makes staying on the road never worse than leaving it. Unset: no floor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightingConfig {
    /// Hour of the day at the start of an episode, drawn per episode (6 = sunrise, 12 = noon).
    pub start_hour: Range,
    /// Hours of day that pass over `max_steps` control steps.
    pub hours_per_episode: f64,
    /// Sun elevation at noon.
    pub noon_elevation_deg: f64,
    /// Multiplier on the sun's intensity, drawn per episode (haze, cloud).
    pub sun_intensity: Range,
    /// Ambient light level at noon, drawn per episode.
    pub ambient: Range,
    /// 0 = clear sky, 1 = fully overcast: dims and greys the sun, brightens the diffuse light.
    #[serde(default)]
    pub cloud_cover: f64,
    /// Strength of the car's headlights (0 = off; about 1 lights the road at night).
    #[serde(default)]
    pub headlights: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BuildingsConfig {
    /// Seed of the building layout: the world is fixed per scenario, like the paper's.
    pub layout_seed: u64,
    /// Along-road distance between consecutive buildings on one side.
    pub spacing_m: Range,
    /// Gap between the road edge and a building's road-facing wall.
    pub setback_m: Range,
    /// Along-road length of a building.
    pub length_m: Range,
    pub depth_m: Range,
    pub height_m: Range,
    /// Facade colours to pick from, linear RGB in [0, 1]; empty = the built-in city palette.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub colours: Vec<[f64; 3]>,
    /// Each facade's brightness is shifted by up to ± this much.
    #[serde(default = "default_colour_jitter")]
    pub colour_jitter: f64,
}

fn default_colour_jitter() -> f64 {
    0.08
}

/// A parked car (or any fixed box) on the road or its shoulder. Touching it ends the episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleConfig {
    /// Arc length along the centre-line where the box's centre stands.
    pub s_m: f64,
    /// Lane whose centre the box stands on (0 = rightmost); give this or `offset_m`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lane: Option<u32>,
    /// Offset of the box's centre from the road's centre-line, positive to the left (beyond
    /// ±half the road width is the shoulder); give this or `lane`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset_m: Option<f64>,
    #[serde(default = "default_obstacle_length_m")]
    pub length_m: f64,
    #[serde(default = "default_obstacle_width_m")]
    pub width_m: f64,
    #[serde(default = "default_obstacle_height_m")]
    pub height_m: f64,
    /// Yaw relative to the road's direction (0 = parked parallel).
    #[serde(default)]
    pub heading_deg: f64,
}

fn default_obstacle_length_m() -> f64 {
    4.4
}
fn default_obstacle_width_m() -> f64 {
    1.8
}
fn default_obstacle_height_m() -> f64 {
    1.5
}

/// A closed range of episode seeds `[first, last]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(from = "[u64; 2]", into = "[u64; 2]")]
pub struct SeedRange {
    pub first: u64,
    pub last: u64,
}

impl From<[u64; 2]> for SeedRange {
    fn from(v: [u64; 2]) -> Self {
        SeedRange {
            first: v[0],
            last: v[1],
        }
    }
}

impl From<SeedRange> for [u64; 2] {
    fn from(r: SeedRange) -> Self {
        [r.first, r.last]
    }
}

impl SeedRange {
    /// How many seeds the range holds (saturating at `u64::MAX`).
    pub fn count(&self) -> u64 {
        (self.last - self.first).saturating_add(1)
    }
    pub fn contains(&self, seed: u64) -> bool {
        (self.first..=self.last).contains(&seed)
    }
    pub(super) fn overlaps(&self, other: &SeedRange) -> bool {
        self.first <= other.last && other.first <= self.last
    }
}

/// The split of episode seeds: training episodes draw from `train_seeds`, the fixed
/// evaluation episodes (20 of them: README.md, "Evaluation protocol") use every seed of
/// `eval_seeds`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeedsConfig {
    pub train_seeds: SeedRange,
    pub eval_seeds: SeedRange,
}

impl Default for SeedsConfig {
    fn default() -> Self {
        SeedsConfig {
            train_seeds: SeedRange {
                first: 0,
                last: 999_999_999,
            },
            eval_seeds: SeedRange {
                first: 1_000_000_000,
                last: 1_000_000_019,
            },
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Mount height above the ground.
    pub height_m: f64,
    /// Mount position ahead of the centre of gravity.
    pub forward_m: f64,
    /// Pitch below the horizon (positive looks down).
    pub pitch_down_deg: f64,
    /// Vertical (and, the image being square, horizontal) field of view.
    pub fov_deg: f64,
    /// Distance beyond which the scene is cut (fog fades to the horizon before it).
    pub far_m: f64,
}

/// A parsed, validated scenario together with the text it came from.
#[derive(Debug, Clone)]
pub struct LoadedScenario {
    pub scenario: Scenario,
    /// Where it came from: a file path or `embedded:NAME`.
    pub source: String,
    pub text: String,
}

impl LoadedScenario {
    /// SHA-256 of the file's text: a stored curve names exactly what it was trained on.
    pub fn digest(&self) -> String {
        let hash = Sha256::digest(self.text.as_bytes());
        hash.iter().map(|b| format!("{b:02x}")).collect()
    }
}

impl Scenario {
    /// Parses and validates scenario text; `file` is only used in error messages.
    pub fn from_toml(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
        let scenario: Scenario =
            toml::from_str(text).map_err(|e| errors::from_toml_error(text, file, &e))?;
        scenario
            .validate()
            .map_err(|(field, reason)| ScenarioError::Invalid {
                file: file.to_string(),
                line: lines::line_of_field(text, &field),
                field,
                reason,
            })?;
        Ok(scenario)
    }

    /// The seed of the `k`-th training episode (k = 0, 1, ...), cycling through `train_seeds`.
    /// A harness that runs several training seeds (runs) should give run `r` the episodes
    /// `train_seed(r * stride + k)` for a stride larger than any run's episode count.
    pub fn train_seed(&self, k: u64) -> u64 {
        let r = self.seeds.train_seeds;
        r.first + k % r.count()
    }

    /// The seeds of the fixed evaluation episodes, in order.
    pub fn eval_seeds(&self) -> Vec<u64> {
        let r = self.seeds.eval_seeds;
        (r.first..=r.last).collect()
    }

    /// Whether a seed belongs to the evaluation split (never used for training).
    pub fn is_eval_seed(&self, seed: u64) -> bool {
        self.seeds.eval_seeds.contains(seed)
    }
}
