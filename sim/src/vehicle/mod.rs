//! Vehicle dynamics behind one interface: the rapier3d ray-cast car (default) and the
//! analytic dynamic bicycle model with linear tyres (the paper's model).
//!
//! Planar coordinates map to rapier's y-up world as `(x, y) → (X = x, Z = −y)`, so a
//! counter-clockwise planar yaw is a positive rotation about +Y and `angvel().y` is the yaw rate.

mod bicycle;
mod dynamics;
mod rapier_car;

pub use bicycle::BicycleModel;
pub(crate) use dynamics::rest_height;
pub use dynamics::{Dynamics, VehicleState, SLIP_MIN_SPEED_MPS};
pub use rapier_car::RapierCar;

use crate::scenario::{DynamicsModel, VehicleConfig};
use crate::world::Building;

/// Builds the scenario's dynamics model among fixed boxes (buildings and obstacles alike).
pub fn make_dynamics(cfg: &VehicleConfig, buildings: &[Building]) -> Box<dyn Dynamics> {
    match cfg.model {
        DynamicsModel::Rapier => Box::new(RapierCar::new(cfg, buildings)),
        DynamicsModel::Bicycle => Box::new(BicycleModel::new(cfg, buildings)),
    }
}

#[cfg(test)]
mod tests;
