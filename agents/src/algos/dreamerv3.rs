//! DreamerV3 (Hafner et al. 2023/2025; danijar/dreamerv3): an RSSM with categorical latents
//! (1 % uniform mix, straight-through samples), LayerNorm + SiLU layers, symlog vector inputs
//! and targets, two-hot symexp-bin reward and value heads, a continuation head, KL balancing
//! with free bits, and an actor-critic in imagination whose returns are normalised by their
//! 5th-95th percentile range. Settings and their sources: `docs/dreamerv3.md`.
//!
//! Sequences follow the replay's convention: `actions[t]` led to observation t, `rewards[t]`
//! was received on arriving at it, `terminals[t]` says observation t ended the episode.

use crate::agent::{Agent, Metrics};
use crate::algorithm::Algorithm;
use crate::ranges::{above, at_least, within, Setting};
use crate::checkpoint::SavedConfig;
use crate::error::{AgentError, Result};
use crate::guard::check_loss;
use crate::nets::{ConvDecoder, ConvEncoder};
use crate::optim::Adam;
use crate::part_clock::lap;
use crate::returns::lambda_return;
use crate::rng::TorchRng;
use crate::rssm::WmBatch;
use crate::shared::{Shared, TrainConfig};
use crate::shell::{acting_parts, ActInput, AgentShell, Ctx, Init, Learner, Steps};
use crate::spec::{ActionSpec, Mode, ObsSpec};
use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::{Device, Kind, Tensor};

/// DreamerV3's sections: one table, `[dreamerv3]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DreamerV3 {
    pub dreamerv3: V3Config,
}

/// Every setting of the algorithm; `docs/dreamerv3.md` gives each one's source.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct V3Config {
    /// GRU state size.
    pub deter: i64,
    /// Width of the layers around the GRU (`rssm.units`).
    pub hidden: i64,
    /// Categorical latents, each over `classes` values.
    pub stoch: i64,
    pub classes: i64,
    /// Share of the uniform distribution mixed into every categorical (latents, not actions).
    pub unimix: f64,
    /// CNN depth multiplier (this project's conv encoder and decoder).
    pub depth: i64,
    /// Width and hidden layers of every MLP: state encoder and decoder, heads, actor, critic.
    pub units: i64,
    pub layers: usize,
    /// Two-hot bins, spaced evenly in symlog space over [-20, 20].
    pub bins: i64,
    /// Free bits: each step's KL below this many nats is not penalised.
    pub free_nats: f64,
    pub dyn_scale: f64,
    pub rep_scale: f64,
    /// Imagination horizon H.
    pub horizon: i64,
    /// Discount γ (DreamerV3's `1 - 1/horizon` with its horizon 333).
    pub gamma: f64,
    pub lambda: f64,
    /// Entropy bonus of the actor.
    pub actent: f64,
    /// Actor std = (max − min)·sigmoid(x + 2) + min.
    pub actor_min_std: f64,
    pub actor_max_std: f64,
    /// Weight of the mean squared pre-tanh actor mean (the project's shared stabiliser; 0 in
    /// `paper`).
    pub preact_penalty: f64,
    /// Return normalisation: EMA of the batch's percentiles, scale floored at `retnorm_limit`.
    pub retnorm_decay: f64,
    pub retnorm_limit: f64,
    pub retnorm_low: f64,
    pub retnorm_high: f64,
    /// The slow critic follows the critic by this fraction after every critic step.
    pub slow_fraction: f64,
    /// Weight of the pull of the critic towards the slow critic's prediction.
    pub slowreg: f64,
    /// Weight of the critic's loss on replayed (posterior) states.
    pub repval_scale: f64,
    pub model_lr: f64,
    pub model_eps: f64,
    pub model_clip: f64,
    pub actor_lr: f64,
    pub critic_lr: f64,
    pub ac_eps: f64,
    pub ac_clip: f64,
}

impl V3Config {
    /// danijar/dreamerv3 at 84ecf19 (2023-02-22), `configs.yaml` defaults with its `small`
    /// model; the replay-value loss from the current code (f8817c4).
    pub fn paper() -> V3Config {
        V3Config {
            deter: 512,
            hidden: 512,
            stoch: 32,
            classes: 32,
            unimix: 0.01,
            depth: 32,
            units: 512,
            layers: 2,
            bins: 255,
            free_nats: 1.0,
            dyn_scale: 0.5,
            rep_scale: 0.1,
            horizon: 15,
            gamma: 1.0 - 1.0 / 333.0,
            lambda: 0.95,
            actent: 3e-4,
            actor_min_std: 0.1,
            actor_max_std: 1.0,
            preact_penalty: 0.0,
            retnorm_decay: 0.99,
            retnorm_limit: 1.0,
            retnorm_low: 0.05,
            retnorm_high: 0.95,
            slow_fraction: 0.02,
            slowreg: 1.0,
            repval_scale: 0.3,
            model_lr: 1e-4,
            model_eps: 1e-8,
            model_clip: 1000.0,
            actor_lr: 3e-5,
            critic_lr: 3e-5,
            ac_eps: 1e-5,
            ac_clip: 100.0,
        }
    }

    /// Every numeric setting's range (checked by `crate::ranges`, printed by `config show`).
    pub const RANGES: &'static [Setting] = &[
        at_least("deter", 1.0),
        at_least("hidden", 1.0),
        at_least("stoch", 1.0),
        at_least("classes", 2.0),
        within("unimix", 0.0, 0.999),
        at_least("depth", 1.0),
        at_least("units", 1.0),
        at_least("layers", 1.0),
        at_least("bins", 2.0),
        at_least("free_nats", 0.0),
        at_least("dyn_scale", 0.0),
        at_least("rep_scale", 0.0),
        at_least("horizon", 1.0),
        within("gamma", 0.0, 1.0),
        within("lambda", 0.0, 1.0),
        at_least("actent", 0.0),
        above("actor_min_std", 0.0),
        above("actor_max_std", 0.0),
        at_least("preact_penalty", 0.0),
        within("retnorm_decay", 0.0, 1.0),
        above("retnorm_limit", 0.0),
        within("retnorm_low", 0.0, 1.0),
        within("retnorm_high", 0.0, 1.0),
        within("slow_fraction", 0.0, 1.0),
        at_least("slowreg", 0.0),
        at_least("repval_scale", 0.0),
        above("model_lr", 0.0),
        above("model_eps", 0.0),
        above("model_clip", 0.0),
        above("actor_lr", 0.0),
        above("critic_lr", 0.0),
        above("ac_eps", 0.0),
        above("ac_clip", 0.0),
    ];

    /// What the ranges cannot say: settings that bound each other.
    fn validate(&self) -> Result<()> {
        let bad = |f: &str, why: &str| Err(AgentError::Config(format!("`dreamerv3.{f}` {why}")));
        if self.retnorm_low >= self.retnorm_high {
            return bad("retnorm_low/high", "must satisfy low < high");
        }
        if self.actor_min_std >= self.actor_max_std {
            return bad("actor_min_std/max_std", "must satisfy min < max");
        }
        Ok(())
    }
}

impl Algorithm for DreamerV3 {
    fn ranges(&self) -> Vec<crate::ranges::Section> {
        vec![("dreamerv3", V3Config::RANGES)]
    }

    fn paper() -> DreamerV3 {
        DreamerV3 {
            dreamerv3: V3Config::paper(),
        }
    }

    /// Dreamer's, so that runs of the same preset replay the same data at the same rate.
    fn paper_schedule(&self) -> TrainConfig {
        dreamer_sections().paper_schedule()
    }

    fn shrink_cpu(&mut self, train: &mut TrainConfig) {
        dreamer_sections().shrink_cpu(train);
        // Sized so that one update costs about what LVM's `cpu` update costs
        // (docs/dreamerv3.md, "The cpu preset").
        self.dreamerv3 = V3Config {
            deter: 128,
            hidden: 128,
            stoch: 16,
            classes: 16,
            depth: 16,
            units: 128,
            // The comparison's shared settings (results/reference/README.md).
            gamma: 0.99,
            preact_penalty: 0.1,
            ..self.dreamerv3.clone()
        };
    }

    fn shrink_smoke(&mut self, _train: &mut TrainConfig) {
        self.dreamerv3 = V3Config {
            deter: 32,
            hidden: 32,
            stoch: 4,
            classes: 4,
            depth: 4,
            units: 32,
            bins: 31,
            horizon: 5,
            ..self.dreamerv3.clone()
        };
    }

    fn validate(&self, _train: &TrainConfig) -> Result<()> {
        self.dreamerv3.validate()
    }

    fn build(
        &self,
        shared: &Shared,
        record: Box<dyn SavedConfig>,
        obs: &ObsSpec,
        action: &ActionSpec,
    ) -> Result<Box<dyn Agent>> {
        let agent: DreamerV3Agent = AgentShell::new(&self.dreamerv3, shared, record, obs, action)?;
        Ok(Box::new(agent))
    }
}

/// Dreamer's paper sections, whose schedule DreamerV3 shares.
fn dreamer_sections() -> super::dreamer::Dreamer {
    <super::dreamer::Dreamer as Algorithm>::paper()
}

pub type DreamerV3Agent = AgentShell<DreamerV3Learner>;

// ---------------------------------------------------------------------------------------
// Transforms and distributions.

/// sign(x)·ln(1 + |x|).
pub fn symlog(x: &Tensor) -> Tensor {
    x.sign() * x.abs().log1p()
}

/// The inverse of [`symlog`]: sign(x)·(e^|x| − 1).
pub fn symexp(x: &Tensor) -> Tensor {
    x.sign() * x.abs().expm1()
}

/// Scalar regression onto `bins` evenly spaced values in symlog space: the target is split
/// between its two neighbouring bins (two-hot), the prediction is the symexp of the softmax
/// mean of the bins.
pub struct TwoHot {
    bins: Tensor,
}

impl TwoHot {
    pub fn new(n: i64, device: Device) -> TwoHot {
        TwoHot {
            bins: Tensor::linspace(-20.0, 20.0, n, (Kind::Float, device)),
        }
    }

    /// Targets [N] -> two-hot weights [N, bins]; values beyond the outer bins go to them.
    pub fn encode(&self, y: &Tensor) -> Tensor {
        let n = self.bins.size()[0];
        let x = symlog(&y.to_kind(Kind::Float)).unsqueeze(-1);
        let below = (self.bins.le_tensor(&x).sum_dim_intlist(-1, false, Kind::Int64) - 1)
            .clamp(0, n - 1);
        let above = (self.bins.gt_tensor(&x).sum_dim_intlist(-1, false, Kind::Int64).neg() + n)
            .clamp(0, n - 1);
        let x = x.squeeze_dim(-1);
        let equal = below.eq_tensor(&above);
        let one = Tensor::ones_like(&x);
        let to_below = (self.bins.take(&below) - &x).abs().where_self(&equal.logical_not(), &one);
        let to_above = (self.bins.take(&above) - &x).abs().where_self(&equal.logical_not(), &one);
        let total = &to_below + &to_above;
        let hot = |i: &Tensor| i.one_hot(n).to_kind(Kind::Float);
        hot(&below) * (to_above / &total).unsqueeze(-1) + hot(&above) * (to_below / total).unsqueeze(-1)
    }

    /// Logits [N, bins] -> predicted values [N].
    pub fn decode(&self, logits: &Tensor) -> Tensor {
        let probs = logits.to_kind(Kind::Float).softmax(-1, Kind::Float);
        symexp(&(probs * &self.bins).sum_dim_intlist(-1, false, Kind::Float))
    }

    /// −log p(target) under the two-hot likelihood: logits [N, bins], targets [N] -> [N].
    pub fn loss(&self, logits: &Tensor, target: &Tensor) -> Tensor {
        let logp = logits.to_kind(Kind::Float).log_softmax(-1, Kind::Float);
        -(self.encode(&target.detach()) * logp).sum_dim_intlist(-1, false, Kind::Float)
    }
}

/// Categorical probabilities with a share `unimix` of the uniform mixed in:
/// logits [..., C] -> probs [..., C].
pub fn unimix_probs(logits: &Tensor, unimix: f64) -> Tensor {
    let classes = logits.size()[logits.dim() - 1] as f64;
    logits.to_kind(Kind::Float).softmax(-1, Kind::Float) * (1.0 - unimix) + unimix / classes
}

/// A one-hot sample of every categorical (Gumbel-max on the stream's uniform draws), with the
/// straight-through gradient of its probabilities: probs [N, S, C] -> [N, S, C].
fn sample_straight_through(probs: &Tensor, rng: &mut TorchRng) -> Tensor {
    let size = probs.size();
    let u = rng.with_seeded(|| Tensor::rand(size.as_slice(), (Kind::Float, probs.device())));
    let gumbel = -(-u.clamp(1e-12, 1.0 - 1e-7).log()).log();
    let pick = (probs.log() + gumbel).argmax(-1, false);
    let hot = pick.one_hot(size[2]).to_kind(Kind::Float);
    hot + probs - probs.detach()
}

/// KL(q ‖ p) of factorised categoricals, summed over the latents: [N, S, C] -> [N].
fn categorical_kl(q: &Tensor, p: &Tensor) -> Tensor {
    (q * (q.log() - p.log())).sum_dim_intlist([1, 2].as_slice(), false, Kind::Float)
}

/// The step's KL floored at `free` nats: no gradient while below it (free bits).
pub fn free_bits(kl: &Tensor, free: f64) -> Tensor {
    kl.clamp_min(free)
}

/// The return normaliser: an EMA of the returns' low and high percentiles; the scale is their
/// distance, floored at `limit`. The EMAs live in the actor's store (they scale its
/// advantages), so checkpoints keep them; an update's new values are written only once its
/// actor step went through.
pub struct ReturnNorm {
    low: Tensor,
    high: Tensor,
    decay: f64,
    limit: f64,
    quantiles: (f64, f64),
}

impl ReturnNorm {
    fn new(p: &nn::Path, c: &V3Config) -> ReturnNorm {
        ReturnNorm {
            low: p.zeros_no_train("low", &[]),
            high: p.zeros_no_train("high", &[]),
            decay: c.retnorm_decay,
            limit: c.retnorm_limit,
            quantiles: (c.retnorm_low, c.retnorm_high),
        }
    }

    /// The EMAs with `returns`' percentiles folded in: (low, high).
    pub fn next(&self, returns: &Tensor) -> (f64, f64) {
        let _guard = tch::no_grad_guard();
        let flat = returns.detach().to_kind(Kind::Float).flatten(0, -1);
        let mix = |ema: &Tensor, q: f64| {
            let value = flat.quantile_scalar(q, None, false, "linear").double_value(&[]);
            ema.double_value(&[]) * self.decay + value * (1.0 - self.decay)
        };
        (mix(&self.low, self.quantiles.0), mix(&self.high, self.quantiles.1))
    }

    /// The scale to divide returns by, for EMAs (low, high).
    pub fn scale(&self, (low, high): (f64, f64)) -> f64 {
        (high - low).max(self.limit)
    }

    pub fn commit(&mut self, (low, high): (f64, f64)) {
        let _guard = tch::no_grad_guard();
        let _ = self.low.fill_(low);
        let _ = self.high.fill_(high);
    }

    /// Folds `returns` in at once; returns the new scale.
    pub fn update(&mut self, returns: &Tensor) -> f64 {
        let next = self.next(returns);
        self.commit(next);
        self.scale(next)
    }
}

// ---------------------------------------------------------------------------------------
// Networks.

/// Variance-scaling normal initialisation over the average of fan-in and fan-out (DreamerV3's
/// `winit: normal, fan: avg`); zero biases.
fn linear(p: nn::Path, input: i64, output: i64, bias: bool, zero: bool) -> nn::Linear {
    let stdev = (2.0 / (input + output) as f64).sqrt();
    let ws_init = if zero {
        nn::Init::Const(0.0)
    } else {
        nn::Init::Randn { mean: 0.0, stdev }
    };
    let cfg = nn::LinearConfig {
        ws_init,
        bs_init: bias.then_some(nn::Init::Const(0.0)),
        bias,
    };
    nn::linear(p, input, output, cfg)
}

/// Linear (no bias), LayerNorm, SiLU: DreamerV3's hidden layer.
#[derive(Debug)]
struct NormLayer {
    linear: nn::Linear,
    norm: nn::LayerNorm,
}

impl NormLayer {
    fn new(p: &nn::Path, input: i64, output: i64) -> NormLayer {
        NormLayer {
            linear: linear(p / "linear", input, output, false, false),
            norm: nn::layer_norm(p / "norm", vec![output], Default::default()),
        }
    }

    fn forward(&self, x: &Tensor) -> Tensor {
        self.norm.forward(&self.linear.forward(x)).silu()
    }
}

/// `layers` [`NormLayer`]s of `units`, then a linear output (zero-initialised for the
/// two-hot heads, whose first predictions are then 0).
#[derive(Debug)]
struct NormMlp {
    hidden: Vec<NormLayer>,
    out: nn::Linear,
}

impl NormMlp {
    fn new(p: &nn::Path, input: i64, c: &V3Config, output: i64, zero_out: bool) -> NormMlp {
        let mut d = input;
        let hidden = (0..c.layers)
            .map(|i| {
                let l = NormLayer::new(&(p / format!("h{i}")), d, c.units);
                d = c.units;
                l
            })
            .collect();
        NormMlp {
            hidden,
            out: linear(p / "out", d, output, true, zero_out),
        }
    }

    fn forward(&self, x: &Tensor) -> Tensor {
        let h = self.hidden.iter().fold(x.shallow_clone(), |h, l| l.forward(&h));
        self.out.forward(&h)
    }
}

/// DreamerV3's GRU: one linear map of [x, h] with LayerNorm, an update gate biased towards
/// keeping the state (sigmoid(u − 1)) and the reset gate applied to the candidate.
#[derive(Debug)]
struct NormGru {
    layer: nn::Linear,
    norm: nn::LayerNorm,
}

impl NormGru {
    fn new(p: &nn::Path, input: i64, deter: i64) -> NormGru {
        NormGru {
            layer: linear(p / "linear", input + deter, 3 * deter, false, false),
            norm: nn::layer_norm(p / "norm", vec![3 * deter], Default::default()),
        }
    }

    fn forward(&self, x: &Tensor, h: &Tensor) -> Tensor {
        let parts = self
            .norm
            .forward(&self.layer.forward(&Tensor::cat(&[h, x], -1)))
            .chunk(3, -1);
        let reset = parts[0].sigmoid();
        let cand = (reset * &parts[1]).tanh();
        let update = (&parts[2] - 1.0).sigmoid();
        &update * cand + (1.0 - update) * h
    }
}

/// The model state: h [N, deter] and the flattened one-hot (or probability) latents
/// [N, stoch·classes].
#[derive(Debug)]
pub struct V3State {
    pub deter: Tensor,
    pub stoch: Tensor,
}

impl V3State {
    pub fn feat(&self) -> Tensor {
        Tensor::cat(&[&self.deter, &self.stoch], -1)
    }

    fn detach(&self) -> V3State {
        V3State {
            deter: self.deter.detach(),
            stoch: self.stoch.detach(),
        }
    }

    /// This state where `keep` [N, 1] is 1, `other` where it is 0.
    fn or_where_not(&self, keep: &Tensor, other: &V3State) -> V3State {
        let mix = |a: &Tensor, b: &Tensor| a * keep + b * (1.0 - keep);
        V3State {
            deter: mix(&self.deter, &other.deter),
            stoch: mix(&self.stoch, &other.stoch),
        }
    }
}

/// Observation encoder and decoder: this project's conv pair for images, LayerNorm MLPs for
/// (symlog) state vectors.
enum Codec {
    Camera(ConvEncoder, ConvDecoder),
    State(NormMlp, NormMlp),
}

/// The world model: encoder, RSSM, decoder, reward and continuation heads.
pub struct V3WorldModel {
    cfg: V3Config,
    pub vs: nn::VarStore,
    codec: Codec,
    img_in: NormLayer,
    gru: NormGru,
    img_out: NormLayer,
    img_logits: nn::Linear,
    obs_out: NormLayer,
    obs_logits: nn::Linear,
    reward: NormMlp,
    cont: NormMlp,
    pub twohot: TwoHot,
    /// The learned initial state's pre-tanh h [deter].
    initial: Tensor,
}

/// What a world-model loss produces besides the scalar.
pub struct V3ModelOut {
    pub loss: Tensor,
    pub recon: f64,
    pub reward: f64,
    pub cont: f64,
    pub kl: f64,
    /// Posterior states of every (b, t), detached, batch-major: [B·T, ·].
    pub posts: V3State,
}

impl V3WorldModel {
    fn new(c: &V3Config, obs: &ObsSpec, action_dim: i64, device: Device) -> V3WorldModel {
        let vs = nn::VarStore::new(device);
        let p = vs.root();
        let flat = c.stoch * c.classes;
        let feat = c.deter + flat;
        let codec = if obs.image.is_empty() {
            let d = obs.state_dim as i64;
            Codec::State(
                NormMlp::new(&(&p / "state_encoder"), d, c, c.units, false),
                NormMlp::new(&(&p / "state_decoder"), feat, c, d, false),
            )
        } else {
            let ch = obs.image.channels as i64;
            Codec::Camera(
                ConvEncoder::new(&(&p / "encoder"), ch, c.depth),
                ConvDecoder::new(&(&p / "decoder"), feat, c.depth, ch),
            )
        };
        let embed = match &codec {
            Codec::Camera(e, _) => e.out_dim,
            Codec::State(..) => c.units,
        };
        V3WorldModel {
            img_in: NormLayer::new(&(&p / "img_in"), flat + action_dim, c.hidden),
            gru: NormGru::new(&(&p / "gru"), c.hidden, c.deter),
            img_out: NormLayer::new(&(&p / "img_out"), c.deter, c.hidden),
            img_logits: linear(&p / "img_logits", c.hidden, flat, true, false),
            obs_out: NormLayer::new(&(&p / "obs_out"), c.deter + embed, c.hidden),
            obs_logits: linear(&p / "obs_logits", c.hidden, flat, true, false),
            reward: NormMlp::new(&(&p / "reward"), feat, c, c.bins, true),
            cont: NormMlp::new(&(&p / "cont"), feat, c, 1, false),
            twohot: TwoHot::new(c.bins, device),
            initial: p.zeros("initial", &[c.deter]),
            cfg: c.clone(),
            codec,
            vs,
        }
    }

    fn input<'a>(&self, image: &'a Tensor, state: &'a Tensor) -> &'a Tensor {
        match self.codec {
            Codec::Camera(..) => image,
            Codec::State(..) => state,
        }
    }

    fn embed(&self, x: &Tensor) -> Tensor {
        match &self.codec {
            Codec::Camera(e, _) => e.forward(x),
            Codec::State(e, _) => e.forward(x),
        }
    }

    fn decode(&self, feat: &Tensor) -> Tensor {
        match &self.codec {
            Codec::Camera(_, d) => d.forward(feat),
            Codec::State(_, d) => d.forward(feat),
        }
    }

    /// Probabilities [N, S, C] from flat logits.
    fn probs(&self, logits: &Tensor) -> Tensor {
        let c = &self.cfg;
        unimix_probs(&logits.view([-1, c.stoch, c.classes]), c.unimix)
    }

    /// h_t from (h, z)_{t−1} and a_{t−1}, and the prior's probabilities [N, S, C]. Actions are
    /// scaled into [−1, 1] first (DreamerV3's `action_clip`).
    fn prior_step(&self, prev: &V3State, action: &Tensor) -> (Tensor, Tensor) {
        let scale = (action.abs().clamp_min(1.0).reciprocal()).detach();
        let x = self.img_in.forward(&Tensor::cat(&[&prev.stoch, &(action * scale)], -1));
        let deter = self.gru.forward(&x, &prev.deter);
        let prior = self.probs(&self.img_logits.forward(&self.img_out.forward(&deter)));
        (deter, prior)
    }

    fn posterior(&self, deter: &Tensor, embed: &Tensor) -> Tensor {
        let x = self.obs_out.forward(&Tensor::cat(&[deter, embed], -1));
        self.probs(&self.obs_logits.forward(&x))
    }

    fn state(deter: Tensor, stoch: &Tensor) -> V3State {
        V3State {
            stoch: stoch.flatten(1, -1),
            deter,
        }
    }

    /// An imagination step: the prior's straight-through sample.
    fn imagine_step(&self, prev: &V3State, action: &Tensor, rng: &mut TorchRng) -> V3State {
        let (deter, prior) = self.prior_step(prev, action);
        Self::state(deter, &sample_straight_through(&prior, rng))
    }

    /// A filtering step when acting: the posterior's sample.
    fn observe_step(&self, prev: &V3State, action: &Tensor, embed: &Tensor, rng: &mut TorchRng) -> V3State {
        let (deter, _) = self.prior_step(prev, action);
        let post = self.posterior(&deter, embed);
        Self::state(deter, &sample_straight_through(&post, rng))
    }

    /// The state every episode starts from, `n` times: h = tanh(learned), z the prior's mode
    /// given h (DreamerV3's `initial: learned`).
    fn initial(&self, n: i64) -> V3State {
        let deter = self.initial.tanh().unsqueeze(0).expand([n, self.cfg.deter], false);
        let prior = self.probs(&self.img_logits.forward(&self.img_out.forward(&deter.detach())));
        let mode = prior.argmax(-1, false).one_hot(self.cfg.classes).to_kind(Kind::Float);
        Self::state(deter, &mode)
    }

    /// Predicted rewards [N] of states [N, feat].
    pub fn reward(&self, feat: &Tensor) -> Tensor {
        self.twohot.decode(&self.reward.forward(feat))
    }

    /// Whether the episode goes on, as the head's mode (0 or 1): [N, feat] -> [N].
    pub fn cont_mode(&self, feat: &Tensor) -> Tensor {
        self.cont.forward(feat).squeeze_dim(-1).gt(0.0).to_kind(Kind::Float)
    }

    /// Filters the batch: posterior states [B, T] flattened, and each step's KL terms
    /// (dynamics, representation) [B·T].
    fn observe(&self, embed: &Tensor, batch: &WmBatch, rng: &mut TorchRng) -> (V3State, Tensor, Tensor) {
        let size = embed.size();
        let (b, t) = (size[0], size[1]);
        let initial = self.initial(b);
        let mut state = self.initial(b);
        let (mut deters, mut stochs, mut dyns, mut reps) = (vec![], vec![], vec![], vec![]);
        for i in 0..t {
            if i > 0 {
                // A new episode inside the sequence starts from the initial state, as at t = 0.
                let keep = batch.is_first.select(1, i).neg().g_add_scalar(1.0).unsqueeze(-1);
                state = state.or_where_not(&keep, &initial);
            }
            let (deter, prior) = self.prior_step(&state, &batch.actions.select(1, i));
            let post = self.posterior(&deter, &embed.select(1, i));
            dyns.push(categorical_kl(&post.detach(), &prior));
            reps.push(categorical_kl(&post, &prior.detach()));
            state = Self::state(deter, &sample_straight_through(&post, rng));
            deters.push(state.deter.shallow_clone());
            stochs.push(state.stoch.shallow_clone());
        }
        let posts = V3State {
            deter: Tensor::stack(&deters, 1).view([b * t, -1]),
            stoch: Tensor::stack(&stochs, 1).view([b * t, -1]),
        };
        let flat = |v: &[Tensor]| Tensor::stack(v, 1).view([b * t]);
        (posts, flat(&dyns), flat(&reps))
    }

    /// The world-model loss: reconstruction (squared error summed over the observation) +
    /// two-hot reward + continuation + dyn·KL(sg(q) ‖ p) + rep·KL(q ‖ sg(p)), free bits on both.
    pub fn loss(&self, batch: &WmBatch, rng: &mut TorchRng) -> V3ModelOut {
        let obs = self.input(&batch.images, &batch.states);
        let size = obs.size();
        let (b, t) = (size[0], size[1]);
        let flat_obs = obs.flatten(0, 1);
        let embed = self.embed(&flat_obs).view([b, t, -1]);
        lap("encoder");
        let (posts, dyn_kl, rep_kl) = self.observe(&embed, batch, rng);
        lap("RSSM steps");
        let feat = posts.feat();
        let recon = (self.decode(&feat) - &flat_obs)
            .square()
            .flatten(1, -1)
            .sum_dim_intlist(-1, false, Kind::Float)
            .mean(Kind::Float);
        lap("decoder");
        let reward = self
            .twohot
            .loss(&self.reward.forward(&feat), &batch.rewards.view([b * t]))
            .mean(Kind::Float);
        let cont_target = 1.0 - batch.terminals.view([b * t]);
        let cont = self.cont.forward(&feat).squeeze_dim(-1).binary_cross_entropy_with_logits::<Tensor>(
            &cont_target,
            None,
            None,
            tch::Reduction::Mean,
        );
        lap("heads");
        let c = &self.cfg;
        let kl = free_bits(&dyn_kl, c.free_nats).mean(Kind::Float) * c.dyn_scale
            + free_bits(&rep_kl, c.free_nats).mean(Kind::Float) * c.rep_scale;
        let loss = &recon + &reward + &cont + kl;
        lap("losses");
        V3ModelOut {
            recon: recon.double_value(&[]),
            reward: reward.double_value(&[]),
            cont: cont.double_value(&[]),
            kl: dyn_kl.mean(Kind::Float).double_value(&[]),
            posts: posts.detach(),
            loss,
        }
    }
}

/// DreamerV3's actor for continuous actions: N(tanh(μ), σ) with σ in [min, max].
pub struct V3Actor {
    net: NormMlp,
    action_dim: i64,
    std_range: (f64, f64),
}

impl V3Actor {
    /// Mean [N, A], std [N, A] and the pre-tanh mean.
    fn dist(&self, feat: &Tensor) -> (Tensor, Tensor, Tensor) {
        let out = self.net.forward(feat).to_kind(Kind::Float);
        let parts = out.split(self.action_dim, -1);
        let (lo, hi) = self.std_range;
        let std = (&parts[1] + 2.0).sigmoid() * (hi - lo) + lo;
        (parts[0].tanh(), std, parts[0].shallow_clone())
    }

    /// Entropy of the Gaussian, summed over the action dims: [N].
    fn entropy(std: &Tensor) -> Tensor {
        (std.log() + 0.5 * (1.0 + (2.0 * std::f64::consts::PI).ln())).sum_dim_intlist(-1, false, Kind::Float)
    }
}

// ---------------------------------------------------------------------------------------
// The learner.

pub struct DreamerV3Learner {
    cfg: V3Config,
    pub wm: V3WorldModel,
    pub actor_vs: nn::VarStore,
    pub actor: V3Actor,
    pub critic_vs: nn::VarStore,
    critic: NormMlp,
    pub slow_vs: nn::VarStore,
    slow_critic: NormMlp,
    pub retnorm: ReturnNorm,
    pub wm_opt: Adam,
    pub actor_opt: Adam,
    pub critic_opt: Adam,
    batch: (usize, usize),
    act_state: Option<(V3State, Tensor)>,
}

/// The parts whose losses and gradients are guarded, as errors name them.
const COMPONENTS: [&str; 3] = ["world_model", "actor", "critic1"];

/// An imagined batch: states [H + 1, N, feat] (the starts first) and what the actor's loss
/// and the critic's need.
pub struct Imagined {
    pub feats: Tensor,
    /// λ-returns [H, N].
    pub returns: Tensor,
    /// Π of γ·cont up to each state, / γ: [H + 1, N] (DreamerV3's weight), detached.
    pub weights: Tensor,
    pub actor_loss: Tensor,
    pub entropy: f64,
    /// The return normaliser's EMAs after this batch, to keep once the actor has stepped.
    pub retnorm: (f64, f64),
}

impl DreamerV3Learner {
    /// Critic value of states [M, feat] -> [M], from the critic or the slow critic.
    fn value(&self, feat: &Tensor, slow: bool) -> Tensor {
        let net = if slow { &self.slow_critic } else { &self.critic };
        self.wm.twohot.decode(&net.forward(feat))
    }

    /// The critic's two-hot loss towards `target`, plus the pull towards the slow critic:
    /// states [M, feat], targets [M] -> [M].
    fn critic_loss(&self, feat: &Tensor, target: &Tensor) -> Tensor {
        let logits = self.critic.forward(feat);
        let slow = self.value(feat, true).detach();
        self.wm.twohot.loss(&logits, target) + self.wm.twohot.loss(&logits, &slow) * self.cfg.slowreg
    }

    /// Rolls the prior H steps from `start` under the actor (its input through a
    /// stop-gradient) and builds the actor's loss: −(normalised advantage) − actent·entropy,
    /// weighted, with gradients through the dynamics (DreamerV3's `backprop` estimator for
    /// continuous actions). `terminal` [N]: whether each start state ended its episode.
    pub fn imagine(&mut self, start: &V3State, terminal: &Tensor, rng: &mut TorchRng) -> Imagined {
        let c = self.cfg.clone();
        let mut state = start.detach();
        let (mut feats, mut ents, mut preacts) = (vec![state.feat()], vec![], vec![]);
        for _ in 0..c.horizon {
            let (mean, std, pre) = self.actor.dist(&feats[feats.len() - 1].detach());
            let noise = rng.randn(&mean.size(), mean.device());
            let action = &mean + &std * noise;
            ents.push(V3Actor::entropy(&std));
            preacts.push(pre.square().mean(Kind::Float));
            state = self.wm.imagine_step(&state, &action, rng);
            feats.push(state.feat());
        }
        let feats = Tensor::stack(&feats, 0);
        lap("rollout");
        let (h, n) = (c.horizon, feats.size()[1]);
        let flat = feats.flatten(0, 1);
        let cont = self.wm.cont_mode(&flat).view([h + 1, n]);
        let first: Tensor = 1.0 - terminal;
        let cont = Tensor::cat(&[first.unsqueeze(0), cont.narrow(0, 1, h)], 0);
        let weights = ((&cont * c.gamma).cumprod(0, Kind::Float) / c.gamma).detach();
        let next = feats.narrow(0, 1, h).flatten(0, 1);
        let reward = self.wm.reward(&next).view([h, n]);
        let value = self.value(&flat, false).view([h + 1, n]);
        let discount = cont.narrow(0, 1, h) * c.gamma;
        let returns = lambda_return(&reward, &value.narrow(0, 1, h), &discount, &value.get(h), c.lambda);
        let retnorm = self.retnorm.next(&returns);
        let advantage = (&returns - value.narrow(0, 0, h).detach()) / self.retnorm.scale(retnorm);
        let entropy = Tensor::stack(&ents, 0);
        let step = -advantage - &entropy * c.actent;
        let mut actor_loss = (weights.narrow(0, 0, h) * step).mean(Kind::Float);
        if c.preact_penalty > 0.0 {
            actor_loss += Tensor::stack(&preacts, 0).mean(Kind::Float) * c.preact_penalty;
        }
        lap("returns");
        Imagined {
            feats: feats.detach(),
            returns: returns.detach(),
            weights,
            entropy: entropy.mean(Kind::Float).double_value(&[]),
            actor_loss,
            retnorm,
        }
    }

    /// The critic's loss: on imagined states towards their λ-returns, and on the replayed
    /// posterior states towards returns along the replayed sequence (bootstrapped with the
    /// imagined ones), each with the slow-critic pull.
    fn critic_total(&self, imag: &Imagined, posts: &V3State, batch: &WmBatch) -> Tensor {
        let h = self.cfg.horizon;
        let n = imag.feats.size()[1];
        let states = imag.feats.narrow(0, 0, h).flatten(0, 1);
        let imagined = self.critic_loss(&states, &imag.returns.flatten(0, 1)).view([h, n]);
        let imagined = (imagined * imag.weights.narrow(0, 0, h)).mean(Kind::Float);
        let size = batch.rewards.size();
        let (b, t) = (size[0], size[1]);
        let boot = imag.returns.get(0).view([b, t]);
        let (targets, weights) = replay_returns(batch, &boot, self.cfg.gamma, self.cfg.lambda);
        let replay = self.critic_loss(&posts.feat(), &targets.flatten(0, 1)).view([b, t]);
        let replay = (replay * weights).mean(Kind::Float);
        imagined + replay * self.cfg.repval_scale
    }

    /// One actor step and one critic step from the batch's posterior states.
    fn behaviour_step(&mut self, posts: &V3State, batch: &WmBatch, ctx: &mut Ctx) -> Result<Metrics> {
        let _precision = ctx.autocast();
        self.wm.vs.freeze();
        self.critic_vs.freeze();
        let terminal = batch.terminals.flatten(0, 1);
        let imag = self.imagine(posts, &terminal, ctx.rng);
        let actor_loss = ctx.poison.apply("actor", imag.actor_loss.shallow_clone());
        let checked = self.actor_opt.backward_step(&actor_loss);
        lap("actor backward");
        self.wm.vs.unfreeze();
        self.critic_vs.unfreeze();
        checked?;
        self.retnorm.commit(imag.retnorm);
        let critic_loss = ctx.poison.apply("critic1", self.critic_total(&imag, posts, batch));
        check_loss("critic1", &critic_loss)?;
        self.critic_opt.backward_step(&critic_loss)?;
        self.update_slow_critic();
        lap("critics");
        Ok(Metrics {
            loss_actor: Some(actor_loss.double_value(&[])),
            loss_critic1: Some(critic_loss.double_value(&[])),
            value_mean: Some(imag.returns.mean(Kind::Float).double_value(&[])),
            entropy: Some(imag.entropy),
            ..Default::default()
        })
    }

    /// slow ← (1 − f)·slow + f·critic after each critic step; the first step copies.
    fn update_slow_critic(&mut self) {
        let _guard = tch::no_grad_guard();
        let mix = if self.critic_opt.step <= 1 { 1.0 } else { self.cfg.slow_fraction };
        let src = self.critic_vs.variables();
        for (name, mut dst) in self.slow_vs.variables() {
            let s = &src[&name];
            let mixed = &dst * (1.0 - mix) + s * mix;
            dst.copy_(&mixed);
        }
    }

    fn model_step(&mut self, batch: &WmBatch, ctx: &mut Ctx) -> Result<V3ModelOut> {
        let _precision = ctx.autocast();
        let mut out = self.wm.loss(batch, ctx.rng);
        out.loss = ctx.poison.apply("world_model", out.loss);
        self.wm_opt.backward_step(&out.loss)?;
        Ok(out)
    }

    fn model_metrics(out: &V3ModelOut) -> Metrics {
        Metrics {
            updates: 1,
            loss_model: Some(out.loss.double_value(&[])),
            loss_recon: Some(out.recon),
            loss_reward: Some(out.reward),
            loss_kl: Some(out.kl),
            ..Default::default()
        }
    }

    /// The action for a filtered state: a sample when exploring, the mean when evaluating,
    /// clipped to the action box.
    fn policy_action(&self, feat: &Tensor, mode: Mode, rng: &mut TorchRng) -> Tensor {
        let (mean, std, _) = self.actor.dist(feat);
        match mode {
            Mode::Eval => mean,
            Mode::Explore => (&mean + std * rng.randn(&mean.size(), mean.device())).clamp(-1.0, 1.0),
        }
    }
}

/// λ-returns along the replayed sequences [B, T] (DreamerV3's replay-value target): observed
/// rewards and terminals, bootstrapped at every step with `boot` (the imagined return from
/// that state), cut where an episode ends inside the sequence. Returns the targets and the
/// loss weights (0 on the last step of an episode and on the sequence's last step).
pub fn replay_returns(batch: &WmBatch, boot: &Tensor, gamma: f64, lambda: f64) -> (Tensor, Tensor) {
    let _guard = tch::no_grad_guard();
    let t = boot.size()[1];
    // last[i]: step i is the final one of its episode in this sequence (the next one starts
    // another); the sequence's own last step has no successor.
    let next_first = batch.is_first.narrow(1, 1, t - 1);
    let zero = Tensor::zeros_like(&boot.narrow(1, 0, 1));
    let last = Tensor::cat(&[next_first.shallow_clone(), zero.shallow_clone()], 1);
    let mut rets = vec![boot.select(1, t - 1)];
    for i in (0..t - 1).rev() {
        let live = (1.0 - batch.terminals.select(1, i + 1)) * gamma;
        let cont = (1.0 - last.select(1, i + 1)) * lambda;
        let interm = batch.rewards.select(1, i + 1) + (1.0 - &cont) * &live * boot.select(1, i + 1);
        let next = interm + live * cont * &rets[rets.len() - 1];
        rets.push(next);
    }
    rets.reverse();
    let returns = Tensor::stack(&rets, 1);
    let weights = Tensor::cat(&[1.0 - next_first, zero], 1);
    (returns, weights)
}

impl Learner for DreamerV3Learner {
    type Config = V3Config;
    const INIT_SALT: u64 = 0xd3;

    fn new(c: &V3Config, init: Init) -> Result<Self> {
        let inputs = init.inputs;
        let (a, device) = (inputs.action_dim(), inputs.device);
        let feat = c.deter + c.stoch * c.classes;
        let (actor_vs, critic_vs, mut slow_vs) = (
            nn::VarStore::new(device),
            nn::VarStore::new(device),
            nn::VarStore::new(device),
        );
        let (wm, actor, critic, slow_critic) = init.rng.with_seeded(|| {
            let wm = V3WorldModel::new(c, &inputs.obs, a, device);
            let actor = V3Actor {
                net: NormMlp::new(&(actor_vs.root() / "actor"), feat, c, 2 * a, false),
                action_dim: a,
                std_range: (c.actor_min_std, c.actor_max_std),
            };
            let critic = NormMlp::new(&(critic_vs.root() / "critic0"), feat, c, c.bins, true);
            let slow = NormMlp::new(&(slow_vs.root() / "critic0"), feat, c, c.bins, true);
            (wm, actor, critic, slow)
        });
        slow_vs.freeze();
        let retnorm = ReturnNorm::new(&(actor_vs.root() / "retnorm"), c);
        let wm_opt = Adam::new(&wm.vs, c.model_lr, c.model_eps, Some(c.model_clip)).named("world_model");
        let actor_opt = Adam::new(&actor_vs, c.actor_lr, c.ac_eps, Some(c.ac_clip)).named("actor");
        let critic_opt = Adam::new(&critic_vs, c.critic_lr, c.ac_eps, Some(c.ac_clip)).named("critics");
        let mut learner = DreamerV3Learner {
            cfg: c.clone(),
            wm,
            actor_vs,
            actor,
            critic_vs,
            critic,
            slow_vs,
            slow_critic,
            retnorm,
            wm_opt,
            actor_opt,
            critic_opt,
            batch: (init.shared.train.batch, init.shared.train.seq_len),
            act_state: None,
        };
        learner.update_slow_critic();
        Ok(learner)
    }

    fn components(&self) -> Vec<&'static str> {
        COMPONENTS.to_vec()
    }

    fn stores(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        vec![
            ("world_model", &mut self.wm.vs),
            ("actor", &mut self.actor_vs),
            ("critics", &mut self.critic_vs),
            ("slow_critic", &mut self.slow_vs),
        ]
    }

    fn optimisers(&mut self) -> Vec<(&'static str, &mut Adam)> {
        vec![
            ("world_model", &mut self.wm_opt),
            ("actor", &mut self.actor_opt),
            ("critics", &mut self.critic_opt),
        ]
    }

    fn act(&mut self, obs: ActInput, rng: &mut TorchRng) -> Result<Tensor> {
        let embed = self.wm.embed(self.wm.input(obs.image, obs.state));
        let device = self.wm.vs.device();
        let (prev, prev_action) = match self.act_state.take() {
            Some(s) if !obs.is_first => s,
            _ => (
                self.wm.initial(obs.rows()),
                Tensor::zeros([obs.rows(), self.actor.action_dim], (Kind::Float, device)),
            ),
        };
        let state = self.wm.observe_step(&prev, &prev_action, &embed, rng);
        let action = self.policy_action(&state.feat(), obs.mode, rng);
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
        self.act_state =
            acting_parts(parts)?.map(|[deter, stoch, action]| (V3State { deter, stoch }, action));
        Ok(())
    }

    fn update(&mut self, ctx: &mut Ctx) -> Result<Metrics> {
        let batch = ctx.stream_batch(self.batch.0, self.batch.1)?;
        let out = self.model_step(&batch, ctx)?;
        let behaviour = self.behaviour_step(&out.posts, &batch, ctx)?;
        Ok(Metrics {
            loss_actor: behaviour.loss_actor,
            loss_critic1: behaviour.loss_critic1,
            value_mean: behaviour.value_mean,
            entropy: behaviour.entropy,
            ..Self::model_metrics(&out)
        })
    }

    fn model_update(&mut self, ctx: &mut Ctx) -> Result<Metrics> {
        let batch = ctx.stream_batch(self.batch.0, self.batch.1)?;
        let out = self.model_step(&batch, ctx)?;
        Ok(Self::model_metrics(&out))
    }

    fn reconstruct(&self, steps: &Steps) -> Option<(Tensor, Tensor)> {
        let (frames, actions, context) = (&steps.frames, &steps.actions, steps.context);
        let embed = self.wm.embed(frames);
        let mut filtered = self.wm.initial(1);
        let mut dreamed = self.wm.initial(1);
        let (mut post_feats, mut open_feats) = (Vec::new(), Vec::new());
        for i in 0..frames.size()[0] {
            let action = actions.get(i).unsqueeze(0);
            let (deter, _) = self.wm.prior_step(&filtered, &action);
            let post = self.wm.posterior(&deter, &embed.get(i).unsqueeze(0));
            filtered = V3WorldModel::state(deter, &post);
            post_feats.push(filtered.feat());
            dreamed = if (i as usize) < context {
                filtered.detach()
            } else {
                let (deter, prior) = self.wm.prior_step(&dreamed, &action);
                V3WorldModel::state(deter, &prior)
            };
            open_feats.push(dreamed.feat());
        }
        let decode = |feats: &[Tensor]| self.wm.decode(&Tensor::cat(feats, 0));
        Some((decode(&post_feats), decode(&open_feats)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(t: &Tensor) -> Vec<f32> {
        Vec::<f32>::try_from(t.flatten(0, -1)).unwrap()
    }

    #[test]
    fn symlog_and_symexp_are_inverse_and_compress_large_values() {
        let x = Tensor::from_slice(&[-1e4f32, -3.0, -0.5, 0.0, 0.02, 1.0, 250.0]);
        let back = values(&symexp(&symlog(&x)));
        for (b, want) in back.iter().zip(values(&x)) {
            assert!((b - want).abs() <= 1e-4 * want.abs().max(1.0), "{b} vs {want}");
        }
        let y = values(&symlog(&x));
        assert!((y[0] + 10001f32.ln()).abs() < 1e-4);
        assert!((y[5] - 2f32.ln()).abs() < 1e-6);
        assert_eq!(y[3], 0.0);
    }

    #[test]
    fn two_hot_splits_a_value_between_its_neighbours_and_decodes_it_back() {
        let th = TwoHot::new(5, Device::Cpu); // bins at −20, −10, 0, 10, 20 in symlog space
        let y = symexp(&Tensor::from_slice(&[2.5f32, -10.0, 0.0, 50.0]));
        let hot = th.encode(&y);
        let want: [[f32; 5]; 4] = [
            [0.0, 0.0, 0.75, 0.25, 0.0],
            [0.0, 1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0, 0.0],
            // Beyond the outer bin: all weight on it.
            [0.0, 0.0, 0.0, 0.0, 1.0],
        ];
        for (i, row) in want.iter().enumerate() {
            let got = values(&hot.get(i as i64));
            let off = got.iter().zip(row).map(|(g, w)| (g - w).abs()).fold(0.0, f32::max);
            assert!(off < 1e-5, "row {i}: {got:?} vs {row:?}");
        }
        // Logits equal to the log of the two-hot weights decode to the value itself.
        let th = TwoHot::new(255, Device::Cpu);
        let y = Tensor::from_slice(&[-1234.5f32, -3.0, 0.0, 0.7, 42.0]);
        let logits = th.encode(&y).clamp_min(1e-30).log();
        let back = values(&th.decode(&logits));
        for (b, want) in back.iter().zip(values(&y)) {
            assert!((b - want).abs() <= 1e-3 * want.abs().max(1.0), "{b} vs {want}");
        }
    }

    #[test]
    fn the_two_hot_loss_gradient_is_softmax_minus_the_target() {
        let th = TwoHot::new(7, Device::Cpu);
        let logits = Tensor::randn([3, 7], (Kind::Float, Device::Cpu)).set_requires_grad(true);
        let y = Tensor::from_slice(&[0.3f32, -5.0, 100.0]);
        th.loss(&logits, &y).sum(Kind::Float).backward();
        let want = logits.detach().softmax(-1, Kind::Float) - th.encode(&y);
        let diff = (logits.grad() - want).abs().max().double_value(&[]);
        assert!(diff < 1e-6, "gradient off by {diff}");
    }

    #[test]
    fn free_bits_pass_no_gradient_below_the_threshold_and_all_above() {
        let kl = Tensor::from_slice(&[0.4f32, 0.99, 1.5, 3.0]).set_requires_grad(true);
        let loss = free_bits(&kl, 1.0);
        assert_eq!(values(&loss), vec![1.0, 1.0, 1.5, 3.0]);
        loss.sum(Kind::Float).backward();
        assert_eq!(values(&kl.grad()), vec![0.0, 0.0, 1.0, 1.0]);
    }

    #[test]
    fn unimix_keeps_one_percent_on_every_class() {
        let logits = Tensor::from_slice(&[100.0f32, -100.0, -100.0, -100.0]).view([1, 4]);
        let p = values(&unimix_probs(&logits, 0.01));
        assert!((p[0] - (0.99 + 0.0025)).abs() < 1e-6, "{p:?}");
        for q in &p[1..] {
            assert!((q - 0.0025).abs() < 1e-7, "{p:?}");
        }
        assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn straight_through_samples_are_one_hot_with_the_probabilities_gradient() {
        let logits = Tensor::randn([2, 3, 4], (Kind::Float, Device::Cpu)).set_requires_grad(true);
        let probs = unimix_probs(&logits, 0.01);
        let s = sample_straight_through(&probs, &mut TorchRng::new(3));
        let v = values(&s.detach());
        assert!(v.iter().all(|x| *x == 0.0 || (*x - 1.0).abs() < 1e-6));
        let sums = values(&s.detach().sum_dim_intlist(-1, false, Kind::Float));
        assert!(sums.iter().all(|x| (x - 1.0).abs() < 1e-6), "{sums:?}");
        let w = Tensor::randn([2, 3, 4], (Kind::Float, Device::Cpu));
        (&s * &w).sum(Kind::Float).backward();
        let g1 = logits.grad().copy();
        let _ = logits.grad().zero_();
        (unimix_probs(&logits, 0.01) * &w).sum(Kind::Float).backward();
        assert!((g1 - logits.grad()).abs().max().double_value(&[]) < 1e-6);
    }

    #[test]
    fn returns_are_normalised_by_the_ema_of_their_5_to_95_percentile_range() {
        let vs = nn::VarStore::new(Device::Cpu);
        let mut norm = ReturnNorm::new(&vs.root(), &V3Config::paper());
        // 0, 1, ..., 100: 5th percentile 5, 95th 95.
        let series = Tensor::arange(101, (Kind::Float, Device::Cpu));
        let s1 = norm.update(&series);
        // EMA from zero: low 0.05, high 0.95, range 0.9 -> floored at 1.
        assert_eq!(s1, 1.0);
        assert!((norm.low.double_value(&[]) - 0.05).abs() < 1e-6);
        let mut scale = s1;
        for _ in 0..999 {
            scale = norm.update(&series);
        }
        // After many updates the EMAs reach the percentiles: 95 − 5 = 90 (less 90·0.99^1000).
        assert!((scale - 90.0).abs() < 0.01, "scale {scale}");
        // A series whose range is below the floor is divided by 1, not blown up.
        let mut small = ReturnNorm::new(&(vs.root() / "s"), &V3Config::paper());
        let flat = Tensor::from_slice(&[0.1f32, 0.2, 0.3]);
        for _ in 0..1000 {
            scale = small.update(&flat);
        }
        assert_eq!(scale, 1.0);
    }

    fn batch(rewards: &[f32], terminals: &[f32], is_first: &[f32]) -> WmBatch {
        let row = |v: &[f32]| Tensor::from_slice(v).view([1, -1]);
        WmBatch {
            images: Tensor::zeros([1, 4, 0], (Kind::Float, Device::Cpu)),
            states: Tensor::zeros([1, 4, 0], (Kind::Float, Device::Cpu)),
            actions: Tensor::zeros([1, 4, 2], (Kind::Float, Device::Cpu)),
            rewards: row(rewards),
            terminals: row(terminals),
            is_first: row(is_first),
        }
    }

    #[test]
    fn replay_returns_bootstrap_from_imagination_and_stop_at_episode_ends() {
        let boot = Tensor::from_slice(&[10.0f32, 20.0, 30.0, 40.0]).view([1, 4]);
        // γ = 0.5, λ = 0.5, no episode end: R_3 = 40, R_2 = r_3 + γ(½·40 + ½·40) = 1 + 20,
        // R_1 = 1 + γ(½·30 + ½·21) = 13.75, R_0 = 1 + γ(½·20 + ½·13.75) = 9.4375.
        let b = batch(&[0.0, 1.0, 1.0, 1.0], &[0.0; 4], &[1.0, 0.0, 0.0, 0.0]);
        let (r, w) = replay_returns(&b, &boot, 0.5, 0.5);
        assert_eq!(values(&r), vec![9.4375, 13.75, 21.0, 40.0]);
        assert_eq!(values(&w), vec![1.0, 1.0, 1.0, 0.0]);
        // Observation 2 is terminal and a new episode starts at 3: R_1 = r_2 alone, step 2 is
        // not trained, and R_0 = 1 + γ(½·20 + ½·1) = 6.25.
        let b = batch(&[0.0, 1.0, 1.0, 5.0], &[0.0, 0.0, 1.0, 0.0], &[1.0, 0.0, 0.0, 1.0]);
        let (r, w) = replay_returns(&b, &boot, 0.5, 0.5);
        let r = values(&r);
        assert_eq!(r[1], 1.0);
        assert_eq!(r[0], 6.25);
        assert_eq!(values(&w), vec![1.0, 1.0, 0.0, 0.0]);
        // The episode is cut at 2 by a time limit, not a terminal: R_1 = r_2 + γ·boot_2 = 16,
        // nothing of the next episode leaks in, and R_0 = 1 + γ(½·20 + ½·16) = 10.
        let b = batch(&[0.0, 1.0, 1.0, 5.0], &[0.0; 4], &[1.0, 0.0, 0.0, 1.0]);
        let r = values(&replay_returns(&b, &boot, 0.5, 0.5).0);
        assert_eq!((r[0], r[1]), (10.0, 16.0));
    }
}
