//! Replay buffer: whole episodes with u8 images; capacity in steps with oldest-episode eviction;
//! its own seeded RNG (ChaCha8, whose position is saved with checkpoints). Two samplers of
//! fixed-length sequences: [`Replay::sample`] keeps each inside one episode (SLAC's windows),
//! [`Replay::sample_stream`] reads the episodes as one stream and marks where each begins, so
//! that episodes shorter than the sequence are learned from too (the RSSM resets its state at
//! every `is_first`).

use crate::error::{io_err, AgentError, Result};
use crate::spec::{ActionSpec, ObsSpec, Transition};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::Path;

/// One episode, column by column. Row t is the Dreamer-convention step t (see
/// [`Transition`]): `actions[t]` led to `images[t]`, `rewards[t]` was received on arriving.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Episode {
    /// len × H × W × C bytes.
    pub images: Vec<u8>,
    /// len × state_dim.
    pub states: Vec<f32>,
    /// len × action_dim.
    pub actions: Vec<f32>,
    pub rewards: Vec<f32>,
    /// 1.0 where the step ended the episode inside the task (no bootstrap past it).
    pub terminals: Vec<f32>,
    /// len × 2: each frame's mean and std for `per_frame` pixels ([`crate::pixels::frame_stats`]),
    /// where the replay keeps them; derived from `images`, so never saved.
    #[serde(skip)]
    pub frame_stats: Vec<f32>,
    pub len: usize,
    /// Closed: its last step was terminal or truncated; no more steps will be appended.
    pub closed: bool,
}

/// B sequences of length L, laid out batch-major; the caller turns them into tensors.
#[derive(Clone, Debug)]
pub struct SequenceBatch {
    pub batch: usize,
    pub seq_len: usize,
    /// B × L × H × W × C bytes.
    pub images: Vec<u8>,
    /// B × L × action_dim.
    pub actions: Vec<f32>,
    /// B × L.
    pub rewards: Vec<f32>,
    /// B × L.
    pub terminals: Vec<f32>,
    /// B × L × state_dim.
    pub states: Vec<f32>,
    /// B × L: 1.0 where the step is the first of an episode (the model's state starts afresh).
    pub is_first: Vec<f32>,
    /// B × L × 2, each frame's mean and std, where the replay keeps them; else empty.
    pub frame_stats: Vec<f32>,
    /// (episode id, start step) of each sequence's first step; ids count episodes ever added.
    pub origins: Vec<(u64, usize)>,
}

/// The RNG's saved position: the seed and how many 32-bit words it has produced.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReplayRngState {
    pub seed: u64,
    pub word_pos: u128,
}

pub struct Replay {
    obs: ObsSpec,
    action_dim: usize,
    capacity_steps: usize,
    episodes: VecDeque<Episode>,
    /// Id of `episodes[0]`: ids are stable while older episodes are evicted.
    first_id: u64,
    total_steps: usize,
    seed: u64,
    rng: ChaCha8Rng,
    /// Keeps each frame's `per_frame` statistics beside it ([`Replay::keeping_frame_stats`]).
    keeps_frame_stats: bool,
}

impl Replay {
    pub fn new(obs: ObsSpec, action: &ActionSpec, capacity_steps: usize, seed: u64) -> Replay {
        Replay {
            obs,
            action_dim: action.dim,
            capacity_steps,
            episodes: VecDeque::new(),
            first_id: 0,
            total_steps: 0,
            seed,
            rng: ChaCha8Rng::seed_from_u64(seed),
            keeps_frame_stats: false,
        }
    }

    /// Computes each frame's `per_frame` statistics once, as it is stored, and hands them out
    /// with every batch ([`SequenceBatch::frame_stats`]), instead of each update reducing
    /// every sampled frame again.
    pub fn keeping_frame_stats(mut self) -> Replay {
        self.keeps_frame_stats = !self.obs.image.is_empty();
        self
    }

    /// Steps stored, over all episodes.
    pub fn len(&self) -> usize {
        self.total_steps
    }

    pub fn is_empty(&self) -> bool {
        self.total_steps == 0
    }

    pub fn num_episodes(&self) -> usize {
        self.episodes.len()
    }

    pub fn episodes(&self) -> impl Iterator<Item = &Episode> {
        self.episodes.iter()
    }

    /// Appends one step. A first step (`obs.is_first`) opens a new episode, closing any open
    /// one; a terminal or truncated step closes its episode.
    pub fn push(&mut self, t: &Transition) -> Result<()> {
        t.obs.check(&self.obs)?;
        if t.action.0.len() != self.action_dim {
            return Err(AgentError::Spec(format!(
                "action has {} components, spec needs {}",
                t.action.0.len(),
                self.action_dim
            )));
        }
        let needs_new = t.obs.is_first || self.episodes.back().is_none_or(|e| e.closed);
        if needs_new {
            if let Some(open) = self.episodes.back_mut() {
                open.closed = true;
            }
            self.episodes.push_back(Episode::default());
        }
        let ep = self.episodes.back_mut().expect("an open episode exists");
        ep.images.extend_from_slice(&t.obs.image);
        if self.keeps_frame_stats {
            ep.frame_stats
                .extend(crate::pixels::frame_stats(&t.obs.image, self.obs.image));
        }
        ep.states.extend_from_slice(&t.obs.state);
        ep.actions.extend_from_slice(&t.action.0);
        ep.rewards.push(t.reward);
        ep.terminals.push(if t.terminated { 1.0 } else { 0.0 });
        ep.len += 1;
        ep.closed = t.is_last();
        self.total_steps += 1;
        self.evict();
        Ok(())
    }

    /// Drops the oldest episodes while over capacity, but never the episode being written.
    fn evict(&mut self) {
        while self.total_steps > self.capacity_steps && self.episodes.len() > 1 {
            let old = self.episodes.pop_front().expect("non-empty");
            self.total_steps -= old.len;
            self.first_id += 1;
        }
    }

    /// Number of distinct length-`seq_len` windows inside episodes.
    pub fn num_windows(&self, seq_len: usize) -> usize {
        self.episodes
            .iter()
            .map(|e| (e.len + 1).saturating_sub(seq_len))
            .sum()
    }

    /// Samples `batch` sequences of `seq_len` steps, each inside one episode, uniformly over all
    /// such windows (so longer episodes are picked proportionally more often).
    pub fn sample(&mut self, batch: usize, seq_len: usize) -> Result<SequenceBatch> {
        let windows: Vec<usize> = self
            .episodes
            .iter()
            .map(|e| (e.len + 1).saturating_sub(seq_len))
            .collect();
        let total: usize = windows.iter().sum();
        if total == 0 {
            return Err(AgentError::Replay(format!(
                "no episode has {seq_len} steps yet ({} steps in {} episodes)",
                self.total_steps,
                self.episodes.len()
            )));
        }
        let mut out = self.empty_batch(batch, seq_len);
        for _ in 0..batch {
            let mut k = self.rng.random_range(0..total);
            let mut idx = 0;
            while k >= windows[idx] {
                k -= windows[idx];
                idx += 1;
            }
            let start = k;
            self.append_steps(&mut out, idx, start, start + seq_len);
            out.origins.push((self.first_id + idx as u64, start));
        }
        Ok(out)
    }

    fn empty_batch(&self, batch: usize, seq_len: usize) -> SequenceBatch {
        let steps = batch * seq_len;
        SequenceBatch {
            batch,
            seq_len,
            images: Vec::with_capacity(steps * self.obs.image.len()),
            actions: Vec::with_capacity(steps * self.action_dim),
            rewards: Vec::with_capacity(steps),
            terminals: Vec::with_capacity(steps),
            states: Vec::with_capacity(steps * self.obs.state_dim),
            is_first: Vec::with_capacity(steps),
            frame_stats: Vec::with_capacity(if self.keeps_frame_stats { 2 * steps } else { 0 }),
            origins: Vec::with_capacity(batch),
        }
    }

    /// Appends steps `start..end` of `episodes[idx]` to `out`, marking step 0 as a first step.
    fn append_steps(&self, out: &mut SequenceBatch, idx: usize, start: usize, end: usize) {
        let (img, sd, ad) = (self.obs.image.len(), self.obs.state_dim, self.action_dim);
        let ep = &self.episodes[idx];
        out.images
            .extend_from_slice(&ep.images[start * img..end * img]);
        if self.keeps_frame_stats {
            out.frame_stats
                .extend_from_slice(&ep.frame_stats[2 * start..2 * end]);
        }
        out.states
            .extend_from_slice(&ep.states[start * sd..end * sd]);
        out.actions
            .extend_from_slice(&ep.actions[start * ad..end * ad]);
        out.rewards.extend_from_slice(&ep.rewards[start..end]);
        out.terminals.extend_from_slice(&ep.terminals[start..end]);
        out.is_first
            .extend((start..end).map(|t| if t == 0 { 1.0 } else { 0.0 }));
    }

    /// Samples `batch` sequences of `seq_len` steps uniformly over every window of the stream
    /// of stored steps (episodes in the order they were added), so a sequence may run from the
    /// end of one episode into the next; `is_first` marks where each episode begins. Unlike
    /// [`Replay::sample`], an episode shorter than `seq_len` (a policy that leaves the road
    /// within a second) is still learned from: without this, a world model never saw how its
    /// agent's short episodes ended, and could not learn to avoid it.
    pub fn sample_stream(&mut self, batch: usize, seq_len: usize) -> Result<SequenceBatch> {
        if seq_len == 0 || self.total_steps < seq_len {
            return Err(AgentError::Replay(format!(
                "{} stored steps, fewer than one sequence of {seq_len}",
                self.total_steps
            )));
        }
        // offsets[i]: stream position of episodes[i]'s first step.
        let offsets: Vec<usize> = self
            .episodes
            .iter()
            .scan(0, |at, e| {
                let here = *at;
                *at += e.len;
                Some(here)
            })
            .collect();
        let mut out = self.empty_batch(batch, seq_len);
        for _ in 0..batch {
            let start = self.rng.random_range(0..=self.total_steps - seq_len);
            // The episode holding `start`: the last one whose offset is <= start.
            let mut idx = offsets.partition_point(|&o| o <= start) - 1;
            let mut t = start - offsets[idx];
            out.origins.push((self.first_id + idx as u64, t));
            let mut left = seq_len;
            while left > 0 {
                let n = left.min(self.episodes[idx].len - t);
                self.append_steps(&mut out, idx, t, t + n);
                left -= n;
                idx += 1;
                t = 0;
            }
        }
        Ok(out)
    }

    pub fn rng_state(&self) -> ReplayRngState {
        ReplayRngState {
            seed: self.seed,
            word_pos: self.rng.get_word_pos(),
        }
    }

    pub fn set_rng_state(&mut self, s: &ReplayRngState) {
        self.seed = s.seed;
        self.rng = ChaCha8Rng::seed_from_u64(s.seed);
        self.rng.set_word_pos(s.word_pos);
    }

    /// Writes the episodes and the RNG position. Binary, because JSON made checkpoints of a
    /// replay of images several times larger than the images and slow to write: a magic line,
    /// a little-endian u64 length and a JSON header (RNG, ids, each episode's length and
    /// whether it is closed), then each episode's columns as raw bytes: images (u8), then
    /// states, actions, rewards and terminals (f32, little-endian).
    pub fn save(&self, path: &Path) -> Result<()> {
        use std::io::Write;
        let fail = |e: std::io::Error| AgentError::Checkpoint {
            path: path.into(),
            reason: e.to_string(),
        };
        let header = SavedHeader {
            rng: self.rng_state(),
            first_id: self.first_id,
            episodes: self.episodes.iter().map(|e| (e.len, e.closed)).collect(),
        };
        let json = serde_json::to_vec(&header).map_err(|e| AgentError::Checkpoint {
            path: path.into(),
            reason: e.to_string(),
        })?;
        let file = std::fs::File::create(path).map_err(io_err(path))?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
        w.write_all(REPLAY_MAGIC).map_err(fail)?;
        w.write_all(&(json.len() as u64).to_le_bytes())
            .map_err(fail)?;
        w.write_all(&json).map_err(fail)?;
        for ep in &self.episodes {
            w.write_all(&ep.images).map_err(fail)?;
            for col in [&ep.states, &ep.actions, &ep.rewards, &ep.terminals] {
                let bytes: Vec<u8> = col.iter().flat_map(|x| x.to_le_bytes()).collect();
                w.write_all(&bytes).map_err(fail)?;
            }
        }
        w.flush().map_err(fail)
    }

    pub fn load(&mut self, path: &Path) -> Result<()> {
        use std::io::Read;
        let fail = |reason: String| AgentError::Checkpoint {
            path: path.into(),
            reason,
        };
        let file = std::fs::File::open(path).map_err(io_err(path))?;
        let mut r = std::io::BufReader::with_capacity(1 << 20, file);
        let mut read = |n: usize| -> Result<Vec<u8>> {
            let mut buf = vec![0u8; n];
            r.read_exact(&mut buf)
                .map_err(|e| fail(format!("truncated replay file: {e}")))?;
            Ok(buf)
        };
        if read(REPLAY_MAGIC.len())? != REPLAY_MAGIC {
            return Err(fail("not a replay file (bad magic)".into()));
        }
        let n = u64::from_le_bytes(read(8)?.try_into().expect("8 bytes")) as usize;
        let header: SavedHeader =
            serde_json::from_slice(&read(n)?).map_err(|e| fail(e.to_string()))?;
        let (img, sd, ad) = (self.obs.image.len(), self.obs.state_dim, self.action_dim);
        let floats = |bytes: Vec<u8>| -> Vec<f32> {
            bytes
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
                .collect()
        };
        let mut episodes = VecDeque::with_capacity(header.episodes.len());
        for &(len, closed) in &header.episodes {
            let images = read(len * img)?;
            let frame_stats = if self.keeps_frame_stats {
                // Frame by frame, as `push` computed them.
                images
                    .chunks_exact(img)
                    .flat_map(|frame| crate::pixels::frame_stats(frame, self.obs.image))
                    .collect()
            } else {
                Vec::new()
            };
            episodes.push_back(Episode {
                images,
                states: floats(read(len * sd * 4)?),
                actions: floats(read(len * ad * 4)?),
                rewards: floats(read(len * 4)?),
                terminals: floats(read(len * 4)?),
                frame_stats,
                len,
                closed,
            });
        }
        self.set_rng_state(&header.rng);
        self.first_id = header.first_id;
        self.total_steps = episodes.iter().map(|e| e.len).sum();
        self.episodes = episodes;
        Ok(())
    }
}

const REPLAY_MAGIC: &[u8] = b"agents-replay-v1\n";

#[derive(Serialize, Deserialize)]
struct SavedHeader {
    rng: ReplayRngState,
    first_id: u64,
    /// (length, closed) of each episode, oldest first.
    episodes: Vec<(usize, bool)>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{Action, ImageSpec, Observation};

    fn spec() -> ObsSpec {
        ObsSpec {
            image: ImageSpec {
                height: 2,
                width: 2,
                channels: 1,
            },
            state_dim: 0,
        }
    }

    /// A step whose image bytes and reward both encode (episode, step).
    fn step(ep: u8, t: u8, last: bool) -> Transition {
        Transition {
            obs: Observation {
                image: vec![ep, t, 0, 0],
                state: vec![],
                is_first: t == 0,
            },
            action: Action(vec![t as f32, 0.0]),
            reward: ep as f32 * 100.0 + t as f32,
            terminated: last,
            truncated: false,
        }
    }

    fn fill(r: &mut Replay, lens: &[u8]) {
        for (e, &n) in lens.iter().enumerate() {
            for t in 0..n {
                r.push(&step(e as u8, t, t + 1 == n)).unwrap();
            }
        }
    }

    #[test]
    fn sequences_stay_inside_one_episode_and_cover_all_windows() {
        let mut r = Replay::new(spec(), &ActionSpec::default(), 1000, 7);
        fill(&mut r, &[5, 3, 8]);
        // L = 4: the 3-step episode has no window; 2 + 5 windows in the others.
        assert_eq!(r.num_windows(4), 7);
        let b = r.sample(500, 4).unwrap();
        let mut seen = std::collections::BTreeSet::new();
        for i in 0..500 {
            let rows = &b.rewards[i * 4..(i + 1) * 4];
            let ep = (rows[0] / 100.0).floor();
            for (k, &rw) in rows.iter().enumerate() {
                assert_eq!(
                    (rw / 100.0).floor(),
                    ep,
                    "sequence {i} crosses episodes: {rows:?}"
                );
                assert_eq!(
                    rw - ep * 100.0,
                    rows[0] - ep * 100.0 + k as f32,
                    "not consecutive"
                );
            }
            assert_ne!(ep, 1.0, "a 3-step episode cannot hold a 4-step window");
            assert_eq!(b.images[i * 16], ep as u8);
            seen.insert(b.origins[i]);
        }
        assert_eq!(
            seen.len(),
            7,
            "every window should be drawn in 500 tries: {seen:?}"
        );
        // The last step of a sampled window ending an episode is marked terminal.
        assert!(b.terminals.contains(&1.0));
    }

    #[test]
    fn stream_sequences_run_across_episodes_and_mark_each_start() {
        let mut r = Replay::new(spec(), &ActionSpec::default(), 1000, 7);
        // Stream: e0 t0..4 | e1 t0..2 | e2 t0..7: 16 steps, 13 windows of 4.
        fill(&mut r, &[5, 3, 8]);
        let b = r.sample_stream(500, 4).unwrap();
        let stream: Vec<(u8, u8)> = [5u8, 3, 8]
            .iter()
            .enumerate()
            .flat_map(|(e, &n)| (0..n).map(move |t| (e as u8, t)))
            .collect();
        let mut starts = std::collections::BTreeSet::new();
        for i in 0..500 {
            let at = |k: usize| {
                let rw = b.rewards[i * 4 + k];
                ((rw / 100.0).floor() as u8, (rw % 100.0) as u8)
            };
            let first = stream.iter().position(|&x| x == at(0)).unwrap();
            starts.insert(first);
            for k in 0..4 {
                assert_eq!(at(k), stream[first + k], "sequence {i} is not the stream");
                assert_eq!(b.images[(i * 4 + k) * 4 + 1], at(k).1, "image out of step");
                let want = if at(k).1 == 0 { 1.0 } else { 0.0 };
                assert_eq!(
                    b.is_first[i * 4 + k],
                    want,
                    "is_first of sequence {i} step {k}"
                );
            }
            let (e, t) = at(0);
            assert_eq!(b.origins[i], (e as u64, t as usize));
        }
        assert_eq!(
            starts.len(),
            13,
            "every window drawn in 500 tries: {starts:?}"
        );
        // The short episode (3 steps, shorter than L) is sampled, which `sample` never does.
        assert!(b.rewards.contains(&101.0));
        assert!(r.sample_stream(1, 17).is_err());
    }

    #[test]
    fn capacity_evicts_oldest_whole_episodes() {
        let mut r = Replay::new(spec(), &ActionSpec::default(), 10, 1);
        fill(&mut r, &[4, 4]);
        assert_eq!((r.len(), r.num_episodes()), (8, 2));
        fill(&mut r, &[0, 0, 4]); // a third episode (index 2 encodes ep id 2)
        assert_eq!(
            (r.len(), r.num_episodes()),
            (8, 2),
            "oldest episode evicted"
        );
        let b = r.sample(50, 4).unwrap();
        assert!(
            b.rewards.iter().all(|&x| x >= 100.0),
            "episode 0 still sampled"
        );
        assert!(b.origins.iter().all(|&(id, _)| id >= 1));
        // The episode being written is never evicted, even when alone over capacity.
        let mut r = Replay::new(spec(), &ActionSpec::default(), 3, 1);
        for t in 0..6 {
            r.push(&step(0, t, false)).unwrap();
        }
        assert_eq!((r.len(), r.num_episodes()), (6, 1));
    }

    #[test]
    fn same_seed_same_samples_and_rng_state_round_trips() {
        let mut a = Replay::new(spec(), &ActionSpec::default(), 100, 3);
        let mut b = Replay::new(spec(), &ActionSpec::default(), 100, 3);
        fill(&mut a, &[6, 9]);
        fill(&mut b, &[6, 9]);
        assert_eq!(
            a.sample(8, 3).unwrap().origins,
            b.sample(8, 3).unwrap().origins
        );
        let saved = a.rng_state();
        let next = a.sample(8, 3).unwrap().origins;
        b.set_rng_state(&saved);
        assert_eq!(b.sample(8, 3).unwrap().origins, next);
        let mut c = Replay::new(spec(), &ActionSpec::default(), 100, 4);
        fill(&mut c, &[6, 9]);
        assert_ne!(
            c.sample(8, 3).unwrap().origins,
            next,
            "a different seed, different draws"
        );
    }

    #[test]
    fn save_and_load_round_trip_contents_open_episode_and_rng() {
        let mut a = Replay::new(spec(), &ActionSpec::default(), 12, 5);
        fill(&mut a, &[6, 9]); // over capacity: the first episode is evicted
        a.push(&step(3, 0, false)).unwrap(); // an open episode
        a.sample(4, 3).unwrap();
        let dir = std::env::temp_dir().join(format!("replay-rt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("replay.bin");
        a.save(&path).unwrap();
        let mut b = Replay::new(spec(), &ActionSpec::default(), 12, 99);
        b.load(&path).unwrap();
        assert_eq!(
            (b.len(), b.num_episodes(), b.first_id),
            (a.len(), a.num_episodes(), a.first_id)
        );
        for (x, y) in a.episodes().zip(b.episodes()) {
            assert_eq!(
                (&x.images, &x.actions, &x.rewards, &x.terminals),
                (&y.images, &y.actions, &y.rewards, &y.terminals)
            );
            assert_eq!((x.len, x.closed), (y.len, y.closed));
        }
        let (sa, sb) = (a.sample(8, 3).unwrap(), b.sample(8, 3).unwrap());
        assert_eq!((sa.origins, sa.rewards), (sb.origins, sb.rewards));
        std::fs::write(&path, b"not a replay").unwrap();
        assert!(b.load(&path).unwrap_err().to_string().contains("replay"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn kept_frame_statistics_follow_their_frames_through_sampling_and_reload() {
        let image = spec().image;
        let mut a = Replay::new(spec(), &ActionSpec::default(), 100, 5).keeping_frame_stats();
        fill(&mut a, &[4, 7]);
        let check = |b: &SequenceBatch| {
            assert_eq!(b.frame_stats.len(), 2 * b.batch * b.seq_len);
            for (k, frame) in b.images.chunks_exact(image.len()).enumerate() {
                let own = crate::pixels::frame_stats(frame, image);
                assert_eq!(
                    &b.frame_stats[2 * k..2 * k + 2],
                    own.as_slice(),
                    "frame {k}"
                );
            }
        };
        check(&a.sample_stream(6, 5).unwrap());
        check(&a.sample(6, 3).unwrap());
        let dir = std::env::temp_dir().join(format!("replay-stats-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("replay.bin");
        a.save(&path).unwrap();
        let mut b = Replay::new(spec(), &ActionSpec::default(), 100, 5).keeping_frame_stats();
        b.load(&path).unwrap();
        for (x, y) in a.episodes().zip(b.episodes()) {
            assert_eq!(x.frame_stats, y.frame_stats);
        }
        let mut plain = Replay::new(spec(), &ActionSpec::default(), 100, 5);
        plain.load(&path).unwrap();
        assert!(plain.sample(2, 3).unwrap().frame_stats.is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn rejects_bad_steps_and_empty_sampling() {
        let mut r = Replay::new(spec(), &ActionSpec::default(), 100, 0);
        assert!(matches!(r.sample(1, 2), Err(AgentError::Replay(_))));
        let mut bad = step(0, 0, false);
        bad.obs.image.pop();
        assert!(matches!(r.push(&bad), Err(AgentError::Spec(_))));
    }
}
