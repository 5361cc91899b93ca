//! Parsing and validation of scenario text: every listed failure names file, line, field and
//! reason.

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
