//! Reference lines: the lane-follow controller and the Gaussian random policy (`sim`'s
//! scripted policies, acting on ground truth every control step) under the same protocol
//! as the agents: the run's evaluation seeds and episode count. No camera is needed, so
//! they run on the car alone.

use crate::run::job::eval::mean_std;
use crate::run::plan::scenario_eval_seed;
use sim::env::{Car, World};
use sim::policy::{LaneFollow, Policy, RandomPolicy};

/// The scripted policies the report draws beside the agents.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReferencePolicy {
    /// Stanley steering and a speed P-controller: the return threshold's default basis.
    LaneFollow,
    /// Seeded Gaussian actions: the floor.
    Random,
}

impl ReferencePolicy {
    /// In the order the report lists them.
    pub const ALL: [ReferencePolicy; 2] = [ReferencePolicy::LaneFollow, ReferencePolicy::Random];

    /// The name in `summary.md` and the plots' legends.
    pub fn label(self) -> &'static str {
        match self {
            ReferencePolicy::LaneFollow => "lane-follow controller",
            ReferencePolicy::Random => "random policy",
        }
    }

    /// The name in `summary.csv`'s `algo` column.
    pub fn csv_name(self) -> &'static str {
        match self {
            ReferencePolicy::LaneFollow => "lane-follow-controller",
            ReferencePolicy::Random => "random-policy",
        }
    }

    fn policy(self, scenario: &sim::Scenario, world: &World, seed: u64) -> Box<dyn Policy> {
        match self {
            ReferencePolicy::LaneFollow => Box::new(LaneFollow::new(scenario)),
            ReferencePolicy::Random => Box::new(RandomPolicy::new(&world.spec(), seed)),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    pub policy: ReferencePolicy,
    pub return_mean: f64,
    pub return_std: f64,
    pub lateral_mean_m: f64,
    pub lateral_std_m: f64,
}

/// Every [`ReferencePolicy`] on `scenario`, in [`ReferencePolicy::ALL`] order.
pub fn references(scenario: &sim::Scenario, episodes: u32) -> anyhow::Result<Vec<Reference>> {
    let world = World::new(scenario);
    let mut out = Vec::new();
    for which in ReferencePolicy::ALL {
        let (mut returns, mut laterals) = (Vec::new(), Vec::new());
        for i in 0..episodes {
            let seed = scenario_eval_seed(scenario, i as u64);
            let mut policy = which.policy(scenario, &world, seed);
            let mut car = Car::new(std::sync::Arc::clone(&world));
            let mut info = car.reset(seed);
            let (mut ret, mut lat, mut n) = (0.0, 0.0, 0u64);
            loop {
                let action = policy.act(&info);
                let (r, terminated, truncated) = car.advance(&action)?;
                info = *car.info();
                ret += r;
                lat += info.lateral_error_m.abs();
                n += 1;
                if terminated || truncated {
                    break;
                }
            }
            returns.push(ret);
            laterals.push(lat / n.max(1) as f64);
        }
        let (return_mean, return_std) = mean_std(&returns);
        let (lateral_mean_m, lateral_std_m) = mean_std(&laterals);
        out.push(Reference {
            policy: which,
            return_mean,
            return_std,
            lateral_mean_m,
            lateral_std_m,
        });
    }
    Ok(out)
}
