//! Actions from Python: checked (dtype, shape, finite); their units and repeat as the
//! simulator's env protocol ([`sim::protocol`]) defines them.

use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// The scenario's map for the `actions` argument (`"physical"` or `"normalised"`): the
/// simulator's [`sim::ActionMap`], the harness's own rule for normalised actions.
pub fn action_map(actions: &str, spec: &sim::EnvSpec) -> PyResult<sim::ActionMap> {
    let units = sim::ActionUnits::parse(actions).map_err(PyValueError::new_err)?;
    Ok(sim::ActionMap::new(units, spec))
}

/// The `action_repeat` argument: env steps per `step()` call, at least one; by default the
/// harness's ([`sim::protocol::DEFAULT_ACTION_REPEAT`]).
pub fn action_repeat(repeat: Option<u64>) -> PyResult<u32> {
    match repeat {
        None => Ok(sim::protocol::DEFAULT_ACTION_REPEAT),
        Some(r) => sim::protocol::check_action_repeat(r).map_err(PyValueError::new_err),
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
