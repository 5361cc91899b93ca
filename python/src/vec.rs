//! A batch on `sim::VecEnv`: N cars, one renderer, every camera in one submission (none when
//! only states are observed and nothing is rendered), and Gymnasium's next-step (the
//! VecEnv's) or same-step auto-reset (env `i` seeded `base + i`, then `base + i + k·N`).

use crate::actions::{self, read_actions};
use crate::autoreset::{Autoreset, Finals};
use crate::batch::Batch;
use crate::convert;
use crate::errors::{self, CoreError};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use sim::protocol::Decision;
use sim::{Action, ObsMode, VecEnv};
use std::sync::Mutex;

struct Inner {
    venv: VecEnv,
    /// The last batch of camera images, kept for `render()` when it was asked for.
    frames: Option<Vec<u8>>,
}

/// N envs of one scenario stepped together. The GIL is released while they run.
#[pyclass(frozen, module = "lvmdrive._core")]
pub struct CoreVecEnv {
    inner: Mutex<Option<Inner>>,
    n: usize,
    mode: ObsMode,
    map: sim::ActionMap,
    repeat: u32,
    /// Keep each batch's images for `render()`.
    keep_frames: bool,
    autoreset: Autoreset,
}

impl CoreVecEnv {
    fn keep(&self, inner: &mut Inner, batch: &Batch) {
        if self.keep_frames {
            inner.frames = Some(batch.images.clone());
        }
    }

    fn images_needed(&self) -> bool {
        self.mode.needs_image() || self.keep_frames
    }

    fn to_python<'py>(
        &self,
        py: Python<'py>,
        batch: Batch,
        ended: &[Option<&'static str>],
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, pyo3::types::PyDict>)> {
        let images = if self.mode.needs_image() {
            batch.images
        } else {
            Vec::new()
        };
        let obs = convert::batch_obs(py, self.mode, self.n, images, batch.states)?;
        let info = convert::batch_info_dict(py, &batch.infos, ended, &vec![true; self.n])?;
        Ok((obs, info))
    }
}

#[pymethods]
impl CoreVecEnv {
    /// `num_envs` envs of `scenario`; `obs_mode`, `actions` and `action_repeat` as for
    /// `CoreEnv`; `keep_frames` keeps each batch's camera images for `render()`; `autoreset`
    /// `"next_step"` or `"same_step"`, Gymnasium's modes.
    #[new]
    #[pyo3(signature = (scenario, num_envs, obs_mode = "image", actions = "physical", action_repeat = None, keep_frames = false, autoreset = "next_step"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scenario: &str,
        num_envs: usize,
        obs_mode: &str,
        actions: &str,
        action_repeat: Option<u64>,
        keep_frames: bool,
        autoreset: &str,
    ) -> PyResult<CoreVecEnv> {
        let autoreset = Autoreset::parse(autoreset)?;
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let mode = convert::obs_mode(obs_mode)?;
        let repeat = actions::action_repeat(action_repeat)?;
        let loaded = errors::load_scenario(scenario)?;
        // State observations without render(): no renderer, the batch runs at physics speed.
        let camera = mode.needs_image() || keep_frames;
        let venv = py
            .detach(move || {
                if camera {
                    VecEnv::new(&loaded.scenario, num_envs)
                } else {
                    Ok(VecEnv::without_camera(&loaded.scenario, num_envs))
                }
            })
            .map_err(|e| CoreError::Env(e).into_py(py))?;
        let map = actions::action_map(actions, &venv.spec())?;
        Ok(CoreVecEnv {
            inner: Mutex::new(Some(Inner { venv, frames: None })),
            n: num_envs,
            mode,
            map,
            repeat,
            keep_frames,
            autoreset,
        })
    }

    /// Resets every env, env `i` with seed `base_seed + i`: `(obs, info)`.
    fn reset<'py>(&self, py: Python<'py>, base_seed: u64) -> PyResult<Bound<'py, PyTuple>> {
        let images = self.images_needed();
        let batch = errors::with_inner(py, &self.inner, |inner| {
            let out = inner.venv.reset(base_seed)?;
            let items = out.iter().map(|(o, i)| (o, i, 0.0, false, false));
            let batch = Batch::gather(self.n, items, images);
            self.keep(inner, &batch);
            Ok(batch)
        })?;
        let (obs, info) = self.to_python(py, batch, &vec![None; self.n])?;
        PyTuple::new(py, [obs, info.into_any()])
    }

    /// One decision of every env, `actions` of shape `(num_envs, 2)`, each applied for
    /// `action_repeat` env steps (fewer if its episode ends). Next-step: an env whose episode
    /// ended on the previous call ignores its action and starts its next episode (reward 0).
    /// Same-step: an env whose episode ends returns its next episode's first observation,
    /// the last one in `info["final_obs"]`. `(obs, rewards, terminated, truncated, info)`.
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let actions: Vec<Action> = read_actions(actions, Some(self.n))?
            .into_iter()
            .map(|a| self.map.to_physical(a))
            .collect();
        let images = self.images_needed();
        let (batch, ended, finals) = errors::with_inner(py, &self.inner, |inner| {
            let decisions: Vec<Decision> = inner.venv.step_repeated(&actions, self.repeat)?;
            let items = decisions
                .iter()
                .map(|d| (&d.obs, &d.info, d.reward, d.terminated, d.truncated));
            let mut batch = Batch::gather(self.n, items, images);
            let mut ended = batch.ended();
            let finals = match self.autoreset {
                Autoreset::SameStep => {
                    Some(Finals::restart(&mut inner.venv, &mut batch, &mut ended)?)
                }
                Autoreset::NextStep => None,
            };
            self.keep(inner, &batch);
            Ok((batch, ended, finals))
        })?;
        let rewards = numpy::PyArray1::from_slice(py, &batch.rewards);
        let terminated = numpy::PyArray1::from_slice(py, &batch.terminated);
        let truncated = numpy::PyArray1::from_slice(py, &batch.truncated);
        let (obs, info) = self.to_python(py, batch, &ended)?;
        if let Some(finals) = finals {
            finals.add_to(py, self.mode, self.n, &info)?;
        }
        (obs, rewards, terminated, truncated, info).into_pyobject(py)
    }

    /// Each env's last camera image scaled up `scale` times: a list of `(64·scale,
    /// 64·scale, 3)` u8 arrays.
    #[pyo3(signature = (scale = 4))]
    fn render<'py>(&self, py: Python<'py>, scale: usize) -> PyResult<Vec<Bound<'py, PyAny>>> {
        convert::check_render_scale(scale)?;
        if !self.keep_frames {
            return Err(PyValueError::new_err(
                "this vector env keeps no frames: pass render_mode=\"rgb_array\"",
            ));
        }
        let frames = errors::with_inner(py, &self.inner, |inner| {
            let all = inner
                .frames
                .as_ref()
                .ok_or(CoreError::Env(sim::EnvError::NotReset))?;
            Ok(all
                .chunks_exact(sim::render::IMAGE_BYTES)
                .map(|f| convert::upscale(f, scale))
                .collect::<Vec<_>>())
        })?;
        frames
            .into_iter()
            .map(|f| convert::frame_array(py, f))
            .collect()
    }

    /// Drops the simulators and the renderer; later calls raise `RuntimeError`.
    fn close(&self) {
        if let Ok(mut guard) = self.inner.lock() {
            *guard = None;
        }
    }
}
