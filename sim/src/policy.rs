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
/// `δ = atan(L·κ) − k_φ·(φ − φ_ss) − atan(k_y·y / (v + v_soft))`, `a = k_v (v0 − v)`,
/// with κ the curvature of the path the car is on (the centre-line's, corrected for the
/// car's offset from it) and φ_ss = −l_r·κ the heading error of a rigid body whose rear axle
/// follows that path: without it the controller would fight the bend's own heading offset.
/// A small integral term on `y` absorbs what the kinematic feed-forward misses (understeer).
///
/// Two additions matter only where curvature changes (tracks, not the ring, where they
/// reduce to the plain law): the feed-forward curvature is read `PREVIEW_S` ahead, so the
/// rate-limited steering is already turning when a bend begins, and the speed target drops
/// below `v0` where the road ahead would need more than `MAX_LATERAL_ACCEL_MPS2`.
pub struct LaneFollow {
    dt: f64,
    /// ∫y dt over the episode (m·s), reset when an episode starts.
    lateral_integral: f64,
    wheelbase: f64,
    cg_to_rear: f64,
    /// Offset of the target lane's centre from the road's centre-line.
    lane_offset: f64,
    v0: f64,
    road: crate::road::Road,
}

impl LaneFollow {
    const K_HEADING: f64 = 1.0;
    const K_LATERAL: f64 = 1.2;
    const V_SOFT: f64 = 1.0;
    const K_SPEED: f64 = 0.8;
    const K_INTEGRAL: f64 = 0.1;
    const INTEGRAL_LIMIT: f64 = 2.0;
    /// How far ahead (in seconds of travel) the curvature feed-forward looks.
    const PREVIEW_S: f64 = 0.25;
    /// Lateral acceleration the speed target allows on the bends ahead.
    const MAX_LATERAL_ACCEL_MPS2: f64 = 3.0;
    /// How far ahead (in seconds at v0) the speed target looks for bends: enough to brake.
    const SPEED_HORIZON_S: f64 = 2.5;

    pub fn new(scenario: &Scenario) -> LaneFollow {
        let road = crate::road::Road::from_config(&scenario.road);
        LaneFollow {
            dt: scenario.task.dt_s,
            lateral_integral: 0.0,
            wheelbase: scenario.vehicle.cg_to_front_m + scenario.vehicle.cg_to_rear_m,
            cg_to_rear: scenario.vehicle.cg_to_rear_m,
            lane_offset: road.lane_offset(road.target_lane),
            v0: scenario.task.v0_mps,
            road,
        }
    }
}

impl Policy for LaneFollow {
    fn act(&mut self, info: &Info) -> Action {
        let v = info.speed_mps.max(0.0);
        if info.step == 0 {
            self.lateral_integral = 0.0;
        }
        self.lateral_integral = (self.lateral_integral + info.lateral_error_m * self.dt)
            .clamp(-Self::INTEGRAL_LIMIT, Self::INTEGRAL_LIMIT);
        let offset = self.lane_offset + info.lateral_error_m;
        // Where the road's curvature is constant (the ring) this is exactly the curvature here.
        let road_kappa = self.road.pose_at(info.arc_length_m + v * Self::PREVIEW_S).2;
        let kappa = road_kappa / (1.0 - road_kappa * offset);
        let steady_heading = -self.cg_to_rear * kappa;
        let steer = (self.wheelbase * kappa).atan()
            - Self::K_HEADING * (info.heading_error_rad - steady_heading)
            - (Self::K_LATERAL * info.lateral_error_m / (v + Self::V_SOFT)).atan()
            - Self::K_INTEGRAL * self.lateral_integral;
        let bend = self
            .road
            .max_curvature_ahead(info.arc_length_m, self.v0 * Self::SPEED_HORIZON_S);
        let v_target = if bend > 0.0 {
            self.v0.min((Self::MAX_LATERAL_ACCEL_MPS2 / bend).sqrt())
        } else {
            self.v0
        };
        Action {
            accel: Self::K_SPEED * (v_target - v),
            steer,
        }
    }
}
