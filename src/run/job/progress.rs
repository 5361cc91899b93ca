//! Progress of a job, sent by its worker process to the parent as one line on stdout per
//! report (`progress {json}`); the parent draws one indicatif bar per job from them.

use serde::{Deserialize, Serialize};
use std::io::Write;
use std::time::{Duration, Instant};

pub const PREFIX: &str = "progress ";

/// Set by `bench run-job`: no parent reads its stdout (a Slurm log does), so no reports.
static SILENT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

pub fn silence() {
    SILENT.store(true, std::sync::atomic::Ordering::Relaxed);
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Report {
    pub env_step: u64,
    pub total_steps: u64,
    pub episodes: u64,
    pub episodes_per_s: f64,
    pub last_return: Option<f64>,
    /// What the job is doing now (prefill, pretrain, train, eval, checkpoint, done).
    pub phase: String,
    /// Seconds still to go, from the job's own measured costs (`estimate::Costs::measured`);
    /// absent until it has made updates.
    #[serde(default)]
    pub eta_s: Option<f64>,
    /// Seconds this job has run so far, across resumes.
    #[serde(default)]
    pub elapsed_s: f64,
}

impl Report {
    pub fn parse(line: &str) -> Option<Report> {
        serde_json::from_str(line.strip_prefix(PREFIX)?).ok()
    }
}

/// Worker side: throttled so that reporting costs nothing measurable.
pub struct Reporter {
    last: Option<Instant>,
    started: Instant,
    episodes_at_start: u64,
}

impl Reporter {
    const EVERY: Duration = Duration::from_millis(200);

    pub fn new(episodes_at_start: u64) -> Reporter {
        Reporter {
            last: None,
            started: Instant::now(),
            episodes_at_start,
        }
    }

    /// Sends `r` unless the last report was under 200 ms ago (`force` sends anyway).
    pub fn send(&mut self, mut r: Report, force: bool) {
        if SILENT.load(std::sync::atomic::Ordering::Relaxed) {
            return;
        }
        if !force && self.last.is_some_and(|t| t.elapsed() < Self::EVERY) {
            return;
        }
        self.last = Some(Instant::now());
        let secs = self.started.elapsed().as_secs_f64().max(1e-9);
        r.episodes_per_s = r.episodes.saturating_sub(self.episodes_at_start) as f64 / secs;
        if let Ok(json) = serde_json::to_string(&r) {
            let mut out = std::io::stdout().lock();
            // A closed pipe (parent gone) must not kill the training: ignore write errors.
            let _ = writeln!(out, "{PREFIX}{json}");
            let _ = out.flush();
        }
    }
}
