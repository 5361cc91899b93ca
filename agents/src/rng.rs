//! Reproducible randomness for libtorch.
//!
//! libtorch has one global generator per device, shared by every agent in the process (tests run
//! agents on parallel threads). So each agent owns a [`TorchRng`]: a seed and a counter. Every
//! draw takes a process-wide lock, re-seeds the global generator from (seed, counter), draws,
//! and bumps the counter. The agent's whole RNG state is then two integers, which makes it
//! trivial to save and restore, and independent of what other agents do meanwhile.

use serde::{Deserialize, Serialize};
use std::sync::Mutex;
use tch::{Device, Kind, Tensor};

static TORCH_GENERATOR: Mutex<()> = Mutex::new(());

/// SplitMix64 finaliser: decorrelates nearby (seed, counter) pairs.
pub fn mix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// A stream of libtorch random draws determined by (seed, counter).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TorchRng {
    pub seed: u64,
    pub counter: u64,
}

impl TorchRng {
    pub fn new(seed: u64) -> TorchRng {
        TorchRng { seed, counter: 0 }
    }

    /// Runs `f` with libtorch's global generator seeded from this stream's next state; use it
    /// for anything that draws from the global generator (weight initialisation).
    pub fn with_seeded<T>(&mut self, f: impl FnOnce() -> T) -> T {
        let _guard = TORCH_GENERATOR.lock().unwrap_or_else(|e| e.into_inner());
        let s = mix(self.seed ^ mix(self.counter));
        self.counter += 1;
        // manual_seed takes an i64; the bit pattern is what matters.
        tch::manual_seed(s as i64);
        f()
    }

    /// Standard normal noise of the given shape (float32).
    pub fn randn(&mut self, shape: &[i64], device: Device) -> Tensor {
        self.with_seeded(|| Tensor::randn(shape, (Kind::Float, device)))
    }
}
