//! The code around every algorithm, written once: [`AgentShell`] implements [`Agent`] for any
//! [`Learner`]. The shell owns what all agents share: the observation and action specs, the
//! camera-to-tensor conversion, action normalisation, the replay, the random streams and their
//! seed salts, the NaN hook, the train loops with their running means, checkpoint files and the
//! set-up half of `reconstruct`. A learner owns its networks, optimisers and updates.
//!
//! Adding an algorithm with its own world model is one file (its sections, presets and
//! validation as a [`crate::algorithm::Algorithm`], and a `Learner`) and one line in the
//! registry, `crate::algos`.

use crate::agent::{Agent, Metrics, Reconstruction};
use crate::checkpoint::{check_config, load_json, load_vars, save_config, save_json, SavedConfig};
use crate::error::{AgentError, Result};
use crate::guard::Poison;
use crate::optim::Adam;
use crate::pixels::{camera_input, decoded_to_u8, PixelScaling};
use crate::replay::{Replay, ReplayRngState};
use crate::rng::{mix, TorchRng};
use crate::rssm::WmBatch;
use crate::shared::Shared;
use crate::spec::{Action, ActionSpec, Mode, ObsSpec, Observation, Transition};
use crate::state_codec::state_input;
use serde::{Deserialize, Serialize};
use std::path::Path;
use tch::{nn, Device, Tensor};

/// Salts of the shell's random streams, mixed with the job seed. Changing one changes every
/// run's numbers: they are part of the checkpoint format.
const REPLAY_SALT: u64 = 0x5e9;
const TRAIN_SALT: u64 = 0x7a1;
const ACT_SALT: u64 = 0xac7;
const EVAL_SALT: u64 = 0xe7a1;

/// How observations and actions reach the networks: the same for every algorithm.
#[derive(Clone, Debug)]
pub struct Inputs {
    pub obs: ObsSpec,
    pub action: ActionSpec,
    pub pixels: crate::pixels::PixelScaling,
    pub precision: crate::precision::Precision,
    pub device: Device,
}

impl Inputs {
    fn new(cfg: &Shared, obs: &ObsSpec, action: &ActionSpec) -> Result<Inputs> {
        if obs.image.is_empty() && obs.state_dim == 0 {
            return Err(AgentError::Spec(
                "the observation has neither an image nor a state".into(),
            ));
        }
        if !obs.image.is_empty() && (obs.image.height != 64 || obs.image.width != 64) {
            return Err(AgentError::Spec(format!(
                "the conv encoder needs 64×64 images, got {:?}",
                obs.image
            )));
        }
        Ok(Inputs {
            obs: obs.clone(),
            action: action.clone(),
            pixels: cfg.pixels,
            precision: cfg.precision,
            device: cfg.device.resolve()?,
        })
    }

    /// Action components.
    pub fn action_dim(&self) -> i64 {
        self.action.dim as i64
    }

    /// A replay batch as network inputs.
    pub fn batch(&self, b: &crate::replay::SequenceBatch) -> WmBatch {
        self.batch_as(b, tch::Kind::Float)
    }

    /// A replay batch with its frames in `image_kind`.
    fn batch_as(&self, b: &crate::replay::SequenceBatch, image_kind: tch::Kind) -> WmBatch {
        WmBatch::from_replay(
            b,
            self.obs.image,
            self.pixels,
            self.action_dim(),
            self.device,
            image_kind,
        )
    }

    /// One recorded stretch of steps for `reconstruct`: frames [T, C, H, W] and actions
    /// [T, A]; an error unless the bytes and values make whole steps.
    fn recorded_steps(&self, images: &[u8], actions: &[f32], context: usize) -> Result<Steps> {
        let a = self.action_dim();
        let t = (images.len() / self.obs.image.len()) as i64;
        if t == 0 || actions.len() as i64 != t * a {
            return Err(AgentError::Spec(format!(
                "reconstruct: {} image bytes and {} action values do not make whole steps",
                images.len(),
                actions.len()
            )));
        }
        let frames = camera_input(images, &[t], self.obs.image, self.pixels, self.device);
        let acts = Tensor::from_slice(actions)
            .to_device(self.device)
            .view([t, a]);
        Ok(Steps {
            frames,
            actions: acts,
            context,
        })
    }
}

/// What a learner may use during an update: the replay, the training stream, the NaN hook.
pub struct Ctx<'a> {
    pub inputs: &'a Inputs,
    pub replay: &'a mut Replay,
    pub rng: &'a mut TorchRng,
    pub poison: &'a Poison,
}

impl Ctx<'_> {
    /// Mixed precision for one forward-backward-step phase, as configured (see
    /// [`crate::precision::AutocastGuard`]: one guard per phase that steps an optimiser).
    pub fn autocast(&self) -> crate::precision::AutocastGuard {
        crate::precision::AutocastGuard::new(self.inputs.precision, self.inputs.device)
    }

    /// `batch` sequences of `seq_len` steps that may cross episode boundaries (RSSM training:
    /// the model resets its state at each `is_first`).
    pub fn stream_batch(&mut self, batch: usize, seq_len: usize) -> Result<WmBatch> {
        let b = self.replay.sample_stream(batch, seq_len)?;
        let b = self.inputs.batch(&b);
        crate::part_clock::lap("batch");
        Ok(b)
    }

    /// `batch` sequences of `seq_len` steps inside one episode each.
    pub fn episode_batch(&mut self, batch: usize, seq_len: usize) -> Result<WmBatch> {
        let b = self.replay.sample(batch, seq_len)?;
        let b = self.inputs.batch(&b);
        crate::part_clock::lap("batch");
        Ok(b)
    }

    /// As [`Ctx::episode_batch`], for frames that only feed an encoder (no reconstruction
    /// target): under CPU bf16 autocast they come in bf16, the bits the encoder's cast would
    /// make, without the f32 batch in between.
    pub fn encoder_episode_batch(&mut self, batch: usize, seq_len: usize) -> Result<WmBatch> {
        let b = self.replay.sample(batch, seq_len)?;
        let kind =
            crate::precision::cpu_autocast_input_kind(self.inputs.precision, self.inputs.device);
        let b = self.inputs.batch_as(&b, kind);
        crate::part_clock::lap("batch");
        Ok(b)
    }
}

/// What a learner is built from besides its own config.
pub struct Init<'a> {
    pub shared: &'a Shared,
    pub inputs: &'a Inputs,
    /// The weight-initialisation stream.
    pub rng: &'a mut TorchRng,
}

/// One observation as the networks take it.
pub struct ActInput<'a> {
    /// [N, C, H, W], scaled; [N, 0] when the spec has no image. N = 1 while training; an
    /// evaluation's episodes side by side (see [`Agent::act_batch`]).
    pub image: &'a Tensor,
    /// [N, D], symlog ([`crate::state_codec::state_input`]); D = 0 without a state.
    pub state: &'a Tensor,
    /// Whether every row starts an episode here (rows start together, or not at all).
    pub is_first: bool,
    pub mode: Mode,
}

impl ActInput<'_> {
    /// N: the observations side by side.
    pub fn rows(&self) -> i64 {
        self.image.size()[0]
    }
}

/// A recorded stretch of steps for `reconstruct`.
pub struct Steps {
    /// [T, C, H, W], scaled.
    pub frames: Tensor,
    /// [T, A], normalised; `actions[t]` led to `frames[t]`.
    pub actions: Tensor,
    /// Frames filtered before the open-loop prediction starts.
    pub context: usize,
}

/// One algorithm: its networks, optimisers and updates. The shell does the rest.
pub trait Learner: Sized {
    /// The algorithm's own settings (its sections of the config).
    type Config;

    /// Salt of the weight-initialisation stream (per algorithm, as runs were made with it).
    const INIT_SALT: u64;

    fn new(cfg: &Self::Config, init: Init) -> Result<Self>;

    /// The parts whose losses and gradients are guarded, as errors and `inject_nan` name them.
    fn components(&self) -> Vec<&'static str>;

    /// Weight stores by checkpoint file stem (`NAME.safetensors`), for saving and loading.
    fn stores(&mut self) -> Vec<(&'static str, &mut nn::VarStore)>;

    /// Optimisers by checkpoint file stem (`NAME.adam.safetensors`).
    fn optimisers(&mut self) -> Vec<(&'static str, &mut Adam)>;

    /// The normalised actions [N, A] for N observations side by side, one filter state per
    /// row; the learner keeps them and resets them all when `obs.is_first`. Each row's
    /// action depends on its own observations only; the draws of `rng` are taken for all
    /// rows at once.
    fn act(&mut self, obs: ActInput, rng: &mut TorchRng) -> Result<Tensor>;

    /// Forgets the acting filter state.
    fn reset_acting(&mut self);

    /// The acting filter state as tensors (none between episodes, or for a learner without
    /// one), for a checkpoint taken in the middle of an episode: a stop at an update boundary
    /// resumes the episode as if it had never stopped.
    fn acting_state(&self) -> Vec<Tensor>;

    /// Restores what [`Learner::acting_state`] returned; empty means none ([`acting_parts`]
    /// checks the count).
    fn set_acting_state(&mut self, parts: Vec<Tensor>) -> Result<()>;

    /// One full update (model and behaviour).
    fn update(&mut self, ctx: &mut Ctx) -> Result<Metrics>;

    /// One update of the model alone (pretraining on the prefill data).
    fn model_update(&mut self, ctx: &mut Ctx) -> Result<Metrics>;

    /// Decoded images [T, C, H, W] of every frame's posterior state, and of the open-loop
    /// prediction after `steps.context` frames.
    /// Means, not samples: draws nothing. `None` when the learner has no decoder.
    fn reconstruct(&self, steps: &Steps) -> Option<(Tensor, Tensor)>;
}

/// `parts` as the `N` tensors of an acting state, `None` for none; another count is an error.
pub fn acting_parts<const N: usize>(parts: Vec<Tensor>) -> Result<Option<[Tensor; N]>> {
    if parts.is_empty() {
        return Ok(None);
    }
    let n = parts.len();
    <[Tensor; N]>::try_from(parts).map(Some).map_err(|_| {
        AgentError::Spec(format!(
            "an acting state of {n} tensors; this agent keeps {N} (or none)"
        ))
    })
}

/// The acting state's file in an agent checkpoint; tensors named by position, `000` first.
const ACTING_FILE: &str = "acting.safetensors";

/// The random streams of an agent, as `rng.json` holds them.
#[derive(Serialize, Deserialize)]
struct RngStates {
    train: TorchRng,
    act: TorchRng,
    replay: ReplayRngState,
}

/// An [`Agent`] made of the shared parts and one [`Learner`].
pub struct AgentShell<L: Learner> {
    cfg: Shared,
    /// The whole config, as checkpoints record it.
    record: Box<dyn SavedConfig>,
    pub inputs: Inputs,
    pub learner: L,
    pub replay: Replay,
    /// Draws for training (posterior and imagination noise).
    train_rng: TorchRng,
    /// Draws for acting (posterior sample, exploration noise), apart from training so that
    /// acting does not shift the training stream.
    act_rng: TorchRng,
    /// Draws while evaluating, re-seeded at every evaluation point (see
    /// [`Agent::begin_evaluation`]); not checkpointed, since no evaluation spans a checkpoint.
    eval_rng: TorchRng,
    /// Test-only NaN injection (see [`Agent::inject_nan`]).
    poison: Poison,
}

/// The evaluation stream of `seed` at evaluation `point`.
fn eval_stream(seed: u64, point: u64) -> TorchRng {
    TorchRng::new(mix(seed ^ EVAL_SALT) ^ mix(point))
}

impl<L: Learner> AgentShell<L> {
    pub fn new(
        learner_cfg: &L::Config,
        cfg: &Shared,
        record: Box<dyn SavedConfig>,
        obs: &ObsSpec,
        action: &ActionSpec,
    ) -> Result<AgentShell<L>> {
        let inputs = Inputs::new(cfg, obs, action)?;
        let mut init_rng = TorchRng::new(mix(cfg.seed ^ L::INIT_SALT));
        let learner = L::new(
            learner_cfg,
            Init {
                shared: cfg,
                inputs: &inputs,
                rng: &mut init_rng,
            },
        )?;
        let replay = Replay::new(
            obs.clone(),
            action,
            cfg.train.replay_capacity,
            mix(cfg.seed ^ REPLAY_SALT),
        );
        // On the CPU only: a GPU reduces the frames in no time, and its bits are its own.
        let cache_stats = cfg.pixels == PixelScaling::PerFrame && inputs.device == Device::Cpu;
        Ok(AgentShell {
            replay: if cache_stats {
                replay.keeping_frame_stats()
            } else {
                replay
            },
            train_rng: TorchRng::new(mix(cfg.seed ^ TRAIN_SALT)),
            act_rng: TorchRng::new(mix(cfg.seed ^ ACT_SALT)),
            eval_rng: eval_stream(cfg.seed, 0),
            poison: Poison::default(),
            cfg: cfg.clone(),
            record,
            inputs,
            learner,
        })
    }

    /// The learner and what it may use for an update, borrowed apart.
    pub fn split(&mut self) -> (&mut L, Ctx<'_>) {
        (
            &mut self.learner,
            Ctx {
                inputs: &self.inputs,
                replay: &mut self.replay,
                rng: &mut self.train_rng,
                poison: &self.poison,
            },
        )
    }

    /// `n` updates of `one`, their metrics averaged; the NaN hook counts every update.
    fn train_loop(
        &mut self,
        n: usize,
        one: impl Fn(&mut L, &mut Ctx) -> Result<Metrics>,
    ) -> Result<Metrics> {
        let mut m = Metrics::default();
        for _ in 0..n {
            let (learner, mut ctx) = self.split();
            let result = one(learner, &mut ctx);
            self.poison.tick();
            m.accumulate(&result?);
        }
        Ok(m)
    }
}

impl<L: Learner> Agent for AgentShell<L> {
    fn act(&mut self, obs: &Observation, mode: Mode) -> Result<Action> {
        let mut actions = self.act_batch(std::slice::from_ref(obs), mode)?;
        Ok(actions.remove(0))
    }

    fn act_batch(&mut self, obs: &[Observation], mode: Mode) -> Result<Vec<Action>> {
        let Some(first) = obs.first() else {
            return Ok(Vec::new());
        };
        for o in obs {
            o.check(&self.inputs.obs)?;
        }
        if obs.iter().any(|o| o.is_first != first.is_first) {
            return Err(AgentError::Spec(
                "a batch of observations starts its episodes together or not at all".into(),
            ));
        }
        let _guard = tch::no_grad_guard();
        let spec = &self.inputs.obs;
        let rows = [obs.len() as i64];
        let image = if spec.image.is_empty() {
            Tensor::zeros([rows[0], 0], (tch::Kind::Float, self.inputs.device))
        } else {
            let bytes: Vec<u8> = obs.iter().flat_map(|o| o.image.iter().copied()).collect();
            camera_input(
                &bytes,
                &rows,
                spec.image,
                self.inputs.pixels,
                self.inputs.device,
            )
        };
        let states: Vec<f32> = obs.iter().flat_map(|o| o.state.iter().copied()).collect();
        let state = state_input(&states, &rows, spec.state_dim, self.inputs.device);
        let input = ActInput {
            image: &image,
            state: &state,
            is_first: first.is_first,
            mode,
        };
        let rng = match mode {
            Mode::Explore => &mut self.act_rng,
            Mode::Eval => &mut self.eval_rng,
        };
        let action = self.learner.act(input, rng)?;
        let values: Vec<f32> = action.view([-1]).to_device(Device::Cpu).try_into()?;
        let dim = values.len() / obs.len();
        Ok(values
            .chunks(dim)
            .map(|row| self.inputs.action.denormalise(row))
            .collect())
    }

    fn begin_evaluation(&mut self, point: u64) {
        self.eval_rng = eval_stream(self.cfg.seed, point);
    }

    fn observe(&mut self, t: &Transition) -> Result<()> {
        // Stored normalised to [-1, 1], the range the networks see.
        self.replay.push(&Transition {
            action: self.inputs.action.normalise(&t.action),
            ..t.clone()
        })
    }

    fn train(&mut self, n_updates: usize) -> Result<Metrics> {
        self.train_loop(n_updates, |l, ctx| l.update(ctx))
    }

    fn train_model(&mut self, n_updates: usize) -> Result<Metrics> {
        self.train_loop(n_updates, |l, ctx| l.model_update(ctx))
    }

    fn replay_len(&self) -> usize {
        self.replay.len()
    }

    fn save(&mut self, dir: &Path) -> Result<()> {
        save_config(dir, self.record.as_ref())?;
        for (name, vs) in self.learner.stores() {
            vs.save(dir.join(format!("{name}.safetensors")))?;
        }
        for (name, opt) in self.learner.optimisers() {
            opt.save(&dir.join(format!("{name}.adam.safetensors")))?;
        }
        let rng = RngStates {
            train: self.train_rng.clone(),
            act: self.act_rng.clone(),
            replay: self.replay.rng_state(),
        };
        save_json(&dir.join("rng.json"), &rng)?;
        let acting: Vec<(String, Tensor)> = self
            .learner
            .acting_state()
            .into_iter()
            .enumerate()
            .map(|(i, t)| (format!("{i:03}"), t.contiguous().to_device(Device::Cpu)))
            .collect();
        if !acting.is_empty() {
            Tensor::write_safetensors(&acting, dir.join(ACTING_FILE))?;
        }
        self.replay.save(&dir.join("replay.bin"))
    }

    fn load(&mut self, dir: &Path) -> Result<()> {
        check_config(dir, self.record.as_ref())?;
        for (name, vs) in self.learner.stores() {
            load_vars(vs, &dir.join(format!("{name}.safetensors")))?;
        }
        for (name, opt) in self.learner.optimisers() {
            opt.load(&dir.join(format!("{name}.adam.safetensors")))?;
        }
        self.replay.load(&dir.join("replay.bin"))?;
        let rng: RngStates = load_json(&dir.join("rng.json"))?;
        self.train_rng = rng.train;
        self.act_rng = rng.act;
        self.replay.set_rng_state(&rng.replay);
        self.learner.reset_acting();
        let acting = dir.join(ACTING_FILE);
        if acting.is_file() {
            let mut named = Tensor::read_safetensors(&acting)?;
            named.sort_by(|a, b| a.0.cmp(&b.0));
            let device = self.inputs.device;
            let parts = named
                .into_iter()
                .map(|(_, t)| t.to_device(device))
                .collect();
            self.learner
                .set_acting_state(parts)
                .map_err(|e| AgentError::Checkpoint {
                    path: acting.clone(),
                    reason: e.to_string(),
                })?;
        }
        Ok(())
    }

    fn components(&self) -> Vec<&'static str> {
        self.learner.components()
    }

    fn inject_nan(&mut self, after: usize, component: &str) -> Result<()> {
        let components = self.learner.components();
        self.poison.arm(after, component, &components)
    }

    fn reconstruct(
        &mut self,
        images: &[u8],
        actions: &[f32],
        context: usize,
    ) -> Result<Option<Reconstruction>> {
        let _guard = tch::no_grad_guard();
        if self.inputs.obs.image.is_empty() {
            return Ok(None); // a state model has no frames to show
        }
        let steps = self.inputs.recorded_steps(images, actions, context)?;
        let Some((posterior, open_loop)) = self.learner.reconstruct(&steps) else {
            return Ok(None);
        };
        Ok(Some(Reconstruction {
            posterior: decoded_to_u8(&posterior)?,
            open_loop: decoded_to_u8(&open_loop)?,
        }))
    }
}
