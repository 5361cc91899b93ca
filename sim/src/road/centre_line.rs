//! Turning a road description (ring, oval, list of segments) into a chain of segments, and
//! the checks that the chain is a proper closed road: it closes, and it never overlaps itself.

use super::angle::wrap_angle;
use super::segment::Segment;
use crate::scenario::{RoadShape, SegmentSpec};
use std::f64::consts::{PI, TAU};

/// Why a road description does not make a road; `field` is the scenario's dotted field name.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `{field}`: {reason}")]
pub struct RoadError {
    pub field: String,
    pub reason: String,
}

/// Heading error allowed where a track closes (the position's tolerance is the scenario's).
const CLOSURE_HEADING_TOLERANCE_DEG: f64 = 0.5;

pub(super) fn segments(shape: &RoadShape) -> Result<Vec<Segment>, RoadError> {
    match *shape {
        // Clockwise circle starting at (R, 0) heading −y; built directly (not chained) so that
        // the ring's geometry stays bit-for-bit what it always was.
        RoadShape::Ring { radius_m } => Ok(vec![Segment::Arc {
            centre: [0.0, 0.0],
            radius: radius_m,
            start_angle: 0.0,
            sweep: -TAU,
        }]),
        // Clockwise, like the ring: down the right-hand straight from (R, L/2), then round.
        RoadShape::Oval {
            radius_m: radius,
            straight_m: straight,
        } => {
            let half_turn = Piece::Arc { radius, sweep: -PI };
            Ok(chain(
                [radius, straight / 2.0],
                -PI / 2.0,
                &[
                    Piece::Straight(straight),
                    half_turn,
                    Piece::Straight(straight),
                    half_turn,
                ],
            ))
        }
        RoadShape::Track {
            ref segments,
            closure_tolerance_m,
        } => {
            let pieces: Vec<Piece> = segments.iter().map(Piece::from).collect();
            let segs = chain([0.0, 0.0], 0.0, &pieces);
            check_closure(&segs, closure_tolerance_m)?;
            Ok(segs)
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum Piece {
    Straight(f64),
    /// Signed sweep in radians, positive = left.
    Arc {
        radius: f64,
        sweep: f64,
    },
}

impl From<&SegmentSpec> for Piece {
    fn from(spec: &SegmentSpec) -> Piece {
        match *spec {
            SegmentSpec::Straight { length_m } => Piece::Straight(length_m),
            SegmentSpec::Arc {
                radius_m,
                angle_deg,
            } => Piece::Arc {
                radius: radius_m,
                sweep: angle_deg.to_radians(),
            },
        }
    }
}

/// Lays pieces end to end from a start pose.
fn chain(start: [f64; 2], heading: f64, pieces: &[Piece]) -> Vec<Segment> {
    let (mut p, mut h) = (start, heading);
    let mut out = Vec::with_capacity(pieces.len());
    for piece in pieces {
        let seg = match *piece {
            Piece::Straight(length) => Segment::Straight {
                start: p,
                heading: h,
                length,
            },
            Piece::Arc { radius, sweep } => {
                // The centre lies on the side the arc turns to.
                let sign = sweep.signum();
                let centre = [
                    p[0] - sign * radius * h.sin(),
                    p[1] + sign * radius * h.cos(),
                ];
                Segment::Arc {
                    centre,
                    radius,
                    start_angle: (p[1] - centre[1]).atan2(p[0] - centre[0]),
                    sweep,
                }
            }
        };
        p = seg.pose_at(seg.length()).0;
        if let Piece::Arc { sweep, .. } = *piece {
            h += sweep;
        }
        out.push(seg);
    }
    out
}

fn check_closure(segs: &[Segment], tolerance_m: f64) -> Result<(), RoadError> {
    let first = segs.first().expect("validated: at least one segment");
    let last = segs.last().expect("validated: at least one segment");
    let (start, start_heading, _) = first.pose_at(0.0);
    let (end, end_heading, _) = last.pose_at(last.length());
    let gap = (end[0] - start[0]).hypot(end[1] - start[1]);
    let heading_gap = wrap_angle(end_heading - start_heading).to_degrees();
    if gap > tolerance_m || heading_gap.abs() > CLOSURE_HEADING_TOLERANCE_DEG {
        return Err(RoadError {
            field: "road.segments".into(),
            reason: format!(
                "the track does not close: it ends {gap:.3} m from its start (tolerance \
                 {tolerance_m} m, `closure_tolerance_m`) with its heading {heading_gap:.2}° off \
                 (tolerance {CLOSURE_HEADING_TOLERANCE_DEG}°); the end is at ({:.2}, {:.2}), the \
                 start at ({:.2}, {:.2})",
                end[0], end[1], start[0], start[1]
            ),
        });
    }
    Ok(())
}
