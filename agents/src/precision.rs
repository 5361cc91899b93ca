//! Numeric precision of the updates: `fp32`, or `bf16` mixed precision (fp32 master weights and
//! optimiser state; libtorch's autocast runs matmuls, convolutions and the GRU cell in bfloat16:
//! on the CPU with AMX or AVX512-BF16 where it has them, on CUDA with the GPU's tensor cores).

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    #[default]
    Fp32,
    Bf16,
}

#[allow(unsafe_code)]
mod ffi {
    extern "C" {
        pub fn agents_autocast_bf16(cuda: i32, enabled: bool);
        pub fn agents_autocast_enabled(cuda: i32) -> bool;
    }

    pub fn set(cuda: bool, enabled: bool) {
        // SAFETY: plain calls into libtorch's thread-local autocast state; no pointers cross.
        unsafe { agents_autocast_bf16(cuda.into(), enabled) }
    }

    pub fn enabled(cuda: bool) -> bool {
        // SAFETY: as above.
        unsafe { agents_autocast_enabled(cuda.into()) }
    }
}

/// Autocast on for its lifetime (for `bf16`; nothing for `fp32`). Dropping it turns autocast
/// off and clears libtorch's cache of bf16 weight copies, which an optimiser step makes stale:
/// hold one around each forward-backward-step phase, never across two optimiser steps of the
/// same weights.
pub struct AutocastGuard {
    /// The device type whose autocast this guard turned on (`true` for CUDA).
    active: Option<bool>,
}

impl AutocastGuard {
    pub fn new(precision: Precision, device: tch::Device) -> AutocastGuard {
        let cuda = device.is_cuda();
        let active = (precision == Precision::Bf16 && !ffi::enabled(cuda)).then(|| {
            ffi::set(cuda, true);
            cuda
        });
        AutocastGuard { active }
    }
}

impl Drop for AutocastGuard {
    fn drop(&mut self) {
        if let Some(cuda) = self.active {
            ffi::set(cuda, false);
        }
    }
}

/// Whether CPU autocast is on in this thread (tests).
pub fn autocast_enabled() -> bool {
    ffi::enabled(false)
}

/// The CPU's bf16 support, from /proc/cpuinfo: AMX-BF16 tiles, AVX512-BF16 instructions, or
/// neither (bf16 then still works, emulated, and is slower than fp32).
pub fn cpu_bf16_support() -> &'static str {
    let flags = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let has = |f: &str| flags.split_whitespace().any(|w| w == f);
    if has("amx_bf16") {
        "AMX-BF16"
    } else if has("avx512_bf16") {
        "AVX512-BF16 (no AMX)"
    } else {
        "none (bf16 is emulated: correct, slower than fp32)"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Kind, Tensor};

    #[test]
    fn bf16_guard_runs_matmuls_in_bf16_and_restores_fp32() {
        let a = Tensor::randn([8, 8], (Kind::Float, tch::Device::Cpu));
        assert_eq!(a.matmul(&a).kind(), Kind::Float);
        {
            let _g = AutocastGuard::new(Precision::Bf16, tch::Device::Cpu);
            assert!(autocast_enabled());
            assert_eq!(a.matmul(&a).kind(), Kind::BFloat16);
        }
        assert!(!autocast_enabled());
        assert_eq!(a.matmul(&a).kind(), Kind::Float);
        let _g = AutocastGuard::new(Precision::Fp32, tch::Device::Cpu);
        assert!(!autocast_enabled());
    }
}
