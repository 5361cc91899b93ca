//! SLAC (Lee et al. 2020; alexlee-gk/slac, toshikwa/slac.pytorch): a sequential latent model
//! with two stochastic layers z1, z2 and no deterministic state, and SAC with twin Q on latent
//! samples, an actor on the history of encoder features and actions, automatic α and target
//! critics updated with τ.
//!
//! Sequences follow the replay's convention: `actions[t]` led to observation t, `rewards[t]`
//! was received on arriving at it. The SAC transition of a length-L sequence is its last one
//! (L−2 → L−1); the actor sees the L−1 features up to the decision and the actions between them.

use crate::agent::{Agent, Metrics};
use crate::algorithm::Algorithm;
use crate::checkpoint::SavedConfig;
use crate::dist::DiagGaussian;
use crate::error::{AgentError, Result};
use crate::nets::{Activation, ConvDecoder, ConvEncoder, Mlp};
use crate::optim::Adam;
use crate::roofline::PartFlops;
use crate::part_clock;
use crate::ranges::{above, at_least, within, Section, Setting};
use crate::rng::TorchRng;
use crate::shared::{Shared, TrainConfig};
use crate::shell::{ActInput, AgentShell, Ctx, Init, Learner, Steps};
use crate::spec::{ActionSpec, Mode, ObsSpec};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlacConfig {
    pub z1: i64,
    pub z2: i64,
    /// CNN depth multiplier (encoder d..8d, decoder 8d..d).
    pub depth: i64,
    /// Width of the latent model's Gaussian MLPs.
    pub hidden: i64,
    /// Encoder feature size (after a dense layer on the conv output).
    pub feature_dim: i64,
    pub decoder_std: f64,
    /// Lower bound of every latent and reward standard deviation (softplus + this).
    /// slac.pytorch's 1e-5 lets a std collapse on repeated frames (a car at rest) and exact
    /// rewards (a reward floor), after which one surprise costs 1e10 in the loss.
    pub min_std: f64,
    /// Steps per sequence: the actor's history is seq_len − 1 features.
    pub seq_len: usize,
    pub model_batch: usize,
    pub sac_batch: usize,
    pub sac_units: i64,
    pub sac_layers: usize,
    pub model_lr: f64,
    pub actor_lr: f64,
    pub critic_lr: f64,
    pub alpha_lr: f64,
    pub gamma: f64,
    pub tau: f64,
    pub init_alpha: f64,
}

impl SlacConfig {
    /// slac.gin / slac.pytorch: z1 32, z2 256, base depth 32, decoder std √0.1, sequence 8,
    /// model batch 32, SAC batch 256, hidden (256, 256), lr 3e-4 (actor, critic, α) and 1e-4
    /// (model), γ 0.99, τ 0.005; target entropy −|A|.
    pub fn paper() -> SlacConfig {
        SlacConfig {
            z1: 32,
            z2: 256,
            depth: 32,
            hidden: 256,
            feature_dim: 256,
            decoder_std: 0.1f64.sqrt(),
            min_std: 1e-5,
            seq_len: 8,
            model_batch: 32,
            sac_batch: 256,
            sac_units: 256,
            sac_layers: 2,
            model_lr: 1e-4,
            actor_lr: 3e-4,
            critic_lr: 3e-4,
            alpha_lr: 3e-4,
            gamma: 0.99,
            tau: 0.005,
            init_alpha: 1.0,
        }
    }

    /// The documented range of every setting (`slac.*`), checked by the config.
    pub const RANGES: &'static [Setting] = &[
        at_least("z1", 1.0),
        at_least("z2", 1.0),
        at_least("depth", 1.0),
        at_least("hidden", 1.0),
        at_least("feature_dim", 1.0),
        above("decoder_std", 0.0),
        at_least("min_std", 0.0),
        at_least("seq_len", 3.0).meaning("a history and one transition"),
        at_least("model_batch", 1.0),
        at_least("sac_batch", 1.0),
        at_least("sac_units", 1.0),
        at_least("sac_layers", 1.0),
        above("model_lr", 0.0),
        above("actor_lr", 0.0),
        above("critic_lr", 0.0),
        above("alpha_lr", 0.0),
        within("gamma", 0.0, 1.0),
        within("tau", 0.0, 1.0),
        above("init_alpha", 0.0),
    ];
}

/// SLAC's sections of the config: its latent model and SAC, in one table (`slac`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Slac {
    pub slac: SlacConfig,
}

impl Algorithm for Slac {
    fn paper() -> Slac {
        Slac {
            slac: SlacConfig::paper(),
        }
    }

    fn paper_schedule(&self) -> TrainConfig {
        TrainConfig {
            batch: self.slac.model_batch,
            seq_len: self.slac.seq_len,
            replay_capacity: 100_000,
            prefill_steps: 10_000,
            pretrain_updates: 100_000,
            train_every: 1,
            updates_per_train: 1,
        }
    }

    fn shrink_cpu(&mut self, train: &mut TrainConfig) {
        let s = &mut self.slac;
        train.prefill_steps = 2000;
        // 1 % of the recipe's 100k, yet 1000 × 16 × 8 = 128k replayed steps: five times LVM's
        // and Dreamer's pretraining (50 × 16 × 32). Half the recipe, as they keep, would cost
        // more than the rest of the job.
        train.pretrain_updates = 1000;
        // One update per three env steps with SAC batches of 128: 43 replayed steps per env
        // step for the model and for SAC, 16.7 % of the recipe's 256, the same share of its own
        // recipe as LVM and Dreamer keep (41 of 250, 16.4 %) (results/reference/README.md,
        // "Budgets").
        train.train_every = 3;
        train.updates_per_train = 1;
        s.depth = 16;
        s.hidden = 128;
        s.feature_dim = 128;
        s.z2 = 128;
        s.sac_units = 128;
        s.sac_batch = 128;
        s.model_batch = 16;
        s.min_std = 0.1;
        train.batch = 16;
    }

    fn shrink_smoke(&mut self, train: &mut TrainConfig) {
        self.slac = SlacConfig {
            z1: 8,
            z2: 16,
            depth: 4,
            hidden: 32,
            feature_dim: 32,
            sac_batch: 8,
            model_batch: 4,
            seq_len: 4,
            ..self.slac.clone()
        };
        train.batch = 4;
        train.seq_len = 4;
    }

    fn largest_batch(&self, train: &TrainConfig) -> usize {
        train.batch.max(self.slac.sac_batch)
    }

    fn ranges(&self) -> Vec<Section> {
        vec![("slac", SlacConfig::RANGES)]
    }

    fn needs_images(&self) -> Option<&'static str> {
        Some("its latent model encodes and decodes camera images")
    }

    fn validate(&self, train: &TrainConfig) -> Result<()> {
        let slac = &self.slac;
        if slac.seq_len != train.seq_len || slac.model_batch != train.batch {
            return Err(AgentError::Config(
                "`slac.seq_len/model_batch` must equal train.seq_len/batch".into(),
            ));
        }
        Ok(())
    }

    fn build(
        &self,
        shared: &Shared,
        record: Box<dyn SavedConfig>,
        obs: &ObsSpec,
        action: &ActionSpec,
    ) -> Result<Box<dyn Agent>> {
        Ok(Box::new(SlacAgent::new(
            &self.slac, shared, record, obs, action,
        )?))
    }
}

/// An MLP producing a diagonal Gaussian, std = softplus + `min_std` (slac.pytorch's Gaussian,
/// whose floor is 1e-5; the `cpu` preset raises it to 0.1).
struct GaussianNet(Mlp, f64);

impl GaussianNet {
    fn new(p: &nn::Path, input: i64, hidden: i64, out: i64, min_std: f64) -> GaussianNet {
        GaussianNet(
            Mlp::xavier(p, input, hidden, 2, 2 * out, Activation::Elu),
            min_std,
        )
    }

    fn forward(&self, x: &Tensor) -> DiagGaussian {
        DiagGaussian::from_raw(&self.0.forward(x), self.1)
    }
}

/// The latent model's networks.
struct LatentModel {
    encoder: ConvEncoder,
    enc_fc: nn::Linear,
    decoder: ConvDecoder,
    z1_post_init: GaussianNet,
    z2_init: GaussianNet,
    z1_prior: GaussianNet,
    z1_post: GaussianNet,
    z2_step: GaussianNet,
    reward: GaussianNet,
}

/// Posterior latents over a batch of sequences: z1 [B, L, z1], z2 [B, L, z2].
struct Latents {
    z1: Tensor,
    z2: Tensor,
}

impl LatentModel {
    fn new(p: &nn::Path, c: &SlacConfig, channels: i64, a: i64) -> LatentModel {
        let encoder = ConvEncoder::new(&(p / "encoder"), channels, c.depth);
        let enc_fc = nn::linear(
            p / "enc_fc",
            encoder.out_dim,
            c.feature_dim,
            Default::default(),
        );
        let (f, h) = (c.feature_dim, c.hidden);
        LatentModel {
            encoder,
            enc_fc,
            decoder: ConvDecoder::new(&(p / "decoder"), c.z1 + c.z2, c.depth, channels),
            z1_post_init: GaussianNet::new(&(p / "z1_post_init"), f, h, c.z1, c.min_std),
            z2_init: GaussianNet::new(&(p / "z2_init"), c.z1, h, c.z2, c.min_std),
            z1_prior: GaussianNet::new(&(p / "z1_prior"), c.z2 + a, h, c.z1, c.min_std),
            z1_post: GaussianNet::new(&(p / "z1_post"), f + c.z2 + a, h, c.z1, c.min_std),
            z2_step: GaussianNet::new(&(p / "z2_step"), c.z1 + c.z2 + a, h, c.z2, c.min_std),
            reward: GaussianNet::new(&(p / "reward"), 2 * (c.z1 + c.z2) + a, h, 1, c.min_std),
        }
    }

    /// [N, 3, 64, 64] -> [N, feature_dim].
    fn features(&self, images: &Tensor) -> Tensor {
        self.enc_fc
            .forward(&self.encoder.forward(images))
            .leaky_relu()
    }

    /// Filters a batch: features [B, L, F], actions [B, L, A]. Returns posterior samples and
    /// the KL(q(z1) ‖ p(z1)) per step [B, L] (at t = 0 against N(0, I)).
    fn posterior(&self, feats: &Tensor, actions: &Tensor, rng: &mut TorchRng) -> (Latents, Tensor) {
        let l = feats.size()[1];
        let device = feats.device();
        let (mut z1s, mut z2s, mut kls) = (Vec::new(), Vec::new(), Vec::new());
        let sample = |d: &DiagGaussian, rng: &mut TorchRng| {
            d.rsample_with(&rng.randn(&d.mean.size(), device))
        };
        let post0 = self.z1_post_init.forward(&feats.select(1, 0));
        let std_normal = DiagGaussian {
            mean: post0.mean.zeros_like(),
            std: post0.std.ones_like(),
        };
        kls.push(post0.kl(&std_normal));
        let mut z1 = sample(&post0, rng);
        let mut z2 = sample(&self.z2_init.forward(&z1), rng);
        z1s.push(z1.shallow_clone());
        z2s.push(z2.shallow_clone());
        for t in 1..l {
            let a = actions.select(1, t);
            let prior = self.z1_prior.forward(&Tensor::cat(&[&z2, &a], -1));
            let post = self
                .z1_post
                .forward(&Tensor::cat(&[&feats.select(1, t), &z2, &a], -1));
            kls.push(post.kl(&prior));
            z1 = sample(&post, rng);
            z2 = sample(
                &self.z2_step.forward(&Tensor::cat(&[&z1, &z2, &a], -1)),
                rng,
            );
            z1s.push(z1.shallow_clone());
            z2s.push(z2.shallow_clone());
        }
        (
            Latents {
                z1: Tensor::stack(&z1s, 1),
                z2: Tensor::stack(&z2s, 1),
            },
            Tensor::stack(&kls, 1),
        )
    }
}

/// SAC's actor: tanh-Gaussian on [history features, history actions].
struct SacActor(Mlp);

impl SacActor {
    /// Sample (reparameterised), its log-probability [N], and the mean action.
    fn sample(&self, h: &Tensor, rng: &mut TorchRng) -> (Tensor, Tensor, Tensor) {
        let out = self.0.forward(h);
        let parts = out.chunk(2, -1);
        let mean = &parts[0];
        let log_std = parts[1].clamp(-20.0, 2.0);
        let std = log_std.exp();
        let eps = rng.randn(&mean.size(), mean.device());
        let u = mean + &std * &eps;
        let action = u.tanh();
        // log N(u; μ, σ) − Σ log(1 − tanh²u), the latter as 2(log 2 − u − softplus(−2u)).
        let gauss = (eps.square() * -0.5 - log_std - 0.5 * (2.0 * std::f64::consts::PI).ln())
            .sum_dim_intlist(-1, false, Kind::Float);
        let squash = ((-&u * 2.0).softplus() + &u - 2f64.ln()) * 2.0;
        let logp = gauss + squash.sum_dim_intlist(-1, false, Kind::Float);
        (action, logp, mean.tanh())
    }
}

/// SLAC: the shared shell around [`SlacLearner`].
pub type SlacAgent = AgentShell<SlacLearner>;

pub struct SlacLearner {
    slac: SlacConfig,
    model_vs: nn::VarStore,
    model: LatentModel,
    model_opt: Adam,
    actor_vs: nn::VarStore,
    actor: SacActor,
    actor_opt: Adam,
    critic_vs: nn::VarStore,
    critics: [Mlp; 2],
    target_vs: nn::VarStore,
    targets: [Mlp; 2],
    critic_opt: Adam,
    alpha_vs: nn::VarStore,
    log_alpha: Tensor,
    alpha_opt: Adam,
    target_entropy: f64,
    action_dim: i64,
    /// Acting history: the last seq_len − 1 features [N, F] and the actions [N, A] between
    /// them, one row per episode acted on side by side.
    history: VecDeque<(Tensor, Tensor)>,
}

/// The parts whose losses and gradients are guarded, as errors name them.
const COMPONENTS: [&str; 5] = ["latent_model", "actor", "critic1", "critic2", "alpha"];

/// The latent model's losses of one update.
struct ModelLosses {
    total: f64,
    recon: f64,
    reward: f64,
    kl: f64,
}

impl ModelLosses {
    fn metrics(&self) -> Metrics {
        Metrics {
            updates: 1,
            loss_model: Some(self.total),
            loss_recon: Some(self.recon),
            loss_reward: Some(self.reward),
            loss_kl: Some(self.kl),
            ..Default::default()
        }
    }
}

impl SlacLearner {
    /// [B, L, 3, 64, 64] -> [B, L, F].
    fn seq_features(&self, images: &Tensor) -> Tensor {
        let s = images.size();
        self.model
            .features(&images.view([s[0] * s[1], s[2], s[3], s[4]]))
            .view([s[0], s[1], -1])
    }

    /// One latent-model step.
    fn model_step(&mut self, ctx: &mut Ctx) -> Result<ModelLosses> {
        part_clock::group("SLAC model");
        let batch = ctx.episode_batch(self.slac.model_batch, self.slac.seq_len)?;
        let _precision = ctx.autocast();
        let feats = self.seq_features(&batch.images);
        part_clock::lap("encoder");
        let (lat, kl) = self.model.posterior(&feats, &batch.actions, ctx.rng);
        part_clock::lap("latent steps");
        let s = batch.images.size();
        let (b, l) = (s[0], s[1]);
        let z = Tensor::cat(&[&lat.z1, &lat.z2], -1);
        let recon = self.model.decoder.forward(&z.view([b * l, -1]));
        part_clock::lap("decoder");
        let inv_var = 1.0 / (self.slac.decoder_std * self.slac.decoder_std);
        let target = batch.images.view([b * l, s[2], s[3], s[4]]);
        let recon_loss =
            ((recon - target)
                .square()
                .sum_dim_intlist([1, 2, 3].as_slice(), false, Kind::Float)
                * (0.5 * inv_var))
                .mean(Kind::Float);
        // r_t from (z_{t−1}, a_t, z_t), t ≥ 1.
        let zin = Tensor::cat(
            &[
                z.narrow(1, 0, l - 1),
                batch.actions.narrow(1, 1, l - 1),
                z.narrow(1, 1, l - 1),
            ],
            -1,
        );
        part_clock::lap("losses");
        let r = self.model.reward.forward(&zin);
        part_clock::lap("heads");
        let r_target = batch.rewards.narrow(1, 1, l - 1).unsqueeze(-1);
        let reward_nll =
            (((&r.mean - r_target) / &r.std).square() * 0.5 + r.std.log()).mean(Kind::Float);
        let kl_mean = kl.sum_dim_intlist(1, false, Kind::Float).mean(Kind::Float) / l as f64;
        let loss = ctx
            .poison
            .apply("latent_model", &recon_loss + &reward_nll + &kl_mean);
        part_clock::lap("losses");
        self.model_opt.backward_step(&loss)?;
        Ok(ModelLosses {
            total: loss.double_value(&[]),
            recon: recon_loss.double_value(&[]),
            reward: reward_nll.double_value(&[]),
            kl: kl_mean.double_value(&[]),
        })
    }

    /// Actor inputs [B, hist] for the decisions at steps L−2 (current) and L−1 (next).
    fn histories(&self, feats: &Tensor, actions: &Tensor) -> (Tensor, Tensor) {
        let (b, l) = (feats.size()[0], feats.size()[1]);
        let window = |start: i64| {
            let f = feats.narrow(1, start, l - 1).reshape([b, -1]);
            let a = actions.narrow(1, start + 1, l - 2).reshape([b, -1]);
            Tensor::cat(&[f, a], -1)
        };
        (window(0), window(1))
    }

    fn q_input(z: &Tensor, a: &Tensor) -> Tensor {
        Tensor::cat(&[z, a], -1)
    }

    /// One SAC step (critics, actor, α, targets). Returns (critic losses, actor loss, entropy).
    fn sac_step(&mut self, ctx: &mut Ctx) -> Result<([f64; 2], f64, f64)> {
        part_clock::group("SAC");
        let batch = ctx.encoder_episode_batch(self.slac.sac_batch, self.slac.seq_len)?;
        let l = self.slac.seq_len as i64;
        // Latents and features are inputs to SAC: no gradient into the model. Its weights
        // are those the model step has just stepped, so this phase has a guard of its own.
        let (z, feats) = tch::no_grad(|| {
            let _precision = ctx.autocast();
            let feats = self.seq_features(&batch.images);
            let (lat, _) = self.model.posterior(&feats, &batch.actions, ctx.rng);
            (Tensor::cat(&[&lat.z1, &lat.z2], -1), feats)
        });
        let (h_now, h_next) = self.histories(&feats, &batch.actions);
        let (z_now, z_next) = (z.select(1, l - 2), z.select(1, l - 1));
        let action = batch.actions.select(1, l - 1);
        let reward = batch.rewards.select(1, l - 1);
        let not_done = 1.0 - batch.terminals.select(1, l - 1);
        let alpha = self.log_alpha.exp().detach();
        part_clock::lap("latents");

        // One autocast phase per optimiser step: the actor's phase reads the critics the
        // critic step has just changed.
        let critic_phase = ctx.autocast();
        let target = tch::no_grad(|| {
            let (a_next, logp_next, _) = self.actor.sample(&h_next, ctx.rng);
            let qin = Self::q_input(&z_next, &a_next);
            let q_next = self.targets[0]
                .forward(&qin)
                .minimum(&self.targets[1].forward(&qin))
                .squeeze_dim(-1);
            &reward + not_done * self.slac.gamma * (q_next - &alpha * logp_next)
        });
        part_clock::lap("target");
        let qin = Self::q_input(&z_now, &action);
        let losses: Vec<Tensor> = self
            .critics
            .iter()
            .map(|c| {
                (c.forward(&qin).squeeze_dim(-1) - &target)
                    .square()
                    .mean(Kind::Float)
                    * 0.5
            })
            .enumerate()
            .map(|(i, l)| ctx.poison.apply(&format!("critic{}", i + 1), l))
            .collect();
        for (i, l) in losses.iter().enumerate() {
            crate::guard::check_loss(&format!("critic{}", i + 1), l)?;
        }
        part_clock::lap("critics");
        self.critic_opt.backward_step(&(&losses[0] + &losses[1]))?;
        drop(critic_phase);

        let actor_phase = ctx.autocast();
        self.critic_vs.freeze();
        let (a_new, logp, _) = self.actor.sample(&h_now, ctx.rng);
        let qin = Self::q_input(&z_now, &a_new);
        let q = self.critics[0]
            .forward(&qin)
            .minimum(&self.critics[1].forward(&qin))
            .squeeze_dim(-1);
        let actor_loss = ctx
            .poison
            .apply("actor", (&alpha * &logp - q).mean(Kind::Float));
        part_clock::lap("actor");
        let stepped = self.actor_opt.backward_step(&actor_loss);
        self.critic_vs.unfreeze();
        drop(actor_phase);
        stepped?;

        let entropy = -logp.detach().mean(Kind::Float).double_value(&[]);
        let alpha_loss = ctx.poison.apply(
            "alpha",
            -(&self.log_alpha * (-entropy + self.target_entropy)).mean(Kind::Float),
        );
        self.alpha_opt.backward_step(&alpha_loss)?;

        tch::no_grad(|| {
            let src = self.critic_vs.variables();
            for (name, mut t) in self.target_vs.variables() {
                let _ = t.lerp_(&src[&name], self.slac.tau);
            }
        });
        part_clock::lap("α and target critics");
        Ok((
            [losses[0].double_value(&[]), losses[1].double_value(&[])],
            actor_loss.double_value(&[]),
            entropy,
        ))
    }

    /// α now.
    pub fn alpha(&self) -> f64 {
        self.log_alpha.exp().double_value(&[0])
    }

    /// The critics' and the target critics' variables by name (tests of the τ update).
    pub fn critic_and_target_variables(
        &self,
    ) -> (
        std::collections::HashMap<String, Tensor>,
        std::collections::HashMap<String, Tensor>,
    ) {
        (self.critic_vs.variables(), self.target_vs.variables())
    }

    /// τ of the target critics' update.
    pub fn tau(&self) -> f64 {
        self.slac.tau
    }

    /// FLOPs of one update by part, forward and backward, as `model_step` and `sac_step`
    /// mark their parts: (the model's, SAC's). Convs and matmuls only.
    pub fn update_flops_by_part(&self) -> (PartFlops, PartFlops) {
        let c = &self.slac;
        let (l, bm, bs) = (c.seq_len as f64, c.model_batch as f64, c.sac_batch as f64);
        let m = &self.model;
        let features =
            m.encoder.flops() + crate::roofline::matmul_flops(1, m.encoder.out_dim, c.feature_dim);
        // The first step's two nets, then each later step's three, per sequence.
        let latents = m.z1_post_init.0.flops()
            + m.z2_init.0.flops()
            + (l - 1.0) * (m.z1_prior.0.flops() + m.z1_post.0.flops() + m.z2_step.0.flops());
        let model_fwd = [
            ("encoder", bm * l * features),
            ("latent steps", bm * latents),
            ("decoder", bm * l * m.decoder.flops()),
            ("heads", bm * (l - 1.0) * m.reward.0.flops()),
        ];
        let model_total: f64 = model_fwd.iter().map(|p| p.1).sum();
        let mut model = model_fwd.to_vec();
        model.push(("backward", 2.0 * model_total));
        let (q, actor) = (self.critics[0].flops(), self.actor.0.flops());
        // Critic fit: both critics forward and backward (× 2). Actor step: the actor with its
        // weight and input gradients (× 2), the frozen critics with input gradients only.
        let sac = vec![
            ("latents", bs * (l * features + latents)),
            ("target", bs * (actor + 2.0 * q)),
            ("critics", bs * 2.0 * q),
            ("actor", bs * (actor + 2.0 * q)),
            ("backward", bs * (4.0 * q + 2.0 * actor + 2.0 * q)),
        ];
        (model, sac)
    }
}

impl Learner for SlacLearner {
    type Config = SlacConfig;
    const INIT_SALT: u64 = 0x51ac;

    fn new(slac: &SlacConfig, init: Init) -> Result<Self> {
        let inputs = init.inputs;
        if inputs.obs.image.is_empty() {
            return Err(AgentError::Spec(
                "SLAC learns from camera images (its latent model encodes and decodes pixels); \
                 state observations are for LVM and Dreamer"
                    .into(),
            ));
        }
        let device = inputs.device;
        let a = inputs.action_dim();
        let model_vs = nn::VarStore::new(device);
        let actor_vs = nn::VarStore::new(device);
        let critic_vs = nn::VarStore::new(device);
        let mut target_vs = nn::VarStore::new(device);
        let alpha_vs = nn::VarStore::new(device);
        let hist = slac.feature_dim * (slac.seq_len as i64 - 1) + a * (slac.seq_len as i64 - 2);
        let z = slac.z1 + slac.z2;
        let q = |p: nn::Path| {
            Mlp::xavier(
                &p,
                z + a,
                slac.sac_units,
                slac.sac_layers,
                1,
                Activation::Relu,
            )
        };
        let (model, actor, critics, targets) = init.rng.with_seeded(|| {
            (
                LatentModel::new(
                    &(model_vs.root() / "model"),
                    slac,
                    inputs.obs.image.channels as i64,
                    a,
                ),
                SacActor(Mlp::xavier(
                    &(actor_vs.root() / "actor"),
                    hist,
                    slac.sac_units,
                    slac.sac_layers,
                    2 * a,
                    Activation::Relu,
                )),
                [q(critic_vs.root() / "q0"), q(critic_vs.root() / "q1")],
                [q(target_vs.root() / "q0"), q(target_vs.root() / "q1")],
            )
        });
        target_vs.copy(&critic_vs)?;
        target_vs.freeze();
        let log_alpha =
            alpha_vs
                .root()
                .var("log_alpha", &[1], nn::Init::Const(slac.init_alpha.ln()));
        // slac.pytorch's Adam ε.
        let adam =
            |vs: &nn::VarStore, lr: f64, name: &str| Adam::new(vs, lr, 1e-8, None).named(name);
        Ok(SlacLearner {
            model_opt: adam(&model_vs, slac.model_lr, "latent_model"),
            actor_opt: adam(&actor_vs, slac.actor_lr, "actor"),
            critic_opt: adam(&critic_vs, slac.critic_lr, "critics"),
            alpha_opt: adam(&alpha_vs, slac.alpha_lr, "alpha"),
            target_entropy: -(a as f64),
            action_dim: a,
            history: VecDeque::new(),
            slac: slac.clone(),
            model_vs,
            model,
            actor_vs,
            actor,
            critic_vs,
            critics,
            target_vs,
            targets,
            alpha_vs,
            log_alpha,
        })
    }

    fn components(&self) -> Vec<&'static str> {
        COMPONENTS.to_vec()
    }

    fn stores(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        vec![
            ("model", &mut self.model_vs),
            ("actor", &mut self.actor_vs),
            ("critics", &mut self.critic_vs),
            ("target_critics", &mut self.target_vs),
            ("alpha", &mut self.alpha_vs),
        ]
    }

    fn optimisers(&mut self) -> Vec<(&'static str, &mut Adam)> {
        vec![
            ("model", &mut self.model_opt),
            ("actor", &mut self.actor_opt),
            ("critics", &mut self.critic_opt),
            ("alpha", &mut self.alpha_opt),
        ]
    }

    fn act(&mut self, obs: ActInput, rng: &mut TorchRng) -> Result<Tensor> {
        let image = obs.image;
        let feat = self.model.features(image);
        let (n, a) = (obs.rows(), self.action_dim);
        let device = image.device();
        let window = self.slac.seq_len - 1;
        if obs.is_first {
            // Pad the history with zeros at an episode start, as slac.pytorch does.
            self.history.clear();
            for _ in 0..window {
                self.history
                    .push_back((feat.zeros_like(), Tensor::zeros([n, a], (Kind::Float, device))));
            }
        }
        // Entries are (feature of observation i, action taken at i); the action of the newest
        // entry is filled in below once chosen.
        self.history
            .push_back((feat, Tensor::zeros([n, a], (Kind::Float, device))));
        while self.history.len() > window {
            self.history.pop_front();
        }
        // As in training: the features of the window, then the actions taken at every
        // observation of it but the last, side by side per row.
        let parts: Vec<Tensor> = self
            .history
            .iter()
            .map(|(f, _)| f.shallow_clone())
            .chain(
                self.history
                    .iter()
                    .take(window - 1)
                    .map(|(_, a)| a.shallow_clone()),
            )
            .collect();
        let input = Tensor::cat(&parts, 1);
        let (sample, _, mean) = self.actor.sample(&input, rng);
        let action = match obs.mode {
            Mode::Explore => sample,
            Mode::Eval => mean,
        };
        // Remember the chosen action as the one leading to the next observation.
        if let Some(last) = self.history.back_mut() {
            last.1 = action.shallow_clone();
        }
        Ok(action)
    }

    fn reset_acting(&mut self) {
        self.history.clear();
    }

    fn acting_state(&self) -> Vec<Tensor> {
        self.history
            .iter()
            .flat_map(|(f, a)| [f.shallow_clone(), a.shallow_clone()])
            .collect()
    }

    fn set_acting_state(&mut self, parts: Vec<Tensor>) -> Result<()> {
        let window = self.slac.seq_len - 1;
        if !parts.is_empty() && parts.len() != 2 * window {
            return Err(AgentError::Spec(format!(
                "an acting history of {} tensors; this agent keeps {} (a feature and an action \
                 for each of its {window} steps)",
                parts.len(),
                2 * window
            )));
        }
        let mut parts = parts.into_iter();
        self.history.clear();
        while let (Some(f), Some(a)) = (parts.next(), parts.next()) {
            self.history.push_back((f, a));
        }
        Ok(())
    }

    fn update(&mut self, ctx: &mut Ctx) -> Result<Metrics> {
        let model = self.model_step(ctx)?;
        let (critic, actor, entropy) = self.sac_step(ctx)?;
        Ok(Metrics {
            loss_actor: Some(actor),
            loss_critic1: Some(critic[0]),
            loss_critic2: Some(critic[1]),
            value_mean: None,
            entropy: Some(entropy),
            ..model.metrics()
        })
    }

    fn model_update(&mut self, ctx: &mut Ctx) -> Result<Metrics> {
        Ok(self.model_step(ctx)?.metrics())
    }

    fn reconstruct(&self, steps: &Steps) -> Option<(Tensor, Tensor)> {
        let (frames, actions, context) = (&steps.frames, &steps.actions, steps.context);
        let t = frames.size()[0];
        let m = &self.model;
        let feats = m.features(frames); // [T, F]
                                        // Means instead of samples: no random draws.
        let z1 = m.z1_post_init.forward(&feats.get(0).unsqueeze(0)).mean;
        let z2 = m.z2_init.forward(&z1).mean;
        let mut post = (z1, z2);
        // The open-loop state follows the posterior through the context, then the prior.
        let mut open = (post.0.shallow_clone(), post.1.shallow_clone());
        let (mut post_z, mut open_z) = (Vec::new(), Vec::new());
        post_z.push(Tensor::cat(&[&post.0, &post.1], -1));
        open_z.push(Tensor::cat(&[&open.0, &open.1], -1));
        for i in 1..t {
            let act = actions.get(i).unsqueeze(0);
            let z1 = m
                .z1_post
                .forward(&Tensor::cat(
                    &[&feats.get(i).unsqueeze(0), &post.1, &act],
                    -1,
                ))
                .mean;
            let z2 = m
                .z2_step
                .forward(&Tensor::cat(&[&z1, &post.1, &act], -1))
                .mean;
            post = (z1, z2);
            open = if (i as usize) < context {
                (post.0.shallow_clone(), post.1.shallow_clone())
            } else {
                let z1 = m.z1_prior.forward(&Tensor::cat(&[&open.1, &act], -1)).mean;
                let z2 = m
                    .z2_step
                    .forward(&Tensor::cat(&[&z1, &open.1, &act], -1))
                    .mean;
                (z1, z2)
            };
            post_z.push(Tensor::cat(&[&post.0, &post.1], -1));
            open_z.push(Tensor::cat(&[&open.0, &open.1], -1));
        }
        let decode = |zs: &[Tensor]| m.decoder.forward(&Tensor::cat(zs, 0));
        Some((decode(&post_z), decode(&open_z)))
    }
}
