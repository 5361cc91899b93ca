//! A batch of envs of one scenario, stepped together and rendered in one submission.
//!
//! Auto-reset follows Gymnasium's "next-step" rule: the step that ends an episode returns its
//! final observation; the following `step` of that env ignores its action, starts a new
//! episode and returns its first observation (`is_first`, reward 0). Env `i` is seeded
//! `base + i` for its first episode and `base + i + k·n` for its k-th after that, so every
//! episode of the batch has its own seed and the batch is reproducible from `base`.
//! [`VecEnv::reset_done`] starts the ended episodes at once instead, for a caller that wants
//! Gymnasium's "same-step" rule.
//! [`VecEnv::without_camera`] is the same batch with no renderer, for state observations.

use crate::env::{Action, Car, EnvError, EnvSpec, Info, Obs, Step, World};
use crate::protocol::Decision;
use crate::render::{Renderer, IMAGE_BYTES};
use crate::scenario::Scenario;
use std::sync::Arc;

pub struct VecEnv {
    cars: Vec<Car>,
    /// None for a batch without a camera: its observations carry an empty image.
    renderer: Option<Renderer>,
    base_seed: u64,
    episodes: Vec<u64>,
    frames: Vec<Vec<u8>>,
    started: bool,
}

impl VecEnv {
    pub fn new(scenario: &Scenario, n: usize) -> Result<VecEnv, EnvError> {
        let world = World::new(scenario);
        let renderer = world.renderer(n)?;
        Ok(VecEnv::build(world, n, Some(renderer)))
    }

    /// The batch without a camera: nothing is rendered and `Obs::image` is empty; states,
    /// rewards, infos and seeds are those of [`VecEnv::new`]'s batch.
    pub fn without_camera(scenario: &Scenario, n: usize) -> VecEnv {
        VecEnv::build(World::new(scenario), n, None)
    }

    fn build(world: Arc<World>, n: usize, renderer: Option<Renderer>) -> VecEnv {
        assert!(n >= 1, "a VecEnv needs at least one env");
        let frame_bytes = if renderer.is_some() { IMAGE_BYTES } else { 0 };
        VecEnv {
            cars: (0..n).map(|_| Car::new(Arc::clone(&world))).collect(),
            renderer,
            base_seed: 0,
            episodes: vec![0; n],
            frames: vec![vec![0; frame_bytes]; n],
            started: false,
        }
    }

    pub fn len(&self) -> usize {
        self.cars.len()
    }

    pub fn is_empty(&self) -> bool {
        self.cars.is_empty()
    }

    pub fn spec(&self) -> EnvSpec {
        self.cars[0].world().spec()
    }

    fn episode_seed(&self, i: usize) -> u64 {
        let n = self.cars.len() as u64;
        self.base_seed
            .wrapping_add(i as u64)
            .wrapping_add(self.episodes[i].wrapping_mul(n))
    }

    /// Resets every env; env `i` gets seed `base + i`.
    pub fn reset(&mut self, base_seed: u64) -> Result<Vec<(Obs, Info)>, EnvError> {
        self.base_seed = base_seed;
        self.episodes.iter_mut().for_each(|e| *e = 0);
        let infos: Vec<Info> = (0..self.cars.len())
            .map(|i| {
                let seed = self.episode_seed(i);
                self.cars[i].reset(seed)
            })
            .collect();
        self.started = true;
        self.render()?;
        Ok(infos
            .into_iter()
            .enumerate()
            .map(|(i, info)| (self.obs(i, true), info))
            .collect())
    }

    /// Steps every env with its action (ignored for envs that auto-reset this step).
    pub fn step(&mut self, actions: &[Action]) -> Result<Vec<Step>, EnvError> {
        self.check_actions(actions)?;
        let mut partial = Vec::with_capacity(self.cars.len());
        for (i, a) in actions.iter().enumerate() {
            if self.cars[i].done() {
                let info = self.next_episode(i);
                partial.push((0.0, false, false, info, true));
            } else {
                let (reward, terminated, truncated) = self.cars[i].advance(a)?;
                partial.push((reward, terminated, truncated, *self.cars[i].info(), false));
            }
        }
        self.render()?;
        Ok(partial
            .into_iter()
            .enumerate()
            .map(
                |(i, (reward, terminated, truncated, info, is_first))| Step {
                    obs: self.obs(i, is_first),
                    reward,
                    terminated,
                    truncated,
                    info,
                },
            )
            .collect())
    }

    /// [`VecEnv::step`] under action repeat: each env applies its action for `repeat` steps
    /// (fewer if its episode ends; an env that auto-resets takes no step, reward 0), as
    /// [`crate::protocol::step_repeated`] does for one env, and every camera is drawn once,
    /// at the end.
    pub fn step_repeated(
        &mut self,
        actions: &[Action],
        repeat: u32,
    ) -> Result<Vec<Decision>, EnvError> {
        self.check_actions(actions)?;
        let mut out = Vec::with_capacity(self.cars.len());
        for (i, a) in actions.iter().enumerate() {
            let mut d = Decision::default();
            if self.cars[i].done() {
                d.info = self.next_episode(i);
                d.obs.is_first = true;
            } else {
                for _ in 0..repeat.max(1) {
                    let (reward, terminated, truncated) = self.cars[i].advance(a)?;
                    if d.add(reward, terminated, truncated, self.cars[i].info()) {
                        break;
                    }
                }
            }
            out.push(d);
        }
        self.render()?;
        for (i, d) in out.iter_mut().enumerate() {
            d.obs = self.obs(i, d.obs.is_first);
        }
        Ok(out)
    }

    /// Starts the next episode of every env whose episode has ended, now instead of on its
    /// next step (Gymnasium's same-step auto-reset, where the step that ends an episode
    /// returns the next one's first observation): `(i, first obs, info)` for each such env,
    /// seeded as the next-step rule would seed it, their cameras drawn in one submission.
    pub fn reset_done(&mut self) -> Result<Vec<(usize, Obs, Info)>, EnvError> {
        let done: Vec<usize> = (0..self.cars.len())
            .filter(|&i| self.cars[i].done())
            .collect();
        let infos: Vec<Info> = done.iter().map(|&i| self.next_episode(i)).collect();
        if let Some(renderer) = &mut self.renderer {
            let views: Vec<_> = done.iter().map(|&i| self.cars[i].camera_view()).collect();
            let mut frames: Vec<Vec<u8>> = done
                .iter()
                .map(|&i| std::mem::take(&mut self.frames[i]))
                .collect();
            let drawn = renderer.render(&views, &mut frames);
            for (&i, frame) in done.iter().zip(frames) {
                self.frames[i] = frame;
            }
            drawn?;
        }
        Ok(done
            .into_iter()
            .zip(infos)
            .map(|(i, info)| (i, self.obs(i, true), info))
            .collect())
    }

    /// Validates the whole batch first, so a bad action leaves every env untouched.
    fn check_actions(&self, actions: &[Action]) -> Result<(), EnvError> {
        if !self.started {
            return Err(EnvError::NotReset);
        }
        assert_eq!(actions.len(), self.cars.len(), "one action per env");
        for (i, a) in actions.iter().enumerate() {
            let finite = a.accel.is_finite() && a.steer.is_finite();
            if !self.cars[i].done() && !finite {
                return Err(EnvError::InvalidAction {
                    action: *a,
                    reason: format!("env {i}: acceleration and steering must be finite numbers"),
                });
            }
        }
        Ok(())
    }

    /// Env `i`'s auto-reset: its next episode, seeded `base + i + k·n`.
    fn next_episode(&mut self, i: usize) -> Info {
        self.episodes[i] += 1;
        let seed = self.episode_seed(i);
        self.cars[i].reset(seed)
    }

    fn render(&mut self) -> Result<(), EnvError> {
        if let Some(renderer) = &mut self.renderer {
            let views: Vec<_> = self.cars.iter().map(|c| c.camera_view()).collect();
            renderer.render(&views, &mut self.frames)?;
        }
        Ok(())
    }

    fn obs(&self, i: usize, is_first: bool) -> Obs {
        Obs {
            image: self.frames[i].clone(),
            state: self.cars[i].state_vector(),
            is_first,
        }
    }

    pub fn cars(&self) -> &[Car] {
        &self.cars
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_repeated_batch_step_is_each_cars_repeated_steps_then_an_auto_reset() {
        let mut sc = Scenario::ring();
        sc.task.max_steps = 5;
        let mut venv = VecEnv::without_camera(&sc, 2);
        venv.reset(10).unwrap();
        let actions = [
            Action {
                accel: 1.0,
                steer: 0.1,
            },
            Action {
                accel: -0.5,
                steer: -0.2,
            },
        ];
        let first = venv.step_repeated(&actions, 3).unwrap();
        let second = venv.step_repeated(&actions, 3).unwrap();
        for i in 0..2 {
            let mut car = Car::new(World::new(&sc));
            car.reset(10 + i as u64);
            let rewards: Vec<f64> = (0..5)
                .map(|_| car.advance(&actions[i]).unwrap().0)
                .collect();
            assert_eq!(first[i].reward, 0.0 + rewards[0] + rewards[1] + rewards[2]);
            assert_eq!((second[i].steps, second[i].truncated), (2, true));
            assert_eq!(second[i].reward, 0.0 + rewards[3] + rewards[4]);
            assert_eq!(second[i].info, *car.info());
            assert_eq!(second[i].obs.state, car.state_vector());
        }
        let third = venv.step_repeated(&actions, 3).unwrap();
        for (i, d) in third.iter().enumerate() {
            assert_eq!((d.steps, d.reward, d.obs.is_first), (0, 0.0, true));
            assert_eq!((d.info.seed, d.info.step), (12 + i as u64, 0));
        }
        assert_eq!(venv.step_repeated(&actions, 3).unwrap()[0].steps, 3);
    }

    #[test]
    fn reset_done_starts_the_next_episodes_that_the_next_step_would_have_started() {
        let mut sc = Scenario::ring();
        sc.task.max_steps = 2;
        let action = Action {
            accel: 1.0,
            steer: 0.0,
        };
        let mut same = VecEnv::without_camera(&sc, 2);
        let mut next = VecEnv::without_camera(&sc, 2);
        same.reset(3).unwrap();
        next.reset(3).unwrap();
        assert!(same.reset_done().unwrap().is_empty());
        for venv in [&mut same, &mut next] {
            venv.step(&[action; 2]).unwrap();
            venv.step(&[action; 2]).unwrap();
        }
        let restarted = same.reset_done().unwrap();
        let auto = next.step(&[action; 2]).unwrap();
        assert_eq!(restarted.len(), 2);
        for (i, obs, info) in restarted {
            assert_eq!(
                (info.seed, info.step, obs.is_first),
                (5 + i as u64, 0, true)
            );
            assert_eq!((info, &obs.state), (auto[i].info, &auto[i].obs.state));
        }
        let stepped = same.step(&[action; 2]).unwrap();
        assert!(stepped.iter().all(|s| !s.obs.is_first && s.info.step == 1));
    }
}
