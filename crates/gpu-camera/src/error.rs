//! The one error type of the GPU camera.

/// Everything that can go wrong in `reflex-gpu`.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter: no Vulkan driver, or none that wgpu can use.
    #[error(
        "no GPU adapter: {0} (install a Vulkan driver; for the software one, Debian's \
         mesa-vulkan-drivers (lavapipe); the CPU camera needs none)"
    )]
    NoAdapter(String),
    /// The adapter exists but gives no device.
    #[error("the GPU adapter {adapter} gives no device: {message}")]
    Device { adapter: String, message: String },
    /// The image is larger than the adapter's textures.
    #[error(
        "a {width} x {height} image is larger than the adapter's textures ({max} pixels a side)"
    )]
    TooLarge { width: u32, height: u32, max: u32 },
    /// A body's shape cannot be drawn.
    #[error("scene body with label {label}: {message}")]
    Shape { label: u16, message: String },
    /// The device reported an error (validation, lost device, mapping).
    #[error("GPU: {0}")]
    Backend(String),
}

pub type Result<T> = std::result::Result<T, GpuError>;
