//! What one batch reset or step hands back to Python, gathered without the GIL: every env's
//! image in one contiguous buffer, states likewise, and the scalars per env.

use crate::convert;
use sim::env::Obs;
use sim::render::IMAGE_BYTES;
use sim::Info;

pub struct Batch {
    /// `n × IMAGE_BYTES`, or empty when no image was asked for.
    pub images: Vec<u8>,
    pub states: Vec<f32>,
    pub infos: Vec<Info>,
    pub rewards: Vec<f64>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
}

impl Batch {
    pub fn gather<'a>(
        n: usize,
        items: impl Iterator<Item = (&'a Obs, &'a Info, f64, bool, bool)>,
        images: bool,
    ) -> Batch {
        let mut b = Batch {
            images: Vec::with_capacity(if images { n * IMAGE_BYTES } else { 0 }),
            states: Vec::with_capacity(n * sim::env::STATE_NAMES.len()),
            infos: Vec::with_capacity(n),
            rewards: Vec::with_capacity(n),
            terminated: Vec::with_capacity(n),
            truncated: Vec::with_capacity(n),
        };
        for (obs, info, reward, terminated, truncated) in items {
            if images {
                b.images.extend_from_slice(&obs.image);
            }
            b.states.extend_from_slice(&obs.state);
            b.infos.push(*info);
            b.rewards.push(reward);
            b.terminated.push(terminated);
            b.truncated.push(truncated);
        }
        b
    }

    /// How each env's episode ended on this step, for `info["ended"]`: None while it runs.
    pub fn ended(&self) -> Vec<Option<&'static str>> {
        (0..self.infos.len())
            .map(|i| convert::ended(&self.infos[i], self.terminated[i], self.truncated[i]))
            .collect()
    }

    fn state_dim(&self) -> usize {
        self.states.len() / self.infos.len().max(1)
    }

    /// Env `i`'s image (empty without images) and state.
    pub fn obs_of(&self, i: usize) -> (Vec<u8>, Vec<f32>) {
        let image = if self.images.is_empty() {
            Vec::new()
        } else {
            self.images[i * IMAGE_BYTES..][..IMAGE_BYTES].to_vec()
        };
        let d = self.state_dim();
        (image, self.states[i * d..][..d].to_vec())
    }

    /// Puts `obs` and `info` in env `i`'s place (a restarted env's first observation).
    pub fn replace(&mut self, i: usize, obs: &Obs, info: Info) {
        if !self.images.is_empty() {
            self.images[i * IMAGE_BYTES..][..IMAGE_BYTES].copy_from_slice(&obs.image);
        }
        let d = self.state_dim();
        self.states[i * d..][..d].copy_from_slice(&obs.state);
        self.infos[i] = info;
    }
}
