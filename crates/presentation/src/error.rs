//! The one error type of the command-line tool.

/// What can make a `reflex` command fail.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// The user's input is wrong: exit code 2.
    #[error("{0}")]
    Input(String),
    /// The engine refused the input (bad model, unknown joint, ...): exit code 2.
    #[error(transparent)]
    Core(#[from] reflex_core::CoreError),
    /// A configuration or the controller refused the input (file, line, field): exit code 2.
    #[error(transparent)]
    App(#[from] reflex_app::AppError),
    /// A scenario or the simulation refused the input: exit code 2.
    #[error(transparent)]
    Sim(#[from] reflex_sim::SimError),
    /// The network or a recording failed: exit code 1 (a malformed recording: 2).
    #[cfg(feature = "transport")]
    #[error(transparent)]
    Transport(#[from] reflex_transport::TransportError),
    /// A replay gave other commands than the recording: exit code 1.
    #[cfg(feature = "transport")]
    #[error("replay differs: {0}")]
    Replay(String),
    /// The viewer failed: exit code 2 for bad input, 1 otherwise (no display, no GPU).
    #[cfg(feature = "viewer")]
    #[error(transparent)]
    Viewer(#[from] reflex_viewer::ViewerError),
    /// Writing the output failed: exit code 1.
    #[error("cannot write output: {0}")]
    Output(#[from] std::io::Error),
}

impl CliError {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Input(_) | CliError::Core(_) | CliError::App(_) | CliError::Sim(_) => 2,
            CliError::Output(_) => 1,
            #[cfg(feature = "viewer")]
            CliError::Viewer(e) => match e {
                reflex_viewer::ViewerError::Input(_)
                | reflex_viewer::ViewerError::Sim(_)
                | reflex_viewer::ViewerError::App(_)
                | reflex_viewer::ViewerError::Core(_)
                | reflex_viewer::ViewerError::Read { .. } => 2,
                reflex_viewer::ViewerError::Window(_)
                | reflex_viewer::ViewerError::Screenshot(_) => 1,
            },
            #[cfg(feature = "transport")]
            CliError::Replay(_) => 1,
            #[cfg(feature = "transport")]
            CliError::Transport(e) => match e {
                reflex_transport::TransportError::Request(_)
                | reflex_transport::TransportError::App(_)
                | reflex_transport::TransportError::Recording(_) => 2,
                _ => 1,
            },
        }
    }
}
