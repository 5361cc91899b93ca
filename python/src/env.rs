//! One env: a `sim` car, and a camera when images are observed or rendered.
//!
//! Built from `sim`'s parts (`Car`, `World`, `Renderer`) as `sim::DrivingEnv` is, so that the
//! state-only mode runs without a renderer at physics speed; the images are the same bytes
//! as `DrivingEnv`'s (the pytest suite checks them against `bench sim`'s digest).

use crate::actions::{read_actions, ActionMap, Units};
use crate::convert::{self, ObsMode};
use crate::errors::{self, CoreError, CoreResult};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use sim::env::{Car, World};
use sim::render::{Renderer, IMAGE_BYTES};
use sim::{Action, Info};
use std::sync::Mutex;

struct Inner {
    car: Car,
    /// Present when images are observed or rendered.
    renderer: Option<Renderer>,
    /// The camera image of the current state, once rendered.
    frame: Option<Vec<u8>>,
}

impl Inner {
    fn render_now(&mut self) -> CoreResult<Vec<u8>> {
        if let Some(frame) = &self.frame {
            return Ok(frame.clone());
        }
        let renderer = self
            .renderer
            .as_mut()
            .expect("envs that observe or render images have a renderer");
        let mut out = [vec![0; IMAGE_BYTES]];
        renderer
            .render(&[self.car.camera_view()], &mut out)
            .map_err(|e| CoreError::Env(e.into()))?;
        let [frame] = out;
        self.frame = Some(frame.clone());
        Ok(frame)
    }
}

/// What one reset or step hands back to Python, gathered without the GIL.
struct Observed {
    image: Option<Vec<u8>>,
    state: Vec<f32>,
    info: Info,
}

/// One env of a scenario. `reset(seed)`, `step(action)` and `render(scale)`; the GIL is
/// released while the simulator runs.
#[pyclass(frozen, module = "lvmdrive._core")]
pub struct CoreEnv {
    inner: Mutex<Option<Inner>>,
    mode: ObsMode,
    map: ActionMap,
    has_camera: bool,
}

impl CoreEnv {
    fn observe(&self, inner: &mut Inner) -> CoreResult<Observed> {
        inner.frame = None;
        let image = if self.mode.needs_image() {
            Some(inner.render_now()?)
        } else {
            None
        };
        Ok(Observed {
            image,
            state: inner.car.state_vector(),
            info: *inner.car.info(),
        })
    }

    fn with_inner<T: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut Inner) -> CoreResult<T> + Send,
    ) -> PyResult<T> {
        py.detach(|| {
            let mut guard = errors::lock(&self.inner)?;
            f(guard.as_mut().expect("lock() refuses a closed env"))
        })
        .map_err(|e| e.into_py(py))
    }
}

#[pymethods]
impl CoreEnv {
    /// `scenario`: a registered name, versioned id or path. `obs_mode`: "image", "state" or
    /// "both". `actions`: "physical" or "normalised". `camera`: keep a renderer even when
    /// only the state is observed (for `render()`).
    #[new]
    #[pyo3(signature = (scenario, obs_mode = "image", actions = "physical", camera = false))]
    fn new(
        py: Python<'_>,
        scenario: &str,
        obs_mode: &str,
        actions: &str,
        camera: bool,
    ) -> PyResult<CoreEnv> {
        let mode = ObsMode::parse(obs_mode)?;
        let units = Units::parse(actions)?;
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
            })),
            mode,
            map: ActionMap::new(units, &spec),
            has_camera: with_camera,
        })
    }

    /// Starts an episode from `seed`: `(obs, info)`.
    fn reset<'py>(&self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyTuple>> {
        let o = self.with_inner(py, |inner| {
            inner.car.reset(seed);
            self.observe(inner)
        })?;
        let obs = convert::obs(py, self.mode, o.image, o.state)?;
        let info = convert::info_dict(py, &o.info, None)?;
        PyTuple::new(py, [obs.into_any(), info.into_any()])
    }

    /// One step: `(obs, reward, terminated, truncated, info)`.
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let [a] = read_actions(action, None)?[..] else {
            unreachable!("read_actions(None) returns one action")
        };
        let action: Action = self.map.to_physical(a);
        let (o, reward, terminated, truncated) = self.with_inner(py, |inner| {
            let (reward, terminated, truncated) = inner.car.advance(&action)?;
            Ok((self.observe(inner)?, reward, terminated, truncated))
        })?;
        let ended = convert::ended(&o.info, terminated, truncated);
        let obs = convert::obs(py, self.mode, o.image, o.state)?;
        let info = convert::info_dict(py, &o.info, ended)?;
        (obs, reward, terminated, truncated, info).into_pyobject(py)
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
        let frame = self.with_inner(py, |inner| {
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
