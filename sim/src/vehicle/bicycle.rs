//! The dynamic bicycle model with linear tyres (Rajamani, ch. 2), the paper's vehicle model.
//!
//! States: planar position, yaw ψ, body-frame velocities (u forward, v left), yaw rate ω.
//!   u̇ = a + v ω,   v̇ = (F_yf cos δ + F_yr)/m − u ω,   ω̇ = (l_f F_yf cos δ − l_r F_yr)/I_z,
//!   F_yf = C_f (δ − (v + l_f ω)/u),   F_yr = C_r (−(v − l_r ω)/u).
//! Below 1 m/s the slip angles are ill-conditioned: there the model follows kinematic
//! (no-slip) steering instead.

use super::dynamics::{rest_height, Dynamics, VehicleState};
use crate::scenario::VehicleConfig;
use crate::world::{Building, FootprintGrid};
use glam::{Quat, Vec3};

/// Added to each side of the car's footprint when asking the index for boxes near it: far
/// more than the f32 rounding of the contact test, so no box that test could find is missed.
const NEAR_MARGIN_M: f64 = 0.1;

/// Speed under which the kinematic limit replaces the tyre model.
const KINEMATIC_BELOW_MPS: f64 = 1.0;

pub struct BicycleModel {
    cfg: VehicleConfig,
    buildings: Vec<Building>,
    /// The boxes by place, so a step tests only those near the car, not every one.
    index: FootprintGrid,
    near: Vec<usize>,
    x: f64,
    y: f64,
    yaw: f64,
    u: f64,
    v: f64,
    omega: f64,
    collided: bool,
}

impl BicycleModel {
    pub fn new(cfg: &VehicleConfig, buildings: &[Building]) -> BicycleModel {
        BicycleModel {
            cfg: cfg.clone(),
            buildings: buildings.to_vec(),
            index: FootprintGrid::of(buildings),
            near: Vec::new(),
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
            u: 0.0,
            v: 0.0,
            omega: 0.0,
            collided: false,
        }
    }

    fn substep(&mut self, accel: f64, steer: f64, h: f64) {
        let c = &self.cfg;
        let (m, iz, lf, lr) = (
            c.mass_kg,
            c.yaw_inertia_kgm2,
            c.cg_to_front_m,
            c.cg_to_rear_m,
        );
        let accel = if self.u <= 0.0 && accel < 0.0 {
            0.0
        } else {
            accel
        };
        if self.u < KINEMATIC_BELOW_MPS {
            self.u = (self.u + accel * h).max(0.0);
            self.v = 0.0;
            self.omega = self.u * steer.tan() / (lf + lr);
        } else {
            let alpha_f = steer - (self.v + lf * self.omega) / self.u;
            let alpha_r = -(self.v - lr * self.omega) / self.u;
            let fyf = c.cornering_stiffness_front_n_per_rad * alpha_f;
            let fyr = c.cornering_stiffness_rear_n_per_rad * alpha_r;
            let du = accel + self.v * self.omega;
            let dv = (fyf * steer.cos() + fyr) / m - self.u * self.omega;
            let dw = (lf * fyf * steer.cos() - lr * fyr) / iz;
            // Semi-implicit Euler: velocities first, then positions with the new velocities.
            self.u = (self.u + du * h).max(0.0);
            self.v += dv * h;
            self.omega += dw * h;
        }
        self.yaw += self.omega * h;
        let (s, co) = self.yaw.sin_cos();
        self.x += (self.u * co - self.v * s) * h;
        self.y += (self.u * s + self.v * co) * h;
    }

    fn touches_building(&mut self) -> bool {
        use rapier3d::parry::query::intersection_test;
        use rapier3d::parry::shape::Cuboid;
        use rapier3d::prelude::{Pose, Vector};
        let c = &self.cfg;
        let car = Cuboid::new(Vector::new(
            (c.length_m / 2.0) as f32,
            1.0,
            (c.width_m / 2.0) as f32,
        ));
        let car_pose = Pose::from_parts(
            Vector::new(self.x as f32, 1.0, -self.y as f32),
            Quat::from_rotation_y(self.yaw as f32),
        );
        let reach = c.length_m;
        let footprint = Building {
            centre: [self.x, self.y],
            heading: self.yaw,
            length: c.length_m + 2.0 * NEAR_MARGIN_M,
            depth: c.width_m + 2.0 * NEAR_MARGIN_M,
            height: 0.0,
            colour: [0.0; 3],
        };
        self.index.candidates(&footprint, &mut self.near);
        self.near.iter().map(|&k| &self.buildings[k]).any(|b| {
            let (dx, dy) = (b.centre[0] - self.x, b.centre[1] - self.y);
            if dx.hypot(dy) > reach + b.length.hypot(b.depth) {
                return false;
            }
            let shape = Cuboid::new(Vector::new(
                (b.length / 2.0) as f32,
                (b.height / 2.0) as f32,
                (b.depth / 2.0) as f32,
            ));
            let pose = Pose::from_parts(
                Vector::new(
                    b.centre[0] as f32,
                    (b.height / 2.0) as f32,
                    -b.centre[1] as f32,
                ),
                Quat::from_rotation_y(b.heading as f32),
            );
            intersection_test(&car_pose, &car, &pose, &shape).is_ok_and(|i| i.intersecting)
        })
    }
}

impl Dynamics for BicycleModel {
    fn reset(&mut self, position: [f64; 2], heading: f64, speed: f64) {
        self.x = position[0];
        self.y = position[1];
        self.yaw = heading;
        self.u = speed;
        self.v = 0.0;
        self.omega = 0.0;
        self.collided = false;
    }

    fn step(&mut self, accel: f64, steer: f64, dt: f64) {
        let n = self.cfg.substeps.max(1);
        let h = dt / n as f64;
        for _ in 0..n {
            self.substep(accel, steer, h);
        }
        self.collided = self.touches_building();
    }

    fn state(&self) -> VehicleState {
        let rot = Quat::from_rotation_y(self.yaw as f32);
        let t = Vec3::new(self.x as f32, rest_height(&self.cfg) as f32, -self.y as f32);
        VehicleState {
            position: [self.x, self.y],
            heading: crate::road::wrap_angle(self.yaw),
            v_long: self.u,
            v_lat: self.v,
            yaw_rate: self.omega,
            body_translation: t.to_array(),
            body_rotation: rot.to_array(),
        }
    }

    fn collided(&self) -> bool {
        self.collided
    }
}
