//! LVM and Dreamer as one agent: an RSSM world model plus the imagination learner, configured
//! by `AgentConfig::lvm` or `AgentConfig::dreamer`.

use crate::agent::{Agent, Metrics};
use crate::checkpoint::{check_config, load_json, load_vars, save_config, save_json};
use crate::config::{AgentConfig, Algo};
use crate::error::{AgentError, Result};
use crate::guard::Poison;
use crate::imagination::{ImagMetrics, ImaginationLearner};
use crate::optim::Adam;
use crate::replay::{Replay, ReplayRngState};
use crate::rng::TorchRng;
use crate::rssm::{LatentState, WmBatch, WmOutput, WorldModel};
use crate::spec::{Action, ActionSpec, Mode, ObsSpec, Observation, Transition};
use serde::{Deserialize, Serialize};
use std::path::Path;
use tch::{Device, Kind, Tensor};

pub struct WorldModelAgent {
    cfg: AgentConfig,
    obs_spec: ObsSpec,
    action_spec: ActionSpec,
    device: Device,
    pub wm: WorldModel,
    pub wm_opt: Adam,
    pub learner: ImaginationLearner,
    pub replay: Replay,
    /// Draws for training (posterior and imagination noise).
    train_rng: TorchRng,
    /// Draws for acting (posterior sample, exploration noise), apart from training so that
    /// acting does not shift the training stream.
    act_rng: TorchRng,
    /// Filter state while acting: latent state and the previous action.
    act_state: Option<(LatentState, Tensor)>,
    /// Test-only NaN injection (see [`Agent::inject_nan`]).
    poison: Poison,
}

/// The parts whose losses and gradients are guarded, as errors name them.
const COMPONENTS: [&str; 4] = ["world_model", "actor", "critic1", "critic2"];

#[derive(Serialize, Deserialize)]
struct RngStates {
    train: TorchRng,
    act: TorchRng,
    replay: ReplayRngState,
}

impl WorldModelAgent {
    pub fn new(cfg: &AgentConfig, obs: &ObsSpec, action: &ActionSpec) -> Result<WorldModelAgent> {
        let model_cfg = cfg
            .model
            .as_ref()
            .ok_or_else(|| AgentError::Config("`model` section missing".into()))?;
        let imag_cfg = match cfg.algo {
            Algo::Lvm => cfg.lvm.as_ref(),
            Algo::Dreamer => cfg.dreamer.as_ref(),
            Algo::Slac => None,
        }
        .ok_or_else(|| {
            AgentError::Config(format!("no imagination section for algo {}", cfg.algo))
        })?;
        if obs.image.height != 64 || obs.image.width != 64 {
            return Err(AgentError::Spec(format!(
                "the conv encoder needs 64×64 images, got {:?}",
                obs.image
            )));
        }
        let device = cfg.device.resolve()?;
        let mut init_rng = TorchRng::new(crate::rng::mix(cfg.seed ^ 0x1417));
        let a = action.dim as i64;
        let wm = WorldModel::new(
            model_cfg,
            obs.image.channels as i64,
            a,
            device,
            &mut init_rng,
        );
        let learner =
            ImaginationLearner::new(imag_cfg, model_cfg.feat_dim(), a, device, &mut init_rng);
        let wm_opt = Adam::new(
            &wm.vs,
            model_cfg.lr,
            model_cfg.adam_eps,
            Some(model_cfg.grad_clip),
        )
        .named("world_model");
        Ok(WorldModelAgent {
            cfg: cfg.clone(),
            obs_spec: obs.clone(),
            action_spec: action.clone(),
            device,
            wm,
            wm_opt,
            learner,
            replay: Replay::new(
                obs.clone(),
                action,
                cfg.train.replay_capacity,
                crate::rng::mix(cfg.seed ^ 0x5e9),
            ),
            train_rng: TorchRng::new(crate::rng::mix(cfg.seed ^ 0x7a1)),
            act_rng: TorchRng::new(crate::rng::mix(cfg.seed ^ 0xac7)),
            act_state: None,
            poison: Poison::default(),
        })
    }

    /// A replay batch as tensors.
    pub fn sample_batch(&mut self) -> Result<WmBatch> {
        let b = self
            .replay
            .sample_stream(self.cfg.train.batch, self.cfg.train.seq_len)?;
        Ok(WmBatch::from_replay(
            &b,
            self.obs_spec.image,
            self.cfg.pixels,
            self.action_spec.dim as i64,
            self.device,
        ))
    }

    /// One world-model gradient step; returns its output (posterior states for imagination).
    pub fn model_step(&mut self, batch: &WmBatch) -> Result<WmOutput> {
        let mut out = self.wm.loss(batch, &mut self.train_rng);
        out.loss = self.poison.apply("world_model", out.loss);
        self.wm_opt.backward_step(&out.loss)?;
        Ok(out)
    }

    /// One actor-critic step in imagination from the given posterior states.
    pub fn imagination_step(&mut self, starts: &LatentState) -> Result<ImagMetrics> {
        self.learner
            .update(&mut self.wm, starts, &mut self.train_rng, &self.poison)
    }

    /// One full update: model learning, then imagination learning.
    fn update(&mut self) -> Result<Metrics> {
        let batch = self.sample_batch()?;
        let out = self.model_step(&batch)?;
        let imag = self.imagination_step(&out.posts)?;
        let mut one = Self::model_metrics(&out);
        one.loss_actor = Some(imag.actor_loss);
        one.loss_critic1 = imag.critic_losses.first().copied();
        one.loss_critic2 = imag.critic_losses.get(1).copied();
        one.value_mean = Some(imag.value_mean);
        one.entropy = imag.entropy;
        Ok(one)
    }

    fn model_metrics(out: &WmOutput) -> Metrics {
        Metrics {
            updates: 1,
            loss_model: Some(out.loss.double_value(&[])),
            loss_recon: Some(out.recon),
            loss_reward: Some(out.reward),
            loss_kl: Some(out.kl),
            ..Default::default()
        }
    }
}

impl Agent for WorldModelAgent {
    fn act(&mut self, obs: &Observation, mode: Mode) -> Result<Action> {
        obs.check(&self.obs_spec)?;
        let _guard = tch::no_grad_guard();
        let img = &self.obs_spec.image;
        let image = Tensor::from_slice(&obs.image)
            .to_device(self.device)
            .view([1, img.height as i64, img.width as i64, img.channels as i64])
            .permute([0, 3, 1, 2]);
        let embed = self.wm.embed(&self.cfg.pixels.apply(&image));
        let (prev, prev_action) = match self.act_state.take() {
            Some(s) if !obs.is_first => s,
            _ => (
                LatentState::zeros(&self.wm.cfg, 1, self.device),
                Tensor::zeros([1, self.action_spec.dim as i64], (Kind::Float, self.device)),
            ),
        };
        let state = self
            .wm
            .observe_step(&prev, &prev_action, &embed, &mut self.act_rng);
        let noise = match mode {
            Mode::Explore => Some(self.learner.cfg.expl_noise),
            Mode::Eval => None,
        };
        let action = self
            .learner
            .actor
            .act(&state.feat(), noise, &mut self.act_rng);
        let values: Vec<f32> = action.view([-1]).to_device(Device::Cpu).try_into()?;
        self.act_state = Some((state, action));
        Ok(self.action_spec.denormalise(&values))
    }

    fn observe(&mut self, t: &Transition) -> Result<()> {
        // Stored normalised to [-1, 1], the range the model sees.
        let normalised = Transition {
            action: self.action_spec.normalise(&t.action),
            ..t.clone()
        };
        self.replay.push(&normalised)
    }

    fn train(&mut self, n_updates: usize) -> Result<Metrics> {
        let mut m = Metrics::default();
        for _ in 0..n_updates {
            let one = self.update();
            self.poison.tick();
            m.accumulate(&one?);
        }
        Ok(m)
    }

    fn train_model(&mut self, n_updates: usize) -> Result<Metrics> {
        let mut m = Metrics::default();
        for _ in 0..n_updates {
            let out = self.sample_batch().and_then(|b| self.model_step(&b));
            self.poison.tick();
            m.accumulate(&Self::model_metrics(&out?));
        }
        Ok(m)
    }

    fn replay_len(&self) -> usize {
        self.replay.len()
    }

    fn save(&self, dir: &Path) -> Result<()> {
        save_config(dir, &self.cfg)?;
        self.wm.vs.save(dir.join("world_model.safetensors"))?;
        self.learner.actor_vs.save(dir.join("actor.safetensors"))?;
        self.learner
            .critic_vs
            .save(dir.join("critics.safetensors"))?;
        self.wm_opt
            .save(&dir.join("world_model.adam.safetensors"))?;
        self.learner
            .actor_opt
            .save(&dir.join("actor.adam.safetensors"))?;
        self.learner
            .critic_opt
            .save(&dir.join("critics.adam.safetensors"))?;
        let rng = RngStates {
            train: self.train_rng.clone(),
            act: self.act_rng.clone(),
            replay: self.replay.rng_state(),
        };
        save_json(&dir.join("rng.json"), &rng)?;
        self.replay.save(&dir.join("replay.bin"))
    }

    fn load(&mut self, dir: &Path) -> Result<()> {
        check_config(dir, &self.cfg)?;
        load_vars(&mut self.wm.vs, &dir.join("world_model.safetensors"))?;
        load_vars(&mut self.learner.actor_vs, &dir.join("actor.safetensors"))?;
        load_vars(
            &mut self.learner.critic_vs,
            &dir.join("critics.safetensors"),
        )?;
        self.wm_opt
            .load(&dir.join("world_model.adam.safetensors"))?;
        self.learner
            .actor_opt
            .load(&dir.join("actor.adam.safetensors"))?;
        self.learner
            .critic_opt
            .load(&dir.join("critics.adam.safetensors"))?;
        self.replay.load(&dir.join("replay.bin"))?;
        let rng: RngStates = load_json(&dir.join("rng.json"))?;
        self.train_rng = rng.train;
        self.act_rng = rng.act;
        self.replay.set_rng_state(&rng.replay);
        self.act_state = None;
        Ok(())
    }

    fn inject_nan(&mut self, after: usize, component: &str) -> Result<()> {
        let n_critics = self.learner.cfg.n_critics;
        self.poison
            .arm(after, component, &COMPONENTS[..2 + n_critics])
    }

    fn config(&self) -> &AgentConfig {
        &self.cfg
    }

    fn reconstruct(
        &mut self,
        images: &[u8],
        actions: &[f32],
        context: usize,
    ) -> Result<Option<crate::agent::Reconstruction>> {
        let _guard = tch::no_grad_guard();
        let (frames, acts) = crate::rssm::recorded_steps(
            images,
            actions,
            self.cfg.pixels,
            &self.obs_spec,
            &self.action_spec,
            self.device,
        )?;
        let t = frames.size()[0];
        let embed = self.wm.embed(&frames);
        let mut filtered = LatentState::zeros(&self.wm.cfg, 1, self.device);
        let mut dreamed = LatentState::zeros(&self.wm.cfg, 1, self.device);
        let (mut post_feats, mut open_feats) = (Vec::new(), Vec::new());
        for i in 0..t {
            let action = acts.get(i).unsqueeze(0);
            let (deter, _) = self.wm.prior_step(&filtered, &action);
            let post = self.wm.posterior(&deter, &embed.get(i).unsqueeze(0));
            filtered = LatentState {
                deter,
                stoch: post.mean,
            };
            post_feats.push(filtered.feat());
            dreamed = if (i as usize) < context {
                filtered.detach()
            } else {
                let (deter, prior) = self.wm.prior_step(&dreamed, &action);
                LatentState {
                    deter,
                    stoch: prior.mean,
                }
            };
            open_feats.push(dreamed.feat());
        }
        let decode =
            |feats: &[Tensor]| crate::agent::decoded_to_u8(&self.wm.decode(&Tensor::cat(feats, 0)));
        Ok(Some(crate::agent::Reconstruction {
            posterior: decode(&post_feats)?,
            open_loop: decode(&open_feats)?,
        }))
    }
}
