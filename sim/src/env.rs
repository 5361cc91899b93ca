//! The seeded, Gymnasium-shaped environment: `reset(seed)`, `step(&action)`.

use crate::lighting::{light_at, LightingDraw};
use crate::render::mesh::build_scene;
use crate::render::{CameraView, RenderError, Renderer, IMAGE_BYTES, IMAGE_SIZE};
use crate::reward::{RewardInputs, RewardTerms};
use crate::road::{Frenet, Road};
use crate::scenario::{LoadedScenario, Scenario};
use crate::vehicle::{make_dynamics, rest_height, Dynamics};
use crate::world::{layout_buildings_around, place_obstacles, Building};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// Control input in physical units: longitudinal acceleration (m/s²) and front-wheel angle
/// (rad, positive steers left).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Action {
    pub accel: f64,
    pub steer: f64,
}

/// What the agent sees. `state` is ground truth for debugging and ablations only; the
/// paper's agents see the image alone.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Obs {
    /// 64×64×3 RGB, row-major from the top-left (HWC).
    pub image: Vec<u8>,
    /// See [`STATE_NAMES`].
    pub state: Vec<f32>,
    /// First observation of an episode.
    pub is_first: bool,
}

/// Names of the entries of [`Obs::state`].
pub const STATE_NAMES: [&str; 8] = [
    "lateral_m",
    "heading_error_rad",
    "speed_mps",
    "yaw_rate_radps",
    "slip_rad",
    "curvature_per_m",
    "steer_rad",
    "accel_mps2",
];

/// Observation and action spaces.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvSpec {
    /// Image height, width, channels.
    pub image_shape: [usize; 3],
    pub state_dim: usize,
    /// Action bounds `[accel, steer]`.
    pub action_low: [f64; 2],
    pub action_high: [f64; 2],
}

/// Diagnostics of one step; none of it is part of the agent's input.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Info {
    pub step: u32,
    pub seed: u64,
    pub lateral_error_m: f64,
    pub heading_error_rad: f64,
    pub speed_mps: f64,
    pub yaw_rate_radps: f64,
    pub slip_rad: f64,
    pub curvature_per_m: f64,
    pub arc_length_m: f64,
    pub edge_distance_m: f64,
    /// Acceleration and steering actually applied, after clipping and rate limits.
    pub applied_accel_mps2: f64,
    pub applied_steer_rad: f64,
    /// Whether the commanded action was outside the scenario's bounds and clipped.
    pub accel_clipped: bool,
    pub steer_clipped: bool,
    pub reward_terms: RewardTerms,
    pub off_road: bool,
    pub collision: bool,
    /// Slower than `task.stall_speed_mps` for `task.stall_after_s` (ends the episode).
    pub stalled: bool,
    pub hour: f64,
}

/// One field of [`Info`] by name, with how to read and write it.
#[derive(Clone, Copy)]
pub struct InfoField<T> {
    pub name: &'static str,
    pub get: fn(&Info) -> T,
    pub set: fn(&mut Info, T),
}

/// The table of some of [`Info`]'s fields, from their names (the names are the keys).
macro_rules! info_fields {
    ($t:ty: $($name:ident),* $(,)?) => {
        [$(InfoField::<$t> {
            name: stringify!($name),
            get: |i| i.$name,
            set: |i, x| i.$name = x,
        }),*]
    };
}

impl Info {
    /// The float fields, in declaration order: the one list that [`Info::numbers`] and the
    /// Python binding's `info` dict read.
    pub const FLOATS: [InfoField<f64>; 11] = info_fields!(f64:
        lateral_error_m,
        heading_error_rad,
        speed_mps,
        yaw_rate_radps,
        slip_rad,
        curvature_per_m,
        arc_length_m,
        edge_distance_m,
        applied_accel_mps2,
        applied_steer_rad,
        hour,
    );

    /// The flags, in declaration order.
    pub const FLAGS: [InfoField<bool>; 5] = info_fields!(bool:
        accel_clipped,
        steer_clipped,
        off_road,
        collision,
        stalled,
    );

    /// Every numeric field by name (the floats, then the reward terms), for finiteness checks
    /// and logs.
    pub fn numbers(&self) -> Vec<(&'static str, f64)> {
        let mut v: Vec<_> = Info::FLOATS
            .iter()
            .map(|f| (f.name, (f.get)(self)))
            .collect();
        v.extend(self.reward_terms.named());
        v
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub obs: Obs,
    pub reward: f64,
    /// The episode ended inside the task: the car left the road or hit a building or obstacle.
    pub terminated: bool,
    /// The episode hit `max_steps`.
    pub truncated: bool,
    pub info: Info,
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum EnvError {
    #[error("invalid action {action:?}: {reason}")]
    InvalidAction { action: Action, reason: String },
    #[error("step() called before reset()")]
    NotReset,
    #[error("step() called after the episode ended: call reset()")]
    EpisodeOver,
    #[error(transparent)]
    Render(#[from] RenderError),
}

/// A Gymnasium-shaped environment, seeded by construction.
pub trait Env {
    fn spec(&self) -> EnvSpec;
    fn reset(&mut self, seed: u64) -> Result<(Obs, Info), EnvError>;
    /// One step, with the camera frame of the state it ends in.
    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        let mut step = self.step_unrendered(action)?;
        step.obs = self.observe()?;
        Ok(step)
    }
    /// One step without drawing the camera: `obs.image` is empty, the rest is `step`'s.
    /// Action repeat takes it for the steps whose frame the agent never sees, since drawing
    /// is most of a step's cost; the next frame drawn is the same either way.
    fn step_unrendered(&mut self, action: &Action) -> Result<Step, EnvError>;
    /// The observation of the current state, drawn now, as a step ending here returns it.
    fn observe(&mut self) -> Result<Obs, EnvError>;
}

/// The static part of a scenario, built once and shared by every env of a batch.
pub struct World {
    pub scenario: Scenario,
    pub road: Road,
    pub buildings: Vec<Building>,
    /// Parked cars and other fixed boxes on the road or its shoulder.
    pub obstacles: Vec<Building>,
}

impl World {
    pub fn new(scenario: &Scenario) -> Arc<World> {
        let road = Road::from_config(&scenario.road);
        let obstacles = place_obstacles(&road, &scenario.obstacles);
        let buildings = layout_buildings_around(&road, &scenario.buildings, &obstacles);
        Arc::new(World {
            scenario: scenario.clone(),
            road,
            buildings,
            obstacles,
        })
    }

    /// Every fixed box the car can hit: buildings, then obstacles.
    pub fn solid_boxes(&self) -> Vec<Building> {
        self.buildings
            .iter()
            .chain(&self.obstacles)
            .copied()
            .collect()
    }

    pub fn spec(&self) -> EnvSpec {
        let t = &self.scenario.task;
        EnvSpec {
            image_shape: [IMAGE_SIZE as usize, IMAGE_SIZE as usize, 3],
            state_dim: STATE_NAMES.len(),
            action_low: [t.accel_mps2.min, t.steer_rad.min],
            action_high: [t.accel_mps2.max, t.steer_rad.max],
        }
    }

    /// A renderer for batches of up to `capacity` cameras of this world.
    pub fn renderer(&self, capacity: usize) -> Result<Renderer, RenderError> {
        let mesh = build_scene(
            &self.road,
            &self.scenario.road,
            &self.buildings,
            &self.obstacles,
        );
        Renderer::new(&mesh, &self.scenario.camera, capacity)
    }
}

/// Where and under what light an episode starts; drawn from the seed by [`Car::reset`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartState {
    /// Arc length along the road.
    pub s: f64,
    /// Offset from the target lane's centre, positive to the left.
    pub lateral: f64,
    pub heading_error: f64,
    pub speed: f64,
    pub lighting: LightingDraw,
}

impl StartState {
    /// The scenario's start distribution, sampled from `seed` alone.
    pub fn sample(world: &World, seed: u64) -> StartState {
        let sc = &world.scenario;
        let t = &sc.task;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        StartState {
            s: rng.random::<f64>() * world.road.length(),
            lateral: t.start_lateral_m.lerp(rng.random()),
            heading_error: t.start_heading_rad.lerp(rng.random()),
            speed: t.start_speed_mps.lerp(rng.random()),
            lighting: LightingDraw::sample(&sc.lighting, &mut rng),
        }
    }
}

/// One car in the world: everything of an env except the camera.
/// [`DrivingEnv`] and [`crate::vec_env::VecEnv`] add rendering on top.
pub struct Car {
    world: Arc<World>,
    dynamics: Box<dyn Dynamics>,
    lighting: LightingDraw,
    seed: u64,
    steps: u32,
    /// Consecutive steps below the stall speed.
    slow_steps: u32,
    applied: Action,
    info: Info,
    done: bool,
    started: bool,
}

impl Car {
    pub fn new(world: Arc<World>) -> Car {
        let dynamics = make_dynamics(&world.scenario.vehicle, &world.solid_boxes());
        Car {
            world,
            dynamics,
            lighting: LightingDraw {
                start_hour: 12.0,
                sun_intensity: 1.0,
                ambient: 0.3,
            },
            seed: 0,
            steps: 0,
            slow_steps: 0,
            applied: Action::default(),
            info: Info::default(),
            done: false,
            started: false,
        }
    }

    pub fn world(&self) -> &Arc<World> {
        &self.world
    }

    /// Starts an episode: start state and lighting are drawn from `seed` alone.
    pub fn reset(&mut self, seed: u64) -> Info {
        let start = StartState::sample(&self.world, seed);
        self.reset_to(&start, seed)
    }

    /// Starts an episode from an explicit state (`seed` is only recorded in `info`).
    pub fn reset_to(&mut self, start: &StartState, seed: u64) -> Info {
        self.lighting = start.lighting;
        let road = &self.world.road;
        let (p, road_heading) =
            road.point_at(start.s, road.lane_offset(road.target_lane) + start.lateral);
        self.dynamics
            .reset(p, road_heading + start.heading_error, start.speed);
        self.seed = seed;
        self.steps = 0;
        self.slow_steps = 0;
        self.applied = Action::default();
        self.done = false;
        self.started = true;
        self.info = self.measure(Action::default(), false, false);
        self.info
    }

    /// Advances one control step; returns reward, terminated, truncated.
    pub fn advance(&mut self, action: &Action) -> Result<(f64, bool, bool), EnvError> {
        if !self.started {
            return Err(EnvError::NotReset);
        }
        if self.done {
            return Err(EnvError::EpisodeOver);
        }
        if !action.accel.is_finite() || !action.steer.is_finite() {
            return Err(EnvError::InvalidAction {
                action: *action,
                reason: "acceleration and steering must be finite numbers".into(),
            });
        }
        let t = &self.world.scenario.task;
        let dt = t.dt_s;
        let command = Action {
            accel: t.accel_mps2.clamp(action.accel),
            steer: t.steer_rad.clamp(action.steer),
        };
        let accel_clipped = command.accel != action.accel;
        let steer_clipped = command.steer != action.steer;
        let rate_limit =
            |from: f64, to: f64, rate: f64| from + (to - from).clamp(-rate * dt, rate * dt);
        self.applied = Action {
            accel: rate_limit(self.applied.accel, command.accel, t.accel_rate_mps3),
            steer: rate_limit(self.applied.steer, command.steer, t.steer_rate_radps),
        };
        self.dynamics
            .step(self.applied.accel, self.applied.steer, dt);
        self.steps += 1;
        self.info = self.measure(self.applied, accel_clipped, steer_clipped);
        if let (Some(speed), Some(after)) = (t.stall_speed_mps, t.stall_after_s) {
            self.slow_steps = if self.info.speed_mps < speed {
                self.slow_steps + 1
            } else {
                0
            };
            self.info.stalled = f64::from(self.slow_steps) * dt >= after - 1e-9;
        }
        let terminated = self.info.off_road || self.info.collision || self.info.stalled;
        let truncated = !terminated && self.steps >= t.max_steps;
        self.done = terminated || truncated;
        Ok((self.info.reward_terms.total(), terminated, truncated))
    }

    /// [`Car::advance`] as an [`Env::step_unrendered`]: the step with an empty image.
    pub fn step_unrendered(&mut self, action: &Action) -> Result<Step, EnvError> {
        let (reward, terminated, truncated) = self.advance(action)?;
        Ok(Step {
            obs: Obs {
                image: Vec::new(),
                state: self.state_vector(),
                is_first: false,
            },
            reward,
            terminated,
            truncated,
            info: self.info,
        })
    }

    fn measure(&self, applied: Action, accel_clipped: bool, steer_clipped: bool) -> Info {
        let sc = &self.world.scenario;
        let st = self.dynamics.state();
        let f: Frenet = self.world.road.frenet(st.position, st.heading);
        let slip = st.slip();
        let inputs = RewardInputs {
            lateral: f.lateral,
            heading: f.heading_error,
            yaw_rate: st.yaw_rate,
            slip,
            speed: st.v_long,
            steer: applied.steer,
            accel: applied.accel,
        };
        Info {
            step: self.steps,
            seed: self.seed,
            lateral_error_m: f.lateral,
            heading_error_rad: f.heading_error,
            speed_mps: st.v_long,
            yaw_rate_radps: st.yaw_rate,
            slip_rad: slip,
            curvature_per_m: f.curvature,
            arc_length_m: f.s,
            edge_distance_m: f.edge_distance,
            applied_accel_mps2: applied.accel,
            applied_steer_rad: applied.steer,
            accel_clipped,
            steer_clipped,
            reward_terms: RewardTerms::compute(&sc.reward, sc.task.v0_mps, &inputs),
            off_road: f.edge_distance < 0.0,
            collision: self.dynamics.collided(),
            stalled: false,
            hour: self.hour(),
        }
    }

    fn hour(&self) -> f64 {
        let l = &self.world.scenario.lighting;
        let progress = self.steps as f64 / self.world.scenario.task.max_steps as f64;
        self.lighting.start_hour + l.hours_per_episode * progress
    }

    pub fn info(&self) -> &Info {
        &self.info
    }

    /// Whether the episode has ended (terminated or truncated).
    pub fn done(&self) -> bool {
        self.done
    }

    pub fn state_vector(&self) -> Vec<f32> {
        let i = &self.info;
        [
            i.lateral_error_m,
            i.heading_error_rad,
            i.speed_mps,
            i.yaw_rate_radps,
            i.slip_rad,
            i.curvature_per_m,
            i.applied_steer_rad,
            i.applied_accel_mps2,
        ]
        .map(|x| x as f32)
        .to_vec()
    }

    /// The camera's pose and light for the current state.
    pub fn camera_view(&self) -> CameraView {
        let sc = &self.world.scenario;
        let st = self.dynamics.state();
        let mount_height = sc.camera.height_m - rest_height(&sc.vehicle);
        CameraView {
            body_translation: st.body_translation,
            body_rotation: st.body_rotation,
            mount: [sc.camera.forward_m as f32, mount_height as f32, 0.0],
            light: light_at(&sc.lighting, &self.lighting, self.hour()),
        }
    }
}

/// One env with its own camera.
pub struct DrivingEnv {
    car: Car,
    renderer: Renderer,
    frame: [Vec<u8>; 1],
}

impl DrivingEnv {
    pub fn new(scenario: &Scenario) -> Result<DrivingEnv, EnvError> {
        let world = World::new(scenario);
        let renderer = world.renderer(1)?;
        Ok(DrivingEnv {
            car: Car::new(world),
            renderer,
            frame: [vec![0; IMAGE_BYTES]],
        })
    }

    pub fn from_loaded(loaded: &LoadedScenario) -> Result<DrivingEnv, EnvError> {
        DrivingEnv::new(&loaded.scenario)
    }

    pub fn car(&self) -> &Car {
        &self.car
    }

    /// Starts an episode from an explicit state rather than one drawn from a seed.
    pub fn reset_to(&mut self, start: &StartState) -> Result<(Obs, Info), EnvError> {
        let info = self.car.reset_to(start, 0);
        Ok((self.draw(true)?, info))
    }

    fn draw(&mut self, is_first: bool) -> Result<Obs, EnvError> {
        let view = self.car.camera_view();
        self.renderer.render(&[view], &mut self.frame)?;
        Ok(Obs {
            image: self.frame[0].clone(),
            state: self.car.state_vector(),
            is_first,
        })
    }
}

impl Env for DrivingEnv {
    fn spec(&self) -> EnvSpec {
        self.car.world.spec()
    }

    fn reset(&mut self, seed: u64) -> Result<(Obs, Info), EnvError> {
        let info = self.car.reset(seed);
        Ok((self.draw(true)?, info))
    }

    fn step_unrendered(&mut self, action: &Action) -> Result<Step, EnvError> {
        self.car.step_unrendered(action)
    }

    fn observe(&mut self) -> Result<Obs, EnvError> {
        self.draw(false)
    }
}
