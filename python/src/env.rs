//! One env: a `sim` car, and a camera when images are observed or rendered.
//!
//! Built from `sim`'s parts (`Car`, `World`, `Renderer`) as `sim::DrivingEnv` is, so that the
//! state-only mode runs without a renderer at physics speed; the images are the same bytes
//! as `DrivingEnv`'s (the pytest suite checks them against `bench sim`'s digest).

use crate::actions::{self, read_actions};
use crate::convert;
use crate::errors::{self, CoreError};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use sim::env::{Car, World};
use sim::protocol::step_repeated;
use sim::render::{Renderer, IMAGE_BYTES};
use sim::{Action, Env, EnvError, EnvSpec, Info, Obs, ObsMode, Step};
use std::sync::Mutex;

struct Inner {
    car: Car,
    /// Present when images are observed or rendered.
    renderer: Option<Renderer>,
    /// The camera image of the current state, once rendered.
    frame: Option<Vec<u8>>,
    /// Draw the camera for each observation (else only for `render()`).
    observe_image: bool,
}

impl Inner {
    fn render_now(&mut self) -> Result<Vec<u8>, EnvError> {
        if let Some(frame) = &self.frame {
            return Ok(frame.clone());
        }
        let renderer = self
            .renderer
            .as_mut()
            .expect("envs that observe or render images have a renderer");
        let mut out = [vec![0; IMAGE_BYTES]];
        renderer.render(&[self.car.camera_view()], &mut out)?;
        let [frame] = out;
        self.frame = Some(frame.clone());
        Ok(frame)
    }
}

/// The env protocol's view of this env ([`sim::protocol::step_repeated`] drives it): the
/// camera is drawn only for an observation that includes the image.
impl Env for Inner {
    fn spec(&self) -> EnvSpec {
        self.car.world().spec()
    }

    fn reset(&mut self, seed: u64) -> Result<(Obs, Info), EnvError> {
        let info = self.car.reset(seed);
        let obs = Obs {
            is_first: true,
            ..self.observe()?
        };
        Ok((obs, info))
    }

    fn step_unrendered(&mut self, action: &Action) -> Result<Step, EnvError> {
        let step = self.car.step_unrendered(action)?;
        self.frame = None;
        Ok(step)
    }

    fn observe(&mut self) -> Result<Obs, EnvError> {
        self.frame = None;
        let image = if self.observe_image {
            self.render_now()?
        } else {
            Vec::new()
        };
        Ok(Obs {
            image,
            state: self.car.state_vector(),
            is_first: false,
        })
    }
}

/// One env of a scenario. `reset(seed)`, `step(action)` and `render(scale)`; the GIL is
/// released while the simulator runs.
#[pyclass(frozen, module = "lvmdrive._core")]
pub struct CoreEnv {
    inner: Mutex<Option<Inner>>,
    mode: ObsMode,
    map: sim::ActionMap,
    repeat: u32,
    has_camera: bool,
}

impl CoreEnv {
    fn to_python<'py>(
        &self,
        py: Python<'py>,
        obs: Obs,
        info: &Info,
        ended: Option<&str>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyDict>)> {
        let image = self.mode.needs_image().then_some(obs.image);
        let obs = convert::obs(py, self.mode, image, obs.state)?;
        Ok((obs, convert::info_dict(py, info, ended)?))
    }
}

#[pymethods]
impl CoreEnv {
    /// `scenario`: a registered name, versioned id or path. `obs_mode`: "image", "state" or
    /// "both". `actions`: "physical" or "normalised". `action_repeat`: env steps per
    /// `step()`, rewards summed (the harness's default unless given). `camera`: keep a
    /// renderer even when only the state is observed (for `render()`).
    #[new]
    #[pyo3(signature = (scenario, obs_mode = "image", actions = "physical", action_repeat = None, camera = false))]
    fn new(
        py: Python<'_>,
        scenario: &str,
        obs_mode: &str,
        actions: &str,
        action_repeat: Option<u64>,
        camera: bool,
    ) -> PyResult<CoreEnv> {
        let mode = convert::obs_mode(obs_mode)?;
        let repeat = actions::action_repeat(action_repeat)?;
        let loaded = errors::load_scenario(scenario)?;
        let with_camera = camera || mode.needs_image();
        let built = py.detach(move || -> Result<_, sim::EnvError> {
            let world = World::new(&loaded.scenario);
            let renderer = if with_camera {
                Some(world.renderer(1)?)
            } else {
                None
            };
            let spec = world.spec();
            Ok((Car::new(world), renderer, spec))
        });
        let (car, renderer, spec) = built.map_err(|e| CoreError::Env(e).into_py(py))?;
        Ok(CoreEnv {
            inner: Mutex::new(Some(Inner {
                car,
                renderer,
                frame: None,
                observe_image: mode.needs_image(),
            })),
            mode,
            map: actions::action_map(actions, &spec)?,
            repeat,
            has_camera: with_camera,
        })
    }

    /// Starts an episode from `seed`: `(obs, info)`.
    fn reset<'py>(&self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyTuple>> {
        let (obs, info) = errors::with_inner(py, &self.inner, |inner| Ok(inner.reset(seed)?))?;
        let (obs, info) = self.to_python(py, obs, &info, None)?;
        PyTuple::new(py, [obs, info.into_any()])
    }

    /// One decision, applied for `action_repeat` env steps (fewer if the episode ends):
    /// `(obs, reward, terminated, truncated, info)` with the rewards summed and the last
    /// step's observation and `info`.
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let [a] = read_actions(action, None)?[..] else {
            unreachable!("read_actions(None) returns one action")
        };
        let action: Action = self.map.to_physical(a);
        let d = errors::with_inner(py, &self.inner, |inner| {
            Ok(step_repeated(inner, &action, self.repeat)?)
        })?;
        let ended = convert::ended(&d.info, d.terminated, d.truncated);
        let (obs, info) = self.to_python(py, d.obs, &d.info, ended)?;
        (obs, d.reward, d.terminated, d.truncated, info).into_pyobject(py)
    }

    /// The camera image of the current state scaled up `scale` times, `(64·scale, 64·scale,
    /// 3)` u8; rendered now if the env observes only the state.
    #[pyo3(signature = (scale = 4))]
    fn render<'py>(&self, py: Python<'py>, scale: usize) -> PyResult<Bound<'py, PyAny>> {
        convert::check_render_scale(scale)?;
        if !self.has_camera {
            return Err(PyValueError::new_err(
                "this env was made without a camera: pass render_mode=\"rgb_array\"",
            ));
        }
        let frame = errors::with_inner(py, &self.inner, |inner| {
            Ok(convert::upscale(&inner.render_now()?, scale))
        })?;
        convert::frame_array(py, frame)
    }

    /// Drops the simulator and its renderer; later calls raise `RuntimeError`.
    fn close(&self) {
        if let Ok(mut guard) = self.inner.lock() {
            *guard = None;
        }
    }
}
