//! Between normalised actions ([-1, 1] per component, what agents and most RL libraries emit)
//! and the simulator's physical ones (m/s², rad), with the scenario's bounds. The harness and
//! the Python binding both map through this one rule, so an agent trained by either sees the
//! same actions.

use crate::{Action, EnvSpec};

/// Where a bound pair holds zero (accel [-4, 2] m/s², steer ±0.4 rad), the normalised 0 is
/// the physical 0 and each half of [-1, 1] spans its own side: accel = 4x for x < 0, 2x for
/// x ≥ 0. A plain linear map of [-1, 1] onto [-4, 2] put 0 at -1 m/s², so an untrained actor,
/// the actor's pre-tanh penalty and the zero-mean prefill policy all braked (trained LVM
/// seeds stopped in their lane); a map scaled by 4 both ways and clipped at +2 left actions
/// above 0.5 that the replay never holds, and the world model's guesses there sent seeds to
/// full throttle. Bounds without zero map linearly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActionScale {
    low: [f64; 2],
    high: [f64; 2],
}

impl ActionScale {
    pub fn new(spec: &EnvSpec) -> ActionScale {
        ActionScale {
            low: spec.action_low,
            high: spec.action_high,
        }
    }

    fn straddles_zero(&self, k: usize) -> bool {
        self.low[k] < 0.0 && self.high[k] > 0.0
    }

    /// Normalised `[accel, steer]` -> physical; out-of-range inputs are clipped to [-1, 1]
    /// first.
    pub fn to_physical(&self, a: [f64; 2]) -> Action {
        let c = |k: usize| {
            let x = a[k].clamp(-1.0, 1.0);
            if !self.straddles_zero(k) {
                self.low[k] + (x + 1.0) * 0.5 * (self.high[k] - self.low[k])
            } else if x < 0.0 {
                -x * self.low[k]
            } else {
                x * self.high[k]
            }
        };
        Action {
            accel: c(0),
            steer: c(1),
        }
    }

    /// Physical -> normalised `[accel, steer]` (in [-1, 1] for actions within the bounds).
    pub fn to_normalised(&self, a: &Action) -> [f64; 2] {
        let n = |k: usize, x: f64| {
            if !self.straddles_zero(k) {
                (x - self.low[k]) / (self.high[k] - self.low[k]) * 2.0 - 1.0
            } else if x < 0.0 {
                -x / self.low[k]
            } else {
                x / self.high[k]
            }
        };
        [n(0, a.accel), n(1, a.steer)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring() -> ActionScale {
        ActionScale::new(&EnvSpec {
            image_shape: [64, 64, 3],
            state_dim: 8,
            action_low: [-4.0, -0.4],
            action_high: [2.0, 0.4],
        })
    }

    fn physical(s: &ActionScale, a: [f64; 2]) -> (f64, f64) {
        let p = s.to_physical(a);
        (p.accel, p.steer)
    }

    #[test]
    fn each_half_of_a_bound_pair_that_holds_zero_spans_its_own_side() {
        let s = ring();
        assert_eq!(physical(&s, [-1.0, 1.0]), (-4.0, 0.4));
        // The neutral action neither accelerates nor brakes nor steers.
        assert_eq!(physical(&s, [0.0, 0.0]), (0.0, 0.0));
        assert_eq!(physical(&s, [0.25, -0.5]), (0.5, -0.2));
        assert_eq!(physical(&s, [-0.25, 0.0]).0, -1.0);
        assert_eq!(physical(&s, [1.0, 0.0]).0, 2.0);
        // Out of range is clipped.
        assert_eq!(physical(&s, [3.0, -7.0]), (2.0, -0.4));
        let back = |accel, steer| s.to_normalised(&Action { accel, steer });
        assert_eq!(back(2.0, -0.4), [1.0, -1.0]);
        assert_eq!(back(-1.0, 0.1), [-0.25, 0.25]);
    }

    #[test]
    fn a_range_without_zero_maps_linearly_end_to_end() {
        let shifted = ActionScale {
            low: [1.0, -0.4],
            high: [3.0, 0.4],
        };
        assert_eq!(physical(&shifted, [0.0, 0.0]).0, 2.0);
        let top = Action {
            accel: 3.0,
            steer: 0.0,
        };
        assert_eq!(shifted.to_normalised(&top)[0], 1.0);
        assert_eq!(
            shifted.to_normalised(&Action {
                accel: 2.0,
                steer: 0.0
            })[0],
            0.0
        );
    }
}
