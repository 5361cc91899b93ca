//! What can go wrong in opening the device and drawing a frame.

#[derive(Debug, Clone, thiserror::Error)]
pub enum RenderError {
    #[error(
        "no graphics adapter: {0} (run scripts/setup to install Mesa's software Vulkan driver)"
    )]
    NoAdapter(String),
    #[error(
        "no software Vulkan adapter (Mesa lavapipe): {found}. Frames are drawn by lavapipe by \
         default so that pixels are identical across machines, and the renderer does not fall \
         back to another adapter or to OpenGL, which draw other pixels. Install lavapipe \
         (scripts/setup; Debian: mesa-vulkan-drivers libvulkan1), or choose another adapter \
         explicitly with `--render-adapter hardware` (or BENCH_RENDER_ADAPTER=hardware; in a \
         run, `--set run.render_adapter=hardware`)"
    )]
    NoSoftwareAdapter { found: String },
    #[error("cannot open the graphics device: {0}")]
    Device(String),
    #[error("reading the frame back failed: {0}")]
    Readback(String),
}
