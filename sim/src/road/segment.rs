//! One piece of a centre-line: a straight or a circular arc, with its pose and projection.

use super::angle::wrap_angle;
use std::f64::consts::{PI, TAU};

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Segment {
    Straight {
        start: [f64; 2],
        heading: f64,
        length: f64,
    },
    /// An arc around `centre`; `sweep` is signed (positive = counter-clockwise = left bend).
    Arc {
        centre: [f64; 2],
        radius: f64,
        start_angle: f64,
        sweep: f64,
    },
}

impl Segment {
    pub(crate) fn length(&self) -> f64 {
        match *self {
            Segment::Straight { length, .. } => length,
            Segment::Arc { radius, sweep, .. } => radius * sweep.abs(),
        }
    }

    /// Position, heading and curvature at arc length `u` from the segment's start.
    pub(crate) fn pose_at(&self, u: f64) -> ([f64; 2], f64, f64) {
        match *self {
            Segment::Straight { start, heading, .. } => (
                [start[0] + u * heading.cos(), start[1] + u * heading.sin()],
                heading,
                0.0,
            ),
            Segment::Arc {
                centre,
                radius,
                start_angle,
                sweep,
            } => {
                let sign = sweep.signum();
                let theta = start_angle + sign * u / radius;
                (
                    [
                        centre[0] + radius * theta.cos(),
                        centre[1] + radius * theta.sin(),
                    ],
                    wrap_angle(theta + sign * PI / 2.0),
                    sign / radius,
                )
            }
        }
    }

    /// Closest point on the segment: (arc length `u` within it, signed left offset, distance).
    pub(crate) fn project(&self, p: [f64; 2]) -> (f64, f64, f64) {
        match *self {
            Segment::Straight {
                start,
                heading,
                length,
            } => {
                let (dx, dy) = (p[0] - start[0], p[1] - start[1]);
                let (c, s) = (heading.cos(), heading.sin());
                let along = dx * c + dy * s;
                let left = -dx * s + dy * c;
                let u = along.clamp(0.0, length);
                let dist = ((along - u).powi(2) + left * left).sqrt();
                (u, left, dist)
            }
            Segment::Arc {
                centre,
                radius,
                start_angle,
                sweep,
            } => {
                let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
                let rho = (dx * dx + dy * dy).sqrt();
                let angle = dy.atan2(dx);
                let sign = sweep.signum();
                let travelled = (sign * (angle - start_angle)).rem_euclid(TAU);
                // A point nearer the centre is on the inside of the bend: left for a left bend.
                let left = sign * (radius - rho);
                if travelled <= sweep.abs() {
                    (radius * travelled, left, left.abs())
                } else {
                    // Outside the arc's angular span: the nearer end point is closest.
                    let (end_u, start_u) = (self.length(), 0.0);
                    let pe = self.pose_at(end_u).0;
                    let ps = self.pose_at(start_u).0;
                    let de = ((p[0] - pe[0]).powi(2) + (p[1] - pe[1]).powi(2)).sqrt();
                    let ds = ((p[0] - ps[0]).powi(2) + (p[1] - ps[1]).powi(2)).sqrt();
                    if de < ds {
                        (end_u, left, de)
                    } else {
                        (start_u, left, ds)
                    }
                }
            }
        }
    }
}
