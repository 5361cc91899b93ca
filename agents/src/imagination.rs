//! The imagination learner shared by Dreamer and LVM: one implementation, two
//! configurations (ARCHITECTURE.md, "agents"). From every posterior state of the batch it
//! rolls the prior forward `horizon` steps under the actor, `traj_num` (K) independent times;
//! computes λ-returns with each of `n_critics` value nets; takes their minimum as the target;
//! regresses every critic to it and has the actor maximise it by back-propagating through the
//! (frozen) world model. Dreamer v1: K = 1, one critic, tanh-normal actor. LVM: K > 1, two
//! critics, deterministic actor.

use crate::actor::{Actor, ActorConfig};
use crate::error::Result;
use crate::guard::{check_loss, Poison};
use crate::nets::{Activation, Mlp};
use crate::optim::Adam;
use crate::part_clock::lap;
use crate::returns::{lambda_return, min_target};
use crate::rng::TorchRng;
use crate::roofline::PartFlops;
use crate::rssm::{LatentState, WorldModel};
use serde::{Deserialize, Serialize};
use tch::{nn, Device, Kind, Tensor};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImaginationConfig {
    /// K: imagined rollouts per posterior start state (the paper's TrajNum).
    pub traj_num: i64,
    /// H: imagination horizon.
    pub horizon: i64,
    pub gamma: f64,
    pub lambda: f64,
    /// 1 (Dreamer) or 2 (LVM: target = min of the two critics' λ-returns).
    pub n_critics: usize,
    pub actor: ActorConfig,
    pub critic_units: i64,
    pub critic_layers: usize,
    pub critic_act: Activation,
    pub actor_lr: f64,
    pub critic_lr: f64,
    pub adam_eps: f64,
    pub grad_clip: f64,
    /// σ of the Gaussian noise added to actions when exploring (fixed, not learned).
    pub expl_noise: f64,
    /// Trajectories imagined at once; larger batches are split and their gradients
    /// accumulated (bounds memory: LVM's 50 × 50 × K=4 starts would need ~5 GiB at once).
    pub max_rollouts: i64,
}

/// An imagined batch of trajectories.
pub struct Rollout {
    /// [H + 1, N·K, feat]: the start states (each repeated K times, consecutively) then the
    /// H imagined states.
    pub feats: Tensor,
    /// Mean policy entropy over the rollout, for stochastic actors.
    pub entropy: Option<f64>,
    /// Mean squared pre-tanh output (or mean) over the rollout, when the actor's penalty is on.
    pub preact_sq: Option<Tensor>,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct ImagMetrics {
    pub actor_loss: f64,
    /// One per critic.
    pub critic_losses: Vec<f64>,
    /// Mean of the (min) λ-return target.
    pub value_mean: f64,
    pub entropy: Option<f64>,
}

pub struct ImaginationLearner {
    pub cfg: ImaginationConfig,
    pub actor_vs: nn::VarStore,
    pub critic_vs: nn::VarStore,
    pub actor: Actor,
    critics: Vec<Mlp>,
    pub actor_opt: Adam,
    pub critic_opt: Adam,
}

impl ImaginationLearner {
    pub fn new(
        cfg: &ImaginationConfig,
        feat: i64,
        action_dim: i64,
        device: Device,
        rng: &mut TorchRng,
    ) -> ImaginationLearner {
        let actor_vs = nn::VarStore::new(device);
        let critic_vs = nn::VarStore::new(device);
        let (actor, critics) = rng.with_seeded(|| {
            let actor = Actor::new(&(actor_vs.root() / "actor"), &cfg.actor, feat, action_dim);
            let critics = (0..cfg.n_critics)
                .map(|i| {
                    Mlp::new(
                        &(critic_vs.root() / format!("critic{i}")),
                        feat,
                        cfg.critic_units,
                        cfg.critic_layers,
                        1,
                        cfg.critic_act,
                    )
                })
                .collect();
            (actor, critics)
        });
        let actor_opt =
            Adam::new(&actor_vs, cfg.actor_lr, cfg.adam_eps, Some(cfg.grad_clip)).named("actor");
        let critic_opt = Adam::new(&critic_vs, cfg.critic_lr, cfg.adam_eps, Some(cfg.grad_clip))
            .named("critics");
        ImaginationLearner {
            cfg: cfg.clone(),
            actor_vs,
            critic_vs,
            actor,
            critics,
            actor_opt,
            critic_opt,
        }
    }

    /// Rolls the prior H steps from every start state, K times each. `start`: [N, ·].
    pub fn imagine(&self, wm: &WorldModel, start: &LatentState, rng: &mut TorchRng) -> Rollout {
        let mut state = start.detach().repeat_each(self.cfg.traj_num);
        let mut feats = vec![state.feat()];
        let mut entropies = Vec::new();
        let mut preacts = Vec::new();
        for _ in 0..self.cfg.horizon {
            let last = &feats[feats.len() - 1];
            let input = if self.cfg.actor.stop_gradient_input {
                last.detach()
            } else {
                last.shallow_clone()
            };
            let policy = self.actor.imagine(&input, rng);
            if let Some(e) = policy.entropy {
                entropies.push(e.mean(Kind::Float).double_value(&[]));
            }
            if self.cfg.actor.preact_penalty > 0.0 {
                preacts.push(policy.preact.square().mean(Kind::Float));
            }
            state = wm.imagine_step(&state, &policy.action, rng);
            feats.push(state.feat());
        }
        let entropy =
            (!entropies.is_empty()).then(|| entropies.iter().sum::<f64>() / entropies.len() as f64);
        Rollout {
            feats: Tensor::stack(&feats, 0),
            entropy,
            preact_sq: (!preacts.is_empty()).then(|| Tensor::stack(&preacts, 0).mean(Kind::Float)),
        }
    }

    /// Critic i's value of states [M, feat] -> [M].
    pub fn value(&self, i: usize, feat: &Tensor) -> Tensor {
        self.critics[i].forward(feat).squeeze_dim(-1)
    }

    /// The actor's loss on a rollout, and the detached target and weights for the critics.
    /// Returns (actor loss, target [H, N], weights [H, N]).
    pub fn actor_loss(&self, wm: &WorldModel, rollout: &Rollout) -> (Tensor, Tensor, Tensor) {
        let size = rollout.feats.size();
        let (h, n, f) = (self.cfg.horizon, size[1], size[2]);
        let next = rollout.feats.narrow(0, 1, h).reshape([h * n, f]);
        // r_t and d_t of the step s_t -> s_{t+1}, predicted at s_{t+1}.
        let reward = wm.reward(&next).view([h, n]);
        let discount = wm.discount(&next, self.cfg.gamma).view([h, n]);
        let returns: Vec<Tensor> = (0..self.critics.len())
            .map(|i| {
                let v = self.value(i, &next).view([h, n]);
                lambda_return(&reward, &v, &discount, &v.get(h - 1), self.cfg.lambda)
            })
            .collect();
        let target = min_target(&returns);
        // Weight of step t: probability of still being in the episode, Π_{k<t} d_k (Dreamer v1).
        let ones = Tensor::ones([1, n], (Kind::Float, rollout.feats.device()));
        let weights = Tensor::cat(&[ones, discount.narrow(0, 0, h - 1)], 0)
            .cumprod(0, Kind::Float)
            .detach();
        let mut loss = -(&weights * &target).mean(Kind::Float);
        if let Some(sq) = &rollout.preact_sq {
            loss += sq * self.cfg.actor.preact_penalty;
        }
        (loss, target.detach(), weights)
    }

    /// One imagination update: actor step through the frozen model and critics, then every
    /// critic regressed to the shared target. The starts are processed in chunks of at most
    /// `max_rollouts` trajectories with gradients accumulated, then one optimiser step each:
    /// the same update as one big batch, with peak memory bounded by the chunk size.
    /// A non-finite loss or gradient is an error naming `actor` or `critic{i}`, before any
    /// optimiser step of this update.
    pub fn update(
        &mut self,
        wm: &mut WorldModel,
        start: &LatentState,
        rng: &mut TorchRng,
        poison: &Poison,
    ) -> Result<ImagMetrics> {
        self.actor_opt.zero_grad();
        self.critic_opt.zero_grad();
        let mut m = ImagMetrics {
            critic_losses: vec![0.0; self.critics.len()],
            ..Default::default()
        };
        let mut entropy = Vec::new();
        for (chunk, share) in self.chunks(start) {
            let (rollout, actor_loss, target, weights) =
                self.actor_backward(wm, &chunk, share, rng, poison)?;
            let h = self.cfg.horizon;
            let size = rollout.feats.size();
            let states = rollout
                .feats
                .narrow(0, 0, h)
                .detach()
                .reshape([h * size[1], size[2]]);
            for i in 0..self.critics.len() {
                let v = self.value(i, &states).view([h, size[1]]);
                let loss = (&weights * (v - &target).square() * 0.5).mean(Kind::Float);
                let name = format!("critic{}", i + 1);
                let loss = poison.apply(&name, loss);
                check_loss(&name, &loss)?;
                (&loss * share).backward();
                m.critic_losses[i] += loss.double_value(&[]) * share;
            }
            lap("critics");
            m.actor_loss += actor_loss * share;
            m.value_mean += target.mean(Kind::Float).double_value(&[]) * share;
            entropy.extend(rollout.entropy.map(|e| e * share));
        }
        // Both checked before either steps: a bad critic gradient leaves the actor as it was.
        for opt in [&self.actor_opt, &self.critic_opt] {
            if !opt.grad_norm().is_finite() {
                return Err(opt.nonfinite_gradient());
            }
        }
        self.actor_opt.step_with_grads()?;
        self.critic_opt.step_with_grads()?;
        m.entropy = (!entropy.is_empty()).then(|| entropy.iter().sum());
        Ok(m)
    }

    /// The actor's half of [`Self::update`] alone (no critic fit): the workload of the
    /// PyTorch reference script's imagination step, for `bench perf train`. Returns the
    /// actor loss.
    pub fn actor_update(
        &mut self,
        wm: &mut WorldModel,
        start: &LatentState,
        rng: &mut TorchRng,
    ) -> Result<f64> {
        self.actor_opt.zero_grad();
        let mut total = 0.0;
        for (chunk, share) in self.chunks(start) {
            let (_, loss, _, _) =
                self.actor_backward(wm, &chunk, share, rng, &Poison::default())?;
            total += loss * share;
        }
        if !self.actor_opt.grad_norm().is_finite() {
            return Err(self.actor_opt.nonfinite_gradient());
        }
        self.actor_opt.step_with_grads()?;
        Ok(total)
    }

    /// The start states in chunks of at most `max_rollouts` trajectories, each with its share
    /// of the batch mean.
    fn chunks(&self, start: &LatentState) -> Vec<(LatentState, f64)> {
        let n_starts = start.deter.size()[0];
        let per_chunk = (self.cfg.max_rollouts / self.cfg.traj_num).max(1);
        let mut out = Vec::new();
        let mut first = 0;
        while first < n_starts {
            let len = per_chunk.min(n_starts - first);
            let chunk = LatentState {
                deter: start.deter.narrow(0, first, len),
                stoch: start.stoch.narrow(0, first, len),
            };
            out.push((chunk, len as f64 / n_starts as f64));
            first += len;
        }
        out
    }

    /// Imagines from `chunk` and back-propagates its share of the actor loss into the
    /// actor's gradients. Returns the rollout, the actor loss, and the detached critic
    /// target and weights.
    fn actor_backward(
        &mut self,
        wm: &mut WorldModel,
        chunk: &LatentState,
        share: f64,
        rng: &mut TorchRng,
        poison: &Poison,
    ) -> Result<(Rollout, f64, Tensor, Tensor)> {
        // Frozen: gradients reach the actor through the model and critics, but the model's
        // and critics' weights get none (and their weight gradients are not even computed).
        wm.vs.freeze();
        self.critic_vs.freeze();
        let rollout = self.imagine(wm, chunk, rng);
        lap("rollout");
        let (actor_loss, target, weights) = self.actor_loss(wm, &rollout);
        lap("returns");
        let actor_loss = poison.apply("actor", actor_loss);
        let checked = check_loss("actor", &actor_loss);
        if checked.is_ok() {
            (&actor_loss * share).backward();
        }
        lap("actor backward");
        wm.vs.unfreeze();
        self.critic_vs.unfreeze();
        checked?;
        let loss = actor_loss.double_value(&[]);
        Ok((rollout, loss, target, weights))
    }

    /// FLOPs of one update for `starts` start states by part, as `update` marks its parts,
    /// forward and backward. The rollout and the returns run forward once and backward once:
    /// the model and the critics are frozen and the actor reads its input through a
    /// stop-gradient, so each network computes either input gradients or weight gradients,
    /// never both (counting 3× had the update above the machine's fp32 peak). The critic fit
    /// computes both (forward × 3, one input layer's gradients high).
    pub fn update_flops_by_part(&self, wm: &WorldModel, starts: i64) -> PartFlops {
        let n = (starts * self.cfg.traj_num * self.cfg.horizon) as f64;
        let critics = self.critics.first().map_or(0.0, Mlp::flops) * self.critics.len() as f64;
        let rollout = n * (self.actor.flops() + wm.prior_step_flops());
        let returns = n * (wm.heads_flops() + critics);
        vec![
            ("rollout", rollout),
            ("returns", returns),
            ("actor backward", rollout + returns),
            ("critics", 3.0 * n * critics),
        ]
    }
}
