//! Field-by-field checks of a parsed scenario, one function per section: ranges, positivity,
//! consistency, then the geometry (track closure, self-overlap, obstacles clear of the target
//! lane). Which fields a road kind takes is settled before, when the file is read.

use super::{RoadShape, Scenario};
use validator::Validator;

mod geometry;
mod road;
mod validator;

/// The longest episode a scenario may ask for: 100 000 steps, 83 minutes of driving at the
/// paper's 0.05 s, a hundred times the shipped scenarios'. Beyond it a typo (4e9) would make
/// every evaluation run for days instead of stopping with a word.
pub const MAX_EPISODE_STEPS: u32 = 100_000;

/// Upper bounds on sizes, above which a value is a typo, not a city: no building, setback or
/// camera far plane beyond a kilometre, no car above 100 t.
const MAX_SIZE_M: f64 = 1_000.0;
const MAX_MASS_KG: f64 = 100_000.0;

impl Scenario {
    /// Checks ranges and consistency; returns the dotted field name and the reason.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let mut v = Validator::default();
        v.check(
            "id",
            is_versioned_id(&self.id),
            "must look like `name-vN`, e.g. `ring-v0`",
        );
        road::check(&mut v, &self.road);
        self.check_vehicle(&mut v);
        self.check_task(&mut v);
        self.check_reward(&mut v);
        self.check_lighting(&mut v);
        self.check_buildings(&mut v);
        self.check_camera(&mut v);
        self.check_seeds(&mut v);
        self.check_obstacles(&mut v);
        // Geometry that needs the road itself: only once every number above is sane.
        if v.first.is_none() {
            geometry::check(&mut v, self);
        }
        v.finish()
    }

    fn check_vehicle(&self, v: &mut Validator) {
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
        v.at_most("vehicle.mass_kg", ve.mass_kg, MAX_MASS_KG, "kg");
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
    }

    fn check_task(&self, v: &mut Validator) {
        let t = &self.task;
        v.check(
            "task.dt_s",
            t.dt_s > 0.0 && t.dt_s <= 0.2,
            "must be in (0, 0.2] s",
        );
        v.check(
            "task.max_steps",
            (1..=MAX_EPISODE_STEPS).contains(&t.max_steps),
            &format!(
                "must be 1 to {MAX_EPISODE_STEPS} steps per episode, got {}",
                t.max_steps
            ),
        );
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
        self.check_stall(v);
        let lane_half = self.road.lane_width_m / 2.0;
        v.check(
            "task.start_lateral_m",
            t.start_lateral_m.min > -lane_half && t.start_lateral_m.max < lane_half,
            "must start inside the target lane",
        );
    }

    fn check_stall(&self, v: &mut Validator) {
        let t = &self.task;
        match (t.stall_speed_mps, t.stall_after_s) {
            (None, None) => {}
            (Some(speed), Some(after)) => {
                v.positive("task.stall_speed_mps", speed);
                v.positive("task.stall_after_s", after);
                v.check(
                    "task.stall_speed_mps",
                    speed < t.start_speed_mps.min,
                    "must be below `task.start_speed_mps`, or every episode would stall at once",
                );
            }
            (Some(_), None) => v.check(
                "task.stall_after_s",
                false,
                "is needed with `task.stall_speed_mps`",
            ),
            (None, Some(_)) => v.check(
                "task.stall_speed_mps",
                false,
                "is needed with `task.stall_after_s`",
            ),
        }
    }

    fn check_reward(&self, v: &mut Validator) {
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
        if let Some(floor) = w.floor {
            v.check(
                "reward.floor",
                floor.is_finite() && floor <= w.alive,
                "must be a number no greater than `reward.alive` (the best step's reward)",
            );
        }
    }

    fn check_lighting(&self, v: &mut Validator) {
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
    }

    fn check_buildings(&self, v: &mut Validator) {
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
            v.at_most(name, x.max, MAX_SIZE_M, "m");
        }
        v.check(
            "buildings.setback_m",
            b.setback_m.min >= 0.5,
            "buildings must stand at least 0.5 m clear of the road edge",
        );
        if let RoadShape::Ring { radius_m } = self.road.shape {
            let half_width = self.road.lanes as f64 * self.road.lane_width_m / 2.0;
            v.check(
                "buildings.setback_m",
                b.setback_m.max + b.depth_m.max < radius_m - half_width,
                "inner buildings would cross the ring's centre",
            );
        }
        v.check(
            "buildings.spacing_m",
            b.spacing_m.min >= 2.0,
            "must be at least 2 m: closer than that the layout would not end",
        );
        for (k, c) in b.colours.iter().enumerate() {
            v.check(
                &format!("buildings.colours[{k}]"),
                c.iter().all(|x| (0.0..=1.0).contains(x)),
                "colour channels must lie within [0, 1] (linear RGB)",
            );
        }
        v.check(
            "buildings.colour_jitter",
            (0.0..=0.5).contains(&b.colour_jitter),
            "must lie within [0, 0.5]",
        );
    }

    fn check_camera(&self, v: &mut Validator) {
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
        v.at_most("camera.far_m", c.far_m, MAX_SIZE_M, "m");
        // Checked here, after the camera, as they always were: the first error reported for a
        // file with several stays the same.
        let l = &self.lighting;
        v.check(
            "lighting.cloud_cover",
            (0.0..=1.0).contains(&l.cloud_cover),
            "must lie within [0, 1]",
        );
        v.check(
            "lighting.headlights",
            (0.0..=4.0).contains(&l.headlights),
            "must lie within [0, 4]",
        );
    }

    fn check_seeds(&self, v: &mut Validator) {
        let sd = &self.seeds;
        for (name, range) in [
            ("seeds.train_seeds", sd.train_seeds),
            ("seeds.eval_seeds", sd.eval_seeds),
        ] {
            v.check(
                name,
                range.first <= range.last,
                &format!(
                    "must be [first, last] with first <= last, got [{}, {}]",
                    range.first, range.last
                ),
            );
        }
        v.check(
            "seeds.eval_seeds",
            !sd.train_seeds.overlaps(&sd.eval_seeds),
            "must not overlap train_seeds: evaluation episodes are never trained on",
        );
    }

    fn check_obstacles(&self, v: &mut Validator) {
        let lanes = self.road.lanes;
        for (k, o) in self.obstacles.iter().enumerate() {
            let field = |name: &str| format!("obstacles[{k}].{name}");
            v.non_negative(&field("s_m"), o.s_m);
            v.positive(&field("length_m"), o.length_m);
            v.positive(&field("width_m"), o.width_m);
            v.positive(&field("height_m"), o.height_m);
            v.check(
                &field("offset_m"),
                o.lane.is_some() != o.offset_m.is_some(),
                "give exactly one of `lane` and `offset_m`",
            );
            if let Some(lane) = o.lane {
                v.check(
                    &field("lane"),
                    lane < lanes,
                    &format!(
                        "lane {lane} does not exist: the road has {lanes} lane(s), numbered from 0",
                    ),
                );
            }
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
