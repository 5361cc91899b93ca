//! The training-throughput workload of `bench perf train`, matching
//! `shared/baselines/torch_world_model.py`: a Dreamer v1 world model (conv depth 32, GRU 200,
//! stoch 30, action 2) updated on a random B×T batch, and an imagination update of horizon H
//! from every posterior state, fp32. Both go through this crate's real training code.

use crate::actor::{ActorConfig, ActorKind};
use crate::imagination::{ImaginationConfig, ImaginationLearner};
use crate::nets::Activation;
use crate::optim::Adam;
use crate::rng::TorchRng;
use crate::rssm::{RssmConfig, WmBatch, WorldModel};
use std::time::Instant;
use tch::{Device, Kind, Tensor};

#[derive(Clone, Debug)]
pub struct PerfSetup {
    pub batch: i64,
    pub seq_len: i64,
    pub horizon: i64,
    pub reps: usize,
    pub warmup: usize,
    pub threads: i32,
    pub device: Device,
    pub precision: crate::precision::Precision,
    /// The networks: [`baseline_model`] and [`baseline_imagination`] for the comparison with
    /// the PyTorch script, or an algorithm's preset (e.g. LVM's paper sizes, K = 4).
    pub model: RssmConfig,
    pub imagination: ImaginationConfig,
    /// Images as a job's replay gives them: HWC frames viewed as [B, T, C, H, W], so stored
    /// channels-last, where the PyTorch script feeds contiguous NCHW. The layout decides which
    /// kernels oneDNN picks, so an algorithm's workload, which stands for a job, uses it.
    pub camera_layout: bool,
}

#[derive(Clone, Debug)]
pub struct PerfResult {
    /// Median seconds of one world-model update (forward, backward, clip, Adam).
    pub wm_update_s: f64,
    /// Median seconds of one imagination update (actor step through the model, critic step).
    pub imag_update_s: f64,
    /// Median seconds of the actor's half alone: imagination, reward and continuation heads,
    /// λ-returns of every critic, backward through the frozen model, actor step. The PyTorch
    /// script's imagination step does this work less the heads and the λ-returns.
    pub imag_actor_update_s: f64,
    /// Counted conv + matmul FLOPs per update (forward × 3 for forward + backward).
    pub wm_flops: f64,
    pub imag_flops: f64,
    /// World-model loss at the first and last sanity update on the fixed batch.
    pub sanity_loss: (f64, f64),
    /// Peak resident memory of the process so far (VmHWM), MiB; None where unavailable.
    pub peak_rss_mib: Option<f64>,
}

/// The baseline script's model: Dreamer v1 sizes, dense layers of 200 (reward: 2 hidden).
pub fn baseline_model() -> RssmConfig {
    RssmConfig {
        dense_units: 200,
        dense_act: Activation::Relu,
        use_cont: false,
        ..crate::algos::dreamer::model()
    }
}

/// The baseline's actor and value: 2 × 256 ReLU, tanh actor, one value net, K = 1.
pub fn baseline_imagination(horizon: i64) -> ImaginationConfig {
    let d = crate::algos::dreamer::imagination();
    ImaginationConfig {
        traj_num: 1,
        horizon,
        n_critics: 1,
        actor: ActorConfig {
            kind: ActorKind::Deterministic,
            units: 256,
            layers: 2,
            act: Activation::Relu,
            ..d.actor
        },
        critic_units: 256,
        critic_layers: 2,
        critic_act: Activation::Relu,
        ..d
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time_median(reps: usize, warmup: usize, mut f: impl FnMut()) -> f64 {
    for _ in 0..warmup {
        f();
    }
    median(
        (0..reps.max(1))
            .map(|_| {
                let t0 = Instant::now();
                f();
                t0.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

/// VmHWM from /proc/self/status, in MiB.
pub fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

pub fn run(s: &PerfSetup, sanity_updates: usize) -> PerfResult {
    tch::set_num_threads(s.threads);
    tch::set_num_interop_threads(1);
    let mut rng = TorchRng::new(0);
    let model_cfg = s.model.clone();
    let mut wm = WorldModel::new(
        &model_cfg,
        &crate::spec::ObsSpec::default(),
        2,
        s.device,
        &mut rng,
    );
    let mut wm_opt = Adam::new(
        &wm.vs,
        model_cfg.lr,
        model_cfg.adam_eps,
        Some(model_cfg.grad_clip),
    );
    let mut learner =
        ImaginationLearner::new(&s.imagination, model_cfg.feat_dim(), 2, s.device, &mut rng);
    let (b, t) = (s.batch, s.seq_len);
    let opts = (Kind::Float, s.device);
    let batch = rng.with_seeded(|| WmBatch {
        // The baseline feeds rand() in [0, 1); ours are centred like real preprocessed pixels.
        images: if s.camera_layout {
            (Tensor::rand([b, t, 64, 64, 3], opts) - 0.5).permute([0, 1, 4, 2, 3])
        } else {
            Tensor::rand([b, t, 3, 64, 64], opts) - 0.5
        },
        states: Tensor::zeros([b, t, 0], opts),
        actions: Tensor::rand([b, t, 2], opts) * 2.0 - 1.0,
        rewards: Tensor::randn([b, t], opts),
        terminals: Tensor::zeros([b, t], opts),
        is_first: Tensor::zeros([b, t], opts),
    });
    let precision = s.precision;
    let device = s.device;
    let mut wm_step = |wm: &mut WorldModel, rng: &mut TorchRng| {
        let _precision = crate::precision::AutocastGuard::new(precision, device);
        let out = wm.loss(&batch, rng);
        wm_opt
            .backward_step(&out.loss)
            .expect("finite losses on synthetic data");
        out
    };
    let first = wm_step(&mut wm, &mut rng).loss.double_value(&[]);
    let mut last = first;
    for _ in 1..sanity_updates {
        last = wm_step(&mut wm, &mut rng).loss.double_value(&[]);
    }
    let wm_update_s = time_median(s.reps, s.warmup, || {
        wm_step(&mut wm, &mut rng);
    });
    let starts = wm_step(&mut wm, &mut rng).posts;
    let imag_update_s = time_median(s.reps, s.warmup, || {
        let _precision = crate::precision::AutocastGuard::new(precision, device);
        learner
            .update(&mut wm, &starts, &mut rng, &Default::default())
            .expect("finite losses on synthetic data");
    });
    let imag_actor_update_s = time_median(s.reps, s.warmup, || {
        let _precision = crate::precision::AutocastGuard::new(precision, device);
        learner
            .actor_update(&mut wm, &starts, &mut rng)
            .expect("finite losses on synthetic data");
    });
    PerfResult {
        wm_update_s,
        imag_update_s,
        imag_actor_update_s,
        wm_flops: 3.0 * wm.loss_flops(b, t),
        // Imagination's backward is about one forward, not two: the model and the critics are
        // frozen and the actor reads its input through a stop-gradient, so each network
        // computes either input gradients or weight gradients, never both (counting 3× had the
        // imagination update above the machine's fp32 peak).
        imag_flops: 2.0 * learner.update_flops(&wm, b * t),
        sanity_loss: (first, last),
        peak_rss_mib: peak_rss_mib(),
    }
}
