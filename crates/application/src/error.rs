//! The one error type of the application layer.

use std::path::PathBuf;

/// Everything that can go wrong in `reflex-app`. Messages are complete: what, where (file,
/// line, column, field) and what to do.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// The engine refused an input (robot model, camera, noise parameters, ...).
    #[error(transparent)]
    Core(#[from] reflex_core::CoreError),

    /// A file could not be read or written.
    #[error("cannot {action} {path}: {source}")]
    Io {
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    /// A scenario file is not valid RON for a scenario (syntax, unknown or missing field,
    /// wrong type), with the position ron reports.
    #[error("{file}:{line}:{column}: {message}{}; hint: {hint}", field_note(.field))]
    Syntax {
        file: String,
        line: usize,
        column: usize,
        field: Option<String>,
        message: String,
        hint: String,
    },

    /// A scenario file parses but a value cannot be used.
    #[error("{file}: {path}: {message}")]
    Invalid {
        file: String,
        /// Where in the scenario, for example `obstacles[0] 'agv_box'.flow.speed`.
        path: String,
        message: String,
    },

    /// A file named by a scenario was found nowhere.
    #[error("{file}: {field}: '{given}' not found; searched: {}", searched.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))]
    NotFound {
        file: String,
        field: String,
        given: String,
        searched: Vec<PathBuf>,
    },

    /// A request the controller cannot answer (NaN, a value out of range, ...).
    #[error("{0}")]
    Request(String),

    /// No camera has this index or name.
    #[error("{0}")]
    UnknownCamera(String),

    /// A buffer or vector has the wrong number of values.
    #[error("{0}")]
    WrongLength(String),

    /// A timestamp runs backwards (joint states, a camera's frames, ticks).
    #[error("{0}")]
    OutOfOrder(String),
}

fn field_note(field: &Option<String>) -> String {
    match field {
        Some(f) => format!(" (field '{f}')"),
        None => String::new(),
    }
}

/// Result alias of the application layer.
pub type Result<T> = std::result::Result<T, AppError>;
