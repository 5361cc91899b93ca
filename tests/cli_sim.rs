//! End-to-end tests of the simulator side of the `bench` binary: `sim`, `scenarios`,
//! `perf sim`, `doctor`, and their errors.

mod common;
use common::{stderr, stdout};
use std::path::PathBuf;
use std::process::Output;

fn bench(args: &[&str]) -> Output {
    common::bench().args(args).output().expect("running bench")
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
        // Issue 17: a wrong type names its field, and an absurd episode length is refused.
        (
            "radius_m = 50.0",
            "radius_m = \"fifty\"",
            "field `road.radius_m`: invalid type",
        ),
        (
            "max_steps = 1000",
            "max_steps = 4000000000",
            "field `task.max_steps`: must be 1 to 100000",
        ),
        // Issue 14: a field of another road kind is refused with its line and field.
        (
            "lanes = 2",
            "lanes = 2\nstraight_m = 80.0",
            "field `road.straight_m`: `straight_m` does not apply to kind = \"ring\"",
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

/// Issue 17: `--scenario ring-v7` is refused, listing the versions there are, instead of
/// training on `ring-v1` under the name `ring-v7`; and one scenario under two names is one
/// scenario, refused when listed twice. Nothing is written either way.
#[test]
fn wrong_scenario_versions_and_one_scenario_twice_are_refused() {
    let dir = temp_dir("versions");
    let out = dir.join("run");
    let run = |scenario: &str| {
        bench(&[
            "run",
            "--algo",
            "slac",
            "--seeds",
            "1",
            "--preset",
            "smoke",
            "--steps",
            "5",
            "--scenario",
            scenario,
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let wrong = run("ring-v7");
    assert!(!wrong.status.success());
    let err = stderr(&wrong);
    assert!(
        err.contains("`ring-v7`")
            && err.contains("is `ring-v1`")
            && err.contains("versions available: ring-v1"),
        "{err}"
    );
    let twice = run("ring,ring-v1");
    assert!(!twice.status.success());
    let err = stderr(&twice);
    assert!(
        err.contains("`ring-v1` is the same scenario as `ring`"),
        "{err}"
    );
    assert!(!out.exists(), "a refused run wrote {}", out.display());
    std::fs::remove_dir_all(dir).ok();
}

/// Issue 17: a scenario's source prints as a clean path, and a name is found in
/// `./scenarios/` of the current directory before the shipped scenarios.
#[test]
fn scenarios_of_the_current_directory_come_first_and_sources_are_clean() {
    let dir = temp_dir("local");
    let in_dir = |args: &[&str]| {
        common::bench()
            .args(args)
            .current_dir(&dir)
            .output()
            .expect("running bench")
    };
    let shipped = in_dir(&["scenarios", "show", "ring"]);
    let source = stdout(&shipped)
        .lines()
        .next()
        .unwrap_or_default()
        .to_string();
    assert!(
        source.starts_with("# source: ")
            && source.ends_with("scenarios/ring.toml")
            && !source.contains(".."),
        "{source}"
    );
    let ring = std::fs::read_to_string("scenarios/ring.toml").unwrap();
    let local = dir.join("scenarios");
    std::fs::create_dir_all(&local).unwrap();
    let mine = ring.replacen("description = \"", "description = \"MY RING: ", 1);
    assert_ne!(mine, ring);
    std::fs::write(local.join("ring.toml"), &mine).unwrap();
    std::fs::write(
        local.join("my-road.toml"),
        ring.replacen("id = \"ring-v1\"", "id = \"my-road-v3\"", 1),
    )
    .unwrap();
    let show = in_dir(&["scenarios", "show", "ring"]);
    assert!(
        stdout(&show).starts_with("# source: scenarios/ring.toml\n"),
        "{}",
        stdout(&show)
    );
    assert!(stdout(&show).contains("MY RING: "));
    let list = stdout(&in_dir(&["scenarios", "list"]));
    assert!(
        list.lines()
            .any(|l| l.starts_with("my-road ") && l.contains("my-road-v3")),
        "{list}"
    );
    assert!(
        list.lines()
            .any(|l| l.starts_with("ring ") && l.contains("MY RING: ")),
        "{list}"
    );
    let sim = in_dir(&["sim", "--scenario", "my-road-v3", "--steps", "3", "--json"]);
    assert_eq!(json_line(&sim)["scenario"], "my-road-v3");
    std::fs::remove_dir_all(dir).ok();
}
