//! The paper's lane-keeping reward, as named terms:
//! `r = c0 − (c1 y² + c2 φ² + c3 ω² + c4 β² + c5 (v − v0)² + c6 δ² + c7 a²)`, raised to the
//! scenario's floor if it has one.

use crate::scenario::RewardConfig;

/// The quantities the reward penalises, in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RewardInputs {
    /// Lateral offset from the target lane's centre (m).
    pub lateral: f64,
    /// Heading error (rad).
    pub heading: f64,
    /// Yaw rate (rad/s).
    pub yaw_rate: f64,
    /// Side-slip angle (rad).
    pub slip: f64,
    /// Longitudinal speed (m/s).
    pub speed: f64,
    /// Applied steering angle (rad).
    pub steer: f64,
    /// Applied acceleration (m/s²).
    pub accel: f64,
}

/// Each weighted penalty as a positive number, and the alive bonus.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RewardTerms {
    pub alive: f64,
    pub lateral: f64,
    pub heading: f64,
    pub yaw_rate: f64,
    pub slip: f64,
    pub speed: f64,
    pub steer: f64,
    pub accel: f64,
    /// The scenario's lowest step reward, if any.
    pub floor: Option<f64>,
}

impl RewardTerms {
    pub fn compute(c: &RewardConfig, v0: f64, x: &RewardInputs) -> RewardTerms {
        RewardTerms {
            alive: if c.alive_for_progress {
                c.alive * (x.speed * x.heading.cos() / v0).clamp(0.0, 1.0)
            } else {
                c.alive
            },
            lateral: c.lateral * x.lateral.powi(2),
            heading: c.heading * x.heading.powi(2),
            yaw_rate: c.yaw_rate * x.yaw_rate.powi(2),
            slip: c.slip * x.slip.powi(2),
            speed: c.speed * (x.speed - v0).powi(2),
            steer: c.steer * x.steer.powi(2),
            accel: c.accel * x.accel.powi(2),
            floor: c.floor,
        }
    }

    /// The reward: alive bonus minus the sum of the penalties, at least the floor.
    pub fn total(&self) -> f64 {
        let r = self.alive
            - (self.lateral
                + self.heading
                + self.yaw_rate
                + self.slip
                + self.speed
                + self.steer
                + self.accel);
        self.floor.map_or(r, |f| r.max(f))
    }

    /// `(name, value)` pairs in the paper's order, for `info` and logs.
    pub fn named(&self) -> [(&'static str, f64); 8] {
        [
            ("alive", self.alive),
            ("lateral", self.lateral),
            ("heading", self.heading),
            ("yaw_rate", self.yaw_rate),
            ("slip", self.slip),
            ("speed", self.speed),
            ("steer", self.steer),
            ("accel", self.accel),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    #[test]
    fn each_term_against_a_hand_computed_state() {
        let c = Scenario::ring().reward; // alive 1, lateral .2, heading 2, yaw .1, slip 2, speed .01, steer .5, accel .02
        let x = RewardInputs {
            lateral: 0.5,
            heading: -0.1,
            yaw_rate: 0.2,
            slip: 0.05,
            speed: 8.0,
            steer: -0.2,
            accel: 1.5,
        };
        let t = RewardTerms::compute(&c, 10.0, &x);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        // Alive bonus for progress: 8 cos(0.1) / 10 = 0.79600…
        assert!(c.alive_for_progress);
        let alive = 0.8 * 0.1f64.cos();
        assert!(close(t.alive, alive));
        assert!(close(t.lateral, 0.2 * 0.25)); // 0.05
        assert!(close(t.heading, 2.0 * 0.01)); // 0.02
        assert!(close(t.yaw_rate, 0.1 * 0.04)); // 0.004
        assert!(close(t.slip, 2.0 * 0.0025)); // 0.005
        assert!(close(t.speed, 0.01 * 4.0)); // 0.04
        assert!(close(t.steer, 0.5 * 0.04)); // 0.02
        assert!(close(t.accel, 0.02 * 2.25)); // 0.045
                                              // 0.796 − (0.05 + 0.02 + 0.004 + 0.005 + 0.04 + 0.02 + 0.045) = 0.796 − 0.184
        assert!(close(t.total(), alive - 0.184), "{}", t.total());
        // A flat bonus pays c0 whatever the speed.
        let flat = RewardConfig {
            alive_for_progress: false,
            ..c
        };
        assert!(close(RewardTerms::compute(&flat, 10.0, &x).total(), 0.816));
        // Faster than v0 earns no more; backwards or stopped earns nothing.
        let fast = RewardInputs {
            speed: 15.0,
            heading: 0.0,
            ..x
        };
        assert!(close(RewardTerms::compute(&c, 10.0, &fast).alive, 1.0));
        let parked = RewardInputs { speed: 0.0, ..x };
        assert_eq!(RewardTerms::compute(&c, 10.0, &parked).alive, 0.0);
    }

    #[test]
    fn the_floor_bounds_the_reward_from_below_and_nothing_else() {
        let mut c = Scenario::ring().reward;
        // Stopped across the road: heading π/2, speed 0.
        let x = RewardInputs {
            heading: std::f64::consts::FRAC_PI_2,
            speed: 0.0,
            ..Default::default()
        };
        c.floor = None;
        // Stopped, so no alive bonus for progress: 0 − (2 (π/2)² + 0.01·100) = −5.93
        let raw = -(2.0 * std::f64::consts::FRAC_PI_2.powi(2) + 1.0);
        assert!((RewardTerms::compute(&c, 10.0, &x).total() - raw).abs() < 1e-12);
        c.floor = Some(0.0);
        assert_eq!(RewardTerms::compute(&c, 10.0, &x).total(), 0.0);
        // Above the floor the reward is untouched.
        let good = RewardInputs {
            lateral: 0.5,
            speed: 10.0,
            ..Default::default()
        };
        assert!((RewardTerms::compute(&c, 10.0, &good).total() - 0.95).abs() < 1e-12);
    }

    #[test]
    fn perfect_driving_earns_the_alive_bonus() {
        let c = Scenario::ring().reward;
        let x = RewardInputs {
            speed: 10.0,
            ..Default::default()
        };
        assert_eq!(RewardTerms::compute(&c, 10.0, &x).total(), c.alive);
    }
}
