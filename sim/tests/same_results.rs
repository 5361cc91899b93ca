//! Speed work on the world's spatial queries must not change a bit of what an env returns:
//! episodes on the ring and on scenarios with obstacles (both vehicle models, buildings packed
//! against the obstacles, a car driven into one) are hashed step by step and compared with
//! `data/same_results.txt`, which the code before that work wrote.
//!
//! `SIM_WRITE_SAME_RESULTS=1 cargo test --release -p sim --test same_results` rewrites the
//! fixture: only for a change that is meant to change results.

use sim::policy::{LaneFollow, Policy};
use sim::scenario::{self, DynamicsModel, ObstacleConfig, Range, Scenario};
use sim::{Action, DrivingEnv, Env, Info};

const FIXTURE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/same_results.txt");

/// FNV-1a, 64 bit: a hash fixed by its definition, unlike std's, so the fixture stays valid.
#[derive(Clone, Copy)]
struct Fnv(u64);

impl Fnv {
    fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn add(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// The scenarios compared: named for the fixture's lines.
fn cases() -> Vec<(&'static str, Scenario)> {
    let load = |name: &str| scenario::load(name).unwrap().scenario;
    let ring = load("ring");
    let obstacles = load("ring-obstacles");
    let mut bicycle = obstacles.clone();
    bicycle.vehicle.model = DynamicsModel::Bicycle;
    // Buildings right at the shoulder and close together: the obstacles there knock some out
    // of the layout, so the keep-clear test decides what is drawn and what can be hit.
    // The outer lane parked full, every 8 m, so a car steered left hits one of them.
    let mut packed = obstacles.clone();
    packed.buildings.setback_m = Range { min: 0.5, max: 1.5 };
    packed.buildings.spacing_m = Range { min: 6.0, max: 9.0 };
    let mut s = 4.0;
    while s < 310.0 {
        packed.obstacles.push(ObstacleConfig {
            s_m: s,
            lane: Some(1),
            offset_m: None,
            length_m: 4.4,
            width_m: 1.8,
            height_m: 1.5,
            heading_deg: 0.0,
        });
        s += 8.0;
    }
    let mut packed_bicycle = packed.clone();
    packed_bicycle.vehicle.model = DynamicsModel::Bicycle;
    vec![
        ("ring", ring),
        ("ring-obstacles", obstacles),
        ("ring-obstacles-bicycle", bicycle),
        ("packed", packed),
        ("packed-bicycle", packed_bicycle),
    ]
}

/// Everything a step returns, as bits.
fn hash_step(
    h: &mut Fnv,
    reward: f64,
    terminated: bool,
    truncated: bool,
    info: &Info,
    image: &[u8],
) {
    h.add(&reward.to_bits().to_le_bytes());
    h.add(&[terminated as u8, truncated as u8]);
    // Debug prints every field of `Info`, floats in their shortest exact form.
    h.add(format!("{info:?}").as_bytes());
    h.add(image);
}

/// One fixture line per episode: its scenario, seed, policy, step count, how it ended, hash.
fn episode(name: &str, env: &mut DrivingEnv, seed: u64, steer_left: bool) -> String {
    let (obs, info) = env.reset(seed).unwrap();
    let mut h = Fnv::new();
    h.add(format!("{info:?}").as_bytes());
    h.add(&obs.image);
    let mut policy = LaneFollow::new(&env.car().world().scenario);
    let mut info = info;
    let mut steps = 0;
    let mut end = "running";
    while steps < 150 {
        // Steering left from the inner lane runs into the parked cars of the outer lane.
        let action = if steer_left {
            Action {
                accel: 0.0,
                steer: 0.08,
            }
        } else {
            policy.act(&info)
        };
        let s = env.step(&action).unwrap();
        hash_step(
            &mut h,
            s.reward,
            s.terminated,
            s.truncated,
            &s.info,
            &s.obs.image,
        );
        for x in &s.obs.state {
            h.add(&x.to_bits().to_le_bytes());
        }
        info = s.info;
        steps += 1;
        if s.terminated || s.truncated {
            end = if info.collision {
                "collision"
            } else if info.off_road {
                "off_road"
            } else {
                "other"
            };
            break;
        }
    }
    let policy = if steer_left {
        "steer-left"
    } else {
        "lane-follow"
    };
    format!(
        "{name} seed={seed} {policy} steps={steps} end={end} hash={:016x}",
        h.0
    )
}

#[test]
fn episodes_are_bit_identical_to_the_fixture() {
    let mut lines = Vec::new();
    for (name, sc) in cases() {
        let mut env = DrivingEnv::new(&sc).unwrap();
        for seed in [0, 1] {
            lines.push(episode(name, &mut env, seed, false));
        }
        lines.push(episode(name, &mut env, 2, true));
    }
    let got = lines.join("\n") + "\n";
    if std::env::var_os("SIM_WRITE_SAME_RESULTS").is_some() {
        std::fs::write(FIXTURE, &got).unwrap();
    }
    let want = std::fs::read_to_string(FIXTURE).unwrap();
    assert_eq!(got, want, "episodes differ from {FIXTURE}");
    // The fixture covers the paths the spatial queries serve: a collision with an obstacle
    // under both models.
    for model in ["packed", "packed-bicycle"] {
        assert!(
            got.lines()
                .any(|l| l.starts_with(&format!("{model} ")) && l.contains("end=collision")),
            "no collision on {model}:\n{got}"
        );
    }
}
