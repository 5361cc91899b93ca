//! `[road]`: the shape of the centre-line, one variant per `kind`, and the lanes on it.
//!
//! The file keeps its flat shape (`kind = "oval"` beside `radius_m` and `straight_m`). It is
//! read into [`RoadFile`], whose fields are all optional, and serde then converts it into the
//! typed [`RoadConfig`] (`#[serde(try_from)]`): this conversion is the one place that decides
//! which fields a kind needs and which it refuses, and the one place that tells a straight
//! segment from an arc. Serde's own tagged enums (`#[serde(tag = "kind")]` with
//! `#[serde(flatten)]`, or `untagged` segments) would buffer the table before reading it, which
//! loses every position inside it: a wrong type there would get neither a line nor a field
//! name, and `deny_unknown_fields` does not work with `flatten`.

use serde::{Deserialize, Serialize};
use std::fmt;

/// How far a track's end may miss its start before it counts as not closing.
pub const DEFAULT_CLOSURE_TOLERANCE_M: f64 = 0.1;

/// The `kind` of a road: which of [`RoadShape`]'s variants the file describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RoadKind {
    Ring,
    Oval,
    Track,
}

impl fmt::Display for RoadKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RoadKind::Ring => write!(f, "ring"),
            RoadKind::Oval => write!(f, "oval"),
            RoadKind::Track => write!(f, "track"),
        }
    }
}

/// The centre-line, by kind, with exactly the fields that kind uses.
#[derive(Debug, Clone, PartialEq)]
pub enum RoadShape {
    /// A circle of `radius_m`, driven clockwise seen from above (a right-hand bend). The
    /// radius is that of the centre-line, the line between the two lanes of a two-lane road.
    Ring { radius_m: f64 },
    /// Two straights of `straight_m` joined by two half-circles of `radius_m`, driven clockwise.
    Oval { radius_m: f64, straight_m: f64 },
    /// A closed track from a list of segments, driven in list order; S-bends, chicanes and
    /// hairpins are tracks. `closure_tolerance_m`: allowed gap between the end of the last
    /// segment and the start of the first.
    Track {
        segments: Vec<SegmentSpec>,
        closure_tolerance_m: f64,
    },
}

impl RoadShape {
    pub fn kind(&self) -> RoadKind {
        match self {
            RoadShape::Ring { .. } => RoadKind::Ring,
            RoadShape::Oval { .. } => RoadKind::Oval,
            RoadShape::Track { .. } => RoadKind::Track,
        }
    }
}

/// One piece of a track's centre-line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SegmentSpec {
    /// `{ straight_m = L }`.
    Straight { length_m: f64 },
    /// `{ radius_m = R, angle_deg = θ }`: positive θ turns left, negative right.
    Arc { radius_m: f64, angle_deg: f64 },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RoadFile", into = "RoadFile")]
pub struct RoadConfig {
    pub shape: RoadShape,
    pub lanes: u32,
    pub lane_width_m: f64,
    /// Lane to follow, counted from the right-hand edge in the direction of travel (0 = rightmost).
    pub target_lane: u32,
    /// Length of one painted centre-line dash and of the gap after it.
    pub dash_length_m: f64,
    pub marking_width_m: f64,
}

/// `[road]` as written in the file: every kind's fields, each optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadFile {
    pub kind: RoadKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub straight_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segments: Option<Vec<SegmentFile>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closure_tolerance_m: Option<f64>,
    pub lanes: u32,
    pub lane_width_m: f64,
    pub target_lane: u32,
    pub dash_length_m: f64,
    pub marking_width_m: f64,
}

/// One element of `segments` as written: `straight_m`, or `radius_m` with `angle_deg`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub straight_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_deg: Option<f64>,
}

/// A field of `[road]` that its kind does not allow, or lacks. Its message carries the dotted
/// field through serde (which only passes text on), and [`FieldError::parse`] reads it back.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    pub field: String,
    pub reason: String,
}

const FIELD_PREFIX: &str = "field `";

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{FIELD_PREFIX}{}`: {}", self.field, self.reason)
    }
}

impl FieldError {
    fn new(field: impl Into<String>, reason: impl Into<String>) -> FieldError {
        FieldError {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// The field and reason of a message written by `Display`, if it is one.
    pub(super) fn parse(message: &str) -> Option<FieldError> {
        let (field, reason) = message.strip_prefix(FIELD_PREFIX)?.split_once("`: ")?;
        Some(FieldError::new(field, reason))
    }
}

impl TryFrom<RoadFile> for RoadConfig {
    type Error = FieldError;

    fn try_from(f: RoadFile) -> Result<RoadConfig, FieldError> {
        let kind = f.kind;
        let needed = |field: &str| {
            FieldError::new(
                format!("road.{field}"),
                format!("required for kind = \"{kind}\""),
            )
        };
        let refuse = |field: &str, present: bool| match present {
            true => Err(FieldError::new(
                format!("road.{field}"),
                format!("`{field}` does not apply to kind = \"{kind}\""),
            )),
            false => Ok(()),
        };
        // In field order, so that a file with several mistakes hears of the first one.
        let radius = || f.radius_m.ok_or_else(|| needed("radius_m"));
        let shape = match kind {
            RoadKind::Ring => {
                let radius_m = radius()?;
                refuse("straight_m", f.straight_m.is_some())?;
                refuse("segments", f.segments.is_some())?;
                refuse("closure_tolerance_m", f.closure_tolerance_m.is_some())?;
                RoadShape::Ring { radius_m }
            }
            RoadKind::Oval => {
                let radius_m = radius()?;
                let straight_m = f.straight_m.ok_or_else(|| needed("straight_m"))?;
                refuse("segments", f.segments.is_some())?;
                refuse("closure_tolerance_m", f.closure_tolerance_m.is_some())?;
                RoadShape::Oval {
                    radius_m,
                    straight_m,
                }
            }
            RoadKind::Track => {
                refuse("radius_m", f.radius_m.is_some())?;
                refuse("straight_m", f.straight_m.is_some())?;
                let segments = f.segments.as_ref().ok_or_else(|| needed("segments"))?;
                RoadShape::Track {
                    segments: segments
                        .iter()
                        .enumerate()
                        .map(|(k, s)| SegmentSpec::from_file(k, s))
                        .collect::<Result<_, _>>()?,
                    closure_tolerance_m: f
                        .closure_tolerance_m
                        .unwrap_or(DEFAULT_CLOSURE_TOLERANCE_M),
                }
            }
        };
        Ok(RoadConfig {
            shape,
            lanes: f.lanes,
            lane_width_m: f.lane_width_m,
            target_lane: f.target_lane,
            dash_length_m: f.dash_length_m,
            marking_width_m: f.marking_width_m,
        })
    }
}

impl SegmentSpec {
    /// The `k`-th element of `segments`: the one place that tells the two shapes apart.
    fn from_file(k: usize, s: &SegmentFile) -> Result<SegmentSpec, FieldError> {
        let field = |name: &str| format!("road.segments[{k}].{name}");
        match (s.straight_m, s.radius_m, s.angle_deg) {
            (Some(length_m), None, None) => Ok(SegmentSpec::Straight { length_m }),
            (None, Some(radius_m), Some(angle_deg)) => Ok(SegmentSpec::Arc {
                radius_m,
                angle_deg,
            }),
            (None, Some(_), None) => Err(FieldError::new(
                field("angle_deg"),
                "an arc needs `angle_deg` beside `radius_m`",
            )),
            (None, None, Some(_)) => Err(FieldError::new(
                field("radius_m"),
                "an arc needs `radius_m` beside `angle_deg`",
            )),
            _ => Err(FieldError::new(
                field("straight_m"),
                "a segment is either `straight_m = L` or `radius_m = R, angle_deg = θ`",
            )),
        }
    }
}

impl From<RoadConfig> for RoadFile {
    fn from(c: RoadConfig) -> RoadFile {
        let kind = c.shape.kind();
        let (radius_m, straight_m, segments, closure_tolerance_m) = match c.shape {
            RoadShape::Ring { radius_m } => (Some(radius_m), None, None, None),
            RoadShape::Oval {
                radius_m,
                straight_m,
            } => (Some(radius_m), Some(straight_m), None, None),
            RoadShape::Track {
                segments,
                closure_tolerance_m,
            } => (
                None,
                None,
                Some(segments.iter().map(SegmentFile::from).collect()),
                Some(closure_tolerance_m),
            ),
        };
        RoadFile {
            kind,
            radius_m,
            straight_m,
            segments,
            closure_tolerance_m,
            lanes: c.lanes,
            lane_width_m: c.lane_width_m,
            target_lane: c.target_lane,
            dash_length_m: c.dash_length_m,
            marking_width_m: c.marking_width_m,
        }
    }
}

impl From<&SegmentSpec> for SegmentFile {
    fn from(s: &SegmentSpec) -> SegmentFile {
        match *s {
            SegmentSpec::Straight { length_m } => SegmentFile {
                straight_m: Some(length_m),
                radius_m: None,
                angle_deg: None,
            },
            SegmentSpec::Arc {
                radius_m,
                angle_deg,
            } => SegmentFile {
                straight_m: None,
                radius_m: Some(radius_m),
                angle_deg: Some(angle_deg),
            },
        }
    }
}
