//! The one error type of the transport.

/// What can go wrong between processes.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// A received message does not decode: what is wrong with it.
    #[error("malformed message: {0}")]
    Malformed(String),
    /// A received message has another encoding version.
    #[error("{0}")]
    Version(String),
    /// The caller asked for something impossible (bad endpoint, name, size).
    #[error("{0}")]
    Request(String),
    /// Zenoh refused (open, declare, put).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The controller refused an input or failed.
    #[error(transparent)]
    App(#[from] reflex_app::AppError),
    /// A recording cannot be read or written.
    #[error("recording {0}")]
    Recording(String),
    /// The peer did not answer in time.
    #[error("{0}")]
    Timeout(String),
}

/// Results of the transport.
pub type Result<T, E = TransportError> = std::result::Result<T, E>;
