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
            DeviceChoice::Cuda if tch::Cuda::is_available() => Ok(tch::Device::Cuda(0)),
            DeviceChoice::Cuda => Err(AgentError::Device(
                "CUDA was asked for but libtorch sees no CUDA device (no GPU, or the CUDA \
                 libraries are not installed: `scripts/setup-torch` installs a CPU-only set)"
                    .into(),
            )),
        }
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
