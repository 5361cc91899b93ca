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

#[allow(dead_code)] // not every test binary that includes this module calls it
pub fn bench() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_bench"));
    c.stdin(Stdio::null());
    c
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

/// The shipped ring with 60-step episodes, written into `dir`.
#[allow(dead_code)] // not every test binary that includes this module calls it
pub fn short_ring(dir: &Path) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/ring.toml")).unwrap();
    let mut found = false;
    let short: Vec<String> = text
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
    let path = dir.join("ring-short.toml");
    std::fs::write(&path, short.join("\n")).unwrap();
    path
}
