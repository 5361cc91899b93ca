//! Physics invariants of both dynamics models.

use super::*;
use crate::scenario::{DynamicsModel, Scenario};

const DT: f64 = 0.05;

fn car(model: DynamicsModel, buildings: &[Building]) -> Box<dyn Dynamics> {
    let mut cfg = Scenario::ring().vehicle;
    cfg.model = model;
    make_dynamics(&cfg, buildings)
}

fn run(c: &mut dyn Dynamics, accel: f64, steer: f64, seconds: f64) -> Vec<VehicleState> {
    (0..(seconds / DT).round() as usize)
        .map(|_| {
            c.step(accel, steer, DT);
            c.state()
        })
        .collect()
}

/// Radius of the circle through three points.
fn circumradius(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let d = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]);
    let (ab, bc, ca) = (d(a, b), d(b, c), d(c, a));
    let cross = ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])).abs();
    ab * bc * ca / (2.0 * cross)
}

/// Steady-state yaw rate, speed and path radius under constant inputs (after 6 s settling).
fn steady_turn(model: DynamicsModel, steer: f64, speed: f64) -> (f64, f64, f64) {
    let mut c = car(model, &[]);
    c.reset([0.0, 0.0], 0.0, speed);
    let states = run(c.as_mut(), 0.0, steer, 12.0);
    let tail = &states[120..];
    let n = tail.len();
    let omega = tail.iter().map(|s| s.yaw_rate).sum::<f64>() / n as f64;
    let v = tail.iter().map(|s| s.v_long.hypot(s.v_lat)).sum::<f64>() / n as f64;
    let r = circumradius(tail[0].position, tail[n / 2].position, tail[n - 1].position);
    (omega, v, r)
}

#[test]
fn zero_steer_drives_straight() {
    for model in [DynamicsModel::Rapier, DynamicsModel::Bicycle] {
        let mut c = car(model, &[]);
        c.reset([0.0, 0.0], 0.3, 10.0);
        let states = run(c.as_mut(), 0.0, 0.0, 10.0);
        let last = states.last().unwrap();
        let max_omega = states[20..]
            .iter()
            .map(|s| s.yaw_rate.abs())
            .fold(0.0, f64::max);
        assert!(max_omega < 0.01, "{model:?}: |ω| reached {max_omega}");
        assert!(
            (last.heading - 0.3).abs() < 0.01,
            "{model:?}: heading {}",
            last.heading
        );
        // 10 s at ~10 m/s along heading 0.3 rad: ~100 m, sideways drift under 0.5 m.
        let (c0, s0) = (0.3f64.cos(), 0.3f64.sin());
        let along = last.position[0] * c0 + last.position[1] * s0;
        let across = -last.position[0] * s0 + last.position[1] * c0;
        assert!((along - 100.0).abs() < 5.0, "{model:?}: travelled {along}");
        assert!(across.abs() < 0.5, "{model:?}: drifted {across}");
        assert!(last.slip().abs() < 0.01);
    }
}

/// In a steady turn the chassis rotates once per lap: ω = v/R exactly, whatever the tyres
/// do. We measure R from the path itself; the residual comes from the chassis' suspension
/// bounce and the discrete path samples, so a 2 % tolerance is ample.
#[test]
fn steady_turn_yaw_rate_matches_v_over_r() {
    for model in [DynamicsModel::Rapier, DynamicsModel::Bicycle] {
        let (omega, v, r) = steady_turn(model, 0.08, 10.0);
        let expected = v / r;
        assert!(omega > 0.0, "{model:?}: positive steer turns left");
        assert!(
            (omega - expected).abs() / expected < 0.02,
            "{model:?}: ω {omega:.4} vs v/R {expected:.4} (v {v:.2}, R {r:.1})"
        );
        // And the turn is the one that steering angle asks for, to first order:
        // kinematic R = L/tan δ = 32.4 m; understeer makes it somewhat wider.
        assert!(r > 30.0 && r < 45.0, "{model:?}: R {r}");
    }
}

/// The two models share wheelbase and mass but not tyres: rapier's ray-cast wheels cancel
/// lateral slip almost completely (near-kinematic), the bicycle model's linear tyres
/// understeer by m(l_r C_r − l_f C_f)/(L C_f C_r) · v² ≈ 4 % at 10 m/s. On a gentle turn
/// their yaw rates must agree within 8 %.
#[test]
fn rapier_and_bicycle_agree_on_a_gentle_turn() {
    let (w_rapier, _, r_rapier) = steady_turn(DynamicsModel::Rapier, 0.04, 10.0);
    let (w_bicycle, _, r_bicycle) = steady_turn(DynamicsModel::Bicycle, 0.04, 10.0);
    let rel = (w_rapier - w_bicycle).abs() / w_bicycle;
    assert!(
        rel < 0.08,
        "rapier ω {w_rapier:.4} (R {r_rapier:.1}) vs bicycle ω {w_bicycle:.4} (R {r_bicycle:.1}): {:.1} %",
        rel * 100.0
    );
}

#[test]
fn braking_stops_without_reversing() {
    for model in [DynamicsModel::Rapier, DynamicsModel::Bicycle] {
        let mut c = car(model, &[]);
        c.reset([0.0, 0.0], 0.0, 10.0);
        let states = run(c.as_mut(), -4.0, 0.0, 6.0);
        // The body may rock on its suspension as it stops, but never rolls backwards.
        let furthest = states
            .iter()
            .map(|s| s.position[0])
            .fold(f64::MIN, f64::max);
        let last_x = states.last().unwrap().position[0];
        assert!(
            furthest - last_x < 0.02,
            "{model:?}: rolled back {} m",
            furthest - last_x
        );
        let last = states.last().unwrap();
        assert!(
            last.v_long.abs() < 0.05,
            "{model:?}: still at {}",
            last.v_long
        );
        // At rest the slip angle is that of the settling noise over 1 m/s, not anywhere in ±π.
        for s in &states[states.len() - 20..] {
            assert!(
                s.slip().abs() < 0.05,
                "{model:?}: slip {} at rest",
                s.slip()
            );
        }
        // v²/(2a) = 12.5 m; allow for the suspension settling and the friction budget.
        assert!(
            last.position[0] > 10.0 && last.position[0] < 16.0,
            "{model:?}: stopped after {} m",
            last.position[0]
        );
    }
}

#[test]
fn acceleration_command_is_tracked() {
    for model in [DynamicsModel::Rapier, DynamicsModel::Bicycle] {
        let mut c = car(model, &[]);
        c.reset([0.0, 0.0], 0.0, 5.0);
        run(c.as_mut(), 0.0, 0.0, 1.0);
        let v0 = c.state().v_long;
        run(c.as_mut(), 1.5, 0.0, 2.0);
        let gained = c.state().v_long - v0;
        assert!(
            (gained - 3.0).abs() < 0.3,
            "{model:?}: gained {gained} m/s, expected 3"
        );
    }
}

#[test]
fn driving_into_a_building_is_a_collision() {
    let wall = Building {
        centre: [30.0, 0.0],
        heading: std::f64::consts::FRAC_PI_2,
        length: 10.0,
        depth: 4.0,
        height: 8.0,
        colour: [0.5; 3],
    };
    for model in [DynamicsModel::Rapier, DynamicsModel::Bicycle] {
        let mut c = car(model, &[wall]);
        c.reset([0.0, 0.0], 0.0, 10.0);
        let mut hit_at = None;
        for i in 0..80 {
            c.step(0.0, 0.0, DT);
            if c.collided() {
                hit_at = Some(i);
                break;
            }
        }
        // Front bumper (2.2 m ahead of the CG) meets the wall face (28 m) after ~25.8 m: step ~51.
        let i = hit_at.unwrap_or_else(|| panic!("{model:?}: never hit the wall"));
        assert!((45..=56).contains(&i), "{model:?}: hit at step {i}");
        assert!(c.state().position[0] < 28.0, "{model:?}: tunnelled");
    }
}

#[test]
fn same_inputs_give_identical_bits() {
    for model in [DynamicsModel::Rapier, DynamicsModel::Bicycle] {
        let trace = || {
            let mut c = car(model, &[]);
            c.reset([1.0, 2.0], 0.5, 9.0);
            (0..100)
                .map(|i| {
                    c.step((i as f64 * 0.1).sin(), 0.1 * (i as f64 * 0.05).cos(), DT);
                    let s = c.state();
                    (
                        s.position[0].to_bits(),
                        s.position[1].to_bits(),
                        s.yaw_rate.to_bits(),
                    )
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(trace(), trace(), "{model:?}");
    }
}

#[test]
fn reset_forgets_the_previous_episode() {
    let mut c = car(DynamicsModel::Rapier, &[]);
    c.reset([0.0, 0.0], 0.0, 10.0);
    let first = run(c.as_mut(), 0.5, 0.1, 3.0);
    run(c.as_mut(), -2.0, -0.3, 4.0);
    c.reset([0.0, 0.0], 0.0, 10.0);
    let second = run(c.as_mut(), 0.5, 0.1, 3.0);
    assert_eq!(first, second);
}

#[test]
fn slip_angle_is_the_usual_one_while_moving_and_bounded_at_rest() {
    let state = |v_long: f64, v_lat: f64| VehicleState {
        position: [0.0; 2],
        heading: 0.0,
        v_long,
        v_lat,
        yaw_rate: 0.0,
        body_translation: [0.0; 3],
        body_rotation: [0.0, 0.0, 0.0, 1.0],
    };
    // Moving: β = atan(v_lat / v_long).
    assert!((state(10.0, 1.0).slip() - 0.1f64.atan()).abs() < 1e-12);
    // At rest with a sliver of backward and sideways noise: atan2 alone would give ≈ ±π.
    let parked = state(-1e-4, 1e-4);
    assert!(parked.slip().abs() < 1e-3, "parked slip {}", parked.slip());
    // Sliding sideways at walking pace stays a large slip, as it should.
    assert!((state(0.0, 1.0).slip() - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
}
