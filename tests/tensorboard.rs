//! TensorBoard event files (issue 34), read back with the `tensorboard` Python package (the
//! .venv's, pinned by scripts/setup-python) as TensorBoard itself reads them: after a run
//! killed twice after a checkpoint and resumed, every CSV value is in TensorBoard at its env
//! step, once, and nothing else is; as seen by a TensorBoard that watched the killed run and
//! reloaded after the resume, and by one started afresh. Also the report's curves, and
//! `run.tensorboard` as a setting.

mod common;
use common::{bench, fails_with, read, run_ok, short_ring, smoke_run, stdout};
use std::path::{Path, PathBuf};
use std::process::Command;

const JOB: &str = "lvm/seed-0";

/// Reads the events as TensorBoard does (its event accumulator, nothing sampled away) before
/// and after running the commands in argv[3] (JSON), and checks them against the CSVs.
const READ_BACK: &str = r#"
import csv, json, math, struct, subprocess, sys
try:
    from tensorboard.backend.event_processing import event_accumulator as ea
except ImportError as e:
    print(f"SKIP: the tensorboard package is not installed ({e})")
    sys.exit(3)
run, job, commands = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
GUIDE = {ea.SCALARS: 0, ea.IMAGES: 0}

def load(path):
    acc = ea.EventAccumulator(path, size_guidance=GUIDE)
    acc.Reload()
    return acc

def f32(x):
    return struct.unpack("f", struct.pack("f", x))[0]

def same(a, b):
    return a == b or (math.isnan(a) and math.isnan(b))

live = load(f"{run}/tb/{job}")
before = max(e.step for t in live.Tags()["scalars"] for e in live.Scalars(t))
for c in commands:
    subprocess.run(c, check=True, stdout=subprocess.DEVNULL)
live.Reload()
fresh = load(f"{run}/tb/{job}")

FILES = [("train.csv", "train", {"env_step"}), ("eval.csv", "eval", {"env_step"}),
         ("curve.csv", "episode", {"env_step", "wall_time_s", "episode", "terminated"})]
points = 0
for name, acc in [("live", live), ("fresh", fresh)]:
    expected = set()
    for file, group, skip in FILES:
        rows = list(csv.DictReader(open(f"{run}/{job}/{file}")))
        assert rows, file
        for col in rows[0]:
            if col in skip:
                continue
            want = [(int(r["env_step"]), f32(float(r[col]))) for r in rows if r[col] != ""]
            if not want:
                continue
            tag = f"{group}/{col}"
            expected.add(tag)
            got = [(e.step, e.value) for e in acc.Scalars(tag)]
            assert len(got) == len(want) and all(
                g[0] == w[0] and same(g[1], w[1]) for g, w in zip(got, want)
            ), f"{name}: {tag}: TensorBoard has {got}, {file} has {want}"
            points += len(got)
    extra = set(acc.Tags()["scalars"]) - expected
    assert not extra, f"{name}: tags without a CSV column: {extra}"
    evals = [int(r["env_step"]) for r in csv.DictReader(open(f"{run}/{job}/eval.csv"))]
    images = [e.step for e in acc.Images("eval/reconstruction")]
    assert images == evals, f"{name}: images at {images}, evaluations at {evals}"
    assert acc.Images("eval/reconstruction")[-1].width > 600

report = load(f"{run}/tb/{job.split('/')[0]}/report")
rows = list(csv.DictReader(open(f"{run}/{job}/eval.csv")))
for col in ["return_mean", "lateral_error_mean_m"]:
    got = [(e.step, e.value) for e in report.Scalars(f"eval/{col}")]
    want = [(int(r["env_step"]), f32(float(r[col]))) for r in rows]
    assert got == want, f"report eval/{col}: {got} against one seed's {want}"
    assert len(report.Scalars(f"eval/{col}/ci_low")) == len(want)
print(json.dumps({"before_max_step": before, "points": points}))
"#;

fn python() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python")
}

/// A command as the Python side runs it: program, then arguments.
fn argv(cmd: &Command) -> Vec<String> {
    std::iter::once(cmd.get_program())
        .chain(cmd.get_args())
        .map(|a| a.to_string_lossy().into_owned())
        .collect()
}

fn checkpoint_step(run: &Path) -> u64 {
    let harness: serde_json::Value =
        serde_json::from_str(&read(&run.join(JOB).join("checkpoint/harness.json"))).unwrap();
    harness["counters"]["env_step"]
        .as_u64()
        .expect("counters.env_step")
}

#[test]
fn a_killed_and_resumed_run_shows_every_csv_value_once_in_tensorboard() {
    if !python().is_file() {
        println!(
            "skipped: no {} (scripts/setup-python makes it)",
            python().display()
        );
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let run = tmp.path().join("run");
    // Each kill lands after a checkpoint, once rows (and their events) followed it.
    for (fault, resume) in [("csv-row:12", false), ("csv-row:6", true)] {
        let extra: &[&str] = if resume { &["--resume"] } else { &[] };
        let mut cmd = smoke_run("lvm", 1, 400, &scenario, &run, extra);
        cmd.env("BENCH_FAULT", format!("kill-at:{fault}"));
        fails_with(&mut cmd, &["killing the worker at `csv-row`"]);
    }
    let checkpoint = checkpoint_step(&run);
    let resume = smoke_run("lvm", 1, 400, &scenario, &run, &["--resume"]);
    let mut report = bench();
    report.arg("report").arg(&run);
    let commands = serde_json::to_string(&[argv(&resume), argv(&report)]).unwrap();
    let out = Command::new(python())
        .args(["-c", READ_BACK])
        .arg(&run)
        .arg(JOB)
        .arg(&commands)
        .env_remove("BENCH_FAULT")
        .output()
        .unwrap();
    let (text, err) = (stdout(&out), String::from_utf8_lossy(&out.stderr));
    if out.status.code() == Some(3) && text.starts_with("SKIP") {
        println!("skipped: {}", text.trim());
        return;
    }
    assert!(out.status.success(), "read-back failed:\n{text}\n{err}");
    let seen: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    // The killed run's events went past its checkpoint: the resume had some to drop.
    let before = seen["before_max_step"].as_u64().unwrap();
    assert!(before > checkpoint, "{before} <= {checkpoint}");
    assert!(seen["points"].as_u64().unwrap() > 100, "{seen}");
    println!("tensorboard: {seen}, checkpoint at {checkpoint}");
}

#[test]
fn run_tensorboard_is_a_shown_setting_that_is_on_by_default_and_refuses_non_booleans() {
    let show = |sets: &[&str]| {
        let mut c = bench();
        c.args(["config", "show", "--algo", "lvm", "--preset", "smoke"]);
        for s in sets {
            c.args(["--set", s]);
        }
        c
    };
    assert!(stdout(&run_ok(&mut show(&[]))).contains("tensorboard = true"));
    let off = stdout(&run_ok(&mut show(&["run.tensorboard=false"])));
    assert!(off.contains("tensorboard = false"), "{off}");
    fails_with(
        &mut show(&["run.tensorboard=sometimes"]),
        &["run.tensorboard"],
    );
}

#[test]
fn with_run_tensorboard_false_a_job_writes_no_events() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = short_ring(tmp.path());
    let run = tmp.path().join("off");
    let off = ["--set", "run.tensorboard=false"];
    run_ok(&mut smoke_run("lvm", 1, 120, &scenario, &run, &off));
    assert!(run.join(JOB).join("eval.csv").is_file());
    assert!(
        !run.join("tb").exists(),
        "a tb/ tree with run.tensorboard=false"
    );
    run_ok(bench().arg("report").arg(&run));
    assert!(!run.join("tb").exists(), "the report wrote a tb/ tree");
}
