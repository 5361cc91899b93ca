//! Numeric precision of the updates: `fp32`, or `bf16` mixed precision (fp32 master weights and
//! optimiser state; libtorch's autocast runs matmuls, convolutions and the GRU cell in bfloat16:
//! on the CPU with AMX or AVX512-BF16 where it has them, on CUDA with the GPU's tensor cores),
//! or `auto`, the default: bf16 where the hardware computes it natively, fp32 elsewhere.

use crate::device::DeviceChoice;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// bf16 where the CPU (or the GPU) has bf16 arithmetic, fp32 elsewhere ([`resolve`]).
    #[default]
    Auto,
    Fp32,
    Bf16,
}

impl Precision {
    /// What a config written before `auto` existed means when it names no precision.
    pub fn before_auto() -> Precision {
        Precision::Fp32
    }
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Precision::Auto => "auto",
            Precision::Fp32 => "fp32",
            Precision::Bf16 => "bf16",
        })
    }
}

/// A precision setting made definite: `fp32` or `bf16`, and why.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Resolution {
    /// `fp32` or `bf16`, never `auto`.
    pub precision: Precision,
    pub why: String,
}

/// The CPU's native bf16 arithmetic, from its flags.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CpuBf16 {
    /// AMX tiles with bf16 (`amx_bf16`).
    pub amx: bool,
    /// AVX512-BF16 dot products (`avx512_bf16`).
    pub avx512: bool,
}

impl CpuBf16 {
    /// From /proc/cpuinfo's text (its `flags` lines).
    pub fn from_cpuinfo(text: &str) -> CpuBf16 {
        let has = |f: &str| text.split_whitespace().any(|w| w == f);
        CpuBf16 {
            amx: has("amx_bf16"),
            avx512: has("avx512_bf16"),
        }
    }

    /// This machine's, read once.
    pub fn here() -> CpuBf16 {
        static HERE: std::sync::OnceLock<CpuBf16> = std::sync::OnceLock::new();
        *HERE.get_or_init(|| {
            CpuBf16::from_cpuinfo(&std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default())
        })
    }
}

/// `asked` on a CPU with `cpu`'s bf16 support.
pub fn resolve_on_cpu(asked: Precision, cpu: CpuBf16) -> Resolution {
    let native = if cpu.amx {
        Some("AMX-BF16")
    } else if cpu.avx512 {
        Some("AVX512-BF16")
    } else {
        None
    };
    match (asked, native) {
        (Precision::Auto, Some(unit)) => Resolution {
            precision: Precision::Bf16,
            why: format!("the CPU has {unit}"),
        },
        (Precision::Auto, None) => Resolution {
            precision: Precision::Fp32,
            why: "the CPU has neither AVX512-BF16 nor AMX-BF16".into(),
        },
        (definite, _) => set_explicitly(definite),
    }
}

/// `asked` on a CUDA GPU that has bf16 tensor cores (`gpu_bf16`) or not.
pub fn resolve_on_cuda(asked: Precision, gpu_bf16: bool) -> Resolution {
    match (asked, gpu_bf16) {
        (Precision::Auto, true) => Resolution {
            precision: Precision::Bf16,
            why: "the GPU has bf16 (compute capability 8.0 or later)".into(),
        },
        (Precision::Auto, false) => Resolution {
            precision: Precision::Fp32,
            why: "the GPU has no bf16 (compute capability below 8.0)".into(),
        },
        (definite, _) => set_explicitly(definite),
    }
}

fn set_explicitly(definite: Precision) -> Resolution {
    Resolution {
        precision: definite,
        why: format!("set as `precision = \"{definite}\"`"),
    }
}

/// `asked` on this machine's `device`. CUDA's answer needs the GPU itself: where CUDA cannot
/// be used, `auto` on CUDA is an error saying so (a definite precision never is).
pub fn resolve(asked: Precision, device: DeviceChoice) -> crate::error::Result<Resolution> {
    match device {
        DeviceChoice::Cpu => Ok(resolve_on_cpu(asked, CpuBf16::here())),
        DeviceChoice::Cuda if asked != Precision::Auto => Ok(set_explicitly(asked)),
        DeviceChoice::Cuda => {
            device.resolve().map_err(|e| {
                crate::error::AgentError::Device(format!(
                    "precision `auto` on --device cuda asks the GPU whether it has bf16: {e}; \
                     where the GPU is not at hand (a Slurm login node), set \
                     `--set precision=bf16` or `fp32`"
                ))
            })?;
            Ok(resolve_on_cuda(asked, ffi::cuda_bf16()))
        }
    }
}

/// Whether `precision` means bf16 on `device` (`auto` resolved here: the learners are given
/// a resolved precision, so this matters only to callers that pass `auto` themselves).
fn is_bf16(precision: Precision, device: tch::Device) -> bool {
    match precision {
        Precision::Fp32 => false,
        Precision::Bf16 => true,
        Precision::Auto if device.is_cuda() => ffi::cuda_bf16(),
        Precision::Auto => resolve_on_cpu(precision, CpuBf16::here()).precision == Precision::Bf16,
    }
}

/// The kind the CPU autocast of `precision` casts a convolution's input to on `device`:
/// bf16 under CPU bf16 autocast, else f32 (on CUDA the autocast casts for itself). A batch made
/// in it directly holds the bits that cast would make ([`crate::pixels::camera_input_given_as`]).
pub fn cpu_autocast_input_kind(precision: Precision, device: tch::Device) -> tch::Kind {
    if device == tch::Device::Cpu && is_bf16(precision, device) {
        tch::Kind::BFloat16
    } else {
        tch::Kind::Float
    }
}

#[allow(unsafe_code)]
mod ffi {
    extern "C" {
        pub fn agents_autocast_bf16(cuda: i32, enabled: bool);
        pub fn agents_autocast_enabled(cuda: i32) -> bool;
        pub fn agents_cuda_bf16_supported() -> bool;
    }

    pub fn set(cuda: bool, enabled: bool) {
        // SAFETY: plain calls into libtorch's thread-local autocast state; no pointers cross.
        unsafe { agents_autocast_bf16(cuda.into(), enabled) }
    }

    pub fn enabled(cuda: bool) -> bool {
        // SAFETY: as above.
        unsafe { agents_autocast_enabled(cuda.into()) }
    }

    /// Whether the CUDA GPU computes bf16 natively; call only once libtorch_cuda is loaded.
    pub fn cuda_bf16() -> bool {
        // SAFETY: a query of libtorch's CUDA hooks; no pointers cross.
        unsafe { agents_cuda_bf16_supported() }
    }
}

/// Autocast on for its lifetime (for `bf16`; nothing for `fp32`). Dropping it turns autocast
/// off and clears libtorch's cache of bf16 weight copies, which an optimiser step makes stale:
/// hold one around each forward-backward-step phase, never across two optimiser steps of the
/// same weights. That cache is libtorch's, one per process, not per thread: a guard dropped in
/// one thread clears it for all, so bf16 agents that train side by side in one process's
/// threads do not repeat their bits (one agent per process, as `bench` runs jobs, does).
pub struct AutocastGuard {
    /// The device type whose autocast this guard turned on (`true` for CUDA).
    active: Option<bool>,
}

impl AutocastGuard {
    pub fn new(precision: Precision, device: tch::Device) -> AutocastGuard {
        let cuda = device.is_cuda();
        let active = (is_bf16(precision, device) && !ffi::enabled(cuda)).then(|| {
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
    let cpu = CpuBf16::here();
    if cpu.amx {
        "AMX-BF16"
    } else if cpu.avx512 {
        "AVX512-BF16 (no AMX)"
    } else {
        "none (bf16 is emulated: correct, slower than fp32)"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Kind, Tensor};

    const XEON_FLAGS: &str = "flags\t: fpu sse2 avx2 avx512f avx512_bf16 amx_bf16 amx_tile";
    const EPYC_FLAGS: &str = "flags\t: fpu sse2 avx2 avx512f avx512_bf16 avx512_vnni";
    const OLD_FLAGS: &str = "flags\t: fpu sse2 avx2 avx512f avx512_vnni";

    #[test]
    fn auto_is_bf16_where_the_cpu_has_bf16_arithmetic_and_fp32_elsewhere() {
        let on = |flags: &str| resolve_on_cpu(Precision::Auto, CpuBf16::from_cpuinfo(flags));
        let xeon = on(XEON_FLAGS);
        assert_eq!(xeon.precision, Precision::Bf16);
        assert_eq!(xeon.why, "the CPU has AMX-BF16");
        let epyc = on(EPYC_FLAGS);
        assert_eq!(epyc.precision, Precision::Bf16);
        assert_eq!(epyc.why, "the CPU has AVX512-BF16");
        let old = on(OLD_FLAGS);
        assert_eq!(old.precision, Precision::Fp32);
        assert!(old.why.contains("neither"), "{}", old.why);
        // A flag's name inside another's is not the flag.
        assert_eq!(
            on("flags: xamx_bf16 avx512_bf16x").precision,
            Precision::Fp32
        );
    }

    #[test]
    fn a_definite_precision_is_kept_whatever_the_hardware() {
        for flags in [XEON_FLAGS, OLD_FLAGS] {
            let cpu = CpuBf16::from_cpuinfo(flags);
            for definite in [Precision::Fp32, Precision::Bf16] {
                let r = resolve_on_cpu(definite, cpu);
                assert_eq!(r.precision, definite);
                assert!(r.why.contains("set as"), "{}", r.why);
                assert_eq!(
                    resolve_on_cuda(definite, flags == XEON_FLAGS).precision,
                    definite
                );
            }
        }
        assert_eq!(
            resolve_on_cuda(Precision::Auto, true).precision,
            Precision::Bf16
        );
        assert_eq!(
            resolve_on_cuda(Precision::Auto, false).precision,
            Precision::Fp32
        );
        // The CPU needs no device to answer.
        let here = resolve(Precision::Fp32, DeviceChoice::Cpu).unwrap();
        assert_eq!(here.precision, Precision::Fp32);
    }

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
