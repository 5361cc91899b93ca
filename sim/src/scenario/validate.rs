//! Field-by-field checks of a parsed scenario: ranges, positivity, consistency, then the
//! geometry (track closure, self-overlap, obstacles clear of the target lane).

use super::{Range, RoadConfig, RoadKind, Scenario};

mod geometry;

impl Scenario {
    /// Checks ranges and consistency; returns the dotted field name and the reason.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let mut v = Validator::default();
        v.check(
            "id",
            is_versioned_id(&self.id),
            "must look like `name-vN`, e.g. `ring-v0`",
        );
        let r = &self.road;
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
        road_shape(&mut v, r, half_width);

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
        if let Some(floor) = w.floor {
            v.check(
                "reward.floor",
                floor.is_finite() && floor <= w.alive,
                "must be a number no greater than `reward.alive` (the best step's reward)",
            );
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
        if r.kind == RoadKind::Ring {
            v.check(
                "buildings.setback_m",
                b.setback_m.max + b.depth_m.max < r.radius_m.unwrap_or(0.0) - half_width,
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
                    lane < r.lanes,
                    &format!(
                        "lane {lane} does not exist: the road has {} lane(s), numbered from 0",
                        r.lanes
                    ),
                );
            }
        }
        // Geometry that needs the road itself: only once every number above is sane.
        if v.first.is_none() {
            geometry::check(&mut v, self);
        }
        v.finish()
    }
}

#[derive(Default)]
pub(super) struct Validator {
    pub(super) first: Option<(String, String)>,
}

impl Validator {
    pub(super) fn check(&mut self, field: &str, ok: bool, reason: &str) {
        if !ok && self.first.is_none() {
            self.first = Some((field.to_string(), reason.to_string()));
        }
    }
    pub(super) fn positive(&mut self, field: &str, x: f64) {
        self.check(
            field,
            x.is_finite() && x > 0.0,
            &format!("must be positive and finite, got {x}"),
        );
    }
    pub(super) fn non_negative(&mut self, field: &str, x: f64) {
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

/// The longest lap a scenario may describe. Validation and meshing walk the centre-line at a
/// fixed spacing, so an absurd length (a typo, a fuzzer's 4e9 m) would otherwise hang them.
const MAX_LAP_M: f64 = 20_000.0;

/// Length of one lap as the fields describe it, before the road is built.
fn lap_length(r: &RoadConfig) -> f64 {
    let radius = r.radius_m.unwrap_or(0.0).abs();
    match r.kind {
        RoadKind::Ring => std::f64::consts::TAU * radius,
        RoadKind::Oval => std::f64::consts::TAU * radius + 2.0 * r.straight_m.unwrap_or(0.0).abs(),
        RoadKind::Track => r
            .segments
            .iter()
            .flatten()
            .map(|seg| match (seg.straight_m, seg.radius_m, seg.angle_deg) {
                (Some(length), _, _) => length.abs(),
                (None, Some(radius), Some(angle)) => radius.abs() * angle.abs().to_radians(),
                _ => 0.0,
            })
            .sum(),
    }
}

/// Fields that each road kind needs, and refuses when they belong to another kind.
fn road_shape(v: &mut Validator, r: &RoadConfig, half_width: f64) {
    let needs = format!("required for kind = \"{}\"", r.kind);
    let refuses = |field: &str| format!("`{field}` does not apply to kind = \"{}\"", r.kind);
    let (wants_radius, wants_straight, wants_segments) = match r.kind {
        RoadKind::Ring => (true, false, false),
        RoadKind::Oval => (true, true, false),
        RoadKind::Track => (false, false, true),
    };
    for (name, wanted, present) in [
        ("road.radius_m", wants_radius, r.radius_m.is_some()),
        ("road.straight_m", wants_straight, r.straight_m.is_some()),
        ("road.segments", wants_segments, r.segments.is_some()),
    ] {
        if wanted && !present {
            v.check(name, false, &needs);
        }
        if !wanted && present {
            v.check(name, false, &refuses(name.trim_start_matches("road.")));
        }
    }
    if let Some(radius) = r.radius_m {
        v.positive("road.radius_m", radius);
        v.check(
            "road.radius_m",
            radius > half_width + 2.0,
            &format!("must exceed half the road width ({half_width} m) by at least 2 m"),
        );
    }
    if let Some(straight) = r.straight_m {
        v.positive("road.straight_m", straight);
    }
    let lap = lap_length(r);
    let lap_field = match r.kind {
        RoadKind::Ring => "road.radius_m",
        RoadKind::Oval if r.straight_m.unwrap_or(0.0) > r.radius_m.unwrap_or(0.0) => {
            "road.straight_m"
        }
        RoadKind::Oval => "road.radius_m",
        RoadKind::Track => "road.segments",
    };
    v.check(
        lap_field,
        !lap.is_finite() || lap <= MAX_LAP_M,
        &format!("makes a lap of {lap:.0} m, longer than the {MAX_LAP_M:.0} m allowed"),
    );
    v.check(
        "road.closure_tolerance_m",
        r.closure_tolerance_m > 0.0 && r.closure_tolerance_m <= 1.0,
        "must be in (0, 1] m",
    );
    let Some(segments) = &r.segments else {
        return;
    };
    v.check(
        "road.segments",
        !segments.is_empty(),
        "a track needs at least one segment",
    );
    for (k, seg) in segments.iter().enumerate() {
        let field = |name: &str| format!("road.segments[{k}].{name}");
        match (seg.straight_m, seg.radius_m, seg.angle_deg) {
            (Some(length), None, None) => v.positive(&field("straight_m"), length),
            (None, Some(radius), Some(angle)) => {
                v.positive(&field("radius_m"), radius);
                v.check(
                    &field("radius_m"),
                    radius > half_width + 1.0,
                    &format!(
                        "a bend's radius must exceed half the road width ({half_width} m) by at least 1 m"
                    ),
                );
                v.check(
                    &field("angle_deg"),
                    angle.is_finite() && angle != 0.0 && angle.abs() <= 360.0,
                    "must be non-zero and within ±360 degrees (positive turns left)",
                );
            }
            (None, Some(_), None) => v.check(
                &field("angle_deg"),
                false,
                "an arc needs `angle_deg` beside `radius_m`",
            ),
            (None, None, Some(_)) => v.check(
                &field("radius_m"),
                false,
                "an arc needs `radius_m` beside `angle_deg`",
            ),
            _ => v.check(
                &field("straight_m"),
                false,
                "a segment is either `straight_m = L` or `radius_m = R, angle_deg = θ`",
            ),
        }
    }
}
