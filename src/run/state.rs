//! The harness's part of a checkpoint, and how checkpoints are written and found.
//!
//! Checkpoints are taken at an episode boundary (the first episode end after each multiple
//! of `checkpoint_every` env steps). There the env holds nothing worth saving: the next
//! episode starts from `reset(seed)` with a seed that is a function of the episode counter,
//! the prefill policy is re-seeded per episode, and the agents reset their recurrent state
//! on `is_first`. So env state = the episode counter, and an exact resume needs only the
//! agent's own checkpoint (weights, optimisers, RNGs, replay) plus the counters below.
//!
//! A stop (SIGTERM, SIGINT) ends a job at its next update boundary instead, which is most
//! often in the middle of an episode and of a training round (or of the pretraining): then
//! [`RoundSoFar`] holds the round's remaining updates and [`MidEpisode`] what puts the
//! episode back (its actions so far, replayed from `reset(seed)`: the env is deterministic),
//! and the agent's checkpoint holds its acting filter state; the job goes on from there as if
//! it had never stopped.
//!
//! Layout: `checkpoint/agent/` (what `Agent::save` writes), `checkpoint/harness.json` and
//! `checkpoint/manifest.json` (written last: size and CRC-32 of every other file; a
//! checkpoint that does not match its manifest is damaged and never loaded). A new checkpoint is built in `checkpoint.tmp/`, then the old one is moved
//! to `checkpoint.old/`, the new one renamed into place and the old one deleted: at every
//! instant one complete checkpoint exists under one of the two names.

use anyhow::{bail, Context, Result};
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
    /// Updates dropped for a NaN or ±inf under `run.on_nonfinite = "skip"`.
    #[serde(default)]
    pub skipped_updates: u64,
    pub finished: bool,
    /// Set in a checkpoint taken at a stop inside a round of updates: a training round
    /// (then `mid_episode` is set too) or the pretraining (`pretrained` is still false).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub round: Option<RoundSoFar>,
    /// Set in a checkpoint taken in the middle of an episode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mid_episode: Option<MidEpisode>,
}

/// A round of updates that a stop cut short.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RoundSoFar {
    /// Updates still to make.
    pub left: u64,
    /// The running means of the round's updates so far and their count
    /// ([`agents::Metrics`]), so that the round's means come out as an unbroken round's.
    pub updates: u64,
    pub means: [Option<f64>; agents::metrics::COUNT],
}

impl RoundSoFar {
    pub fn new(left: u64, so_far: &agents::Metrics) -> RoundSoFar {
        RoundSoFar {
            left,
            updates: so_far.updates as u64,
            means: so_far.values(),
        }
    }

    /// The round's metrics so far, as the updates loop folds them.
    pub fn metrics(&self) -> agents::Metrics {
        agents::Metrics::from_values(self.updates as usize, self.means)
    }
}

/// Where a stop left the episode it ended in: enough to put the env back by replaying the
/// episode's decisions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MidEpisode {
    /// `env_step` when the episode started.
    pub start_env_step: u64,
    /// The physical action (accel, steer) of every decision so far, in order.
    pub actions: Vec<[f64; 2]>,
    /// CRC-32 of the observation the next decision acts on (image bytes, then the state's
    /// little-endian bytes): the replay must arrive at the same one.
    pub obs_crc32: u32,
}

/// The CRC-32 that [`MidEpisode::obs_crc32`] holds.
pub fn observation_crc32(obs: &agents::Observation) -> u32 {
    let mut hasher = crc32fast::Hasher::new();
    hasher.update(&obs.image);
    for x in &obs.state {
        hasher.update(&x.to_le_bytes());
    }
    hasher.finalize()
}

/// Update-weighted sums of `agents::Metrics` values since the last row.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PendingMetrics {
    pub updates: u64,
    pub sums: [Option<f64>; agents::metrics::COUNT],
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
    pub fn means(&self) -> [Option<f64>; agents::metrics::COUNT] {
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
    /// Building the scenario's world (road, buildings, colliders, render mesh), once per
    /// process start; absent from checkpoints written before it was counted.
    #[serde(default)]
    pub build_s: f64,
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
    /// Time that is neither building, env nor agent work: the harness's own cost (checkpoints
    /// included).
    pub fn harness_s(&self) -> f64 {
        self.total_s - self.build_s - self.env_s - self.act_s - self.observe_s - self.update_s
    }

    /// Counts `secs` of scenario building, which happens before the job's clock starts.
    pub fn add_build(&mut self, secs: f64) {
        self.build_s += secs;
        self.total_s += secs;
    }

    pub fn summary(&self) -> String {
        let pct = |x: f64| 100.0 * x / self.total_s.max(1e-9);
        format!(
            "time split: total {:.2} s = build {:.2} s ({:.1}%) + env {:.2} s ({:.1}%) + act {:.2} \
             s ({:.1}%) + observe {:.2} s ({:.1}%) + updates {:.2} s ({:.1}%) + harness {:.3} s \
             ({:.2}%, of which checkpoints {:.3} s)",
            self.total_s,
            self.build_s,
            pct(self.build_s),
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
/// Sizes and CRC-32s of every other file of the checkpoint, written last: a checkpoint whose
/// files do not match it (torn by a kill, truncated, bit-flipped) is never loaded.
const MANIFEST_FILE: &str = "manifest.json";
/// Checkpoint folders of a job, newest first.
const SLOTS: [&str; 2] = ["checkpoint", "checkpoint.old"];
/// Left in the job folder (beside, not inside, the checkpoints) once the job has written a
/// checkpoint: a job folder with it and no checkpoint lost its checkpoint after making
/// progress, and `--resume` refuses to restart it from scratch over its results.
pub const MADE_FILE: &str = "checkpoint.made";

/// Written once a job's final checkpoint is in place, beside the checkpoints: a job folder
/// with it finished, whatever becomes of its checkpoint (deleting `checkpoint/` and
/// `checkpoint.made` must not make `--resume` rerun a finished job from scratch).
pub const DONE_FILE: &str = "job.done";

/// Marks the job in `job_dir` finished ([`DONE_FILE`]); its final checkpoint is written.
pub fn mark_done(job_dir: &Path, env_steps: u64) -> Result<()> {
    crate::io::write_text_atomically(
        &job_dir.join(DONE_FILE),
        &format!(
            "This job finished at env step {env_steps}. Its results are final; `bench run ... \
             --resume --restart JOB` reruns it from scratch.\n"
        ),
    )
}

/// Whether the job in `job_dir` was marked finished ([`mark_done`]).
pub fn marked_done(job_dir: &Path) -> bool {
    job_dir.join(DONE_FILE).is_file()
}

/// Whether the job in `job_dir` has ever written a checkpoint (one present, or the marker).
pub fn made_progress(job_dir: &Path) -> bool {
    job_dir.join(MADE_FILE).is_file() || SLOTS.iter().any(|s| job_dir.join(s).exists())
}

#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct Manifest {
    /// Paths relative to the checkpoint folder, sorted.
    files: Vec<ManifestEntry>,
}

#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct ManifestEntry {
    path: String,
    bytes: u64,
    crc32: u32,
}

/// The newest checkpoint of a job folder that passes [`verify`], if any. A damaged newest
/// checkpoint is skipped with a warning when an intact older one exists; when every
/// checkpoint present is damaged it is an error (never a silent restart from scratch).
/// `checkpoint.tmp` (an unfinished write) is never used.
pub fn find(job_dir: &Path) -> Result<Option<PathBuf>> {
    let mut damaged = Vec::new();
    for slot in SLOTS {
        let dir = job_dir.join(slot);
        if !dir.exists() {
            continue;
        }
        match verify(&dir) {
            Ok(()) => {
                for (d, why) in &damaged {
                    log::warn!("{}: damaged ({why}); using {} instead", d, dir.display());
                }
                return Ok(Some(dir));
            }
            Err(e) => damaged.push((dir.display().to_string(), format!("{e:#}"))),
        }
    }
    if damaged.is_empty() {
        return Ok(None);
    }
    let list: Vec<String> = damaged
        .iter()
        .map(|(d, why)| format!("{d}: {why}"))
        .collect();
    bail!(
        "no intact checkpoint in {}: {}; delete the job folder to rerun the job from scratch",
        job_dir.display(),
        list.join("; ")
    )
}

/// Checks a checkpoint folder against its manifest: every listed file present with its size
/// and CRC-32, and no file left out. Errors name the file and what is wrong.
pub fn verify(checkpoint: &Path) -> Result<()> {
    let path = checkpoint.join(MANIFEST_FILE);
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "reading {} (missing: the checkpoint is incomplete)",
            path.display()
        )
    })?;
    let manifest: Manifest = serde_json::from_str(&text)
        .with_context(|| format!("parsing {} (torn or edited)", path.display()))?;
    let on_disk = files_of(checkpoint)?;
    let listed: Vec<&str> = manifest.files.iter().map(|e| e.path.as_str()).collect();
    if let Some(extra) = on_disk.iter().find(|f| !listed.contains(&f.as_str())) {
        bail!(
            "{}: not in {MANIFEST_FILE}",
            checkpoint.join(extra).display()
        );
    }
    for e in &manifest.files {
        let file = checkpoint.join(&e.path);
        if !file.is_file() {
            bail!("{}: missing (listed in {MANIFEST_FILE})", file.display());
        }
        let (bytes, crc32) = digest(&file)?;
        if bytes != e.bytes {
            bail!(
                "{}: {bytes} bytes, {MANIFEST_FILE} says {} (truncated or replaced)",
                file.display(),
                e.bytes
            );
        }
        if crc32 != e.crc32 {
            bail!(
                "{}: CRC-32 {crc32:08x}, {MANIFEST_FILE} says {:08x} (corrupted)",
                file.display(),
                e.crc32
            );
        }
    }
    Ok(())
}

/// Files under `dir` (recursively), relative, sorted; the manifest itself left out.
fn files_of(dir: &Path) -> Result<Vec<String>> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<String>) -> Result<()> {
        let entries =
            std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))?;
        for entry in entries {
            let path = entry
                .with_context(|| format!("listing {}", dir.display()))?
                .path();
            if path.is_dir() {
                walk(root, &path, out)?;
            } else {
                let rel = path.strip_prefix(root).expect("under root");
                out.push(rel.to_string_lossy().replace('\\', "/"));
            }
        }
        Ok(())
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out)?;
    out.retain(|f| f != MANIFEST_FILE);
    out.sort();
    Ok(out)
}

/// Size and CRC-32 of a file.
fn digest(path: &Path) -> Result<(u64, u32)> {
    use std::io::Read;
    let mut file =
        std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut hasher = crc32fast::Hasher::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut bytes = 0u64;
    loop {
        let n = file
            .read(&mut buf)
            .with_context(|| format!("reading {}", path.display()))?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
        bytes += n as u64;
    }
    Ok((bytes, hasher.finalize()))
}

fn write_manifest(checkpoint: &Path) -> Result<()> {
    let mut files = Vec::new();
    for rel in files_of(checkpoint)? {
        let path = checkpoint.join(&rel);
        let (bytes, crc32) = digest(&path)?;
        // The manifest must not reach the disk before the files it vouches for.
        std::fs::File::open(&path)
            .and_then(|f| f.sync_all())
            .with_context(|| format!("syncing {}", path.display()))?;
        files.push(ManifestEntry {
            path: rel,
            bytes,
            crc32,
        });
    }
    let text = serde_json::to_string_pretty(&Manifest { files })?;
    let path = checkpoint.join(MANIFEST_FILE);
    let mut file =
        std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
    use std::io::Write;
    let half = text.len() / 2;
    file.write_all(&text.as_bytes()[..half])
        .with_context(|| format!("writing {}", path.display()))?;
    super::fault::point("checkpoint-manifest");
    file.write_all(&text.as_bytes()[half..])
        .and_then(|()| file.sync_all())
        .with_context(|| format!("writing {}", path.display()))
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

/// Writes a complete checkpoint atomically (see the module comment): the agent, then
/// `harness.json`, then the manifest, all in `checkpoint.tmp/`, then the swap.
pub fn write(job_dir: &Path, agent: &mut dyn agents::Agent, state: &HarnessState) -> Result<()> {
    let tmp = job_dir.join("checkpoint.tmp");
    let live = job_dir.join(SLOTS[0]);
    let old = job_dir.join(SLOTS[1]);
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).with_context(|| format!("removing {}", tmp.display()))?;
    }
    std::fs::create_dir_all(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    agent
        .save(&agent_dir(&tmp))
        .with_context(|| format!("saving the agent into {}", tmp.display()))?;
    super::fault::point("checkpoint-agent");
    let text = serde_json::to_string_pretty(state)?;
    std::fs::write(tmp.join(HARNESS_FILE), text)
        .with_context(|| format!("writing {}", tmp.join(HARNESS_FILE).display()))?;
    write_manifest(&tmp)?;
    // With no live checkpoint (a previous write was killed mid-swap), `checkpoint.old` is
    // the only complete one: it stays until the new one is in place.
    if live.exists() {
        if old.exists() {
            std::fs::remove_dir_all(&old).with_context(|| format!("removing {}", old.display()))?;
        }
        std::fs::rename(&live, &old).with_context(|| format!("moving {}", live.display()))?;
    }
    super::fault::point("checkpoint-swap");
    std::fs::rename(&tmp, &live).with_context(|| format!("renaming into {}", live.display()))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).with_context(|| format!("removing {}", old.display()))?;
    }
    let made = job_dir.join(MADE_FILE);
    if !made.is_file() {
        crate::io::write_text_atomically(
            &made,
            "This job has written a checkpoint. Without checkpoint/ (or checkpoint.old/) its \
             results cannot be continued, and `bench run ... --resume` refuses to overwrite \
             them; `bench run ... --resume --restart JOB` reruns the job from scratch.\n",
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A checkpoint taken at an episode boundary is written as before stops at update
    /// boundaries existed; one taken inside a round reads back exactly (the running means
    /// too, to the last bit, so that the round's `train.csv` row is an unbroken round's).
    #[test]
    fn a_mid_episode_state_round_trips_and_an_ordinary_one_keeps_its_format() {
        let plain = serde_json::to_string(&HarnessState::default()).unwrap();
        assert!(
            !plain.contains("round") && !plain.contains("mid_episode"),
            "{plain}"
        );
        let mut so_far = agents::Metrics::default();
        for x in [0.1, 0.2, 0.30000000000000004] {
            so_far.accumulate(&agents::Metrics {
                updates: 1,
                loss_model: Some(x),
                ..Default::default()
            });
        }
        let mut st = HarnessState::default();
        st.counters.round = Some(RoundSoFar::new(77, &so_far));
        st.counters.mid_episode = Some(MidEpisode {
            start_env_step: 4000,
            actions: vec![[0.25, -1.0 / 3.0], [1e-300, 0.1 + 0.2]],
            obs_crc32: 0xdead_beef,
        });
        let back: HarnessState =
            serde_json::from_str(&serde_json::to_string(&st).unwrap()).unwrap();
        assert_eq!(back, st);
        assert_eq!(back.counters.round.unwrap().metrics(), so_far);
    }

    #[test]
    fn the_observation_crc_covers_the_image_and_the_state() {
        let obs = |image: Vec<u8>, state: Vec<f32>| agents::Observation {
            image,
            state,
            is_first: false,
        };
        let a = observation_crc32(&obs(vec![1, 2, 3], vec![0.5]));
        assert_ne!(a, observation_crc32(&obs(vec![1, 2, 4], vec![0.5])));
        assert_ne!(a, observation_crc32(&obs(vec![1, 2, 3], vec![0.25])));
        assert_eq!(a, observation_crc32(&obs(vec![1, 2, 3], vec![0.5])));
    }
}
