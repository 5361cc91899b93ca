//! The crate's error type: every fallible public function returns [`AgentError`].

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("config: {0}")]
    Config(String),
    #[error("replay: {0}")]
    Replay(String),
    #[error("observation or action does not match the spec: {0}")]
    Spec(String),
    #[error("checkpoint {path}: {reason}")]
    Checkpoint { path: PathBuf, reason: String },
    /// A NaN or ±inf in a loss or gradient; the component's optimiser step was not taken.
    #[error("non-finite {what} in the {component} update")]
    NonFinite { component: String, what: String },
    #[error("device: {0}")]
    Device(String),
}

pub type Result<T, E = AgentError> = std::result::Result<T, E>;

/// Attaches the path to an I/O error.
pub(crate) fn io_err(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> AgentError {
    let path = path.into();
    move |source| AgentError::Io { path, source }
}
