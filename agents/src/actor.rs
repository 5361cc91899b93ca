//! The two policies of the imagination learner, one type chosen by config:
//! Dreamer v1's tanh-normal actor, and LVM's deterministic actor with fixed Gaussian
//! exploration noise (the paper's a = π(s, h) + ξ, ξ ~ N(0, σ²)).

use crate::nets::{Activation, Mlp};
use crate::rng::TorchRng;
use serde::{Deserialize, Serialize};
use tch::{nn, Tensor};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActorKind {
    /// tanh(N(μ, σ)) with μ = mean_scale·tanh(x/mean_scale), σ = softplus(x + raw_init) + min_std.
    TanhNormal,
    /// tanh(MLP(feat)); exploration adds N(0, σ²) outside the network.
    Deterministic,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActorConfig {
    pub kind: ActorKind,
    pub units: i64,
    pub layers: usize,
    pub act: Activation,
    /// Tanh-normal only: initial standard deviation, mean squashing scale, minimum std.
    pub init_std: f64,
    pub mean_scale: f64,
    pub min_std: f64,
    /// Weight of the mean squared pre-tanh output in the actor loss: the deterministic actor's
    /// raw output, the tanh-normal actor's mean. Without it a tanh can saturate (full
    /// throttle, say) where its gradient vanishes, and the actor cannot come back once the
    /// model learns better. A stabiliser of this project's, not of either paper: the `cpu`
    /// preset gives LVM and Dreamer the same value.
    #[serde(default)]
    pub preact_penalty: f64,
    /// Whether the actor reads imagined states through a stop-gradient (Dreamer v1's
    /// `actor(stop_gradient(feat))`), so that its gradient reaches it only through its
    /// actions' effect on the model's states. On for LVM and Dreamer alike in every preset;
    /// `false` is for the ablation that measures what it does (the rule of
    /// `results/reference/README.md`). Absent from configs saved before it existed: on.
    #[serde(default = "stop_gradient_by_default")]
    pub stop_gradient_input: bool,
}

fn stop_gradient_by_default() -> bool {
    true
}

pub struct Actor {
    cfg: ActorConfig,
    net: Mlp,
    action_dim: i64,
}

/// One policy evaluation: the action in [-1, 1] and, for stochastic actors, the entropy of
/// the pre-tanh Gaussian (summed over action dims).
pub struct PolicyOutput {
    /// [N, A].
    pub action: Tensor,
    /// [N] or None for the deterministic actor.
    pub entropy: Option<Tensor>,
    /// [N, A]: the pre-tanh output (deterministic) or mean (tanh-normal), for its penalty.
    pub preact: Tensor,
}

impl Actor {
    pub fn new(p: &nn::Path, cfg: &ActorConfig, feat: i64, action_dim: i64) -> Actor {
        let out = match cfg.kind {
            ActorKind::TanhNormal => 2 * action_dim,
            ActorKind::Deterministic => action_dim,
        };
        Actor {
            cfg: cfg.clone(),
            net: Mlp::new(p, feat, cfg.units, cfg.layers, out, cfg.act),
            action_dim,
        }
    }

    /// Differentiable action for imagination: [N, feat] -> [N, A]. The tanh-normal actor
    /// samples (reparameterised); the deterministic one does not (imagined trajectories differ
    /// through the model's latent noise).
    pub fn imagine(&self, feat: &Tensor, rng: &mut TorchRng) -> PolicyOutput {
        let raw = self.net.forward(feat);
        match self.cfg.kind {
            ActorKind::Deterministic => PolicyOutput {
                action: raw.tanh(),
                entropy: None,
                preact: raw,
            },
            ActorKind::TanhNormal => {
                let (mean, std) = self.mean_std(&raw);
                let noise = rng.randn(&mean.size(), mean.device());
                let entropy = (std.log() + 0.5 * (1.0 + (2.0 * std::f64::consts::PI).ln()))
                    .sum_dim_intlist(-1, false, tch::Kind::Float);
                PolicyOutput {
                    action: (&mean + std * noise).tanh(),
                    entropy: Some(entropy),
                    preact: mean,
                }
            }
        }
    }

    /// Action components.
    pub fn action_dim(&self) -> i64 {
        self.action_dim
    }

    /// The action to send to the environment: in evaluation the mode (tanh of the mean, or
    /// the deterministic output); exploring, a policy sample (tanh-normal) plus N(0, σ²) noise,
    /// clipped to [-1, 1]. [N, feat] -> [N, A].
    pub fn act(&self, feat: &Tensor, explore_noise: Option<f64>, rng: &mut TorchRng) -> Tensor {
        let raw = self.net.forward(feat);
        let base = match (self.cfg.kind, explore_noise) {
            (ActorKind::Deterministic, _) => raw.tanh(),
            (ActorKind::TanhNormal, None) => self.mean_std(&raw).0.tanh(),
            (ActorKind::TanhNormal, Some(_)) => self.imagine(feat, rng).action,
        };
        match explore_noise {
            Some(sigma) if sigma > 0.0 => {
                let noise = rng.randn(&[feat.size()[0], self.action_dim], feat.device());
                (base + noise * sigma).clamp(-1.0, 1.0)
            }
            _ => base,
        }
    }

    fn mean_std(&self, raw: &Tensor) -> (Tensor, Tensor) {
        let parts = raw.chunk(2, -1);
        let s = self.cfg.mean_scale;
        let mean = (&parts[0] / s).tanh() * s;
        let raw_init = (self.cfg.init_std.exp() - 1.0).ln();
        let std = (&parts[1] + raw_init).softplus() + self.cfg.min_std;
        (mean, std)
    }

    pub fn flops(&self) -> f64 {
        self.net.flops()
    }
}
