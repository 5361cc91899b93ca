//! End-to-end tests of the simulator side of the `bench` binary: `sim`, `scenarios`,
//! `perf sim`, `doctor`, and their errors.

use std::path::PathBuf;
use std::process::{Command, Output};

fn bench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(args)
        .output()
        .expect("running bench")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json_line(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "bench failed: {}", stderr(o));
    let line = stdout(o).lines().last().expect("a JSON line").to_string();
    serde_json::from_str(&line).unwrap_or_else(|e| panic!("not JSON ({e}): {line}"))
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bench-cli-sim-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn sim_json_reports_the_contract_keys_and_is_deterministic() {
    let args = [
        "sim",
        "--scenario",
        "ring",
        "--steps",
        "120",
        "--seed",
        "4",
        "--json",
    ];
    let a = json_line(&bench(&args));
    for key in [
        "steps",
        "episodes",
        "steps_per_s",
        "mean_abs_lateral_error_m",
        "obs_digest",
    ] {
        assert!(a.get(key).is_some(), "missing key {key} in {a}");
    }
    assert_eq!(a["steps"], 120);
    assert!(a["mean_abs_lateral_error_m"].as_f64().unwrap() < 0.5);
    let b = json_line(&bench(&args));
    assert_eq!(
        a["obs_digest"], b["obs_digest"],
        "same seed, different observations"
    );
    let c = json_line(&bench(&["sim", "--steps", "120", "--seed", "5", "--json"]));
    assert_ne!(
        a["obs_digest"], c["obs_digest"],
        "another seed gave the same observations"
    );
}

#[test]
fn lane_follow_keeps_a_whole_episode_and_random_does_not() {
    let follow = json_line(&bench(&[
        "sim",
        "--episodes",
        "1",
        "--policy",
        "lane-follow",
        "--json",
    ]));
    assert_eq!(follow["episodes"], 1);
    assert_eq!(follow["terminated_episodes"], 0);
    assert_eq!(follow["steps"], 1000);
    let random = json_line(&bench(&[
        "sim",
        "--episodes",
        "2",
        "--policy",
        "random",
        "--json",
    ]));
    assert_eq!(
        random["terminated_episodes"], 2,
        "a random policy should leave the road"
    );
    assert!(random["mean_return"].as_f64().unwrap() < follow["mean_return"].as_f64().unwrap());
}

#[test]
fn frames_writes_a_filmstrip_png() {
    let dir = temp_dir("frames");
    let path = dir.join("strip.png");
    let out = bench(&[
        "sim",
        "--steps",
        "200",
        "--frames",
        path.to_str().unwrap(),
        "--frame-count",
        "8",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let img = image::open(&path).unwrap().to_rgb8();
    // 8 frames of 64 px scaled 2x with 2 px gaps, in one row.
    assert_eq!((img.width(), img.height()), (8 * 130 - 2, 128));
    let first = img.get_pixel(10, 10);
    assert!(img.pixels().any(|p| p != first));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn scenarios_list_show_validate() {
    let list = bench(&["scenarios", "list"]);
    assert!(list.status.success());
    assert!(stdout(&list)
        .lines()
        .any(|l| l.starts_with("ring ") && l.contains("ring-v1")));
    let show = bench(&["scenarios", "show", "ring"]);
    assert!(stdout(&show).contains("# sha256: ") && stdout(&show).contains("[road]"));
    let ok = bench(&["scenarios", "validate", "scenarios/ring.toml"]);
    assert!(ok.status.success(), "{}", stderr(&ok));
}

#[test]
fn bad_scenarios_fail_with_file_line_field_and_reason() {
    let dir = temp_dir("bad");
    let ring = std::fs::read_to_string("scenarios/ring.toml").unwrap();
    let cases = [
        (
            "lanes = 2",
            "lanes = 9",
            "field `road.lanes`: must be 1 to 4",
        ),
        ("v0_mps = 10.0", "v0_mps = 99.0", "field `task.v0_mps`"),
        (
            "radius_m = 50.0",
            "radius_m = 50.0\nradius_ft = 3",
            "unknown field `radius_ft`",
        ),
    ];
    for (k, (from, to, expect)) in cases.iter().enumerate() {
        let path = dir.join(format!("bad{k}.toml"));
        std::fs::write(&path, ring.replacen(from, to, 1)).unwrap();
        let p = path.to_str().unwrap();
        for args in [
            vec!["scenarios", "validate", p],
            vec!["sim", "--scenario", p, "--steps", "5"],
        ] {
            let out = bench(&args);
            assert!(!out.status.success(), "{args:?} succeeded");
            let err = stderr(&out);
            assert!(
                err.contains(&format!("{p}:")),
                "{args:?}: no file:line in {err}"
            );
            assert!(
                err.contains(expect),
                "{args:?}: expected `{expect}` in {err}"
            );
        }
    }
    let unknown = bench(&["sim", "--scenario", "no-such-road", "--steps", "5"]);
    assert!(!unknown.status.success());
    assert!(stderr(&unknown).contains("unknown scenario `no-such-road`"));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bad_flags_are_refused() {
    let out = bench(&["sim", "--steps", "ten"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("invalid value 'ten'"));
    let out = bench(&["sim", "--steps", "5", "--episodes", "2"]);
    assert!(
        !out.status.success(),
        "--steps and --episodes together must be refused"
    );
}

#[test]
fn perf_sim_json_has_the_contract_keys() {
    let v = json_line(&bench(&["perf", "sim", "--steps", "64", "--json"]));
    for key in [
        "env_steps_per_s_1",
        "env_steps_per_s_vec16",
        "physics_steps_per_s",
    ] {
        assert!(v[key].as_f64().is_some_and(|x| x > 0.0), "{key} in {v}");
    }
}

#[test]
fn doctor_finds_an_adapter() {
    let out = bench(&["doctor"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stdout(&out).contains("renderer:") && stdout(&out).contains("ok"));
}
