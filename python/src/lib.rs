//! `lvmdrive._core`: the simulator (`sim`) as a Python extension module.
//!
//! The Gymnasium classes live in the Python package (`lvmdrive/`); this module gives them a
//! single env ([`env::CoreEnv`]), a batch on `sim::VecEnv` ([`vec::CoreVecEnv`]) and the
//! scripted policies ([`policy::ScriptedPolicy`]). Every call that simulates or renders
//! copies its inputs into Rust first and runs with the GIL released (`Python::detach`), so
//! Python threads stepping different envs run in parallel. Bad input raises a Python
//! exception; nothing here panics on user input.

mod actions;
mod autoreset;
mod batch;
mod convert;
mod env;
mod errors;
mod policy;
mod vec;

use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Names of every registered scenario: the shipped files and the ones compiled in.
#[pyfunction]
fn scenario_names() -> Vec<String> {
    sim::scenario::registered_names()
}

/// What the Python side needs to know about a scenario (a registered name, a versioned id or
/// a path to a TOML file): `id`, `source`, `description`, `digest`, `dt_s`, `max_steps`,
/// `action_low`, `action_high` (physical `[accel m/s², steer rad]`).
#[pyfunction]
fn scenario_info<'py>(py: Python<'py>, scenario: &str) -> PyResult<Bound<'py, PyDict>> {
    let loaded = errors::load_scenario(scenario)?;
    let sc = &loaded.scenario;
    let d = PyDict::new(py);
    d.set_item("id", &sc.id)?;
    d.set_item("source", &loaded.source)?;
    d.set_item("description", &sc.description)?;
    d.set_item("digest", loaded.digest())?;
    d.set_item("dt_s", sc.task.dt_s)?;
    d.set_item("max_steps", sc.task.max_steps)?;
    d.set_item(
        "action_low",
        [sc.task.accel_mps2.min, sc.task.steer_rad.min],
    )?;
    d.set_item(
        "action_high",
        [sc.task.accel_mps2.max, sc.task.steer_rad.max],
    )?;
    Ok(d)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // Mesa warns on stderr without XDG_RUNTIME_DIR (servers, containers): set it before the
    // first device is opened.
    sim::render::prepare_headless_environment();
    m.add("ScenarioError", m.py().get_type::<errors::ScenarioError>())?;
    m.add_class::<env::CoreEnv>()?;
    m.add_class::<vec::CoreVecEnv>()?;
    m.add_class::<policy::ScriptedPolicy>()?;
    m.add_function(wrap_pyfunction!(scenario_names, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_info, m)?)?;
    m.add("STATE_NAMES", sim::env::STATE_NAMES.to_vec())?;
    m.add(
        "DEFAULT_ACTION_REPEAT",
        sim::protocol::DEFAULT_ACTION_REPEAT,
    )?;
    let size = sim::render::IMAGE_SIZE as usize;
    m.add("IMAGE_SHAPE", (size, size, 3))?;
    Ok(())
}
