//! Scenario files: strict TOML parsing, validation, and the registry of shipped scenarios.
//!
//! A scenario is data: the road, the vehicle, the task (time step, episode length, start
//! ranges, action bounds), the reward coefficients, the lighting schedule, the roadside
//! buildings and the camera mount. Units are in the field names.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::fmt;
use std::path::{Path, PathBuf};

/// The scenario that `--scenario` defaults to.
pub const DEFAULT_SCENARIO: &str = "ring";

/// Scenarios compiled into the binary, so that the default task works from any directory.
const EMBEDDED: &[(&str, &str)] = &[("ring", include_str!("../../scenarios/ring.toml"))];

/// Why a scenario could not be loaded: always names the file, and the field where it applies.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    #[error("{file}: cannot read: {reason}")]
    Io { file: String, reason: String },
    #[error("{file}{}: {reason}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Parse {
        file: String,
        line: Option<usize>,
        reason: String,
    },
    #[error("{file}{}: field `{field}`: {reason}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Invalid {
        file: String,
        line: Option<usize>,
        field: String,
        reason: String,
    },
    #[error("unknown scenario `{name}`: not a registered name ({known}) nor an existing file")]
    Unknown { name: String, known: String },
}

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
    /// Versioned id, e.g. `ring-v0`: bumped when dynamics, reward or observation change.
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
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RoadKind {
    /// A circle of `radius_m`, driven clockwise seen from above (a right-hand bend).
    Ring,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadConfig {
    pub kind: RoadKind,
    /// Radius of the road's centre-line (the line between the two lanes of a two-lane road).
    pub radius_m: f64,
    pub lanes: u32,
    pub lane_width_m: f64,
    /// Lane to follow, counted from the right-hand edge in the direction of travel (0 = rightmost).
    pub target_lane: u32,
    /// Length of one painted centre-line dash and of the gap after it.
    pub dash_length_m: f64,
    pub marking_width_m: f64,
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
}

/// `r = alive − (lateral y² + heading φ² + yaw_rate ω² + slip β² + speed (v−v0)² + steer δ² + accel a²)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardConfig {
    /// c0, the alive bonus: without it, ending an episode early would pay.
    pub alive: f64,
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
        let scenario: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            file: file.to_string(),
            line: e.span().map(|s| line_of_offset(text, s.start)),
            reason: e.message().trim().to_string(),
        })?;
        scenario
            .validate()
            .map_err(|(field, reason)| ScenarioError::Invalid {
                file: file.to_string(),
                line: line_of_field(text, &field),
                field,
                reason,
            })?;
        Ok(scenario)
    }

    /// The paper's ring, embedded in the binary.
    pub fn ring() -> Scenario {
        load(DEFAULT_SCENARIO)
            .expect("the embedded ring scenario is valid")
            .scenario
    }

    /// Checks ranges and consistency; returns the dotted field name and the reason.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let mut v = Validator::default();
        v.check(
            "id",
            is_versioned_id(&self.id),
            "must look like `name-vN`, e.g. `ring-v0`",
        );
        let r = &self.road;
        v.positive("road.radius_m", r.radius_m);
        v.check("road.lanes", (1..=4).contains(&r.lanes), "must be 1 to 4");
        v.positive("road.lane_width_m", r.lane_width_m);
        v.check(
            "road.target_lane",
            r.target_lane < r.lanes,
            &format!(
                "lane {} does not exist: the road has {} lane(s), numbered from 0",
                r.target_lane, r.lanes
            ),
        );
        v.positive("road.dash_length_m", r.dash_length_m);
        v.positive("road.marking_width_m", r.marking_width_m);
        let half_width = r.lanes as f64 * r.lane_width_m / 2.0;
        v.check(
            "road.radius_m",
            r.radius_m > half_width + 2.0,
            &format!("must exceed half the road width ({half_width} m) by at least 2 m"),
        );

        let ve = &self.vehicle;
        for (name, x) in [
            ("vehicle.mass_kg", ve.mass_kg),
            ("vehicle.yaw_inertia_kgm2", ve.yaw_inertia_kgm2),
            ("vehicle.cg_to_front_m", ve.cg_to_front_m),
            ("vehicle.cg_to_rear_m", ve.cg_to_rear_m),
            ("vehicle.track_m", ve.track_m),
            ("vehicle.length_m", ve.length_m),
            ("vehicle.width_m", ve.width_m),
            ("vehicle.height_m", ve.height_m),
            ("vehicle.wheel_radius_m", ve.wheel_radius_m),
            (
                "vehicle.cornering_stiffness_front_n_per_rad",
                ve.cornering_stiffness_front_n_per_rad,
            ),
            (
                "vehicle.cornering_stiffness_rear_n_per_rad",
                ve.cornering_stiffness_rear_n_per_rad,
            ),
            ("vehicle.suspension_rest_m", ve.suspension_rest_m),
            ("vehicle.suspension_stiffness", ve.suspension_stiffness),
            ("vehicle.tyre_friction", ve.tyre_friction),
        ] {
            v.positive(name, x);
        }
        v.non_negative("vehicle.suspension_damping", ve.suspension_damping);
        v.check(
            "vehicle.substeps",
            (1..=50).contains(&ve.substeps),
            "must be 1 to 50",
        );
        v.check(
            "vehicle.max_suspension_force_n",
            ve.max_suspension_force_n > ve.mass_kg * 9.81 / 4.0,
            &format!(
                "must exceed the static load per wheel m·g/4 = {:.0} N, or the car sinks",
                ve.mass_kg * 9.81 / 4.0
            ),
        );
        v.check(
            "vehicle.length_m",
            ve.length_m >= ve.cg_to_front_m + ve.cg_to_rear_m,
            "must be at least the wheelbase (cg_to_front_m + cg_to_rear_m)",
        );

        let t = &self.task;
        v.check(
            "task.dt_s",
            t.dt_s > 0.0 && t.dt_s <= 0.2,
            "must be in (0, 0.2] s",
        );
        v.check("task.max_steps", t.max_steps >= 1, "must be at least 1");
        v.check(
            "task.v0_mps",
            t.v0_mps > 0.0 && t.v0_mps <= 40.0,
            "must be in (0, 40] m/s",
        );
        v.range("task.start_speed_mps", t.start_speed_mps);
        v.check(
            "task.start_speed_mps",
            t.start_speed_mps.min >= 0.0 && t.start_speed_mps.max <= 40.0,
            "must lie within [0, 40] m/s",
        );
        v.range("task.start_lateral_m", t.start_lateral_m);
        v.range("task.start_heading_rad", t.start_heading_rad);
        v.range("task.accel_mps2", t.accel_mps2);
        v.range("task.steer_rad", t.steer_rad);
        v.check(
            "task.steer_rad",
            t.steer_rad.min.abs() < 1.0 && t.steer_rad.max.abs() < 1.0,
            "steering bounds must be within ±1 rad",
        );
        v.positive("task.accel_rate_mps3", t.accel_rate_mps3);
        v.positive("task.steer_rate_radps", t.steer_rate_radps);
        let lane_half = r.lane_width_m / 2.0;
        v.check(
            "task.start_lateral_m",
            t.start_lateral_m.min > -lane_half && t.start_lateral_m.max < lane_half,
            "must start inside the target lane",
        );

        let w = &self.reward;
        for (name, x) in [
            ("reward.alive", w.alive),
            ("reward.lateral", w.lateral),
            ("reward.heading", w.heading),
            ("reward.yaw_rate", w.yaw_rate),
            ("reward.slip", w.slip),
            ("reward.speed", w.speed),
            ("reward.steer", w.steer),
            ("reward.accel", w.accel),
        ] {
            v.non_negative(name, x);
        }

        let l = &self.lighting;
        v.range("lighting.start_hour", l.start_hour);
        v.check(
            "lighting.start_hour",
            l.start_hour.min >= 0.0 && l.start_hour.max <= 24.0,
            "must lie within [0, 24] h",
        );
        v.non_negative("lighting.hours_per_episode", l.hours_per_episode);
        v.check(
            "lighting.noon_elevation_deg",
            l.noon_elevation_deg > 0.0 && l.noon_elevation_deg <= 90.0,
            "must be in (0, 90] degrees",
        );
        v.range("lighting.sun_intensity", l.sun_intensity);
        v.check(
            "lighting.sun_intensity",
            l.sun_intensity.min >= 0.0,
            "must be non-negative",
        );
        v.range("lighting.ambient", l.ambient);
        v.check(
            "lighting.ambient",
            l.ambient.min >= 0.0 && l.ambient.max <= 1.0,
            "must lie within [0, 1]",
        );

        let b = &self.buildings;
        for (name, x) in [
            ("buildings.spacing_m", b.spacing_m),
            ("buildings.setback_m", b.setback_m),
            ("buildings.length_m", b.length_m),
            ("buildings.depth_m", b.depth_m),
            ("buildings.height_m", b.height_m),
        ] {
            v.range(name, x);
            v.check(name, x.min > 0.0, "sizes must be positive");
        }
        v.check(
            "buildings.setback_m",
            b.setback_m.min >= 0.5,
            "buildings must stand at least 0.5 m clear of the road edge",
        );
        v.check(
            "buildings.setback_m",
            b.setback_m.max + b.depth_m.max < r.radius_m - half_width,
            "inner buildings would cross the ring's centre",
        );

        let c = &self.camera;
        v.positive("camera.height_m", c.height_m);
        v.check(
            "camera.fov_deg",
            c.fov_deg > 10.0 && c.fov_deg < 150.0,
            "must be in (10, 150) degrees",
        );
        v.check(
            "camera.pitch_down_deg",
            c.pitch_down_deg.abs() < 60.0,
            "must be within ±60 degrees",
        );
        v.check("camera.far_m", c.far_m > 10.0, "must exceed 10 m");
        v.finish()
    }
}

#[derive(Default)]
struct Validator {
    first: Option<(String, String)>,
}

impl Validator {
    fn check(&mut self, field: &str, ok: bool, reason: &str) {
        if !ok && self.first.is_none() {
            self.first = Some((field.to_string(), reason.to_string()));
        }
    }
    fn positive(&mut self, field: &str, x: f64) {
        self.check(
            field,
            x.is_finite() && x > 0.0,
            &format!("must be positive and finite, got {x}"),
        );
    }
    fn non_negative(&mut self, field: &str, x: f64) {
        self.check(
            field,
            x.is_finite() && x >= 0.0,
            &format!("must be non-negative and finite, got {x}"),
        );
    }
    fn range(&mut self, field: &str, r: Range) {
        self.check(
            field,
            r.min.is_finite() && r.max.is_finite() && r.min <= r.max,
            &format!(
                "must be [min, max] with min <= max, got [{}, {}]",
                r.min, r.max
            ),
        );
    }
    fn finish(self) -> Result<(), (String, String)> {
        match self.first {
            None => Ok(()),
            Some(e) => Err(e),
        }
    }
}

fn is_versioned_id(id: &str) -> bool {
    match id.rsplit_once("-v") {
        Some((name, version)) => {
            !name.is_empty()
                && !version.is_empty()
                && version.chars().all(|c| c.is_ascii_digit())
                && name
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-')
        }
        None => false,
    }
}

fn line_of_offset(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// Finds the line of `section.key` in the text, so validation errors point at the right place.
fn line_of_field(text: &str, dotted: &str) -> Option<usize> {
    let (section, key) = match dotted.split_once('.') {
        Some((s, k)) => (Some(s), k),
        None => (None, dotted),
    };
    let mut current: Option<String> = None;
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim();
        if let Some(name) = trimmed.strip_prefix('[').and_then(|s| s.strip_suffix(']')) {
            current = Some(name.trim().to_string());
            continue;
        }
        let in_section = current.as_deref() == section;
        if in_section {
            if let Some((k, _)) = trimmed.split_once('=') {
                if k.trim() == key {
                    return Some(i + 1);
                }
            }
        }
    }
    None
}

/// The folder of shipped scenario files (`scenarios/` at the repository root).
pub fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

/// Names of the registered scenarios: the embedded ones plus every `*.toml` in `scenarios/`.
pub fn registered_names() -> Vec<String> {
    let mut names: Vec<String> = EMBEDDED.iter().map(|(n, _)| n.to_string()).collect();
    if let Ok(entries) = std::fs::read_dir(scenarios_dir()) {
        for entry in entries.flatten() {
            let path = entry.path();
            if path.extension().is_some_and(|e| e == "toml") {
                if let Some(stem) = path.file_stem().and_then(|s| s.to_str()) {
                    names.push(stem.to_string());
                }
            }
        }
    }
    names.sort();
    names.dedup();
    names
}

/// Loads a scenario by registered name (`ring`), versioned id (`ring-v0`) or file path.
pub fn load(name_or_path: &str) -> Result<LoadedScenario, ScenarioError> {
    let path = Path::new(name_or_path);
    if name_or_path.ends_with(".toml") || path.components().count() > 1 {
        return load_file(path);
    }
    let name = strip_version(name_or_path);
    let shipped = scenarios_dir().join(format!("{name}.toml"));
    if shipped.is_file() {
        return load_file(&shipped);
    }
    if let Some((n, text)) = EMBEDDED.iter().find(|(n, _)| *n == name) {
        let source = format!("embedded:{n}.toml");
        let scenario = Scenario::from_toml(text, &source)?;
        return Ok(LoadedScenario {
            scenario,
            source,
            text: text.to_string(),
        });
    }
    if path.is_file() {
        return load_file(path);
    }
    Err(ScenarioError::Unknown {
        name: name_or_path.to_string(),
        known: registered_names().join(", "),
    })
}

fn strip_version(name: &str) -> &str {
    match name.rsplit_once("-v") {
        Some((base, v)) if !v.is_empty() && v.chars().all(|c| c.is_ascii_digit()) => base,
        _ => name,
    }
}

/// Loads and validates one scenario file.
pub fn load_file(path: &Path) -> Result<LoadedScenario, ScenarioError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
        file: file.clone(),
        reason: e.to_string(),
    })?;
    let scenario = Scenario::from_toml(&text, &file)?;
    Ok(LoadedScenario {
        scenario,
        source: file,
        text,
    })
}

impl fmt::Display for RoadKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RoadKind::Ring => write!(f, "ring"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring_text() -> String {
        std::fs::read_to_string(scenarios_dir().join("ring.toml")).unwrap()
    }

    #[test]
    fn shipped_ring_parses_and_validates() {
        let s = Scenario::from_toml(&ring_text(), "ring.toml").unwrap();
        assert_eq!(s.id, "ring-v0");
        assert_eq!(s.road.lanes, 2);
        assert_eq!(s.task.dt_s, 0.05);
    }

    #[test]
    fn unknown_key_is_refused_with_file_and_line() {
        let text = ring_text().replace("lanes = 2", "lanes = 2\nlane_count = 2");
        let err = Scenario::from_toml(&text, "bad.toml").unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with("bad.toml:"), "{msg}");
        assert!(msg.contains("lane_count"), "{msg}");
        match err {
            ScenarioError::Parse { line: Some(l), .. } => {
                assert_eq!(text.lines().nth(l - 1).unwrap().trim(), "lane_count = 2")
            }
            other => panic!("expected a parse error with a line, got {other:?}"),
        }
    }

    #[test]
    fn wrong_type_is_refused() {
        let text = ring_text().replace("radius_m = 50.0", "radius_m = \"fifty\"");
        let msg = Scenario::from_toml(&text, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("bad.toml:") && msg.contains("invalid type"),
            "{msg}"
        );
    }

    #[test]
    fn missing_field_is_refused() {
        let text: String = ring_text()
            .lines()
            .filter(|l| !l.starts_with("v0_mps"))
            .map(|l| format!("{l}\n"))
            .collect();
        let msg = Scenario::from_toml(&text, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("v0_mps"), "{msg}");
    }

    #[test]
    fn invalid_values_name_field_and_reason() {
        let cases = [
            (
                "target_lane = 0",
                "target_lane = 2",
                "road.target_lane",
                "does not exist",
            ),
            ("dt_s = 0.05", "dt_s = 0.5", "task.dt_s", "(0, 0.2]"),
            ("v0_mps = 10.0", "v0_mps = -1.0", "task.v0_mps", "(0, 40]"),
            (
                "lane_width_m = 3.5",
                "lane_width_m = 0.0",
                "road.lane_width_m",
                "positive",
            ),
            (
                "setback_m = [3.0, 9.0]",
                "setback_m = [0.2, 9.0]",
                "buildings.setback_m",
                "clear of the road",
            ),
        ];
        for (from, to, field, reason) in cases {
            let text = ring_text().replace(from, to);
            assert_ne!(text, ring_text(), "pattern `{from}` not found in ring.toml");
            match Scenario::from_toml(&text, "bad.toml").unwrap_err() {
                ScenarioError::Invalid {
                    field: f,
                    reason: r,
                    line,
                    ..
                } => {
                    assert_eq!(f, field);
                    assert!(r.contains(reason), "{f}: {r}");
                    let l = line.expect("line of the field");
                    assert!(
                        text.lines().nth(l - 1).unwrap().contains(to),
                        "{f} at line {l}"
                    );
                }
                other => panic!("{field}: expected Invalid, got {other:?}"),
            }
        }
    }

    #[test]
    fn registry_finds_ring_by_name_and_versioned_id() {
        assert!(registered_names().contains(&"ring".to_string()));
        assert_eq!(load("ring").unwrap().scenario.id, "ring-v0");
        assert_eq!(load("ring-v0").unwrap().scenario.id, "ring-v0");
        let err = load("no-such-road").unwrap_err().to_string();
        assert!(
            err.contains("unknown scenario") && err.contains("ring"),
            "{err}"
        );
    }

    #[test]
    fn digest_is_stable_hex() {
        let a = load("ring").unwrap();
        assert_eq!(a.digest().len(), 64);
        assert_eq!(a.digest(), load("ring").unwrap().digest());
    }
}
