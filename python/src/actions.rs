//! Actions from Python: checked (dtype, shape, finite) and mapped to physical units.

use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// How actions are given: in the scenario's physical units, or normalised to [-1, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Units {
    Physical,
    Normalised,
}

impl Units {
    pub fn parse(s: &str) -> PyResult<Units> {
        match s {
            "physical" => Ok(Units::Physical),
            "normalised" | "normalized" => Ok(Units::Normalised),
            other => Err(PyValueError::new_err(format!(
                "actions must be \"physical\" or \"normalised\", not {other:?}"
            ))),
        }
    }
}

/// Python's actions in the chosen units; normalised ones go through the scenario's
/// [`sim::ActionScale`], the harness's own map.
#[derive(Debug, Clone, Copy)]
pub struct ActionMap {
    pub units: Units,
    scale: sim::ActionScale,
}

impl ActionMap {
    pub fn new(units: Units, spec: &sim::EnvSpec) -> ActionMap {
        ActionMap {
            units,
            scale: sim::ActionScale::new(spec),
        }
    }

    /// Python's action (already checked finite) -> physical; normalised inputs are clipped to
    /// [-1, 1] first, physical ones are clipped by the simulator (and flagged in `info`).
    pub fn to_physical(self, a: [f64; 2]) -> sim::Action {
        match self.units {
            Units::Physical => sim::Action {
                accel: a[0],
                steer: a[1],
            },
            Units::Normalised => self.scale.to_physical(a),
        }
    }

    /// Physical -> this map's units (for the scripted policies).
    pub fn express(self, a: &sim::Action) -> [f64; 2] {
        match self.units {
            Units::Physical => [a.accel, a.steer],
            Units::Normalised => self.scale.to_normalised(a),
        }
    }
}

/// Reads `n` actions from a float array of shape `(2,)` (`n` = None: one env) or `(n, 2)`.
/// Lists and tuples go through `numpy.asarray`. Raises `TypeError` for a non-float dtype and
/// `ValueError` for a wrong shape or a NaN or infinite entry.
pub fn read_actions(obj: &Bound<'_, PyAny>, n: Option<usize>) -> PyResult<Vec<[f64; 2]>> {
    let py = obj.py();
    let owned;
    let array = match obj.cast::<PyUntypedArray>() {
        Ok(a) => a,
        Err(_) => {
            owned = py.import("numpy")?.getattr("asarray")?.call1((obj,))?;
            owned.cast::<PyUntypedArray>()?
        }
    };
    let expected: Vec<usize> = match n {
        None => vec![2],
        Some(n) => vec![n, 2],
    };
    let dtype = array.dtype();
    let values: Vec<f64> = if let Ok(a) = array.cast::<PyArrayDyn<f64>>() {
        check_shape(array.shape(), &expected)?;
        a.readonly().as_array().iter().copied().collect()
    } else if let Ok(a) = array.cast::<PyArrayDyn<f32>>() {
        check_shape(array.shape(), &expected)?;
        a.readonly().as_array().iter().map(|&x| x as f64).collect()
    } else {
        return Err(PyTypeError::new_err(format!(
            "action must be a float32 or float64 array of shape {}, got dtype {dtype}",
            shape_text(&expected)
        )));
    };
    let actions: Vec<[f64; 2]> = values.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    if let Some((i, a)) = actions
        .iter()
        .enumerate()
        .find(|(_, a)| !a.iter().all(|x| x.is_finite()))
    {
        let which = n.map(|_| format!(" for env {i}")).unwrap_or_default();
        return Err(PyValueError::new_err(format!(
            "action{which} must be finite numbers [accel, steer], got [{}, {}]",
            a[0], a[1]
        )));
    }
    Ok(actions)
}

fn check_shape(shape: &[usize], expected: &[usize]) -> PyResult<()> {
    if shape == expected {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "action must have shape {} ([accel, steer]{}), got {}",
            shape_text(expected),
            if expected.len() == 2 { " per env" } else { "" },
            shape_text(shape)
        )))
    }
}

fn shape_text(shape: &[usize]) -> String {
    match shape {
        [x] => format!("({x},)"),
        s => format!(
            "({})",
            s.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}
