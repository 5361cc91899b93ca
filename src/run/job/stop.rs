//! A polite stop on SIGTERM for `bench run-job`: Slurm sends SIGTERM when it cancels,
//! preempts or requeues a task (and, with the array script's `--signal`, shortly before the
//! time limit), then SIGKILL after its `KillWait`. On the first SIGTERM the job finishes the
//! episode it is in, writes a checkpoint there and exits (see [`super`]); a checkpoint
//! at any episode boundary resumes exactly, so the results stay those of an uninterrupted
//! run. A second SIGTERM exits at once, relying on the last checkpoint, as SIGKILL does.
//!
//! `bench run`'s own workers do not install this: they stop with their parent.

use anyhow::{Context, Result};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

static REQUESTED: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// Exit status of the second SIGTERM: 128 + 15, what a shell reports for a SIGTERM death.
const SECOND_TERM_EXIT: i32 = 143;

pub fn install_sigterm_handler() -> Result<()> {
    let flag = REQUESTED.get_or_init(|| Arc::new(AtomicBool::new(false)));
    // Registered first, so it sees the flag as it was before this signal: exits only when
    // an earlier SIGTERM already set it.
    signal_hook::flag::register_conditional_shutdown(
        signal_hook::consts::SIGTERM,
        SECOND_TERM_EXIT,
        Arc::clone(flag),
    )
    .context("installing the SIGTERM handler")?;
    signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(flag))
        .context("installing the SIGTERM handler")?;
    Ok(())
}

/// Whether a SIGTERM has arrived (always false where no handler is installed).
pub fn requested() -> bool {
    REQUESTED.get().is_some_and(|f| f.load(Ordering::Relaxed))
}
