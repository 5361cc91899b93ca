//! The crate's error type: every fallible public function returns [`AgentError`].

use std::path::PathBuf;

/// The libtorch and I/O errors are part of the message and not also its `source()`: an error
/// chain printed whole (`{:#}`) would otherwise say them twice (a full disk's
/// `No space left on device` once per link).
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error("libtorch: {0}")]
    Torch(tch::TchError),
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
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

impl From<tch::TchError> for AgentError {
    fn from(e: tch::TchError) -> AgentError {
        AgentError::Torch(e)
    }
}

/// Attaches the path to an I/O error.
pub(crate) fn io_err(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> AgentError {
    let path = path.into();
    move |error| AgentError::Io { path, error }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A full disk's error is said once, however the chain is printed.
    #[test]
    fn an_io_error_is_said_once_in_the_whole_chain() {
        let e = io_err("/x/y")(std::io::Error::other("No space left on device"));
        assert_eq!(e.to_string(), "/x/y: No space left on device");
        // A chain printer (anyhow's `{:#}`) adds each source's text after the message.
        assert!(std::error::Error::source(&e).is_none());
    }
}
