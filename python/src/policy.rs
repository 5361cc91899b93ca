//! The simulator's scripted policies for Python: the seeded Gaussian random policy and the
//! lane-follow controller, the same code `bench sim` and the report's reference lines use.

use crate::actions::action_map;
use crate::convert::info_from_dict;
use crate::errors;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sim::policy::{LaneFollow, Policy, RandomPolicy};
use std::sync::Mutex;

/// `ScriptedPolicy(kind, scenario, seed=0, num_envs=None, actions="physical")`: `kind` is
/// "random" (seeded `seed`, or `seed + i` for env `i` of a batch) or "lane-follow".
/// `act(info)` takes the `info` of the last reset or step and returns the action as float64:
/// shape `(2,)`, or `(num_envs, 2)` for a batch's `info`.
#[pyclass(frozen, module = "lvmdrive._core")]
pub struct ScriptedPolicy {
    policies: Mutex<Vec<Box<dyn Policy + Send>>>,
    batched: bool,
    map: sim::ActionMap,
}

#[pymethods]
impl ScriptedPolicy {
    #[new]
    #[pyo3(signature = (kind, scenario, seed = 0, num_envs = None, actions = "physical"))]
    fn new(
        kind: &str,
        scenario: &str,
        seed: u64,
        num_envs: Option<usize>,
        actions: &str,
    ) -> PyResult<ScriptedPolicy> {
        let loaded = errors::load_scenario(scenario)?;
        let sc = &loaded.scenario;
        let spec = sim::env::World::new(sc).spec();
        if num_envs == Some(0) {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let n = num_envs.unwrap_or(1);
        let policies = (0..n as u64)
            .map(|i| -> PyResult<Box<dyn Policy + Send>> {
                match kind {
                    "random" => Ok(Box::new(RandomPolicy::new(&spec, seed.wrapping_add(i)))),
                    "lane-follow" => Ok(Box::new(LaneFollow::new(sc))),
                    other => Err(PyValueError::new_err(format!(
                        "unknown policy {other:?}: \"random\" or \"lane-follow\""
                    ))),
                }
            })
            .collect::<PyResult<_>>()?;
        Ok(ScriptedPolicy {
            policies: Mutex::new(policies),
            batched: num_envs.is_some(),
            map: action_map(actions, &spec)?,
        })
    }

    fn act<'py>(&self, py: Python<'py>, info: &Bound<'py, PyDict>) -> PyResult<Bound<'py, PyAny>> {
        let mut policies = self.policies.lock().map_err(|_| {
            pyo3::exceptions::PyRuntimeError::new_err("the policy failed in an earlier call")
        })?;
        if !self.batched {
            let action = policies[0].act(&info_from_dict(info, None)?);
            return Ok(PyArray1::from_slice(py, &self.map.express(&action)).into_any());
        }
        let mut out = Vec::with_capacity(policies.len() * 2);
        for (i, p) in policies.iter_mut().enumerate() {
            out.extend(self.map.express(&p.act(&info_from_dict(info, Some(i))?)));
        }
        let n = policies.len();
        Ok(Array2::from_shape_vec((n, 2), out)
            .expect("two values per env")
            .into_pyarray(py)
            .into_any())
    }
}
