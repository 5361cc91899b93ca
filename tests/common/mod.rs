//! Helpers shared by the end-to-end test binaries.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

pub fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A CSV's text without the wall-clock column, for comparing runs.
pub fn without_wall_clock(text: &str) -> String {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| header[i] != "wall_time_s")
        .collect();
    std::iter::once(header.join(","))
        .chain(lines.map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| f[i]).collect::<Vec<_>>().join(",")
        }))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The CSVs of each of `jobs` (folders relative to the runs) are the same in runs `a` and
/// `b`, wall-clock columns aside, and hold rows; a difference is shown at its first line.
#[allow(dead_code)] // not every test binary that includes this module calls it
pub fn assert_same_csvs(a: &Path, b: &Path, jobs: &[&str]) {
    for job in jobs {
        for csv in ["curve.csv", "eval.csv", "train.csv"] {
            let x = without_wall_clock(&read(&a.join(job).join(csv)));
            let y = without_wall_clock(&read(&b.join(job).join(csv)));
            assert!(x.lines().count() > 1, "{job}/{csv} has no rows");
            if x != y {
                let first = x
                    .lines()
                    .zip(y.lines())
                    .position(|(l, r)| l != r)
                    .unwrap_or(x.lines().count().min(y.lines().count()));
                panic!(
                    "{job}/{csv} differs between {} and {} from line {}:\n  {}\n  {}",
                    a.display(),
                    b.display(),
                    first + 1,
                    x.lines().nth(first).unwrap_or("<end>"),
                    y.lines().nth(first).unwrap_or("<end>"),
                );
            }
        }
    }
}

/// The binary under test, with no stdin and none of the environment variables that change
/// what it does (fault injection, the render adapter) inherited from the caller's shell.
#[allow(dead_code)] // not every test binary that includes this module calls it
pub fn bench() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_bench"));
    c.stdin(Stdio::null())
        .env_remove("BENCH_FAULT")
        .env_remove("BENCH_RENDER_ADAPTER");
    c
}

#[allow(dead_code)] // not every test binary that includes this module calls it
pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[allow(dead_code)] // not every test binary that includes this module calls it
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[allow(dead_code)] // not every test binary that includes this module calls it
pub fn run_ok(cmd: &mut Command) -> Output {
    let out = cmd.output().expect("bench starts");
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs `cmd`, which must fail with a clear error, not a panic, and with every one of
/// `needles` in its stderr; returns stderr.
#[allow(dead_code)] // not every test binary that includes this module calls it
pub fn fails_with(cmd: &mut Command, needles: &[&str]) -> String {
    let out = cmd.output().expect("bench starts");
    let err = stderr(&out);
    assert!(!out.status.success(), "{cmd:?} succeeded:\n{err}");
    assert_ne!(out.status.code(), Some(101), "{cmd:?} panicked:\n{err}");
    assert!(!err.contains("panicked"), "{cmd:?} panicked:\n{err}");
    for n in needles {
        assert!(err.contains(n), "{cmd:?}: stderr lacks `{n}`:\n{err}");
    }
    err
}

/// The shipped ring with 60-step episodes, written into `dir`.
#[allow(dead_code)] // not every test binary that includes this module calls it
pub fn short_ring(dir: &Path) -> PathBuf {
    short_ring_with(dir, "ring-short.toml", "")
}

/// The shipped ring with 60-step episodes and the TOML `extra` appended, written into
/// `dir/name`.
#[allow(dead_code)] // not every test binary that includes this module calls it
pub fn short_ring_with(dir: &Path, name: &str, extra: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = read(&root.join("scenarios/ring.toml"));
    let mut found = false;
    let mut short: Vec<String> = text
        .lines()
        .map(|l| {
            if l.trim_start().starts_with("max_steps") {
                found = true;
                "max_steps = 60".to_string()
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(found, "scenarios/ring.toml has no max_steps line");
    if !extra.is_empty() {
        short.push(extra.to_string());
    }
    let path = dir.join(name);
    std::fs::write(&path, short.join("\n") + "\n").unwrap();
    path
}

/// `bench run --preset smoke` of `algos` × `seeds`, `steps` env steps per job, on `scenario`
/// into `out`, evaluating and checkpointing every 100 steps, then the flags `extra` (a later
/// `--set` of the same key wins): every test's smoke run.
#[allow(dead_code)] // not every test binary that includes this module calls it
pub fn smoke_run(
    algos: &str,
    seeds: u32,
    steps: u32,
    scenario: &Path,
    out: &Path,
    extra: &[&str],
) -> Command {
    let mut c = bench();
    c.args(["run", "--preset", "smoke", "--algo", algos])
        .args(["--seeds", &seeds.to_string(), "--steps", &steps.to_string()])
        .arg("--scenario")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .args([
            "--set",
            "run.eval_every=100",
            "--set",
            "run.checkpoint_every=100",
        ])
        .args(extra);
    c
}
