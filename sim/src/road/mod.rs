//! Road geometry: a closed centre-line made of straight and circular segments, with lanes,
//! and the Frenet queries the reward and the termination test need.
//!
//! Conventions: planar coordinates `(x, y)` in metres seen from above, headings counter-clockwise
//! from +x, lateral offsets positive to the LEFT of the direction of travel, curvature positive
//! for left-hand bends.

mod angle;
mod centre_line;
mod segment;

use crate::scenario::{RoadConfig, RoadShape};
pub use angle::wrap_angle;
pub use centre_line::RoadError;
use segment::Segment;

/// Where a point lies relative to the road.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frenet {
    /// Arc length along the centre-line, in [0, length).
    pub s: f64,
    /// Signed offset from the road's centre-line, positive to the left.
    pub offset: f64,
    /// Signed offset from the target lane's centre, positive to the left (the reward's `y`).
    pub lateral: f64,
    /// Vehicle heading minus road heading, wrapped to (−π, π] (the reward's `φ`).
    pub heading_error: f64,
    /// Curvature of the centre-line at `s` (1/m, positive for left bends).
    pub curvature: f64,
    /// Distance from the point to the nearer road edge; negative once beyond it.
    pub edge_distance: f64,
}

/// A closed road: centre-line, lanes and target lane.
#[derive(Debug, Clone, PartialEq)]
pub struct Road {
    segments: Vec<Segment>,
    /// Arc length at each segment's start.
    starts: Vec<f64>,
    length: f64,
    pub lanes: u32,
    pub lane_width: f64,
    pub target_lane: u32,
}

impl Road {
    /// The road of a validated scenario.
    ///
    /// # Panics
    /// If the configuration is invalid; [`Road::try_from_config`] reports why instead.
    pub fn from_config(cfg: &RoadConfig) -> Road {
        Road::try_from_config(cfg).unwrap_or_else(|e| panic!("invalid road: {e}"))
    }

    /// Builds the centre-line and checks that it closes and does not overlap itself.
    pub fn try_from_config(cfg: &RoadConfig) -> Result<Road, RoadError> {
        let segments = centre_line::segments(&cfg.shape)?;
        let mut starts = Vec::with_capacity(segments.len());
        let mut length = 0.0;
        for seg in &segments {
            starts.push(length);
            length += seg.length();
        }
        let road = Road {
            segments,
            starts,
            length,
            lanes: cfg.lanes,
            lane_width: cfg.lane_width_m,
            target_lane: cfg.target_lane,
        };
        check_no_self_overlap(&road, &cfg.shape)?;
        Ok(road)
    }

    /// Length of one lap of the centre-line.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Half the paved width: the edges are this far either side of the centre-line.
    pub fn half_width(&self) -> f64 {
        self.lanes as f64 * self.lane_width / 2.0
    }

    /// Offset of a lane's centre from the road's centre-line (lane 0 is the rightmost).
    pub fn lane_offset(&self, lane: u32) -> f64 {
        (lane as f64 + 0.5) * self.lane_width - self.half_width()
    }

    /// Position, heading and curvature of the centre-line at arc length `s` (wrapped).
    pub fn pose_at(&self, s: f64) -> ([f64; 2], f64, f64) {
        let s = s.rem_euclid(self.length);
        let i = match self.starts.partition_point(|&st| st <= s) {
            0 => 0,
            n => n - 1,
        };
        self.segments[i].pose_at(s - self.starts[i])
    }

    /// A point at arc length `s` and left offset `offset` from the centre-line, with the road heading.
    pub fn point_at(&self, s: f64, offset: f64) -> ([f64; 2], f64) {
        let (p, heading, _) = self.pose_at(s);
        (
            [p[0] - offset * heading.sin(), p[1] + offset * heading.cos()],
            heading,
        )
    }

    /// Signed distance along the road from `from` to `to`, the shorter way round the lap.
    pub fn arc_distance(&self, from: f64, to: f64) -> f64 {
        let d = (to - from).rem_euclid(self.length);
        if d > self.length / 2.0 {
            d - self.length
        } else {
            d
        }
    }

    /// The largest |curvature| of the centre-line within `[s, s + ahead]`.
    pub fn max_curvature_ahead(&self, s: f64, ahead: f64) -> f64 {
        let steps = (ahead / 2.0).ceil().max(1.0) as usize;
        (0..=steps)
            .map(|k| self.pose_at(s + ahead * k as f64 / steps as f64).2.abs())
            .fold(0.0, f64::max)
    }

    /// Frenet coordinates of a point with a given heading.
    pub fn frenet(&self, p: [f64; 2], heading: f64) -> Frenet {
        let mut best = (f64::INFINITY, 0usize, 0.0, 0.0);
        for (i, seg) in self.segments.iter().enumerate() {
            let (u, left, dist) = seg.project(p);
            if dist < best.0 {
                best = (dist, i, u, left);
            }
        }
        let (_, i, u, offset) = best;
        let (_, road_heading, curvature) = self.segments[i].pose_at(u);
        let s = (self.starts[i] + u).rem_euclid(self.length);
        Frenet {
            s,
            offset,
            lateral: offset - self.lane_offset(self.target_lane),
            heading_error: wrap_angle(heading - road_heading),
            curvature,
            edge_distance: self.half_width() - offset.abs(),
        }
    }
}

/// Shoulder kept clear between two stretches of road that pass near each other.
const SELF_CLEARANCE_M: f64 = 1.0;

/// The road's own edges, and a shoulder beyond them, must be nearest to their own stretch of
/// centre-line: otherwise two stretches overlap (a track crossing itself, or legs too close).
fn check_no_self_overlap(road: &Road, shape: &RoadShape) -> Result<(), RoadError> {
    if let RoadShape::Ring { .. } = shape {
        return Ok(());
    }
    let reach = road.half_width() + SELF_CLEARANCE_M;
    let samples = (road.length() / 2.0).ceil() as usize;
    for k in 0..samples {
        let s = road.length() * k as f64 / samples as f64;
        for offset in [-reach, reach] {
            let (p, heading) = road.point_at(s, offset);
            let f = road.frenet(p, heading);
            let other = f.s;
            if road.arc_distance(s, other).abs() > 0.5 || (f.offset - offset).abs() > 0.05 {
                let field = match shape {
                    RoadShape::Track { .. } => "road.segments",
                    _ => "road.radius_m",
                };
                return Err(RoadError {
                    field: field.into(),
                    reason: format!(
                        "the road overlaps itself: {:.1} m {} of s = {s:.1} m lies within \
                         {SELF_CLEARANCE_M} m of the road's edge near s = {other:.1} m",
                        offset.abs(),
                        if offset > 0.0 { "left" } else { "right" },
                    ),
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use std::f64::consts::{PI, TAU};

    fn ring() -> Road {
        Road::from_config(&Scenario::ring().road)
    }

    #[test]
    fn wrap_angle_is_half_open() {
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(0.1 + 4.0 * TAU) - 0.1).abs() < 1e-9);
    }

    #[test]
    fn ring_lanes_and_length() {
        let road = ring();
        assert!((road.length() - TAU * 50.0).abs() < 1e-9);
        assert_eq!(road.half_width(), 3.5);
        // Two lanes of 3.5 m: the right lane's centre is 1.75 m right of the centre-line.
        assert_eq!(road.lane_offset(0), -1.75);
        assert_eq!(road.lane_offset(1), 1.75);
    }

    #[test]
    fn point_on_target_lane_centre_has_zero_lateral_error() {
        let road = ring();
        // Target lane 0 is the inner lane of the clockwise ring: radius 50 − 1.75.
        for k in 0..8 {
            let theta = k as f64 * TAU / 8.0;
            let r = 48.25;
            let p = [r * theta.cos(), r * theta.sin()];
            let heading = theta - PI / 2.0; // clockwise travel
            let f = road.frenet(p, heading);
            assert!(f.lateral.abs() < 1e-9, "k={k}: {f:?}");
            assert!(f.heading_error.abs() < 1e-9, "k={k}: {f:?}");
            assert!((f.curvature + 1.0 / 50.0).abs() < 1e-12);
            assert!((f.edge_distance - 1.75).abs() < 1e-9);
        }
    }

    #[test]
    fn one_metre_outward_is_plus_one() {
        let road = ring();
        let f = road.frenet([49.25, 0.0], -PI / 2.0);
        assert!((f.lateral - 1.0).abs() < 1e-9, "{f:?}");
        let f = road.frenet([47.25, 0.0], -PI / 2.0);
        assert!((f.lateral + 1.0).abs() < 1e-9, "{f:?}");
        // 4 m outward of the road centre-line: 0.5 m beyond the outer edge.
        let f = road.frenet([54.0, 0.0], -PI / 2.0);
        assert!((f.edge_distance + 0.5).abs() < 1e-9, "{f:?}");
    }

    #[test]
    fn arc_length_grows_clockwise_from_the_start() {
        let road = ring();
        // A quarter lap clockwise from (50, 0) is (0, −50).
        let f = road.frenet([0.0, -50.0], PI);
        assert!((f.s - TAU * 50.0 / 4.0).abs() < 1e-9, "{f:?}");
        let (p, h) = road.point_at(TAU * 50.0 / 4.0, 0.0);
        assert!(p[0].abs() < 1e-9 && (p[1] + 50.0).abs() < 1e-9);
        assert!((wrap_angle(h - PI)).abs() < 1e-9);
        // Heading 0.2 rad to the left of the road tangent.
        let f = road.frenet([0.0, -50.0], PI + 0.2);
        assert!((f.heading_error - 0.2).abs() < 1e-9);
    }

    #[test]
    fn point_at_and_frenet_are_inverse() {
        let road = ring();
        for &(s, off) in &[(0.0, 0.0), (10.0, 1.0), (200.0, -2.5), (300.0, 3.0)] {
            let (p, h) = road.point_at(s, off);
            let f = road.frenet(p, h);
            assert!(
                (f.s - s).abs() < 1e-6 && (f.offset - off).abs() < 1e-9,
                "{s} {off}: {f:?}"
            );
        }
    }

    #[test]
    fn straight_segment_projection() {
        let seg = Segment::Straight {
            start: [0.0, 0.0],
            heading: PI / 2.0,
            length: 10.0,
        };
        // Heading +y: a point at x = −1 is 1 m to the left.
        let (u, left, dist) = seg.project([-1.0, 4.0]);
        assert!(
            (u - 4.0).abs() < 1e-12 && (left - 1.0).abs() < 1e-12 && (dist - 1.0).abs() < 1e-12
        );
        let (u, _, dist) = seg.project([0.0, 13.0]);
        assert_eq!(u, 10.0);
        assert!((dist - 3.0).abs() < 1e-12);
    }
}
