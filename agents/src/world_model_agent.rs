//! LVM and Dreamer as one learner: an RSSM world model plus the imagination learner,
//! configured by the `lvm` or `dreamer` section. The shell around it is [`AgentShell`].

use crate::agent::Metrics;
use crate::error::Result;
use crate::imagination::{ImagMetrics, ImaginationConfig, ImaginationLearner};
use crate::optim::Adam;
use crate::rng::TorchRng;
use crate::rssm::{LatentState, RssmConfig, WmBatch, WmOutput, WorldModel};
use crate::shell::{ActInput, AgentShell, Ctx, Init, Learner, Steps};
use crate::spec::Mode;
use tch::{nn, Kind, Tensor};

/// LVM or Dreamer: the shared shell around [`WorldModelLearner`].
pub type WorldModelAgent = AgentShell<WorldModelLearner>;

/// A world-model algorithm's own sections: the RSSM and its imagination learner.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldModelConfig {
    pub model: RssmConfig,
    pub imagination: ImaginationConfig,
}

pub struct WorldModelLearner {
    pub wm: WorldModel,
    pub wm_opt: Adam,
    pub learner: ImaginationLearner,
    /// Sequences per model update and their length (`train.batch`, `train.seq_len`).
    batch: (usize, usize),
    /// Filter state while acting: latent state and the previous action.
    act_state: Option<(LatentState, Tensor)>,
}

/// The parts whose losses and gradients are guarded, as errors name them.
const COMPONENTS: [&str; 4] = ["world_model", "actor", "critic1", "critic2"];

impl WorldModelLearner {
    /// A replay batch as tensors.
    pub fn sample_batch(&self, ctx: &mut Ctx) -> Result<WmBatch> {
        ctx.stream_batch(self.batch.0, self.batch.1)
    }

    /// One world-model gradient step; returns its output (posterior states for imagination).
    pub fn model_step(&mut self, batch: &WmBatch, ctx: &mut Ctx) -> Result<WmOutput> {
        let _precision = ctx.autocast();
        let mut out = self.wm.loss(batch, ctx.rng);
        out.loss = ctx.poison.apply("world_model", out.loss);
        self.wm_opt.backward_step(&out.loss)?;
        Ok(out)
    }

    /// One actor-critic step in imagination from the given posterior states.
    pub fn imagination_step(&mut self, starts: &LatentState, ctx: &mut Ctx) -> Result<ImagMetrics> {
        let _precision = ctx.autocast();
        self.learner
            .update(&mut self.wm, starts, ctx.rng, ctx.poison)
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

impl Learner for WorldModelLearner {
    type Config = WorldModelConfig;
    const INIT_SALT: u64 = 0x1417;

    fn new(cfg: &WorldModelConfig, init: Init) -> Result<Self> {
        let (inputs, init_rng) = (init.inputs, init.rng);
        let a = inputs.action_dim();
        let wm = WorldModel::new(&cfg.model, &inputs.obs, a, inputs.device, init_rng);
        let learner = ImaginationLearner::new(
            &cfg.imagination,
            cfg.model.feat_dim(),
            a,
            inputs.device,
            init_rng,
        );
        let wm_opt = Adam::new(
            &wm.vs,
            cfg.model.lr,
            cfg.model.adam_eps,
            Some(cfg.model.grad_clip),
        )
        .named("world_model");
        Ok(WorldModelLearner {
            wm,
            wm_opt,
            learner,
            batch: (init.shared.train.batch, init.shared.train.seq_len),
            act_state: None,
        })
    }

    fn components(&self) -> Vec<&'static str> {
        COMPONENTS[..2 + self.learner.cfg.n_critics].to_vec()
    }

    fn stores(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        vec![
            ("world_model", &mut self.wm.vs),
            ("actor", &mut self.learner.actor_vs),
            ("critics", &mut self.learner.critic_vs),
        ]
    }

    fn optimisers(&mut self) -> Vec<(&'static str, &mut Adam)> {
        vec![
            ("world_model", &mut self.wm_opt),
            ("actor", &mut self.learner.actor_opt),
            ("critics", &mut self.learner.critic_opt),
        ]
    }

    fn act(&mut self, obs: ActInput, rng: &mut TorchRng) -> Result<Tensor> {
        let embed = self.wm.embed(self.wm.input(obs.image, obs.state));
        let device = self.wm.vs.device();
        let (prev, prev_action) = match self.act_state.take() {
            Some(s) if !obs.is_first => s,
            _ => (
                LatentState::zeros(&self.wm.cfg, 1, device),
                Tensor::zeros([1, self.learner.actor.action_dim()], (Kind::Float, device)),
            ),
        };
        let state = self.wm.observe_step(&prev, &prev_action, &embed, rng);
        let noise = match obs.mode {
            Mode::Explore => Some(self.learner.cfg.expl_noise),
            Mode::Eval => None,
        };
        let action = self.learner.actor.act(&state.feat(), noise, rng);
        self.act_state = Some((state, action.shallow_clone()));
        Ok(action)
    }

    fn reset_acting(&mut self) {
        self.act_state = None;
    }

    fn update(&mut self, ctx: &mut Ctx) -> Result<Metrics> {
        let batch = self.sample_batch(ctx)?;
        let out = self.model_step(&batch, ctx)?;
        let imag = self.imagination_step(&out.posts, ctx)?;
        let mut one = Self::model_metrics(&out);
        one.loss_actor = Some(imag.actor_loss);
        one.loss_critic1 = imag.critic_losses.first().copied();
        one.loss_critic2 = imag.critic_losses.get(1).copied();
        one.value_mean = Some(imag.value_mean);
        one.entropy = imag.entropy;
        Ok(one)
    }

    fn model_update(&mut self, ctx: &mut Ctx) -> Result<Metrics> {
        let batch = self.sample_batch(ctx)?;
        let out = self.model_step(&batch, ctx)?;
        Ok(Self::model_metrics(&out))
    }

    fn reconstruct(&self, steps: &Steps) -> Option<(Tensor, Tensor)> {
        let (frames, actions, context) = (&steps.frames, &steps.actions, steps.context);
        let t = frames.size()[0];
        let device = frames.device();
        let embed = self.wm.embed(frames);
        let mut filtered = LatentState::zeros(&self.wm.cfg, 1, device);
        let mut dreamed = LatentState::zeros(&self.wm.cfg, 1, device);
        let (mut post_feats, mut open_feats) = (Vec::new(), Vec::new());
        for i in 0..t {
            let action = actions.get(i).unsqueeze(0);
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
        let decode = |feats: &[Tensor]| self.wm.decode(&Tensor::cat(feats, 0));
        Some((decode(&post_feats), decode(&open_feats)))
    }
}

impl WorldModelAgent {
    /// A replay batch as tensors (tests).
    pub fn sample_batch(&mut self) -> Result<WmBatch> {
        let (l, mut ctx) = self.split();
        l.sample_batch(&mut ctx)
    }

    /// One world-model gradient step (tests).
    pub fn model_step(&mut self, batch: &WmBatch) -> Result<WmOutput> {
        let (l, mut ctx) = self.split();
        l.model_step(batch, &mut ctx)
    }

    /// One imagination step from `starts` (tests).
    pub fn imagination_step(&mut self, starts: &LatentState) -> Result<ImagMetrics> {
        let (l, mut ctx) = self.split();
        l.imagination_step(starts, &mut ctx)
    }
}
