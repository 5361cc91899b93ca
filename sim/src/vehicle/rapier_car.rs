//! The rapier3d car: a box chassis on rapier's `DynamicRayCastVehicleController`.

use super::dynamics::{attach_depth, rest_height, Dynamics, VehicleState};
use crate::scenario::VehicleConfig;
use crate::world::Building;
use rapier3d::control::{DynamicRayCastVehicleController, WheelTuning};
use rapier3d::prelude::*;

/// Colliders of buildings carry this tag in `user_data`, so contacts with them are recognised.
const BUILDING_TAG: u128 = 1;

/// The ground and one fixed collider per box, built once: every episode's fresh world starts
/// from a copy of this set, which is the set that inserting them anew would give.
fn static_colliders(buildings: &[Building]) -> ColliderSet {
    let mut world = PhysicsWorld::new();
    let extent = buildings
        .iter()
        .flat_map(|b| b.centre)
        .fold(100.0f64, |a, c| a.max(c.abs()))
        + 100.0;
    world.insert_collider(
        ColliderBuilder::cuboid(extent as f32, 0.5, extent as f32)
            .translation(Vector::new(0.0, -0.5, 0.0)),
        None,
    );
    for b in buildings {
        world.insert_collider(
            ColliderBuilder::cuboid(
                (b.length / 2.0) as f32,
                (b.height / 2.0) as f32,
                (b.depth / 2.0) as f32,
            )
            .translation(Vector::new(
                b.centre[0] as f32,
                (b.height / 2.0) as f32,
                -b.centre[1] as f32,
            ))
            .rotation(Vector::new(0.0, b.heading as f32, 0.0))
            .user_data(BUILDING_TAG),
            None,
        );
    }
    world.colliders
}

pub struct RapierCar {
    cfg: VehicleConfig,
    /// The fixed colliders (ground, buildings, obstacles) each episode's world starts from.
    statics: ColliderSet,
    world: PhysicsWorld,
    chassis: RigidBodyHandle,
    chassis_collider: ColliderHandle,
    controller: DynamicRayCastVehicleController,
    collided: bool,
}

impl RapierCar {
    pub fn new(cfg: &VehicleConfig, buildings: &[Building]) -> RapierCar {
        let mut car = RapierCar {
            cfg: cfg.clone(),
            statics: static_colliders(buildings),
            world: PhysicsWorld::new(),
            chassis: RigidBodyHandle::invalid(),
            chassis_collider: ColliderHandle::invalid(),
            controller: DynamicRayCastVehicleController::new(RigidBodyHandle::invalid()),
            collided: false,
        };
        car.reset([0.0, 0.0], 0.0, 0.0);
        car
    }

    /// A fresh world per episode: rapier's caches (contacts, warm starts, islands) would
    /// otherwise carry one episode's history into the next and break seed determinism.
    fn build_world(&mut self, position: [f64; 2], heading: f64, speed: f64) {
        let cfg = &self.cfg;
        let mut world = PhysicsWorld::new();
        world.integration_parameters.dt = 0.01;
        world.colliders = self.statics.clone();
        let yaw = heading as f32;
        let forward = Vector::new(yaw.cos(), 0.0, -yaw.sin());
        let body = RigidBodyBuilder::dynamic()
            .translation(Vector::new(
                position[0] as f32,
                rest_height(cfg) as f32,
                -position[1] as f32,
            ))
            .rotation(Vector::new(0.0, yaw, 0.0))
            .linvel(forward * speed as f32)
            .can_sleep(false);
        let body_half_height = (cfg.height_m * 0.25) as f32;
        let collider = ColliderBuilder::cuboid(
            (cfg.length_m / 2.0) as f32,
            body_half_height,
            (cfg.width_m / 2.0) as f32,
        )
        .mass(cfg.mass_kg as f32);
        let (chassis, chassis_collider) = world.insert(body, collider);

        let tuning = WheelTuning {
            suspension_stiffness: cfg.suspension_stiffness as f32,
            suspension_compression: cfg.suspension_damping as f32,
            suspension_damping: cfg.suspension_damping as f32,
            max_suspension_travel: (cfg.suspension_rest_m * 0.9) as f32,
            side_friction_stiffness: 1.0,
            friction_slip: cfg.tyre_friction as f32,
            max_suspension_force: cfg.max_suspension_force_n as f32,
        };
        let mut controller = DynamicRayCastVehicleController::new(chassis);
        let half_track = (cfg.track_m / 2.0) as f32;
        let depth = attach_depth(cfg) as f32;
        for (x, z) in [
            (cfg.cg_to_front_m as f32, half_track),
            (cfg.cg_to_front_m as f32, -half_track),
            (-cfg.cg_to_rear_m as f32, half_track),
            (-cfg.cg_to_rear_m as f32, -half_track),
        ] {
            controller.add_wheel(
                Vector::new(x, -depth, z),
                -Vector::Y,
                Vector::Z,
                cfg.suspension_rest_m as f32,
                cfg.wheel_radius_m as f32,
                &tuning,
            );
        }
        self.world = world;
        self.chassis = chassis;
        self.chassis_collider = chassis_collider;
        self.controller = controller;
        self.collided = false;
    }

    fn touches_building(&self) -> bool {
        self.world
            .narrow_phase
            .contact_pairs_with(self.chassis_collider)
            .any(|pair| {
                let other = if pair.collider1 == self.chassis_collider {
                    pair.collider2
                } else {
                    pair.collider1
                };
                pair.has_any_active_contact()
                    && self
                        .world
                        .colliders
                        .get(other)
                        .is_some_and(|c| c.user_data == BUILDING_TAG)
            })
    }
}

impl Dynamics for RapierCar {
    fn reset(&mut self, position: [f64; 2], heading: f64, speed: f64) {
        self.build_world(position, heading, speed);
    }

    fn step(&mut self, accel: f64, steer: f64, dt: f64) {
        let substeps = self.cfg.substeps.max(1);
        let h = dt / substeps as f64;
        self.world.integration_parameters.dt = h as f32;
        let mass = self.cfg.mass_kg;
        self.collided = false;
        for _ in 0..substeps {
            let v_long = self.state().v_long;
            for (i, wheel) in self.controller.wheels_mut().iter_mut().enumerate() {
                wheel.steering = if i < 2 { steer as f32 } else { 0.0 };
                if accel >= 0.0 {
                    wheel.engine_force = (mass * accel / 4.0) as f32;
                    wheel.brake = 0.0;
                } else if v_long > 0.05 {
                    // A brake is a bounded impulse: it can stop the car but never reverse it.
                    wheel.engine_force = 0.0;
                    wheel.brake = (mass * -accel * h / 4.0) as f32;
                } else {
                    wheel.engine_force = 0.0;
                    wheel.brake = (mass * 4.0 * h) as f32;
                }
            }
            let queries = self.world.broad_phase.as_query_pipeline_mut(
                self.world.narrow_phase.query_dispatcher(),
                &mut self.world.bodies,
                &mut self.world.colliders,
                QueryFilter::exclude_dynamic().exclude_rigid_body(self.chassis),
            );
            self.controller.update_vehicle(h as f32, queries);
            self.world.step();
            if self.touches_building() {
                self.collided = true;
            }
        }
    }

    fn state(&self) -> VehicleState {
        let body = &self.world.bodies[self.chassis];
        let rot = *body.rotation();
        let t = body.translation();
        let local_v = rot.inverse() * body.linvel();
        let forward = rot * Vector::X;
        VehicleState {
            position: [t.x as f64, -t.z as f64],
            heading: (-forward.z as f64).atan2(forward.x as f64),
            v_long: local_v.x as f64,
            // Local +z is the car's right-hand side; planar lateral velocity is positive left.
            v_lat: -local_v.z as f64,
            yaw_rate: body.angvel().y as f64,
            body_translation: [t.x, t.y, t.z],
            body_rotation: [rot.x, rot.y, rot.z, rot.w],
        }
    }

    fn collided(&self) -> bool {
        self.collided
    }
}
