//! The one error type of the viewer.

/// Everything that can make `reflex view` fail. Messages say what, where and what to do.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// The user's input is wrong (path, flag value, run folder).
    #[error("{0}")]
    Input(String),
    /// A scenario or the simulation refused the input.
    #[error(transparent)]
    Sim(#[from] reflex_sim::SimError),
    /// A scenario file or the controller refused an input (file, line, field).
    #[error(transparent)]
    App(#[from] reflex_app::AppError),
    /// The engine refused an input (robot model, camera, pipeline).
    #[error(transparent)]
    Core(#[from] reflex_core::CoreError),
    /// A file of a run folder cannot be read.
    #[error("cannot read {path}: {source}")]
    Read {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    /// The window or the GPU could not be set up (no display, no Vulkan driver).
    #[error("cannot open the viewer's window: {0}")]
    Window(String),
    /// A screenshot could not be taken or written.
    #[error("screenshot: {0}")]
    Screenshot(String),
}

/// Result alias of the viewer.
pub type Result<T> = std::result::Result<T, ViewerError>;
