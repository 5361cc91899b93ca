//! Test-only fault injection: `BENCH_FAULT=kill-at:POINT:N` makes a worker abort (no unwinding,
//! no destructors, like SIGKILL) the N-th time (from 1) it reaches the named point, so that
//! tests can kill a run deterministically *inside* a checkpoint write or a CSV append.
//! `BENCH_FAULT=hold-at:POINT:N:FILE` instead makes it wait there until FILE exists, so that a
//! test can act on a job that is certainly still running, however fast the machine. Unset,
//! every point is a single cached comparison.
//!
//! Points: `update` (after a round of agent updates, before its result is recorded),
//! `round-update` (after each update inside a round), `checkpoint-agent`
//! (agent saved into `checkpoint.tmp`, no `harness.json` yet), `checkpoint-manifest` (half of
//! the manifest written), `checkpoint-swap` (the live checkpoint moved to `checkpoint.old`, the
//! new one not yet in place), `csv-row` (half of a CSV row written).

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;
use std::time::Duration;

pub const VAR: &str = "BENCH_FAULT";
pub const POINTS: [&str; 6] = [
    "update",
    "round-update",
    "checkpoint-agent",
    "checkpoint-manifest",
    "checkpoint-swap",
    "csv-row",
];

enum Action {
    Kill,
    /// Wait until this file exists.
    Hold(PathBuf),
}

struct Fault {
    action: Action,
    point: String,
    at: u64,
    seen: AtomicU64,
}

fn configured() -> Option<&'static Fault> {
    static FAULT: OnceLock<Option<Fault>> = OnceLock::new();
    FAULT
        .get_or_init(|| {
            let spec = std::env::var(VAR).ok()?;
            match parse(&spec) {
                Ok(f) => Some(f),
                Err(e) => {
                    // A typo must not silently disable the fault a test relies on.
                    eprintln!("error: {VAR}={spec}: {e}");
                    std::process::exit(2);
                }
            }
        })
        .as_ref()
}

fn parse(spec: &str) -> Result<Fault, String> {
    const FORMS: &str = "expected kill-at:POINT:N or hold-at:POINT:N:FILE";
    // FILE is the last field and may itself hold colons.
    let mut parts = spec.splitn(4, ':');
    let (Some(kind), Some(point), Some(n), file) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Err(FORMS.into());
    };
    let action = match (kind, file) {
        ("kill-at", None) => Action::Kill,
        ("hold-at", Some(file)) if !file.is_empty() => Action::Hold(file.into()),
        _ => return Err(FORMS.into()),
    };
    if !POINTS.contains(&point) {
        return Err(format!(
            "unknown point `{point}`; points: {}",
            POINTS.join(", ")
        ));
    }
    let at = n
        .parse::<u64>()
        .ok()
        .filter(|&n| n >= 1)
        .ok_or_else(|| format!("N must be an integer >= 1, got `{n}`"))?;
    Ok(Fault {
        action,
        point: point.into(),
        at,
        seen: AtomicU64::new(0),
    })
}

/// Whether the process should die now at `point` (counts the visit). A hold that is due
/// waits here and then answers false.
pub fn due(point: &str) -> bool {
    let Some(f) = configured() else {
        return false;
    };
    if f.point != point || f.seen.fetch_add(1, Ordering::Relaxed) + 1 != f.at {
        return false;
    }
    match &f.action {
        Action::Kill => true,
        Action::Hold(file) => {
            eprintln!(
                "{VAR}: holding at `{point}` until {} exists",
                file.display()
            );
            while !file.exists() {
                std::thread::sleep(Duration::from_millis(20));
            }
            false
        }
    }
}

/// Dies like a killed process: no unwinding, no flushing, no cleanup.
pub fn die(point: &str) -> ! {
    eprintln!("{VAR}: killing the worker at `{point}`");
    std::process::abort()
}

/// Dies here if the fault names `point` and this is its N-th visit.
pub fn point(point: &str) {
    if due(point) {
        die(point);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_only_well_formed_specs() {
        assert_eq!(parse("kill-at:update:3").unwrap().at, 3);
        let hold = parse("hold-at:update:2:/tmp/a:b").unwrap();
        assert!(matches!(&hold.action, Action::Hold(f) if f == &PathBuf::from("/tmp/a:b")));
        for bad in [
            "kill-at:update",
            "kill-at:update:1:/tmp/x",
            "hold-at:update:1",
            "hold-at:update:1:",
            "kill-at:update:0",
            "kill-at:nowhere:1",
            "kill:update:1",
            "kill-at:update:1:2",
        ] {
            assert!(parse(bad).is_err(), "{bad}");
        }
    }
}
