//! The process's one graphics device, opened on first use from the adapter chosen before it.

use super::adapter::{pick, AdapterChoice, AdapterRecord};
use super::error::RenderError;
use std::sync::{Arc, Mutex, OnceLock};

/// The process-wide device: opening one is slow, so every renderer shares it.
pub struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter_info: wgpu::AdapterInfo,
    /// The adapter as the run records it.
    pub record: AdapterRecord,
}

static CHOICE: Mutex<Option<AdapterChoice>> = Mutex::new(None);

/// Sets the adapter for this process; must come before the first frame. Setting it again to
/// the same choice is fine; to another once the device is open is an error.
pub fn set_adapter_choice(choice: AdapterChoice) -> Result<(), RenderError> {
    let mut current = CHOICE.lock().unwrap_or_else(|e| e.into_inner());
    if gpu_opened() && current.unwrap_or_default() != choice {
        return Err(RenderError::Device(format!(
            "the render adapter is already open as `{}`; `{choice}` must be chosen before \
             the first frame",
            current.unwrap_or_default()
        )));
    }
    *current = Some(choice);
    Ok(())
}

/// The adapter this process draws with (software unless set).
pub fn adapter_choice() -> AdapterChoice {
    CHOICE
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .unwrap_or_default()
}

static GPU: OnceLock<Result<Arc<Gpu>, RenderError>> = OnceLock::new();

/// Opens (once, with [`adapter_choice`]) and returns the shared headless device.
pub fn gpu() -> Result<Arc<Gpu>, RenderError> {
    GPU.get_or_init(|| open_gpu(adapter_choice())).clone()
}

fn gpu_opened() -> bool {
    GPU.get().is_some()
}

fn open_gpu(choice: AdapterChoice) -> Result<Arc<Gpu>, RenderError> {
    let adapter = pick(choice)?;
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("sim"),
        required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
        ..Default::default()
    }))
    .map_err(|e| RenderError::Device(e.to_string()))?;
    let info = adapter.get_info();
    Ok(Arc::new(Gpu {
        device,
        queue,
        record: AdapterRecord::from_info(choice, &info),
        adapter_info: info,
    }))
}
