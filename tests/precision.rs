//! `precision = "auto"` (issue 31): resolved where the run is planned, said at its start,
//! recorded in run.toml beside what was asked, forced by `--set precision=...`, and kept
//! by a resume on a machine that would resolve it differently.

mod common;
use common::{bench, read, run_ok, short_ring, stderr};
use std::path::Path;

/// What `auto` should become on this machine, from its CPU flags.
fn auto_here() -> &'static str {
    let flags = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let native = flags
        .split_whitespace()
        .any(|w| w == "amx_bf16" || w == "avx512_bf16");
    if native {
        "bf16"
    } else {
        "fp32"
    }
}

/// (asked, resolved) of `label`'s config in `dir`'s run.toml.
fn recorded(dir: &Path, label: &str) -> (String, String) {
    let run: toml::Value = toml::from_str(&read(&dir.join("run.toml"))).unwrap();
    let cfg = &run["plan"]["agents"][label];
    let resolved = &cfg["precision_resolved"];
    assert!(
        !resolved["why"].as_str().unwrap().is_empty(),
        "{label}: no reason recorded"
    );
    (
        cfg["precision"].as_str().unwrap().to_string(),
        resolved["precision"].as_str().unwrap().to_string(),
    )
}

fn emit(out: &Path, sets: &[&str]) -> String {
    let mut cmd = bench();
    cmd.args([
        "run", "--algo", "lvm,slac", "--preset", "smoke", "--seeds", "1",
    ])
    .args(["--emit", "slurm", "--out"])
    .arg(out);
    for s in sets {
        cmd.args(["--set", s]);
    }
    stderr(&run_ok(&mut cmd))
}

#[test]
fn auto_is_the_default_said_once_and_recorded_with_its_resolution_and_fp32_forces_fp32() {
    let tmp = tempfile::tempdir().unwrap();
    let auto = tmp.path().join("auto");
    let log = emit(&auto, &[]);
    let line = format!("precision auto -> {}: ", auto_here());
    assert_eq!(
        log.matches(&line).count(),
        1,
        "no one `{line}` line:\n{log}"
    );
    for label in ["lvm", "slac"] {
        assert_eq!(
            recorded(&auto, label),
            ("auto".into(), auto_here().into()),
            "{label}"
        );
    }

    let fp32 = tmp.path().join("fp32");
    let log = emit(&fp32, &["precision=fp32"]);
    assert!(log.contains("precision fp32 -> fp32"), "{log}");
    for label in ["lvm", "slac"] {
        assert_eq!(recorded(&fp32, label), ("fp32".into(), "fp32".into()));
    }

    let shown = run_ok(bench().args(["config", "show", "--algo", "slac", "--preset", "smoke"]));
    let shown: toml::Value = toml::from_str(&String::from_utf8_lossy(&shown.stdout)).unwrap();
    let slac = &shown["agents"]["slac"];
    assert_eq!(slac["precision"].as_str(), Some("auto"));
    assert_eq!(
        slac["precision_resolved"]["precision"].as_str(),
        Some(auto_here())
    );
}

/// A run planned where `auto` meant one precision, resumed where it means the other: the job
/// trains at the recorded one, and the resume says so.
#[test]
fn a_resume_elsewhere_keeps_the_recorded_precision() {
    let tmp = tempfile::tempdir().unwrap();
    let ring = short_ring(tmp.path());
    let out = tmp.path().join("run");
    let args = |cmd: &mut std::process::Command| {
        cmd.args(["run", "--algo", "slac", "--preset", "smoke", "--seeds", "1"])
            .arg("--scenario")
            .arg(&ring)
            .args(["--set", "run.steps=200", "--out"])
            .arg(&out);
    };
    let mut emit = bench();
    args(&mut emit);
    run_ok(emit.args(["--emit", "slurm"]));
    // As if planned on a machine of the other kind.
    let other = if auto_here() == "bf16" {
        "fp32"
    } else {
        "bf16"
    };
    let path = out.join("run.toml");
    let text = read(&path).replace(
        &format!("precision = \"{}\"\nwhy", auto_here()),
        &format!("precision = \"{other}\"\nwhy"),
    );
    // The plan's digest goes with the edit (a run.toml written before it was recorded), or
    // the resume refuses the hand-edited plan.
    let text: String = text
        .lines()
        .filter(|l| !l.starts_with("plan_sha256"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&path, text).unwrap();
    assert_eq!(recorded(&out, "slac").1, other, "run.toml not edited");

    let mut resume = bench();
    args(&mut resume);
    let log = stderr(&run_ok(resume.arg("--resume")));
    assert!(
        log.contains(&format!("keeps {other}, as its run.toml records")),
        "the resume does not say it keeps {other}:\n{log}"
    );
    let built: toml::Value =
        toml::from_str(&read(&out.join("slac/seed-0/checkpoint/agent/config.toml"))).unwrap();
    assert_eq!(
        built["precision_resolved"]["precision"].as_str(),
        Some(other),
        "the job did not train at the recorded precision"
    );
    assert_eq!(
        recorded(&out, "slac").1,
        other,
        "the resume rewrote run.toml"
    );
}
