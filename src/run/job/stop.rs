//! A polite stop on SIGTERM or SIGINT. Slurm sends SIGTERM when it cancels, preempts or
//! requeues a task (and, with the array script's `--signal`, shortly before the time limit),
//! then SIGKILL after its `KillWait`; Ctrl-C sends SIGINT to `bench run` and its workers
//! alike (one process group). On the first of either the job stops at its next update
//! boundary (in a training round or the pretraining) or episode boundary, whichever comes
//! first, writes a checkpoint there, says so and exits non-zero (see [`super`]); such a
//! checkpoint resumes exactly, in the middle of an episode too (`super::super::state`), so the
//! results stay those of an uninterrupted run. A second signal exits at once, relying on the
//! last checkpoint, as SIGKILL does.
//!
//! `bench run-job` and `bench run`'s workers install it; so does `bench run` itself, which
//! then starts no further job, passes the request on to its workers (a `kill PID` reaches
//! `bench run` alone, not its process group) and waits for their checkpoints. A request passed
//! on is a first request, never a second signal: after Ctrl-C a worker has it twice.

use anyhow::{Context, Result};
use signal_hook::consts::{SIGINT, SIGTERM};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

static REQUESTED: OnceLock<Arc<AtomicBool>> = OnceLock::new();
/// The signal that asked for the stop (the latest one).
static SIGNAL: OnceLock<Arc<AtomicUsize>> = OnceLock::new();

/// A job's error when it stopped on request after writing a checkpoint: not a failure, and
/// `bench run` says so (a worker exits with [`STOPPED_EXIT`] for it).
#[derive(Debug)]
pub struct StoppedWithCheckpoint(pub String);

impl std::fmt::Display for StoppedWithCheckpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for StoppedWithCheckpoint {}

/// A worker's exit status when its job stopped with a checkpoint; other errors exit 1.
pub const STOPPED_EXIT: i32 = 4;

/// Whether `err` is a stop with a checkpoint.
pub fn is_stop(err: &anyhow::Error) -> bool {
    err.downcast_ref::<StoppedWithCheckpoint>().is_some()
}

/// Exit status of a second signal: 128 + its number, what a shell reports for that death.
fn second_signal_exit(signal: i32) -> i32 {
    128 + signal
}

pub fn install_stop_handlers() -> Result<()> {
    let flag = REQUESTED.get_or_init(|| Arc::new(AtomicBool::new(false)));
    let which = SIGNAL.get_or_init(|| Arc::new(AtomicUsize::new(0)));
    for signal in [SIGTERM, SIGINT] {
        // Registered first, so it sees the flag as it was before this signal: exits only
        // when an earlier SIGTERM or SIGINT already set it.
        signal_hook::flag::register_conditional_shutdown(
            signal,
            second_signal_exit(signal),
            Arc::clone(flag),
        )
        .context("installing the stop handlers")?;
        signal_hook::flag::register_usize(signal, Arc::clone(which), signal as usize)
            .context("installing the stop handlers")?;
        signal_hook::flag::register(signal, Arc::clone(flag))
            .context("installing the stop handlers")?;
    }
    Ok(())
}

/// Whether a SIGTERM or SIGINT has arrived (always false where no handler is installed).
pub fn requested() -> bool {
    REQUESTED.get().is_some_and(|f| f.load(Ordering::Relaxed))
}

/// The name of the signal that asked for the stop, for messages.
pub fn signal_name() -> &'static str {
    match SIGNAL.get().map(|s| s.load(Ordering::Relaxed) as i32) {
        Some(SIGINT) => "SIGINT",
        _ => "SIGTERM",
    }
}

/// The line `bench run` writes to a worker's stdin to pass its stop on ([`pass_on_line`]).
const PASSED_ON: &str = "stop";

/// What a worker reads from `bench run` when a stop reaches `bench run` (the signal's
/// number after the word).
pub fn pass_on_line() -> String {
    let signal = SIGNAL
        .get()
        .map_or(SIGTERM as usize, |s| s.load(Ordering::Relaxed));
    format!("{PASSED_ON} {signal}\n")
}

/// In a worker: `line` from `bench run`; a passed-on stop asks for a stop as the signal would
/// have, the first time (later ones, and a signal that came first, change nothing).
pub fn take_passed_on(line: &str) {
    let Some(signal) = passed_on_signal(line) else {
        return;
    };
    let flag = REQUESTED.get_or_init(|| Arc::new(AtomicBool::new(false)));
    let which = SIGNAL.get_or_init(|| Arc::new(AtomicUsize::new(0)));
    if !flag.load(Ordering::Relaxed) {
        which.store(signal, Ordering::Relaxed);
        flag.store(true, Ordering::Relaxed);
    }
}

/// The signal number of a passed-on stop line, or None for any other line.
fn passed_on_signal(line: &str) -> Option<usize> {
    line.trim()
        .strip_prefix(PASSED_ON)?
        .trim()
        .parse::<usize>()
        .ok()
        .filter(|&n| n == SIGINT as usize || n == SIGTERM as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_passed_on_stop_line_names_its_signal() {
        assert_eq!(
            passed_on_signal(&format!("{PASSED_ON} {SIGINT}\n")),
            Some(SIGINT as usize)
        );
        assert_eq!(
            passed_on_signal(&format!("{PASSED_ON} {SIGTERM}")),
            Some(SIGTERM as usize)
        );
        for other in ["", "stop", "stop 9", "stopped 15", "progress {}"] {
            assert_eq!(passed_on_signal(other), None, "{other:?}");
        }
    }
}
