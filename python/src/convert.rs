//! Observations and `info` as Python objects: new arrays and dicts on every call.
//!
//! A single env's `info` and a batch's hold the same keys; the batch's follow Gymnasium's
//! vector convention (an array per key, and a `_key` mask: all true, except in a same-step
//! batch's `final_info`), so a `SyncVectorEnv` of single envs and the Rust batch give equal
//! dicts.

use numpy::ndarray::{Array1, Array2, Array3, Array4, ShapeError};
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::{PyKeyError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use sim::env::InfoField;
use sim::render::IMAGE_SIZE;
use sim::{Info, ObsMode};

/// The `obs_mode` argument: the simulator's [`ObsMode`].
pub fn obs_mode(s: &str) -> PyResult<ObsMode> {
    ObsMode::parse(s).map_err(PyValueError::new_err)
}

/// How an episode ended, for `info["ended"]`: `None` while it runs.
pub fn ended(info: &Info, terminated: bool, truncated: bool) -> Option<&'static str> {
    if terminated {
        Some(if info.collision {
            "collision"
        } else if info.off_road {
            "off_road"
        } else {
            "stalled"
        })
    } else if truncated {
        Some("time_limit")
    } else {
        None
    }
}

/// One env's `info`: the diagnostics, `reward_terms` (a dict of the named terms, each a
/// positive penalty except `alive`), `step`, `seed` and `ended`.
pub fn info_dict<'py>(
    py: Python<'py>,
    info: &Info,
    ended: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("step", info.step as i64)?;
    d.set_item("seed", info.seed as i64)?;
    for f in Info::FLOATS {
        d.set_item(f.name, (f.get)(info))?;
    }
    for f in Info::FLAGS {
        d.set_item(f.name, (f.get)(info))?;
    }
    let terms = PyDict::new(py);
    for (name, x) in info.reward_terms.named() {
        terms.set_item(name, x)?;
    }
    d.set_item("reward_terms", terms)?;
    d.set_item("ended", ended)?;
    Ok(d)
}

fn mask<'py>(py: Python<'py>, present: &[bool]) -> Bound<'py, PyArray1<bool>> {
    PyArray1::from_slice(py, present)
}

fn column<'py, T: numpy::Element>(
    py: Python<'py>,
    d: &Bound<'py, PyDict>,
    name: &str,
    values: Vec<T>,
    present: &[bool],
) -> PyResult<()> {
    d.set_item(name, Array1::from_vec(values).into_pyarray(py))?;
    d.set_item(format!("_{name}"), mask(py, present))
}

fn field_columns<'py, T: numpy::Element>(
    py: Python<'py>,
    d: &Bound<'py, PyDict>,
    fields: &[InfoField<T>],
    infos: &[&Info],
    present: &[bool],
) -> PyResult<()> {
    for f in fields {
        let values = infos.iter().map(|&i| (f.get)(i)).collect();
        column(py, d, f.name, values, present)?;
    }
    Ok(())
}

/// A batch's `info`: the keys of [`info_dict`], each an array over the envs with its mask.
/// `present[i]` false marks an env without this info (Gymnasium's `final_info` holds only
/// the envs whose episode ended): its mask entries are false and its values those of
/// `SyncVectorEnv`'s fill (0, false, None), whatever `infos[i]` holds.
pub fn batch_info_dict<'py>(
    py: Python<'py>,
    infos: &[Info],
    ended: &[Option<&str>],
    present: &[bool],
) -> PyResult<Bound<'py, PyDict>> {
    let blank = Info::default();
    let infos: Vec<&Info> = infos
        .iter()
        .zip(present)
        .map(|(i, &p)| if p { i } else { &blank })
        .collect();
    let d = PyDict::new(py);
    let ints = |get: fn(&Info) -> i64| infos.iter().map(|&i| get(i)).collect::<Vec<_>>();
    column(py, &d, "step", ints(|i| i.step as i64), present)?;
    column(py, &d, "seed", ints(|i| i.seed as i64), present)?;
    field_columns(py, &d, &Info::FLOATS, &infos, present)?;
    field_columns(py, &d, &Info::FLAGS, &infos, present)?;
    let terms = PyDict::new(py);
    for (k, (name, _)) in blank.reward_terms.named().iter().enumerate() {
        let values = infos.iter().map(|i| i.reward_terms.named()[k].1).collect();
        column(py, &terms, name, values, present)?;
    }
    d.set_item("reward_terms", terms)?;
    d.set_item("_reward_terms", mask(py, present))?;
    let ended: Vec<Py<PyAny>> = ended
        .iter()
        .zip(present)
        .map(|(e, &p)| match e {
            Some(s) if p => PyString::new(py, s).into_any().unbind(),
            _ => py.None(),
        })
        .collect();
    d.set_item("ended", PyArray1::from_vec(py, ended))?;
    d.set_item("_ended", mask(py, present))?;
    Ok(d)
}

/// Reads back what the scripted policies need from an `info` (one env's, or entry `index` of
/// a batch's): step, seed and the float fields; flags and `reward_terms` are left unset.
pub fn info_from_dict(d: &Bound<'_, PyDict>, index: Option<usize>) -> PyResult<Info> {
    let get = |name: &str| -> PyResult<Bound<'_, PyAny>> {
        let v = d.get_item(name)?.ok_or_else(|| {
            PyKeyError::new_err(format!(
                "info has no `{name}`: pass the info dict that reset() or step() returned"
            ))
        })?;
        match index {
            None => Ok(v),
            Some(i) => v.get_item(i),
        }
    };
    let mut info = Info {
        step: get("step")?.extract::<u32>()?,
        seed: get("seed")?.extract::<u64>()?,
        ..Info::default()
    };
    for f in Info::FLOATS {
        (f.set)(&mut info, get(f.name)?.extract::<f64>()?);
    }
    Ok(info)
}

/// One observation: the image `(64, 64, 3)` u8, the state `(8,)` f32, or a dict of both.
pub fn obs<'py>(
    py: Python<'py>,
    mode: ObsMode,
    image: Option<Vec<u8>>,
    state: Vec<f32>,
) -> PyResult<Bound<'py, PyAny>> {
    let s = IMAGE_SIZE as usize;
    let image = || -> PyResult<Bound<'py, PyAny>> {
        let v = image.expect("an image-observing env renders every step");
        let a = Array3::from_shape_vec((s, s, 3), v).map_err(shape_error)?;
        Ok(a.into_pyarray(py).into_any())
    };
    let state = Array1::from_vec(state).into_pyarray(py).into_any();
    match mode {
        ObsMode::Image => image(),
        ObsMode::State => Ok(state),
        ObsMode::Both => {
            let d = PyDict::new(py);
            d.set_item("image", image()?)?;
            d.set_item("state", state)?;
            Ok(d.into_any())
        }
    }
}

/// A batch of observations: images `(n, 64, 64, 3)` u8 and states `(n, 8)` f32, each in
/// one contiguous buffer.
pub fn batch_obs<'py>(
    py: Python<'py>,
    mode: ObsMode,
    n: usize,
    images: Vec<u8>,
    states: Vec<f32>,
) -> PyResult<Bound<'py, PyAny>> {
    let s = IMAGE_SIZE as usize;
    let dim = states.len() / n.max(1);
    let image = || -> PyResult<Bound<'py, PyAny>> {
        Ok(Array4::from_shape_vec((n, s, s, 3), images)
            .map_err(shape_error)?
            .into_pyarray(py)
            .into_any())
    };
    let state = Array2::from_shape_vec((n, dim), states)
        .map_err(shape_error)?
        .into_pyarray(py)
        .into_any();
    match mode {
        ObsMode::Image => image(),
        ObsMode::State => Ok(state),
        ObsMode::Both => {
            let d = PyDict::new(py);
            d.set_item("image", image()?)?;
            d.set_item("state", state)?;
            Ok(d.into_any())
        }
    }
}

/// `render(scale)`'s scale: 1 to 16 (a 1024-pixel square at most).
pub fn check_render_scale(scale: usize) -> PyResult<()> {
    if (1..=16).contains(&scale) {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "render scale must be 1 to 16, not {scale}"
        )))
    }
}

/// `frame` (64×64×3) scaled up `scale` times by repeating pixels: `(64·scale, 64·scale, 3)`.
pub fn upscale(frame: &[u8], scale: usize) -> Vec<u8> {
    let s = IMAGE_SIZE as usize;
    let big = s * scale;
    let mut out = Vec::with_capacity(big * big * 3);
    for y in 0..big {
        let row = &frame[(y / scale) * s * 3..][..s * 3];
        for px in row.chunks_exact(3) {
            for _ in 0..scale {
                out.extend_from_slice(px);
            }
        }
    }
    out
}

/// A frame from [`upscale`] as a `(h, w, 3)` u8 array.
pub fn frame_array<'py>(py: Python<'py>, frame: Vec<u8>) -> PyResult<Bound<'py, PyAny>> {
    let side = ((frame.len() / 3) as f64).sqrt() as usize;
    Ok(Array3::from_shape_vec((side, side, 3), frame)
        .map_err(shape_error)?
        .into_pyarray(py)
        .into_any())
}

fn shape_error(e: ShapeError) -> PyErr {
    PyRuntimeError::new_err(format!(
        "internal error: observation buffer of the wrong size: {e}"
    ))
}

/// An object array of `n` entries: `items`' objects at their indices, None elsewhere (as
/// `SyncVectorEnv` builds `final_obs`).
pub fn object_array<'py>(
    py: Python<'py>,
    n: usize,
    items: Vec<(usize, Bound<'py, PyAny>)>,
) -> Bound<'py, PyArray1<Py<PyAny>>> {
    let mut all: Vec<Py<PyAny>> = (0..n).map(|_| py.None()).collect();
    for (i, obj) in items {
        all[i] = obj.unbind();
    }
    PyArray1::from_vec(py, all)
}

/// A `_key` mask over `n` envs, true at `indices`.
pub fn mask_at<'py>(py: Python<'py>, n: usize, indices: &[usize]) -> Bound<'py, PyArray1<bool>> {
    let mut present = vec![false; n];
    indices.iter().for_each(|&i| present[i] = true);
    mask(py, &present)
}
