//! Scripted policies on ground truth: a seeded random (Gaussian) policy and a lane-follow
//! controller. The controller proves each scenario is drivable and is the reference line
//! for learned agents.

use crate::env::{Action, EnvSpec, Info};
use crate::scenario::Scenario;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

pub trait Policy {
    fn act(&mut self, info: &Info) -> Action;
}

/// Gaussian actions around zero with σ = half of each bound's span, clipped to the bounds.
pub struct RandomPolicy {
    rng: ChaCha8Rng,
    low: [f64; 2],
    high: [f64; 2],
}

impl RandomPolicy {
    pub fn new(spec: &EnvSpec, seed: u64) -> RandomPolicy {
        RandomPolicy {
            rng: ChaCha8Rng::seed_from_u64(seed),
            low: spec.action_low,
            high: spec.action_high,
        }
    }
}

impl Policy for RandomPolicy {
    fn act(&mut self, _info: &Info) -> Action {
        let mut draw = |k: usize| {
            let sigma = (self.high[k] - self.low[k]) / 4.0;
            let x: f64 = Normal::new(0.0, sigma).unwrap().sample(&mut self.rng);
            x.clamp(self.low[k], self.high[k])
        };
        Action {
            accel: draw(0),
            steer: draw(1),
        }
    }
}

/// Stanley steering with curvature feed-forward, and a proportional speed controller:
/// `δ = L·κ − k_φ·φ − atan(k_y·y / (v + v_soft))`, `a = k_v (v0 − v)`.
pub struct LaneFollow {
    wheelbase: f64,
    v0: f64,
}

impl LaneFollow {
    const K_HEADING: f64 = 1.0;
    const K_LATERAL: f64 = 1.2;
    const V_SOFT: f64 = 1.0;
    const K_SPEED: f64 = 0.8;

    pub fn new(scenario: &Scenario) -> LaneFollow {
        LaneFollow {
            wheelbase: scenario.vehicle.cg_to_front_m + scenario.vehicle.cg_to_rear_m,
            v0: scenario.task.v0_mps,
        }
    }
}

impl Policy for LaneFollow {
    fn act(&mut self, info: &Info) -> Action {
        let v = info.speed_mps.max(0.0);
        let steer = (self.wheelbase * info.curvature_per_m).atan()
            - Self::K_HEADING * info.heading_error_rad
            - (Self::K_LATERAL * info.lateral_error_m / (v + Self::V_SOFT)).atan();
        Action {
            accel: Self::K_SPEED * (self.v0 - v),
            steer,
        }
    }
}
