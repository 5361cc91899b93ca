//! `[road]`: lanes and markings, then the numbers of each kind's shape.

use super::validator::Validator;
use crate::scenario::{RoadConfig, RoadShape, SegmentSpec};

/// The longest lap a scenario may describe. Validation and meshing walk the centre-line at a
/// fixed spacing, so an absurd length (a typo, a fuzzer's 4e9 m) would otherwise hang them.
const MAX_LAP_M: f64 = 20_000.0;

pub(super) fn check(v: &mut Validator, r: &RoadConfig) {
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
    match &r.shape {
        RoadShape::Ring { radius_m } => bend_radius(v, *radius_m, half_width),
        RoadShape::Oval {
            radius_m,
            straight_m,
        } => {
            bend_radius(v, *radius_m, half_width);
            v.positive("road.straight_m", *straight_m);
        }
        RoadShape::Track { .. } => {}
    }
    let lap = lap_length(&r.shape);
    let lap_field = match r.shape {
        RoadShape::Oval {
            radius_m,
            straight_m,
        } if straight_m > radius_m => "road.straight_m",
        RoadShape::Ring { .. } | RoadShape::Oval { .. } => "road.radius_m",
        RoadShape::Track { .. } => "road.segments",
    };
    v.check(
        lap_field,
        !lap.is_finite() || lap <= MAX_LAP_M,
        &format!("makes a lap of {lap:.0} m, longer than the {MAX_LAP_M:.0} m allowed"),
    );
    if let RoadShape::Track {
        segments,
        closure_tolerance_m,
    } = &r.shape
    {
        v.check(
            "road.closure_tolerance_m",
            *closure_tolerance_m > 0.0 && *closure_tolerance_m <= 1.0,
            "must be in (0, 1] m",
        );
        track_segments(v, segments, half_width);
    }
}

/// The radius of a ring's or an oval's bends.
fn bend_radius(v: &mut Validator, radius: f64, half_width: f64) {
    v.positive("road.radius_m", radius);
    v.check(
        "road.radius_m",
        radius > half_width + 2.0,
        &format!("must exceed half the road width ({half_width} m) by at least 2 m"),
    );
}

fn track_segments(v: &mut Validator, segments: &[SegmentSpec], half_width: f64) {
    v.check(
        "road.segments",
        !segments.is_empty(),
        "a track needs at least one segment",
    );
    for (k, seg) in segments.iter().enumerate() {
        let field = |name: &str| format!("road.segments[{k}].{name}");
        match *seg {
            SegmentSpec::Straight { length_m } => v.positive(&field("straight_m"), length_m),
            SegmentSpec::Arc {
                radius_m,
                angle_deg,
            } => {
                v.positive(&field("radius_m"), radius_m);
                v.check(
                    &field("radius_m"),
                    radius_m > half_width + 1.0,
                    &format!(
                        "a bend's radius must exceed half the road width ({half_width} m) by at \
                         least 1 m"
                    ),
                );
                v.check(
                    &field("angle_deg"),
                    angle_deg.is_finite() && angle_deg != 0.0 && angle_deg.abs() <= 360.0,
                    "must be non-zero and within ±360 degrees (positive turns left)",
                );
            }
        }
    }
}

/// Length of one lap as the fields describe it, before the road is built.
fn lap_length(shape: &RoadShape) -> f64 {
    use std::f64::consts::TAU;
    match shape {
        RoadShape::Ring { radius_m } => TAU * radius_m.abs(),
        RoadShape::Oval {
            radius_m,
            straight_m,
        } => TAU * radius_m.abs() + 2.0 * straight_m.abs(),
        RoadShape::Track { segments, .. } => segments
            .iter()
            .map(|seg| match *seg {
                SegmentSpec::Straight { length_m } => length_m.abs(),
                SegmentSpec::Arc {
                    radius_m,
                    angle_deg,
                } => radius_m.abs() * angle_deg.abs().to_radians(),
            })
            .sum(),
    }
}
