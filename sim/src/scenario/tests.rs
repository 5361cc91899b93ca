//! Parsing and validation of scenario text: every listed failure names file, line, field and
//! reason.

use super::registry::EMBEDDED;
use super::*;

fn ring_text() -> String {
    std::fs::read_to_string(scenarios_dir().join("ring.toml")).unwrap()
}

#[test]
fn shipped_ring_parses_and_validates() {
    let s = Scenario::from_toml(&ring_text(), "ring.toml").unwrap();
    assert_eq!(s.id, "ring-v1");
    assert_eq!(s.road.lanes, 2);
    assert_eq!(s.task.dt_s, 0.05);
}

#[test]
fn unknown_key_is_refused_with_file_and_line() {
    let text = ring_text().replace("lanes = 2", "lanes = 2\nlane_count = 2");
    let err = Scenario::from_toml(&text, "bad.toml").unwrap_err();
    let msg = err.to_string();
    assert!(msg.starts_with("bad.toml:"), "{msg}");
    assert!(msg.contains("field `road.lane_count`"), "{msg}");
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
        msg.contains("bad.toml:")
            && msg.contains("field `road.radius_m`")
            && msg.contains("invalid type"),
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
    assert!(msg.contains("field `task.v0_mps`"), "{msg}");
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
        (
            "stall_speed_mps = 1.0 ",
            "stall_speed_mps = 9.0 ",
            "task.stall_speed_mps",
            "below `task.start_speed_mps`",
        ),
        (
            "stall_after_s = 2.0",
            "stall_after_s = -2.0",
            "task.stall_after_s",
            "positive",
        ),
        (
            "floor = 0.0 ",
            "floor = 5.0 ",
            "reward.floor",
            "no greater than `reward.alive`",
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
    assert_eq!(load("ring").unwrap().scenario.id, "ring-v1");
    assert_eq!(load("ring-v1").unwrap().scenario.id, "ring-v1");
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

fn shipped_text(name: &str) -> String {
    std::fs::read_to_string(scenarios_dir().join(format!("{name}.toml"))).unwrap()
}

/// Asserts that `text` fails validation at `field` with a reason containing `reason`, and
/// that the error's line holds `line_holds`; the message names the file too.
fn expect_invalid(text: &str, field: &str, reason: &str, line_holds: &str) {
    let err = Scenario::from_toml(text, "bad.toml").unwrap_err();
    let msg = err.to_string();
    assert!(msg.starts_with("bad.toml:"), "{msg}");
    match err {
        ScenarioError::Invalid {
            field: f,
            reason: r,
            line,
            ..
        } => {
            assert_eq!(f, field, "{msg}");
            assert!(r.contains(reason), "{f}: {r}");
            let l = line.unwrap_or_else(|| panic!("no line for {f}: {msg}"));
            let at = text.lines().nth(l - 1).unwrap();
            assert!(at.contains(line_holds), "{f} at line {l}: `{at}`");
        }
        other => panic!("{field}: expected Invalid, got {other:?}"),
    }
}

fn edited(name: &str, from: &str, to: &str) -> String {
    let text = shipped_text(name);
    assert!(text.contains(from), "`{from}` not in {name}.toml");
    text.replacen(from, to, 1)
}

#[test]
fn every_shipped_scenario_is_registered_embedded_and_valid() {
    let names = registered_names();
    for name in [
        "ring",
        "oval",
        "s-bends",
        "hairpin",
        "ring-night",
        "ring-dense-city",
        "ring-obstacles",
    ] {
        assert!(names.contains(&name.to_string()), "{name} not registered");
        let l = load(name).unwrap();
        assert_eq!(l.scenario.id, format!("{name}-v1"));
        assert!(!l.scenario.description.is_empty());
        // The copy compiled into the binary is the file on disk.
        let (_, embedded) = EMBEDDED.iter().find(|(n, _)| *n == name).unwrap();
        assert_eq!(*embedded, l.text, "{name}: embedded copy is stale");
        assert_eq!(load(&l.scenario.id).unwrap().digest(), l.digest());
    }
}

#[test]
fn a_track_that_does_not_close_is_refused() {
    // Shortening the last straight of the hairpin leaves a 0.43 m gap.
    let text = edited(
        "hairpin",
        "{ straight_m = 22.4264 }",
        "{ straight_m = 22.0 }",
    );
    expect_invalid(&text, "road.segments", "does not close", "segments = [");
    // A heading that does not come round is refused as well.
    let text = edited(
        "hairpin",
        "{ radius_m = 20.7868, angle_deg = -180.0 }",
        "{ radius_m = 20.7868, angle_deg = -179.0 }",
    );
    expect_invalid(&text, "road.segments", "does not close", "segments = [");
}

/// A loop whose top leg bulges inward through an S-bend, 6.4 m from the bottom leg: the two
/// 7 m-wide stretches overlap.
const BULGING_LOOP: &str = "segments = [
  { straight_m = 20.0 },
  { radius_m = 30.0, angle_deg = -45.0 },
  { radius_m = 30.0, angle_deg = 90.0 },
  { radius_m = 30.0, angle_deg = -45.0 },
  { straight_m = 20.0 },
  { radius_m = 12.0, angle_deg = -180.0 },
  { straight_m = 124.8528 },
  { radius_m = 12.0, angle_deg = -180.0 },
]
lanes = 2
lane_width_m = 3.5";

#[test]
fn a_track_that_overlaps_itself_is_refused() {
    let text = shipped_text("hairpin");
    let start = text.find("segments = [").unwrap();
    let end = text.find("lane_width_m = 4.5").unwrap() + "lane_width_m = 4.5".len();
    let text = format!("{}{BULGING_LOOP}{}", &text[..start], &text[end..]);
    expect_invalid(&text, "road.segments", "overlaps itself", "segments = [");
    // The same loop without the bulge is a proper road.
    let flat = text.replace(
        "{ radius_m = 30.0, angle_deg = -45.0 },\n  { radius_m = 30.0, angle_deg = 90.0 },\n  { radius_m = 30.0, angle_deg = -45.0 },",
        "{ straight_m = 84.8528 },",
    );
    assert_ne!(flat, text);
    Scenario::from_toml(&flat, "flat.toml").unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn segments_name_their_index_and_refuse_bad_sizes() {
    let text = edited(
        "hairpin",
        "{ radius_m = 12.0, angle_deg = -180.0 },",
        "{ radius_m = -12.0, angle_deg = -180.0 },",
    );
    expect_invalid(
        &text,
        "road.segments[1].radius_m",
        "positive",
        "radius_m = -12.0",
    );
    let text = edited("hairpin", "{ straight_m = 80.0 },", "{ straight_m = 0.0 },");
    expect_invalid(
        &text,
        "road.segments[0].straight_m",
        "positive",
        "straight_m = 0.0",
    );
    let text = edited(
        "hairpin",
        "{ straight_m = 60.0 },",
        "{ straight_m = 60.0, radius_m = 3.0 },",
    );
    expect_invalid(
        &text,
        "road.segments[2].straight_m",
        "either",
        "straight_m = 60.0",
    );
    let text = edited(
        "hairpin",
        "{ radius_m = 12.0, angle_deg = -180.0 },",
        "{ radius_m = 12.0 },",
    );
    expect_invalid(
        &text,
        "road.segments[1].angle_deg",
        "needs `angle_deg`",
        "radius_m = 12.0",
    );
    // A bend tighter than the road is wide.
    let text = edited(
        "hairpin",
        "{ radius_m = 12.0, angle_deg = -180.0 },",
        "{ radius_m = 2.5, angle_deg = -180.0 },",
    );
    expect_invalid(
        &text,
        "road.segments[1].radius_m",
        "half the road width",
        "radius_m = 2.5",
    );
}

#[test]
fn each_road_kind_requires_its_own_fields_and_refuses_others() {
    let text = edited("oval", "straight_m = 100.0", "# no straight");
    expect_invalid(
        &text,
        "road.straight_m",
        "required for kind = \"oval\"",
        "[road]",
    );
    let text = edited("oval", "kind = \"oval\"", "kind = \"ring\"");
    expect_invalid(
        &text,
        "road.straight_m",
        "does not apply",
        "straight_m = 100.0",
    );
    let text = edited("hairpin", "kind = \"track\"", "kind = \"ring\"");
    expect_invalid(
        &text,
        "road.radius_m",
        "required for kind = \"ring\"",
        "[road]",
    );
    let text = edited("oval", "kind = \"oval\"", "kind = \"figure-eight\"");
    let msg = Scenario::from_toml(&text, "bad.toml")
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("bad.toml:") && msg.contains("unknown variant"),
        "{msg}"
    );
}

#[test]
fn lanes_that_do_not_exist_are_refused() {
    let text = edited("oval", "target_lane = 1", "target_lane = 3");
    expect_invalid(
        &text,
        "road.target_lane",
        "does not exist",
        "target_lane = 3",
    );
    let text = edited("oval", "lanes = 3", "lanes = 5");
    expect_invalid(&text, "road.lanes", "1 to 4", "lanes = 5");
    let text = edited(
        "ring-obstacles",
        "lane = 1                 # the outer",
        "lane = 2 # the outer",
    );
    expect_invalid(&text, "obstacles[1].lane", "does not exist", "lane = 2");
}

#[test]
fn obstacles_in_the_target_lane_or_off_the_shoulder_are_refused() {
    let text = edited("ring-obstacles", "offset_m = -4.7", "offset_m = -3.0");
    expect_invalid(
        &text,
        "obstacles[0].offset_m",
        "overlaps the target lane",
        "offset_m = -3.0",
    );
    // Askew enough that a corner of the car reaches into the target lane.
    let text = edited("ring-obstacles", "heading_deg = 8.0", "heading_deg = 40.0");
    expect_invalid(
        &text,
        "obstacles[3].lane",
        "overlaps the target lane",
        "lane = 1",
    );
    let text = edited("ring-obstacles", "offset_m = -4.7", "offset_m = -12.0");
    expect_invalid(
        &text,
        "obstacles[0].offset_m",
        "shoulder",
        "offset_m = -12.0",
    );
    let text = edited(
        "ring-obstacles",
        "s_m = 25.0\noffset_m = -4.7",
        "s_m = 25.0\nlane = 1\noffset_m = -4.7",
    );
    expect_invalid(
        &text,
        "obstacles[0].offset_m",
        "exactly one",
        "offset_m = -4.7",
    );
    let text = edited("ring-obstacles", "width_m = 2.0", "width_m = 0.0");
    expect_invalid(&text, "obstacles[6].width_m", "positive", "width_m = 0.0");
    let text = edited("ring-obstacles", "s_m = 295.0", "s_m = 400.0");
    expect_invalid(&text, "obstacles[7].s_m", "lap length", "s_m = 400.0");
}

#[test]
fn buildings_on_the_road_and_bad_sizes_are_refused() {
    let text = edited(
        "ring-dense-city",
        "setback_m = [1.0, 2.5]",
        "setback_m = [0.0, 2.5]",
    );
    expect_invalid(
        &text,
        "buildings.setback_m",
        "positive",
        "setback_m = [0.0, 2.5]",
    );
    let text = edited(
        "ring-dense-city",
        "setback_m = [1.0, 2.5]",
        "setback_m = [0.3, 2.5]",
    );
    expect_invalid(
        &text,
        "buildings.setback_m",
        "clear of the road",
        "setback_m = [0.3, 2.5]",
    );
    let text = edited(
        "ring-dense-city",
        "depth_m = [8.0, 14.0]",
        "depth_m = [8.0, 44.0]",
    );
    expect_invalid(&text, "buildings.setback_m", "centre", "setback_m");
    let text = edited(
        "ring-dense-city",
        "height_m = [15.0, 45.0]",
        "height_m = [-1.0, 45.0]",
    );
    expect_invalid(
        &text,
        "buildings.height_m",
        "positive",
        "height_m = [-1.0, 45.0]",
    );
    let text = edited(
        "ring-dense-city",
        "length_m = [7.0, 11.0]",
        "length_m = [11.0, 7.0]",
    );
    expect_invalid(
        &text,
        "buildings.length_m",
        "min <= max",
        "length_m = [11.0, 7.0]",
    );
    let text = edited("s-bends", "[0.80, 0.74, 0.60]", "[0.80, 1.74, 0.60]");
    expect_invalid(&text, "buildings.colours[0]", "[0, 1]", "colours");
}

#[test]
fn v0_dt_and_vehicle_sizes_out_of_range_are_refused() {
    let text = edited("hairpin", "v0_mps = 6.0", "v0_mps = 0.0");
    expect_invalid(&text, "task.v0_mps", "(0, 40]", "v0_mps = 0.0");
    let text = edited("hairpin", "v0_mps = 6.0", "v0_mps = 45.0");
    expect_invalid(&text, "task.v0_mps", "(0, 40]", "v0_mps = 45.0");
    let text = edited("oval", "dt_s = 0.05", "dt_s = 0.0");
    expect_invalid(&text, "task.dt_s", "(0, 0.2]", "dt_s = 0.0");
    let text = edited("oval", "mass_kg = 1500.0", "mass_kg = -1500.0");
    expect_invalid(&text, "vehicle.mass_kg", "positive", "mass_kg = -1500.0");
    let text = edited("oval", "radius_m = 40.0", "radius_m = 0.0");
    expect_invalid(&text, "road.radius_m", "positive", "radius_m = 0.0");
    let text = edited("ring-night", "headlights = 2.0", "headlights = -1.0");
    expect_invalid(&text, "lighting.headlights", "[0, 4]", "headlights = -1.0");
    let text = edited("ring-dense-city", "cloud_cover = 0.7", "cloud_cover = 1.5");
    expect_invalid(&text, "lighting.cloud_cover", "[0, 1]", "cloud_cover = 1.5");
}

#[test]
fn unknown_keys_and_wrong_types_in_new_sections_are_refused_with_a_line() {
    for (name, from, to) in [
        (
            "hairpin",
            "{ straight_m = 80.0 },",
            "{ straight_m = 80.0, bank_deg = 3.0 },",
        ),
        (
            "ring-obstacles",
            "s_m = 25.0",
            "s_m = 25.0\ncolour = \"red\"",
        ),
        (
            "oval",
            "eval_seeds = [1000000000, 1000000019]",
            "eval_seeds = [1000000000, 1000000019]\nholdout = 3",
        ),
        ("ring-obstacles", "s_m = 60.0", "s_m = \"sixty\""),
        (
            "oval",
            "train_seeds = [0, 999999999]",
            "train_seeds = [0, -5]",
        ),
    ] {
        let text = edited(name, from, to);
        match Scenario::from_toml(&text, "bad.toml").unwrap_err() {
            ScenarioError::Parse {
                line: Some(l),
                field: Some(field),
                reason,
                ..
            } => {
                let at = text.lines().nth(l - 1).unwrap();
                let bad = to.lines().last().unwrap();
                let first_key = bad.split('=').next().unwrap().trim();
                assert!(at.contains(first_key), "{name}: line {l} `{at}`: {reason}");
                let lhs = bad.rsplit_once('=').unwrap().0;
                let last_key = lhs.rsplit([',', '{']).next().unwrap().trim();
                assert!(
                    field.ends_with(last_key),
                    "{name}: field `{field}`: {reason}"
                );
            }
            other => panic!("{name}: expected a parse error with a line, got {other:?}"),
        }
    }
}

#[test]
fn seed_split_is_disjoint_and_readable() {
    let sc = load("oval").unwrap().scenario;
    assert_eq!(sc.train_seed(0), 0);
    assert_eq!(sc.train_seed(7), 7);
    assert_eq!(sc.train_seed(1_000_000_000), 0, "cycles within the range");
    let eval = sc.eval_seeds();
    assert_eq!(eval.len(), 20);
    assert_eq!(eval[0], 1_000_000_000);
    assert!(eval.iter().all(|&s| sc.is_eval_seed(s)));
    assert!(!sc.is_eval_seed(sc.train_seed(123)));
    // The ring has no [seeds] section: the default split is the same.
    let ring = Scenario::ring();
    assert_eq!(ring.seeds, sc.seeds);
    let text = edited(
        "oval",
        "train_seeds = [0, 999999999]",
        "train_seeds = [0, 1000000005]",
    );
    expect_invalid(&text, "seeds.eval_seeds", "must not overlap", "eval_seeds");
    let text = edited(
        "oval",
        "train_seeds = [0, 999999999]",
        "train_seeds = [10, 9]",
    );
    expect_invalid(
        &text,
        "seeds.train_seeds",
        "first <= last",
        "train_seeds = [10, 9]",
    );
}

/// The guide's example file (the ```toml block under "Add a scenario in five minutes" in
/// scenarios/README.md) loads, validates and builds a drivable road.
#[test]
fn readme_guide_example_is_a_valid_scenario() {
    let readme = std::fs::read_to_string(scenarios_dir().join("README.md")).unwrap();
    let guide = readme
        .split("## Add a scenario in five minutes")
        .nth(1)
        .expect("the guide's heading");
    let start = guide
        .find("```toml\n")
        .expect("a ```toml block in the guide")
        + 8;
    let end = start + guide[start..].find("```").unwrap();
    let example = &guide[start..end];
    let sc = Scenario::from_toml(example, "README.md example").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sc.road.shape.kind(), RoadKind::Track);
    // Left out, a track's closing tolerance is the default.
    match &sc.road.shape {
        RoadShape::Track {
            closure_tolerance_m,
            ..
        } => assert_eq!(*closure_tolerance_m, DEFAULT_CLOSURE_TOLERANCE_M),
        other => panic!("{other:?}"),
    }
    let road = crate::road::Road::from_config(&sc.road);
    assert!(road.length() > 100.0);
}

/// Issue 17: a wrong type names the field, as every other error does, down to the element of
/// an array of tables; a missing key names its section.
#[test]
fn type_errors_name_the_field() {
    for (name, from, to, field, line_holds) in [
        (
            "ring",
            "radius_m = 50.0",
            "radius_m = \"fifty\"",
            "road.radius_m",
            "fifty",
        ),
        (
            "ring",
            "lanes = 2",
            "lanes = 2.5",
            "road.lanes",
            "lanes = 2.5",
        ),
        ("ring", "id = \"ring-v1\"", "id = 3", "id", "id = 3"),
        (
            "ring",
            "max_steps = 1000",
            "max_steps = 5000000000",
            "task.max_steps",
            "5000000000",
        ),
        (
            "ring",
            "model = \"rapier\"",
            "model = \"tank\"",
            "vehicle.model",
            "tank",
        ),
        (
            "ring",
            "start_speed_mps = [8.0, 12.0]",
            "start_speed_mps = [8.0]",
            "task.start_speed_mps",
            "[8.0]",
        ),
        (
            "ring-obstacles",
            "s_m = 60.0",
            "s_m = \"sixty\"",
            "obstacles[1].s_m",
            "sixty",
        ),
        (
            "oval",
            "train_seeds = [0, 999999999]",
            "train_seeds = [0, -5]",
            "seeds.train_seeds",
            "-5",
        ),
        (
            "hairpin",
            "{ straight_m = 60.0 },",
            "{ straight_m = \"sixty\" },",
            "road.segments[2].straight_m",
            "sixty",
        ),
        (
            "hairpin",
            "{ straight_m = 80.0 },",
            "{ straight_m = 80.0, bank_deg = 3.0 },",
            "road.segments[0].bank_deg",
            "bank_deg",
        ),
    ] {
        let text = edited(name, from, to);
        let err = Scenario::from_toml(&text, "bad.toml").unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.starts_with("bad.toml:") && msg.contains(&format!("field `{field}`: ")),
            "{name}, {to}: {msg}"
        );
        match err {
            ScenarioError::Parse {
                line: Some(l),
                field: Some(f),
                ..
            } => {
                assert_eq!(f, field, "{msg}");
                let at = text.lines().nth(l - 1).unwrap();
                assert!(at.contains(line_holds), "{field}: line {l} is `{at}`");
            }
            other => panic!("{to}: expected a parse error with line and field, got {other:?}"),
        }
    }
    // A syntax error belongs to no field.
    let text = edited("ring", "lanes = 2", "lanes = = 2");
    match Scenario::from_toml(&text, "bad.toml").unwrap_err() {
        ScenarioError::Parse {
            line: Some(_),
            field: None,
            ..
        } => {}
        other => panic!("expected a syntax error without a field, got {other:?}"),
    }
}

/// Issue 14: the road kind is a typed enum; a field of another kind is refused while the file
/// is read, with file, line, field and reason, and the typed road writes back the same file.
#[test]
fn road_kinds_are_typed_and_refuse_other_kinds_fields() {
    let oval = load("oval").unwrap().scenario;
    assert_eq!(
        oval.road.shape,
        RoadShape::Oval {
            radius_m: 40.0,
            straight_m: 100.0
        }
    );
    let hairpin = load("hairpin").unwrap().scenario;
    match &hairpin.road.shape {
        RoadShape::Track {
            segments,
            closure_tolerance_m,
        } => {
            assert_eq!(segments[0], SegmentSpec::Straight { length_m: 80.0 });
            assert_eq!(
                segments[1],
                SegmentSpec::Arc {
                    radius_m: 12.0,
                    angle_deg: -180.0
                }
            );
            assert_eq!(*closure_tolerance_m, 0.05);
        }
        other => panic!("hairpin is a track, got {other:?}"),
    }
    // A closing tolerance is a track's: on a ring it is refused, not silently ignored.
    let text = edited("ring", "lanes = 2", "lanes = 2\nclosure_tolerance_m = 0.2");
    expect_invalid(
        &text,
        "road.closure_tolerance_m",
        "does not apply to kind = \"ring\"",
        "closure_tolerance_m = 0.2",
    );
    let text = edited(
        "hairpin",
        "kind = \"track\"",
        "kind = \"track\"\nradius_m = 30.0",
    );
    expect_invalid(
        &text,
        "road.radius_m",
        "does not apply to kind = \"track\"",
        "radius_m = 30.0",
    );
    for name in ["ring", "oval", "hairpin", "s-bends", "ring-obstacles"] {
        let sc = load(name).unwrap().scenario;
        let written = toml::to_string(&sc).unwrap();
        let back = Scenario::from_toml(&written, "written.toml").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(back, sc, "{name} does not survive a round trip");
    }
}

/// Issue 17: an absurd episode length is refused, not accepted without a word.
#[test]
fn absurd_sizes_are_refused() {
    let text = edited("ring", "max_steps = 1000", "max_steps = 4000000000");
    expect_invalid(
        &text,
        "task.max_steps",
        "1 to 100000",
        "max_steps = 4000000000",
    );
    let text = edited("ring", "max_steps = 1000", "max_steps = 0");
    expect_invalid(&text, "task.max_steps", "1 to 100000", "max_steps = 0");
    let text = edited(
        "ring",
        "height_m = [6.0, 24.0]",
        "height_m = [6.0, 24000.0]",
    );
    expect_invalid(&text, "buildings.height_m", "at most 1000", "24000.0");
    let text = edited("ring", "mass_kg = 1500.0", "mass_kg = 1.5e9");
    expect_invalid(&text, "vehicle.mass_kg", "at most", "1.5e9");
    let text = edited("ring", "far_m = 150.0", "far_m = 1e7");
    expect_invalid(&text, "camera.far_m", "at most", "1e7");
}

/// Issue 17: a versioned id must be the file's id; the error lists the versions there are.
#[test]
fn a_versioned_id_must_match_the_files_id() {
    assert_eq!(load("ring-v1").unwrap().scenario.id, "ring-v1");
    assert_eq!(load("ring-night-v1").unwrap().scenario.id, "ring-night-v1");
    match load("ring-v7").unwrap_err() {
        ScenarioError::UnknownVersion {
            id,
            found,
            available,
            ..
        } => {
            assert_eq!(id, "ring-v7");
            assert_eq!(found, "ring-v1");
            assert_eq!(available, "ring-v1");
        }
        other => panic!("expected UnknownVersion, got {other:?}"),
    }
    let msg = load("ring-v7").unwrap_err().to_string();
    assert!(
        msg.contains("`ring-v7`") && msg.contains("versions available: ring-v1"),
        "{msg}"
    );
}

/// Issue 17: a shipped scenario's source is a clean path, without `..`.
#[test]
fn shipped_sources_are_clean_paths() {
    let dir = scenarios_dir();
    assert!(
        dir.components()
            .all(|c| c != std::path::Component::ParentDir),
        "{}",
        dir.display()
    );
    let source = load("ring").unwrap().source;
    assert!(!source.contains(".."), "{source}");
    assert!(source.ends_with("scenarios/ring.toml"), "{source}");
}
