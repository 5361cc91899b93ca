//! LVM and Dreamer as one learner: an RSSM world model plus the imagination learner,
//! configured by the `lvm` or `dreamer` section. The shell around it is [`AgentShell`]. The
//! two algorithms differ by configuration alone: their presets, schedule and validation are
//! written here once ([`ImaginationAlgorithm`]), and `algos/{lvm,dreamer}.rs` name their
//! sections and paper values.

use crate::agent::{Agent, Metrics};
use crate::algorithm::Algorithm;
use crate::checkpoint::SavedConfig;
use crate::error::Result;
use crate::imagination::{ImagMetrics, ImaginationConfig, ImaginationLearner};
use crate::optim::Adam;
use crate::ranges::{above, at_least, within, Section, Setting};
use crate::rng::TorchRng;
use crate::rssm::{LatentState, RssmConfig, WmBatch, WmOutput, WorldModel};
use crate::shared::{Shared, TrainConfig};
use crate::shell::{acting_parts, ActInput, AgentShell, Ctx, Init, Learner, Steps};
use crate::spec::{ActionSpec, Mode, ObsSpec};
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
                LatentState::zeros(&self.wm.cfg, obs.rows(), device),
                Tensor::zeros(
                    [obs.rows(), self.learner.actor.action_dim()],
                    (Kind::Float, device),
                ),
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

    fn acting_state(&self) -> Vec<Tensor> {
        self.act_state.as_ref().map_or_else(Vec::new, |(s, a)| {
            vec![
                s.deter.shallow_clone(),
                s.stoch.shallow_clone(),
                a.shallow_clone(),
            ]
        })
    }

    fn set_acting_state(&mut self, parts: Vec<Tensor>) -> Result<()> {
        self.act_state = acting_parts(parts)?
            .map(|[deter, stoch, action]| (LatentState { deter, stoch }, action));
        Ok(())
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

/// An algorithm made of the RSSM and the imagination learner: its sections are a `model`
/// table and an imagination table named [`Self::SECTION`].
pub trait ImaginationAlgorithm {
    /// The imagination table's name, as error messages give it.
    const SECTION: &'static str;

    /// The paper's RSSM and imagination settings, as the algorithm's papers give them.
    fn paper_sections() -> Self;

    fn parts(&self) -> (&RssmConfig, &ImaginationConfig);

    fn parts_mut(&mut self) -> (&mut RssmConfig, &mut ImaginationConfig);
}

impl<T> Algorithm for T
where
    T: ImaginationAlgorithm + std::fmt::Debug + Send + Sync,
{
    fn paper() -> T {
        let mut sections = T::paper_sections();
        // Driving episodes terminate (road edge, stall) and the reward is floored at 0, so
        // the continuation head is what tells imagination that leaving the road ends all
        // reward. It is Dreamer v1's `pcont` option for such tasks; LVM's paper does not
        // mention it. On for both, in every preset (results/reference/ring-cpu/README.md).
        sections.parts_mut().0.use_cont = true;
        sections
    }

    fn paper_schedule(&self) -> TrainConfig {
        TrainConfig {
            batch: 50,
            seq_len: 50,
            replay_capacity: 1_000_000,
            prefill_steps: 5000,
            pretrain_updates: 100,
            train_every: 1000,
            updates_per_train: 100,
        }
    }

    fn shrink_cpu(&mut self, train: &mut TrainConfig) {
        let (model, imag) = self.parts_mut();
        // Half the paper's state and a quarter of its CNN width: the world-model update is the
        // cost of training, and lane keeping on one road needs no more.
        *model = RssmConfig {
            deter: 128,
            stoch: 32,
            hidden: 128,
            depth: 16,
            dense_units: 128,
            ..model.clone()
        };
        // The paper's horizon, 15 decisions (1.5 s at action repeat 2), is kept: a shorter one
        // barely sees a speed change.
        imag.actor.units = 128;
        imag.critic_units = 128;
        // Pulls the actor's pre-tanh output (LVM) or mean (Dreamer) towards the neutral action
        // (coast, wheels straight), so that its tanh cannot saturate at full throttle. Not part
        // of either algorithm: both get it.
        imag.actor.preact_penalty = 0.1;
        // K = 2 keeps LVM's several-trajectories idea at half the imagination cost of 4.
        imag.traj_num = imag.traj_num.min(2);
        // 16 × 32 instead of 50 × 50: a fifth of the pixels per update.
        train.batch = 16;
        train.seq_len = 32;
        train.prefill_steps = 2000;
        // 80 updates per 1000 env steps: replay ratio 16·32·80/1000 ≈ 41 (paper: 250),
        // enough for the critics' target to settle within 20k env steps.
        train.updates_per_train = 80;
        train.pretrain_updates = 50;
    }

    fn shrink_smoke(&mut self, _train: &mut TrainConfig) {
        let (model, imag) = self.parts_mut();
        *model = RssmConfig {
            deter: 32,
            stoch: 8,
            hidden: 32,
            depth: 4,
            dense_units: 32,
            free_nats: 0.0,
            ..model.clone()
        };
        imag.horizon = 5;
        imag.actor.units = 32;
        imag.actor.layers = imag.actor.layers.min(2);
        imag.critic_units = 32;
        imag.critic_layers = 2;
    }

    fn ranges(&self) -> Vec<Section> {
        vec![("model", MODEL_RANGES), (T::SECTION, IMAGINATION_RANGES)]
    }

    /// Every setting of the two sections stands alone: its range says it all.
    fn validate(&self, _train: &TrainConfig) -> Result<()> {
        Ok(())
    }

    fn build(
        &self,
        shared: &Shared,
        record: Box<dyn SavedConfig>,
        obs: &ObsSpec,
        action: &ActionSpec,
    ) -> Result<Box<dyn Agent>> {
        let own = WorldModelConfig::of(self.parts());
        Ok(Box::new(WorldModelAgent::new(
            &own, shared, record, obs, action,
        )?))
    }

    fn world_model(&self) -> Option<(&RssmConfig, &ImaginationConfig)> {
        Some(self.parts())
    }
}

impl WorldModelConfig {
    /// The learner's settings from an algorithm's sections.
    pub fn of((model, imagination): (&RssmConfig, &ImaginationConfig)) -> WorldModelConfig {
        WorldModelConfig {
            model: model.clone(),
            imagination: imagination.clone(),
        }
    }
}

/// The world model's ranges (`model.*`), for LVM and Dreamer alike.
pub const MODEL_RANGES: &[Setting] = &[
    at_least("deter", 1.0),
    at_least("stoch", 1.0),
    at_least("hidden", 1.0),
    at_least("depth", 1.0),
    at_least("dense_units", 1.0),
    at_least("reward_layers", 1.0),
    at_least("cont_layers", 1.0),
    at_least("cont_scale", 0.0),
    at_least("min_std", 0.0),
    above("image_std", 0.0),
    at_least("free_nats", 0.0),
    at_least("kl_scale", 0.0),
    above("lr", 0.0),
    above("adam_eps", 0.0),
    above("grad_clip", 0.0),
];

/// The imagination learner's ranges (`lvm.*`, `dreamer.*`).
pub const IMAGINATION_RANGES: &[Setting] = &[
    at_least("traj_num", 1.0),
    at_least("horizon", 1.0),
    within("gamma", 0.0, 1.0),
    within("lambda", 0.0, 1.0),
    within("n_critics", 1.0, 2.0).meaning("1 or 2 critics"),
    at_least("critic_units", 1.0),
    at_least("critic_layers", 1.0),
    above("actor_lr", 0.0),
    above("critic_lr", 0.0),
    above("adam_eps", 0.0),
    above("grad_clip", 0.0),
    at_least("expl_noise", 0.0),
    at_least("max_rollouts", 1.0),
    at_least("actor.units", 1.0),
    at_least("actor.layers", 1.0),
    above("actor.init_std", 0.0),
    above("actor.mean_scale", 0.0),
    at_least("actor.min_std", 0.0),
    at_least("actor.preact_penalty", 0.0),
];
