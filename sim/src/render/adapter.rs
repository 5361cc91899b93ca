//! Which graphics adapter draws the camera.
//!
//! Pixels are bit-identical only for one adapter and driver, and an agent trained on one
//! adapter's pixels sees other pixels on another. So the default everywhere is Mesa's
//! software Vulkan driver (lavapipe), which draws the same pixels on every machine with the
//! same Mesa, GPU or not; a hardware adapter is an explicit choice
//! ([`AdapterChoice::Hardware`]), and neither choice ever falls back silently to the other or
//! to OpenGL. `WGPU_BACKEND` applies to the hardware choice only.

use super::error::RenderError;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AdapterChoice {
    /// Mesa lavapipe on Vulkan, or an error: the reproducible default.
    #[default]
    Software,
    /// The high-performance adapter (a GPU where there is one), on Vulkan or GL: faster on
    /// some machines, other pixels.
    Hardware,
}

impl AdapterChoice {
    pub fn name(self) -> &'static str {
        match self {
            AdapterChoice::Software => "software",
            AdapterChoice::Hardware => "hardware",
        }
    }
}

impl std::fmt::Display for AdapterChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for AdapterChoice {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "software" => Ok(AdapterChoice::Software),
            "hardware" => Ok(AdapterChoice::Hardware),
            other => Err(format!(
                "render adapter `{other}`: expected `software` (Mesa lavapipe, the default) or \
                 `hardware`"
            )),
        }
    }
}

/// What drew the pixels, for the record (`run.toml`, `bench perf` JSON, `bench doctor`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct AdapterRecord {
    pub choice: AdapterChoice,
    pub name: String,
    /// `Cpu` for lavapipe and llvmpipe, `DiscreteGpu`, `IntegratedGpu`, ...
    pub device_type: String,
    pub backend: String,
    pub driver: String,
    pub driver_info: String,
}

impl AdapterRecord {
    pub fn from_info(choice: AdapterChoice, info: &wgpu::AdapterInfo) -> AdapterRecord {
        AdapterRecord {
            choice,
            name: info.name.clone(),
            device_type: format!("{:?}", info.device_type),
            backend: info.backend.to_string(),
            driver: info.driver.clone(),
            driver_info: info.driver_info.clone(),
        }
    }

    /// One line: `llvmpipe (LLVM 15.0.6, 256 bits), Cpu, vulkan backend, driver llvmpipe Mesa ...`.
    pub fn describe(&self) -> String {
        format!(
            "{} ({}, {} backend, driver {} {}; --render-adapter {})",
            self.name, self.device_type, self.backend, self.driver, self.driver_info, self.choice
        )
    }

    /// The fields that decide the pixels: two records with the same key draw the same frames.
    pub fn pixel_key(&self) -> String {
        format!(
            "{} / {} / {} {}",
            self.name, self.backend, self.driver, self.driver_info
        )
    }
}

/// The adapter for `choice`, or an error that names what was found and how to choose another.
pub(super) fn pick(choice: AdapterChoice) -> Result<wgpu::Adapter, RenderError> {
    match choice {
        AdapterChoice::Software => {
            let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
            desc.backends = wgpu::Backends::VULKAN;
            let instance = wgpu::Instance::new(desc);
            let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::VULKAN));
            let found: Vec<String> = adapters
                .iter()
                .map(|a| {
                    let i = a.get_info();
                    format!("{} ({:?})", i.name, i.device_type)
                })
                .collect();
            adapters
                .into_iter()
                .find(|a| a.get_info().device_type == wgpu::DeviceType::Cpu)
                .ok_or_else(|| RenderError::NoSoftwareAdapter {
                    found: if found.is_empty() {
                        "no Vulkan adapter at all (is VK_ICD_FILENAMES set to a missing file, \
                         or is the Vulkan loader missing?)"
                            .into()
                    } else {
                        format!("Vulkan adapters found: {}", found.join(", "))
                    },
                })
        }
        AdapterChoice::Hardware => {
            let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
            if std::env::var_os("WGPU_BACKEND").is_none() {
                desc.backends = wgpu::Backends::VULKAN | wgpu::Backends::GL;
            }
            let instance = wgpu::Instance::new(desc);
            pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface: None,
                ..Default::default()
            }))
            .map_err(|e| RenderError::NoAdapter(e.to_string()))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn choices_parse_and_print_round_trip() {
        for c in [AdapterChoice::Software, AdapterChoice::Hardware] {
            assert_eq!(c.name().parse::<AdapterChoice>(), Ok(c));
        }
        assert!("gpu"
            .parse::<AdapterChoice>()
            .unwrap_err()
            .contains("software"));
        assert_eq!(AdapterChoice::default(), AdapterChoice::Software);
    }
}
