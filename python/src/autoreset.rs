//! Gymnasium's auto-reset modes on the batch. Next-step is the Rust `VecEnv`'s own rule;
//! same-step restarts every env whose episode ended within the step that ended it, and hands
//! the ended episodes' last observations and infos over in `info["final_obs"]` and
//! `info["final_info"]`, shaped as `SyncVectorEnv` shapes them.

use crate::batch::Batch;
use crate::convert;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sim::{EnvError, Info, ObsMode, VecEnv};

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Autoreset {
    NextStep,
    SameStep,
}

impl Autoreset {
    /// The `autoreset` argument: `"next_step"` or `"same_step"`.
    pub fn parse(s: &str) -> PyResult<Autoreset> {
        match s {
            "next_step" => Ok(Autoreset::NextStep),
            "same_step" => Ok(Autoreset::SameStep),
            other => Err(PyValueError::new_err(format!(
                "autoreset must be \"next_step\" or \"same_step\", not {other:?}"
            ))),
        }
    }
}

/// The last observation and info of each episode that a same-step batch step ended.
pub struct Finals {
    envs: Vec<usize>,
    obs: Vec<(Vec<u8>, Vec<f32>)>,
    infos: Vec<Info>,
    ended: Vec<Option<&'static str>>,
}

impl Finals {
    /// Restarts each env of `venv` whose episode ended in `batch`, moving its last
    /// observation and info out of `batch` (and `ended`) into the returned `Finals` and its
    /// new episode's first ones in.
    pub fn restart(
        venv: &mut VecEnv,
        batch: &mut Batch,
        ended: &mut [Option<&'static str>],
    ) -> Result<Finals, EnvError> {
        let restarted = venv.reset_done()?;
        let mut finals = Finals {
            envs: Vec::with_capacity(restarted.len()),
            obs: Vec::with_capacity(restarted.len()),
            infos: Vec::with_capacity(restarted.len()),
            ended: vec![None; ended.len()],
        };
        for (i, obs, info) in restarted {
            finals.envs.push(i);
            finals.obs.push(batch.obs_of(i));
            finals.infos.push(batch.infos[i]);
            finals.ended[i] = ended[i].take();
            batch.replace(i, &obs, info);
        }
        Ok(finals)
    }

    /// Adds `final_obs`, `final_info` and their masks to `info`, when an episode ended.
    pub fn add_to<'py>(
        self,
        py: Python<'py>,
        mode: ObsMode,
        n: usize,
        info: &Bound<'py, PyDict>,
    ) -> PyResult<()> {
        if self.envs.is_empty() {
            return Ok(());
        }
        let mut infos = vec![Info::default(); n];
        let mut present = vec![false; n];
        let mut obs = Vec::with_capacity(self.envs.len());
        for ((&i, (image, state)), final_info) in self.envs.iter().zip(self.obs).zip(self.infos) {
            infos[i] = final_info;
            present[i] = true;
            let image = mode.needs_image().then_some(image);
            obs.push((i, convert::obs(py, mode, image, state)?));
        }
        info.set_item("final_obs", convert::object_array(py, n, obs))?;
        info.set_item("_final_obs", convert::mask_at(py, n, &self.envs))?;
        let final_info = convert::batch_info_dict(py, &infos, &self.ended, &present)?;
        info.set_item("final_info", final_info)?;
        info.set_item("_final_info", convert::mask_at(py, n, &self.envs))
    }
}
