//! Between the agents' normalised actions ([-1, 1] per component) and the simulator's
//! physical ones (m/s², rad). The bounds differ per component, which `agents::ActionSpec`
//! (one low/high for all) cannot say, so the agents get the default [-1, 1] spec and the
//! harness maps with the scenario's bounds here.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Where a bound pair holds zero (accel [-4, 2] m/s², steer ±0.4 rad), the normalised 0 is
/// the physical 0 and each half of [-1, 1] spans its own side: accel = 4x for x < 0, 2x for
/// x ≥ 0. A plain linear map of [-1, 1] onto [-4, 2] put 0 at -1 m/s², so an untrained actor,
/// the actor's pre-tanh penalty and the zero-mean prefill policy all braked (trained LVM
/// seeds stopped in their lane); a map scaled by 4 both ways and clipped at +2 left actions
/// above 0.5 that the replay never holds, and the world model's guesses there sent seeds to
/// full throttle. Bounds without zero map linearly.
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

    fn straddles_zero(&self, k: usize) -> bool {
        self.low[k] < 0.0 && self.high[k] > 0.0
    }

    /// [-1, 1]² -> physical `[accel, steer]`; out-of-range inputs are clipped first.
    pub fn to_physical(&self, a: &agents::Action) -> sim::Action {
        let c = |k: usize| {
            let x = a.0[k].clamp(-1.0, 1.0) as f64;
            if !self.straddles_zero(k) {
                self.low[k] + (x + 1.0) * 0.5 * (self.high[k] - self.low[k])
            } else if x < 0.0 {
                -x * self.low[k]
            } else {
                x * self.high[k]
            }
        };
        sim::Action {
            accel: c(0),
            steer: c(1),
        }
    }

    /// Physical -> [-1, 1]² (what the agent stores in its replay).
    pub fn to_normalised(&self, a: &sim::Action) -> agents::Action {
        let n = |k: usize, x: f64| {
            (if !self.straddles_zero(k) {
                (x - self.low[k]) / (self.high[k] - self.low[k]) * 2.0 - 1.0
            } else if x < 0.0 {
                -x / self.low[k]
            } else {
                x / self.high[k]
            }) as f32
        };
        agents::Action(vec![n(0, a.accel), n(1, a.steer)])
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
        // The neutral action neither accelerates nor brakes nor steers.
        let p = m.to_physical(&agents::Action(vec![0.0, 0.0]));
        assert_eq!((p.accel, p.steer), (0.0, 0.0));
        // Each half spans its own side: braking to -4, accelerating to +2.
        let p = m.to_physical(&agents::Action(vec![0.25, -0.5]));
        assert_eq!((p.accel, p.steer), (0.5, -0.2));
        let p = m.to_physical(&agents::Action(vec![-0.25, 0.0]));
        assert_eq!(p.accel, -1.0);
        let p = m.to_physical(&agents::Action(vec![1.0, 0.0]));
        assert_eq!(p.accel, 2.0);
        let back = m.to_normalised(&sim::Action {
            accel: 2.0,
            steer: -0.4,
        });
        assert_eq!(back.0, vec![1.0, -1.0]);
        let back = m.to_normalised(&sim::Action {
            accel: -1.0,
            steer: 0.1,
        });
        assert_eq!(back.0, vec![-0.25, 0.25]);
        // A range without zero maps linearly end to end.
        let shifted = ActionMap {
            low: [1.0, -0.4],
            high: [3.0, 0.4],
        };
        assert_eq!(
            shifted.to_physical(&agents::Action(vec![0.0, 0.0])).accel,
            2.0
        );
        assert_eq!(
            shifted
                .to_normalised(&sim::Action {
                    accel: 3.0,
                    steer: 0.0
                })
                .0[0],
            1.0
        );
    }
}
