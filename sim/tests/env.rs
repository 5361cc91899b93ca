//! Behaviour of the environment as a user sees it: the env checker over every shipped
//! scenario, episode ends, batching, the camera.

use sim::env::{Car, StartState, World};
use sim::lighting::LightingDraw;
use sim::policy::{LaneFollow, Policy};
use sim::render::{IMAGE_BYTES, IMAGE_SIZE};
use sim::scenario::{self, DynamicsModel, Scenario};
use sim::world::Building;
use sim::{check_env, Action, DrivingEnv, Env, EnvError, VecEnv};
use std::sync::Arc;

fn noon_start(lateral: f64) -> StartState {
    StartState {
        s: 40.0,
        lateral,
        heading_error: 0.0,
        speed: 10.0,
        lighting: LightingDraw {
            start_hour: 12.0,
            sun_intensity: 1.0,
            ambient: 0.35,
        },
    }
}

fn mean_level(image: &[u8]) -> f64 {
    image.iter().map(|&b| b as f64).sum::<f64>() / image.len() as f64
}

#[test]
fn check_env_passes_on_every_shipped_scenario() {
    let dir = scenario::scenarios_dir();
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let loaded = scenario::load_file(&path).unwrap_or_else(|e| panic!("{e}"));
        let mut env = DrivingEnv::from_loaded(&loaded).unwrap();
        let report = check_env(&mut env, 200).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(report.steps, 200);
        checked += 1;
    }
    assert!(checked >= 1, "no scenario files in {}", dir.display());
}

/// Every shipped scenario, by its file.
fn shipped() -> Vec<(std::path::PathBuf, Scenario)> {
    let mut out: Vec<_> = std::fs::read_dir(scenario::scenarios_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| {
            let sc = scenario::load_file(&p).unwrap_or_else(|e| panic!("{e}"));
            (p, sc.scenario)
        })
        .collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// The lane-follow controller drives a whole episode on each shipped scenario without
/// leaving the road or touching anything: each is drivable. Physics only, no camera.
#[test]
fn lane_follow_completes_an_episode_on_every_shipped_scenario() {
    let all = shipped();
    assert!(all.len() >= 7, "{} scenarios", all.len());
    for (path, sc) in all {
        let mut car = Car::new(World::new(&sc));
        let mut policy = LaneFollow::new(&sc);
        for seed in [sc.train_seed(0), sc.eval_seeds()[0]] {
            let mut info = car.reset(seed);
            let (mut steps, mut abs_lat, mut worst) = (0u32, 0.0, 0.0f64);
            loop {
                let (_, terminated, truncated) = car.advance(&policy.act(&info)).unwrap();
                info = *car.info();
                steps += 1;
                abs_lat += info.lateral_error_m.abs();
                worst = worst.max(info.lateral_error_m.abs());
                assert!(
                    !terminated,
                    "{}: seed {seed}: ended at step {steps} (off road {}, collision {}) at s = {:.1} m",
                    path.display(),
                    info.off_road,
                    info.collision,
                    info.arc_length_m
                );
                if truncated {
                    break;
                }
            }
            assert_eq!(steps, sc.task.max_steps);
            let mean = abs_lat / steps as f64;
            eprintln!(
                "{}: seed {seed}: mean |y| {mean:.3} m, worst {worst:.2} m",
                path.display()
            );
            assert!(mean < 0.3, "{}: mean |y| {mean:.3} m", path.display());
        }
    }
}

#[test]
fn check_env_passes_with_the_bicycle_model() {
    let mut sc = Scenario::ring();
    sc.vehicle.model = DynamicsModel::Bicycle;
    check_env(&mut DrivingEnv::new(&sc).unwrap(), 200).unwrap();
}

#[test]
fn lane_follow_drives_a_whole_episode_in_lane() {
    for model in [DynamicsModel::Rapier, DynamicsModel::Bicycle] {
        let mut sc = Scenario::ring();
        sc.vehicle.model = model;
        let mut car = Car::new(World::new(&sc));
        let mut policy = LaneFollow::new(&sc);
        for seed in 0..3 {
            let mut info = car.reset(seed);
            let (mut steps, mut abs_lat) = (0, 0.0);
            loop {
                let (_, terminated, truncated) = car.advance(&policy.act(&info)).unwrap();
                info = *car.info();
                steps += 1;
                abs_lat += info.lateral_error_m.abs();
                assert!(
                    !terminated,
                    "{model:?} seed {seed}: left the road at step {steps}"
                );
                if truncated {
                    break;
                }
            }
            assert_eq!(steps, sc.task.max_steps);
            let mean = abs_lat / steps as f64;
            // The controller's own figure is ~0.015 m; the start offset is up to 0.5 m.
            assert!(mean < 0.05, "{model:?} seed {seed}: mean |y| {mean:.3} m");
            assert!((info.speed_mps - sc.task.v0_mps).abs() < 0.5);
        }
    }
}

#[test]
fn steering_off_the_road_terminates() {
    let sc = Scenario::ring();
    let mut car = Car::new(World::new(&sc));
    car.reset(3);
    let mut ended = None;
    for i in 0..400 {
        let (reward, terminated, truncated) = car
            .advance(&Action {
                accel: 0.0,
                steer: 0.3,
            })
            .unwrap();
        assert!(reward.is_finite());
        if terminated || truncated {
            ended = Some((i, terminated, truncated));
            break;
        }
    }
    let (_, terminated, truncated) = ended.expect("the car never left the road");
    assert!(terminated && !truncated);
    assert!(car.info().off_road && car.info().edge_distance_m < 0.0);
    assert!(matches!(
        car.advance(&Action::default()),
        Err(EnvError::EpisodeOver)
    ));
}

#[test]
fn standing_still_for_the_stall_time_terminates() {
    let sc = Scenario::ring();
    let (speed, after) = (
        sc.task.stall_speed_mps.unwrap(),
        sc.task.stall_after_s.unwrap(),
    );
    let mut car = Car::new(World::new(&sc));
    car.reset(5);
    let mut first_slow = None;
    let mut ended = None;
    for i in 0..400u32 {
        // Full brake, wheels straight: the car stops in its lane without leaving the road.
        let (_, terminated, truncated) = car
            .advance(&Action {
                accel: -4.0,
                steer: 0.0,
            })
            .unwrap();
        if first_slow.is_none() && car.info().speed_mps < speed {
            first_slow = Some(i);
        }
        if terminated || truncated {
            ended = Some((i, terminated));
            break;
        }
    }
    let (end, terminated) = ended.expect("a parked car never stalled");
    assert!(terminated && car.info().stalled && !car.info().off_road);
    // Exactly stall_after_s / dt slow steps, counting the first one.
    let slow_steps = end - first_slow.unwrap() + 1;
    assert_eq!(slow_steps, (after / sc.task.dt_s).round() as u32);

    // Without the setting the same car stands until the time limit.
    let mut sc = Scenario::ring();
    sc.task.stall_speed_mps = None;
    sc.task.stall_after_s = None;
    sc.task.max_steps = 300;
    let mut car = Car::new(World::new(&sc));
    car.reset(5);
    for _ in 0..299 {
        let (_, terminated, truncated) = car
            .advance(&Action {
                accel: -4.0,
                steer: 0.0,
            })
            .unwrap();
        assert!(!terminated && !truncated && !car.info().stalled);
    }
}

#[test]
fn max_steps_truncates() {
    let mut sc = Scenario::ring();
    sc.task.max_steps = 30;
    let mut car = Car::new(World::new(&sc));
    let mut policy = LaneFollow::new(&sc);
    let mut info = car.reset(0);
    for i in 1..=30 {
        let (_, terminated, truncated) = car.advance(&policy.act(&info)).unwrap();
        info = *car.info();
        assert!(!terminated);
        assert_eq!(truncated, i == 30, "step {i}");
    }
}

#[test]
fn hitting_a_building_ends_the_episode() {
    for model in [DynamicsModel::Rapier, DynamicsModel::Bicycle] {
        let mut sc = Scenario::ring();
        sc.vehicle.model = model;
        let base = World::new(&sc);
        // A building across the lane ahead: validation forbids it in a file, a test may build it.
        let start = noon_start(0.0);
        let (centre, heading) = base.road.point_at(start.s + 15.0, base.road.lane_offset(0));
        let wall = Building {
            centre,
            heading: heading + std::f64::consts::FRAC_PI_2,
            length: 3.0,
            depth: 2.0,
            height: 5.0,
            colour: [0.5; 3],
        };
        let world = Arc::new(World {
            scenario: sc.clone(),
            road: base.road.clone(),
            buildings: vec![wall],
            obstacles: vec![],
        });
        let mut car = Car::new(world);
        let mut policy = LaneFollow::new(&sc);
        let mut info = car.reset_to(&start, 0);
        let mut ended = false;
        for _ in 0..60 {
            let (_, terminated, _) = car.advance(&policy.act(&info)).unwrap();
            info = *car.info();
            if terminated {
                ended = true;
                break;
            }
        }
        assert!(ended, "{model:?}: drove through the building");
        assert!(
            car.info().collision && !car.info().off_road,
            "{model:?}: {:?}",
            car.info()
        );
    }
}

#[test]
fn bad_actions_are_rejected_or_clipped() {
    let mut env = DrivingEnv::new(&Scenario::ring()).unwrap();
    assert!(matches!(
        env.step(&Action::default()),
        Err(EnvError::NotReset)
    ));
    env.reset(0).unwrap();
    for (accel, steer) in [
        (f64::NAN, 0.0),
        (0.0, f64::INFINITY),
        (f64::NEG_INFINITY, f64::NAN),
    ] {
        let err = env.step(&Action { accel, steer }).unwrap_err();
        assert!(matches!(err, EnvError::InvalidAction { .. }), "{err}");
    }
    // Out of bounds: clipped to [−4, 2] m/s² and [−0.4, 0.4] rad, the clip reported.
    let step = env
        .step(&Action {
            accel: 50.0,
            steer: -3.0,
        })
        .unwrap();
    assert!(step.info.accel_clipped && step.info.steer_clipped);
    // ... and rate-limited: 20 m/s³ and 1.5 rad/s over 0.05 s.
    assert!((step.info.applied_accel_mps2 - 1.0).abs() < 1e-12);
    assert!((step.info.applied_steer_rad + 0.075).abs() < 1e-12);
    let step = env
        .step(&Action {
            accel: 0.5,
            steer: 0.0,
        })
        .unwrap();
    assert!(!step.info.accel_clipped && !step.info.steer_clipped);
}

#[test]
fn vec_env_matches_single_envs_and_auto_resets() {
    let mut sc = Scenario::ring();
    sc.task.max_steps = 5;
    let n = 3;
    let base = 100;
    let mut venv = VecEnv::new(&sc, n).unwrap();
    let first = venv.reset(base).unwrap();
    let mut single = DrivingEnv::new(&sc).unwrap();
    for (i, (obs, info)) in first.iter().enumerate() {
        let (expected, _) = single.reset(base + i as u64).unwrap();
        assert_eq!(info.seed, base + i as u64);
        assert!(obs.is_first);
        assert_eq!(
            obs.image, expected.image,
            "env {i}: batched frame differs from a single render"
        );
    }
    let actions = vec![Action::default(); n];
    for t in 1..=5 {
        let steps = venv.step(&actions).unwrap();
        assert!(steps
            .iter()
            .all(|s| s.truncated == (t == 5) && !s.obs.is_first));
    }
    // The step after an episode's end starts the next one: seed base + i + n, reward 0.
    let steps = venv.step(&actions).unwrap();
    for (i, s) in steps.iter().enumerate() {
        assert!(s.obs.is_first && s.reward == 0.0 && !s.terminated && !s.truncated);
        assert_eq!(s.info.seed, base + (i + n) as u64);
        let (expected, _) = single.reset(base + (i + n) as u64).unwrap();
        assert_eq!(s.obs.image, expected.image);
    }
    assert!(matches!(
        venv.step(&[
            Action {
                accel: f64::NAN,
                steer: 0.0
            },
            Action::default(),
            Action::default()
        ]),
        Err(EnvError::InvalidAction { .. })
    ));
}

#[test]
fn skipping_frames_changes_nothing_but_the_frames() {
    // Action repeat draws only the last frame of a decision; the states, rewards and the
    // frame that is drawn must be those of an env that drew every step.
    let sc = Scenario::ring();
    let (mut every, mut skipping) = (DrivingEnv::new(&sc).unwrap(), DrivingEnv::new(&sc).unwrap());
    let (first, mut info) = every.reset(7).unwrap();
    assert_eq!(skipping.reset(7).unwrap().0, first);
    let mut policy = LaneFollow::new(&sc);
    for t in 0..40 {
        let action = policy.act(&info);
        let drawn = every.step(&action).unwrap();
        let blind = skipping.step_unrendered(&action).unwrap();
        assert!(blind.obs.image.is_empty());
        assert_eq!(
            (blind.reward, blind.terminated, blind.truncated, blind.info),
            (drawn.reward, drawn.terminated, drawn.truncated, drawn.info),
            "step {t}"
        );
        assert_eq!(blind.obs.state, drawn.obs.state);
        if t % 3 == 2 {
            let late = skipping.observe().unwrap();
            assert_eq!(
                late, drawn.obs,
                "frame of step {t}, drawn after skipped ones"
            );
        }
        info = drawn.info;
    }
}

#[test]
fn vec_env_without_camera_steps_like_the_one_with() {
    let mut sc = Scenario::ring();
    sc.task.max_steps = 4;
    let mut with = VecEnv::new(&sc, 2).unwrap();
    let mut without = VecEnv::without_camera(&sc, 2);
    let (a, b) = (with.reset(7).unwrap(), without.reset(7).unwrap());
    assert!(b.iter().all(|(o, _)| o.image.is_empty()));
    assert_eq!(a[1].1, b[1].1);
    let actions = [
        Action {
            accel: 1.0,
            steer: 0.1,
        },
        Action {
            accel: -2.0,
            steer: -0.2,
        },
    ];
    // Through an episode end and the auto-reset after it.
    for _ in 0..6 {
        let (a, b) = (
            with.step(&actions).unwrap(),
            without.step(&actions).unwrap(),
        );
        for (x, y) in a.iter().zip(&b) {
            assert!(y.obs.image.is_empty());
            assert_eq!(
                (&x.obs.state, x.obs.is_first),
                (&y.obs.state, y.obs.is_first)
            );
            assert_eq!(
                (x.reward, x.terminated, x.truncated),
                (y.reward, y.terminated, y.truncated)
            );
            assert_eq!(x.info, y.info);
        }
    }
}

#[test]
fn frames_vary_and_dawn_is_darker_than_noon() {
    let mut env = DrivingEnv::new(&Scenario::ring()).unwrap();
    let (noon, _) = env.reset_to(&noon_start(0.0)).unwrap();
    assert_eq!(noon.image.len(), IMAGE_BYTES);
    assert!(
        noon.image.iter().any(|&b| b != noon.image[0]),
        "constant frame"
    );
    let mut dawn_start = noon_start(0.0);
    dawn_start.lighting.start_hour = 6.5;
    let (dawn, _) = env.reset_to(&dawn_start).unwrap();
    let (d, n) = (mean_level(&dawn.image), mean_level(&noon.image));
    assert!(d < 0.85 * n, "dawn mean {d:.1} vs noon {n:.1}");
    // Frames change as the car moves.
    env.reset_to(&noon_start(0.0)).unwrap();
    let later = (0..20)
        .map(|_| env.step(&Action::default()).unwrap())
        .last()
        .unwrap();
    assert_ne!(later.obs.image, noon.image);
}

/// Mean column of painted-line pixels (bright, unsaturated) in the lower half of a frame,
/// restricted to one side.
fn paint_column(image: &[u8], right_half: bool) -> f64 {
    let size = IMAGE_SIZE as usize;
    let (mut sum, mut count) = (0.0, 0.0);
    for y in size / 2..size {
        for x in 0..size {
            if (x >= size / 2) != right_half {
                continue;
            }
            let p = &image[(y * size + x) * 3..][..3];
            let (lo, hi) = (*p.iter().min().unwrap(), *p.iter().max().unwrap());
            if lo > 150 && hi - lo < 40 {
                sum += x as f64;
                count += 1.0;
            }
        }
    }
    assert!(count > 3.0, "no lane paint found");
    sum / count
}

#[test]
fn lane_markings_appear_where_the_geometry_says() {
    let mut env = DrivingEnv::new(&Scenario::ring()).unwrap();
    let (centred, _) = env.reset_to(&noon_start(0.0)).unwrap();
    let (left, _) = env.reset_to(&noon_start(1.0)).unwrap();
    // Moving left brings the car nearer the dashed centre line (on its left) and away from
    // the solid right edge: both move right in the image.
    let (cl, cr) = (
        paint_column(&centred.image, false),
        paint_column(&centred.image, true),
    );
    let (ll, lr) = (
        paint_column(&left.image, false),
        paint_column(&left.image, true),
    );
    assert!(ll > cl + 1.0, "centre line: {cl:.1} → {ll:.1}");
    assert!(lr > cr + 1.0, "right edge: {cr:.1} → {lr:.1}");
    // A mirror-image move (to the right) shifts both the other way.
    let (right, _) = env.reset_to(&noon_start(-1.0)).unwrap();
    assert!(paint_column(&right.image, false) < cl - 1.0);
    assert!(paint_column(&right.image, true) < cr - 1.0);
}

/// Compares a frame against the committed reference by mean absolute error: exact bits are
/// not expected across drivers (lavapipe vs a GPU), but the picture must be the same.
/// `UPDATE_REFERENCE=1 cargo test` rewrites the reference.
#[test]
fn camera_frame_matches_the_reference_image() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/ring_reference.png");
    let mut env = DrivingEnv::new(&Scenario::ring()).unwrap();
    let (obs, _) = env.reset_to(&noon_start(0.3)).unwrap();
    let size = IMAGE_SIZE;
    let actual = image::RgbImage::from_raw(size, size, obs.image.clone()).unwrap();
    if std::env::var_os("UPDATE_REFERENCE").is_some() {
        actual.save(&path).unwrap();
    }
    let reference = image::open(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (UPDATE_REFERENCE=1 writes it)", path.display()))
        .to_rgb8();
    let mae = reference
        .as_raw()
        .iter()
        .zip(actual.as_raw())
        .map(|(&a, &b)| (a as f64 - b as f64).abs())
        .sum::<f64>()
        / obs.image.len() as f64;
    if mae > 3.0 {
        let out = std::env::temp_dir();
        actual.save(out.join("ring_reference-actual.png")).unwrap();
        let diff = image::RgbImage::from_fn(size, size, |x, y| {
            let (a, b) = (reference.get_pixel(x, y), actual.get_pixel(x, y));
            image::Rgb([0, 1, 2].map(|k| (a[k] as i16 - b[k] as i16).unsigned_abs().min(255) as u8))
        });
        diff.save(out.join("ring_reference-difference.png"))
            .unwrap();
        panic!(
            "mean abs error {mae:.2}/255 > 3 (see {}/ring_reference-*.png)",
            out.display()
        );
    }
}

/// Every camera of a 16-env batch draws the bytes a lone camera draws, at every step of
/// random driving (different poses, hours and distances in every frame). Tiles of a shared
/// atlas once differed from a lone frame by an edge pixel now and then.
#[test]
fn every_frame_of_a_16_env_batch_is_a_lone_cameras_frame() {
    let mut sc = Scenario::ring();
    sc.task.max_steps = 40;
    let n = 16;
    let base = 7;
    let mut venv = VecEnv::new(&sc, n).unwrap();
    let mut singles: Vec<DrivingEnv> = (0..n).map(|_| DrivingEnv::new(&sc).unwrap()).collect();
    let first = venv.reset(base).unwrap();
    for (i, (obs, _)) in first.iter().enumerate() {
        let (lone, _) = singles[i].reset(base + i as u64).unwrap();
        assert_same_frame(&obs.image, &lone.image, &format!("env {i}, first frame"));
    }
    let spec = venv.spec();
    let mut policies: Vec<sim::policy::RandomPolicy> = (0..n)
        .map(|i| sim::policy::RandomPolicy::new(&spec, 1000 + i as u64))
        .collect();
    let mut infos: Vec<sim::Info> = first.into_iter().map(|(_, info)| info).collect();
    let mut compared = 0;
    for t in 0..20 {
        let actions: Vec<Action> = policies
            .iter_mut()
            .zip(&infos)
            .map(|(p, info)| p.act(info))
            .collect();
        let steps = venv.step(&actions).unwrap();
        for (i, s) in steps.iter().enumerate() {
            if s.obs.is_first {
                // The batch auto-reset this env: the lone one follows it onto the same seed.
                let (lone, _) = singles[i].reset(s.info.seed).unwrap();
                assert_same_frame(
                    &s.obs.image,
                    &lone.image,
                    &format!("env {i}, step {t}, reset"),
                );
            } else {
                let lone = singles[i].step(&actions[i]).unwrap();
                assert_eq!(s.reward, lone.reward, "env {i}, step {t}: reward");
                assert_same_frame(&s.obs.image, &lone.obs.image, &format!("env {i}, step {t}"));
            }
            compared += 1;
        }
        infos = steps.into_iter().map(|s| s.info).collect();
    }
    assert_eq!(compared, 20 * n);
}

/// Frames compared byte for byte, reported by how many pixels differ and where the first is.
fn assert_same_frame(batched: &[u8], lone: &[u8], what: &str) {
    assert_eq!(batched.len(), lone.len(), "{what}: frame sizes");
    let differ: Vec<usize> = (0..batched.len() / 3)
        .filter(|&p| batched[3 * p..3 * p + 3] != lone[3 * p..3 * p + 3])
        .collect();
    if let Some(&p) = differ.first() {
        let side = IMAGE_SIZE as usize;
        panic!(
            "{what}: {} pixel(s) of the batched frame differ from the lone camera's, the first \
             at (x {}, y {}): {:?} against {:?}",
            differ.len(),
            p % side,
            p / side,
            &batched[3 * p..3 * p + 3],
            &lone[3 * p..3 * p + 3]
        );
    }
}
