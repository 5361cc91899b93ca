//! The RSSM world model (PlaNet / Dreamer v1): conv encoder, GRU deterministic state h,
//! Gaussian stochastic state s with a prior p(s_t | h_t) and a posterior q(s_t | h_t, o_t),
//! transposed-conv decoder with a fixed-variance Gaussian likelihood, reward head and an
//! optional continuation head. Loss = reconstruction + reward + continuation + KL (free nats).
//! With state observations an MLP encoder and decoder take the conv pair's place
//! ([`crate::state_codec`]).

use crate::dist::DiagGaussian;
use crate::nets::{Activation, GruCell, Mlp};
use crate::part_clock::lap;
use crate::rng::TorchRng;
use crate::roofline::PartFlops;
use crate::spec::ObsSpec;
use crate::state_codec::{state_input, CodecSizes, ObsCodec};
use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::{Device, Kind, Tensor};

/// World-model sizes and loss settings. The paper's values are in `algos/lvm.rs`, Dreamer
/// v1's in `algos/dreamer.rs`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RssmConfig {
    /// Size of the GRU state h.
    pub deter: i64,
    /// Size of the Gaussian stochastic state s.
    pub stoch: i64,
    /// Width of the layers around the GRU (input, prior, posterior).
    pub hidden: i64,
    /// CNN depth multiplier: encoder channels d, 2d, 4d, 8d.
    pub depth: i64,
    /// Width and activation of the reward and continuation heads.
    pub dense_units: i64,
    pub dense_act: Activation,
    pub reward_layers: usize,
    /// Predict episode continuation (the car can leave the road), discounting imagination.
    pub use_cont: bool,
    pub cont_layers: usize,
    pub cont_scale: f64,
    /// Lower bound of the latent standard deviations (std = softplus(x) + min_std).
    pub min_std: f64,
    /// Fixed standard deviation of the observation likelihood (pixels scaled to [-0.5, 0.5],
    /// or symlog state values).
    pub image_std: f64,
    /// KL is not penalised below this many nats (per step, averaged over the batch).
    pub free_nats: f64,
    pub kl_scale: f64,
    pub lr: f64,
    pub adam_eps: f64,
    pub grad_clip: f64,
}

impl RssmConfig {
    pub fn feat_dim(&self) -> i64 {
        self.deter + self.stoch
    }
}

/// A batch of model states: h [N, deter], s [N, stoch].
#[derive(Debug)]
pub struct LatentState {
    pub deter: Tensor,
    pub stoch: Tensor,
}

impl LatentState {
    pub fn zeros(cfg: &RssmConfig, n: i64, device: Device) -> LatentState {
        LatentState {
            deter: Tensor::zeros([n, cfg.deter], (Kind::Float, device)),
            stoch: Tensor::zeros([n, cfg.stoch], (Kind::Float, device)),
        }
    }

    /// [N, deter + stoch]: the input of the heads, the actor and the critics.
    pub fn feat(&self) -> Tensor {
        Tensor::cat(&[&self.deter, &self.stoch], -1)
    }

    pub fn detach(&self) -> LatentState {
        LatentState {
            deter: self.deter.detach(),
            stoch: self.stoch.detach(),
        }
    }

    /// Repeats every state k times consecutively: [N, ·] -> [N·k, ·].
    pub fn repeat_each(&self, k: i64) -> LatentState {
        LatentState {
            deter: self.deter.repeat_interleave_self_int(k, 0, None),
            stoch: self.stoch.repeat_interleave_self_int(k, 0, None),
        }
    }
}

/// A training batch as tensors on the model's device.
#[derive(Debug)]
pub struct WmBatch {
    /// [B, T, 3, 64, 64] float, scaled by the agent's `PixelScaling`; [B, T, 0] without images.
    pub images: Tensor,
    /// [B, T, D] symlog state values; D = 0 without a state.
    pub states: Tensor,
    /// [B, T, A]: the action that led to each observation (zeros at episode starts).
    pub actions: Tensor,
    /// [B, T].
    pub rewards: Tensor,
    /// [B, T]: 1 where the step ended the episode inside the task.
    pub terminals: Tensor,
    /// [B, T]: 1 where an episode begins; the model's state is reset there.
    pub is_first: Tensor,
}

impl WmBatch {
    /// From the replay's HWC u8 layout.
    pub fn from_replay(
        b: &crate::replay::SequenceBatch,
        image: crate::spec::ImageSpec,
        pixels: crate::pixels::PixelScaling,
        action_dim: i64,
        device: Device,
        image_kind: Kind,
    ) -> WmBatch {
        let (bs, t) = (b.batch as i64, b.seq_len as i64);
        let images = if image.is_empty() {
            Tensor::zeros([bs, t, 0], (Kind::Float, device))
        } else {
            crate::pixels::camera_input_given_as(
                &b.images,
                &b.frame_stats,
                &[bs, t],
                image,
                pixels,
                device,
                image_kind,
            )
        };
        let state_dim = b.states.len() / (b.batch * b.seq_len).max(1);
        WmBatch {
            images,
            states: state_input(&b.states, &[bs, t], state_dim, device),
            actions: Tensor::from_slice(&b.actions)
                .to_device(device)
                .view([bs, t, action_dim]),
            rewards: Tensor::from_slice(&b.rewards)
                .to_device(device)
                .view([bs, t]),
            terminals: Tensor::from_slice(&b.terminals)
                .to_device(device)
                .view([bs, t]),
            is_first: Tensor::from_slice(&b.is_first)
                .to_device(device)
                .view([bs, t]),
        }
    }
}

/// Everything a world-model update produces.
#[derive(Debug)]
pub struct WmOutput {
    /// The scalar to minimise.
    pub loss: Tensor,
    pub recon: f64,
    pub reward: f64,
    pub kl: f64,
    pub cont: f64,
    /// Posterior states of every (b, t), detached, flattened: [B·T, ·]. Imagination starts.
    pub posts: LatentState,
}

pub struct WorldModel {
    pub cfg: RssmConfig,
    pub action_dim: i64,
    pub vs: nn::VarStore,
    codec: ObsCodec,
    img_in: nn::Linear,
    gru: GruCell,
    prior_net: Mlp,
    post_net: Mlp,
    reward_head: Mlp,
    cont_head: Option<Mlp>,
}

impl WorldModel {
    /// The conv encoder and decoder for a spec with an image, the state MLPs without one.
    pub fn new(
        cfg: &RssmConfig,
        obs: &ObsSpec,
        action_dim: i64,
        device: Device,
        rng: &mut TorchRng,
    ) -> WorldModel {
        let vs = nn::VarStore::new(device);
        let p = vs.root();
        let feat = cfg.feat_dim();
        let (codec, img_in, gru, prior_net, post_net, reward_head, cont_head) =
            rng.with_seeded(|| {
                let sizes = CodecSizes {
                    feat,
                    depth: cfg.depth,
                    dense_units: cfg.dense_units,
                    dense_act: cfg.dense_act,
                };
                let codec = ObsCodec::new(&p, obs, &sizes);
                let embed = codec.embed_dim(&sizes);
                (
                    codec,
                    nn::linear(
                        &p / "img_in",
                        cfg.stoch + action_dim,
                        cfg.hidden,
                        Default::default(),
                    ),
                    GruCell::new(&(&p / "gru"), cfg.hidden, cfg.deter),
                    Mlp::new(
                        &(&p / "prior"),
                        cfg.deter,
                        cfg.hidden,
                        1,
                        2 * cfg.stoch,
                        Activation::Elu,
                    ),
                    Mlp::new(
                        &(&p / "post"),
                        cfg.deter + embed,
                        cfg.hidden,
                        1,
                        2 * cfg.stoch,
                        Activation::Elu,
                    ),
                    Mlp::new(
                        &(&p / "reward"),
                        feat,
                        cfg.dense_units,
                        cfg.reward_layers,
                        1,
                        cfg.dense_act,
                    ),
                    cfg.use_cont.then(|| {
                        Mlp::new(
                            &(&p / "cont"),
                            feat,
                            cfg.dense_units,
                            cfg.cont_layers,
                            1,
                            cfg.dense_act,
                        )
                    }),
                )
            });
        WorldModel {
            cfg: cfg.clone(),
            action_dim,
            vs,
            codec,
            img_in,
            gru,
            prior_net,
            post_net,
            reward_head,
            cont_head,
        }
    }

    /// [N, 3, 64, 64] images, or [N, D] states for a state model -> [N, embed].
    pub fn embed(&self, obs: &Tensor) -> Tensor {
        self.codec.embed(obs)
    }

    /// Which of an observation's inputs this model reads: `image` or `state`.
    pub fn input<'a>(&self, image: &'a Tensor, state: &'a Tensor) -> &'a Tensor {
        self.codec.pick(image, state)
    }

    /// One prior step: h_t = GRU(h_{t-1}, [s_{t-1}, a_{t-1}]), p(s_t | h_t).
    /// Returns the new deterministic state [N, deter] and the prior.
    pub fn prior_step(&self, prev: &LatentState, action: &Tensor) -> (Tensor, DiagGaussian) {
        let x = Activation::Elu.apply(
            &self
                .img_in
                .forward(&Tensor::cat(&[&prev.stoch, action], -1)),
        );
        let deter = self.gru.forward(&x, &prev.deter);
        let prior = DiagGaussian::from_raw(&self.prior_net.forward(&deter), self.cfg.min_std);
        (deter, prior)
    }

    /// q(s_t | h_t, e_t): [N, deter], [N, embed] -> posterior.
    pub fn posterior(&self, deter: &Tensor, embed: &Tensor) -> DiagGaussian {
        DiagGaussian::from_raw(
            &self.post_net.forward(&Tensor::cat(&[deter, embed], -1)),
            self.cfg.min_std,
        )
    }

    /// An imagination step under `action`: samples s_t from the prior.
    pub fn imagine_step(
        &self,
        prev: &LatentState,
        action: &Tensor,
        rng: &mut TorchRng,
    ) -> LatentState {
        let (deter, prior) = self.prior_step(prev, action);
        let noise = rng.randn(&prior.mean.size(), self.vs.device());
        LatentState {
            stoch: prior.rsample_with(&noise),
            deter,
        }
    }

    /// Filtering step used when acting: prior step, then the posterior sample given the embedding.
    pub fn observe_step(
        &self,
        prev: &LatentState,
        action: &Tensor,
        embed: &Tensor,
        rng: &mut TorchRng,
    ) -> LatentState {
        let (deter, _) = self.prior_step(prev, action);
        let post = self.posterior(&deter, embed);
        let noise = rng.randn(&post.mean.size(), self.vs.device());
        LatentState {
            stoch: post.rsample_with(&noise),
            deter,
        }
    }

    /// Predicted reward: [N, feat] -> [N].
    pub fn reward(&self, feat: &Tensor) -> Tensor {
        self.reward_head.forward(feat).squeeze_dim(-1)
    }

    /// Discount factor per state: γ · P(continue) with the continuation head, else γ. [N, feat] -> [N].
    pub fn discount(&self, feat: &Tensor, gamma: f64) -> Tensor {
        match &self.cont_head {
            Some(head) => head.forward(feat).squeeze_dim(-1).sigmoid() * gamma,
            None => Tensor::full([feat.size()[0]], gamma, (Kind::Float, feat.device())),
        }
    }

    /// Observation mean: [N, feat] -> [N, 3, 64, 64] (or [N, D] for a state model).
    pub fn decode(&self, feat: &Tensor) -> Tensor {
        self.codec.decode(feat)
    }

    /// The world-model loss on a batch (forward only; the caller steps the optimiser).
    pub fn loss(&self, batch: &WmBatch, rng: &mut TorchRng) -> WmOutput {
        let obs = self.input(&batch.images, &batch.states);
        let size = obs.size();
        let (b, t) = (size[0], size[1]);
        let flat_shape: Vec<i64> = [b * t]
            .into_iter()
            .chain(size[2..].iter().copied())
            .collect();
        let flat_obs = obs.view(flat_shape.as_slice());
        let embed = self.embed(&flat_obs).view([b, t, -1]);
        lap("encoder");
        let device = self.vs.device();
        // All posterior noise for the sequence in one draw: [T, B, stoch].
        let noise = rng.randn(&[t, b, self.cfg.stoch], device);
        let mut state = LatentState::zeros(&self.cfg, b, device);
        let (mut deters, mut stochs, mut kls) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..t {
            if i > 0 {
                // A new episode inside the sequence starts from the zero state, as at t = 0.
                let keep = batch
                    .is_first
                    .select(1, i)
                    .neg()
                    .g_add_scalar(1.0)
                    .unsqueeze(-1);
                state = LatentState {
                    deter: &state.deter * &keep,
                    stoch: &state.stoch * &keep,
                };
            }
            let (deter, prior) = self.prior_step(&state, &batch.actions.select(1, i));
            let post = self.posterior(&deter, &embed.select(1, i));
            state = LatentState {
                stoch: post.rsample_with(&noise.get(i)),
                deter,
            };
            kls.push(post.kl(&prior));
            deters.push(state.deter.shallow_clone());
            stochs.push(state.stoch.shallow_clone());
        }
        // [B, T, ·] -> [B·T, ·], batch-major like the images.
        let deter = Tensor::stack(&deters, 1).view([b * t, -1]);
        let stoch = Tensor::stack(&stochs, 1).view([b * t, -1]);
        let feat = Tensor::cat(&[&deter, &stoch], -1);
        lap("RSSM steps");

        let recon = self.decode(&feat);
        lap("decoder");
        let inv_var = 1.0 / (self.cfg.image_std * self.cfg.image_std);
        let recon_loss = ((recon - flat_obs).square().flatten(1, -1).sum_dim_intlist(
            [1].as_slice(),
            false,
            Kind::Float,
        ) * (0.5 * inv_var))
            .mean(Kind::Float);
        lap("losses");
        let reward_pred = self.reward(&feat);
        lap("heads");
        let reward_loss =
            ((reward_pred - batch.rewards.view([b * t])).square() * 0.5).mean(Kind::Float);
        let kl_mean = Tensor::stack(&kls, 1).mean(Kind::Float);
        // Free nats: no gradient while the KL is below the threshold (Dreamer v1).
        let kl_loss = kl_mean.clamp_min(self.cfg.free_nats) * self.cfg.kl_scale;
        let mut loss = &recon_loss + &reward_loss + kl_loss;
        let mut cont = 0.0;
        if let Some(head) = &self.cont_head {
            let target = 1.0 - batch.terminals.view([b * t]);
            lap("losses");
            let logits = head.forward(&feat).squeeze_dim(-1);
            lap("heads");
            let cont_loss = logits.binary_cross_entropy_with_logits::<Tensor>(
                &target,
                None,
                None,
                tch::Reduction::Mean,
            );
            cont = cont_loss.double_value(&[]);
            loss += cont_loss * self.cfg.cont_scale;
        }
        lap("losses");
        WmOutput {
            recon: recon_loss.double_value(&[]),
            reward: reward_loss.double_value(&[]),
            kl: kl_mean.double_value(&[]),
            cont,
            loss,
            posts: LatentState {
                deter: deter.detach(),
                stoch: stoch.detach(),
            },
        }
    }

    /// Forward FLOPs of `loss` for a B×T batch by part, as `loss` marks its parts (convs and
    /// matmuls only; the losses' elementwise work is not counted).
    pub fn loss_flops_by_part(&self, b: i64, t: i64) -> PartFlops {
        let n = (b * t) as f64;
        let step = self.prior_step_flops() + self.post_net.flops();
        vec![
            ("encoder", n * self.codec.encoder_flops()),
            ("RSSM steps", n * step),
            ("decoder", n * self.codec.decoder_flops()),
            ("heads", n * self.heads_flops()),
        ]
    }

    /// Forward multiply-add FLOPs of `loss` for a B×T batch: convs and matmuls only.
    pub fn loss_flops(&self, b: i64, t: i64) -> f64 {
        self.loss_flops_by_part(b, t).iter().map(|p| p.1).sum()
    }

    /// Forward FLOPs of one prior step for one state: input layer, GRU, prior net.
    pub fn prior_step_flops(&self) -> f64 {
        let cfg = &self.cfg;
        2.0 * ((cfg.stoch + self.action_dim) * cfg.hidden) as f64
            + self.gru.flops()
            + self.prior_net.flops()
    }

    /// Forward FLOPs of the reward and continuation heads for one state.
    pub fn heads_flops(&self) -> f64 {
        self.reward_head.flops() + self.cont_head.as_ref().map_or(0.0, Mlp::flops)
    }

    /// Forward FLOPs of one imagination step for one state (prior step + reward + discount).
    pub fn imagine_flops(&self) -> f64 {
        self.prior_step_flops() + self.heads_flops()
    }
}
