//! Rust errors as Python exceptions: the message is the one the CLI prints.

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use sim::EnvError;

pyo3::create_exception!(
    _core,
    ScenarioError,
    PyValueError,
    "A scenario that cannot be loaded: unknown name, unreadable file, or a field that fails \
     validation. The message names the file, line, field and reason, as `bench` prints them."
);

/// Loads a scenario by registered name, versioned id or path.
pub fn load_scenario(name_or_path: &str) -> PyResult<sim::LoadedScenario> {
    sim::scenario::load(name_or_path).map_err(|e| ScenarioError::new_err(e.to_string()))
}

/// What can go wrong while the GIL is released; turned into a Python exception afterwards.
#[derive(Debug)]
pub enum CoreError {
    Env(EnvError),
    /// The env was closed.
    Closed,
    /// An earlier call panicked while holding the env: its state is unknown.
    Poisoned,
}

impl From<EnvError> for CoreError {
    fn from(e: EnvError) -> Self {
        CoreError::Env(e)
    }
}

impl From<sim::protocol::DecisionError> for CoreError {
    fn from(e: sim::protocol::DecisionError) -> Self {
        CoreError::Env(e.into_env_error())
    }
}

impl CoreError {
    pub fn into_py(self, py: Python<'_>) -> PyErr {
        match self {
            CoreError::Env(e @ EnvError::InvalidAction { .. }) => {
                PyValueError::new_err(e.to_string())
            }
            CoreError::Env(e @ (EnvError::NotReset | EnvError::EpisodeOver)) => {
                reset_needed(py, &e.to_string())
            }
            CoreError::Env(e @ EnvError::Render(_)) => PyRuntimeError::new_err(e.to_string()),
            CoreError::Closed => PyRuntimeError::new_err("the environment is closed"),
            CoreError::Poisoned => PyRuntimeError::new_err(
                "the environment is unusable after an internal error in an earlier call",
            ),
        }
    }
}

/// `gymnasium.error.ResetNeeded`, the exception Gymnasium's own wrappers raise for a step
/// without a reset; a `RuntimeError` if Gymnasium cannot be imported.
fn reset_needed(py: Python<'_>, message: &str) -> PyErr {
    let class = py
        .import("gymnasium.error")
        .and_then(|m| m.getattr("ResetNeeded"));
    match class {
        Ok(class) => match class.call1((message,)) {
            Ok(instance) => PyErr::from_value(instance),
            Err(e) => e,
        },
        Err(_) => PyRuntimeError::new_err(message.to_string()),
    }
}

pub type CoreResult<T> = Result<T, CoreError>;

/// Runs `f` on an env's state with the GIL released, raising the Python exception of its
/// error.
pub fn with_inner<I: Send, T: Send>(
    py: Python<'_>,
    m: &std::sync::Mutex<Option<I>>,
    f: impl FnOnce(&mut I) -> CoreResult<T> + Send,
) -> PyResult<T> {
    py.detach(|| {
        let mut guard = lock(m)?;
        f(guard.as_mut().expect("lock() refuses a closed env"))
    })
    .map_err(|e| e.into_py(py))
}

/// Locks an env's state, mapping a poisoned lock and a closed env to [`CoreError`].
pub fn lock<T>(
    m: &std::sync::Mutex<Option<T>>,
) -> CoreResult<std::sync::MutexGuard<'_, Option<T>>> {
    let guard = m.lock().map_err(|_| CoreError::Poisoned)?;
    if guard.is_none() {
        return Err(CoreError::Closed);
    }
    Ok(guard)
}
