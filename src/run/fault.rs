//! Test-only fault injection: `BENCH_FAULT=kill-at:POINT:N` makes a worker abort (no unwinding,
//! no destructors, like SIGKILL) the N-th time (from 1) it reaches the named point, so that
//! tests can kill a run deterministically *inside* a checkpoint write or a CSV append. Unset,
//! every point is a single cached comparison.
//!
//! Points: `update` (after an agent update, before its result is recorded), `checkpoint-agent`
//! (agent saved into `checkpoint.tmp`, no `harness.json` yet), `checkpoint-manifest` (half of
//! the manifest written), `checkpoint-swap` (the live checkpoint moved to `checkpoint.old`, the
//! new one not yet in place), `csv-row` (half of a CSV row written).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

pub const VAR: &str = "BENCH_FAULT";
pub const POINTS: [&str; 5] = [
    "update",
    "checkpoint-agent",
    "checkpoint-manifest",
    "checkpoint-swap",
    "csv-row",
];

struct Fault {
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
    let mut parts = spec.split(':');
    let (Some("kill-at"), Some(point), Some(n), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Err("expected kill-at:POINT:N".into());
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
        point: point.into(),
        at,
        seen: AtomicU64::new(0),
    })
}

/// Whether the process should die now at `point` (counts the visit).
pub fn due(point: &str) -> bool {
    configured()
        .is_some_and(|f| f.point == point && f.seen.fetch_add(1, Ordering::Relaxed) + 1 == f.at)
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
        for bad in [
            "kill-at:update",
            "kill-at:update:0",
            "kill-at:nowhere:1",
            "kill:update:1",
            "kill-at:update:1:2",
        ] {
            assert!(parse(bad).is_err(), "{bad}");
        }
    }
}
