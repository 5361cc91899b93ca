//! Between the agents' normalised actions ([-1, 1] per component) and the simulator's
//! physical ones (m/s², rad). The bounds differ per component, which `agents::ActionSpec`
//! (one low/high for all) cannot say, so the agents get the default [-1, 1] spec and the
//! harness maps with the scenario's bounds here.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

#[derive(Clone, Debug)]
pub struct ActionMap {
    low: [f64; 2],
    high: [f64; 2],
}

impl ActionMap {
    pub fn new(spec: &sim::EnvSpec) -> ActionMap {
        ActionMap {
            low: spec.action_low,
            high: spec.action_high,
        }
    }

    /// [-1, 1]² -> physical `[accel, steer]`; out-of-range inputs are clipped first.
    pub fn to_physical(&self, a: &agents::Action) -> sim::Action {
        let c = |k: usize| {
            let x = a.0[k].clamp(-1.0, 1.0) as f64;
            self.low[k] + (x + 1.0) * 0.5 * (self.high[k] - self.low[k])
        };
        sim::Action {
            accel: c(0),
            steer: c(1),
        }
    }

    /// Physical -> [-1, 1]² (what the agent stores in its replay).
    pub fn to_normalised(&self, a: &sim::Action) -> agents::Action {
        let n = |k: usize, x: f64| {
            ((x - self.low[k]) / (self.high[k] - self.low[k]) * 2.0 - 1.0) as f32
        };
        agents::Action(vec![n(0, a.accel), n(1, a.steer)])
    }
}

/// The prefill policy of Algorithm 1: Gaussian actions in normalised units, N(0, 0.5²) per
/// component clipped to [-1, 1] (σ = a quarter of each bound's span, as `sim`'s random
/// policy). Seeded per episode, so its state at an episode boundary is the episode number.
pub struct GaussianPolicy {
    rng: ChaCha8Rng,
    normal: Normal<f32>,
}

impl GaussianPolicy {
    pub fn new(seed: u64) -> GaussianPolicy {
        GaussianPolicy {
            rng: ChaCha8Rng::seed_from_u64(seed),
            normal: Normal::new(0.0, 0.5).expect("valid σ"),
        }
    }

    pub fn act(&mut self) -> agents::Action {
        agents::Action(
            (0..2)
                .map(|_| self.normal.sample(&mut self.rng).clamp(-1.0, 1.0))
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn physical_and_normalised_round_trip_with_per_component_bounds() {
        let spec = sim::EnvSpec {
            image_shape: [64, 64, 3],
            state_dim: 8,
            action_low: [-4.0, -0.4],
            action_high: [2.0, 0.4],
        };
        let m = ActionMap::new(&spec);
        let p = m.to_physical(&agents::Action(vec![-1.0, 1.0]));
        assert_eq!((p.accel, p.steer), (-4.0, 0.4));
        let p = m.to_physical(&agents::Action(vec![0.0, 0.0]));
        assert_eq!((p.accel, p.steer), (-1.0, 0.0));
        let back = m.to_normalised(&sim::Action {
            accel: 2.0,
            steer: -0.4,
        });
        assert_eq!(back.0, vec![1.0, -1.0]);
    }
}
