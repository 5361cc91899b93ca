//! The interface every vehicle model implements, what it reports, and the chassis geometry
//! both models share.

use crate::scenario::VehicleConfig;

/// What the task reads back from the chassis after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    /// Centre of gravity in planar coordinates.
    pub position: [f64; 2],
    /// Yaw, counter-clockwise from +x.
    pub heading: f64,
    /// Velocity along the chassis' forward axis.
    pub v_long: f64,
    /// Velocity along the chassis' left axis.
    pub v_lat: f64,
    /// Yaw rate ω, positive counter-clockwise (turning left).
    pub yaw_rate: f64,
    /// Chassis pose in the 3-D render world (y up): translation and rotation (x, y, z, w).
    pub body_translation: [f32; 3],
    pub body_rotation: [f32; 4],
}

/// Below this forward speed the side-slip angle is measured against this speed instead:
/// atan2(v_lat, v_long) of a car at rest is the angle of numerical noise, anywhere in ±π, and
/// the reward's slip term (2 β²) then charged a parked car up to 20 per step — a random
/// policy that braked to a stop filled whole episodes with it. 1 m/s is where the bicycle
/// model also stops trusting slip angles.
pub const SLIP_MIN_SPEED_MPS: f64 = 1.0;

impl VehicleState {
    /// Side-slip angle β = atan2(v_lat, max(v_long, [`SLIP_MIN_SPEED_MPS`])): the usual
    /// definition while moving, bounded by |v_lat| near rest.
    pub fn slip(&self) -> f64 {
        self.v_lat.atan2(self.v_long.max(SLIP_MIN_SPEED_MPS))
    }
}

/// A vehicle model stepped at the control rate with its own sub-steps.
pub trait Dynamics: Send {
    /// Places the car at rest on the ground at a planar pose, moving forward at `speed`.
    fn reset(&mut self, position: [f64; 2], heading: f64, speed: f64);
    /// Advances one control step of `dt` seconds with longitudinal acceleration command `accel`
    /// (m/s²; negative brakes, never reverses) and front-wheel angle `steer` (rad, positive left).
    fn step(&mut self, accel: f64, steer: f64, dt: f64);
    fn state(&self) -> VehicleState;
    /// Whether the body touched a building or an obstacle during the last step.
    fn collided(&self) -> bool;
}

/// Height of the chassis' centre of gravity above the ground at static equilibrium.
pub(crate) fn rest_height(cfg: &VehicleConfig) -> f64 {
    // Each of four wheels carries m·g/4 = k·x·m  ⇒  static compression x = g/(4k).
    let sag = (9.81 / (4.0 * cfg.suspension_stiffness)).min(cfg.suspension_rest_m * 0.9);
    cfg.wheel_radius_m + cfg.suspension_rest_m - sag + attach_depth(cfg)
}

/// How far below the centre of gravity the suspension attaches to the chassis.
pub(crate) fn attach_depth(cfg: &VehicleConfig) -> f64 {
    cfg.height_m * 0.2
}
