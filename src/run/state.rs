//! The harness's part of a checkpoint, and how checkpoints are written and found.
//!
//! Checkpoints are taken at an episode boundary (the first episode end after each multiple
//! of `checkpoint_every` env steps). There the env holds nothing worth saving: the next
//! episode starts from `reset(seed)` with a seed that is a function of the episode counter,
//! the prefill policy is re-seeded per episode, and the agents reset their recurrent state
//! on `is_first`. So env state = the episode counter, and an exact resume needs only the
//! agent's own checkpoint (weights, optimisers, RNGs, replay) plus the counters below.
//!
//! Layout: `checkpoint/agent/` (what `Agent::save` writes) and `checkpoint/harness.json`
//! (written last). A new checkpoint is built in `checkpoint.tmp/`, then the old one is moved
//! to `checkpoint.old/`, the new one renamed into place and the old one deleted: at every
//! instant one complete checkpoint exists under one of the two names.

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Where the schedule stands. Everything here is a pure function of the run so far, except
/// `wall_time_s` and `time` (only logged).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    /// Env steps taken in training (action repeats counted).
    pub env_step: u64,
    /// Finished training episodes; the next one is episode `episode`.
    pub episode: u64,
    /// Gradient updates so far (pretraining included).
    pub updates: u64,
    pub pretrained: bool,
    pub next_train_at: u64,
    pub next_eval_at: u64,
    pub next_checkpoint_at: u64,
    pub next_log_at: u64,
    /// Metrics of the updates since the last `train.csv` row.
    pub pending: PendingMetrics,
    pub finished: bool,
}

/// Update-weighted sums of `agents::Metrics` values since the last row.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PendingMetrics {
    pub updates: u64,
    pub sums: [Option<f64>; 9],
}

impl PendingMetrics {
    pub fn add(&mut self, m: &agents::Metrics) {
        let n = m.updates as f64;
        for (sum, v) in self.sums.iter_mut().zip(m.values()) {
            if let Some(v) = v {
                *sum = Some(sum.unwrap_or(0.0) + v * n);
            }
        }
        self.updates += m.updates as u64;
    }

    /// Means per column; empty where no update produced the value.
    pub fn means(&self) -> [Option<f64>; 9] {
        self.sums.map(|s| s.map(|s| s / self.updates.max(1) as f64))
    }
}

/// Bytes of each CSV at the checkpoint; resume cuts the files back to these lengths.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CsvLengths {
    pub curve: u64,
    pub eval: u64,
    pub train: u64,
}

/// Seconds spent per kind of work, summed over the job's lifetime (across resumes).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeSplit {
    /// `reset` + `step`: physics and rendering.
    pub env_s: f64,
    /// `Agent::act`.
    pub act_s: f64,
    /// `Agent::observe` (replay inserts).
    pub observe_s: f64,
    /// `Agent::train` and `train_model`.
    pub update_s: f64,
    /// Writing checkpoints.
    pub checkpoint_s: f64,
    /// Everything, wall clock.
    pub total_s: f64,
}

impl TimeSplit {
    /// Time that is neither env nor agent work: the harness's own cost (checkpoints included).
    pub fn harness_s(&self) -> f64 {
        self.total_s - self.env_s - self.act_s - self.observe_s - self.update_s
    }

    pub fn summary(&self) -> String {
        let pct = |x: f64| 100.0 * x / self.total_s.max(1e-9);
        format!(
            "time split: total {:.2} s = env {:.2} s ({:.1}%) + act {:.2} s ({:.1}%) + observe \
             {:.2} s ({:.1}%) + updates {:.2} s ({:.1}%) + harness {:.3} s ({:.2}%, of which \
             checkpoints {:.3} s)",
            self.total_s,
            self.env_s,
            pct(self.env_s),
            self.act_s,
            pct(self.act_s),
            self.observe_s,
            pct(self.observe_s),
            self.update_s,
            pct(self.update_s),
            self.harness_s(),
            pct(self.harness_s()),
            self.checkpoint_s,
        )
    }
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct HarnessState {
    pub counters: Counters,
    pub csv: CsvLengths,
    /// Wall-clock seconds of training so far, across resumes (the `wall_time_s` origin).
    pub wall_time_s: f64,
    pub time: TimeSplit,
}

const HARNESS_FILE: &str = "harness.json";
const AGENT_DIR: &str = "agent";

/// The newest complete checkpoint of a job folder, if any.
pub fn find(job_dir: &Path) -> Option<PathBuf> {
    ["checkpoint", "checkpoint.old"]
        .iter()
        .map(|n| job_dir.join(n))
        .find(|d| d.join(HARNESS_FILE).is_file())
}

pub fn agent_dir(checkpoint: &Path) -> PathBuf {
    checkpoint.join(AGENT_DIR)
}

pub fn read(checkpoint: &Path) -> Result<HarnessState> {
    let path = checkpoint.join(HARNESS_FILE);
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// Writes a complete checkpoint atomically (see the module comment).
pub fn write(job_dir: &Path, agent: &dyn agents::Agent, state: &HarnessState) -> Result<()> {
    let tmp = job_dir.join("checkpoint.tmp");
    let live = job_dir.join("checkpoint");
    let old = job_dir.join("checkpoint.old");
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).with_context(|| format!("removing {}", tmp.display()))?;
    }
    std::fs::create_dir_all(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    agent
        .save(&agent_dir(&tmp))
        .with_context(|| format!("saving the agent into {}", tmp.display()))?;
    let text = serde_json::to_string_pretty(state)?;
    std::fs::write(tmp.join(HARNESS_FILE), text)
        .with_context(|| format!("writing {}", tmp.join(HARNESS_FILE).display()))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).with_context(|| format!("removing {}", old.display()))?;
    }
    if live.exists() {
        std::fs::rename(&live, &old).with_context(|| format!("moving {}", live.display()))?;
    }
    std::fs::rename(&tmp, &live).with_context(|| format!("renaming into {}", live.display()))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).with_context(|| format!("removing {}", old.display()))?;
    }
    Ok(())
}
