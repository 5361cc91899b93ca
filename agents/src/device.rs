//! Where the networks run: CPU by default, CUDA when asked for and available.

use crate::error::{AgentError, Result};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum DeviceChoice {
    #[default]
    Cpu,
    Cuda,
}

impl DeviceChoice {
    /// The libtorch device, or an error saying why CUDA cannot be used.
    pub fn resolve(self) -> Result<tch::Device> {
        match self {
            DeviceChoice::Cpu => Ok(tch::Device::Cpu),
            DeviceChoice::Cuda => {
                load_libtorch_cuda().map_err(|why| {
                    AgentError::Device(format!(
                        "CUDA was asked for but libtorch's CUDA library does not load ({why}); \
                         on a machine with an NVIDIA GPU, `scripts/setup` installs the CUDA \
                         libraries (it keeps a CPU-only set where `nvidia-smi` finds no GPU)"
                    ))
                })?;
                if tch::Cuda::is_available() {
                    Ok(tch::Device::Cuda(0))
                } else {
                    Err(AgentError::Device(
                        "CUDA was asked for but libtorch sees no CUDA device (no GPU or no \
                         NVIDIA driver: `nvidia-smi` should list one)"
                            .into(),
                    ))
                }
            }
        }
    }
}

/// Loads libtorch_cuda.so once. A tch binary does not keep it as a link dependency (rustc links
/// with --as-needed), and on a CPU-only install its own dependencies (cuBLAS, cuDNN) are absent,
/// so it is loaded only when CUDA is asked for.
fn load_libtorch_cuda() -> std::result::Result<(), String> {
    static LOADED: std::sync::OnceLock<std::result::Result<(), String>> =
        std::sync::OnceLock::new();
    LOADED.get_or_init(ffi::load_libtorch_cuda).clone()
}

#[allow(unsafe_code)]
mod ffi {
    extern "C" {
        fn agents_load_libtorch_cuda(err: *mut std::ffi::c_char, len: usize) -> bool;
    }

    pub fn load_libtorch_cuda() -> Result<(), String> {
        let mut err = [0 as std::ffi::c_char; 512];
        // SAFETY: the shim writes at most `len` bytes, NUL-terminated, into `err`.
        let ok = unsafe { agents_load_libtorch_cuda(err.as_mut_ptr(), err.len()) };
        if ok {
            return Ok(());
        }
        // SAFETY: NUL-terminated by the shim within the buffer.
        let why = unsafe { std::ffi::CStr::from_ptr(err.as_ptr()) };
        Err(why.to_string_lossy().into_owned())
    }
}

impl std::str::FromStr for DeviceChoice {
    type Err = AgentError;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "cpu" => Ok(DeviceChoice::Cpu),
            "cuda" => Ok(DeviceChoice::Cuda),
            other => Err(AgentError::Config(format!(
                "device `{other}`: expected cpu or cuda"
            ))),
        }
    }
}
