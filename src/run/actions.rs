//! Between the agents' normalised actions ([-1, 1] per component) and the simulator's
//! physical ones (m/s², rad), and the prefill policy. The bounds differ per component, which
//! `agents::ActionSpec` (one low/high for all) cannot say, so the agents get the default
//! [-1, 1] spec and the harness maps with the scenario's bounds here.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The scenario's map between the agents' [-1, 1]² actions and physical ones
/// ([`sim::protocol::ActionMap`] in normalised units, as the Python binding's `actions =
/// "normalised"`), in the agents' f32 actions.
#[derive(Clone, Debug)]
pub struct ActionMap(sim::ActionMap);

impl ActionMap {
    pub fn new(spec: &sim::EnvSpec) -> ActionMap {
        ActionMap(sim::ActionMap::new(sim::ActionUnits::Normalised, spec))
    }

    /// [-1, 1]² -> physical `[accel, steer]`; out-of-range inputs are clipped first.
    pub fn to_physical(&self, a: &agents::Action) -> sim::Action {
        self.0.to_physical([a.0[0] as f64, a.0[1] as f64])
    }

    /// Physical -> [-1, 1]² (what the agent stores in its replay).
    pub fn to_normalised(&self, a: &sim::Action) -> agents::Action {
        agents::Action(self.0.express(a).map(|x| x as f32).to_vec())
    }
}

/// The prefill policy of Algorithm 1: Gaussian actions in normalised units, N(0, 0.5²) per
/// component clipped to [-1, 1] (half a unit: 1 m/s² up, 2 m/s² down, 0.2 rad on the ring).
/// Seeded per episode, so its state at an episode boundary is the episode number.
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
    fn the_agents_f32_actions_go_through_the_scenarios_scale() {
        let m = ActionMap::new(&sim::EnvSpec {
            image_shape: [64, 64, 3],
            state_dim: 8,
            action_low: [-4.0, -0.4],
            action_high: [2.0, 0.4],
        });
        let p = m.to_physical(&agents::Action(vec![0.25, -1.5]));
        assert_eq!((p.accel, p.steer), (0.5, -0.4));
        let back = m.to_normalised(&sim::Action {
            accel: -1.0,
            steer: 0.1,
        });
        assert_eq!(back.0, vec![-0.25, 0.25]);
    }
}
