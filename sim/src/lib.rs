//! `sim`: a physics-grounded driving simulator for lane keeping from a 64×64 camera.
//!
//! The crate knows nothing of learning. It loads a scenario ([`scenario`]), builds the road
//! ([`road`]) and the city beside it ([`world`]), steps a vehicle ([`vehicle`]), scores it
//! ([`reward`]), renders the front camera ([`render`]) and exposes a seeded, Gymnasium-shaped
//! [`env::Env`] plus a batched [`vec_env::VecEnv`].

pub mod road;
pub mod scenario;
pub mod vehicle;
pub mod world;
