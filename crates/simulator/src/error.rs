//! The one error type of the simulator.

use reflex_app::AppError;
use reflex_core::CoreError;

/// Everything that can go wrong in `reflex-sim`. Messages are complete: what, where and what
/// to do.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A scenario file or the controller refused an input (syntax, values, files).
    #[error(transparent)]
    App(#[from] AppError),

    /// The engine refused an input (robot model, camera, noise parameters, ...).
    #[error(transparent)]
    Core(#[from] CoreError),

    /// A request that the simulation cannot answer (unknown camera, wrong joint count, ...).
    #[error("{0}")]
    Request(String),

    /// A geometric query parry cannot answer for a pair of shapes.
    #[error("ground truth: {0}")]
    GroundTruth(String),
}

/// Result alias of the simulator.
pub type Result<T> = std::result::Result<T, SimError>;
